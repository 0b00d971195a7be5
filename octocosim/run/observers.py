"""Observers of the control loop: the trajectory, the ground truth, progress, and calibration.

Each is handed every :class:`~octocosim.run.loop.Period` and keeps what it
needs; the loop itself does none of this.  The attempts are recorded by
:class:`~octocosim.run.attempts.AttemptRecorder`.
"""

from __future__ import annotations

import sys

import numpy as np

from ..grasp.sequence import Event, Phase
from ..physics.signals import block
from .recording import ChunkedTable

__all__ = ["TrajectoryRecorder", "GroundTruthRecorder", "GroundTruth", "Progress", "WorstFreeMotionError",
           "trajectory_columns"]


def trajectory_columns(n: int, detection_column: str) -> list[str]:
    """The columns of ``trajectory.csv`` for an `n`-joint arm, in order.

    Parameters
    ----------
    n : int
        Number of joints.
    detection_column : str
        Stem of the detector signal's columns (``q_model`` or ``tau_ext``).

    Examples
    --------
    >>> trajectory_columns(1, "q_model")
    ['t', 'q1', 'qd1', 'tau1', 'tau_cmd1', 'q_ref1', 'object_x', 'object_y', 'object_heading', 'contact1', 'q_model1']
    """
    joints = range(1, n + 1)
    cols = ["t"]
    for stem in ("q", "qd", "tau", "tau_cmd", "q_ref"):
        cols += [f"{stem}{i}" for i in joints]
    cols += ["object_x", "object_y", "object_heading"]
    cols += [f"contact{i}" for i in joints]
    return cols + [f"{detection_column}{i}" for i in joints]


class TrajectoryRecorder:
    """Every `every`-th period: time, joint states and torques, commands, references, object pose,
    contact flags and the detector signal's columns (:func:`trajectory_columns`).

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        For the object's signal layout.
    detection_column : str
        Stem of the detector signal's columns.
    every : int
        Record one period in this many (``simulation.record_every``).
    """

    def __init__(self, scene, detection_column: str, every: int):
        cols = trajectory_columns(scene.n, detection_column)
        self.table = ChunkedTable(cols, chunk=4096, spill=True)
        self.every = int(every)
        self.count = np.zeros(1, dtype=np.int64)  # periods seen (an array: the compiled loop counts in place)
        joints = range(1, scene.n + 1)

        def per_joint(stem):
            return block(cols, [f"{stem}{i}" for i in joints])

        self._slots = [per_joint(s) for s in ("q", "qd", "tau", "tau_cmd", "q_ref")]
        self._pose = block(cols, ["object_x", "object_y", "object_heading"])
        self._contact, self._signal = per_joint("contact"), per_joint(detection_column)
        self._lay = scene.object_layout

    def observe(self, p, loop) -> None:
        """Record period `p` if it is one of every `every`.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop, whose detector signal gives the signal's columns.
        """
        if self.count[0] % self.every == 0:
            row = self.table.next_row()
            row[0] = p.t
            for slot, v in zip(self._slots, (p.q, p.qd, p.tau, p.cmd, p.q_ref)):
                row[slot] = v
            y = p.object_outputs
            row[self._pose] = y[self._lay.pose]
            row[self._contact] = y[self._lay.in_contact]
            row[self._signal] = loop.signal.recorded(p.q)
        self.count[0] += 1


class GroundTruth:
    """The object model's contact truth per period, for scoring detection only.

    Parameters
    ----------
    t : ndarray, shape (steps,)
        Time of each period.
    joint : ndarray of int, shape (steps,)
        The sweeping joint (0-based, -1 if none).
    loaded : ndarray of bool, shape (steps,)
        The true contact torque about the sweeping joint reached its threshold.
    flags : ndarray of bool, shape (steps, n)
        Each link truly touches the object.
    """

    def __init__(self, t, joint, loaded, flags):
        self.t, self.joint, self.loaded, self.flags = t, joint, loaded, flags

    def __len__(self) -> int:
        return len(self.t)


class GroundTruthRecorder:
    """Every period: the sweeping joint, whether the true contact loads it, and every link's contact flag.

    It reads the object model's forces, which the sequence never sees; a
    contact torque about the sweeping joint counts as *loaded* from the
    level the detector's threshold corresponds to (``loaded_torque``, N.m).

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        For the signal layouts.
    loaded_torque : array
        Per joint, the contact torque the detector should see.
    """

    def __init__(self, scene, loaded_torque: np.ndarray):
        self._alay, self._olay, self._n = scene.arm_layout, scene.object_layout, scene.n
        self.loaded_torque = np.asarray(loaded_torque, dtype=float)
        self._t = ChunkedTable(["t"])
        self._marks = ChunkedTable(["joint", "loaded"], dtype=np.int16)
        self._flags = ChunkedTable([f"contact{i + 1}" for i in range(scene.n)], dtype=bool)

    def loaded(self, j: int, arm_out: np.ndarray, obj_out: np.ndarray) -> bool:
        """True if the contact torque about joint `j` (0-based) reaches its loaded level.

        Parameters
        ----------
        j : int
            The joint, 0-based; -1 (no joint sweeps) is never loaded.
        arm_out, obj_out : ndarray
            The arm's and the object's output vectors (joint position; contact forces and points).
        """
        if j < 0:
            return False
        f = self._olay.forces_of(obj_out)[j:]
        r = self._olay.points_of(obj_out)[j:] - self._alay.joint_point(arm_out, j)
        torque = float(np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]))
        return abs(torque) >= self.loaded_torque[j]

    def observe(self, p, loop) -> None:
        """Record period `p`'s sweeping joint, whether it is loaded, and the links' contact flags.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop (unused).
        """
        self._t.next_row()[0] = p.t
        marks = self._marks.next_row()
        marks[0] = p.joint
        marks[1] = self.loaded(p.joint, p.arm_outputs, p.object_outputs)
        self._flags.next_row()[:] = p.object_outputs[self._olay.in_contact] != 0.0

    def table(self) -> GroundTruth:
        """Everything recorded, joined once."""
        marks = self._marks.to_array()
        return GroundTruth(self._t.column("t"), marks[:, 0].astype(int), marks[:, 1] != 0, self._flags.to_array())


class Progress:
    """Progress lines on stderr: each sweep as it starts, each attempt as it is recorded.

    Parameters
    ----------
    positions, attempts : int
        The sequence's base positions and attempts per position.
    attempts_recorder : octocosim.run.attempts.AttemptRecorder or None
        Whose latest reconstruction each attempt line reports (None: no attempt lines).
    stream : file, optional
        Where the lines go (default stderr).
    label : str, optional
        Begins every sweep line instead of the position and attempt (e.g. ``"calibration"``).
    """

    acts_on_events_only = True  # it prints on phase changes and events: the compiled loop may skip the rest

    def __init__(self, positions: int, attempts: int, attempts_recorder, stream=None, label: str | None = None):
        self.positions, self.attempts = positions, attempts
        self.recorder = attempts_recorder
        self.stream = stream
        self.label = label
        self._last = None

    def say(self, text: str) -> None:
        """Write one line.

        Parameters
        ----------
        text : str
            The line, without its newline.
        """
        print(text, file=self.stream or sys.stderr, flush=True)

    def observe(self, p, loop) -> None:
        """Report a recorded attempt, a finished position or a sweep beginning.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop, for its sequence.
        """
        seq = loop.sequence
        if p.event == Event.ATTEMPT_DONE and self.recorder is not None:
            rec = self.recorder.reconstructions[-1] if self.recorder.reconstructions else {}
            if "area_error_initial" in rec:
                self.say(f"t={p.t:8.3f} s  attempt {len(self.recorder.attempts)} recorded: area error "
                         f"{rec['area_error_initial']:.1f} % (initial pose)")
        elif p.event == Event.POSITION_DONE and self.recorder is not None:
            self.say(f"t={p.t:8.3f} s  position {seq.position + 1} done")
        key = (p.phase, p.joint, seq.attempt)
        if key != self._last:
            self._last = key
            if p.phase == Phase.SWEEP:
                where = self.label or (f"position {seq.position + 1}/{self.positions}  "
                                       f"attempt {seq.attempt + 1}/{self.attempts}")
                self.say(f"t={p.t:8.3f} s  {where}  joint {p.joint + 1} sweeping")


class WorstFreeMotionError:
    """Calibration: the largest detector error each joint shows while it, or a joint before it, sweeps freely.

    Parameters
    ----------
    n : int
        Number of joints.
    """

    def __init__(self, n: int):
        self.worst = np.zeros(n)
        self._reached = np.full(1, -1, dtype=np.int64)  # an array: the compiled loop updates it in place

    @property
    def reached(self) -> int:
        """The furthest joint (0-based) whose sweep the calibration saw, -1 if none."""
        return int(self._reached[0])

    def observe(self, p, loop) -> None:
        """Keep the largest errors of the sweeping joint and those beyond it.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period; the first period of a sweep is skipped.
        loop : octocosim.run.loop.ControlLoop
            The loop (unused).
        """
        j = p.joint
        if j >= 0 and p.errors is not None and p.event != Event.SWEEP_STARTED:
            self.worst[j:] = np.maximum(self.worst[j:], np.abs(p.errors[j:]))
            self._reached[0] = max(self._reached[0], j)
