"""Geometry for whole-arm grasp planning: fast chain kinematics, capsule clearances, a wrap guess.

The planner (:mod:`octocosim.grasp.wrap_planning`) needs many cheap geometric
queries that the CasADi arm functions would make slow: chain points for a
whole grid of joint angles at once, link clearances from a polygon
(shapely, vectorised) and between links (numpy segment distances).

:func:`wrap_guess` is a geometric Octograsp (paper Section 2, Figure 2b):
from the straight arm, joint ``j`` turns towards the object until the
straight chain beyond it first comes within ``margin`` of the polygon (grid
search, then bisection); the sweep then moves on to the joint just past the
most distal link in contact.  A sweep that would bring the arm onto its own
links (closer than two radii) ends the wrap: self-contact is avoided, not
used.
"""

from __future__ import annotations

import numpy as np

from ..files.polygon_geometry import convex_decomposition, is_convex
from ..physics.arm import arm_parameter

__all__ = ["capsule_depth", "chain_points", "close_pairs", "convex_pieces", "segment_distance", "wrap_guess"]


def chain_points(arm, q) -> np.ndarray:
    """(n+1, 2) chain points of `arm` at `q` in numpy (the search needs many, fast).

    Mirrors :meth:`octocosim.physics.arm.Arm.link_points`; vectorised over leading axes of `q`.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its base pose and link lengths.
    q : array_like, shape (..., n)
        Joint angles, rad.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(2)
    >>> bool(np.allclose(chain_points(arm, [0.3, -0.2]), arm.link_points([0.3, -0.2])))
    True
    """
    q = np.asarray(q, float)
    x, y, h = arm.base_pose
    lengths = arm_parameter(arm, "length")
    th = h + np.cumsum(q, axis=-1)
    steps = np.stack([lengths * np.cos(th), lengths * np.sin(th)], axis=-1)
    base = np.broadcast_to(np.array([x, y]), steps.shape[:-2] + (1, 2))
    return np.concatenate([base, base + np.cumsum(steps, axis=-2)], axis=-2)


def _seg_point_dist(a, b, p):
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * ab - p, axis=-1)


def segment_distance(a, b, c, d):
    """Distance between 2-D segments ab and cd (broadcast); 0 where they cross.

    Parameters
    ----------
    a, b : ndarray, shape (..., 2)
        End points of the first segments.
    c, d : ndarray, shape (..., 2)
        End points of the second segments.

    Examples
    --------
    >>> a, b = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    >>> float(segment_distance(a, b, np.array([0.5, 0.3]), np.array([0.5, 1.0])))
    0.3
    >>> float(segment_distance(a, b, np.array([0.5, -1.0]), np.array([0.5, 1.0])))   # they cross
    0.0
    """
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    # Strict crossing, with a tolerance: a straight chain's links are collinear up to rounding.
    tiny = 1e-24
    cross = (orient(a, b, c) * orient(a, b, d) < -tiny) & (orient(c, d, a) * orient(c, d, b) < -tiny)
    dist = np.minimum(np.minimum(_seg_point_dist(a, b, c), _seg_point_dist(a, b, d)),
                      np.minimum(_seg_point_dist(c, d, a), _seg_point_dist(c, d, b)))
    return np.where(cross, 0.0, dist)


def _link_gaps(polygon, pts, radius) -> np.ndarray:
    """Clearance of every link capsule from `polygon` (negative: into it), for (..., n+1, 2) points."""
    import shapely

    lines = shapely.linestrings(np.stack([pts[..., :-1, :], pts[..., 1:, :]], axis=-2).reshape(-1, 2, 2))
    d = shapely.distance(lines, polygon).reshape(pts.shape[:-2] + (pts.shape[-2] - 1,))
    inside = shapely.intersects(lines, polygon).reshape(d.shape)
    # Penetration is only needed as a sign here: the sweep stops before it.
    return np.where(inside, -radius, d - radius)


def _self_gap(pts, j, radius):
    """Least clearance between links j.. (moving) and links ..j-2 (fixed), non-adjacent."""
    if j < 2:
        return np.full(pts.shape[:-2], np.inf)
    a, b = pts[..., j:-1, None, :], pts[..., j + 1:, None, :]
    c, d = pts[..., None, :j - 1, :], pts[..., None, 1:j, :]
    return np.min(segment_distance(a, b, c, d), axis=(-2, -1)) - 2 * radius


def wrap_guess(arm, polygon, margin: float = 2e-4, step: float = 0.01, radius: float | None = None):
    """A geometric wrap: joint by joint from the base, turn towards the object until contact.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm, straight at the start; its joint limits bound the turns.
    polygon : shapely Polygon
        The object, world frame; the joints turn towards the side of the arm its centroid is on.
    margin : float
        Clearance of a link capsule from the polygon, or from another link, that counts as contact, m.
    step : float
        Grid step of each joint's search before the bisection, rad.
    radius : float, optional
        Capsule radius of every link, m; default the largest of the arm's.

    Returns
    -------
    q : (n,) array
    touching : list of int
        Links (1-based) within `margin` (+1 mm) of the polygon at the end.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from shapely.geometry import box
    >>> q, links = wrap_guess(example_arm(8), box(0.4, 0.025, 0.5, 0.125))
    >>> links, q.round(2).tolist()   # the base lays links 4-6 under the square, joint 7 folds the tip over
    ([4, 5, 6, 8], [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 2.13, 0.0])
    """
    n = arm.n
    r = float(np.max(arm_parameter(arm, "radius"))) if radius is None else radius
    qmin, qmax = arm_parameter(arm, "q_min"), arm_parameter(arm, "q_max")
    x0, y0, h = arm.base_pose
    c = np.asarray(polygon.centroid.coords[0])
    sigma = 1.0 if np.cos(h) * (c[1] - y0) - np.sin(h) * (c[0] - x0) >= 0 else -1.0
    q = np.zeros(n)
    if np.min(_link_gaps(polygon, chain_points(arm, q), r)) < margin:
        raise ValueError("wrap_guess: the straight arm already touches the object")

    def clearance(j, alphas):
        qs = np.repeat(q[None, :], len(alphas), axis=0)
        qs[:, j] += sigma * alphas
        pts = chain_points(arm, qs)
        obj = _link_gaps(polygon, pts, r)[:, j:]
        return obj, _self_gap(pts, j, r)

    j = 0
    while j < n:
        room = qmax[j] - q[j] if sigma > 0 else q[j] - qmin[j]
        grid = np.arange(0.0, room + 1e-12, step)
        obj, own = clearance(j, grid)
        bad = np.nonzero((np.min(obj, axis=1) < margin) | (own < margin))[0]
        if len(bad) == 0:
            if j == 0:
                raise ValueError("wrap_guess: the base sweep never reaches the object")
            j += 1
            continue
        k = bad[0]
        lo, hi = (grid[k - 1], grid[k]) if k > 0 else (0.0, 0.0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            o, s = clearance(j, np.array([mid]))
            lo, hi = (mid, hi) if min(o.min(), s[0]) >= margin else (lo, mid)
        obj, own = clearance(j, np.array([lo]))
        q[j] += sigma * lo
        if own[0] < obj.min() + 1e-6 and own[0] < margin + 1e-6:
            break  # the arm would run into itself: the wrap ends here
        touching = np.nonzero(obj[0] <= obj.min() + 1e-4)[0]
        j = j + int(touching.max()) + 1
    gaps = _link_gaps(polygon, chain_points(arm, q), r)
    return q, [int(k) + 1 for k in np.nonzero(gaps < margin + 1e-3)[0]]


def convex_pieces(polygon):
    """Convex pieces (ccw vertex arrays) and their half-planes ``A x <= c`` (unit outward normals).

    Parameters
    ----------
    polygon : shapely Polygon
        A simple polygon (its exterior); a concave one is split by
        :func:`~octocosim.files.object_file.convex_decomposition`.

    Returns
    -------
    list of (ndarray, ndarray, ndarray)
        Per piece: its vertices (k, 2), ``A`` (k, 2) and ``c`` (k,).
    """
    v = np.asarray(polygon.exterior.coords)[:-1]
    pieces = [v] if is_convex(v) else convex_decomposition(v)
    out = []
    for p in pieces:
        p = np.asarray(p, float)
        if np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) < 0:
            p = p[::-1]
        e = np.roll(p, -1, axis=0) - p
        A = np.column_stack([e[:, 1], -e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]
        out.append((p, A, np.sum(A * p, axis=1)))
    return out


def capsule_depth(polygon, a, b, r) -> float:
    """How deep the capsule (segment ab, radius r) reaches into `polygon` (0 if clear).

    Parameters
    ----------
    polygon : shapely Polygon
        The object.
    a, b : array_like, shape (2,)
        End points of the capsule's core segment, m.
    r : float
        Capsule radius, m.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> round(capsule_depth(box(0, 0.03, 1, 1), (0, 0), (1, 0), 0.05), 12)   # 5 cm radius, the face 3 cm off
    0.02
    """
    from shapely.geometry import LineString, Point

    seg = LineString([a, b])
    if not seg.intersects(polygon):
        return max(0.0, r - polygon.distance(seg))
    # The core itself enters: depth is r plus how far inside its deepest sampled point lies.
    inside = [polygon.exterior.distance(Point(p)) for p in np.linspace(a, b, 101) if polygon.contains(Point(p))]
    return r + max(inside, default=0.0)


def close_pairs(pts, radius, within):
    """Non-adjacent link pairs (i < j - 1) closer than `within` beyond contact.

    Parameters
    ----------
    pts : ndarray, shape (n+1, 2)
        Chain points (base, joints, tip), m.
    radius : float
        Capsule radius of every link, m: two links touch at a core distance of ``2 radius``.
    within : float
        Largest clearance between the capsules that counts, m.

    Returns
    -------
    list of (int, int)
        The pairs, 0-based link indices.

    Examples
    --------
    >>> pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0.05]])   # a square loop, nearly closed
    >>> close_pairs(pts, 0.02, 0.05)
    [(0, 3)]
    """
    n = len(pts) - 1
    a, b = pts[:-1], pts[1:]
    d = segment_distance(a[:, None], b[:, None], a[None], b[None]) - 2 * radius
    return [(i, j) for i in range(n) for j in range(i + 2, n) if d[i, j] < within]
