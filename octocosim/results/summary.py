"""Summaries of results directories: the terminal lines, ``octocosim report`` and ``octocosim compare``."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["print_summary", "load_summary", "report_cli", "compare_cli", "compare_rows"]


def print_summary(summary: dict, out: Path) -> None:
    """A few lines for the terminal.

    Parameters
    ----------
    summary : dict
        A run's ``summary.json`` (:func:`~octocosim.results.writer.summary_of`).
    out : Path
        The results directory, named in the last line.
    """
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


def load_summary(directory) -> dict:
    """The ``summary.json`` of a results directory.

    Parameters
    ----------
    directory : path-like
        The results directory.

    Raises
    ------
    OctocosimError
        If it has no ``summary.json``, or one that is not valid JSON.
    """
    from ..errors import OctocosimError

    path = Path(directory) / "summary.json"
    if not path.is_file():
        raise OctocosimError(f"{directory}: no summary.json (not a results directory of 'octocosim run')")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise OctocosimError(f"{path}: not valid JSON ({e})") from None


def report_cli(args) -> int:
    """``octocosim report DIR``: rebuild the report from the files, without re-running.

    Parameters
    ----------
    args : argparse.Namespace
        ``directory``: the results directory.
    """
    out = Path(args.directory)
    summary = load_summary(out)
    from .figures import make_figures

    made = make_figures(out)
    print_summary(summary, out)
    for p in made:
        print(f"  wrote {p}")
    return 0


def compare_rows(a: dict, b: dict) -> list[tuple[str, object, object]]:
    """The rows ``octocosim compare`` prints: (label, first value, second value).

    Parameters
    ----------
    a, b : dict
        The two runs' ``summary.json``; a value either lacks is None.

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
    """``octocosim compare DIR1 DIR2``: two summaries side by side, with the difference.

    Parameters
    ----------
    args : argparse.Namespace
        ``first`` and ``second``: the two results directories.
    """
    a, b = load_summary(args.first), load_summary(args.second)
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
