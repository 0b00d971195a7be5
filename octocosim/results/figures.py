"""The pictures of a results directory, drawn from its files alone.

A run writes plain files (``summary.json``, ``attempts.json``,
``trajectory.csv``, ``reconstruction.geojson``, ...); this module draws the
paper's figures from what :func:`octocosim.results.reader.load_results`
reads back:

* ``end_configurations.png`` -- every attempt's end configuration with the
  true object and the final reconstruction (paper Figures 12, 15, 17);
* ``reconstruction_steps.png`` -- the reconstruction after each attempt,
  as small multiples (Figure 13);
* ``displacement.png`` -- how far the object was pushed, over time
  (Figure 14);
* ``motion.png`` -- with ``hull.motion``: the object's displacement and turn
  per attempt estimated from the touch evidence beside the truth, and the
  estimated shape in the object's frame coloured by its boundary uncertainty;
* ``area_error.png`` -- the area error after each attempt, against the
  object's initial and final poses.

Because nothing here needs the simulation, ``octocosim report DIR`` redraws
a report without re-running.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..files.atomic import save_figure
from .reader import Results, load_results, moved_polygon

__all__ = ["FIGURES", "plot_end_configurations", "plot_reconstruction_steps", "plot_displacement", "plot_motion",
           "plot_area_error", "make_figures"]

FIGURES = ("end_configurations.png", "reconstruction_steps.png", "displacement.png", "area_error.png",
           "motion.png")


# -- drawing helpers -----------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _outline(ax, poly, **kw):
    if poly is None or poly.is_empty:
        return
    for g in getattr(poly, "geoms", [poly]):
        x, y = g.exterior.xy
        ax.plot(x, y, **kw)


def _fill(ax, poly, color, alpha, label=None):
    if poly is None or poly.is_empty:
        return
    for k, g in enumerate(getattr(poly, "geoms", [poly])):
        x, y = g.exterior.xy
        ax.fill(x, y, color=color, alpha=alpha, lw=0, label=label if k == 0 else None)
        ax.plot(x, y, color=color, lw=1.2)


def _colours(n: int):
    cmap = _plt().get_cmap("viridis")
    return [cmap(k / max(1, n - 1) * 0.9) for k in range(n)]


def _frame(ax):
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)


def _truth_final(r: Results):
    if r.truth is None:
        return None
    return moved_polygon(r.truth, r.object_initial_pose, r.object_final_pose)


# -- the figures ---------------------------------------------------------------------------------
def plot_end_configurations(r: Results, path) -> Path:
    """End configurations of all attempts, the true object and the reconstruction (Figures 12, 15, 17).

    Each attempt is a chain of links with a dot at every joint; the true
    object is dashed at its initial pose and dotted where the arm left it;
    the final reconstruction is filled; the object centre's path is drawn
    when the trajectory was recorded.  When the model was also built from
    the arm at each detected contact (``hull.configurations: contacts``),
    those configurations are drawn faintly, within the frame of the end
    configurations.

    Parameters
    ----------
    r : Results
        What :func:`~octocosim.results.reader.load_results` read from the results directory.
    path : path-like
        The PNG to write.

    Examples
    --------
    >>> import tempfile
    >>> from shapely.geometry import box
    >>> r = Results(attempts=[{"position": 1, "attempt": 1, "t": 1.0, "base_pose": [0, 0, 0],
    ...                        "points": [[0, 0], [0.1, 0], [0.1, 0.1]]}],
    ...             reconstructions=[(1, box(0.11, 0.01, 0.2, 0.1))], truth=box(0.11, 0.01, 0.21, 0.11))
    >>> plot_end_configurations(r, Path(tempfile.mkdtemp()) / "end.png").stat().st_size > 0
    True
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    _outline(ax, r.truth, color="k", ls="--", lw=1.4, label="true object (initial pose)")
    if r.truth is not None and r.object_final_pose != r.object_initial_pose:
        _outline(ax, _truth_final(r), color="0.45", ls=":", lw=1.4, label="true object (final pose)")
    for k, (a, c) in enumerate(zip(r.attempts, _colours(len(r.attempts)))):
        p = np.asarray(a["points"], float)
        ax.plot(p[:, 0], p[:, 1], "-o", ms=2.5 if len(p) > 10 else 4, lw=1.4, color=c,
                label=f"position {a['position']}, attempt {a['attempt']}")
        ax.plot(p[0, 0], p[0, 1], "s", color=c, ms=7)
    if r.reconstructions:
        _fill(ax, r.reconstructions[-1][1], "tab:red", 0.25, "reconstruction")
    if len(r.object_xy) > 1:
        ax.plot(r.object_xy[:, 0], r.object_xy[:, 1], color="k", lw=1.0, label="object centre path")
    if r.summary.get("hull_configurations") == "contacts":
        # A straight arm stopped at its first contact reaches far past the wrap: keep the frame.
        ax.set_autoscale_on(False)
        label = "arm at each detected contact"
        for a, c in zip(r.attempts, _colours(len(r.attempts))):
            for p in a.get("contact_points", []):
                p = np.asarray(p, float)
                ax.plot(p[:, 0], p[:, 1], "-", lw=0.6, alpha=0.25, color=c, label=label)
                label = None
    _frame(ax)
    errs = r.area_errors()
    title = f"{r.name}: end configurations" if r.name else "End configurations"
    if errs:
        title += f" (area error {errs[-1]:.1f} %)"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best", ncol=2 if len(r.attempts) > 6 else 1)
    return save_figure(fig, path)


def plot_reconstruction_steps(r: Results, path) -> Path:
    """Small multiples: the reconstruction after each attempt (Figure 13).

    Panel k shows the end configurations gathered so far (the newest
    strong, earlier ones faint), the true object dashed and the inverse
    convex hull of attempts 1..k filled, titled with its area error.

    Parameters
    ----------
    r : Results
        What :func:`~octocosim.results.reader.load_results` read from the results directory.
    path : path-like
        The PNG to write.

    Examples
    --------
    >>> import tempfile
    >>> from shapely.geometry import box
    >>> att = [{"position": 1, "attempt": k, "t": k, "base_pose": [0, 0, 0],
    ...         "points": [[0, 0], [0.1, 0], [0.1, 0.1]]} for k in (1, 2)]
    >>> r = Results(attempts=att, reconstructions=[(1, box(0, 0, 1, 1)), (2, box(0, 0, 1, 1))],
    ...             truth=box(0, 0, 1, 1))
    >>> plot_reconstruction_steps(r, Path(tempfile.mkdtemp()) / "steps.png").suffix
    '.png'
    """
    plt = _plt()
    recs = dict(r.reconstructions)
    n = max(1, len(r.attempts))
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False,
                             sharex=True, sharey=True)
    errs = r.area_errors()
    err_of = {k: e for (k, _), e in zip(r.reconstructions, errs)}
    box = None
    if r.truth is not None:
        polys = [r.truth] + [p for p in recs.values()]
        b = np.array([p.bounds for p in polys])
        pad = 0.35 * max(b[:, 2].max() - b[:, 0].min(), b[:, 3].max() - b[:, 1].min())
        box = (b[:, 0].min() - pad, b[:, 1].min() - pad, b[:, 2].max() + pad, b[:, 3].max() + pad)
    colours = _colours(len(r.attempts))
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= len(r.attempts):
            ax.axis("off")
            continue
        for j in range(k + 1):
            p = np.asarray(r.attempts[j]["points"], float)
            ax.plot(p[:, 0], p[:, 1], "-", lw=1.3 if j == k else 0.8, color=colours[j],
                    alpha=1.0 if j == k else 0.35)
        _outline(ax, r.truth, color="k", ls="--", lw=1.1)
        if k + 1 in recs:
            _fill(ax, recs[k + 1], "tab:red", 0.25)
        a = r.attempts[k]
        title = f"after attempt {k + 1} (P{a['position']})"
        if k + 1 in err_of and err_of[k + 1] is not None:
            title += f": {err_of[k + 1]:.1f} %"
        ax.set_title(title, fontsize=8)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        if box is not None:
            ax.set_xlim(box[0], box[2])
            ax.set_ylim(box[1], box[3])
    fig.suptitle("Reconstruction after each attempt" + (f" - {r.name}" if r.name else ""), fontsize=10)
    return save_figure(fig, path)


def plot_displacement(r: Results, path) -> Path:
    """The object's displacement from its initial pose over time (Figure 14).

    Distance of the centre (mm) and change of heading (degrees), with the
    times of the recorded attempts marked.

    Parameters
    ----------
    r : Results
        What :func:`~octocosim.results.reader.load_results` read from the results directory.
    path : path-like
        The PNG to write.

    Examples
    --------
    >>> import tempfile
    >>> t = np.linspace(0, 10, 50)
    >>> r = Results(time=t, object_xy=np.column_stack([0.2 + 1e-3 * t, 0.1 + 0 * t]),
    ...             object_heading=0.01 * t, object_initial_pose=(0.2, 0.1, 0.0))
    >>> plot_displacement(r, Path(tempfile.mkdtemp()) / "disp.png").exists()
    True
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x0, y0, th0 = r.object_initial_pose
    if len(r.time):
        d = 1000.0 * np.hypot(r.object_xy[:, 0] - x0, r.object_xy[:, 1] - y0)
        ax.plot(r.time, d, color="tab:blue", lw=1.3, label="centre displacement")
        ax2 = ax.twinx()
        ax2.plot(r.time, np.degrees(r.object_heading - th0), color="tab:orange", lw=1.0, alpha=0.8,
                 label="heading change")
        ax2.set_ylabel("heading change (deg)", color="tab:orange")
        ax.set_ylim(bottom=0.0)
    for k, a in enumerate(r.attempts):
        ax.axvline(a["t"], color="0.5", lw=0.8, ls=":")
        ax.text(a["t"], 1.0, f" {k + 1}", transform=ax.get_xaxis_transform(), fontsize=7, va="top",
                color="0.3")
    for k in r.position_starts():
        # The base moves right after the previous position's last attempt.
        ax.axvline(r.attempts[k - 2]["t"], color="tab:red", lw=1.0, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("displacement (mm)", color="tab:blue")
    ax.grid(alpha=0.3)
    ax.set_title("Object displacement (dotted: attempt recorded, dashed: base moved)" + (f" - {r.name}" if r.name else ""),
                 fontsize=10)
    return save_figure(fig, path)


def plot_area_error(r: Results, path) -> Path:
    """Area error after each attempt, against the object's initial and final poses.

    Vertical lines mark where the base moved to a new position.

    Parameters
    ----------
    r : Results
        What :func:`~octocosim.results.reader.load_results` read from the results directory.
    path : path-like
        The PNG to write.

    Examples
    --------
    >>> import tempfile
    >>> r = Results(summary={"area_error_after_attempt": [20.0, 9.0, 4.0],
    ...                      "area_error_final_pose_after_attempt": [21.0, 10.0, 5.0]})
    >>> plot_area_error(r, Path(tempfile.mkdtemp()) / "err.png").name
    'err.png'
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    init = r.area_errors("initial")
    final = r.area_errors("final")
    k = np.arange(1, len(init) + 1)
    if len(init):
        ax.plot(k, init, "-o", color="tab:red", label="vs initial pose")
        for x, e in zip(k, init):
            ax.annotate(f"{e:.1f}", (x, e), textcoords="offset points", xytext=(0, 5), ha="center", fontsize=7)
    if len(final) == len(init) and len(final):
        ax.plot(k, final, "--s", ms=4, color="tab:gray", label="vs final pose")
    for s in r.position_starts():
        ax.axvline(s - 0.5, color="k", lw=0.8, ls=":")
    ax.set_xlabel("attempt")
    ax.set_ylabel("area error (%)")
    ax.set_ylim(bottom=0.0)
    if len(init):
        ax.set_xticks(k)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Area error after each attempt (dotted: new base position)" + (f" - {r.name}" if r.name else ""),
                 fontsize=10)
    return save_figure(fig, path)


def plot_motion(r: Results, path) -> Path:
    """The object's motion per attempt, estimated beside true, and the shape with its uncertainty.

    Parameters
    ----------
    r : Results
        A results directory whose ``summary.json`` has a ``motion`` report (``hull.motion``).
    path : path-like
        The PNG.

    Examples
    --------
    >>> import tempfile
    >>> ring = [[0.1 * np.cos(a), 0.1 * np.sin(a)] for a in np.linspace(0, 6.2, 40)]
    >>> m = {"attempts": [[1, 1], [1, 2]], "estimated": [[0, 0, 0], [1e-3, 0, 0.01]],
    ...      "true": [[0, 0, 0], [1.2e-3, 1e-4, 0.012]], "boundary": ring,
    ...      "boundary_uncertainty_m": list(np.linspace(1e-4, 5e-3, 40))}
    >>> plot_motion(Results(summary={"motion": m}), Path(tempfile.mkdtemp()) / "motion.png").suffix
    '.png'
    """
    plt = _plt()
    m = r.summary["motion"]
    est, true = np.asarray(m["estimated"], float), np.asarray(m["true"], float)
    k = np.arange(1, len(est) + 1)
    labels = [f"{a[0]}.{a[1]}" for a in m.get("attempts", [])] or [str(i) for i in k]
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.2))
    ax = axes[0]
    for j, (name, colour) in enumerate((("dx", "C0"), ("dy", "C1"))):
        ax.plot(k, 1e3 * est[:, j], "o-", color=colour, label=f"{name} estimated")
        ax.plot(k, 1e3 * true[:, j], "s--", color=colour, mfc="none", label=f"{name} true")
    ax.set_ylabel("displacement of the model's centroid (mm)")
    ax = axes[1]
    ax.plot(k, est[:, 2], "o-", color="C2", label="estimated")
    ax.plot(k, true[:, 2], "s--", color="C2", mfc="none", label="true")
    ax.set_ylabel("heading change (rad)")
    for ax, title in zip(axes[:2], ("position", "heading")):
        ax.set_xticks(k)
        ax.set_xticklabels(labels)
        ax.set_xlabel("attempt (position.attempt)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"Object {title} since the first attempt", fontsize=10)
    ax = axes[2]
    b = np.asarray(m.get("boundary", []), float).reshape(-1, 2)
    u = np.asarray(m.get("boundary_uncertainty_m", []), float)
    if r.truth is not None:
        _outline(ax, r.truth, color="0.5", lw=2.0, label="true object, initial pose")
    if len(b):
        ring = np.vstack([b, b[:1]])
        ax.plot(ring[:, 0], ring[:, 1], color="k", lw=0.6)
        sc = ax.scatter(b[:, 0], b[:, 1], c=1e3 * u, s=10, cmap="viridis", zorder=3)
        fig.colorbar(sc, ax=ax, label="boundary uncertainty (mm)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title("Shape in the object's frame (first attempt)", fontsize=10)
    if r.truth is not None:
        ax.legend(fontsize=8, loc="best")
    fig.suptitle("Motion estimated from touch alone" + (f" - {r.name}" if r.name else ""), fontsize=11)
    return save_figure(fig, path)


def make_figures(directory) -> list[Path]:
    """Draw every picture of a results directory from its files; returns the paths written.

    Parameters
    ----------
    directory : path-like
        A results directory; the pictures are written into it, each only if its data are there.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> _ = (d / "summary.json").write_text('{"scenario": "s", "area_error_after_attempt": [12.5]}')
    >>> [p.name for p in make_figures(d)]
    ['area_error.png']
    """
    d = Path(directory)
    r = load_results(d)
    made = []
    if r.attempts:
        made.append(plot_end_configurations(r, d / FIGURES[0]))
        made.append(plot_reconstruction_steps(r, d / FIGURES[1]))
    if len(r.time) or r.attempts:
        made.append(plot_displacement(r, d / FIGURES[2]))
    if r.area_errors():
        made.append(plot_area_error(r, d / FIGURES[3]))
    if (r.summary.get("motion") or {}).get("estimated"):
        made.append(plot_motion(r, d / FIGURES[4]))
    return made
