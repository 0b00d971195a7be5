"""Figures of a grasp report: the wraps with their contact forces, and the force held against direction."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["grasp_cli", "grasp_figure", "write_grasp"]


def _draw_grasp(ax, scene, plan, truth, hold, title):
    pts = np.asarray(scene.arm.link_points(hold.q_held if hold is not None else plan.q))
    # the object where the grasp held it (the approach and the squeeze may have moved it)
    held_at = scene.object_spec.polygon(hold.hold_pose) if hold is not None else truth
    x, y = held_at.exterior.xy
    ax.fill(x, y, color="0.85", label="true object, as held")
    mx, my = plan.polygon.exterior.xy
    ax.plot(mx, my, "b--", lw=1.0, label="planned on")
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="0.3", ms=2, lw=2.5, label="arm, as it held")
    if hold is not None:
        # each link's contact force on the object, at the last period held, drawn at its link's middle
        f = hold.contact_forces
        mids = 0.5 * (pts[:-1] + pts[1:])
        big = max(float(np.max(np.hypot(*f.T))), 1e-9)
        scale = 0.05 / big
        for m, fk in zip(mids, f):
            if np.hypot(*fk) > 1e-3:
                ax.arrow(m[0], m[1], fk[0] * scale, fk[1] * scale, color="r", width=5e-4, head_width=4e-3)
    b = np.asarray(truth.bounds)
    pad = 0.08
    ax.set_xlim(b[0] - pad, b[2] + pad)
    ax.set_ylim(b[1] - pad, b[3] + pad)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")


def grasp_figure(report):
    """Three panels: the model's grasp and the true shape's grasp with contact forces, and force held by direction.

    Parameters
    ----------
    report : octocosim.run.grasp_run.GraspReport
        What :func:`~octocosim.run.grasp_run.grasp` measured.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scene = report.scene
    truth = scene.object_spec.polygon(report.object_pose)
    fig = plt.figure(figsize=(13, 4.4))
    for k, plan in enumerate((report.model, report.truth)):
        ax = fig.add_subplot(1, 3, k + 1)
        weakest = min(plan.holds, key=lambda h: h.held) if plan.holds else None
        held = f", weakest {weakest.held:.2f} N at {math.degrees(weakest.direction):.0f} deg" if weakest else ""
        _draw_grasp(ax, scene, plan, truth, weakest,
                    f"planned on the {'model' if plan.shape == 'model' else 'true shape'}: epsilon "
                    f"{plan.quality:.2f} N (on truth {plan.quality_on_truth:.2f})\n{held.lstrip(', ')}")
    ax = fig.add_subplot(1, 3, 3, projection="polar")
    a = np.asarray(report.directions)
    for plan, style in ((report.model, "b-o"), (report.truth, "k-s")):
        held = np.array([h.held for h in plan.holds])
        ax.plot(np.append(a, a[:1]), np.append(held, held[:1]), style, ms=4, label=f"held, {plan.shape}")
    pred = np.array(report.truth.predicted)
    ax.plot(np.append(a, a[:1]), np.append(pred, pred[:1]), "k:x", label="predicted, truth")
    ax.plot(np.linspace(0, 2 * np.pi, 73), np.full(73, report.table_hold), color="0.6", lw=1, label="table alone")
    ax.set_title("force held (N) against direction", fontsize=9)
    ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.25, -0.15))
    fig.tight_layout()
    return fig


def write_grasp(report, out_dir) -> list[Path]:
    """Write ``grasp.json`` and ``grasp.png`` into `out_dir` (atomically); returns their paths.

    Parameters
    ----------
    report : octocosim.run.grasp_run.GraspReport
        The report.
    out_dir : path-like
        Directory (created if missing).
    """
    from ..files.atomic import save_figure, write_json_atomic

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    return [write_json_atomic(d / "grasp.json", report.to_dict()),
            save_figure(grasp_figure(report), d / "grasp.png")]


def grasp_cli(args) -> int:
    """``octocosim grasp``: the grasp of a scenario's exploration, into ``grasp.json`` and ``grasp.png``.

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``run`` (a finished run's directory or None), ``output``, ``directions``, ``set``
        (field overrides), ``quiet``.
    """
    import os

    from ..errors import OctocosimError
    from ..files.scenario import load_scenario
    from ..run.grasp_run import grasp
    from .reader import load_results

    sc = load_scenario(args.scenario, dict(getattr(args, "set", None) or []))
    model = pose = None
    if args.run is not None:
        res = load_results(args.run)
        if not res.reconstructions:
            raise OctocosimError(f"{args.run}: no reconstruction.geojson with a model to grasp")
        if res.summary.get("scenario") not in (None, sc.name):
            raise OctocosimError(f"{args.run}: a run of {res.summary.get('scenario')!r}, not of {sc.name!r}")
        model, pose = res.reconstructions[-1][1], res.object_final_pose
    report = grasp(sc, model, pose, directions=args.directions, progress=not args.quiet)
    out = args.output or args.run or os.path.join("results", sc.name)
    paths = write_grasp(report, out)
    if not args.quiet:
        for plan in (report.model, report.truth):
            held = ", ".join(f"{h.held:.2f}" for h in plan.holds)
            print(f"{plan.shape}: epsilon {plan.quality:.3f} N (on the true object {plan.quality_on_truth:.3f} N), "
                  f"held {held} N")
        print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0
