"""The Octograsp sequence (paper Section 2): references for the joints, one joint at a time.

From an initial configuration the arm straightens, then sweeps one joint
at a time from the base outwards (paper Figure 2b, Figure 1b stages A-D):
each joint moves towards its limit until the detector
(:mod:`octocosim.grasp.detection`) sees contact, holds, and the next distal
joint moves.  After the tip joint the end configuration is recorded and the
arm unwinds.  Attempt ``k`` at a base position stops the base joint
``k * back_amount`` short of where the first attempt's base joint met the
object (the *multiple orientations* method); after the attempts at one
position the base moves to the next (the *multiple positions* method),
which the run carries out.

The state machine is typed: the arm is in one :class:`Phase` at a time, a
settle always leads to a :class:`Next` step, and the rules that choose it
(:mod:`octocosim.grasp.sequence_rules`, re-exported here) are small pure
functions, tested on their own.  The sequence sees only what the arm's own sensors give
(joint angles, and the detector's errors built from them and the joint
torques); it never looks at the object.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from ..controller.profiles import min_jerk, smooth_sweep
from .detection import ContactDetector
from .sequence_rules import Action, Ending, Event, Next, Phase, after_move, after_sweep, base_sweep_limit

if TYPE_CHECKING:
    from ..files.scenario import SequenceConfig

__all__ = ["Phase", "Event", "Ending", "Action", "Next", "Detection", "SweepRecord", "OctograspSequence",
           "after_move", "after_sweep", "base_sweep_limit"]


@dataclass
class Detection:
    """A contact declared by the detector.

    Parameters
    ----------
    t : float
        Time, s.
    position : int
        Base position, 0-based.
    attempt : int
        Attempt at that position, 0-based.
    joint : int
        The sweeping joint, 1-based.
    q : list of float
        Measured joint angles at the detection, rad.
    level : float
        The detector's largest error over its threshold at the detection (> 1).
    """

    t: float
    position: int
    attempt: int
    joint: int  # 1-based
    q: list[float]
    level: float  # the detector's largest error over threshold at detection (> 1)


@dataclass
class SweepRecord:
    """One joint's sweep: when it ran and how it ended.

    Parameters
    ----------
    position : int
        Base position, 0-based.
    attempt : int
        Attempt at that position, 0-based.
    joint : int
        The sweeping joint, 1-based.
    t_start : float
        Start time, s.
    t_end : float
        End time, s; nan while the sweep runs.
    ended_by : Ending
        How it ended (``Ending.RUNNING`` while it runs).
    q_end : float
        The joint's angle where the sweep ended, rad; nan while it runs.
    approach : bool
        The sweep is the gentle second approach after a contact stop (``sequence.approach_ratio``).
    """

    position: int
    attempt: int
    joint: int  # 1-based
    t_start: float
    t_end: float = float("nan")
    ended_by: Ending = Ending.RUNNING
    q_end: float = float("nan")
    approach: bool = False  # the gentle second approach after a contact stop (sequence.approach_ratio)


@dataclass
class _Move:
    kind: Phase
    t0: float
    duration: float = 0.0
    joint: int = -1
    q_from: Optional[np.ndarray] = None
    q_to: Optional[np.ndarray] = None
    profile: Optional[Callable] = None  # a sweep's smooth_sweep profile
    then: Optional[Next] = None  # a settle's next step
    direction: float = 1.0


@dataclass
class OctograspSequence:
    """State machine producing joint references for one base position at a time.

    Parameters
    ----------
    n : int
        Number of joints.
    config : octocosim.files.scenario.SequenceConfig
        The scenario's ``sequence`` section.
    detector : ContactDetector
        The threshold test fed with the detector signal's errors.
    sweep_limit : array
        Largest angle each joint sweeps to (rad).
    move_time : callable, optional
        ``move_time(q_from, q_to) -> seconds``: the shortest straighten or
        unwind move the arm can follow (e.g.
        :func:`octocosim.controller.profiles.move_time`, within its torque
        budget).  A move takes the longer of this and the time the joint
        speed allows.
    sweep_speed : array, optional
        Each joint's sweep speed (rad/s); default ``config.joint_speed`` for all.
    detections : list of Detection
        The contacts declared so far; a new sequence starts with none and appends to it.
    sweeps : list of SweepRecord
        The sweeps so far, likewise.
    position : int
        Current base position, 0-based (set by :meth:`start_position`).
    attempt : int
        Current attempt at that position, 0-based.
    event : Event or None
        What happened in the last period (set by :meth:`step`).
    abandon_without_contact : bool
        An attempt that detected no contact ends the base position (the run re-plans it).
    abandoned : bool
        The current base position ended so (set when it does).
    """

    n: int
    config: SequenceConfig
    detector: ContactDetector
    sweep_limit: np.ndarray
    move_time: Optional[Callable[[np.ndarray, np.ndarray], float]] = None
    sweep_speed: Optional[np.ndarray] = None
    detections: list[Detection] = field(default_factory=list)
    sweeps: list[SweepRecord] = field(default_factory=list)
    position: int = 0
    attempt: int = 0
    event: Optional[Event] = None
    abandon_without_contact: bool = False
    abandoned: bool = False

    def __post_init__(self):
        self.sweep_limit = np.asarray(self.sweep_limit, dtype=float)
        if auto := [k for k in ("ramp_time", "hold_preload", "unwind") if getattr(self.config, k) == "auto"]:
            raise ValueError(f"sequence fields {auto} are 'auto': resolve them for the arm first "
                             "(octocosim.run.defaults.resolve_defaults or chain_defaults)")
        self._base_contact: Optional[float] = None
        self._move: Optional[_Move] = None
        self._unwind_queue: list[int] = []
        self.q_ref = np.zeros(self.n)
        self._q_meas = np.zeros(self.n)
        self.qd_ref = np.zeros(self.n)
        self.qdd_ref = np.zeros(self.n)

    # -- phases -------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        """What the arm is doing now."""
        return self._move.kind if self._move else Phase.IDLE

    @property
    def moving_joint(self) -> int:
        """0-based index of the sweeping joint, -1 outside a sweep."""
        m = self._move
        return m.joint if m is not None and m.kind == Phase.SWEEP else -1

    @property
    def last_joint(self) -> int:
        """0-based index of the joint sweeping now or, between sweeps, swept last in this attempt (-1: none yet).

        Examples
        --------
        >>> from octocosim.files.scenario import SequenceConfig
        >>> from octocosim.run.defaults import chain_defaults
        >>> seq = OctograspSequence(2, SequenceConfig(ramp_time=0.05, **chain_defaults(2)),
        ...                         ContactDetector(np.full(2, 0.01)), sweep_limit=[1.0, 1.0])
        >>> seq.last_joint  # no sweep yet; tests/test_sequence.py follows it through an attempt
        -1
        """
        m = self._move
        if m is not None and m.kind == Phase.SWEEP:
            return m.joint
        rec = self.sweeps[-1] if self.sweeps else None
        return rec.joint - 1 if rec is not None and (rec.position, rec.attempt) == (self.position, self.attempt) else -1

    def start_position(self, t: float, q: np.ndarray, position: int) -> None:
        """Begin a base position: straighten from the measured configuration `q`.

        Parameters
        ----------
        t : float
            Time, s.
        q : array
            Measured joint angles.
        position : int
            0-based base position.
        """
        self._q_meas = np.array(q, dtype=float)
        self.position = position
        self.attempt = 0
        self.abandoned = False
        self._base_contact = None
        self.q_ref = np.array(q, dtype=float)
        self._start_joint_move(Phase.STRAIGHTEN, t, np.zeros(self.n))

    def _start_joint_move(self, kind: Phase, t: float, target: np.ndarray, speed: float | None = None) -> None:
        span = float(np.max(np.abs(target - self.q_ref))) if self.n else 0.0
        # A minimum-jerk move peaks at 1.875 times its mean speed.
        duration = max(1.875 * span / (speed or self.config.joint_speed), 0.3)
        if self.move_time is not None:
            duration = max(duration, float(self.move_time(self.q_ref, target)))
        self._move = _Move(kind, t, duration, q_from=self.q_ref.copy(), q_to=target.copy())

    def _start_settle(self, t: float, then: Next) -> None:
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0
        self._move = _Move(Phase.SETTLE, t, self.config.settle_time, then=then)

    def _start_sweep(self, t: float, joint: int, approach: bool = False) -> None:
        # The sweep starts where the joint really is: contact forces may have nudged a held joint.
        self.q_ref[joint] = self._q_meas[joint]
        limit = self.sweep_limit[joint]
        if joint == 0:
            limit = base_sweep_limit(limit, self.attempt, self._base_contact, self.config.back_amount)
        distance = limit - self.q_ref[joint]
        speed = self.config.joint_speed if self.sweep_speed is None else float(self.sweep_speed[joint])
        if approach:
            speed *= self.config.approach_ratio
        duration, profile = smooth_sweep(distance, speed, self.config.ramp_time)
        self._move = _Move(Phase.SWEEP, t, duration, joint=joint, q_from=self.q_ref.copy(), profile=profile,
                           direction=1.0 if distance >= 0 else -1.0)
        self.detector.reset()
        self.sweeps.append(SweepRecord(self.position, self.attempt, joint + 1, t, approach=approach))
        self.event = Event.SWEEP_STARTED

    # -- the step -------------------------------------------------------------
    def step(self, t: float, q: np.ndarray, q_model: np.ndarray | None = None,
             errors: np.ndarray | None = None):
        """References at time `t` given the measured joint angles `q`.

        Parameters
        ----------
        t : float
            Time, s.
        q : array
            Measured joint angles.
        q_model : array, optional
            The reference model's prediction of the angles at `t` (default:
            the previous reference, i.e. perfect tracking assumed); the
            detector's errors are then ``q_model - q``.
        errors : array, optional
            The detector signal's errors instead, one per joint, positive
            where a joint is held back from its free motion in the positive
            direction (e.g. minus the estimated external torque).

        Returns
        -------
        tuple of arrays
            ``(q_ref, qd_ref, qdd_ref)``.  :attr:`event` is set to the
            period's :class:`Event`, or None.
        """
        self.event = None
        self._q_meas = q
        m = self._move
        if m is None or m.kind == Phase.DONE:
            return self.q_ref, self.qd_ref, self.qdd_ref
        tl = t - m.t0
        if m.kind in (Phase.STRAIGHTEN, Phase.UNWIND):
            self.q_ref, self.qd_ref, self.qdd_ref = min_jerk(m.q_from, m.q_to, m.duration, tl)
            if tl >= m.duration:
                if m.kind == Phase.UNWIND and self._unwind_queue:
                    self._start_unwind_joint(t)
                else:
                    self._start_settle(t, after_move(m.kind))
        elif m.kind == Phase.SETTLE:
            if tl >= m.duration:
                self._after_settle(t, m.then)
        elif m.kind == Phase.SWEEP:
            self._sweep_period(t, tl, m, q, q_model, errors)
        return self.q_ref, self.qd_ref, self.qdd_ref

    def _sweep_period(self, t, tl, m: _Move, q, q_model, errors) -> None:
        j = m.joint
        errors = ((self.q_ref if q_model is None else q_model) - q if errors is None
                  else np.array(errors, dtype=float))  # a copy: the moving joint's entry is signed below
        errors[j] *= m.direction
        p, v, a = m.profile(tl)
        self.q_ref[j] = m.q_from[j] + p
        self.qd_ref[j] = v
        self.qdd_ref[j] = a
        rec = self.sweeps[-1]
        if self.detector.update(j, errors):
            self.detections.append(Detection(t, self.position, self.attempt, j + 1,
                                             [float(x) for x in q], self.detector.level))
            self.q_ref[j] = q[j]
            rec.ended_by = Ending.CONTACT
            if j == 0 and self.attempt == 0:
                self._base_contact = float(q[j])
            self._end_sweep(t, rec, q[j])
        elif tl >= m.duration:
            rec.ended_by = Ending.LIMIT
            self._end_sweep(t, rec, self.q_ref[j])

    def _end_sweep(self, t: float, rec: SweepRecord, q_end: float) -> None:
        rec.t_end = t
        rec.q_end = float(q_end)
        self._start_settle(t, after_sweep(self._move.joint, rec.ended_by, rec.approach, self.n,
                                          self.config.approach_ratio))

    def _start_unwind_joint(self, t: float) -> None:
        target = self.q_ref.copy()
        if self._unwind_queue:
            target[self._unwind_queue.pop(0)] = 0.0
        self._start_joint_move(Phase.UNWIND, t, target, self.config.unwind_speed)

    def _after_settle(self, t: float, then: Next) -> None:
        if then.action in (Action.SWEEP, Action.APPROACH):
            j = then.joint
            keep = self.config.hold_preload
            if keep < 1.0 and self.sweeps and self.sweeps[-1].ended_by == Ending.CONTACT:
                # Stopping takes a few steps, in which the links push into the object; the held
                # joints' springs would go on pressing it, and a free object creeps away under a
                # steady push.  Re-referencing them where they settled unloads the contact, but
                # fully unloaded they yield to the next sweep and lift off the face: keep a part.
                self.q_ref[:j] = self._q_meas[:j] + keep * (self.q_ref[:j] - self._q_meas[:j])
            # With approach_ratio, a joint stopped by contact sweeps once more, slowly, to touch
            # again without the momentum that made the first touch bounce the arm off.
            self._start_sweep(t, j, then.action == Action.APPROACH)
        elif then.action == Action.RECORD:
            self.event = Event.ATTEMPT_DONE
            if self.config.unwind == "reverse":
                # Each joint's sweep, undone from the tip back: every move retraces one that met
                # nothing but the object it stopped at, so no link drags or hooks the object.
                self._unwind_queue = [j for j in range(self.n - 1, -1, -1) if abs(self.q_ref[j]) > 1e-9]
                self._start_unwind_joint(t)
            else:
                self._start_joint_move(Phase.UNWIND, t, np.zeros(self.n), self.config.unwind_speed)
        elif then.action == Action.NEXT_ATTEMPT:
            if self.abandon_without_contact and not any(
                    (d.position, d.attempt) == (self.position, self.attempt) for d in self.detections):
                self.abandoned = True
                self._move = _Move(Phase.DONE, t)
                self.event = Event.POSITION_DONE
                return
            self.attempt += 1
            if self.attempt >= self.config.attempts_per_position:
                self._move = _Move(Phase.DONE, t)
                self.event = Event.POSITION_DONE
            else:
                self._start_sweep(t, 0)
