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

from ..errors import Terminated
from ..files.atomic import atomic_write, write_csv_atomic, write_json_atomic, write_table_csv_atomic
from ..grasp.metrics import detection_scores

__all__ = ["write_results", "summary_of", "write_setup_failure", "RESULT_FILES"]


def _nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return x


#: The files a run writes (besides the figures, :data:`octocosim.results.figures.FIGURES`).
RESULT_FILES = ("summary.json", "contacts.csv", "sweeps.csv", "attempts.json", "trajectory.csv",
                "reconstruction.wkt", "reconstruction.geojson", "evidence.geojson")


def write_results(result, out: Path) -> dict:
    """Write everything `result` gathered into the directory `out`; returns the summary.

    ``summary.json`` is written first (with ``results_complete: false``) and
    again last, so the directory always holds one that a reader can trust;
    the files an earlier run left there are removed before the new ones are
    written.  A file that cannot be written is named in the summary's
    ``write_errors`` and costs none of the others.  Interrupted (Ctrl-C,
    SIGTERM) while writing, the summary says so and the interrupt goes on.

    Parameters
    ----------
    result : octocosim.run.result.RunResult
        A finished (or stopped) run.
    out : path-like
        The results directory (made if absent).
    """
    from .figures import FIGURES

    out = Path(out)
    n = result.n
    truth = result.truth
    scores = detection_scores(result.sweeps, truth if truth is not None else np.zeros((0, 3 + n)))
    judged = scores.pop("sweeps")
    summary = {**summary_of(result, scores, _false_kept(result, [v["verdict"] for v in judged])),
               "results_complete": False}
    write_json_atomic(out / "summary.json", summary)
    written = ["summary.json"]
    try:
        for name in RESULT_FILES[1:] + FIGURES:
            (out / name).unlink(missing_ok=True)  # an earlier run's, which this one may not replace
        errors = _write_files(result, out, judged, written)
        try:
            from .figures import make_figures

            written += [p.name for p in make_figures(out)]
        except Exception as e:  # a figure must never cost the results
            summary["figure_error"] = str(e)
    except KeyboardInterrupt as e:
        summary.update(status="interrupted", results_complete=False, stopped={
            **(result.stopped or {}), "run_status": result.status,
            "reason": f"{'terminated' if isinstance(e, Terminated) else 'interrupted'} while the results were "
                      f"written: only {', '.join(written)} written"})
        write_json_atomic(out / "summary.json", summary)
        raise
    if errors:
        summary["write_errors"] = errors
    summary["results_complete"] = not errors
    write_json_atomic(out / "summary.json", summary)
    return summary


def _write_files(result, out: Path, judged: list, written: list) -> list[str]:
    """The data files, each on its own: returns the problems of those that could not be written."""
    from shapely.geometry import mapping

    sc = result.scenario
    judged = iter(judged)

    def sweeps(path):
        write_csv_atomic(path, ["position", "attempt", "joint", "t_start", "t_end", "ended_by", "q_end",
                                "first_true_touch", "first_loaded", "verdict", "approach"],
                         [[s.position + 1, s.attempt + 1, s.joint, s.t_start, s.t_end, s.ended_by, s.q_end,
                           *(next(judged).values() if s.ended_by != "running" else ("", "", "running")),
                           int(s.approach)] for s in result.sweeps])

    def attempts(path):
        write_json_atomic(path, {"base_poses": [list(b) for b in result.base_poses],
                                 "true_base_poses": [list(b) for b in result.true_base_poses],
                                 "object_initial_pose": list(sc.object_pose),
                                 "object_final_pose": list(result.final_object_pose),
                                 "attempts": result.attempts})

    def trajectory(path):
        traj = result.trajectory
        write_table_csv_atomic(path, traj.columns, traj.blocks())

    def wkt(path):
        with atomic_write(path) as f:
            f.write(result.models[-1]["polygon"].wkt + "\n")

    def geojson(path):
        feats = [{"type": "Feature", "properties": {"after_attempt": r["after_attempt"],
                                                    "area_error_initial": r["area_error_initial"]},
                  "geometry": mapping(r["polygon"])} for r in result.models]
        feats += [{"type": "Feature", "properties": {"tight_after_attempt": r["after_attempt"],
                                                     "area_error_initial": r["area_error_tight_initial"]},
                   "geometry": mapping(r["tight"])} for r in result.models if "tight" in r]
        feats.append({"type": "Feature", "properties": {"name": "true object, initial pose"},
                      "geometry": mapping(result.true_initial)})
        write_json_atomic(path, {"type": "FeatureCollection", "features": feats})

    steps = [("contacts.csv", lambda path: _write_contacts(path, result, result.truth)), ("sweeps.csv", sweeps),
             ("attempts.json", attempts)]
    if result.trajectory is not None:
        steps.append(("trajectory.csv", trajectory))
    if result.models:
        steps += [("reconstruction.wkt", wkt), ("reconstruction.geojson", geojson)]
    if result.evidence is not None:
        steps.append(("evidence.geojson", lambda path: _write_evidence(path, result)))
    errors = []
    for name, write in steps:
        try:
            write(out / name)
            written.append(name)
        except Exception as e:
            errors.append(f"{name}: {type(e).__name__}: {' '.join(str(e).split())}")
    return errors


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


def _write_evidence(path: Path, result) -> None:
    """evidence.geojson: the swept free space of each attempt and every localised contact (kept or not)."""
    from shapely.geometry import Point, mapping

    rec = result.evidence
    ev = rec.evidence
    feats = []
    for a in ev.attempts:
        free = ev.free_space(a)
        if not free.is_empty:
            pa = rec.attempt_of[a] if a < len(rec.attempt_of) else (None, None)
            feats.append({"type": "Feature", "properties": {"kind": "free space", "evidence_attempt": a,
                                                            "position": pa[0], "attempt": pa[1]},
                          "geometry": mapping(free)})
    for e in rec.log:
        if "point" in e:
            props = {"kind": "contact", **{k: e[k] for k in ("t", "position", "attempt", "joint", "link", "s",
                                                             "s_std", "kept", "chi2") if k in e},
                     "reason": e.get("reason", ""), "true_links": e["true_links"],
                     "localisation_error_m": (float(np.hypot(*(np.subtract(e["point"], e["true_point"]))))
                                              if "true_point" in e else None),
                     "nearest_true_contact_m": _nearest_true(e)}
            feats.append({"type": "Feature", "properties": props, "geometry": mapping(Point(e["point"]))})
    write_json_atomic(path, _nan_to_none({"type": "FeatureCollection", "features": feats}))


def _nearest_true(entry) -> float | None:
    """Distance from a localised contact to the nearest point where the object truly touched the arm."""
    pts = np.asarray(entry.get("true_points") or [], float).reshape(-1, 2)
    if "point" not in entry or not len(pts):
        return None
    return float(np.min(np.hypot(*(pts - np.asarray(entry["point"], float)).T)))


def _false_kept(result, verdicts) -> int | None:
    """How many contacts the model kept came from detections the ground truth judges false."""
    if result.evidence is None:
        return None
    false_sweeps = {(s.position + 1, s.attempt + 1, s.joint) for s, v in zip(
        [s for s in result.sweeps if s.ended_by != "running"], verdicts) if v == "false positive"}
    return sum(1 for e in result.evidence.log if e["kept"] and (e["position"], e["attempt"], e["joint"]) in false_sweeps)


def _evidence_summary(result, false_kept) -> dict | None:
    rec = result.evidence
    if rec is None:
        return None
    log = rec.log
    errs = [float(np.hypot(*np.subtract(e["point"], e["true_point"]))) for e in log if "true_point" in e]
    located = [e for e in log if "point" in e and e.get("true_links")]
    nearest = [_nearest_true(e) for e in located]
    models = getattr(result, "touch_models", None) or []
    last = models[-1] if models else None
    return {"detections": len(log), "localised": sum(1 for e in log if "point" in e),
            "kept": sum(1 for e in log if e["kept"]),
            "dropped_by_model": len(last.dropped) if last is not None else 0,
            "false_contacts_kept": false_kept,
            "localisation_error_m": {"checked": len(errs), "median": float(np.median(errs)) if errs else None,
                                     "max": float(np.max(errs)) if errs else None},
            # every localisation made while the object touched the arm, against the nearest true
            # contact: the one above counts only those put on a link that touched
            "wrong_link": sum(1 for e in located if e["link"] not in e["true_links"]),
            "nearest_true_contact_m": {"checked": len(nearest),
                                       "median": float(np.median(nearest)) if nearest else None,
                                       "p90": float(np.percentile(nearest, 90)) if nearest else None,
                                       "max": float(np.max(nearest)) if nearest else None},
            "free_space_area_m2": float(rec.evidence.free_space().area),
            # how much of the true outline the detections touched (their contacts within half a
            # link radius), in the object's own frame
            "boundary_touched": rec.boundary_touched()}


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


def summary_of(result, scores: dict, false_kept: int | None = None) -> dict:
    """The ``summary.json`` of `result`, given its detection `scores` (without the per-sweep list).

    Parameters
    ----------
    result : octocosim.run.result.RunResult
        The run.
    scores : dict
        :func:`~octocosim.grasp.metrics.detection_scores` of the run, less its per-sweep list.
    false_kept : int, optional
        Contacts the model kept from detections judged false.
    """
    from ..grasp.metrics import intersection_over_union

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
        "iou": (intersection_over_union(recs[-1]["polygon"], result.true_initial)
                if recs and result.true_initial is not None else None),
        "hull_method": sc.hull.method,
        "planner": sc.sequence.planner,
        "area_error_ich_after_attempt": ([r.get("area_error_ich_initial") for r in recs]
                                         if sc.hull.method == "evidence" else None),
        "area_error_tight_after_attempt": ([r.get("area_error_tight_initial") for r in recs]
                                           if sc.hull.method == "evidence" else None),
        "iou_tight": (intersection_over_union(recs[-1]["tight"], result.true_initial)
                      if recs and "tight" in recs[-1] and result.true_initial is not None else None),
        "evidence": _evidence_summary(result, false_kept),
        "motion": getattr(result, "motion", None) or None,
        "plans": result.plans,
        "replanned_positions": result.replanned_positions,
        "converged": result.converged or None,
        "derived_defaults": result.derived_defaults,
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
        "calibration_cached": None if cal is None else bool(getattr(cal, "cached", False)),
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


def write_setup_failure(out: Path, scenario, error: BaseException) -> dict:
    """``summary.json`` of a run that stopped before it began (building the models, the compiler, a signal).

    Parameters
    ----------
    out : path-like
        The results directory.
    scenario : octocosim.files.scenario.Scenario
        What was to be run.
    error : BaseException
        Why it stopped.
    """
    from .figures import FIGURES

    interrupted = isinstance(error, KeyboardInterrupt)
    if isinstance(error, Terminated):
        reason = "terminated by signal SIGTERM"
    elif interrupted:
        reason = "interrupted by the user (Ctrl-C)"
    else:
        reason = " ".join(str(error).split()) or type(error).__name__
    summary = {"scenario": scenario.name, "status": "interrupted" if interrupted else "failed",
               "stopped": {"t": 0.0, "phase": "set-up", "reason": reason}, "attempts": 0,
               "area_error_after_attempt": [], "area_error": None, "mode": scenario.simulation.mode,
               "fmi_version": scenario.simulation.fmi_version, "results_complete": True}
    write_json_atomic(Path(out) / "summary.json", summary)
    for name in RESULT_FILES[1:] + FIGURES:
        (Path(out) / name).unlink(missing_ok=True)
    return summary
