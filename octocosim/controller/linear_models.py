"""Linear models of the controlled arm, as python-control systems.

Three things, for users designing controllers in notebooks and for the
checks of :mod:`octocosim.controller.checks`:

* the **target impedance** of a joint, ``Z(s) = M s**2 + B s + K``, and its
  admittance ``1 / Z(s)`` (:func:`target_impedance`, :func:`target_admittance`,
  :func:`impedance_parameters` reads ``M, B, K`` from the controller gains, in
  joint units or at a lever arm in tip units);
* the **plant**, the arm's :class:`~octocosim.physics.ode_model.OdeModel` linearised with
  CasADi Jacobians about a configuration at rest (:func:`linearise_plant`);
* the **closed loop**, plant + torque PID + impedance law + computed-torque
  feed-forward (:func:`closed_loop`), and the torque loop of one blocked joint
  (:func:`torque_loop`).

The controller of :class:`~octocosim.controller.impedance.JointImpedanceController` is
discrete: it samples the arm at the communication step ``h`` and holds its
command over the next step.  :func:`closed_loop` models it that way by
default (``dt=h``): the plant is discretised with a zero-order hold and the
controller's difference equations (backward-sum integral, backward-difference
derivative) are closed around it, so the model is exact for the linearised
arm.  With ``dt=None`` the controller is modelled in continuous time (ideal
integral, derivative filtered with time constant `derivative_filter`); that
model misses the sample-and-hold's phase lag, up to ``omega h / 2`` rad
(9 degrees at 50 Hz with h = 1 ms; 8 degrees in the torque loop there).  Torque saturation and the integral's
anti-windup clip are not modelled (they are inactive for small signals).

Friction: the arm's Coulomb friction is ``coulomb * tanh(qd / v_c)``.  Its
tangent at rest is a viscous term ``coulomb / v_c`` (2 N.m.s/rad for the
paper's arm, a hundred times its viscous friction), an artefact of the
regularisation velocity ``v_c`` that only holds while ``|qd| < v_c``.  By
default (``friction="viscous"``) the Coulomb part is left out, the
large-signal view (its describing function vanishes for motions much larger
than ``v_c``); ``friction="tangent"`` keeps the exact Jacobian.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import control
import numpy as np

from .impedance import ImpedanceGains, joint_to_tip_stiffness

__all__ = ["impedance_parameters", "target_impedance", "target_admittance", "linearise_plant",
           "closed_loop", "torque_loop", "static_tip_stiffness"]


def impedance_parameters(gains: ImpedanceGains, joint: int = 0, lever: float | None = None
                         ) -> tuple[float, float, float]:
    """``(M, B, K)`` of one joint's target impedance, at the joint or at a lever.

    Parameters
    ----------
    gains : ImpedanceGains
        From :func:`octocosim.controller.impedance.impedance_gains`.
    joint : int
        Joint index, 0-based.
    lever : float, optional
        Distance (m) from the joint to the point of interest (the tip).  If
        given, M (kg), B (N.s/m) and K (N/m) are those seen at that point for
        motion at right angles to the lever (all scale by ``1 / lever**2``, the
        conversion of :func:`octocosim.controller.impedance.joint_to_tip_stiffness`);
        otherwise kg.m2, N.m.s/rad and N.m/rad.

    Examples
    --------
    >>> from octocosim.controller.impedance import impedance_gains
    >>> from octocosim.physics.arm import example_arm
    >>> m, b, k = impedance_parameters(impedance_gains(example_arm(1), 20.0), 0, lever=0.1)
    >>> round(k, 9), round(b / (2 * (k * m) ** 0.5), 9)
    (20.0, 1.0)
    """
    vals = (gains.inertia[joint], gains.damping[joint], gains.stiffness[joint])
    if lever is None:
        return tuple(float(v) for v in vals)
    return tuple(float(joint_to_tip_stiffness(v, lever)) for v in vals)


def target_impedance(mass: float, damping: float, stiffness: float) -> control.TransferFunction:
    """``Z(s) = M s**2 + B s + K``: force (torque) per unit displacement (rotation).

    Parameters
    ----------
    mass : float
        M, kg (kg.m2 for a rotation).
    damping : float
        B, N.s/m (N.m.s/rad).
    stiffness : float
        K, N/m (N.m/rad).

    Examples
    --------
    >>> z = target_impedance(0.1, 2.0, 20.0)
    >>> float(np.real(z(0)))
    20.0
    """
    return control.tf([mass, damping, stiffness], [1.0], inputs="x", outputs="F", name="impedance")


def target_admittance(mass: float, damping: float, stiffness: float) -> control.TransferFunction:
    """``1 / Z(s)``: displacement per unit force; its DC gain is ``1 / K``.

    Parameters
    ----------
    mass, damping, stiffness : float
        M, B and K, as :func:`target_impedance`.

    Examples
    --------
    >>> round(float(control.dcgain(target_admittance(0.1, 2.0, 20.0))), 12)
    0.05
    """
    return control.tf([1.0], [mass, damping, stiffness], inputs="F", outputs="x", name="admittance")


def _operating_point(arm, q0):
    """State and input vectors of the arm at rest at `q0` (motor torque balancing gravity)."""
    n = arm.n
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
    tm0 = np.array(arm.functions.rnea(q0, np.zeros(n), np.zeros(n), arm.p, np.zeros((n, 4)))).ravel()
    return q0, tm0


def linearise_plant(arm, q0=None, friction: str = "viscous", blocked=()) -> control.StateSpace:
    """The arm's ODE model linearised about rest at `q0`, as a continuous StateSpace.

    Inputs ``tau_cmd[i]`` (motor commands) and ``f_tip_x``, ``f_tip_y`` (a world
    force at the tip, its point of application moving with the tip);
    outputs ``angle[i]``, ``rate[i]``, ``torque[i]`` (the torque sensor) and
    ``tip_x``, ``tip_y``.  States ``q[i]``, ``qd[i]``, ``tau_motor[i]``, in
    deviations from the operating point.

    Parameters
    ----------
    arm : octocosim.Arm
    q0 : array, optional
        Configuration (default: straight).  The motor torques balance gravity.
    friction : {'viscous', 'tangent'}
        Leave the Coulomb friction out, or keep its tangent at rest (see the
        module docstring).
    blocked : sequence of int
        Joints (0-based) held rigidly at `q0`, as by an obstacle: their angle
        and rate states are removed and the others move with the blocked
        joints' reaction torques.  Their angle and rate outputs are zero.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> g = linearise_plant(example_arm(1))
    >>> g.input_labels, g.nstates
    (['tau_cmd[1]', 'f_tip_x', 'f_tip_y'], 3)
    >>> gb = linearise_plant(example_arm(1), blocked=[0])
    >>> gb.nstates, round(float(control.dcgain(gb[["torque[1]"], ["tau_cmd[1]"]])), 9)
    (1, 1.0)
    """
    if friction not in ("viscous", "tangent"):
        raise ValueError(f"friction must be 'viscous' or 'tangent', got {friction!r}")
    model = arm.ode_model()
    n = arm.n
    q0, tm0 = _operating_point(arm, q0)
    p = np.array(arm.p, dtype=float)
    if friction == "viscous":
        first = model.index("parameters", "coulomb[1]")
        p[first:first + n] = 0.0
    x = ca.SX.sym("x", 3 * n)
    tau_cmd, f_tip = ca.SX.sym("tau_cmd", n), ca.SX.sym("f_tip", 2)
    # The tip force acts on link n at the tip, wherever the tip has moved to.
    tip = arm.functions.points(x[:n], p)[n, :].T
    fc = ca.vertcat(ca.SX.zeros(2 * (n - 1)), f_tip)
    pc = ca.vertcat(ca.SX.zeros(2 * (n - 1)), tip)
    u = ca.vertcat(tau_cmd, fc, pc)
    xdot, y = model.rhs(x, u, p), model.out(x, u, p)
    idx = [model.index("outputs", f"{s}[{i}]") for s in ("angle", "rate", "torque") for i in range(1, n + 1)]
    idx += [model.index("outputs", f"point[{n}].{c}") for c in "xy"]
    y = y[idx]
    w = ca.vertcat(tau_cmd, f_tip)
    jac = ca.Function("plant_jacobians", [x, w], [ca.jacobian(xdot, x), ca.jacobian(xdot, w), ca.jacobian(y, x),
                                      ca.jacobian(y, w), xdot])
    x0 = np.concatenate([q0, np.zeros(n), tm0])
    w0 = np.concatenate([tm0, np.zeros(2)])
    A, B, C, D, f0 = (np.array(v, dtype=float) for v in jac(x0, w0))
    if np.max(np.abs(f0)) > 1e-9:
        raise ValueError(f"q0 = {q0.tolist()} is not an equilibrium of the arm at rest (xdot = {f0.ravel()})")
    free = [j for j in range(n) if j not in set(blocked)]
    if len(free) < n:
        A, B, C = _block(arm, q0, A, B, C, free)
    names = ([f"q[{i + 1}]" for i in free] + [f"qd[{i + 1}]" for i in free]
             + [f"tau_motor[{i}]" for i in range(1, n + 1)])
    outputs = [f"{s}[{i}]" for s in ("angle", "rate", "torque") for i in range(1, n + 1)] + ["tip_x", "tip_y"]
    return control.ss(A, B, C, D, inputs=[f"tau_cmd[{i}]" for i in range(1, n + 1)] + ["f_tip_x", "f_tip_y"],
                      outputs=outputs, states=names, name=f"{arm.spec.name}_plant")


def _block(arm, q0, A, B, C, free):
    """Remove blocked joints from a linearised arm.

    The free arm's acceleration rows are ``M^-1 T`` with T the Jacobian of
    the generalised torques (exact at rest, where ``M qdd = 0``).  With joints
    blocked, the free joints obey ``M_ff qdd_f = T_f`` with the blocked
    joints' angles and rates held at zero.
    """
    n = arm.n
    M = np.asarray(arm.mass_matrix(q0))
    T = M @ A[n:2 * n]
    Tb = M @ B[n:2 * n]
    keep = list(free) + [n + j for j in free] + list(range(2 * n, 3 * n))
    nf = len(free)
    A2 = A[np.ix_(keep, keep)].copy()
    B2 = B[keep].copy()
    if nf:
        Mi = np.linalg.inv(M[np.ix_(free, free)])
        A2[nf:2 * nf] = Mi @ T[np.ix_(free, keep)]
        B2[nf:2 * nf] = Mi @ Tb[free]
    return A2, B2, C[:, keep]


def closed_loop(arm, gains: ImpedanceGains, q0=None, dt: float | None = 0.001, friction: str = "viscous",
                blocked=(), feed_forward: bool = True, derivative_filter: float = 0.001) -> control.StateSpace:
    """The arm under the joint impedance controller, linearised about rest at `q0`.

    The law is that of :class:`~octocosim.controller.impedance.JointImpedanceController`::

        tau_des = RNE(q_ref, qd_ref, qdd_ref) + K (q_ref - q) + B (qd_ref - qd) + tau_ff
        e       = tau_des - torque
        tau_cmd = tau_des + Kp e + Ki integral(e) + Kd de/dt

    with an extra input ``tau_ff`` added to the desired torque (with K = B = 0
    for a joint, it is that joint's desired torque: the torque experiment).

    Parameters
    ----------
    arm : octocosim.Arm
    gains : ImpedanceGains
    q0 : array, optional
        Operating configuration (default straight); the references are
        deviations from it.
    dt : float or None
        Control period: a discrete-time model exact for the sampled
        controller with its command held over each period (default 1 ms),
        or ``None`` for a continuous-time controller model (see the module
        docstring for what that misses).
    friction, blocked
        As :func:`linearise_plant`.
    feed_forward : bool
        Include the linearised computed torque of the reference.
    derivative_filter : float
        Continuous model only: time constant (s) of the derivative's filter.

    Returns
    -------
    control.StateSpace
        Inputs ``q_ref[i]``, ``qd_ref[i]``, ``qdd_ref[i]``, ``tau_ff[i]``,
        ``f_tip_x``, ``f_tip_y``; outputs ``angle[i]``, ``rate[i]``,
        ``torque[i]``, ``tip_x``, ``tip_y``, ``tau_des[i]``, ``tau_cmd[i]``.

    Examples
    --------
    A 20 N/m single link pushed at its tip yields 1/20 m per N:

    >>> from octocosim.physics.arm import example_arm
    >>> from octocosim.controller.impedance import impedance_gains
    >>> arm = example_arm(1)
    >>> sys = closed_loop(arm, impedance_gains(arm, 20.0))
    >>> round(float(control.dcgain(sys[["tip_y"], ["f_tip_y"]])), 9), sys.dt
    (0.05, 0.001)
    """
    n = arm.n
    plant = linearise_plant(arm, q0, friction, blocked)
    q0, _ = _operating_point(arm, q0)
    Cp = np.asarray(plant.C)
    Cq, Cqd, Ct = Cp[:n], Cp[n:2 * n], Cp[2 * n:3 * n]
    K, Bv = np.diag(gains.stiffness), np.diag(gains.damping)
    kp, ki, kd = gains.torque_kp, gains.torque_ki, gains.torque_kd
    # tau_des = Dx x + Dw w, w = [q_ref, qd_ref, qdd_ref, tau_ff]
    Dx = -(K @ Cq + Bv @ Cqd)
    R = [np.zeros((n, n))] * 3
    if feed_forward:
        zero = np.zeros(n)
        qs, qds, qdds = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
        tau = arm.functions.rnea(qs, qds, qdds, arm.p, ca.SX.zeros(n, 4))
        jf = ca.Function("jff", [qs, qds, qdds], [ca.jacobian(tau, v) for v in (qs, qds, qdds)])
        R = [np.array(m, dtype=float) for m in jf(q0, zero, zero)]
    Dw = np.hstack([K + R[0], Bv + R[1], R[2], np.eye(n)])
    Ex = Dx - Ct
    In, Z = np.eye(n), np.zeros
    # Controller states, one block of n each: (label, weight in tau_cmd, own dynamics, weight of e).
    if dt is not None:
        pd = control.c2d(plant, dt, "zoh")
        A_top, Bc, Bf = np.asarray(pd.A), np.asarray(pd.B)[:, :n], np.asarray(pd.B)[:, n:]
        h = float(dt)
        # cmd_k = tau_des + Kp e_k + Ki (s_{k-1} + h e_k) + Kd / h (e_k - e_{k-1})
        g = kp + ki * h + kd / h
        blocks = [("integral", ki, 1.0, h)] if ki else []
        blocks += [("e_prev", -kd / h, 0.0, 1.0)] if kd else []
    else:
        A_top, tf_ = np.asarray(plant.A), float(derivative_filter)
        Bc, Bf = np.asarray(plant.B)[:, :n], np.asarray(plant.B)[:, n:]
        # filtered derivative: s_f' = (e - s_f) / Tf, de/dt ~ (e - s_f) / Tf
        g = kp + kd / tf_
        blocks = [("integral", ki, 0.0, 1.0)] if ki else []
        blocks += [("e_filter", -kd / tf_, -1.0 / tf_, 1.0 / tf_)] if kd else []
    cx, cw = Dx + g * Ex, (1.0 + g) * Dw
    nz = len(blocks) * n
    Cz = np.hstack([c * In for _, c, _, _ in blocks]) if blocks else Z((n, 0))
    Az = np.kron(np.diag([a for _, _, a, _ in blocks]), In) if blocks else Z((0, 0))
    ez = np.array([w for _, _, _, w in blocks])
    A = np.block([[A_top + Bc @ cx, Bc @ Cz], [np.kron(ez[:, None], Ex), Az]])
    Bw = np.vstack([Bc @ cw, np.kron(ez[:, None], Dw)])
    Bfull = np.hstack([Bw, np.vstack([Bf, Z((nz, 2))])])
    C = np.vstack([np.hstack([Cp, Z((Cp.shape[0], nz))]), np.hstack([Dx, Z((n, nz))]), np.hstack([cx, Cz])])
    D = np.vstack([np.zeros((Cp.shape[0], 4 * n + 2)), np.hstack([Dw, Z((n, 2))]), np.hstack([cw, Z((n, 2))])])
    idx = range(1, n + 1)
    inputs = [f"{s}[{i}]" for s in ("q_ref", "qd_ref", "qdd_ref", "tau_ff") for i in idx] + ["f_tip_x", "f_tip_y"]
    outputs = list(plant.output_labels) + [f"tau_des[{i}]" for i in idx] + [f"tau_cmd[{i}]" for i in idx]
    states = list(plant.state_labels) + [f"{label}[{i}]" for label, *_ in blocks for i in idx]
    return control.ss(A, Bfull, C, D, dt if dt is not None else 0, inputs=inputs, outputs=outputs,
                      states=states, name=f"{arm.spec.name}_closed_loop")


def torque_loop(arm, gains: ImpedanceGains, joint: int = 0, q0=None, dt: float | None = 0.001,
                friction: str = "viscous", block: bool = True) -> control.StateSpace:
    """SISO model from the desired torque of `joint` to its torque sensor.

    The impedance part of that joint is removed (its K and B set to zero),
    so its desired torque is the input alone, as in the paper's torque
    experiment (Figure 10); the other joints keep their impedance.  With
    `block` the joint is held still, so the sensor reads the motor torque.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    gains : ImpedanceGains
    joint : int
        The joint, 0-based.
    q0 : array, optional
        Operating configuration (default straight).
    dt : float or None
        Control period, s, or None for the continuous-time controller model (as :func:`closed_loop`).
    friction : {'viscous', 'tangent'}
        As :func:`linearise_plant`.
    block : bool
        Hold `joint` rigidly at `q0`.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from octocosim.controller.impedance import impedance_gains
    >>> arm = example_arm(2)
    >>> g = torque_loop(arm, impedance_gains(arm), 0)
    >>> round(float(control.dcgain(g)), 9)
    1.0
    """
    stiff, damp = gains.stiffness.copy(), gains.damping.copy()
    stiff[joint] = damp[joint] = 0.0
    g = replace(gains, stiffness=stiff, damping=damp)
    sys = closed_loop(arm, g, q0, dt, friction, blocked=(joint,) if block else (), feed_forward=False)
    return sys[[f"torque[{joint + 1}]"], [f"tau_ff[{joint + 1}]"]]


def static_tip_stiffness(arm, gains: ImpedanceGains, q0=None, direction=(0.0, 1.0), friction: str = "viscous",
                         blocked=()) -> float:
    """Static stiffness (N/m) of the controlled arm's tip along the world `direction`.

    ``1 / (d^T G(0) d)`` with ``G`` the closed loop's tip compliance from
    :func:`closed_loop`.  For one joint it is ``K / r**2``; joints in series
    add their compliances ``r_j**2 / K_j``, and the straight arm with
    :func:`~octocosim.controller.impedance.impedance_gains` presents its ``tip_stiffness``.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    gains : ImpedanceGains
    q0 : array, optional
        Configuration (default straight).
    direction : (x, y)
        World direction of the tip force and displacement; need not be a unit vector.
    friction, blocked
        As :func:`linearise_plant`; the controller is modelled in continuous time (DC gain).

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from octocosim.controller.impedance import impedance_gains
    >>> arm = example_arm(4)
    >>> round(static_tip_stiffness(arm, impedance_gains(arm, 20.0)), 6)
    20.0
    """
    sys = closed_loop(arm, gains, q0, dt=None, friction=friction, blocked=blocked)
    G = np.asarray(control.dcgain(sys[["tip_x", "tip_y"], ["f_tip_x", "f_tip_y"]]), dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    return float(1.0 / (d @ G @ d))
