"""Simulated controller experiments on the arm FMU, with their linear-model predictions.

The paper verifies its controller twice (Section 5): a joint tracks a 1 N.m
torque chirp (Figure 10) and a single link presents a 20 N/m spring at its
tip (Figure 11).  Here both run on the arm's co-simulation FMU, stepped by
:class:`~octocosim.master.FMUInstance` at the control step with the
controller in Python, and are compared with :mod:`octocosim.linear`:

* :func:`torque_chirp`: the tested joint is **blocked**: held at its angle
  by its own joint-limit stop with ``q_min = q_max``, made 100 times
  stiffer than the arm's (see :class:`ArmRig`), so its torque sensor reads
  the torque delivered against the obstacle.  A free link would be flung to
  its limits by 1 N.m at low frequency.  Its desired torque is the chirp
  (the impedance law bypassed, :class:`TorqueDrive`); the other joints keep
  their impedance.  On the arm's own, compliant stop the joint moves a
  little and the regularised Coulomb friction shows (``stop_factor=1``).
  Gain and phase against frequency come from least-squares sinusoid fits
  over windows of a few chirp cycles (:func:`chirp_response`).
* :func:`static_stiffness`: a **rigid probe** with prescribed motion pushes
  the tip through a staircase of displacements at right angles to the
  straight arm.  It is a two-sided, stiff spring-damper (100 times the
  expected tip stiffness, critically damped for the tip's effective mass)
  between the probe and the tip, computed in Python from the FMU's tip
  outputs and fed back as the ``f_contact``/``p_contact`` inputs of the last
  link: exact force measurement, no object model needed, and stable when
  explicitly coupled at 1 ms (``k h**2 / m`` of order 1e-2).  Displacement is
  measured at the tip itself, so the probe's compliance does not bias the
  fitted stiffness.
* :func:`impedance_step`: a force step at the tip of one joint (the others
  blocked); natural frequency and damping ratio fitted to the response.

:mod:`octocosim.checks` runs them as ``octocosim check {impedance,torque}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .control import JointImpedanceController, impedance_gains

__all__ = ["ArmRig", "TorqueDrive", "chirp_signal", "chirp_response", "normalised_to_hz", "ChirpResult",
           "torque_chirp", "deliverable_amplitude", "StiffnessResult", "static_stiffness", "StepResult", "impedance_step",
           "fit_second_order", "second_order_step"]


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
        from .fmu import build_fmu
        from .master import FMUInstance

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
        """Hold `tau_cmd` and a world force `f_tip` (N) at the current tip point for one step."""
        u = self.fmu.inputs
        u[: self.n] = tau_cmd
        u[self._f] = f_tip
        u[self._p] = self.fmu.outputs[self._tip]
        self.fmu.write_inputs()
        self.fmu.do_step(self.h)
        self.t += self.h

    def free(self) -> None:
        self.fmu.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


class TorqueDrive:
    """The law of :class:`~octocosim.control.JointImpedanceController`, with a settable desired torque.

    ``tau_override`` replaces the impedance law's desired torque wherever it
    is finite (NaN keeps the law); the torque PID that follows is the
    controller's (:func:`~octocosim.control.controller_function`), written
    again in numpy: anti-windup clip of the integral, backward-difference
    derivative, output saturation.  Without an override it returns what
    the controller returns (the tests hold it to that).

    Examples
    --------
    >>> from octocosim.arm import example_arm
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

def normalised_to_hz(normalised: float, sample_rate: float) -> float:
    """Frequency in Hz of a normalised frequency in cycles per sample.

    Examples
    --------
    >>> normalised_to_hz(0.05, 1000.0)
    50.0
    """
    return float(normalised) * float(sample_rate)


def chirp_signal(t, amplitude: float, f_top: float, duration: float):
    """Linear chirp ``A sin(phi(t))`` from 0 Hz to `f_top` over `duration`; returns (signal, phase, frequency).

    Examples
    --------
    >>> u, phi, f = chirp_signal(np.array([0.0, 1.0, 2.0]), 1.0, 4.0, 2.0)
    >>> f.tolist(), round(float(phi[-1] / (2 * np.pi)), 9)
    ([0.0, 2.0, 4.0], 4.0)
    """
    t = np.asarray(t, dtype=float)
    phase = np.pi * f_top * t ** 2 / duration
    return amplitude * np.sin(phase), phase, f_top * t / duration


def chirp_response(phase, u, y, cycles: float = 4.0):
    """Gain and phase of `y` against `u` from a chirp of known `phase` (rad).

    Each window of `cycles` chirp cycles is fitted by least squares with
    ``a sin(phase) + b cos(phase) + c`` for both signals; the ratio of the
    phasors ``a + j b`` is the frequency response at the window's mean
    instantaneous frequency (returned as its index range midpoint).

    Returns
    -------
    mid : ndarray of int
        Sample index at each window's centre (look up the frequency there).
    response : ndarray of complex
        ``Y / U`` per window.

    Examples
    --------
    >>> t = np.arange(0, 4, 1e-3)
    >>> u, phi, f = chirp_signal(t, 1.0, 10.0, 4.0)
    >>> y = 0.5 * np.sin(phi - 0.3)
    >>> mid, r = chirp_response(phi, u, y)
    >>> bool(np.allclose(np.abs(r), 0.5) and np.allclose(np.angle(r), -0.3))
    True
    """
    phase, u, y = (np.asarray(a, dtype=float) for a in (phase, u, y))
    edges = np.searchsorted(phase, np.arange(0.0, phase[-1], 2 * np.pi * cycles))
    edges = np.append(edges, len(phase))
    mids, out = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 8 or (phase[b - 1] - phase[a]) < 2 * np.pi * cycles * 0.99:
            continue
        X = np.column_stack([np.sin(phase[a:b]), np.cos(phase[a:b]), np.ones(b - a)])
        cu, cy = (np.linalg.lstsq(X, s[a:b], rcond=None)[0] for s in (u, y))
        out.append(complex(cy[0], cy[1]) / complex(cu[0], cu[1]))
        mids.append((a + b) // 2)
    return np.array(mids, dtype=int), np.array(out)


@dataclass
class ChirpResult:
    """A torque chirp: the record, the measured and modelled response, and the check."""

    joint: int
    amplitude: float
    f_top: float
    t: np.ndarray
    tau_des: np.ndarray
    tau_meas: np.ndarray
    tau_cmd: np.ndarray
    freq: np.ndarray  # Hz, at the analysis windows
    measured: np.ndarray  # complex
    model: np.ndarray  # complex, python-control frequency_response
    cmd_peak_model: float  # N.m, largest command the linear model asks for over the sweep
    torque_limit: float

    @property
    def gain_error(self) -> np.ndarray:
        """Relative error of the measured gain against the model's, per window."""
        return np.abs(self.measured) / np.abs(self.model) - 1.0

    @property
    def phase_lag_deg(self) -> float:
        """Measured phase lag at the top of the sweep (last window), degrees."""
        return float(-np.degrees(np.angle(self.measured[-1])))

    @property
    def model_phase_lag_deg(self) -> float:
        return float(-np.degrees(np.angle(self.model[-1])))


def _torque_model(arm, gains, joint: int, h: float, friction: str):
    from .linear import closed_loop

    stiff, damp = gains.stiffness.copy(), gains.damping.copy()
    stiff[joint] = damp[joint] = 0.0
    loop = closed_loop(arm, replace(gains, stiffness=stiff, damping=damp), dt=h, friction=friction,
                       blocked=(joint,), feed_forward=False)
    ins = [f"tau_ff[{joint + 1}]"]
    return loop[[f"torque[{joint + 1}]"], ins], loop[[f"tau_cmd[{joint + 1}]"], ins]


def deliverable_amplitude(arm, gains, joint: int, f_top: float, h: float = 0.001, margin: float = 0.8,
                          friction: str = "viscous") -> float:
    """Largest chirp amplitude (N.m) up to `f_top` whose modelled command stays under `margin` x the limit.

    The torque PID asks for more than the desired torque as the frequency
    rises (it makes up the motor's lag); beyond the motor's limit the loop
    saturates and no linear model applies.

    Examples
    --------
    >>> from octocosim.arm import example_arm
    >>> arm = example_arm(1)
    >>> round(deliverable_amplitude(arm, impedance_gains(arm), 0, 5.0), 2)
    1.33
    """
    _, cmd = _torque_model(arm, gains, joint, h, friction)
    w = 2 * np.pi * np.linspace(0.0, f_top, 200)
    peak = float(np.abs(np.asarray(cmd.frequency_response(w).complex)).max())
    return margin * float(gains.torque_limit[joint]) / peak


def torque_chirp(arm, gains=None, joint: int = 0, amplitude: float = 1.0, f_top: float = 5.0,
                 duration: float = 20.0, h: float = 0.001, cycles: float = 4.0, friction: str = "viscous",
                 f_min: float | None = None, stop_factor: float = 100.0, fmi_version: int = 2,
                 parameters=None) -> ChirpResult:
    """Closed-loop torque tracking of a chirp by one blocked joint (the paper's Figure 10).

    Parameters
    ----------
    arm : octocosim.Arm
    gains : ImpedanceGains, optional
        Default :func:`~octocosim.control.impedance_gains` of `arm`.
    joint : int
        Joint under test, 0-based; it is blocked at 0 rad (see
        :class:`ArmRig`, `stop_factor`), the others hold 0 with their impedance.
    amplitude : float
        N.m.
    f_top : float
        Hz at the end of the linear sweep from 0 Hz (see
        :func:`normalised_to_hz` for normalised frequencies).
    duration : float
        s.
    cycles : float
        Chirp cycles per analysis window.
    f_min : float, optional
        Windows below this frequency (Hz) are dropped (default ``f_top / 20``).
    stop_factor : float
        Stiffening of the blocking stop (1: the arm's own, compliant stop,
        which lets the joint move a little, so friction shows).
    """
    gains = impedance_gains(arm) if gains is None else gains
    n = arm.n
    steps = int(round(duration / h))
    t = np.arange(steps) * h
    u, phase, freq = chirp_signal(t, amplitude, f_top, duration)
    ctl = TorqueDrive(arm, gains, h, feed_forward=True)
    zero = np.zeros(n)
    override = np.full(n, np.nan)
    rec = np.zeros((steps, 3))
    with ArmRig(arm, h, blocked=(joint,), stop_factor=stop_factor, fmi_version=fmi_version,
                parameters=parameters) as rig:
        for k in range(steps):
            override[joint] = u[k]
            tau_meas = rig.torque
            cmd = ctl(rig.q, rig.qd, tau_meas, zero, zero, zero, tau_override=override)
            rec[k] = tau_meas[joint], cmd[joint], ctl.tau_des[joint]
            rig.step(cmd)
    mid, resp = chirp_response(phase, u, rec[:, 0], cycles)
    f = freq[mid]
    keep = f >= (f_top / 20.0 if f_min is None else f_min)
    resp, f = resp[keep], f[keep]
    torque, cmd = _torque_model(arm, gains, joint, h, friction)
    w = 2 * np.pi * f
    model = np.asarray(torque.frequency_response(w).complex).ravel()
    wd = 2 * np.pi * np.linspace(0.0, f_top, 200)
    cmd_peak = float(amplitude * np.abs(np.asarray(cmd.frequency_response(wd).complex)).max())
    return ChirpResult(joint, amplitude, f_top, t, rec[:, 2], rec[:, 0], rec[:, 1], f, resp, model,
                       cmd_peak, float(gains.torque_limit[joint]))


# ---- target impedance (Figure 11) --------------------------------------------------------------

def _tip_mass(arm, q0, direction) -> float:
    """Effective mass (kg) of the tip along `direction`: ``1 / (d^T J M^-1 J^T d)``."""
    n = arm.n
    tip = arm.link_points(q0)[n]
    J = arm.point_jacobian(q0, n, tip)
    d = np.asarray(direction, float)
    return float(1.0 / (d @ J @ np.linalg.solve(arm.mass_matrix(q0), J.T) @ d))


@dataclass
class StiffnessResult:
    """Force against displacement of the tip pushed by a rigid probe, up then down."""

    target: float  # N/m, from the linear closed-loop model
    displacement: np.ndarray  # m, tip displacement at each hold
    force: np.ndarray  # N, probe force on the tip at each hold
    rising: np.ndarray  # bool, the hold was reached moving up (else down)
    t: np.ndarray = field(repr=False)
    trace_displacement: np.ndarray = field(repr=False)
    trace_force: np.ndarray = field(repr=False)

    @property
    def fitted(self) -> float:
        """Least-squares slope of force against displacement over all holds, N/m."""
        return float(np.polyfit(self.displacement, self.force, 1)[0])

    @property
    def error(self) -> float:
        return self.fitted / self.target - 1.0

    @property
    def hysteresis(self) -> float:
        """Half the mean force difference (N) between rising and falling holds at the same level."""
        up = self.force[self.rising][1:-1]
        down = self.force[~self.rising][::-1][1:]
        m = min(len(up), len(down))
        return float(np.mean(up[:m] - down[:m]) / 2.0) if m else 0.0


def static_stiffness(arm, gains, span: float = 0.01, levels: int = 9, move: float = 0.25, hold: float = 1.0,
                     average: float = 0.2, h: float = 0.001, probe_ratio: float = 100.0,
                     fmi_version: int = 2, parameters=None) -> StiffnessResult:
    """Push the straight arm's tip through displacements ``-span..span`` (m) and back, at right angles.

    The probe (see the module docstring) moves smoothly (half-cosine over
    `move` s) to each of `levels` positions rising, then back falling,
    holding `hold` s at each; the last `average` s of each hold are averaged.
    The target is the closed-loop linear model's static tip stiffness
    (:func:`~octocosim.linear.static_tip_stiffness`): for one link,
    ``K / L**2``.  The probe pushes along a fixed world direction, so for a
    link of length L the force grows as ``tan`` of the angle: the fitted
    slope over ``+-span`` exceeds the tangent stiffness by about
    ``(span / L)**2 / 2`` (0.5 % for 10 mm on 0.1 m).
    """
    from .linear import static_tip_stiffness

    n = arm.n
    q0 = np.zeros(n)
    heading = arm.base_pose[2]
    d = np.array([-np.sin(heading), np.cos(heading)])  # at right angles to the straight arm
    target = static_tip_stiffness(arm, gains, q0, d)
    kp = probe_ratio * target
    cp = 2.0 * np.sqrt(kp * _tip_mass(arm, q0, d))
    ctl = JointImpedanceController(arm, gains, h, feed_forward=True)
    zero = np.zeros(n)
    up = np.linspace(-span, span, levels)
    pts = np.concatenate([up, up[::-1][1:]])
    rising = np.arange(len(pts)) < levels
    n_move, n_hold, n_avg = (int(round(v / h)) for v in (move, hold, average))
    disp, force, trace = [], [], []
    s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n_move + 1) / n_move)
    with ArmRig(arm, h, q0, fmi_version=fmi_version, parameters=parameters) as rig:
        tip0 = rig.tip
        prev = 0.0
        for level in pts:
            path = np.concatenate([prev + (level - prev) * s, np.full(n_hold, level)])
            vel = np.gradient(path, h)
            acc = []
            for k, (x_p, v_p) in enumerate(zip(path, vel)):
                y = float((rig.tip - tip0) @ d)
                f = kp * (x_p - y) + cp * (v_p - float(rig.tip_velocity @ d))
                cmd = ctl(rig.q, rig.qd, rig.torque, zero, zero, zero)
                trace.append((rig.t, y, f))
                if k >= len(path) - n_avg:
                    acc.append((y, f))
                rig.step(cmd, f * d)
            mean = np.mean(acc, axis=0)
            disp.append(mean[0])
            force.append(mean[1])
            prev = level
    tr = np.array(trace)
    return StiffnessResult(target, np.array(disp), np.array(force), rising, tr[:, 0], tr[:, 1], tr[:, 2])


def second_order_step(t, gain: float, wn: float, zeta: float) -> np.ndarray:
    """Step response of ``gain wn**2 / (s**2 + 2 zeta wn s + wn**2)`` at times `t` >= 0.

    Examples
    --------
    >>> import control
    >>> t = np.linspace(0, 2, 201)
    >>> ref = control.step_response(control.tf([4.0], [1, 2 * 0.3 * 2, 4.0]), t).outputs
    >>> bool(np.allclose(second_order_step(t, 1.0, 2.0, 0.3), ref))
    True
    """
    t = np.asarray(t, dtype=float)
    z = zeta if abs(zeta - 1.0) > 1e-6 else 1.0 + 1e-6  # the formula is singular at exactly zeta = 1
    root = np.emath.sqrt(z * z - 1.0)
    s1, s2 = wn * (-z + root), wn * (-z - root)
    y = 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)
    return gain * np.real(y)


def fit_second_order(t, y) -> tuple[float, float, float]:
    """Least-squares ``(gain, wn, zeta)`` of a second-order step response.

    Examples
    --------
    >>> t = np.linspace(0, 3, 600)
    >>> [round(v, 4) for v in fit_second_order(t, second_order_step(t, 0.01, 13.7, 1.0))]
    [0.01, 13.7, 1.0]
    """
    from scipy.optimize import least_squares

    t, y = np.asarray(t, float), np.asarray(y, float)
    gain0 = float(np.mean(y[-max(len(y) // 10, 1):]))
    # initial wn from the time to reach 63 % of the final value
    t63 = float(t[np.argmax(np.abs(y) >= 0.63 * abs(gain0))]) or t[1]
    x0 = [gain0, 2.0 / t63, 0.8]

    def res(x):
        return (second_order_step(t, *x) - y) / abs(gain0)

    sol = least_squares(res, x0, bounds=([-np.inf, 1e-6, 1e-3], [np.inf, np.inf, 20.0]), xtol=1e-12, ftol=1e-12)
    return tuple(float(v) for v in sol.x)


@dataclass
class StepResult:
    """Response of one joint's tip to a force step, and the fitted second-order model."""

    joint: int
    t: np.ndarray
    displacement: np.ndarray
    model_displacement: np.ndarray
    wn_target: float
    zeta_target: float
    gain: float
    wn: float
    zeta: float

    @property
    def wn_error(self) -> float:
        return self.wn / self.wn_target - 1.0

    @property
    def zeta_error(self) -> float:
        return self.zeta / self.zeta_target - 1.0


def impedance_step(arm, gains, force: float | None = None, duration: float = 1.5, h: float = 0.001,
                   friction: str = "viscous", fmi_version: int = 2, parameters=None) -> StepResult:
    """A force step at the tip of the last joint, the other joints blocked.

    The tip of the straight arm is pushed at right angles by `force` (N;
    default: what the target stiffness turns into 10 mm).  The last joint
    then is a single degree of freedom with the target impedance
    ``M s**2 + B s + K`` (M the link's inertia about its joint), whose
    natural frequency ``sqrt(K / M)`` and damping ratio
    ``B / (2 sqrt(K M))`` are compared with a second-order fit.
    """
    from .linear import closed_loop, impedance_parameters

    n = arm.n
    j = n - 1
    q0 = np.zeros(n)
    heading = arm.base_pose[2]
    d = np.array([-np.sin(heading), np.cos(heading)])
    m, b, k = impedance_parameters(gains, j)
    lever = float(arm.spec.links[-1].length)
    force = 0.01 * k / lever ** 2 if force is None else float(force)
    blocked = tuple(range(n - 1))
    ctl = JointImpedanceController(arm, gains, h, feed_forward=True)
    zero = np.zeros(n)
    steps = int(round(duration / h))
    y = np.zeros(steps)
    with ArmRig(arm, h, q0, blocked=blocked, fmi_version=fmi_version, parameters=parameters) as rig:
        tip0 = rig.tip
        for i in range(steps):
            rig.step(ctl(rig.q, rig.qd, rig.torque, zero, zero, zero), force * d)
            y[i] = (rig.tip - tip0) @ d
    t = (np.arange(steps) + 1) * h  # y[i] is read after step i, the force having acted since t = 0
    gain, wn, zeta = fit_second_order(t, y)
    import control

    sys = closed_loop(arm, gains, q0, dt=h, friction=friction, blocked=blocked)[["tip_x", "tip_y"],
                                                                                ["f_tip_x", "f_tip_y"]]
    tm = np.arange(steps + 1) * h
    model = control.forced_response(sys, tm, np.outer(force * d, np.ones(steps + 1))).outputs
    model = d @ np.asarray(model)[:, 1:]
    return StepResult(j, t, y, model, float(np.sqrt(k / m)), float(b / (2 * np.sqrt(k * m))), gain, wn, zeta)
