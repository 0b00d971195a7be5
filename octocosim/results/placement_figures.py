"""The placement study's picture: each run's final error per object and method, and how the error falls with the attempts.

:func:`plot_placements` draws what ``octocosim bench placements`` tabulates
(:func:`~octocosim.studies.placements.placement_table`), one row of panels
per arm: on the left every run's final area error, per object and method,
with the median marked; on the right the median error after each attempt
per method on a logarithmic scale, with every run's own curve faint behind
it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files.atomic import save_figure

__all__ = ["plot_placements"]

#: (method, schedule, the summary's per-attempt series, colour)
_METHODS = (("evidence+planned", "planned", "area_error_after_attempt", "tab:red"),
            ("tight+planned", "planned", "area_error_tight_after_attempt", "tab:orange"),
            ("evidence+fixed", "fixed", "area_error_after_attempt", "tab:blue"),
            ("tight+fixed", "fixed", "area_error_tight_after_attempt", "tab:cyan"),
            ("ich+fixed", "fixed", "area_error_ich_after_attempt", "tab:gray"))


def _series(row, key) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in (row["summary"].get(key) or [])], float)


def plot_placements(rows: list[dict], path) -> Path:
    """Final area error per object and method, and the error after each attempt, per arm.

    Parameters
    ----------
    rows : list of dict
        One per run, as :func:`~octocosim.studies.placements.run_placements` returns them
        (``arm``, ``object``, ``schedule`` and the run's ``summary``).
    path : path-like
        The PNG to write.

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile
    >>> s = {"area_error_after_attempt": [60.0, 30.0, 20.0], "area_error_tight_after_attempt": [90.0, 25.0, 12.0],
    ...      "area_error_ich_after_attempt": [80.0, 70.0, 90.0]}
    >>> rows = [{"arm": 4, "object": o, "schedule": k, "summary": s} for o in ("square", "triangle")
    ...         for k in ("planned", "fixed")]
    >>> plot_placements(rows, Path(tempfile.mkdtemp()) / "placements.png").read_bytes()[:4]
    b'\\x89PNG'
    """
    from .figures import _plt

    plt = _plt()
    arms = sorted({r["arm"] for r in rows})
    fig, axes = plt.subplots(len(arms), 2, figsize=(12, 3.8 * len(arms)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.4, 1]})
    width = 0.8 / len(_METHODS)
    for row_axes, arm in zip(axes, arms):
        left, right = row_axes
        objects = list(dict.fromkeys(r["object"] for r in rows if r["arm"] == arm))
        top = 0.0
        for m, (method, schedule, key, colour) in enumerate(_METHODS):
            sel = [r for r in rows if r["arm"] == arm and r["schedule"] == schedule]
            for i, obj in enumerate(objects):
                final = [s[np.isfinite(s)][-1] for s in (_series(r, key) for r in sel if r["object"] == obj)
                         if np.isfinite(s).any()]
                x = i + (m - (len(_METHODS) - 1) / 2) * width
                if final:
                    left.plot(np.full(len(final), x), final, "o", ms=3.5, color=colour, alpha=0.7,
                              label=method if i == 0 else None)
                    left.plot([x - width / 2, x + width / 2], [np.median(final)] * 2, "-", color=colour, lw=2)
            curves = [s for s in (_series(r, key) for r in sel) if len(s)]
            if curves:
                n = max(len(c) for c in curves)
                grid = np.full((len(curves), n), np.nan)
                for j, c in enumerate(curves):
                    grid[j, :len(c)] = c
                    right.plot(np.arange(1, len(c) + 1), c, "-", color=colour, lw=0.6, alpha=0.25)
                with np.errstate(all="ignore"):
                    med = np.nanmedian(grid, axis=0)
                right.plot(np.arange(1, n + 1), med, "-o", ms=3, color=colour, lw=2, label=method)
                top = max(top, float(np.nanmax(med)) if np.isfinite(med).any() else 0.0)
        left.set_xticks(range(len(objects)))
        left.set_xticklabels(objects)
        left.set_ylabel("final area error (%)")
        left.set_ylim(bottom=0.0)
        left.grid(alpha=0.3, axis="y")
        left.legend(fontsize=7, ncol=2)
        left.set_title(f"{arm}-link arm: each run's final error (bar: median)", fontsize=10)
        right.set_xlabel("attempt")
        right.set_ylabel("area error (%, log scale)")
        # logarithmic: the paper's hull starts hundreds of percent off where the others start near 100
        right.set_yscale("log")
        right.set_ylim(1.0, max(100.0, 1.5 * top))
        right.grid(alpha=0.3)
        right.legend(fontsize=7)
        right.set_title(f"{arm}-link arm: after each attempt (median; faint: each run)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
