"""Results directories: writing them, summarising them, drawing them.

A run writes plain files, each atomically: ``summary.json``,
``contacts.csv``, ``attempts.json``, ``trajectory.csv``,
``reconstruction.wkt`` and ``reconstruction.geojson``.  The pictures are
drawn from those files alone, so ``octocosim report DIR`` can redraw them
without re-running.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .evaluate import detection_scores
from .fileio import atomic_write, write_json_atomic

__all__ = ["write_results", "print_summary", "report_cli", "compare_cli", "compare_rows"]


def _write_csv(path: Path, header: list[str], rows) -> None:
    with atomic_write(path) as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in r])


def _nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return x


def write_results(run, out: Path) -> dict:
    """Write everything `run` gathered into `out`; returns the summary."""
    from shapely.geometry import mapping

    out = Path(out)
    n = run.n
    truth = np.array(run.truth) if run.truth else np.zeros((0, 3 + n))
    seq = getattr(run, "sequence", None)
    sweeps = seq.sweeps if seq else []
    detections = seq.detections if seq else []
    scores = detection_scores(sweeps, truth)

    # contacts.csv: each detection with the ground truth beside it.
    rows = []
    for d in detections:
        k = int(np.searchsorted(truth[:, 0], d.t - 1e-12)) if len(truth) else 0
        flags = truth[min(k, len(truth) - 1), 3:] if len(truth) else np.zeros(n)
        rows.append([d.t, d.position + 1, d.attempt + 1, d.joint, d.level, int(flags[d.joint - 1:].any()),
                     " ".join(str(i + 1) for i in np.flatnonzero(flags)), *d.q])
    _write_csv(out / "contacts.csv", ["t", "position", "attempt", "joint", "level", "true_contact_distal",
                                      "true_contact_links"] + [f"q{i + 1}" for i in range(n)], rows)
    judged = iter(scores.pop("sweeps"))
    _write_csv(out / "sweeps.csv", ["position", "attempt", "joint", "t_start", "t_end", "ended_by", "q_end",
                                    "first_true_touch", "first_loaded", "verdict", "approach"],
               [[s.position + 1, s.attempt + 1, s.joint, s.t_start, s.t_end, s.ended_by, s.q_end,
                 *(next(judged).values() if s.ended_by != "running" else ("", "", "running")), int(s.approach)]
                for s in sweeps])
    write_json_atomic(out / "attempts.json", {"base_poses": [list(b) for b in run.base_poses],
                                               "true_base_poses": [list(b) for b in run.true_base_poses],
                                               "object_initial_pose": list(run.scenario.object_pose),
                                               "object_final_pose": list(run.final_object_pose),
                                               "attempts": run.attempts})
    header = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
              + [f"tau{i + 1}" for i in range(n)] + [f"tau_cmd{i + 1}" for i in range(n)]
              + [f"q_ref{i + 1}" for i in range(n)] + ["object_x", "object_y", "object_heading"]
              + [f"contact{i + 1}" for i in range(n)]
              + [f"{'q_model' if run.scenario.detection.method == 'reference_model' else 'tau_ext'}{i + 1}"
                 for i in range(n)])
    _write_csv(out / "trajectory.csv", header, (r.tolist() for r in run.rows))

    recs = [r for r in run.reconstructions if "polygon" in r]
    if recs:
        poly = recs[-1]["polygon"]
        with atomic_write(out / "reconstruction.wkt") as f:
            f.write(poly.wkt + "\n")
        feats = [{"type": "Feature", "properties": {"after_attempt": r["after_attempt"],
                                                    "area_error_initial": r["area_error_initial"]},
                  "geometry": mapping(r["polygon"])} for r in recs]
        feats.append({"type": "Feature", "properties": {"name": "true object, initial pose"},
                      "geometry": mapping(run.object_spec.polygon(run.scenario.object_pose))})
        write_json_atomic(out / "reconstruction.geojson", {"type": "FeatureCollection", "features": feats})

    rows = np.array(run.rows) if run.rows else np.zeros((0, 1))
    disp = disp_first = 0.0
    if len(rows):
        xy = rows[:, 1 + 5 * n:3 + 5 * n]
        moved = np.hypot(*(xy - np.array(run.scenario.object_pose[:2])).T)
        disp = float(np.max(moved))
        starts = getattr(run, "position_start_times", [])
        first = rows[:, 0] < starts[1] if len(starts) > 1 else np.ones(len(rows), bool)
        disp_first = float(np.max(moved[first]))
    summary = {
        "scenario": run.scenario.name,
        "status": run.status,
        "stopped": run.where if run.status != "completed" else None,
        "n_links": n,
        "attempts": len(run.attempts),
        "area_error_after_attempt": [r["area_error_initial"] for r in recs],
        "area_error_final_pose_after_attempt": [r["area_error_final"] for r in recs],
        "area_error": recs[-1]["area_error_initial"] if recs else None,
        "area_error_vs_final_pose": recs[-1]["area_error_final"] if recs else None,
        "reconstruction_failures": [r for r in run.reconstructions if "polygon" not in r],
        "object_displacement_max_m": disp,
        "object_displacement_first_position_m": disp_first,
        "object_final_pose": list(run.final_object_pose),
        "detection": scores,
        "hull_configurations": run.scenario.hull.configurations,
        "detection_method": run.scenario.detection.method,
        "threshold_unit": run.scenario.detection.unit,
        "thresholds": None if run.thresholds is None else [float(v) for v in run.thresholds],
        "free_motion_error": [float(v) for v in getattr(run, "free_motion_error", [])],
        "simulated_time_s": run.sim_time,
        "wall_time_s": run.wall_time,
        "real_time_factor": run.sim_time / run.wall_time if run.wall_time > 0 else None,
        "mode": run.scenario.simulation.mode,
        "fmi_version": run.scenario.simulation.fmi_version,
        "base_poses": [list(b) for b in run.base_poses],
    }
    summary = _nan_to_none(summary)
    write_json_atomic(out / "summary.json", summary)
    try:
        from .figures import make_figures

        make_figures(out)
    except Exception as e:  # a figure must never cost the results
        summary["figure_error"] = str(e)
        write_json_atomic(out / "summary.json", summary)
    return summary


def print_summary(summary: dict, out: Path) -> None:
    """A few lines for the terminal."""
    s = summary
    print(f"scenario {s['scenario']}: {s['status']}"
          + (f" ({s['stopped'].get('reason')})" if s.get("stopped") else ""))
    if s["area_error_after_attempt"]:
        errs = ", ".join(f"{e:.1f}" for e in s["area_error_after_attempt"])
        print(f"  area error after each attempt (%): {errs}")
    d = s["detection"]

    def ratio(v):  # undefined (None) when nothing was detected, or nothing was there to detect
        return "n/a" if v is None else f"{v:.2f}"

    if d.get("precision") is not None or d.get("recall") is not None:
        delay = "n/a" if d.get("max_delay") is None else f"{1000 * d['max_delay']:.0f} ms"
        print(f"  contact detection: precision {ratio(d['precision'])}, recall {ratio(d['recall'])}, "
              f"max delay {delay}")
    print(f"  object displaced up to {1000 * s['object_displacement_max_m']:.1f} mm")
    if s.get("real_time_factor"):
        print(f"  {s['simulated_time_s']:.1f} s simulated in {s['wall_time_s']:.1f} s "
              f"(real-time factor {s['real_time_factor']:.1f})")
    print(f"  results in {out}")


def _load_summary(directory) -> dict:
    from .errors import OctocosimError

    path = Path(directory) / "summary.json"
    if not path.is_file():
        raise OctocosimError(f"{directory}: no summary.json (not a results directory of 'octocosim run')")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise OctocosimError(f"{path}: not valid JSON ({e})") from None


def report_cli(args) -> int:
    """``octocosim report DIR``: rebuild the report from the files, without re-running."""
    out = Path(args.directory)
    summary = _load_summary(out)
    from .figures import make_figures

    made = make_figures(out)
    print_summary(summary, out)
    for p in made:
        print(f"  wrote {p}")
    return 0


def compare_rows(a: dict, b: dict) -> list[tuple[str, object, object]]:
    """The rows ``octocosim compare`` prints: (label, first value, second value).

    Examples
    --------
    >>> a = {"scenario": "s", "area_error_after_attempt": [20.0, 9.0], "object_displacement_max_m": 0.01}
    >>> b = {"scenario": "t", "area_error_after_attempt": [18.0]}
    >>> [r for r in compare_rows(a, b) if r[0].startswith("area error after")]
    [('area error after attempt 1 (%)', 20.0, 18.0), ('area error after attempt 2 (%)', 9.0, None)]
    """
    def get(s, *keys):
        for k in keys:
            s = s.get(k) if isinstance(s, dict) else None
        return s

    def mm(v):
        return None if v is None else 1000.0 * v

    rows = [("scenario", a.get("scenario"), b.get("scenario")), ("status", a.get("status"), b.get("status")),
            ("mode", a.get("mode"), b.get("mode")), ("links", a.get("n_links"), b.get("n_links")),
            ("attempts", a.get("attempts"), b.get("attempts")),
            ("model built from", a.get("hull_configurations"), b.get("hull_configurations"))]
    ea, eb = a.get("area_error_after_attempt") or [], b.get("area_error_after_attempt") or []
    for k in range(max(len(ea), len(eb))):
        rows.append((f"area error after attempt {k + 1} (%)", ea[k] if k < len(ea) else None,
                     eb[k] if k < len(eb) else None))
    rows += [("final area error (%)", a.get("area_error"), b.get("area_error")),
             ("  vs the object's final pose (%)", a.get("area_error_vs_final_pose"),
              b.get("area_error_vs_final_pose"))]
    for key, label in (("precision", "detection precision"), ("recall", "detection recall"),
                       ("false_positives", "false detections"), ("false_negatives", "missed contacts")):
        rows.append((label, get(a, "detection", key), get(b, "detection", key)))
    rows += [("detection max delay (ms)", mm(get(a, "detection", "max_delay")), mm(get(b, "detection", "max_delay"))),
             ("object displacement max (mm)", mm(a.get("object_displacement_max_m")),
              mm(b.get("object_displacement_max_m")))]
    fa, fb = a.get("object_final_pose"), b.get("object_final_pose")
    rows.append(("object final pose", _pose(fa), _pose(fb)))
    rows += [("simulated time (s)", a.get("simulated_time_s"), b.get("simulated_time_s")),
             ("wall time (s)", a.get("wall_time_s"), b.get("wall_time_s")),
             ("real-time factor", a.get("real_time_factor"), b.get("real_time_factor"))]
    return rows


def _pose(p):
    return None if not p else "(" + ", ".join(f"{v:.4f}" for v in p) + ")"


def compare_cli(args) -> int:
    """``octocosim compare DIR1 DIR2``: two summaries side by side, with the difference."""
    a, b = _load_summary(args.first), _load_summary(args.second)
    rows = compare_rows(a, b)
    width = max(len(r[0]) for r in rows)
    wa = max(20, len(str(args.first)))
    wb = max(20, len(str(args.second)))
    print(f"{'':{width}}  {str(args.first):>{wa}}  {str(args.second):>{wb}}  {'difference':>12}")
    for label, va, vb in rows:
        diff = ""
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(va, bool):
            diff = _fmt(vb - va)
        print(f"{label:{width}}  {_fmt(va):>{wa}}  {_fmt(vb):>{wb}}  {diff:>12}")
    return 0


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
