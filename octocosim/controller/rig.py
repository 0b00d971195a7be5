"""The arm's co-simulation FMU on a test rig: stepped at the control step, with a tip force input.

The paper verifies its controller on the real arm (Section 5); here the
checks (:mod:`octocosim.controller.torque_chirp`,
:mod:`octocosim.controller.tip_stiffness`) run on the arm FMU mounted in
:class:`ArmRig`, with the controller in Python, some joints optionally
blocked by their own stiffened joint-limit stops.  :class:`TorqueDrive` is
the controller with a settable desired torque (the impedance law bypassed).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ArmRig", "TorqueDrive"]


class ArmRig:
    """The arm's co-simulation FMU stepped at the control step, with a tip force input.

    Parameters
    ----------
    arm : octocosim.Arm
    h : float
        Communication (and control) step, s.
    q0 : array, optional
        Initial configuration, at rest.
    blocked : sequence of int
        Joints (0-based) held at their ``q0`` by setting ``q_min = q_max``.
    stop_factor : float
        The blocked joints' stops are made this many times stiffer than the
        arm's (``torque_limit / LIMIT_DEFLECTION``) by raising their
        ``torque_limit`` in the FMU, which also sets their stiffness; the
        controller still saturates the command at the real limit, so the
        motor is unchanged.  1 keeps the arm's own compliant stop.
    fmi_version : {2, 3}
    parameters : dict, optional
        FMU parameter start values that differ from `arm`'s (e.g.
        ``{"coulomb[1]": 0.0}`` for a diagnostic run without Coulomb friction).
    """

    def __init__(self, arm, h: float = 0.001, q0=None, blocked=(), stop_factor: float = 1.0, fmi_version: int = 2,
                 parameters=None):
        from ..fmu.instance import FMUInstance
        from ..fmu.packaging import build_fmu

        self.arm, self.n, self.h = arm, arm.n, float(h)
        model = arm.ode_model()
        q0 = np.zeros(self.n) if q0 is None else np.asarray(q0, float)
        start = {v.name: v.start for v in model.parameters}
        start.update({f"q[{i + 1}]": float(q) for i, q in enumerate(q0)})
        for j in blocked:
            start[f"q_min[{j + 1}]"] = start[f"q_max[{j + 1}]"] = float(q0[j])
            start[f"torque_limit[{j + 1}]"] *= stop_factor
        start.update(parameters or {})
        self.fmu = FMUInstance(build_fmu(model, fmi_version, "cs"), "cs", start,
                               [v.name for v in model.inputs], [v.name for v in model.outputs],
                               instance_name=model.name)
        o = self.fmu.output_names
        n = self.n
        self._y = {k: slice(o.index(f"{k}[1]"), o.index(f"{k}[1]") + n) for k in ("angle", "rate", "torque")}
        self._tip = [o.index(f"point[{n}].{c}") for c in "xy"]
        self._tip_v = [o.index(f"point_velocity[{n}].{c}") for c in "xy"]
        i = self.fmu.input_names
        self._f = [i.index(f"f_contact[{n}].{c}") for c in "xy"]
        self._p = [i.index(f"p_contact[{n}].{c}") for c in "xy"]
        self.t = 0.0

    q = property(lambda self: self.fmu.outputs[self._y["angle"]].copy(), doc="joint angles, rad")
    qd = property(lambda self: self.fmu.outputs[self._y["rate"]].copy(), doc="joint rates, rad/s")
    torque = property(lambda self: self.fmu.outputs[self._y["torque"]].copy(), doc="torque sensors, N.m")
    tip = property(lambda self: self.fmu.outputs[self._tip].copy(), doc="tip point, m")
    tip_velocity = property(lambda self: self.fmu.outputs[self._tip_v].copy(), doc="tip velocity, m/s")

    def step(self, tau_cmd, f_tip=(0.0, 0.0)) -> None:
        """Hold `tau_cmd` and a world force `f_tip` (N) at the current tip point for one step.

        Parameters
        ----------
        tau_cmd : array_like, shape (n,)
            Motor commands, N.m.
        f_tip : (fx, fy)
            World force on the tip, N, applied at the tip point of the step's start.
        """
        u = self.fmu.inputs
        u[: self.n] = tau_cmd
        u[self._f] = f_tip
        u[self._p] = self.fmu.outputs[self._tip]
        self.fmu.write_inputs()
        self.fmu.do_step(self.h)
        self.t += self.h

    def free(self) -> None:
        """Free the FMU instance (leaving a ``with`` block does it)."""
        self.fmu.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


class TorqueDrive:
    """The law of :class:`~octocosim.controller.impedance.JointImpedanceController`, with a settable desired torque.

    ``tau_override`` replaces the impedance law's desired torque wherever it
    is finite (NaN keeps the law); the torque PID that follows is the
    controller's (:func:`~octocosim.controller.impedance.controller_function`), written
    again in numpy: anti-windup clip of the integral, backward-difference
    derivative, output saturation.  Without an override it returns what
    the controller returns (the tests hold it to that).

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its inverse dynamics give the feed-forward.
    gains : octocosim.controller.impedance.ImpedanceGains
    dt : float
        Control period, s.
    feed_forward : bool
        Add the computed torque of the reference motion.

    Examples
    --------
    >>> from octocosim.controller.impedance import impedance_gains
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(2)
    >>> c = TorqueDrive(arm, impedance_gains(arm), 0.001, feed_forward=False)
    >>> z = np.zeros(2)
    >>> c(z, z, z, z, z, z, tau_override=[0.1, np.nan]).round(4).tolist()   # (1 + kp + ki dt) 0.1
    [1.2, 0.0]
    """

    def __init__(self, arm, gains, dt: float, feed_forward: bool = True):
        self.arm, self.gains, self.dt, self.feed_forward = arm, gains, float(dt), feed_forward
        self.reset()

    def reset(self) -> None:
        """Forget the torque loop's integral and previous error, and the last desired torque."""
        n = self.arm.n
        self.integral, self.prev_error, self.tau_des = np.zeros(n), np.zeros(n), np.zeros(n)

    def __call__(self, q, qd, tau_meas, q_ref, qd_ref, qdd_ref, tau_override=None) -> np.ndarray:
        g = self.gains
        tau = g.stiffness * (np.asarray(q_ref) - q) + g.damping * (np.asarray(qd_ref) - qd)
        if self.feed_forward:
            tau = tau + self.arm.inverse_dynamics(q_ref, qd_ref, qdd_ref)
        if tau_override is not None:
            over = np.asarray(tau_override, dtype=float)
            tau = np.where(np.isfinite(over), over, tau)
        self.tau_des = tau
        err = tau - tau_meas
        lim = g.torque_limit
        wind = lim / max(g.torque_ki, 1e-12)
        self.integral = np.clip(self.integral + err * self.dt, -wind, wind)
        cmd = tau + g.torque_kp * err + g.torque_ki * self.integral + g.torque_kd * (err - self.prev_error) / self.dt
        self.prev_error = err
        return np.clip(cmd, -lim, lim)


# ---- torque chirp (Figure 10) ------------------------------------------------------------------
