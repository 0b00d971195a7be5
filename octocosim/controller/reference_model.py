"""The model reference of the contact detector (paper Section 2.1): the controlled arm in free space.

A copy of the arm with the same controller and reference but no contact:
its joint angles are what the arm would do untouched, and the detector
compares them with the measured angles.  One control period is one
generated-C call.
"""

from __future__ import annotations

import numpy as np

from ..files.arm_file import arm_parameter_names
from ..physics.arm import arm_parameter
from ..physics.ode_model import rk4_steps
from .impedance import ImpedanceGains, controller_function, free_joint_inertia, gain_vector

__all__ = ["ReferenceModel", "reference_substeps"]


def reference_substeps(arm, dt: float) -> int:
    """Runge-Kutta steps per period that :class:`ReferenceModel` needs for `arm` (see there).

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its joint friction and free joint inertias.
    dt : float
        Control period, s.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> reference_substeps(example_arm(4), 0.001)
    8
    """
    n = arm.n
    cv = float(arm.p[arm_parameter_names(n).index("coulomb_velocity")])
    slope = arm_parameter(arm, "viscous") + arm_parameter(arm, "coulomb") / cv
    return max(8, int(np.ceil(dt * float(np.max(slope / free_joint_inertia(arm))))))


class ReferenceModel:
    """The model reference of the contact detector (paper Section 2.1).

    A copy of the controlled arm in free space: the nominal arm model, driven
    by the same controller and the same reference, with no contact force.
    Its joint angles are what the arm would do untouched; the detector
    compares them with the measured angles.  One period is a single
    generated-C call: the control law, then ``substeps`` classical
    Runge-Kutta steps of the arm model with the command held.

    Parameters
    ----------
    arm : octocosim.Arm
    gains : ImpedanceGains
    dt : float
    feed_forward : bool
    substeps : int, optional
        Runge-Kutta steps per period.  By default enough that ``h * lambda <= 1``
        for the stiffest joint friction, ``lambda = (viscous + coulomb /
        coulomb_velocity) / I_free`` with ``I_free = 1 / (M^-1)_jj``, and at
        least 8: the regularised Coulomb friction of a light joint is stiff,
        and a model that integrates it unstably predicts nonsense (30 links of
        50 g need 17).
    """

    def __init__(self, arm, gains: ImpedanceGains, dt: float, feed_forward: bool = True,
                 substeps: int | None = None):
        import casadi as ca

        from ..native.compiled_function import compile_functions

        n = arm.n
        if substeps is None:
            substeps = reference_substeps(arm, dt)
        model = arm.ode_model()
        ctrl = controller_function(arm)
        # MX with calls: the generated C holds the arm model once, not 4 * substeps inlined copies
        # (which for 30 links takes minutes to compile).
        x = ca.MX.sym("x", 3 * n)
        refs = ca.MX.sym("refs", 3 * n)
        st = ca.MX.sym("state", 2 * n)
        g = ca.MX.sym("gains", 3 * n + 5)
        p = ca.MX.sym("p", len(arm.p))
        y = model.out(x, ca.DM.zeros(len(model.inputs)), p)
        cmd, st_next, _ = ctrl(y[:n], y[n:2 * n], y[2 * n:3 * n], refs[:n], refs[n:2 * n], refs[2 * n:], st, g, p)
        u = ca.vertcat(cmd, ca.DM.zeros(len(model.inputs) - n))
        xk = rk4_steps(model.rhs, x, dt, substeps, u, p)
        fun = ca.Function("reference_model", [x, refs, st, g, p], [xk, st_next])
        (self._f,) = compile_functions([fun], f"reference_model{n}_{substeps}")
        self._x, self._refs, self._st = self._f.inputs[:3]
        self._f.inputs[3][:] = gain_vector(gains, dt, feed_forward)
        self._f.inputs[4][:] = arm.p
        self._call = self._f.raw_call
        self._out_x, self._out_st = self._f.outputs
        self.n = n
        self._friction = (arm_parameter(arm, "viscous"), arm_parameter(arm, "coulomb"),
                          float(arm.p[arm_parameter_names(n).index("coulomb_velocity")]))

    @property
    def q(self) -> np.ndarray:
        """The model's joint angles."""
        return self._x[: self.n]

    def sync(self, q, qd, tau_meas, controller_state=None, joints=None) -> None:
        """Take the measured state (all joints, or only the 0-based `joints`).

        The detector calls it for every joint when a sweep begins; `joints`
        lets a caller re-take some joints (e.g. those held still) on any
        period while the rest run free.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau_meas : array_like, shape (n,)
            Joint torque sensors, N.m; the model's motor torques are these plus the joint friction.
        controller_state : array_like, shape (2 n,), optional
            The controller's torque-loop memory (integral of the error, then the previous error, as
            :attr:`~octocosim.controller.impedance.JointImpedanceController.state`).  With all joints
            it defaults to zero; with `joints` the model's own is kept if it is None.
        joints : sequence of int, optional
            The joints to take, 0-based; default all.
        """
        n = self.n
        visc, coul, cv = self._friction
        sel = slice(None) if joints is None else joints
        x = self._x
        x[:n][sel] = np.asarray(q)[sel]
        x[n:2 * n][sel] = np.asarray(qd)[sel]
        # The torque sensor reads the motor torque less joint friction; the model's state is the motor torque.
        qd_sel = np.asarray(qd)[sel]
        x[2 * n:][sel] = np.asarray(tau_meas)[sel] + visc[sel] * qd_sel + coul[sel] * np.tanh(qd_sel / cv)
        if joints is None:
            self._st[:] = 0.0 if controller_state is None else controller_state
        elif controller_state is not None:
            self._st[:n][sel] = controller_state[:n][sel]
            self._st[n:][sel] = controller_state[n:][sel]

    def step(self, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Advance one period under the reference; returns the model's joint angles.

        Parameters
        ----------
        q_ref, qd_ref, qdd_ref : array_like, shape (n,)
            Reference angles (rad), rates (rad/s) and accelerations (rad/s2).
        """
        n = self.n
        self._refs[:n] = q_ref
        self._refs[n:2 * n] = qd_ref
        self._refs[2 * n:] = qdd_ref
        if self._call():
            raise RuntimeError("reference_model failed")
        self._x[:] = self._out_x
        self._st[:] = self._out_st
        return self._x[:n]
