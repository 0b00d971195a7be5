"""How good is a model of an object?  Paper equation (6) and relatives.

``Err = 100 (A_gen + A_orig - 2 A_int) / A_orig``, the symmetric
difference as a percentage of the actual area.  The paper approximated
the intersection on a grid; here shapely computes it exactly.  The 3-D
counterpart compares convex polyhedra, intersected exactly as half-spaces
(scipy's ``HalfspaceIntersection``).
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError

__all__ = ["detection_scores", "area_error", "intersection_over_union", "volume_error", "volume_intersection_over_union",
           "convex_volume_intersection", "boundary_touched"]


def _polygon(shape, what: str):
    from shapely import Polygon
    from shapely.geometry.base import BaseGeometry

    from .inverse_hull import HullResult

    if isinstance(shape, HullResult):
        if shape.polygon is None:
            raise GeometryError(f"{what}: a {shape.dim}-D HullResult has no polygon; use volume_error")
        shape = shape.polygon
    elif not isinstance(shape, BaseGeometry):
        coords = np.asarray(shape, dtype=float)
        if coords.ndim != 2 or coords.shape[1] != 2 or len(coords) < 3:
            raise GeometryError(f"{what}: got an array of shape {coords.shape}: expected polygon vertices (n >= 3, 2)")
        shape = Polygon(coords)
    if shape.is_empty or not shape.is_valid:
        raise GeometryError(f"{what}: not a valid, non-empty polygon")
    if shape.area <= 0:
        raise GeometryError(f"{what}: has zero area")
    return shape


def _intersection_area(a, b) -> float:
    """Area of ``a & b``, guarded against GEOS overlay failures.

    GEOS 3.14's floating-point overlay can return a wrong result for
    polygons whose edges nearly coincide (two copies of one triangle a few
    ulps apart intersect in nothing).  Snap-rounding overlay on a grid of
    1e-12 times the shapes' extent cannot fail that way; it is used when
    the two disagree, so ordinary results stay exact.
    """
    import shapely

    plain = float(shapely.intersection(a, b).area)
    lo = np.minimum(a.bounds[:2], b.bounds[:2])
    hi = np.maximum(a.bounds[2:], b.bounds[2:])
    snapped = float(shapely.intersection(a, b, grid_size=1e-12 * float(np.max(hi - lo))).area)
    return plain if abs(plain - snapped) <= 1e-9 * min(a.area, b.area) else snapped


def area_error(generated, actual) -> float:
    """Paper equation (6): percentage area error of a model, 0 is perfect.

    Parameters
    ----------
    generated, actual : shapely geometry, HullResult (2-D) or (n, 2) vertices

    Returns
    -------
    float
        ``100 (A_gen + A_orig - 2 A_int) / A_orig``, with the intersection
        computed exactly.  Can exceed 100.

    Examples
    --------
    >>> from shapely import box
    >>> area_error(box(0, 0, 1, 1), box(0, 0, 2, 1))
    50.0
    >>> area_error(box(1, 0, 3, 1), box(0, 0, 2, 1))
    100.0
    """
    gen = _polygon(generated, "generated")
    act = _polygon(actual, "actual")
    inter = _intersection_area(gen, act)
    # max(): identical shapes can give -1e-15 from rounding
    return max(0.0, float(100.0 * (gen.area + act.area - 2.0 * inter) / act.area))


def intersection_over_union(generated, actual) -> float:
    """Area of intersection over area of union (1 is perfect, 0 disjoint).

    Parameters
    ----------
    generated, actual : shapely geometry, HullResult (2-D) or (n, 2) vertices
        The model and the true shape.

    Examples
    --------
    >>> from shapely import box
    >>> intersection_over_union(box(0, 0, 1, 1), box(0, 0, 2, 1))
    0.5
    """
    gen = _polygon(generated, "generated")
    act = _polygon(actual, "actual")
    inter = _intersection_area(gen, act)
    return float(inter / (gen.area + act.area - inter))


def boundary_touched(shape, points, within: float) -> float:
    """Fraction of a shape's boundary that lies within `within` of any of `points`.

    Parameters
    ----------
    shape : shapely geometry, HullResult (2-D) or (n, 2) vertices
        The true shape, in the frame of the points.
    points : array_like, shape (m, 2)
        Where it was touched (e.g. the object's force application points, in its own frame).
    within : float
        How far along the boundary a touch counts, m (> 0).

    Examples
    --------
    A 1 m square touched at the middle of each side, each touch counting 0.1 m either way:

    >>> from shapely import box
    >>> round(boundary_touched(box(0, 0, 1, 1), [[0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5]], 0.1), 6)
    0.2
    """
    import shapely

    if not within > 0:
        raise GeometryError(f"within: got {within!r}: must be > 0")
    poly = _polygon(shape, "shape")
    pts = np.asarray(points, float).reshape(-1, 2)
    if not len(pts):
        return 0.0
    near = shapely.union_all(shapely.buffer(shapely.points(pts), within, quad_segs=16))
    return float(poly.boundary.intersection(near).length / poly.boundary.length)


def _convex(shape, what: str):
    """A convex polyhedron as (ConvexHull, its vertex points)."""
    from scipy.spatial import ConvexHull, QhullError

    from .inverse_hull import HullResult

    if isinstance(shape, ConvexHull):
        return shape
    pts = shape.points if isinstance(shape, HullResult) else np.asarray(shape, dtype=float)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) <= pts.shape[1] or not np.all(np.isfinite(pts)):
        raise GeometryError(f"{what}: got {pts.shape} points: need more than d finite points in d-D")
    try:
        return ConvexHull(pts)
    except QhullError:
        raise GeometryError(f"{what}: the points span no full-dimensional polyhedron") from None


def _interior_point(halfspaces: np.ndarray):
    """Chebyshev centre of {x : A x + b <= 0} and its radius (linear program)."""
    from scipy.optimize import linprog

    a, b = halfspaces[:, :-1], halfspaces[:, -1]
    norm = np.linalg.norm(a, axis=1)
    d = a.shape[1]
    c = np.zeros(d + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.column_stack([a, norm]), b_ub=-b, bounds=[(None, None)] * d + [(0, None)],
                  method="highs")
    if res.status != 0:  # pragma: no cover - bounded by construction
        return None, 0.0
    return res.x[:-1], float(res.x[-1])


def convex_volume_intersection(first, second) -> float:
    """Volume of the intersection of two convex polyhedra (exact, half-spaces).

    Parameters
    ----------
    first, second : (n, d) points, scipy ConvexHull or HullResult
        Each is taken as the convex hull of its points (a HullResult by its
        chosen points).

    Examples
    --------
    >>> import itertools
    >>> cube = np.array(list(itertools.product([0, 1], repeat=3)), float)
    >>> round(convex_volume_intersection(cube, cube + 0.5), 6)
    0.125
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    h1, h2 = _convex(first, "first"), _convex(second, "second")
    if h1.points.shape[1] != h2.points.shape[1]:
        raise GeometryError("first, second: differ in dimension")
    halfspaces = np.vstack([h1.equations, h2.equations])
    centre, radius = _interior_point(halfspaces)
    scale = max(np.ptp(h1.points, axis=0).max(), np.ptp(h2.points, axis=0).max())
    if centre is None or radius <= 1e-12 * scale:
        return 0.0  # disjoint, or touching only
    try:
        verts = HalfspaceIntersection(halfspaces, centre).intersections
        return float(ConvexHull(verts).volume)
    except QhullError:  # pragma: no cover - intersection thinner than Qhull resolves
        return 0.0


def volume_error(generated, actual) -> float:
    """3-D (n-D) counterpart of equation (6) for convex polyhedra, in percent.

    ``100 (V_gen + V_orig - 2 V_int) / V_orig``.  Both arguments are taken
    as convex hulls of their points; a HullResult by the convex hull of its
    chosen points (its own facets may be slightly non-convex).

    Parameters
    ----------
    generated, actual : (n, d) points, scipy ConvexHull or HullResult
        The model and the true shape.

    Examples
    --------
    >>> import itertools
    >>> cube = np.array(list(itertools.product([0, 1], repeat=3)), float)
    >>> volume_error(cube * [1, 1, 0.5], cube)
    50.0
    """
    gen, act = _convex(generated, "generated"), _convex(actual, "actual")
    inter = convex_volume_intersection(gen, act)
    return max(0.0, float(100.0 * (gen.volume + act.volume - 2.0 * inter) / act.volume))


def volume_intersection_over_union(generated, actual) -> float:
    """Volume of intersection over volume of union of two convex polyhedra.

    Parameters
    ----------
    generated, actual : (n, d) points, scipy ConvexHull or HullResult
        Each taken as the convex hull of its points, as in :func:`volume_error`.

    Examples
    --------
    >>> import itertools
    >>> cube = np.array(list(itertools.product([0, 1], repeat=3)), float)
    >>> round(volume_intersection_over_union(cube * [1, 1, 0.5], cube), 6)
    0.5
    """
    gen, act = _convex(generated, "generated"), _convex(actual, "actual")
    inter = convex_volume_intersection(gen, act)
    return float(inter / (gen.volume + act.volume - inter))


def detection_scores(sweeps, truth: np.ndarray, tolerance: float = 0.02) -> dict:
    """Score detected contacts against the object model's ground truth.

    Each sweep of joint j is judged by whether any link from j to the tip
    truly touched the object while it moved.  A sweep that ended on a
    detection is a true positive if such a contact existed at the detection
    time or within `tolerance` seconds before it, else a false positive; a
    sweep that ran to its end although a contact occurred is a false
    negative.

    Two delays are reported for the true positives.  ``max_delay`` and
    ``mean_delay`` run from the first touch in the sweep (depth > 0), which
    includes contacts that graze the link and barely resist it.
    ``max_loaded_delay`` runs from the first moment the contact's torque
    about the moving joint reached what the joint's impedance spring gives
    at the detection threshold (the ``loaded`` column, set by the runner):
    from then on the contact is detectable in principle, so this delay is
    the detector's own.

    Parameters
    ----------
    sweeps : list of SweepRecord
        The sequence's sweeps.
    truth : array, shape (steps, 3 + n), or octocosim.run.observers.GroundTruth
        Per control step, in time order: time, moving joint (0-based, -1 if
        none), loaded (0/1), then the n links' true contact flags; or a
        table with the same as attributes ``t``, ``loaded``, ``flags``.
    tolerance : float
        A detection is true if a contact existed within this many seconds before it.

    Examples
    --------
    >>> from octocosim.grasp.sequence import SweepRecord
    >>> t = np.arange(0, 1.0, 0.001)
    >>> flags = (t >= 0.5).astype(float)
    >>> loaded = (t >= 0.505).astype(float)
    >>> truth = np.column_stack([t, np.zeros_like(t), loaded, flags])
    >>> s = detection_scores([SweepRecord(0, 0, 1, 0.0, 0.51, "contact")], truth)
    >>> s["precision"], s["recall"], round(s["max_delay"], 3), round(s["max_loaded_delay"], 3)
    (1.0, 1.0, 0.01, 0.005)
    """
    t, loaded_all, flags = _truth_columns(truth)
    tp = fp = fn = 0
    delays, loaded_delays, per_sweep = [], [], []
    for s in sweeps:
        if s.ended_by == "running":
            continue
        j = s.joint - 1
        # The periods in time order: the sweep's window is an index range.
        lo = int(np.searchsorted(t, s.t_start - 1e-9, "left"))
        hi = int(np.searchsorted(t, s.t_end + 1e-9, "right"))
        tw = t[lo:hi]
        touching = flags[lo:hi, j:].any(axis=1)
        loaded = loaded_all[lo:hi]
        first_touch = float(tw[np.argmax(touching)]) if touching.any() else float("nan")
        first_load = float(tw[np.argmax(loaded)]) if loaded.any() else float("nan")
        verdict = "no contact"
        if s.ended_by == "contact":
            recent = max(lo, int(np.searchsorted(t, s.t_end - tolerance - 1e-9, "left")))
            if flags[recent:hi, j:].any():
                tp += 1
                verdict = "true positive"
                delays.append(s.t_end - first_touch)
                if loaded.any():
                    loaded_delays.append(s.t_end - first_load)
            else:
                fp += 1
                verdict = "false positive"
        elif touching.any():
            fn += 1
            verdict = "false negative"
        per_sweep.append({"first_touch": first_touch, "first_loaded": first_load, "verdict": verdict})

    def stat(f, xs):
        return float(f(xs)) if xs else float("nan")

    return {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "precision": tp / (tp + fp) if tp + fp else float("nan"),
            "recall": tp / (tp + fn) if tp + fn else float("nan"),
            "max_delay": stat(max, delays), "mean_delay": stat(np.mean, delays),
            "max_loaded_delay": stat(max, loaded_delays), "mean_loaded_delay": stat(np.mean, loaded_delays),
            "sweeps": per_sweep}


def _truth_columns(truth):
    """Time, loaded and per-link contact flags of a ground-truth table or array."""
    if not isinstance(truth, np.ndarray) and hasattr(truth, "loaded"):
        return np.asarray(truth.t, float), np.asarray(truth.loaded, bool), np.asarray(truth.flags, bool)
    truth = np.asarray(truth, dtype=float)
    if not len(truth):
        return np.zeros(0), np.zeros(0, bool), np.zeros((0, max(truth.shape[1] - 3, 0) if truth.ndim == 2 else 0),
                                                       bool)
    return truth[:, 0], truth[:, 2] > 0, truth[:, 3:] != 0
