"""A wrap's contacts found by geometry, and its grasp quality (:func:`evaluate_grasp`).

Contacts are detected on each link's capsule (its segment's ends and the
feet of the polygon's vertices on it, within a tolerance, merged per link)
and weighed by the torque-limited epsilon of
:class:`~octocosim.grasp.wrench_quality.GraspWrenchSet` about the polygon's
centroid, with its circumradius as torque length.  The planner
(:mod:`octocosim.grasp.wrap_planning`) evaluates its plan with it on the
model, and the grasp run re-evaluates that plan on the true object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..physics.arm import arm_parameter
from .wrap_geometry import capsule_depth
from .wrench_quality import Contact, GraspWrenchSet

__all__ = ["GraspEvaluation", "evaluate_grasp", "grasp_contacts"]


@dataclass(frozen=True)
class GraspEvaluation:
    """Contacts and quality of a configuration against a polygon.

    ``epsilon`` (N) is the torque-limited Ferrari-Canny measure,
    ``squeeze`` (N) the largest internal preload on every contact,
    ``penetration`` (m) the deepest capsule overlap with the polygon
    (0 when clear), ``gaps`` (m) each link's clearance.

    Parameters
    ----------
    contacts : list of octocosim.grasp.wrench_quality.Contact
        The contacts found.
    epsilon : float
        Torque-limited Ferrari-Canny measure, N.
    squeeze : float
        Largest internal preload on every contact, N.
    penetration : float
        Deepest capsule overlap with the polygon, m.
    gaps : ndarray, shape (n,)
        Each link's clearance, m.
    wrench_set : octocosim.grasp.wrench_quality.GraspWrenchSet
        The grasp's wrench set, for further queries.
    """

    contacts: list
    epsilon: float
    squeeze: float
    penetration: float
    gaps: np.ndarray
    wrench_set: GraspWrenchSet = field(repr=False)

    @property
    def contact_links(self) -> list[int]:
        """Sorted distinct link indices (1-based) in contact."""
        return sorted({c.link for c in self.contacts})


def evaluate_grasp(arm, q, polygon, mu: float = 0.3, tol: float = 5e-4, merge: float = 5e-3,
                   reference=None, length=None, radius=None) -> GraspEvaluation:
    """Detect the contacts of `arm` at `q` on `polygon` and compute the grasp quality.

    A contact is a point of a link's core segment (its ends, and the feet
    of the polygon's vertices on it) whose capsule clearance is below
    `tol`; the object point is the nearest boundary point and the inward
    normal points from the segment to it.  Candidates on one link whose
    object points lie within `merge` of each other keep the closest one
    (a smooth boundary touches a straight link at one point), so a link
    flat on a face keeps its two ends.  Torques are about `reference`
    (default the centroid) scaled by `length` (default the circumradius).

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm; its torque limits bound the grasp.
    q : array_like, shape (n,)
        Joint angles, rad.
    polygon : shapely Polygon
        The object (model or truth), world frame.
    mu : float
        Friction coefficient of every contact.
    tol : float
        Largest capsule clearance of a contact, m.
    merge : float
        Distance within which one link's object points merge, m.
    reference : (x, y), optional
        Point the torques are taken about, m.
    length : float, optional
        Torque scale length, m.
    radius : float, optional
        Capsule radius of every link, m; default the largest of the arm's.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from shapely.geometry import box
    >>> arm = example_arm(2)     # two 0.1 m links along x, radius 0.02 m
    >>> ev = evaluate_grasp(arm, [0.0, 0.0], box(0.05, 0.02, 0.15, 0.12))
    >>> ev.contact_links, round(ev.penetration, 9), ev.epsilon
    ([1, 2], 0.0, 0.0)
    """
    r = float(np.max(arm_parameter(arm, "radius"))) if radius is None else radius
    o = np.asarray(polygon.centroid.coords[0]) if reference is None else np.asarray(reference, float)
    if length is None:
        length = float(np.max(np.linalg.norm(np.asarray(polygon.exterior.coords)[:-1] - o, axis=1)))
    contacts, gaps, depth = grasp_contacts(arm, q, polygon, mu, tol, merge, r)
    W = GraspWrenchSet.from_arm(arm, q, contacts, reference=o, length=length)
    eps = W.epsilon().epsilon if contacts else 0.0
    sq = W.max_squeeze().scale if contacts else 0.0
    return GraspEvaluation(contacts, eps, sq, depth, gaps, W)


def grasp_contacts(arm, q, polygon, mu: float = 0.3, tol: float = 5e-4, merge: float = 5e-3,
                   radius=None) -> tuple[list, np.ndarray, float]:
    """The contacts of `arm` at `q` on `polygon`, as :func:`evaluate_grasp` finds them, without the quality.

    Parameters
    ----------
    arm, q, polygon, mu, tol, merge, radius
        As for :func:`evaluate_grasp`.

    Returns
    -------
    contacts : list of octocosim.grasp.wrench_quality.Contact
    gaps : ndarray, shape (n,)
        Each link's capsule clearance, m.
    penetration : float
        The deepest capsule overlap with the polygon, m (0 when clear).

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from shapely.geometry import box
    >>> contacts, gaps, depth = grasp_contacts(example_arm(2), [0.0, 0.0], box(0.05, 0.02, 0.15, 0.12))
    >>> sorted({c.link for c in contacts}), round(depth, 9)
    ([1, 2], 0.0)
    """
    import shapely
    from shapely.geometry import LineString, Point
    from shapely.ops import nearest_points

    r = float(np.max(arm_parameter(arm, "radius"))) if radius is None else radius
    pts = np.asarray(arm.link_points(np.asarray(q, float)), float)
    verts = np.asarray(polygon.exterior.coords)[:-1]
    boundary = polygon.exterior
    contacts, gaps, depth = [], np.zeros(arm.n), 0.0
    for k in range(arm.n):
        a, b = pts[k], pts[k + 1]
        seg = LineString([a, b])
        gaps[k] = polygon.distance(seg) - r
        depth = max(depth, capsule_depth(polygon, a, b, r))
        if gaps[k] > tol:
            continue
        ab = b - a
        t = np.clip((verts - a) @ ab / (ab @ ab), 0.0, 1.0)
        cands = np.vstack([a, b, a + t[:, None] * ab])
        found = []
        for x in cands:
            px = Point(x)
            g = shapely.distance(px, polygon) - r
            if g > tol or polygon.contains(px):
                continue
            y = np.asarray(nearest_points(boundary, px)[0].coords[0])
            found.append((g, x, y))
        found.sort(key=lambda f: f[0])
        kept = []
        for g, x, y in found:
            if all(np.hypot(*(y - yk)) > merge for _, _, yk in kept):
                kept.append((g, x, y))
        for _, x, y in kept:
            contacts.append(Contact(k + 1, y, y - x, mu))
    return contacts, gaps, float(max(depth, 0.0))
