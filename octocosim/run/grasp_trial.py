"""A planned grasp closed on the FMUs and loaded until the object slips.

:func:`hold_test` starts a fresh coupled simulation with the arm straight
at the scenario's first base pose and the object where the exploration left
it, runs the control loop (:class:`~octocosim.run.loop.ControlLoop`) with a
:class:`~octocosim.grasp.grasp_schedule.GraspSchedule` in place of the
Octograsp sequence, and, once the grasp holds, ramps an external force on
the object's centroid through the object FMU's ``disturbance.fx/fy``
inputs (:class:`DisturbanceRamp`, an observer of the loop).  The object
*slips* when it has moved more than ``slip_distance`` or turned more than
``slip_turn`` from where the disturbance found it; the force held is the
ramp's value at the last period before that.  The table's friction on the
object (``mu m g``) holds part of it in any case; :func:`table_hold` gives
that part for comparison.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DisturbanceRamp", "HoldResult", "SolverSwitch", "StiffnessRamp", "NoDetection", "hold_test",
           "table_hold"]


class NoDetection:
    """The detector signal of a grasp: none (links stop on contact through their joint springs)."""

    def measure(self, q, qd, tau):
        """No errors: nothing is detected during a grasp.

        Parameters
        ----------
        q, qd, tau : ndarray
            The measured joint angles, rates and torques (unused).
        """
        return None

    def restart(self, q, qd, tau, controller_state) -> None:
        """Nothing to restart.

        Parameters
        ----------
        q, qd, tau : ndarray
            The measured state (unused).
        controller_state : ndarray
            The controller's state (unused).
        """

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        """Nothing to predict.

        Parameters
        ----------
        q_ref, qd_ref, qdd_ref : ndarray
            The references (unused).
        sweeping : bool
            Whether a sweep runs (never, in a grasp).
        """


@dataclass
class HoldResult:
    """What one disturbance test measured.

    Parameters
    ----------
    direction : float
        Direction of the disturbance force in the world frame, rad.
    held : float
        The largest force held within the slip bounds, N.
    reason : str
        ``'translation'``, ``'rotation'`` (which bound ended it) or ``'limit'`` (the ramp reached its
        largest force without a slip).
    displacement, turn : float
        The object's motion from the start of the disturbance when it ended, m and rad.
    grip_offset, grip_turn : float
        How far the approach and the squeeze moved the object before the disturbance, m and rad.
    contact_forces : ndarray, shape (n, 2)
        Each link's contact force on the object at the last period held, world frame, N.
    hold_pose : ndarray, shape (3,)
        The object's pose when the disturbance started.
    q_held : ndarray, shape (n,)
        The arm's configuration when the disturbance started, rad.
    trace : dict of ndarray
        ``t``, ``force``, ``displacement``, ``turn`` every 10 ms of the ramp.
    sim_time, wall_time : float
        Simulated and wall-clock seconds of the test.
    hold_frequency : float
        The joints' natural frequency during the push, rad/s (below ``grasp.hold_frequency`` where
        :class:`StiffnessRamp` backed off).
    rhs_evaluations : int
        Right-hand sides of the coupled ODE the model-exchange solver evaluated (0 for other couplings).
    drift_speed, drift_rate : float
        The object's speed (m/s) and turn rate (rad/s) over the 0.2 s before the push: near zero for a
        grasp at rest, where the force held means what the prediction means.
    object_freedoms : int
        How many of the object's motions the hold's integral singled out (the projector's rank: 3 for
        a wrap that sees translation and turn, fewer where the contacts cannot; the joint count when
        every joint's error is integrated alike).
    stopped_joints : int
        How many joints the close stopped on contact (``grasp.stop_force``).
    """

    direction: float
    held: float
    reason: str
    displacement: float
    turn: float
    grip_offset: float
    grip_turn: float
    contact_forces: np.ndarray
    hold_pose: np.ndarray
    q_held: np.ndarray
    trace: dict = field(default_factory=dict, repr=False)
    sim_time: float = 0.0
    wall_time: float = 0.0
    hold_frequency: float = float("nan")
    rhs_evaluations: int = 0
    drift_speed: float = 0.0
    drift_rate: float = 0.0
    object_freedoms: int = 0
    stopped_joints: int = 0

    @property
    def contact_links(self) -> list[int]:
        """Links (1-based) pressing on the object at the last period held."""
        return [int(i) + 1 for i in np.nonzero(np.hypot(*self.contact_forces.T) > 1e-3)[0]]

    def to_dict(self) -> dict:
        """A JSON-ready summary (no trace)."""
        return {"direction_rad": self.direction, "held_N": self.held, "reason": self.reason,
                "displacement_m": self.displacement, "turn_rad": self.turn, "grip_offset_m": self.grip_offset,
                "grip_turn_rad": self.grip_turn, "hold_frequency_rad_s": self.hold_frequency,
                "contact_links": self.contact_links,
                "contact_forces_N": self.contact_forces.tolist(), "sim_time_s": self.sim_time,
                "wall_time_s": self.wall_time, "rhs_evaluations": self.rhs_evaluations,
                "drift_speed_m_s": self.drift_speed, "drift_rate_rad_s": self.drift_rate,
                "object_freedoms": self.object_freedoms, "stopped_joints": self.stopped_joints}


class StiffnessRamp:
    """Observer: the grasp's joint stiffness raised once the arm has closed, backed off where it rings.

    From `t_start` every joint's natural frequency rises linearly from `low`
    to `frequency` over `rise` seconds (:func:`~octocosim.grasp.grasp_schedule.hold_gains`
    at the planned configuration).  Until `t_hold`, when the push begins, a
    motor saturated for `window` seconds is taken as the loop ringing: the
    frequency drops to 0.6 times its value (not below `low`) and stays
    there.  A fixed 25 rad/s was calm on the paper's cuboid and square but
    whipped a wrapped triangle of the placement study; during the push a
    saturated motor is what the test measures, so it is not watched then.

    Parameters
    ----------
    controller : octocosim.controller.impedance.JointImpedanceController
        The loop's controller, on the exploration's gains until `t_start`.
    gains : octocosim.controller.impedance.ImpedanceGains
        The hold gains at `frequency` (:func:`~octocosim.grasp.grasp_schedule.hold_gains`).
    frequency : float
        The frequency aimed at, rad/s.
    t_start, t_hold : float
        When the rise begins, and when the push begins, s.
    low : float
        Where the rise begins, rad/s.
    rise : float
        Duration of the rise, s.
    window : float
        Saturation that counts as ringing, s.
    """

    def __init__(self, controller, gains, frequency: float, t_start: float, t_hold: float,
                 low: float = 12.0, rise: float = 0.5, window: float = 0.02):
        self.controller, self.limit, self.gains = controller, controller.gains.torque_limit, gains
        self.target, self.t_start, self.t_hold = float(frequency), float(t_start), float(t_hold)
        self.low, self.rise, self.window = min(float(low), self.target), float(rise), float(window)
        self.frequency = None
        self.backed_off = False
        self._saturated_since = None

    def _set(self, w: float) -> None:
        from ..controller.impedance import ImpedanceGains

        # K scales with the frequency squared and B with the frequency (hold_gains)
        g, r = self.gains, w / self.target
        self.controller.set_gains(ImpedanceGains(r * r * g.stiffness, r * g.damping, g.inertia, g.torque_kp,
                                                 g.torque_ki, g.torque_kd, g.torque_limit))
        self.frequency = w

    def observe(self, period, loop) -> None:
        """Raise the stiffness, or back it off once.

        Parameters
        ----------
        period : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop (unused).
        """
        t = period.t
        if t < self.t_start:
            return
        if self.frequency is None:
            self._set(self.low)
        if t < self.t_hold and np.any(np.abs(period.cmd) >= 0.999 * self.limit):
            self._saturated_since = t if self._saturated_since is None else self._saturated_since
            if not self.backed_off and t - self._saturated_since >= self.window:
                self._set(max(self.low, 0.6 * self.frequency))
                self.backed_off = True
        else:
            self._saturated_since = None
        if not self.backed_off:
            w = self.low + min((t - self.t_start) / self.rise, 1.0) * (self.target - self.low)
            if abs(w - self.frequency) > 0.5 or (w == self.target and self.frequency != w):
                self._set(w)


class SolverSwitch:
    """Observer: the model-exchange solver changed once, at a set time.

    Parameters
    ----------
    sim : octocosim.cosim.model_exchange.ModelExchangeSimulation
        The simulation.
    t_switch : float
        When, s.
    method : str
        The solver from then on.
    """

    def __init__(self, sim, t_switch: float, method: str):
        self.sim, self.t_switch, self.method = sim, float(t_switch), method

    def observe(self, period, loop) -> None:
        """Switch once `t_switch` has passed.

        Parameters
        ----------
        period : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop (unused).
        """
        if period.t >= self.t_switch and self.sim.method != self.method:
            self.sim.method = self.method


class DisturbanceRamp:
    """Observer: ramps the disturbance force once the grasp holds, and watches for the slip.

    It also measures the object's speed over the last :attr:`DRIFT_WINDOW` before the push
    (:attr:`drift`): a grasp that is no equilibrium pushes the object on by itself, and the force
    "held" is then the ramp's value when that drift alone passes the slip bounds.

    Parameters
    ----------
    sim : CoSimulation or ModelExchangeSimulation
        The coupled FMUs; the object's ``disturbance.fx/fy`` inputs are set each period.
    layout : octocosim.physics.signals.ObjectLayout
        Where the object's pose and contact forces lie in its outputs.
    t_start : float
        Time the ramp starts, s.
    direction : float
        Direction of the force, world frame, rad.
    rate : float
        N/s.
    max_force : float
        The ramp stops growing here (and the test ends as ``'limit'``), N.
    slip_distance, slip_turn : float
        Motion from the start of the ramp that counts as a slip, m and rad.
    dwell : float
        How long the largest force is kept on before the test ends as ``'limit'``, s.
    """

    DRIFT_WINDOW = 0.2  # s

    def __init__(self, sim, layout, t_start: float, direction: float, rate: float, max_force: float,
                 slip_distance: float, slip_turn: float, dwell: float = 0.5):
        self.sim, self.layout = sim, layout
        self.dwell = float(dwell)
        self.t_start, self.rate, self.max_force = float(t_start), float(rate), float(max_force)
        self.unit = np.array([np.cos(direction), np.sin(direction)])
        self.slip_distance, self.slip_turn = float(slip_distance), float(slip_turn)
        names = sim.obj.input_names
        self._idx = [names.index("disturbance.fx"), names.index("disturbance.fy")]
        self.start_pose = None
        self._before = None
        self.drift = (0.0, 0.0)
        self.held, self.reason, self.done = 0.0, "", False
        self.motion = (0.0, 0.0)
        self.forces = None
        self._trace: list = []
        self._next_trace = self.t_start

    def observe(self, period, loop) -> None:
        """Set this period's force; end the test at a slip or at the largest force.

        Parameters
        ----------
        period : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop (unused).
        """
        lay = self.layout
        pose = period.object_outputs[lay.pose]
        if period.t < self.t_start:
            if period.t >= self.t_start - self.DRIFT_WINDOW and self._before is None:
                self._before = (period.t, pose.copy())
            return
        if self.start_pose is None:
            self.start_pose = pose.copy()
            if self._before is not None and period.t > self._before[0]:
                dt = period.t - self._before[0]
                self.drift = (float(np.hypot(*(pose[:2] - self._before[1][:2]))) / dt,
                              float(abs(pose[2] - self._before[1][2])) / dt)
        moved = float(np.hypot(*(pose[:2] - self.start_pose[:2])))
        turned = float(abs(pose[2] - self.start_pose[2]))
        force = min(self.rate * (period.t - self.t_start), self.max_force)
        if period.t >= self._next_trace:
            self._trace.append((period.t, force, moved, turned))
            self._next_trace += 0.01
        if moved > self.slip_distance or turned > self.slip_turn:
            self.reason = "translation" if moved > self.slip_distance else "rotation"
            self.done = True
        elif period.t >= self.t_start + self.max_force / self.rate + self.dwell:
            self.reason, self.done = "limit", True  # the largest force, held for the dwell without a slip
        if self.done:
            self.motion = (moved, turned)
            return
        self.held = force
        # the outputs are the forces on the links; the object feels their opposites
        self.forces = -period.object_outputs[lay.forces].reshape(-1, 2)
        self.sim.obj.inputs[self._idx] = force * self.unit

    @property
    def trace(self) -> dict:
        """The ramp every 10 ms: ``t``, ``force``, ``displacement``, ``turn``."""
        a = np.array(self._trace).reshape(-1, 4)
        return {"t": a[:, 0], "force": a[:, 1], "displacement": a[:, 2], "turn": a[:, 3]}


def table_hold(spec) -> float:
    """The force the table's friction alone holds the object against, ``mu m g`` (N).

    Parameters
    ----------
    spec : octocosim.files.object_file.ObjectSpec
        The object.

    Examples
    --------
    >>> from octocosim.files.object_file import ObjectSpec
    >>> spec = ObjectSpec.from_dict({"name": "sq", "mass": 0.2, "shape": {"kind": "square", "side": 0.1},
    ...                              "table": {"mu": 0.3}})
    >>> round(table_hold(spec), 4)
    0.5886
    """
    return float(spec.table.mu * spec.mass * spec.table.gravity)


def hold_test(scene, q_target, object_pose, direction: float, rate: float, max_force: float,
              settings, q_pre=None, preload=None, polygon=None) -> HoldResult:
    """Close the grasp `q_target` on the object at `object_pose`, then push it along `direction` until it slips.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The scenario's arm and object, with the coupling the grasp uses (``grasp.coupling``).
    q_target : array_like, shape (n,)
        The reference wrap (planned on the shrunk model), rad.
    object_pose : (x, y, heading)
        Where the object lies, m and rad.
    direction : float
        Direction of the disturbance force, world frame, rad.
    rate : float
        Ramp rate, N/s.
    max_force : float
        Largest force of the ramp, N.
    settings : octocosim.files.scenario.GraspConfig
        ``approach_time``, ``close_time``, ``settle_time``, ``hold_frequency``, ``hold_rate``, ``hold_internal``,
        ``slip_distance``, ``slip_turn`` (resolved: no ``auto``).
    q_pre : array_like, shape (n,), optional
        The pre-grasp the arm moves to first, rad.
    preload : array_like, shape (n,), optional
        Joint torques of the squeeze ramped in while settling, N.m.
    polygon : shapely Polygon, optional
        The shape the grasp was planned on, where the arm believes it lies: the hold integrates the
        object's rigid motion as the contacts with it show (``grasp.hold_internal`` of the rate for the
        rest); without it, every joint's error alike.

    Returns
    -------
    HoldResult
    """
    from ..controller.impedance import JointImpedanceController
    from ..grasp.detection import ObserverSignal
    from ..grasp.grasp_schedule import GraspSchedule, hold_gains, stop_torques
    from ..grasp.hold_integral import object_motion_projector
    from .loop import ControlLoop

    wall = time.perf_counter()
    q_target = np.asarray(q_target, float)
    # the exploration's gains move the arm (they are stable in every configuration the Octograsp
    # reaches); the stiffer hold gains take over, gradually, once it has closed on the object
    base_gains = scene.controller()[0].gains
    gains = hold_gains(scene.arm, q_target, base_gains, settings.hold_frequency)
    ctrl = JointImpedanceController(scene.arm, base_gains, scene.h, feed_forward=scene.scenario.controller.feed_forward)
    q0 = np.zeros(scene.n)
    sim = scene.simulation(scene.scenario.base_pose, q0, object_pose)
    try:
        if not hasattr(sim, "obj"):
            raise ValueError(f"grasp.coupling: the disturbance test needs the FMUs, not {scene.scenario.simulation.mode!r}")
        projector = None
        if polygon is not None:
            def projector(q_held):
                return object_motion_projector(scene.arm, q_held, polygon, gains.stiffness)
        stop = stop_torques(scene.arm, q_target, polygon, settings.stop_force) if settings.stop_force > 0 else None
        schedule = GraspSchedule(q0, q_target, settings.approach_time, settings.settle_time, settings.hold_rate,
                                 gains, scene.h, q_pre=q_pre, close_time=settings.close_time,
                                 preload=preload, projector=projector, internal=settings.hold_internal,
                                 stop_torque=stop)
        ramp = DisturbanceRamp(sim, scene.object_layout, schedule.hold_start, direction, rate, max_force,
                               settings.slip_distance, settings.slip_turn)
        stiffen = StiffnessRamp(ctrl, gains, settings.hold_frequency, schedule.approach_time, schedule.hold_start,
                                rise=0.5 * settings.settle_time)
        observers = [stiffen, ramp]
        if getattr(sim, "method", None) == "rosenbrock":
            # Dormand-Prince for the approach (a link meeting the object is a short stiff impact on positions,
            # which an explicit fifth-order method passes in fewer evaluations), Rosenbrock-W from the
            # settle on (sustained friction at many links, stiff on the rates)
            sim.method = "dopri5"
            observers.insert(0, SolverSwitch(sim, schedule.approach_time, "rosenbrock"))
        # with a stop, the momentum observer's errors: minus the external joint torques (it starts at the
        # first period, where the straight arm touches nothing, and no sweep ever restarts it)
        signal = (NoDetection() if stop is None else
                  ObserverSignal(scene.arm, scene.h, scene.scenario.detection.observer_gain))
        loop = ControlLoop(sim, scene.arm_layout, ctrl, signal, schedule, observers, compiled=False)
        while not ramp.done:
            loop.period()
        start = ramp.start_pose
        grip = start - np.asarray(object_pose, float)
        return HoldResult(float(direction), ramp.held, ramp.reason, ramp.motion[0], ramp.motion[1],
                          float(np.hypot(*grip[:2])), float(abs(grip[2])),
                          ramp.forces if ramp.forces is not None else np.zeros((scene.n, 2)), start,
                          schedule.q_held.copy(), ramp.trace, sim.t, time.perf_counter() - wall,
                          float(stiffen.frequency), int(getattr(sim, "n_rhs", 0)), *ramp.drift,
                          object_freedoms=schedule.projector_rank, stopped_joints=int(schedule.stopped.sum()))
    finally:
        scene.free(sim)
