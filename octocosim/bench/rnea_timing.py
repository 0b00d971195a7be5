"""Benchmark: compiled inverse dynamics against Pinocchio's ``rnea``, per call from Python.

Both are timed in the same run on the same chain (built in Pinocchio from
the arm spec, gravity in the plane), for n = 4, 10, 30 links.  Printed:
microseconds per call, our time over Pinocchio's, and growth with n
relative to n = 4.  Also printed for context: the same function called
through ``casadi.Function`` (the slow path the compiled call avoids) and
the compiled forward dynamics beside Pinocchio's ``aba``.
"""

from __future__ import annotations

import timeit

import numpy as np

__all__ = ["run", "pinocchio_model"]

SIZES = (4, 10, 30)


def pinocchio_model(spec, gravity):
    """The planar chain of `spec` as a Pinocchio model (revolute-Z joints).

    Parameters
    ----------
    spec : octocosim.files.arm_file.ArmSpec
        The links: mass, centre of mass, inertia about z and length.
    gravity : (gx, gy)
        Gravity in the arm's plane, m/s2.
    """
    import pinocchio as pin

    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, link in enumerate(spec.links):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(link.mass, np.array([link.com, 0.0, 0.0]),
                                                 np.eye(3) * link.inertia), pin.SE3.Identity())
        parent, placement = jid, pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
    model.gravity = pin.Motion(np.array([gravity[0], gravity[1], 0.0, 0.0, 0.0, 0.0]))
    return model


def _per_call(fn, number: int, repeat: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def run(quick: bool = False) -> int:
    """Print the timings; returns 0.

    Parameters
    ----------
    quick : bool
        Fewer calls per timing (2000 x 3 instead of 20000 x 7).
    """
    import pinocchio as pin

    from ..physics.arm import example_arm

    number, repeat = (2000, 3) if quick else (20000, 7)
    gravity = (0.0, -9.81)
    rows = []
    print(f"{'n':>3} {'ours us':>9} {'pin rnea us':>12} {'ratio':>6} {'casadi.Function us':>19} "
          f"{'ours fd us':>11} {'pin aba us':>11} {'ratio':>6}")
    for n in SIZES:
        arm = example_arm(n, gravity=gravity).compile()
        model = pinocchio_model(arm.spec, gravity)
        data = model.createData()
        rng = np.random.default_rng(n)
        q, qd, qdd = rng.uniform(-1, 1, (3, n))
        ours = _per_call(lambda: arm.inverse_dynamics(q, qd, qdd), number, repeat)
        theirs = _per_call(lambda: pin.rnea(model, data, q, qd, qdd), number, repeat)
        fext = np.zeros((n, 4))
        slow = _per_call(lambda: arm.functions.rnea(q, qd, qdd, arm.p, fext), max(number // 20, 50), repeat)
        fd = _per_call(lambda: arm.forward_dynamics(q, qd, qdd), number, repeat)
        aba = _per_call(lambda: pin.aba(model, data, q, qd, qdd), number, repeat)
        rows.append((n, ours, theirs))
        print(f"{n:>3} {ours * 1e6:>9.2f} {theirs * 1e6:>12.2f} {ours / theirs:>6.2f} {slow * 1e6:>19.1f} "
              f"{fd * 1e6:>11.2f} {aba * 1e6:>11.2f} {fd / aba:>6.2f}")
    n0, o0, t0 = rows[0]
    print("growth with n (time / time at n=4):")
    for n, o, t in rows:
        print(f"  n={n:>3}: ours x{o / o0:.2f}, pinocchio x{t / t0:.2f}")
    print("target: inverse dynamics within 1.5x of Pinocchio's rnea per call")
    return 0
