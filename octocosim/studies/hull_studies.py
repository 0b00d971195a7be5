"""Parameter studies of the inverse convex hull (paper Section 3.2).

``octocosim study NAME -o DIR [--shape WKT ...]`` with NAME one of

``discretisation``
    area error against points per side, N = 10 ... 1000, a_exp = 0.05
    (the paper's Figure 6);
``timing``
    computation time against the number of points (Figure 7);
``aexp``
    area error against a_exp = 0.05 ... 1 at N = 100 (Figure 8).

The input is "perfect information": each shape's own boundary at N points
per side.  Each study writes ``<name>.csv`` and ``<name>.png`` into DIR
(atomically) and prints a short table.  The ``corner_share`` column is the
fraction of the error area lying within 10 % of a side length of a vertex,
i.e. the part due to corner rounding.
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from ..files.atomic import atomic_write
from ..grasp.inverse_hull import inverse_convex_hull
from ..grasp.metrics import area_error
from .shapes import boundary_points, paper_shapes, polygon_from_wkt

__all__ = ["DISCRETISATION_N", "TIMING_N", "AEXP_VALUES", "discretisation_study", "timing_study",
           "aexp_study", "write_study", "study_cli"]

DISCRETISATION_N: tuple[int, ...] = tuple(list(range(10, 100, 10)) + list(range(100, 300, 20))
                                          + list(range(300, 1001, 50)))
TIMING_N: tuple[int, ...] = (10, 20, 50, 100, 200, 300, 500, 700, 1000)
AEXP_VALUES: tuple[float, ...] = tuple(round(v, 2) for v in np.arange(0.05, 1.0001, 0.05))


def _corner_share(model, shape) -> float:
    diff = shape.symmetric_difference(model)
    if diff.area == 0:
        return float("nan")
    ring = np.asarray(shape.exterior.coords)[:-1]
    side = float(np.min(np.hypot(*(np.roll(ring, -1, axis=0) - ring).T)))
    from shapely import MultiPoint

    corners = MultiPoint(ring).buffer(0.1 * side)
    return float(diff.intersection(corners).area / diff.area)


def _row(name, shape, n, a_exp):
    pts = boundary_points(shape, n)
    res = inverse_convex_hull(pts, a_exp)
    return {"shape": name, "n_per_side": n, "points": len(pts), "a_exp": a_exp, "vertices": len(res.indices),
            "area_error_pct": area_error(res, shape), "corner_share": _corner_share(res.polygon, shape)}


def discretisation_study(shapes: dict, n_values: Sequence[int] = DISCRETISATION_N, a_exp: float = 0.05) -> list:
    """Area error of each shape's inverse hull against points per side (Figure 6).

    Parameters
    ----------
    shapes : dict of str to shapely.Polygon
        The shapes, by name.
    n_values : sequence of int
        Points per side.
    a_exp : float
        The inverse hull's exponent.

    Returns
    -------
    list of dict
        One row per (shape, N): ``shape, n_per_side, points, a_exp,
        vertices, area_error_pct, corner_share``.

    Examples
    --------
    >>> rows = discretisation_study({"square": paper_shapes()["square"]}, [10, 100])
    >>> [round(r["area_error_pct"], 2) for r in rows]
    [0.0, 0.32]
    """
    return [_row(name, shape, int(n), float(a_exp)) for name, shape in shapes.items() for n in n_values]


def aexp_study(shapes: dict, a_values: Sequence[float] = AEXP_VALUES, n_per_side: int = 100) -> list:
    """Area error against a_exp at fixed discretisation (Figure 8).

    Parameters
    ----------
    shapes : dict of str to shapely.Polygon
        The shapes, by name.
    a_values : sequence of float
        The exponents.
    n_per_side : int
        Points per side.

    Examples
    --------
    >>> rows = aexp_study({"square": paper_shapes()["square"]}, [0.05, 1.0])
    >>> rows[0]["area_error_pct"] < rows[1]["area_error_pct"]
    True
    """
    return [_row(name, shape, int(n_per_side), float(a)) for name, shape in shapes.items() for a in a_values]


def timing_study(shapes: dict, n_values: Sequence[int] = TIMING_N, a_exp: float = 0.05, repeats: int = 5) -> list:
    """Best-of-`repeats` wall time of :func:`inverse_convex_hull` (Figure 7).

    Times the hull only, not the making of the boundary points.

    Parameters
    ----------
    shapes : dict of str to shapely.Polygon
        The shapes, by name.
    n_values : sequence of int
        Points per side.
    a_exp : float
        The inverse hull's exponent.
    repeats : int
        Timed runs per point count (at least 1).

    Examples
    --------
    >>> rows = timing_study({"square": paper_shapes()["square"]}, [10], repeats=1)
    >>> rows[0]["points"], rows[0]["seconds"] > 0
    (40, True)
    """
    rows = []
    for name, shape in shapes.items():
        for n in n_values:
            pts = boundary_points(shape, int(n))
            best = float("inf")
            for _ in range(max(1, int(repeats))):
                t0 = time.perf_counter()
                inverse_convex_hull(pts, a_exp)
                best = min(best, time.perf_counter() - t0)
            rows.append({"shape": name, "n_per_side": int(n), "points": len(pts), "a_exp": float(a_exp),
                         "seconds": best})
    return rows


_PLOTS = {
    "discretisation": ("n_per_side", "area_error_pct", "points per side N (a_exp = 0.05)", "area error (%)"),
    "timing": ("points", "seconds", "number of points", "computation time (s)"),
    "aexp": ("a_exp", "area_error_pct", "a_exp (N = 100 per side)", "area error (%)"),
}


def write_study(name: str, rows: list, out_dir) -> tuple[Path, Path]:
    """Write ``<name>.csv`` and ``<name>.png`` into `out_dir`, atomically.

    Parameters
    ----------
    name : {'discretisation', 'timing', 'aexp'}
        The study; it names the files and chooses the plot's axes.
    rows : list of dict
        The study's rows (at least one), as its function returns them.
    out_dir : path-like
        The directory, created if missing.

    Returns
    -------
    (Path, Path)
        The CSV and PNG paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = out / f"{name}.csv", out / f"{name}.png"
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    with atomic_write(csv_path) as f:
        f.write(buf.getvalue())

    xkey, ykey, xlabel, ylabel = _PLOTS[name]
    fig, ax = plt.subplots(figsize=(6, 4))
    for shape in dict.fromkeys(r["shape"] for r in rows):
        sel = [r for r in rows if r["shape"] == shape]
        ax.plot([r[xkey] for r in sel], [r[ykey] for r in sel], marker=".", label=shape)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_write(png_path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)
    return csv_path, png_path


def _table(name: str, rows: list) -> str:
    ykey = _PLOTS[name][1]
    xkey = _PLOTS[name][0] if name != "timing" else "n_per_side"
    shapes = list(dict.fromkeys(r["shape"] for r in rows))
    xs = list(dict.fromkeys(r[xkey] for r in rows))
    if len(xs) > 8:  # a readable subset; the CSV has everything
        xs = [xs[i] for i in sorted(set(np.linspace(0, len(xs) - 1, 8).round().astype(int)))]
    val = {(r["shape"], r[xkey]): r[ykey] for r in rows}
    lines = [f"{xkey:>12} " + " ".join(f"{s[:12]:>12}" for s in shapes)]
    for x in xs:
        cells = []
        for s in shapes:
            v = val.get((s, x))
            cells.append(f"{v:12.3g}" if name == "timing" and v is not None else
                         f"{v:12.4f}" if v is not None else f"{'':>12}")
        lines.append(f"{x:>12} " + " ".join(cells))
    return "\n".join(lines)


def study_cli(args) -> int:
    """``octocosim study NAME -o DIR [--shape WKT ...]``; returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        ``name`` (the study), ``shape`` (WKT polygons, or None for the paper's shapes) and
        ``output`` (the directory).
    """
    if args.shape:
        shapes = {f"shape{i + 1}": polygon_from_wkt(w) for i, w in enumerate(args.shape)}
    else:
        shapes = paper_shapes()
    run = {"discretisation": discretisation_study, "timing": timing_study, "aexp": aexp_study}[args.name]
    rows = run(shapes)
    print(f"study {args.name}: {_PLOTS[args.name][3]}")
    print(_table(args.name, rows))
    csv_path, png_path = write_study(args.name, rows, args.output)
    print(f"wrote {csv_path} and {png_path}")
    return 0
