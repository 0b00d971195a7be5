"""The placement benchmark: the paper's objects where nobody placed them for the arm.

:func:`random_placements` draws object poses a user might leave beside the
arm: heading uniform, the object's nearest point 3-20 mm beyond the straight
arm's capsules (on the counter-clockwise side the Octograsp sweeps into),
its projection on the arm within the middle half of the arm's length, and
never overlapping the arm.  :func:`placement_runs` turns them into runs of
a minimal scenario (arm, object, base pose, object pose; everything else
derived from the arm, :mod:`octocosim.run.defaults`) in two arms of the
study:

* ``fixed`` -- the paper's schedule for that arm (4 links: 2 positions x 4
  attempts, pi apart, back amount 0.1 rad; 30 links: 3 positions x 2
  attempts, -pi/4 apart, 0.7 rad), scored twice from the same run: by the
  evidence model (``evidence+fixed``) and by the paper's inverse convex
  hull (``ich+fixed``);
* either schedule's runs are also scored by the evidence model held to the
  kept contacts' hull (``tight+planned``, ``tight+fixed``): the model
  reaches ``hull.extent`` past the hull where nothing bounds the object, the
  tight model not at all;
* ``planned`` -- the evidence model with planned base positions on a budget
  of 4 positions x 2 attempts (4 links) or 3 x 2 (30 links).

:func:`run_placements` runs them (on Dask where there are workers) and
:func:`placement_table` reduces them to median, 90th percentile and worst
per arm, object and method.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

__all__ = ["OBJECTS", "SCHEDULES", "random_placements", "placement_runs", "calibrations_first", "run_placements",
           "placement_table", "format_placement_table", "placements_cli"]

_MODELS = Path(__file__).resolve().parents[2] / "models"

#: The paper's objects, by name: their model files.
OBJECTS = {"cuboid": "cuboid.yaml", "square": "square_200g.yaml", "triangle": "triangle.yaml",
           "pentagon": "pentagon.yaml", "circle": "circle.yaml"}

#: Per arm (links): the paper's fixed schedule and the planner's budget.
SCHEDULES = {
    4: {"fixed": {"sequence.positions": 2, "sequence.attempts_per_position": 4, "sequence.back_amount": 0.1,
                  "sequence.position_angle": math.pi},
        "planned": {"sequence.positions": 4, "sequence.attempts_per_position": 2, "sequence.back_amount": 0.1}},
    30: {"fixed": {"sequence.positions": 3, "sequence.attempts_per_position": 2, "sequence.back_amount": 0.7,
                   "sequence.position_angle": -math.pi / 4},
         "planned": {"sequence.positions": 3, "sequence.attempts_per_position": 2, "sequence.back_amount": 0.7}},
}


def random_placements(obj_polygon_at, reach: float, radius: float, count: int, seed: int,
                      gap=(0.003, 0.02), along=(0.25, 0.75)) -> list[tuple[float, float, float]]:
    """Object poses beside a straight arm along +x from the origin (see the module docstring).

    Parameters
    ----------
    obj_polygon_at : callable
        ``pose -> shapely Polygon``: the object's footprint at a pose.
    reach : float
        The straight arm's length, m.
    radius : float
        Its links' largest capsule radius, m.
    count : int
        Placements to draw.
    seed : int
        Random seed.
    gap : (float, float)
        Range of the gap between the object and the arm's capsules, m.
    along : (float, float)
        Range of the nearest point's position along the arm, as a fraction of its length.

    Returns
    -------
    list of (x, y, heading)

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from shapely import affinity
    >>> sq = lambda p: affinity.translate(affinity.rotate(box(-0.05, -0.05, 0.05, 0.05), p[2], use_radians=True),
    ...                                   p[0], p[1])
    >>> poses = random_placements(sq, 0.4, 0.025, 3, seed=1)
    >>> all(0.028 - 1e-9 <= sq(p).bounds[1] <= 0.045 + 1e-9 for p in poses)
    True
    """
    from shapely import get_coordinates

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        heading = float(rng.uniform(0.0, 2 * np.pi))
        pts = get_coordinates(obj_polygon_at((0.0, 0.0, heading)))
        low = pts[np.argmin(pts[:, 1])]
        g = float(rng.uniform(*gap))
        x_near = float(rng.uniform(*along)) * reach
        out.append((x_near - float(low[0]), radius + g - float(low[1]), heading))
    return out


def placement_runs(n_links: int, objects, count: int, seed: int) -> list[dict]:
    """The runs of the study for one arm: per object, `count` placements, each ``fixed`` and ``planned``.

    Parameters
    ----------
    n_links : int
        4 or 30: the arm ``models/arm_{n}link.yaml``.
    objects : sequence of str
        Keys of :data:`OBJECTS`.
    count : int
        Placements per object.
    seed : int
        Random seed of the placements (each object offsets it by its index).

    Returns
    -------
    list of dict
        ``arm``, ``object``, ``placement`` (index), ``schedule``, ``object_pose``, ``overrides``.
    """
    from ..files.object_file import load_object
    from ..physics.arm import arm_parameter, load_arm

    arm = load_arm(_MODELS / f"arm_{n_links}link.yaml")
    reach = float(np.sum(arm_parameter(arm, "length")))
    radius = float(np.max(arm_parameter(arm, "radius")))
    runs = []
    for i, name in enumerate(objects):
        spec = load_object(_MODELS / OBJECTS[name])
        for k, pose in enumerate(random_placements(spec.polygon, reach, radius, count, seed + 1000 * i)):
            for schedule, fields in SCHEDULES[n_links].items():
                runs.append({"arm": n_links, "object": name, "placement": k, "schedule": schedule,
                             "object_pose": [round(v, 6) for v in pose],
                             "overrides": {**fields, "sequence.planner": schedule, "hull.method": "evidence",
                                           "object_pose": [round(v, 6) for v in pose]}})
    return runs


def _scenario_file(out: Path, n_links: int, obj: str) -> Path:
    """A minimal scenario: the arm, the object and the poses; the rest is derived."""
    path = out / "scenarios" / f"arm{n_links}_{obj}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"name: placement_{n_links}link_{obj}\n"
                    f"arm: {(_MODELS / f'arm_{n_links}link.yaml').as_posix()}\n"
                    f"object: {(_MODELS / OBJECTS[obj]).as_posix()}\n"
                    "base_pose: [0.0, 0.0, 0.0]\nobject_pose: [0.2, 0.1, 0.0]\n")
    return path


def calibrations_first(jobs: list) -> list:
    """The jobs reordered so that one run of each arm and object comes before the second of any.

    Workers then start the runs that calibrate each arm and object first, and the later ones find
    those calibrations in the build cache (:mod:`octocosim.run.calibration`) instead of computing
    them side by side.  Otherwise the order is kept.

    Parameters
    ----------
    jobs : list
        Items whose first element is a run of :func:`placement_runs` (with ``arm`` and ``object``).

    Examples
    --------
    >>> runs = [({"arm": 30, "object": o}, s) for o in ("cuboid", "square") for s in ("fixed", "planned")]
    >>> [(r["object"], s) for r, s in calibrations_first(runs)]
    [('cuboid', 'fixed'), ('square', 'fixed'), ('cuboid', 'planned'), ('square', 'planned')]
    """
    counts: dict = {}
    rank = []
    for job in jobs:
        group = (job[0]["arm"], job[0]["object"])
        rank.append(counts.get(group, 0))
        counts[group] = rank[-1] + 1
    return [job for _, _, job in sorted(zip(rank, range(len(jobs)), jobs), key=lambda t: t[:2])]


def run_placements(runs: list[dict], out_dir, workers: int = 2, progress: bool = True) -> list[dict]:
    """Run the study's runs (skipping those already finished in `out_dir`); returns one row per run.

    Parameters
    ----------
    runs : list of dict
        From :func:`placement_runs`.
    out_dir : path-like
        Where each run's results directory and the table go.
    workers : int
        Dask workers (1: in this process, without Dask).
    progress : bool
        A line per finished run on stderr.
    """
    from .sweep import _client, run_one

    out = Path(out_dir).resolve()
    jobs = []
    for r in runs:
        rid = f"arm{r['arm']}_{r['object']}_{r['placement']:02d}_{r['schedule']}"
        scenario = _scenario_file(out, r["arm"], r["object"])
        jobs.append((r, rid, str(scenario), str(out / "runs" / rid)))
    rows = []

    def finish(r, rid, directory):
        summary_path = Path(directory) / "summary.json"
        s = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
        row = {**{k: r[k] for k in ("arm", "object", "placement", "schedule", "object_pose")}, "run": rid,
               "status": s.get("status", "error"), "summary": s}
        rows.append(row)
        if progress:
            err = s.get("area_error")
            print(f"  {rid}: {row['status']}" + (f", area error {err:.1f} %" if err is not None else ""),
                  file=sys.stderr, flush=True)

    todo = [j for j in jobs if not (Path(j[3]) / "summary.json").is_file()]
    for j in jobs:
        if j not in todo:
            finish(j[0], j[1], j[3])
    if todo and workers <= 1:
        for r, rid, scenario, directory in todo:
            run_one(scenario, directory, r["overrides"])
            finish(r, rid, directory)
    elif todo:
        from dask.distributed import as_completed

        todo = calibrations_first(todo)
        client, cluster = _client(workers, None)
        try:
            futs = {client.submit(run_one, sc, d, r["overrides"], pure=False, key=f"octocosim-{rid}"): (r, rid, d)
                    for r, rid, sc, d in todo}
            for fut in as_completed(list(futs)):
                r, rid, d = futs[fut]
                try:
                    fut.result()
                except Exception:  # a lost worker costs one row
                    pass
                finish(r, rid, d)
        finally:
            client.close()
            cluster.close()
    return rows


def _stats(values) -> dict:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return {"n": 0, "median": None, "p90": None, "worst": None}
    return {"n": int(len(v)), "median": float(np.median(v)), "p90": float(np.quantile(v, 0.9)),
            "worst": float(np.max(v))}


#: Per method, the summary's list of area errors after each attempt.
_SERIES = {"evidence": "area_error_after_attempt", "tight": "area_error_tight_after_attempt",
           "ich": "area_error_ich_after_attempt"}


def _rises(series, allowed: float = 1.0) -> dict:
    """How many of the runs' error series rose by more than `allowed` points from one attempt to the next, and the largest rise.

    Examples
    --------
    >>> _rises([[50.0, 40.0, 41.5, 30.0], [9.0, 8.0, 8.5], None])
    {'runs': 1, 'of': 2, 'largest': 1.5}
    """
    rises = []
    for s in series:
        v = np.array([np.nan if x is None else x for x in (s or [])], float)
        if len(v) >= 2 and np.isfinite(v).sum() >= 2:
            v = v[np.isfinite(v)]
            rises.append(float(np.max(np.diff(v))))
    return {"runs": sum(1 for r in rises if r > allowed), "of": len(rises),
            "largest": max(rises) if rises else None}


def placement_table(rows: list[dict]) -> list[dict]:
    """Median, 90th percentile and worst per arm, object and method.

    Methods: ``evidence+planned`` and ``evidence+fixed`` (the evidence model),
    ``tight+planned`` and ``tight+fixed`` (the same runs scored by the model held to the
    kept contacts' hull, :attr:`~octocosim.grasp.touch_model.TouchModel.tight`) and ``ich+fixed`` (the paper's
    inverse convex hull on the fixed schedule's runs).
    Each row: ``arm``, ``object``, ``method``, ``area_error`` and ``iou`` (stats; IoU's
    "worst" is its smallest), ``area_error_final_pose`` (stats of the evidence model against the
    object where the run left it, which a grasp would meet; empty for the other methods),
    ``rises`` (how many runs' error rose by more than a point from
    one attempt to the next, of how many, and the largest rise: the goal's "never more than 1
    point"), ``displacement_mm`` (stats of each run's largest),
    ``precision`` and ``recall`` (medians), ``runs`` and ``not_completed``.

    Parameters
    ----------
    rows : list of dict
        From :func:`run_placements`.
    """
    from ..grasp.metrics import area_error  # noqa: F401  (the metric the table reports)

    table = []
    keys = sorted({(r["arm"], r["object"]) for r in rows}, key=lambda k: (k[0], list(OBJECTS).index(k[1])))
    for arm, obj in keys:
        for method, schedule in (("evidence+planned", "planned"), ("tight+planned", "planned"),
                                 ("evidence+fixed", "fixed"), ("tight+fixed", "fixed"), ("ich+fixed", "fixed")):
            sel = [r for r in rows if (r["arm"], r["object"], r["schedule"]) == (arm, obj, schedule)]
            s = [r["summary"] for r in sel]
            if method == "ich+fixed":
                err = [(x.get("area_error_ich_after_attempt") or [None])[-1] for x in s]
                iou = [None for _ in s]
            elif method.startswith("tight+"):
                err = [(x.get("area_error_tight_after_attempt") or [None])[-1] for x in s]
                iou = [x.get("iou_tight") for x in s]
            else:
                err = [x.get("area_error") for x in s]
                iou = [x.get("iou") for x in s]
            iou_s = _stats([-v if v is not None else None for v in iou])
            iou_s = {k: (-v if isinstance(v, float) else v) for k, v in iou_s.items()}
            det = [x.get("detection") or {} for x in s]
            table.append({"arm": arm, "object": obj, "method": method, "runs": len(sel),
                          "not_completed": sum(1 for x in s if x.get("status") != "completed"),
                          "area_error": _stats(err), "iou": iou_s,
                          "area_error_final_pose": _stats([x.get("area_error_vs_final_pose") for x in s]
                                                          if method.startswith("evidence+") else []),
                          "rises": _rises([x.get(_SERIES[method.split("+")[0]]) for x in s]),
                          "displacement_mm": _stats([1000 * x["object_displacement_max_m"] for x in s
                                                     if x.get("object_displacement_max_m") is not None]),
                          "precision": _stats([d.get("precision") for d in det])["median"],
                          "recall": _stats([d.get("recall") for d in det])["median"],
                          "false_contacts_kept": sum(int((x.get("evidence") or {}).get("false_contacts_kept") or 0)
                                                     for x in s)})
    return table


def format_placement_table(table: list[dict]) -> str:
    """The table as fixed-width text (one line per arm, object and method).

    Parameters
    ----------
    table : list of dict
        Rows as :func:`placement_table` gives them.

    Returns
    -------
    str
        A header, a rule and one line per row.
    """
    def f(v, fmt="{:.1f}"):
        return "-" if v is None else fmt.format(v)

    head = (f"{'arm':>4} {'object':<9} {'method':<17} {'runs':>4} {'area error % med/p90/worst':>27} "
            f"{'at final pose med/worst':>23} {'IoU med/worst':>14} {'rose >1 pt: runs/max':>21} "
            f"{'disp mm med/worst':>18} {'prec':>5} {'rec':>5}")
    lines = [head, "-" * len(head)]
    for r in table:
        a, i, d, u = r["area_error"], r["iou"], r["displacement_mm"], r["rises"]
        fp = r.get("area_error_final_pose") or {}
        lines.append(f"{r['arm']:>4} {r['object']:<9} {r['method']:<17} {r['runs']:>4} "
                     f"{f(a['median']):>9}/{f(a['p90']):>7}/{f(a['worst']):>8} "
                     f"{f(fp.get('median')):>14}/{f(fp.get('worst')):>8} "
                     f"{f(i['median'], '{:.3f}'):>7}/{f(i['worst'], '{:.3f}'):>6} "
                     f"{u['runs']:>11}/{f(u['largest']):>9} "
                     f"{f(d['median']):>9}/{f(d['worst']):>8} {f(r['precision'], '{:.2f}'):>5} "
                     f"{f(r['recall'], '{:.2f}'):>5}")
    return "\n".join(lines)


def placements_cli(arms=(4, 30), objects=tuple(OBJECTS), count: int = 8, seed: int = 2026, out_dir=None,
                   workers: int = 2) -> int:
    """Run the study and print its table; writes ``placements.json`` and ``placements.png`` beside the runs.

    Parameters
    ----------
    arms : sequence of int
        Arms (links) to study.
    objects : sequence of str
        Objects to place.
    count : int
        Placements per arm and object.
    seed : int
        Random seed of the placements.
    out_dir : path-like, optional
        Results directory (default ``results/placements``).
    workers : int
        Dask workers.
    """
    from ..files.atomic import write_json_atomic

    out = Path(out_dir or "results/placements")
    runs = [r for n in arms for r in placement_runs(n, objects, count, seed)]
    print(f"placement study: {len(runs)} runs ({count} placements x {len(objects)} objects x {len(arms)} arms "
          f"x 2 schedules, seed {seed})", file=sys.stderr, flush=True)
    rows = run_placements(runs, out, workers=workers)
    table = placement_table(rows)
    write_json_atomic(out / "placements.json", {"seed": seed, "count": count, "table": table,
                                                "runs": [{k: v for k, v in r.items() if k != "summary"}
                                                         for r in rows]})
    from ..results.placement_figures import plot_placements

    plot_placements(rows, out / "placements.png")
    print(format_placement_table(table))
    return 0 if all(t["not_completed"] == 0 for t in table) else 1
