"""Detection thresholds from a free-motion calibration of the arm alone.

The same coupled simulation and control loop as the run, with the object
far out of reach: each joint sweeps once (over at most 1 rad) as in an
attempt, with contact detection off, and a joint's threshold is ``margin``
times the largest error its detector signal showed while it, or a joint
before it, moved, plus ``floor`` (scenario ``detection``).  The calibration
stops at ``detection.calibration_time`` (or ``simulation.max_time``, if
sooner); a joint whose sweep it did not reach keeps the floor alone, and
the summary says how many joints were reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grasp.detection import ContactDetector
from .loop import ControlLoop, TimeLimit
from .observers import Progress, WorstFreeMotionError

__all__ = ["Calibration", "calibrate"]


@dataclass(frozen=True)
class Calibration:
    """Detection thresholds and the free-motion errors they came from.

    Parameters
    ----------
    thresholds : ndarray
        One per joint, in the detector signal's unit.
    free_motion_error : ndarray
        The largest free-motion error per joint (empty for a fixed threshold).
    joints_reached : int
        How many joints' sweeps the calibration saw (all, for a fixed threshold).
    """

    thresholds: np.ndarray
    free_motion_error: np.ndarray
    joints_reached: int


def calibrate(scene, make_controller=None, progress: bool = False) -> Calibration:
    """Thresholds for `scene`'s detection settings.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm and object, and the scenario.
    make_controller : callable, optional
        ``() -> (controller, signal)``; default ``scene.controller``.
    progress : bool
        Print a line on stderr as each joint's calibration sweep begins.
    """
    sc = scene.scenario
    d = sc.detection
    n = scene.n
    if d.threshold != "auto":
        return Calibration(np.full(n, float(d.threshold)), np.zeros(0), n)
    far = tuple(sc.object_pose)
    sim = scene.simulation((0.0, 0.0, 0.0), np.zeros(n), (far[0] + 100.0, far[1], far[2]))
    try:
        ctrl, signal = (make_controller or scene.controller)()
        # One sweep per joint over at most 1 rad shows the free-motion error without a full attempt's cost.
        seq = scene.sequence(ContactDetector(np.full(n, np.inf)), np.minimum(scene.sweep_limits(), 1.0),
                             attempts_per_position=1)
        seq.start_position(0.0, np.zeros(n), 0)
        worst = WorstFreeMotionError(n)
        lines = [Progress(1, 1, None, label="calibration")] if progress else []
        loop = ControlLoop(sim, scene.arm_layout, ctrl, signal, seq, [worst, *lines],
                           compiled=sc.simulation.loop == "compiled")
        signal.reset(*loop.sensors())
        try:
            loop.run_until_done(min(d.calibration_time, sc.simulation.max_time))
        except TimeLimit:
            pass  # the joints not reached keep the floor (see the module docstring)
    finally:
        scene.free(sim)
    return Calibration(d.margin * worst.worst + d.floor, worst.worst, worst.reached + 1)
