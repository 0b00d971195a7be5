"""The object model from touch evidence: through the contacts, clear of the swept free space.

:func:`touch_model` turns an :class:`~octocosim.grasp.evidence.Evidence`
(the free space the arm swept, the contacts it localised) into a polygon.

Formulation (``convex=True``, the prior of the paper's objects).  A convex
object ``O`` touched at boundary points ``p_c`` by the capsules of the arm
satisfies three things the evidence gives directly:

* ``conv(p_c) ⊆ O`` -- the contacts' hull lies inside;
* ``O ⊆ H_c`` for every contact -- the capsule's tangent line at a contact
  separates two convex bodies that touch there, so the object lies on the
  far side of it (the half-plane ``(x - p_c) . n_c <= 0``, ``n_c`` the
  object's outward normal, from the contact to the link's axis).  On a
  link's flat side that line is the side itself, so it does not depend on
  where along the link the contact was;
* ``O ∩ F = ∅`` -- nothing of it lies in the swept free space ``F``.

The model is the upper bound these allow, held to within ``extent`` of the
contacts where nothing else bounds it:
``M = (∩_c H_c) ∩ (conv(p_c) ⊕ extent) \\ F``, keeping only the pieces that
hold a contact.  So

* it never overlaps the free space;
* a configuration that touched nothing only grows ``F``, so it only removes
  area, and only area that is truly outside the object: the area error
  never increases;
* a contact only adds a half-plane (cutting) and widens the hull.

Robustness.  Contacts that contradict the rest are dropped, each with its
reason (:attr:`TouchModel.dropped`): one deeper inside the free space than
its uncertainty (the arm was there without touching: a false or
mislocalised contact), and, with the convex prior, the contacts whose
half-plane cuts off other contacts by more than ``tolerance`` plus both
uncertainties (the one in most such conflicts is dropped first; of those tied,
one whose normal, turned by under 0.2 rad, would cut nothing, then the least
certain; until none is left).  Where the half-planes kept
still leave a contact farther from the model than that slack (they can, together,
where no two conflict: on a sliver, or at a sharp tip), the contacts' hull is
added back: the first fact holds, and the half-planes give way.  ``convex=False`` keeps only the first and third facts:
``M = conv(p_c) ⊕ extent \\ F``, which free space can carve concave.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["clip_convex", "TouchModel", "touch_model", "halfplane"]


@dataclass(frozen=True)
class TouchModel:
    """Result of :func:`touch_model`.

    Parameters
    ----------
    polygon : shapely geometry
        The model (empty without contacts).
    contacts : ndarray, shape (k, 2)
        The contacts kept, in the model's frame.
    normals : ndarray, shape (k, 2)
        Their outward normals.
    uncertainty : ndarray, shape (k,)
        Their uncertainties, m.
    attempts : ndarray of int, shape (k,)
        The attempt of each kept contact.
    dropped : list of (int, str)
        Index (into the evidence's contacts, in order) and reason of each contact dropped.
    lower : shapely geometry
        ``conv(contacts) \\ F``: what surely is object (for a convex object).
    free_space : shapely geometry
        The free space used.
    boundary : ndarray, shape (m, 2)
        Points along the model's boundary, at most `spacing` apart.
    boundary_gap : ndarray, shape (m,)
        Distance from each boundary point to the nearest kept contact, m: how far the model's
        boundary there is from direct evidence that the object is there.
    upper : shapely geometry
        Where the object may still be: as the model, but reaching ``plausible`` beyond the
        contacts' hull instead of ``extent`` (for keeping the arm clear of it).
    tight : shapely geometry
        As the model, but reaching nothing beyond the contacts' hull (``extent`` 0): the
        contacts' hull cut by the half-planes, clear of the free space.
    """

    polygon: object
    contacts: np.ndarray
    normals: np.ndarray
    uncertainty: np.ndarray
    attempts: np.ndarray
    dropped: list
    lower: object
    free_space: object
    boundary: np.ndarray
    boundary_gap: np.ndarray
    upper: object = None
    tight: object = None

    @property
    def area(self) -> float:
        return float(self.polygon.area)


def halfplane(point, normal, size: float):
    """The half-plane ``(x - point) . normal <= 0`` as a square polygon of side ``2 size`` on it.

    Parameters
    ----------
    point : array_like, shape (2,)
        A point on its boundary line.
    normal : array_like, shape (2,)
        Its outward normal (need not be unit).
    size : float
        Half the side of the square kept (it must hold everything of interest).

    Examples
    --------
    >>> halfplane([0, 0], [0, 1], 1.0).bounds
    (-1.0, -2.0, 1.0, 0.0)
    """
    from shapely.geometry import Polygon

    p = np.asarray(point, float)
    n = np.asarray(normal, float)
    n = n / np.hypot(*n)
    t = np.array([-n[1], n[0]])
    return Polygon([p + size * t, p + size * t - 2 * size * n, p - size * t - 2 * size * n, p - size * t])


def clip_convex(polygon, points, normals, eps: float = 1e-12):
    """A convex polygon clipped by the half-planes ``(x - p) . n <= 0``, vertex by vertex.

    GEOS's overlay of a polygon with a half-plane whose line runs along one of
    its edges can come out degenerate (a MultiPoint for a polygon of 46 cm2,
    found by hypothesis); clipping the vertex list directly has no such case.

    Parameters
    ----------
    polygon : shapely Polygon
        Convex.
    points, normals : array_like, shape (k, 2)
        A point on each half-plane's line and its outward normal.
    eps : float
        Vertices within this distance outside a line count as on it, m.

    Returns
    -------
    shapely Polygon
        The clipped polygon (empty if nothing is left).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> clip_convex(box(0, 0, 1, 1), [[0.5, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, 0.0]]).area
    0.5
    """
    from shapely.geometry import Polygon

    if polygon.is_empty:
        return Polygon()
    v = np.asarray(polygon.exterior.coords)[:-1]
    for p, n in zip(np.asarray(points, float), np.asarray(normals, float)):
        n = n / np.hypot(*n)
        d = (v - p) @ n
        if np.all(d <= eps):
            continue
        if np.all(d > eps):
            return Polygon()
        out = []
        for i in range(len(v)):
            a, b, da, db = v[i], v[(i + 1) % len(v)], d[i], d[(i + 1) % len(v)]
            if da <= eps:
                out.append(a)
            if (da <= eps) != (db <= eps):
                out.append(a + (b - a) * float(np.clip(da / (da - db), 0.0, 1.0)))
        v = np.array(out)
        if len(v) < 3:
            return Polygon()
    poly = Polygon(v)
    return poly if poly.area > 0 else Polygon()


def _depth_in(free, pts):
    """How deep each point lies inside the free space (0 outside)."""
    import shapely

    if free.is_empty or not len(pts):
        return np.zeros(len(pts))
    inside = shapely.contains_xy(free, pts[:, 0], pts[:, 1])
    out = np.zeros(len(pts))
    if inside.any():
        out[inside] = shapely.distance(free.boundary, shapely.points(pts[inside]))
    return out


def _conflicts(P, N, U, keep, tolerance, point_used, turn: float = 0.2):
    """Greedily drop the contacts whose half-planes cut off other contacts; returns the dropped indices.

    Only the points of contacts in `point_used` count as cut off (the others give a half-plane only).
    `turn` (rad): a half-plane that a normal turned by less than this would clear is the one to
    doubt, of contacts otherwise tied.
    """
    dropped = []
    while True:
        idx = np.flatnonzero(keep)
        if len(idx) < 2:
            return dropped
        # how far contact j lies outside contact i's half-plane
        diff = P[idx][None, :, :] - P[idx][:, None, :]
        D = np.einsum("ijk,ik->ij", diff, N[idx])
        slack = tolerance + U[idx][:, None] + U[idx][None, :]
        conf = (D > slack) & point_used[idx][None, :]
        count = conf.sum(0) + conf.sum(1)
        if count.max() == 0:
            return dropped
        # the contact in most conflicts goes; of those tied, first one whose half-plane a turn of
        # under `turn` would clear of every point it cuts (a face contact's normal a tenth of a
        # radian off, where the link met the face near its end, cuts a corner 0.1 m on by 15 mm:
        # the corner is not the one to doubt), then the least certain
        tied = np.flatnonzero(count == count.max())
        dist = np.hypot(diff[..., 0], diff[..., 1])
        needed = np.where(conf, (D - slack) / np.maximum(dist, 1e-12), 0.0)
        normal_wrong = (conf.sum(1) > 0) & (np.max(needed, axis=1) < np.sin(turn))
        if normal_wrong[tied].any():
            tied = tied[normal_wrong[tied]]
        worst = idx[tied[int(np.argmax(U[idx][tied]))]]
        keep[worst] = False
        dropped.append(int(worst))


def touch_model(evidence, attempts=None, poses=None, extent: float = 0.02, convex: bool = True,
                tolerance: float = 2e-3, free_tolerance: float = 1e-3, spacing: float = 2e-3,
                point_uncertainty: float = np.inf, plausible: float | None = None,
                corroborate: int | None = None) -> TouchModel:
    """The object's model from the evidence (see the module docstring for the formulation).

    Parameters
    ----------
    evidence : octocosim.grasp.evidence.Evidence
        Free space and contacts.
    attempts : sequence of int, optional
        The attempts to use (default all).
    poses : mapping of attempt -> (x, y, heading), optional
        The object's pose at each attempt: the evidence is mapped into the
        object's frame.  Default: the object did not move (world frame).
    extent : float
        How far beyond its contacts' hull the model may reach where no
        half-plane or free space bounds it, m.
    convex : bool
        Use the convex prior (the contacts' half-planes).
    tolerance : float
        Slack of the half-plane consistency test, m.
    free_tolerance : float
        How much deeper than its uncertainty a contact may lie in the free space, m.
    spacing : float
        Spacing of the returned boundary points, m.
    point_uncertainty : float
        Contacts less certain than this (m) give only their half-plane, not a point of the
        hull: where along a link a contact was can be poorly known when its side is not.
    plausible : float, optional
        How far beyond the contacts' hull :attr:`TouchModel.upper` reaches, m (default four
        times `extent`, at least 5 cm).
    corroborate : int, optional
        A contact less certain than `point_uncertainty` is still a point of the hull when at
        least this many other kept contacts lie within `point_uncertainty` of it: separate
        localisations that agree place the boundary there.  Default: never.

    Returns
    -------
    TouchModel

    Examples
    --------
    A 0.1 m square touched once on each side by flat links (normals
    outward), and a link that swept past its right-hand side: the model is
    the square.

    >>> from octocosim.grasp.evidence import Evidence
    >>> ev = Evidence(margin=0.0)
    >>> for p, n in [((0, -0.05), (0, -1)), ((0.05, 0), (1, 0)), ((0, 0.05), (0, 1)), ((-0.05, 0), (-1, 0))]:
    ...     _ = ev.add_contact(p, link=2, t=0.0, uncertainty=1e-4, normal=n)
    >>> _ = ev.add_configuration([[0.06, -0.1], [0.06, 0.1]], 0.01, t=0.1)
    >>> m = touch_model(ev, extent=0.05)
    >>> round(m.area, 4), m.dropped
    (0.01, [])
    """
    import shapely

    from .shape_model import _gather

    atts = evidence.attempts if attempts is None else list(attempts)
    P, U, N, free = _gather(evidence, poses, atts)
    A = np.concatenate([np.full(len(evidence.contact_points(a)), a) for a in atts]) if atts else np.zeros(0, int)
    # contact indices into the evidence's own order
    index = np.concatenate([[i for i, c in enumerate(evidence.contacts) if c.attempt == a] for a in atts]
                           ).astype(int) if len(P) else np.zeros(0, int)
    empty = shapely.Polygon()
    if len(P) == 0:
        return TouchModel(empty, P, N, U, A, [], empty, free, np.zeros((0, 2)), np.zeros(0))
    keep = np.ones(len(P), bool)
    dropped = []
    deep = _depth_in(free, P) > U + free_tolerance
    for i in np.flatnonzero(deep):
        keep[i] = False
        dropped.append((int(index[i]), "inside the swept free space"))
    has_normal = np.all(np.isfinite(N), axis=1)
    if convex:
        sub = keep & has_normal
        for i in _conflicts(P, np.where(has_normal[:, None], N, 0.0), U, sub, tolerance, U <= point_uncertainty):
            keep[i] = False
            dropped.append((int(index[i]), "its half-plane cuts off other contacts"))
    Pk, Nk, Uk = P[keep], N[keep], U[keep]
    sure = Uk <= point_uncertainty
    if corroborate is not None and np.isfinite(point_uncertainty) and len(Pk) > 1:
        close = np.hypot(Pk[:, None, 0] - Pk[None, :, 0], Pk[:, None, 1] - Pk[None, :, 1]) <= point_uncertainty
        sure |= close.sum(axis=1) - 1 >= int(corroborate)
    if not sure.any():
        return TouchModel(empty, Pk, Nk, Uk, A[keep], dropped, empty, free, np.zeros((0, 2)), np.zeros(0))
    Ps, Us = Pk[sure], Uk[sure]
    hull = shapely.convex_hull(shapely.multipoints(Ps))
    if hull.geom_type != "Polygon" or hull.area <= np.pi * float(np.mean(Us)) ** 2:
        hull = shapely.convex_hull(shapely.union_all(shapely.buffer(shapely.points(Ps), Us)))
    far = max(4.0 * extent, 0.05) if plausible is None else float(plausible)
    pts = shapely.points(Ps)
    slack = tolerance + Us + float(np.max(Uk)) + 1e-9

    def bounded(reach):
        region = hull.buffer(reach, quad_segs=8) if reach > 0 else hull
        if convex:
            ok = np.all(np.isfinite(Nk), 1)
            clipped = clip_convex(region, Pk[ok], Nk[ok])
            # The half-planes give way to the contacts' hull where together they leave a kept
            # contact farther off than the consistency test allows any single one to (a
            # sliver's crossing half-planes, or a tip contact given its neighbour face's normal,
            # left nothing at all).
            off = shapely.distance(clipped, pts) if not clipped.is_empty else np.full(len(Ps), np.inf)
            region = shapely.union(clipped, hull) if np.any(off > slack) else clipped
        out = region if free.is_empty else region.difference(free)
        # keep the pieces that hold a contact: a connected object lies in them
        parts = [g for g in getattr(out, "geoms", [out]) if g.geom_type == "Polygon" and g.area > 1e-12]
        held = [g for g in parts if np.any(shapely.distance(g, pts) <= Us + free_tolerance)]
        return shapely.union_all(held) if held else empty

    model = bounded(extent)
    lower = hull if free.is_empty else hull.difference(free)
    boundary, gap = _boundary_gap(model, Ps, spacing)
    return TouchModel(model, Pk, Nk, Uk, A[keep], dropped, lower, free, boundary, gap, bounded(far),
                      model if extent <= 0 else bounded(0.0))


def _boundary_gap(model, contacts, spacing):
    import shapely

    if model.is_empty:
        return np.zeros((0, 2)), np.zeros(0)
    rings = [np.asarray(shapely.segmentize(g.exterior, spacing).coords)[:-1]
             for g in getattr(model, "geoms", [model])]
    b = np.vstack(rings)
    d = np.hypot(b[:, None, 0] - contacts[None, :, 0], b[:, None, 1] - contacts[None, :, 1])
    return b, d.min(axis=1)
