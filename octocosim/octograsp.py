"""The Octograsp sequence (paper Section 2): references for the joints, one joint at a time.

From an initial configuration the arm straightens, then sweeps one joint
at a time from the base outwards (paper Figure 2b, Figure 1b stages A-D):
each joint moves towards its limit until the detector (model reference or
momentum observer, fed by the runner) sees contact, holds, and the next
distal joint moves.  After the tip joint the
end configuration is recorded and the arm unwinds.  Attempt ``k`` at a base
position stops the base joint ``k * back_amount`` short of where the first
attempt's base joint met the object (the *multiple orientations* method);
after the attempts at one position the base moves to the next (the
*multiple positions* method), which the runner carries out.

The sequence sees only what the arm's own sensors give (joint angles, and
the detector's errors built from them and the joint torques); it never
looks at the object.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

__all__ = ["Detection", "SweepRecord", "ContactDetector", "OctograspSequence", "smooth_sweep", "min_jerk"]


def min_jerk(q0: np.ndarray, q1: np.ndarray, duration: float, t: float):
    """Minimum-jerk move from `q0` to `q1`: position, velocity, acceleration at time `t`.

    Examples
    --------
    >>> p, v, a = min_jerk(np.array([0.0]), np.array([1.0]), 2.0, 1.0)
    >>> float(p[0]), float(v[0]), float(a[0])
    (0.5, 0.9375, 0.0)
    """
    tau = min(max(t / duration, 0.0), 1.0)
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration ** 2
    if t >= duration:
        ds = dds = 0.0
    d = q1 - q0
    return q0 + s * d, ds * d, dds * d


def smooth_sweep(distance: float, speed: float, ramp: float):
    """Profile of a sweep over `distance` at `speed` with smooth speed-up and slow-down.

    Speed follows a cubic smoothstep over `ramp` seconds at each end, so the
    acceleration is continuous.  Returns ``(duration, f)`` where ``f(t)``
    gives distance, speed and acceleration at time `t`.

    Examples
    --------
    >>> T, f = smooth_sweep(1.0, 0.5, 0.2)
    >>> round(T, 6), [round(float(x), 6) + 0.0 for x in f(T)]
    (2.2, [1.0, 0.0, 0.0])
    >>> [round(float(x), 6) for x in f(1.1)]
    [0.5, 0.5, 0.0]
    """
    sign = 1.0 if distance >= 0 else -1.0
    D = abs(distance)
    if D <= speed * ramp:
        speed = D / ramp if ramp > 0 else 0.0
    T = (D / speed if speed > 0 else 0.0) + ramp

    def ramp_up(t):
        tau = t / ramp
        return (speed * ramp * (tau ** 3 - 0.5 * tau ** 4), speed * (3 * tau ** 2 - 2 * tau ** 3),
                speed / ramp * (6 * tau - 6 * tau ** 2))

    def f(t):
        t = min(max(t, 0.0), T)
        if t < ramp:
            p, v, a = ramp_up(t)
        elif t > T - ramp:
            p, v, a = ramp_up(T - t)
            p, a = D - p, -a
        else:
            p, v, a = speed * ramp / 2 + speed * (t - ramp), speed, 0.0
        return sign * p, sign * v, sign * a

    return T, f


@dataclass
class Detection:
    """A contact declared by the detector."""

    t: float
    position: int
    attempt: int
    joint: int  # 1-based
    q: list[float]
    level: float  # the detector's largest error over threshold at detection (> 1)


@dataclass
class SweepRecord:
    """One joint's sweep: when it ran and how it ended."""

    position: int
    attempt: int
    joint: int  # 1-based
    t_start: float
    t_end: float = float("nan")
    ended_by: str = "running"  # 'contact', 'limit' or 'target'
    q_end: float = float("nan")
    approach: bool = False  # the gentle second approach after a contact stop (sequence.approach_ratio)


class ContactDetector:
    """Model-reference contact detection (paper Section 2.1).

    The errors are the reference model's angles (the controlled arm's free
    response, :class:`octocosim.control.ReferenceModel`) minus the measured
    angles.  While joint j sweeps, a contact on any link it moves (j to the
    tip) holds joint j back, or bends the compliant joints beyond it, so the
    detector watches joint j's error in the direction of the sweep (a
    positive lag) and the magnitude of the errors of the joints beyond it.
    When the largest of these, each divided by its joint's threshold,
    stays above 1 for ``hold_steps`` consecutive control steps, contact is
    declared.

    Examples
    --------
    >>> d = ContactDetector(np.array([0.01, 0.01]), hold_steps=2)
    >>> [d.update(0, np.array([0.02, 0.0])) for _ in range(3)]
    [False, True, True]
    >>> d.reset(); d.update(0, np.array([-0.05, 0.0])), d.update(0, np.array([-0.05, 0.0]))  # ahead: no contact
    (False, False)
    >>> d.reset(); d.update(0, np.array([0.0, -0.03])), d.update(0, np.array([0.0, -0.03]))  # a distal joint bent
    (False, True)
    """

    def __init__(self, thresholds: np.ndarray, hold_steps: int = 3):
        self.thresholds = np.asarray(thresholds, dtype=float)
        self.hold_steps = int(hold_steps)
        self._count = 0
        self.level = 0.0

    def reset(self) -> None:
        self._count = 0

    def update(self, joint: int, errors: np.ndarray) -> bool:
        """Feed all joints' errors, the moving (0-based) joint's signed so that a lag is positive.

        Returns True once contact is declared.
        """
        self.level = float(max(errors[joint] / self.thresholds[joint],
                               np.max(np.abs(errors[joint + 1:]) / self.thresholds[joint + 1:], initial=0.0)))
        if self.level > 1.0:
            self._count += 1
        else:
            self._count = 0
        return self._count >= self.hold_steps


@dataclass
class _Move:
    kind: str  # 'straighten', 'sweep', 'settle', 'unwind', 'done'
    t0: float
    duration: float = 0.0
    joint: int = -1
    q_from: Optional[np.ndarray] = None
    q_to: Optional[np.ndarray] = None
    profile: object = None
    direction: float = 1.0


@dataclass
class OctograspSequence:
    """State machine producing joint references for one base position at a time.

    Parameters
    ----------
    n : int
        Number of joints.
    config : octocosim.scenario.SequenceConfig
    detector : ContactDetector
    sweep_limit : array
        Largest angle each joint sweeps to (rad).
    move_time : callable, optional
        ``move_time(q_from, q_to) -> seconds``: the shortest straighten or
        unwind move the arm can follow (e.g. :func:`octocosim.control.move_time`,
        within its torque budget).  A move takes the longer of this and the
        time the joint speed allows.
    sweep_speed : array, optional
        Each joint's sweep speed (rad/s); default ``config.joint_speed`` for all.
    """

    n: int
    config: object
    detector: ContactDetector
    sweep_limit: np.ndarray
    move_time: Optional[Callable[[np.ndarray, np.ndarray], float]] = None
    sweep_speed: Optional[np.ndarray] = None
    detections: list = field(default_factory=list)
    sweeps: list = field(default_factory=list)
    position: int = 0
    attempt: int = 0
    event: Optional[str] = None

    def __post_init__(self):
        self.sweep_limit = np.asarray(self.sweep_limit, dtype=float)
        self._base_contact: Optional[float] = None
        self._move: Optional[_Move] = None
        self._unwind_queue: list[int] = []
        self.q_ref = np.zeros(self.n)
        self._q_meas = np.zeros(self.n)
        self.qd_ref = np.zeros(self.n)
        self.qdd_ref = np.zeros(self.n)

    # -- phases -------------------------------------------------------------
    @property
    def phase(self) -> str:
        return self._move.kind if self._move else "idle"

    @property
    def moving_joint(self) -> int:
        """0-based index of the sweeping joint, -1 outside a sweep."""
        m = self._move
        return m.joint if m is not None and m.kind == "sweep" else -1

    def start_position(self, t: float, q: np.ndarray, position: int) -> None:
        """Begin a base position: straighten from the measured configuration `q`."""
        self._q_meas = np.array(q, dtype=float)
        self.position = position
        self.attempt = 0
        self._base_contact = None
        self.q_ref = np.array(q, dtype=float)
        self._start_joint_move("straighten", t, np.zeros(self.n))

    def _start_joint_move(self, kind: str, t: float, target: np.ndarray, speed: float | None = None) -> None:
        span = float(np.max(np.abs(target - self.q_ref))) if self.n else 0.0
        # A minimum-jerk move peaks at 1.875 times its mean speed.
        duration = max(1.875 * span / (speed or self.config.joint_speed), 0.3)
        if self.move_time is not None:
            duration = max(duration, float(self.move_time(self.q_ref, target)))
        self._move = _Move(kind, t, duration, q_from=self.q_ref.copy(), q_to=target.copy())

    def _start_settle(self, t: float, then: str) -> None:
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0
        self._move = _Move("settle", t, self.config.settle_time, profile=then)

    def _start_sweep(self, t: float, joint: int, approach: bool = False) -> None:
        # The sweep starts where the joint really is: contact forces may have nudged a held joint.
        self.q_ref[joint] = self._q_meas[joint]
        limit = self.sweep_limit[joint]
        if joint == 0 and self.attempt > 0:
            reach = self._base_contact if self._base_contact is not None else limit
            limit = min(limit, reach - self.attempt * self.config.back_amount)
        distance = limit - self.q_ref[joint]
        speed = self.config.joint_speed if self.sweep_speed is None else float(self.sweep_speed[joint])
        if approach:
            speed *= self.config.approach_ratio
        duration, profile = smooth_sweep(distance, speed, self.config.ramp_time)
        self._move = _Move("sweep", t, duration, joint=joint, q_from=self.q_ref.copy(), profile=profile,
                           direction=1.0 if distance >= 0 else -1.0)
        self.detector.reset()
        self.sweeps.append(SweepRecord(self.position, self.attempt, joint + 1, t, approach=approach))
        self.event = "sweep_started"

    # -- the step -------------------------------------------------------------
    def step(self, t: float, q: np.ndarray, q_model: np.ndarray | None = None,
             errors: np.ndarray | None = None):
        """References at time `t` given the measured joint angles `q`.

        `q_model` is the reference model's prediction of the angles at `t`
        (default: the previous reference, i.e. perfect tracking assumed); the
        detector's errors are ``q_model - q``.  A caller with another
        detection signal passes `errors` instead, one per joint, positive
        where a joint is held back from its free motion in the positive
        direction (e.g. minus the estimated external torque).

        Returns ``(q_ref, qd_ref, qdd_ref)``.  Sets :attr:`event` to
        ``'sweep_started'`` when a joint begins to sweep (the reference model
        should then start again from the measured state), ``'attempt_done'``
        when an end configuration is ready to record and ``'position_done'``
        when the attempts at this base position are over.
        """
        self.event = None
        self._q_meas = q
        m = self._move
        if m is None or m.kind == "done":
            return self.q_ref, self.qd_ref, self.qdd_ref
        tl = t - m.t0
        if m.kind in ("straighten", "unwind"):
            self.q_ref, self.qd_ref, self.qdd_ref = min_jerk(m.q_from, m.q_to, m.duration, tl)
            if tl >= m.duration:
                if m.kind == "unwind" and self._unwind_queue:
                    self._start_unwind_joint(t)
                else:
                    self._start_settle(t, "sweep0" if m.kind == "straighten" else "next_attempt")
        elif m.kind == "settle":
            if tl >= m.duration:
                self._after_settle(t, m.profile)
        elif m.kind == "sweep":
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
                rec.ended_by = "contact"
                if j == 0 and self.attempt == 0:
                    self._base_contact = float(q[j])
                self._end_sweep(t, rec, q[j])
            elif tl >= m.duration:
                rec.ended_by = "limit"
                self._end_sweep(t, rec, self.q_ref[j])
        return self.q_ref, self.qd_ref, self.qdd_ref

    def _end_sweep(self, t: float, rec: SweepRecord, q_end: float) -> None:
        rec.t_end = t
        rec.q_end = float(q_end)
        j = self._move.joint
        if rec.ended_by == "contact" and not rec.approach and self.config.approach_ratio:
            self._start_settle(t, f"approach{j}")
        else:
            self._start_settle(t, f"sweep{j + 1}" if j + 1 < self.n else "record")

    def _start_unwind_joint(self, t: float) -> None:
        target = self.q_ref.copy()
        if self._unwind_queue:
            target[self._unwind_queue.pop(0)] = 0.0
        self._start_joint_move("unwind", t, target, self.config.unwind_speed)

    def _after_settle(self, t: float, then: str) -> None:
        if then.startswith(("sweep", "approach")):
            approach = then.startswith("approach")
            j = int(then[8:] if approach else then[5:])
            keep = self.config.hold_preload
            if keep < 1.0 and self.sweeps and self.sweeps[-1].ended_by == "contact":
                # Stopping takes a few steps, in which the links push into the object; the held
                # joints' springs would go on pressing it, and a free object creeps away under a
                # steady push.  Re-referencing them where they settled unloads the contact, but
                # fully unloaded they yield to the next sweep and lift off the face: keep a part.
                self.q_ref[:j] = self._q_meas[:j] + keep * (self.q_ref[:j] - self._q_meas[:j])
            # With approach_ratio, a joint stopped by contact sweeps once more, slowly, to touch
            # again without the momentum that made the first touch bounce the arm off.
            self._start_sweep(t, j, approach)
        elif then == "record":
            self.event = "attempt_done"
            if self.config.unwind == "reverse":
                # Each joint's sweep, undone from the tip back: every move retraces one that met
                # nothing but the object it stopped at, so no link drags or hooks the object.
                self._unwind_queue = [j for j in range(self.n - 1, -1, -1) if abs(self.q_ref[j]) > 1e-9]
                self._start_unwind_joint(t)
            else:
                self._start_joint_move("unwind", t, np.zeros(self.n), self.config.unwind_speed)
        elif then == "next_attempt":
            self.attempt += 1
            if self.attempt >= self.config.attempts_per_position:
                self._move = _Move("done", t)
                self.event = "position_done"
            else:
                self._start_sweep(t, 0)
