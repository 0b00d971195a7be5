"""The Octograsp sequence's vocabulary and rules: its phases, events and endings, and what follows each step.

The arm is in one :class:`Phase` at a time, a settle always leads to a
:class:`Next` step, and the rules that choose it (:func:`after_move`,
:func:`after_sweep`, :func:`base_sweep_limit`) are small pure functions, tested
on their own.  The state machine that follows them is
:class:`octocosim.grasp.sequence.OctograspSequence`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Optional

__all__ = ["Phase", "Event", "Ending", "Action", "Next", "after_move", "after_sweep", "base_sweep_limit"]


class _Named(str, enum.Enum):
    """A string enum that prints, formats and serialises as its value."""

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__


class Phase(_Named):
    """What the arm is doing."""

    IDLE = "idle"
    STRAIGHTEN = "straighten"
    SWEEP = "sweep"
    SETTLE = "settle"
    UNWIND = "unwind"
    DONE = "done"


class Event(_Named):
    """What happened in a period, for the run to act on (set by :meth:`OctograspSequence.step`)."""

    SWEEP_STARTED = "sweep_started"  # the detector's signal should restart from the measured state
    ATTEMPT_DONE = "attempt_done"  # an end configuration is ready to record
    POSITION_DONE = "position_done"  # the attempts at this base position are over


class Ending(_Named):
    """How a sweep ended."""

    RUNNING = "running"
    CONTACT = "contact"
    LIMIT = "limit"


class Action(_Named):
    """What a settle leads to."""

    SWEEP = "sweep"  # sweep a joint
    APPROACH = "approach"  # sweep the joint just stopped by contact once more, gently
    RECORD = "record"  # record the end configuration, then unwind
    NEXT_ATTEMPT = "next_attempt"  # the next attempt at this position, or the position is done


@dataclass(frozen=True)
class Next:
    """The step after a settle: an action and, for sweeps, the joint (0-based).

    Parameters
    ----------
    action : Action
        What comes next.
    joint : int
        The joint to sweep, 0-based; -1 for the actions that sweep none.
    """

    action: Action
    joint: int = -1


def after_move(kind: Phase) -> Next:
    """The step after a straighten or unwind move has settled.

    Parameters
    ----------
    kind : Phase
        ``Phase.STRAIGHTEN`` or ``Phase.UNWIND``.

    Examples
    --------
    >>> after_move(Phase.STRAIGHTEN)
    Next(action=<Action.SWEEP: 'sweep'>, joint=0)
    >>> after_move(Phase.UNWIND).action
    <Action.NEXT_ATTEMPT: 'next_attempt'>
    """
    return Next(Action.SWEEP, 0) if kind == Phase.STRAIGHTEN else Next(Action.NEXT_ATTEMPT)


def after_sweep(joint: int, ended_by: Ending, approach: bool, n: int, approach_ratio: Optional[float]) -> Next:
    """The step after joint `joint`'s sweep has ended and settled.

    A contact stop is followed by a gentle second approach of the same joint
    when ``approach_ratio`` is set; otherwise the next joint sweeps, and
    after the tip joint the end configuration is recorded.

    Parameters
    ----------
    joint : int
        The joint that swept, 0-based.
    ended_by : Ending
        How its sweep ended.
    approach : bool
        The sweep was itself a second approach.
    n : int
        Number of joints.
    approach_ratio : float or None
        ``sequence.approach_ratio``.

    Examples
    --------
    >>> after_sweep(0, Ending.CONTACT, False, 3, None)
    Next(action=<Action.SWEEP: 'sweep'>, joint=1)
    >>> after_sweep(0, Ending.CONTACT, False, 3, 0.2)
    Next(action=<Action.APPROACH: 'approach'>, joint=0)
    >>> after_sweep(2, Ending.LIMIT, False, 3, 0.2).action
    <Action.RECORD: 'record'>
    """
    if ended_by == Ending.CONTACT and not approach and approach_ratio:
        return Next(Action.APPROACH, joint)
    return Next(Action.SWEEP, joint + 1) if joint + 1 < n else Next(Action.RECORD)


def base_sweep_limit(limit: float, attempt: int, base_contact: Optional[float], back_amount: float) -> float:
    """Where the base joint's sweep ends at attempt `attempt` (0-based): the multiple-orientations rule.

    Attempt 0 sweeps to the joint's limit; attempt k stops ``k * back_amount``
    short of where attempt 0's base joint met the object (or of the limit,
    if it met nothing), and never past the limit.

    Parameters
    ----------
    limit : float
        The base joint's sweep limit, rad.
    attempt : int
        0-based attempt at this base position.
    base_contact : float or None
        The base joint's angle at attempt 0's contact, if there was one.
    back_amount : float
        ``sequence.back_amount``, rad.

    Examples
    --------
    >>> base_sweep_limit(2.0, 0, 0.8, 0.1), base_sweep_limit(2.0, 3, 0.8, 0.1)
    (2.0, 0.5)
    >>> base_sweep_limit(2.0, 1, None, 0.1)
    1.9
    """
    if attempt == 0:
        return limit
    reach = base_contact if base_contact is not None else limit
    return min(limit, reach - attempt * back_amount)
