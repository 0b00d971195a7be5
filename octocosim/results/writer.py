"""Writing a run's results directory from its :class:`~octocosim.run.result.RunResult`.

A run writes plain files, each atomically: ``summary.json``,
``contacts.csv``, ``sweeps.csv``, ``attempts.json``, ``trajectory.csv``,
``reconstruction.wkt`` and ``reconstruction.geojson``, then the pictures
(:mod:`octocosim.results.figures`), which are drawn from those files alone.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..files.atomic import atomic_write, write_csv_atomic, write_json_atomic
from ..grasp.metrics import detection_scores

__all__ = ["write_results", "summary_of"]


def _nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return x


def write_results(result, out: Path) -> dict:
    """Write everything `result` gathered into the directory `out`; returns the summary.

    Parameters
    ----------
    result : octocosim.run.result.RunResult
        A finished (or stopped) run.
    out : path-like
        The results directory (made if absent).
    """
    from shapely.geometry import mapping

    out = Path(out)
    n = result.n
    sc = result.scenario
    truth = result.truth
    scores = detection_scores(result.sweeps, truth if truth is not None else np.zeros((0, 3 + n)))
    _write_contacts(out / "contacts.csv", result, truth)
    judged = iter(scores.pop("sweeps"))
    write_csv_atomic(out / "sweeps.csv", ["position", "attempt", "joint", "t_start", "t_end", "ended_by", "q_end",
                                          "first_true_touch", "first_loaded", "verdict", "approach"],
                     [[s.position + 1, s.attempt + 1, s.joint, s.t_start, s.t_end, s.ended_by, s.q_end,
                       *(next(judged).values() if s.ended_by != "running" else ("", "", "running")), int(s.approach)]
                      for s in result.sweeps])
    write_json_atomic(out / "attempts.json", {"base_poses": [list(b) for b in result.base_poses],
                                               "true_base_poses": [list(b) for b in result.true_base_poses],
                                               "object_initial_pose": list(sc.object_pose),
                                               "object_final_pose": list(result.final_object_pose),
                                               "attempts": result.attempts})
    traj = result.trajectory
    if traj is not None:
        write_csv_atomic(out / "trajectory.csv", traj.columns, (r for b in traj.blocks() for r in b.tolist()))
    recs = result.models
    if recs:
        with atomic_write(out / "reconstruction.wkt") as f:
            f.write(recs[-1]["polygon"].wkt + "\n")
        feats = [{"type": "Feature", "properties": {"after_attempt": r["after_attempt"],
                                                    "area_error_initial": r["area_error_initial"]},
                  "geometry": mapping(r["polygon"])} for r in recs]
        feats.append({"type": "Feature", "properties": {"name": "true object, initial pose"},
                      "geometry": mapping(result.true_initial)})
        write_json_atomic(out / "reconstruction.geojson", {"type": "FeatureCollection", "features": feats})
    summary = summary_of(result, scores)
    write_json_atomic(out / "summary.json", summary)
    try:
        from .figures import make_figures

        make_figures(out)
    except Exception as e:  # a figure must never cost the results
        summary["figure_error"] = str(e)
        write_json_atomic(out / "summary.json", summary)
    return summary


def _write_contacts(path: Path, result, truth) -> None:
    """contacts.csv: each detection with the ground truth beside it."""
    n = result.n
    rows = []
    for d in result.detections:
        if truth is not None and len(truth):
            k = int(np.searchsorted(truth.t, d.t - 1e-12))
            flags = truth.flags[min(k, len(truth) - 1)]
        else:
            flags = np.zeros(n, bool)
        rows.append([d.t, d.position + 1, d.attempt + 1, d.joint, d.level, int(flags[d.joint - 1:].any()),
                     " ".join(str(i + 1) for i in np.flatnonzero(flags)), *d.q])
    write_csv_atomic(path, ["t", "position", "attempt", "joint", "level", "true_contact_distal",
                            "true_contact_links"] + [f"q{i + 1}" for i in range(n)], rows)


def _displacements(result) -> tuple[float, float]:
    """Largest distance of the object's centre from its start, over the run and over the first position."""
    traj = result.trajectory
    if traj is None or not len(traj):
        return 0.0, 0.0
    x0, y0 = result.scenario.object_pose[:2]
    moved = np.hypot(traj.column("object_x") - x0, traj.column("object_y") - y0)
    starts = result.position_start_times
    first = traj.column("t") < starts[1] if len(starts) > 1 else np.ones(len(moved), bool)
    return float(np.max(moved)), float(np.max(moved[first]))


def _per_period(profile: dict):
    """The compiled loop's profile as microseconds per period (None when not profiled)."""
    periods = profile.get("periods") if profile else None
    if not periods:
        return None
    return {**{k: 1e6 * v / periods for k, v in profile.items() if k != "periods"}, "periods": periods}


def _peak_memory_mb():
    """This process's peak resident memory so far, MB (None where the platform does not say)."""
    try:
        import resource
    except ImportError:  # Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def summary_of(result, scores: dict) -> dict:
    """The ``summary.json`` of `result`, given its detection `scores` (without the per-sweep list).

    Parameters
    ----------
    result : octocosim.run.result.RunResult
        The run.
    scores : dict
        :func:`~octocosim.grasp.metrics.detection_scores` of the run, less its per-sweep list.
    """
    sc = result.scenario
    recs = result.models
    cal = result.calibration
    disp, disp_first = _displacements(result)
    summary = {
        "scenario": sc.name,
        "status": result.status,
        "stopped": result.stopped if result.status != "completed" else None,
        "n_links": result.n,
        "attempts": len(result.attempts),
        "area_error_after_attempt": [r["area_error_initial"] for r in recs],
        "area_error_final_pose_after_attempt": [r["area_error_final"] for r in recs],
        "area_error": recs[-1]["area_error_initial"] if recs else None,
        "area_error_vs_final_pose": recs[-1]["area_error_final"] if recs else None,
        "reconstruction_failures": [r for r in result.reconstructions if "polygon" not in r],
        "object_displacement_max_m": disp,
        "object_displacement_first_position_m": disp_first,
        "object_final_pose": list(result.final_object_pose),
        "detection": scores,
        "hull_configurations": sc.hull.configurations,
        "detection_method": sc.detection.method,
        "threshold_unit": sc.detection.unit,
        "thresholds": None if cal is None else [float(v) for v in cal.thresholds],
        "free_motion_error": [] if cal is None else [float(v) for v in cal.free_motion_error],
        "calibrated_joints": None if cal is None else int(cal.joints_reached),
        "simulated_time_s": result.sim_time,
        "wall_time_s": result.wall_time,
        "cpu_time_s": result.cpu_time,
        "real_time_factor": result.sim_time / result.wall_time if result.wall_time > 0 else None,
        "peak_memory_mb": _peak_memory_mb(),
        "profile_us_per_period": _per_period(result.profile),
        "mode": sc.simulation.mode,
        "coupling": result.coupling or None,
        "fmi_version": sc.simulation.fmi_version,
        "base_poses": [list(b) for b in result.base_poses],
    }
    return _nan_to_none(summary)
