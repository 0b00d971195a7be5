"""The impedance checks (paper Section 5, Figure 11): static tip stiffness and a force step, on the arm FMU.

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

:mod:`octocosim.controller.checks` runs them as ``octocosim check impedance``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .impedance import JointImpedanceController
from .rig import ArmRig

__all__ = ["StiffnessResult", "static_stiffness", "StepResult", "impedance_step", "fit_second_order",
           "second_order_step"]


def _tip_mass(arm, q0, direction) -> float:
    """Effective mass (kg) of the tip along `direction`: ``1 / (d^T J M^-1 J^T d)``."""
    n = arm.n
    tip = arm.link_points(q0)[n]
    J = arm.point_jacobian(q0, n, tip)
    d = np.asarray(direction, float)
    return float(1.0 / (d @ J @ np.linalg.solve(arm.mass_matrix(q0), J.T) @ d))


@dataclass
class StiffnessResult:
    """Force against displacement of the tip pushed by a rigid probe, up then down.

    Parameters
    ----------
    target : float
        Static tip stiffness of the linear closed-loop model, N/m.
    displacement : ndarray
        Tip displacement at each hold (averaged over its end), m.
    force : ndarray
        Probe force on the tip at each hold, N.
    rising : ndarray of bool
        True where the hold was reached moving up, False moving down.
    t : ndarray
        Time of every step of the record, s.
    trace_displacement : ndarray
        Tip displacement at every step, m.
    trace_force : ndarray
        Probe force at every step, N.
    """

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
    (:func:`~octocosim.controller.linear_models.static_tip_stiffness`): for one link,
    ``K / L**2``.  The probe pushes along a fixed world direction, so for a
    link of length L the force grows as ``tan`` of the angle: the fitted
    slope over ``+-span`` exceeds the tangent stiffness by about
    ``(span / L)**2 / 2`` (0.5 % for 10 mm on 0.1 m).

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm, held straight (``q = 0``) by its controller.
    gains : octocosim.controller.impedance.ImpedanceGains
        The controller's gains.
    span : float
        Largest probe displacement either way, m.
    levels : int
        Probe positions from ``-span`` to ``span``.
    move : float
        Time to move between positions, s.
    hold : float
        Time held at each position, s.
    average : float
        Final part of each hold that is averaged, s.
    h : float
        Communication step and control period, s.
    probe_ratio : float
        Probe stiffness over the target stiffness.
    fmi_version : {2, 3}
        FMI version of the arm FMU.
    parameters : dict, optional
        Parameter values set on the arm FMU, by name (see :class:`~octocosim.controller.rig.ArmRig`).
    """
    from .linear_models import static_tip_stiffness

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

    Parameters
    ----------
    t : array_like
        Times since the step, s.
    gain : float
        Final value.
    wn : float
        Natural frequency, rad/s.
    zeta : float
        Damping ratio.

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

    Parameters
    ----------
    t : array_like
        Times since the step, s.
    y : array_like
        The response at `t`; its last tenth is taken as the first guess of the final value.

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
    """Response of one joint's tip to a force step, and the fitted second-order model.

    Parameters
    ----------
    joint : int
        The joint, 0-based.
    t : ndarray
        Times since the step, s.
    displacement : ndarray
        Tip displacement along the force on the FMU, m.
    model_displacement : ndarray
        The same from the discrete linear closed-loop model, m.
    wn_target, zeta_target : float
        ``sqrt(K / M)`` (rad/s) and ``B / (2 sqrt(K M))`` of the joint's target impedance.
    gain, wn, zeta : float
        The fit to `displacement` (:func:`fit_second_order`): final value (m), natural frequency
        (rad/s) and damping ratio.
    """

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

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm, straight.
    gains : octocosim.controller.impedance.ImpedanceGains
        The controller's gains.
    force : float, optional
        Step force, N.
    duration : float
        Length of the record, s.
    h : float
        Communication step and control period, s.
    friction : {'viscous', 'tangent'}
        Friction of the linear model (see :func:`~octocosim.controller.linear_models.linearise_plant`).
    fmi_version : {2, 3}
        FMI version of the arm FMU.
    parameters : dict, optional
        Parameter values set on the arm FMU, by name (see :class:`~octocosim.controller.rig.ArmRig`).
    """
    from .linear_models import closed_loop, impedance_parameters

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
