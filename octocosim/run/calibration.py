"""Detection thresholds from a free-motion calibration of the arm alone.

The same coupled simulation and control loop as the run, with the object
far out of reach: each joint sweeps once (over at most 1 rad) as in an
attempt, with contact detection off, and a joint's threshold is ``margin``
times the largest error its detector signal showed while it, or a joint
before it, moved, plus ``floor`` (scenario ``detection``).  The calibration
stops at ``detection.calibration_time`` (or ``simulation.max_time``, if
sooner); a joint whose sweep it did not reach keeps the floor alone, and
the summary says how many joints were reached.

A run's calibration depends on the arm, the controller, the detection
settings, the pace, the simulation settings and the base pose, but not on
where the object lies (the calibration puts it out of reach), nor on the
model or the planner.  :func:`calibrate` with ``cache=True`` keeps it in
the build cache (:mod:`octocosim.native.build_cache`) under a hash of all
that the calibration reads: the scenario less those fields, the arm's and
the object's files as loaded, octocosim's own sources, CasADi's version and
the C compiler (which between them make the FMUs).  A calibration that
finished serves every time limit it finished within (a run's derived limit
grows with its number of positions); one that its limit cut short is kept
under that limit.  The runs of a sweep or a placement study so calibrate
once per arm, object and settings.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..grasp.detection import ContactDetector
from .loop import ControlLoop, TimeLimit
from .observers import Progress, WorstFreeMotionError

__all__ = ["Calibration", "calibrate", "calibration_key"]

#: Scenario fields a calibration does not read: names, the object's placement, the model and the grasp,
#: the base positions after the first and the attempts per position (the calibration sweeps each joint
#: once, in one attempt), the trajectory's sampling (it records none), and the margin and floor (the
#: cache keeps the free-motion errors; the thresholds are made from them with the run's own).  The base
#: pose is read: the controller's model of the arm stands there, and its arithmetic differs in the last
#: digits.
_NOT_READ = {"name": None, "description": None, "object_pose": None, "hull": None,
             "grasp": None, "sequence": ("positions", "attempts_per_position", "position_angle", "planner",
                                             "converge", "replans"),
             "simulation": ("record_every",), "detection": ("margin", "floor")}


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
    cached : bool
        Taken from the build cache rather than simulated.
    """

    thresholds: np.ndarray
    free_motion_error: np.ndarray
    joints_reached: int
    cached: bool = False

    @classmethod
    def from_errors(cls, detection, free_motion_error, joints_reached: int, cached: bool = False):
        """``margin`` times each joint's free-motion error plus ``floor``, for `detection`'s settings.

        Parameters
        ----------
        detection : octocosim.files.scenario.DetectionConfig
            The scenario's ``detection`` section (its ``margin`` and ``floor``).
        free_motion_error : array_like, shape (n,)
            The largest free-motion error per joint.
        joints_reached : int
            How many joints' sweeps the calibration saw.
        cached : bool
            Taken from the build cache.

        Examples
        --------
        >>> from types import SimpleNamespace
        >>> Calibration.from_errors(SimpleNamespace(margin=3.0, floor=1e-4), [1e-5, 0.0], 2).thresholds.tolist()
        [0.00013000000000000002, 0.0001]
        """
        worst = np.asarray(free_motion_error, dtype=float)
        return cls(detection.margin * worst + detection.floor, worst, int(joints_reached), cached)


def _source_digest() -> str:
    """A hash of octocosim's own Python and C sources: a changed algorithm is a changed calibration."""
    global _SOURCES
    if _SOURCES is None:
        from pathlib import Path

        from ..native.build_cache import content_hash

        root = Path(__file__).resolve().parents[1]
        files = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".c", ".h") and p.is_file())
        _SOURCES = content_hash(*[str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() for p in files])
    return _SOURCES


_SOURCES = None


def calibration_key(scene, limited: bool = False) -> str:
    """The build-cache key of `scene`'s calibration: a hash of everything the calibration reads.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm and object, and the scenario (with its derived defaults).
    limited : bool
        The key of a calibration that its time limit cut short, which includes the limit.  A
        calibration that finished is the same under any limit it finished within, so its key
        leaves the limit out (the entry records when it finished).

    Examples
    --------
    >>> from octocosim.files.scenario import load_scenario
    >>> from octocosim.run.scene import Scene
    >>> sc = load_scenario("scenarios/square_4link.yaml")
    >>> key = calibration_key(Scene(sc))
    >>> key == calibration_key(Scene(sc.with_changes(object_pose=[0.2, 0.3, 1.0], **{"hull.method": "ich"})))
    True
    >>> key == calibration_key(Scene(sc.with_changes(**{"controller.tip_stiffness": 3.0})))
    False
    """
    from ..native.build_cache import content_hash

    read = scene.scenario.model_dump(mode="json")
    for field, parts in _NOT_READ.items():
        if parts is None:
            read.pop(field, None)
        else:
            for part in parts:
                read[field].pop(part, None)
    limit = min(read["detection"].pop("calibration_time"), read["simulation"].pop("max_time"))
    if limited:
        read["limit"] = limit
    read["arm"], read["object"] = (scene.arm.spec.model_dump(mode="json"),
                                   scene.object_spec.model_dump(mode="json"))
    # the FMUs and compiled functions follow from the two files, the sources, CasADi and the compiler
    import casadi

    from ..fmu.packaging import _CFLAGS, _compiler_id

    return content_hash(json.dumps(read, sort_keys=True), _source_digest(), casadi.__version__, _compiler_id(),
                        _CFLAGS)


def calibrate(scene, make_controller=None, progress: bool = False, cache: bool = False) -> Calibration:
    """Thresholds for `scene`'s detection settings.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm and object, and the scenario.
    make_controller : callable, optional
        ``() -> (controller, signal)``; default ``scene.controller``.
    progress : bool
        Print a line on stderr as each joint's calibration sweep begins.
    cache : bool
        Take the calibration from the build cache, or store it there (see the module
        docstring); only for the scene's own controller (`make_controller` None).
    """
    sc = scene.scenario
    d = sc.detection
    n = scene.n
    if d.threshold != "auto":
        return Calibration(np.full(n, float(d.threshold)), np.zeros(0), n)
    if cache and make_controller is None:
        return _cached(scene, progress)
    return _calibrate(scene, make_controller, progress)[0]


def _cached(scene, progress: bool) -> Calibration:
    """Look for a finished calibration, then for one cut at this limit; else calibrate and store it."""
    from ..native.build_cache import cache_dir, cached_build, verify_entry

    sc = scene.scenario
    limit = min(sc.detection.calibration_time, sc.simulation.max_time)
    finished, cut = (cache_dir() / "calibration" / calibration_key(scene, limited) for limited in (False, True))
    for entry in (finished, cut):
        if verify_entry(entry) is None:
            data = json.loads((entry / "calibration.json").read_text())
            if entry == cut or (data["finished_at"] is not None and data["finished_at"] <= limit):
                return _from_entry(scene, entry, data, progress)
    cal, t_end, was_cut = _calibrate(scene, None, progress)

    def store(directory):
        from ..files.atomic import write_json_atomic

        write_json_atomic(directory / "calibration.json",
                          {"free_motion_error": cal.free_motion_error.tolist(), "joints_reached": cal.joints_reached,
                           "finished_at": None if was_cut else t_end, "limit": limit})

    cached_build("calibration", (cut if was_cut else finished).name, store)
    return cal


def _from_entry(scene, entry, data, progress: bool) -> Calibration:
    worst = np.array(data["free_motion_error"], dtype=float)
    if worst.shape != (scene.n,):
        from ..errors import BuildCacheError

        raise BuildCacheError(f"{entry / 'calibration.json'}: {worst.size} free-motion errors for {scene.n} joints")
    if progress:
        import sys

        print(f"calibration: taken from the build cache ({entry})", file=sys.stderr, flush=True)
    return Calibration.from_errors(scene.scenario.detection, worst, data["joints_reached"], cached=True)


def _calibrate(scene, make_controller, progress: bool):
    """The calibration simulated, with the time it ended and whether its time limit cut it short."""
    sc = scene.scenario
    d = sc.detection
    n = scene.n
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
        cut = False
        try:
            loop.run_until_done(min(d.calibration_time, sc.simulation.max_time))
        except TimeLimit:
            cut = True  # the joints not reached keep the floor (see the module docstring)
        t_end = float(sim.t)
    finally:
        scene.free(sim)
    return Calibration.from_errors(d, worst.worst, worst.reached + 1), t_end, cut
