"""Results directories: writing them, summarising them, drawing them.

A run writes plain files, each atomically: ``summary.json``,
``contacts.csv``, ``attempts.json``, ``trajectory.csv``,
``reconstruction.wkt`` and ``reconstruction.geojson``.  The pictures are
drawn from those files alone, so ``octocosim report DIR`` can redraw them
without re-running.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from .fileio import atomic_write, write_json_atomic

__all__ = ["write_results", "print_summary", "make_figures", "report_cli", "compare_cli", "detection_scores"]


def detection_scores(sweeps, truth: np.ndarray, tolerance: float = 0.02) -> dict:
    """Score detected contacts against the object model's ground-truth contact flags.

    Each sweep of joint j is judged by whether any link from j to the tip
    truly touched the object while it moved.  A sweep that ended on a
    detection is a true positive if such a contact existed at the detection
    time or within `tolerance` seconds before it, else a false positive; a
    sweep that ran to its end although a contact occurred is a false
    negative.  The delay is the detection time minus the first true contact
    in the sweep.

    Parameters
    ----------
    sweeps : list of SweepRecord
    truth : array, shape (steps, 2 + n)
        Per control step: time, moving joint (0-based, -1 if none), then the
        n links' true contact flags.

    Examples
    --------
    >>> from octocosim.octograsp import SweepRecord
    >>> t = np.arange(0, 1.0, 0.001)
    >>> flags = (t >= 0.5).astype(float)
    >>> truth = np.column_stack([t, np.zeros_like(t), flags])
    >>> s = detection_scores([SweepRecord(0, 0, 1, 0.0, 0.51, "contact")], truth)
    >>> s["precision"], s["recall"], round(s["max_delay"], 3)
    (1.0, 1.0, 0.01)
    """
    tp = fp = fn = 0
    delays = []
    t = truth[:, 0] if len(truth) else np.zeros(0)
    for s in sweeps:
        if s.ended_by == "running":
            continue
        j = s.joint - 1
        window = (t >= s.t_start - 1e-9) & (t <= s.t_end + 1e-9)
        touching = truth[window, 2 + j:].any(axis=1) if window.any() else np.zeros(0, bool)
        if s.ended_by == "contact":
            recent = window & (t >= s.t_end - tolerance - 1e-9)
            if truth[recent, 2 + j:].any():
                tp += 1
                delays.append(float(s.t_end - t[window][np.argmax(touching)]))
            else:
                fp += 1
        elif touching.any():
            fn += 1
    return {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "precision": tp / (tp + fp) if tp + fp else float("nan"),
            "recall": tp / (tp + fn) if tp + fn else float("nan"),
            "max_delay": max(delays) if delays else float("nan"),
            "mean_delay": float(np.mean(delays)) if delays else float("nan")}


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
    truth = np.array(run.truth) if run.truth else np.zeros((0, 2 + n))
    seq = getattr(run, "sequence", None)
    sweeps = seq.sweeps if seq else []
    detections = seq.detections if seq else []
    scores = detection_scores(sweeps, truth)

    # contacts.csv: each detection with the ground truth beside it.
    rows = []
    for d in detections:
        k = int(np.searchsorted(truth[:, 0], d.t - 1e-12)) if len(truth) else 0
        flags = truth[min(k, len(truth) - 1), 2:] if len(truth) else np.zeros(n)
        rows.append([d.t, d.position + 1, d.attempt + 1, d.joint, d.error, int(flags[d.joint - 1:].any()),
                     " ".join(str(i + 1) for i in np.flatnonzero(flags)), *d.q])
    _write_csv(out / "contacts.csv", ["t", "position", "attempt", "joint", "error_rad", "true_contact_distal",
                                      "true_contact_links"] + [f"q{i + 1}" for i in range(n)], rows)
    _write_csv(out / "sweeps.csv", ["position", "attempt", "joint", "t_start", "t_end", "ended_by", "q_end"],
               [[s.position + 1, s.attempt + 1, s.joint, s.t_start, s.t_end, s.ended_by, s.q_end] for s in sweeps])
    write_json_atomic(out / "attempts.json", {"base_poses": [list(b) for b in run.base_poses],
                                               "object_initial_pose": list(run.scenario.object_pose),
                                               "object_final_pose": list(run.final_object_pose),
                                               "attempts": run.attempts})
    header = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
              + [f"tau{i + 1}" for i in range(n)] + [f"tau_cmd{i + 1}" for i in range(n)]
              + [f"q_ref{i + 1}" for i in range(n)] + ["object_x", "object_y", "object_heading"]
              + [f"contact{i + 1}" for i in range(n)])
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
    disp = 0.0
    if len(rows):
        xy = rows[:, 1 + 5 * n:3 + 5 * n]
        disp = float(np.max(np.hypot(*(xy - np.array(run.scenario.object_pose[:2])).T)))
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
        "object_final_pose": list(run.final_object_pose),
        "detection": scores,
        "thresholds_rad": None if run.thresholds is None else [float(v) for v in run.thresholds],
        "free_motion_error_rad": [float(v) for v in getattr(run, "free_motion_error", [])],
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
    if d.get("precision") is not None:
        print(f"  contact detection: precision {d['precision']:.2f}, recall {d['recall']:.2f}, "
              f"max delay {1000 * (d['max_delay'] or 0):.0f} ms")
    print(f"  object displaced up to {1000 * s['object_displacement_max_m']:.1f} mm")
    if s.get("real_time_factor"):
        print(f"  {s['simulated_time_s']:.1f} s simulated in {s['wall_time_s']:.1f} s "
              f"(real-time factor {s['real_time_factor']:.1f})")
    print(f"  results in {out}")


def make_figures(out: Path) -> list[Path]:
    """Draw the pictures of a results directory from its files; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from shapely import wkt as shapely_wkt
    from shapely.geometry import shape

    out = Path(out)
    att = json.loads((out / "attempts.json").read_text())
    made = []
    fig, ax = plt.subplots(figsize=(6, 6))
    truth_poly = None
    gj = out / "reconstruction.geojson"
    if gj.exists():
        feats = json.loads(gj.read_text())["features"]
        truth_poly = shape(feats[-1]["geometry"])
    if truth_poly is not None:
        x, y = truth_poly.exterior.xy
        ax.plot(x, y, "k--", lw=1.2, label="true object (initial)")
    cmap = plt.get_cmap("viridis")
    for k, a in enumerate(att["attempts"]):
        p = np.array(a["points"])
        ax.plot(p[:, 0], p[:, 1], "-o", ms=3, lw=1.5, color=cmap(k / max(1, len(att["attempts"]) - 1)),
                label=f"P{a['position']} attempt {a['attempt']}")
    if (out / "reconstruction.wkt").exists():
        poly = shapely_wkt.loads((out / "reconstruction.wkt").read_text())
        x, y = poly.exterior.xy
        ax.fill(x, y, color="tab:red", alpha=0.25, label="reconstruction")
        ax.plot(x, y, color="tab:red", lw=1.5)
    traj = out / "trajectory.csv"
    if traj.exists():
        data = np.genfromtxt(traj, delimiter=",", names=True)
        if data.size > 1:
            ax.plot(data["object_x"], data["object_y"], color="k", lw=1, label="object centre path")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("End configurations and reconstruction")
    path = out / "end_configurations.png"
    _save(fig, path)
    made.append(path)
    plt.close(fig)
    return made


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    with atomic_write(path, "wb") as f:
        f.write(buf.getvalue())


def report_cli(args) -> int:
    """``octocosim report DIR``: redraw the pictures from the files."""
    for p in make_figures(Path(args.directory)):
        print(f"wrote {p}")
    return 0


def compare_cli(args) -> int:
    """``octocosim compare DIR1 DIR2``: two summaries side by side."""
    a = json.loads((Path(args.first) / "summary.json").read_text())
    b = json.loads((Path(args.second) / "summary.json").read_text())
    keys = ["scenario", "status", "attempts", "area_error", "area_error_vs_final_pose",
            "object_displacement_max_m", "simulated_time_s", "wall_time_s", "real_time_factor"]
    width = max(len(k) for k in keys)
    print(f"{'':{width}}  {args.first:>20}  {args.second:>20}")
    for k in keys:
        print(f"{k:{width}}  {_fmt(a.get(k)):>20}  {_fmt(b.get(k)):>20}")
    return 0


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
