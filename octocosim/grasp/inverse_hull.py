"""The inverse convex hull: an object model from coarse contact points.

Paper Section 3.1, equations (2)-(5).  Points are taken relative to an
origin inside the object, their distances ``r`` are replaced by
``r**(-a_exp)`` keeping their directions, and the convex hull of these
inverted points is found with Qhull.  The hull's vertices, mapped back to
the original points, are the innermost points: the model of the object's
perimeter.  The region they enclose contains none of the input points
(the image of a straight segment under the inversion bounds a convex
region, so every point left off the hull lies beyond the model's edges).

Links are turned into points first with :func:`discretise_links`;
:func:`octocosim.grasp.reconstruction.reconstruct` does it all for an
arm's chains of links (end configurations, and optionally those at each
detected contact).  :func:`choose_a_exp` picks ``a_exp`` for a given point set
(``inverse_convex_hull(points, a_exp="auto")``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import GeometryError

__all__ = [
    "HullResult",
    "discretise_links",
    "invert_points",
    "inverse_convex_hull",
    "choose_a_exp",
    "AUTO_A_EXP_CANDIDATES",
]

#: a_exp values tried by ``a_exp="auto"``, smallest first (log-spaced 0.01 ... 1).
AUTO_A_EXP_CANDIDATES: tuple[float, ...] = tuple(float(f"{v:.4g}") for v in np.geomspace(0.01, 1.0, 13))

# Relative tolerances: a point closer to the origin than _ORIGIN_TOL x the
# largest radius has no usable direction; singular-value ratios below
# _FLAT_TOL mean the points span fewer than d dimensions.
_ORIGIN_TOL = 1e-12
_FLAT_TOL = 1e-10
_INSIDE_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class HullResult:
    """Result of :func:`inverse_convex_hull`.

    Parameters
    ----------
    polygon : shapely.Polygon or None
        2-D only: the model of the object, vertices in counter-clockwise
        angular order about `origin` (starting at the smallest ``atan2``
        angle).  It is star-shaped about `origin`, contains it, and is not
        necessarily convex.  ``None`` in other dimensions.
    indices : ndarray of int, shape (m,)
        Rows of the input `points` chosen as the model's vertices (in 2-D in
        the polygon's order; otherwise ascending).
    points : ndarray, shape (m, d)
        The chosen input points, ``input[indices]``.
    facets : ndarray of int, shape (f, d)
        Boundary facets as rows of `points` (edges in 2-D, triangles in
        3-D), each ordered so that it winds positively seen from `origin`
        (``det(points[facet] - origin) > 0``).
    origin : ndarray, shape (d,)
        The centre of inversion.
    a_exp : float
        The exponent used (the chosen one when ``a_exp="auto"``).
    """

    polygon: object | None
    indices: np.ndarray
    points: np.ndarray
    facets: np.ndarray
    origin: np.ndarray
    a_exp: float
    _measure: float = field(default=float("nan"), repr=False)

    @property
    def dim(self) -> int:
        """Number of dimensions of the points."""
        return int(self.points.shape[1])

    @property
    def measure(self) -> float:
        """Area (2-D) or volume (3-D, n-D) enclosed by the facets.

        The facets form a star-shaped surface about the origin, so this is
        the sum of the simplices (origin, facet).
        """
        return self._measure


def discretise_links(segments, points_per_link: int) -> np.ndarray:
    """Turn link segments into evenly spaced points (end points included).

    Parameters
    ----------
    segments : array_like, shape (k, 2, d)
        The two end points of each of `k` links.
    points_per_link : int
        Points per link (>= 2), the paper's "level of discretisation".

    Returns
    -------
    ndarray, shape (k * points_per_link, d)
        Points of link 0 first, from its first end point to its second.

    Raises
    ------
    GeometryError
        If the shape is wrong, a coordinate is not finite, or
        `points_per_link` < 2.

    Examples
    --------
    >>> discretise_links([[[0, 0], [1, 0]], [[0, 1], [0, 2]]], 3)
    array([[0. , 0. ],
           [0.5, 0. ],
           [1. , 0. ],
           [0. , 1. ],
           [0. , 1.5],
           [0. , 2. ]])
    """
    seg = np.asarray(segments, dtype=float)
    if seg.ndim != 3 or seg.shape[1] != 2 or seg.shape[2] < 1:
        raise GeometryError(f"segments: got an array of shape {seg.shape}: expected (k, 2, d), "
                            "the two end points of each link")
    if not np.all(np.isfinite(seg)):
        raise GeometryError("segments: contain NaN or inf")
    if isinstance(points_per_link, bool) or int(points_per_link) != points_per_link or points_per_link < 2:
        raise GeometryError(f"points_per_link: got {points_per_link!r}: must be an integer >= 2")
    t = np.linspace(0.0, 1.0, int(points_per_link))[None, :, None]
    pts = seg[:, :1, :] * (1.0 - t) + seg[:, 1:, :] * t
    return pts.reshape(-1, seg.shape[2])


def _check_points(points) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise GeometryError("points: not a numeric (n, d) array") from None
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise GeometryError(f"points: got an array of shape {pts.shape}: expected (n, d) with d >= 2")
    n, d = pts.shape
    if n < d + 1:
        raise GeometryError(f"points: got {n} points in {d}-D: need at least {d + 1} (d + 1)")
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise GeometryError(f"points: {int(bad.sum())} point(s) contain NaN or inf "
                            f"(first at row {int(np.flatnonzero(bad)[0])})")
    return pts


def _check_a_exp(a_exp) -> float:
    try:
        a = float(a_exp)
    except (TypeError, ValueError):
        raise GeometryError(f"a_exp: got {a_exp!r}: must be a positive number or 'auto'") from None
    if not (math.isfinite(a) and a > 0):
        raise GeometryError(f"a_exp: got {a_exp!r}: must be a positive finite number")
    return a


def _check_full_dimensional(rel: np.ndarray) -> None:
    d = rel.shape[1]
    # A strided sample decides flatness as well as all points and keeps this
    # cheap for millions of points; Qhull still catches the rest.
    step = max(1, len(rel) // 100_000)
    sample = rel[::step]
    s = np.linalg.svd(sample - sample.mean(axis=0), compute_uv=False)
    if s[0] == 0 or s[-1] <= _FLAT_TOL * s[0]:
        what = {2: "collinear", 3: "coplanar"}.get(d, f"in a {d - 1}-D subspace")
        raise GeometryError(f"points: all points are {what}: they enclose no {d}-D region")


def invert_points(points, a_exp: float = 0.05, origin=None) -> np.ndarray:
    """Equations (3)-(5): keep each direction, replace distance r by r**(-a_exp).

    Parameters
    ----------
    points : array_like, shape (n, d)
    a_exp : float
        Positive exponent.
    origin : array_like, shape (d,), optional
        Centre of inversion; default the mean of `points`.

    Returns
    -------
    ndarray, shape (n, d)
        The inverted points, relative to `origin`.

    Examples
    --------
    >>> invert_points([[2.0, 0.0], [0.0, 0.5]], a_exp=1.0, origin=[0, 0])
    array([[0.5, 0. ],
           [0. , 2. ]])
    """
    pts = np.asarray(points, dtype=float)
    org = pts.mean(axis=0) if origin is None else np.asarray(origin, dtype=float)
    rel = pts - org
    r = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # d_i * P_i / |P_i| in one power: r**(-a) / r = r**(-a-1)
        return rel * (r ** (-float(a_exp) - 1.0))[:, None]


def _hull(inv: np.ndarray):
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(inv)
    except QhullError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else "Qhull failed"
        raise GeometryError("points: the inverted points are degenerate for Qhull "
                            f"(nearly collinear/coplanar or too few distinct points): {first}") from None


def _single(pts: np.ndarray, rel: np.ndarray, origin: np.ndarray, a: float, user_origin: bool) -> HullResult:
    n, d = pts.shape
    inv = invert_points(rel, a, origin=np.zeros(d))
    if not np.all(np.isfinite(inv)):
        raise GeometryError(f"a_exp: got {a!r}: r**(-a_exp) overflows for these distances; use a smaller a_exp "
                            "or rescale the points")
    hull = _hull(inv)
    # The origin is strictly inside conv(inverted) iff strictly inside
    # conv(points): inversion keeps every direction, and only directions
    # decide whether a half-space through the origin holds all points.
    scale = float(np.max(np.abs(inv)))
    if np.max(hull.equations[:, -1]) >= -_INSIDE_TOL * scale:
        where = "given" if user_origin else "mean"
        raise GeometryError(f"origin: the {where} origin {origin.tolist()} is not strictly inside the convex hull "
                            "of the points; the inverse convex hull needs an origin inside the object")

    simplices = hull.simplices
    # Orient every facet positively seen from the origin.  Positive scaling
    # of each vertex (the inversion) keeps the sign of the determinant, so
    # the orientation carries over to the original points.
    dets = np.linalg.det(inv[simplices])
    flip = dets < 0
    if flip.any():
        simplices = simplices.copy()
        simplices[flip, :2] = simplices[flip, 1::-1]
    measure = float(np.abs(np.linalg.det(rel[simplices])).sum() / math.factorial(d))

    if d == 2:
        from shapely import Polygon

        ordered = np.asarray(hull.vertices)  # counter-clockwise (Qhull, 2-D)
        ang = np.arctan2(rel[ordered, 1], rel[ordered, 0])
        ordered = np.roll(ordered, -int(np.argmin(ang)))
        polygon = Polygon(pts[ordered])
        indices = ordered
    else:
        polygon = None
        indices = np.sort(np.asarray(hull.vertices))
    remap = np.full(n, -1, dtype=np.intp)
    remap[indices] = np.arange(len(indices))
    facets = remap[simplices]
    if (facets < 0).any():  # pragma: no cover - Qhull facets use hull vertices only
        raise GeometryError("points: Qhull returned a facet on a non-vertex point")
    return HullResult(polygon=polygon, indices=indices.astype(np.intp), points=pts[indices],
                      facets=facets.astype(np.intp), origin=origin, a_exp=a, _measure=measure)


def inverse_convex_hull(points, a_exp: float | str = 0.05, origin=None) -> HullResult:
    """Model an object from contact points (paper equations 2-5).

    Parameters
    ----------
    points : array_like, shape (n, d)
        Contact (or discretised link) points, d >= 2.  Needs at least
        ``d + 1`` points spanning all d dimensions.
    a_exp : float or "auto", default 0.05
        Inversion exponent, ``r -> r**(-a_exp)``.  Small values round the
        object's corners less but let more of the outer points onto the
        model.  ``"auto"`` chooses it with :func:`choose_a_exp`.
    origin : array_like, shape (d,), optional
        Centre of inversion, which must lie inside the object.  Default: the
        mean of `points` (always inside their convex hull).  A given origin
        that is not strictly inside the convex hull of `points` is refused
        with :class:`GeometryError` (the model would not surround it).

    Returns
    -------
    HullResult
        ``polygon`` (2-D), chosen ``indices``/``points``, ``facets``,
        ``origin``, ``a_exp``.

    Raises
    ------
    GeometryError
        Fewer than ``d + 1`` points; all points collinear (2-D) or coplanar
        (3-D); a point at the origin (no direction); NaN or inf; a
        non-positive or non-finite `a_exp`, or one so large that the
        inversion overflows; an origin outside the points' convex hull.

    Examples
    --------
    Four points of a diamond and one far out on a diagonal.  With
    ``a_exp=1`` the inner four are chosen; with the default 0.05 the
    inverted radii are so alike that the outer point gets onto the hull:

    >>> pts = [[1, 0], [0, 1], [-1, 0], [0, -1], [3, 3]]
    >>> res = inverse_convex_hull(pts, a_exp=1.0, origin=[0, 0])
    >>> res.indices.tolist()
    [3, 0, 1, 2]
    >>> round(res.polygon.area, 6)
    2.0
    >>> inverse_convex_hull(pts, origin=[0, 0]).indices.tolist()
    [3, 0, 4, 1, 2]
    """
    pts = _check_points(points)
    n, d = pts.shape
    user_origin = origin is not None
    if user_origin:
        org = np.asarray(origin, dtype=float)
        if org.shape != (d,) or not np.all(np.isfinite(org)):
            raise GeometryError(f"origin: got {np.asarray(origin).tolist()!r}: expected {d} finite coordinates")
    else:
        org = pts.mean(axis=0)
    rel = pts - org
    r = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    rmax = float(r.max())
    at_origin = r <= _ORIGIN_TOL * rmax
    if rmax == 0 or at_origin.any():
        raise GeometryError(f"points: {int(at_origin.sum()) if rmax else n} point(s) coincide with the origin "
                            f"{org.tolist()} (first at row {int(np.flatnonzero(at_origin)[0])}): "
                            "a point there has no direction")
    _check_full_dimensional(rel)
    if isinstance(a_exp, str):
        if a_exp != "auto":
            raise GeometryError(f"a_exp: got {a_exp!r}: must be a positive number or 'auto'")
        return choose_a_exp(pts, origin=org)
    return _single(pts, rel, org, _check_a_exp(a_exp), user_origin)


def choose_a_exp(points, origin=None, candidates: Sequence[float] = AUTO_A_EXP_CANDIDATES,
                 tolerance: float = 0.04) -> HullResult:
    """Pick ``a_exp`` for a point set: the smallest giving a convex model.

    Criterion.  The objects grasped are taken to be convex (the paper notes
    that concave ones are smoothed over anyway).  With perfect contact
    information the model's vertices lie on the object's boundary, so the
    model is convex for every ``a_exp`` and a smaller ``a_exp`` only rounds
    the corners less.  Outer link points that get onto the model (small
    ``a_exp``, sparse contacts) show up as spikes, i.e. a markedly concave
    model.  So the candidates are tried from the smallest up and the first
    whose *convexity deficit* ``1 - measure / measure(convex hull of the
    model)`` is at most `tolerance` is chosen (else the one with the
    smallest deficit).  The default 4 % tolerates the shallow notches that
    links touching at single points leave between contacts.

    Measured on 20 random link sets per case (``random_links``, 10 points
    per link): against the fixed 0.05 it lowers the mean error a lot with
    sparse contacts on the square and pentagon (15 links of 0.8: 24 % to
    14 %, 19 % to 12 %), is about even with dense contacts, and is worse on
    the sharp-cornered triangle with 30-60 links (10 % to 17 %), where the
    larger exponent rounds the 60-degree corners.

    Parameters
    ----------
    points : array_like, shape (n, d)
    origin : array_like, shape (d,), optional
        As in :func:`inverse_convex_hull`.
    candidates : sequence of float
        ``a_exp`` values to try (sorted ascending here).
    tolerance : float
        Largest acceptable convexity deficit (a fraction, default 4 %).

    Returns
    -------
    HullResult
        The model for the chosen ``a_exp`` (``result.a_exp``).

    Examples
    --------
    Perfect information on a square: the smallest candidate is convex.

    >>> from octocosim.studies.shapes import paper_shapes, boundary_points
    >>> res = choose_a_exp(boundary_points(paper_shapes()["square"], 50))
    >>> res.a_exp == min(AUTO_A_EXP_CANDIDATES)
    True
    """
    from scipy.spatial import ConvexHull

    cands = sorted(_check_a_exp(c) for c in candidates)
    if not cands:
        raise GeometryError("candidates: empty: give at least one a_exp")
    if not (0 <= tolerance < 1):
        raise GeometryError(f"tolerance: got {tolerance!r}: must be in [0, 1)")
    best: tuple[float, HullResult] | None = None
    failure: GeometryError | None = None
    for a in cands:
        try:
            res = inverse_convex_hull(points, a, origin=origin)
        except GeometryError as e:  # e.g. a large candidate overflows
            failure = e
            continue
        full = ConvexHull(res.points).volume if len(res.points) > res.dim else res.measure
        deficit = 1.0 - res.measure / full if full > 0 else 0.0
        if deficit <= tolerance:
            return res
        if best is None or deficit < best[0]:
            best = (deficit, res)
    if best is None:
        assert failure is not None
        raise failure
    return best[1]
