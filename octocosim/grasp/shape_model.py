"""Object shape (and motion) from touch evidence: contacts on the boundary, free space outside.

:func:`carve_model` builds a shape that can be concave: a region bounded
by the contacts, minus the swept free space.  :func:`estimate_motion`
estimates the object's planar pose per attempt together with its shape in
its own frame.  Both read an :class:`octocosim.grasp.evidence.Evidence`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError
from .pose_fit import _affine, _fit_attempt, to_object_frame

__all__ = ["ShapeModel", "carve_model", "MotionEstimate", "estimate_motion", "to_object_frame"]


@dataclass(frozen=True)
class ShapeModel:
    """Result of :func:`carve_model`.

    Parameters
    ----------
    polygon : shapely Polygon or MultiPolygon
        The model (empty without contacts).
    boundary : ndarray, shape (m, 2)
        Points along the model's exterior(s), at most `spacing` apart.
    uncertainty : ndarray, shape (m,)
        Per boundary point: distance to the nearest contact plus that
        contact's uncertainty (m): how far the point is from evidence that
        the boundary is there.  Near a contact it is the contact's own.
    free_distance : ndarray, shape (m,)
        Per boundary point: distance to the free space (m), the room the
        true boundary has outward (inf if no free space).
    contacts : ndarray, shape (k, 2)
        The contacts used (in the model's frame).
    contact_uncertainty : ndarray, shape (k,)
    contact_normals : ndarray, shape (k, 2)
        Outward normals of the contacts (in the model's frame), NaN where unknown.
    support : shapely geometry
        The contact-bounded region before the free space was removed.
    free_space : shapely geometry
        The free space removed (in the model's frame).
    """

    polygon: object
    boundary: np.ndarray
    uncertainty: np.ndarray
    free_distance: np.ndarray
    contacts: np.ndarray
    contact_uncertainty: np.ndarray
    contact_normals: np.ndarray
    support: object
    free_space: object

    @property
    def area(self) -> float:
        return float(self.polygon.area)


def _gather(evidence, poses, attempts):
    """Contacts, uncertainties and free space of `attempts`, in the object frame."""
    import shapely
    from shapely.affinity import affine_transform

    pts, unc, nrm, free = [], [], [], []
    for a in attempts:
        pose = (0.0, 0.0, 0.0) if poses is None else poses[a]
        c = evidence.contact_points(a)
        if len(c):
            pts.append(to_object_frame(c, pose))
            unc.append(evidence.contact_uncertainties(a))
            th = float(pose[2])
            n = evidence.contact_normals(a)
            nrm.append(np.column_stack([np.cos(th) * n[:, 0] + np.sin(th) * n[:, 1],
                                        -np.sin(th) * n[:, 0] + np.cos(th) * n[:, 1]]))
        f = evidence.free_space(a)
        if not f.is_empty:
            free.append(f if poses is None else affine_transform(f, _affine(pose, inverse=True)))
    pts = np.vstack(pts) if pts else np.zeros((0, 2))
    unc = np.concatenate(unc) if unc else np.zeros(0)
    nrm = np.vstack(nrm) if nrm else np.zeros((0, 2))
    free = shapely.union_all(free) if free else shapely.Polygon()
    return pts, unc, nrm, free


def _support(points, unc):
    """The contact-bounded region: the convex hull of the contacts.

    With fewer than three contacts, or contacts (nearly) on a line, the
    hull of the contacts' uncertainty disks: a disk or a stadium, bounded
    and no larger than the evidence allows.
    """
    import shapely

    mp = shapely.multipoints(points)
    hull = shapely.convex_hull(mp)
    floor = float(np.pi * np.mean(unc) ** 2)
    if hull.geom_type == "Polygon" and hull.area > floor:
        return hull
    return shapely.convex_hull(shapely.union_all(shapely.buffer(shapely.points(points), unc)))


def carve_model(evidence, poses=None, attempts=None, spacing: float = 2e-3) -> ShapeModel:
    """Shape from touch: the contacts' hull minus the swept free space.

    Formulation.  Contacts are points of the boundary; free space is
    outside the object.  The model is ``S = R(contacts) \\ F``: ``R`` the
    convex hull of the contacts, ``F`` the swept free space (capsules
    shrunk by the evidence's margin).  So

    * it never overlaps free space (``S`` and ``F`` are disjoint by
      construction);
    * it can be concave: free space that sweeps into a notch carves it out,
      however few contacts lie inside it;
    * a configuration that touched nothing only grows ``F``, so it can only
      remove area, and only area that is truly outside the object: the
      area error never increases (all components of ``S`` are kept, since
      dropping one without contacts could drop object);
    * with sparse contacts ``R`` is the hull of what was touched (for a
      convex object it lies inside the object, so the error falls as
      contacts are added); one or two contacts give the hull of their
      uncertainty disks.

    The convex hull rather than an alpha shape or an implicit surface: an
    alpha shape needs a length scale it cannot know from sparse contacts
    (too small and it cuts into convex objects between contacts, too large
    and it bridges), and whether a concavity is empty is known only where
    the arm has been, which is exactly what the free space records.  What
    stays bridged is concavity no capsule reached: the fillets of radius
    ``r - margin`` in concave corners and a ``margin``-wide strip along
    concave walls (about 0.5-1 % of the L and U test shapes at r = 10 mm,
    margin 0.1-0.5 mm), and notches the arm never swept.

    Parameters
    ----------
    evidence : octocosim.grasp.evidence.Evidence
    poses : mapping or array_like of (x, y, heading), optional
        The object's world pose per attempt; evidence is mapped into the
        object's frame.  Default: the object did not move (world frame).
    attempts : sequence of int, optional
        Attempts to use (default all).
    spacing : float
        Largest spacing of the returned boundary points (m).

    Returns
    -------
    ShapeModel

    Examples
    --------
    Contacts on the four sides of a 0.1 m square, and a link that swept
    through its right half without touching: the model loses that half.

    >>> from octocosim.grasp.evidence import Evidence
    >>> ev = Evidence(margin=0.0)
    >>> for p in [(0, -0.05), (0.05, 0), (0, 0.05), (-0.05, 0)]:
    ...     _ = ev.add_contact(p, link=1, t=0.0, uncertainty=1e-4)
    >>> round(carve_model(ev).area, 4)
    0.005
    >>> _ = ev.add_configuration([[0.06, -0.1], [0.06, 0.1]], 0.06, t=0.1)
    >>> round(carve_model(ev).area, 6)   # only x <= 0 is left
    0.0025
    """
    import shapely

    atts = evidence.attempts if attempts is None else list(attempts)
    pts, unc, nrm, free = _gather(evidence, poses, atts)
    if len(pts) == 0:
        empty = shapely.Polygon()
        return ShapeModel(empty, np.zeros((0, 2)), np.zeros(0), np.zeros(0), pts, unc, nrm, empty, free)
    support = _support(pts, unc)
    model = support if free.is_empty else shapely.difference(support, free)
    # Overlay can leave zero-area slivers; they carry nothing.
    parts = [g for g in getattr(model, "geoms", [model]) if g.geom_type == "Polygon" and g.area > 1e-14]
    model = shapely.union_all(parts) if parts else shapely.Polygon()
    boundary, u, fd = _boundary_uncertainty(model, pts, unc, free, spacing)
    return ShapeModel(model, boundary, u, fd, pts, unc, nrm, support, free)


def _boundary_uncertainty(model, pts, unc, free, spacing):
    import shapely

    if model.is_empty:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    rings = [np.asarray(shapely.segmentize(g.exterior, spacing).coords)[:-1]
             for g in getattr(model, "geoms", [model])]
    b = np.vstack(rings)
    d = np.hypot(b[:, None, 0] - pts[None, :, 0], b[:, None, 1] - pts[None, :, 1])
    u = np.min(d + unc[None, :], axis=1)
    fd = (np.full(len(b), np.inf) if free.is_empty
          else shapely.distance(free, shapely.points(b)))
    return b, u, np.asarray(fd, dtype=float)


@dataclass(frozen=True)
class MotionEstimate:
    """Result of :func:`estimate_motion`.

    Parameters
    ----------
    attempts : list of int
    poses : ndarray, shape (A, 3)
        The object's pose ``(x, y, heading)`` per attempt, in the order of
        `attempts`: object frame to world, ``world = R(heading) p + (x, y)``.
        The first attempt's is (0, 0, 0): its world frame is the object frame.
    model : ShapeModel
        The shape in the object frame, from all evidence at these poses.
    cost : ndarray, shape (A,)
        Final robust cost of each attempt's fit (0 for the first).
    iterations : int
        Sweeps over the attempts made.
    """

    attempts: list
    poses: np.ndarray
    model: ShapeModel
    cost: np.ndarray
    iterations: int

    def pose(self, attempt: int) -> np.ndarray:
        """The pose of one attempt.

        Parameters
        ----------
        attempt : int
            An attempt index, one of :attr:`attempts`.
        """
        return self.poses[self.attempts.index(attempt)]


def estimate_motion(evidence, initial_poses=None, iterations: int = 4, prior_sigma=(0.02, 0.02, 0.2),
                    sigma_free: float | None = None, tolerance=(2e-5, 2e-4), spacing: float = 2e-3,
                    significance: float | None = None) -> MotionEstimate:
    """Joint estimate of the object's pose per attempt and its shape in its own frame.

    Unknowns: the pose ``g_a`` (SE(2)) of every attempt but the first
    (the reference, identity), and the shape ``S`` in the object frame.
    Every contact of attempt a must lie on ``g_a(S)``'s boundary, and no
    part of ``g_a(S)`` may overlap attempt a's free space.

    Formulation: block-coordinate (Gauss-Seidel) least squares.  Given the
    poses, the shape is :func:`carve_model` of all evidence mapped into the
    object frame.  Given the shape, each attempt's pose minimises (robust
    soft-L1 least squares, scipy)

    * for each contact whose normal matches (within 0.3 rad, 20 mm) those
      of contacts of the other attempts: its distance to their tangent
      lines (point to plane, as in ICP: a face's tangent line runs on past
      the hull's corner-cutting chords, which biased the heading by up to
      13 mrad with 30 contacts per attempt); over the two uncertainties
      and 0.03 rad of normal error times the distance along the face;
    * for the other contacts: the signed distance to the boundary of the
      model built *without* that attempt (leave-one-out: a model containing
      the attempt's own contacts would fit them at any pose), over the
      contact's uncertainty combined with the model's at the nearest
      boundary point (a hull chord far from any contact is a guess);
    * how deep its contacts lie in the other attempts' free space (over
      `sigma_free`), and how deep that model's boundary lies in its own
      free space (over `sigma_free` combined with the boundary's
      uncertainty);
    * a weak prior on the change from the initial pose, `prior_sigma`
      (m, m, rad), which only matters where the evidence leaves the pose
      free (a circle's heading; an attempt with one contact).

    The first sweep registers the attempts in order against those before
    them (each starts from the previous one's pose, as pushes accumulate);
    later sweeps use all others, until no pose moves by more than
    `tolerance` (m, rad).  Poses are parametrised as a rotation about the
    reference contacts' centroid, so heading and position are not coupled
    through a distant world origin.  Why not one joint NLP: the shape is a
    polygon carved by free space, not a smooth function of a few
    parameters; alternating keeps each step a 3-unknown problem and the
    shape exactly :func:`carve_model`'s.

    With `significance`, each attempt's move from the attempt before it is
    then tested: fitted again from the previous attempt's pose, against the
    model of all other attempts, it must lower the cost by a likelihood ratio
    ``2 (cost at the previous pose - cost)`` above the chi-squared quantile of
    3 degrees of freedom at that level; otherwise the attempt keeps the
    previous attempt's pose.  A move the evidence cannot tell from its noise
    is then not taken.  That helps where the object hardly moves and hurts
    where it moves by a little each attempt (the README's measurements), so
    it is off by default.

    Parameters
    ----------
    evidence : octocosim.grasp.evidence.Evidence
    initial_poses : array_like, shape (A, 3), optional
        Starting poses in the order of ``evidence.attempts`` (e.g. from a
        quasi-static pushing model); default each from the last estimate.
    iterations : int
        Most sweeps over the attempts.
    prior_sigma : (float, float, float)
    sigma_free : float, optional
        Scale of free-space overlap (m); default the evidence's margin (at
        least 0.1 mm).
    tolerance : (float, float)
    spacing : float
        Spacing of the model's boundary samples (m).
    significance : float or None
        Level of the test of each attempt's move, e.g. 0.01 (None, the default: every fitted
        move is kept).

    Returns
    -------
    MotionEstimate

    Examples
    --------
    A square touched on all sides, then pushed 2 mm along x:

    >>> from octocosim.grasp.evidence import Evidence
    >>> ev = Evidence(margin=0.0)
    >>> side = np.linspace(-0.04, 0.04, 5)
    >>> pts = np.vstack([np.column_stack([side, -0.05 + 0 * side]), np.column_stack([0.05 + 0 * side, side]),
    ...                  np.column_stack([side, 0.05 + 0 * side]), np.column_stack([-0.05 + 0 * side, side])])
    >>> for p in pts:
    ...     _ = ev.add_contact(p, 1, 0.0, 1e-4)
    >>> _ = ev.begin_attempt()
    >>> for p in pts[::2] + [0.002, 0.0]:
    ...     _ = ev.add_contact(p, 1, 1.0, 1e-4)
    >>> est = estimate_motion(ev)
    >>> (est.poses.round(4) + 0.0).tolist()  # + 0.0: a -0.0 heading prints as 0.0
    [[0.0, 0.0, 0.0], [0.002, 0.0, 0.0]]
    """
    atts = list(evidence.attempts)
    if not atts:
        raise GeometryError("evidence: holds no attempts")
    prior = np.asarray(prior_sigma, dtype=float)
    sf = max(evidence.margin, 1e-4) if sigma_free is None else float(sigma_free)
    poses = {a: np.zeros(3) for a in atts}
    given = initial_poses is not None
    if given:
        init = np.asarray(initial_poses, dtype=float).reshape(len(atts), 3)
        poses = {a: init[i].copy() for i, a in enumerate(atts)}
        poses[atts[0]] = np.zeros(3)
    ref_pts = evidence.contact_points(atts[0])
    centre = ref_pts.mean(axis=0) if len(ref_pts) else np.zeros(2)
    data = {a: (evidence.contact_points(a), np.maximum(evidence.contact_uncertainties(a), 1e-6),
                evidence.contact_normals(a), evidence.free_space(a)) for a in atts}
    cost = {a: 0.0 for a in atts}
    sweeps = 0
    for sweep in range(max(1, int(iterations))):
        sweeps = sweep + 1
        moved = np.zeros(2)
        for i, a in enumerate(atts[1:], start=1):
            others = atts[:i] if sweep == 0 else [b for b in atts if b != a]
            if sweep == 0 and not given:
                poses[a] = poses[atts[i - 1]].copy()
            ref = carve_model(evidence, poses, others, spacing=spacing)
            if ref.polygon.is_empty:
                continue
            c, u, nrm, f = data[a]
            new, cost[a], _ = _fit_attempt(ref, c, u, nrm, f, poses[a], prior, centre, sf)
            change = np.abs(new - poses[a])
            moved = np.maximum(moved, [np.hypot(*change[:2]), change[2]])
            poses[a] = new
        if sweep > 0 and moved[0] <= tolerance[0] and moved[1] <= tolerance[1]:
            break
    if significance is not None and len(atts) > 1:
        from scipy.stats import chi2

        threshold = float(chi2.ppf(1.0 - float(significance), 3))
        for i, a in enumerate(atts[1:], start=1):
            still = poses[atts[i - 1]].copy()
            ref = carve_model(evidence, poses, [b for b in atts if b != a], spacing=spacing)
            if ref.polygon.is_empty:
                continue
            c, u, nrm, f = data[a]
            new, fitted, at_rest = _fit_attempt(ref, c, u, nrm, f, still, prior, centre, sf)
            if 2.0 * (at_rest - fitted) < threshold:
                poses[a], cost[a] = still, at_rest
            else:
                poses[a], cost[a] = new, fitted
    model = carve_model(evidence, poses, atts, spacing=spacing)
    arr = np.array([poses[a] for a in atts])
    return MotionEstimate(atts, arr, model, np.array([cost[a] for a in atts]), sweeps)
