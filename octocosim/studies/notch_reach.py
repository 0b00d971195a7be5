"""How much of a concave object's notch the Octograsp's sweeps can reach at all (issue 17).

Each Octograsp sweep turns the whole distal chain about one joint until it meets the object, so a
chain swept about a joint outside the object first meets the object's convex hull: only the last
links, swept about a joint past a notch's lip, reach into a notch.  :func:`notch_reach` plays one
attempt kinematically (:func:`octocosim.grasp.planner.kinematic_attempt`) against the *true* shape
from every candidate base pose the planner would try, and measures how much of the notch (the
convex hull less the shape) the links' capsules cover at the attempt's stops: the best single
attempt, and all of them together.  What no attempt covers stays unexplored, so a model that
keeps only what the evidence rules out fills it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["notch_reach"]


def notch_reach(arm, shape, headings: int = 16, along=None, clearance: float = 0.04) -> dict:
    """The largest part of `shape`'s notch one attempt's links cover, and what all attempts cover together.

    Parameters
    ----------
    arm : octocosim.grasp.planner.KinematicArm
        The arm.
    shape : shapely Polygon
        The true shape, placed in the world.
    headings : int
        Arm directions tried (as the planner).
    along : sequence of float, optional
        Where along the arm the shape's middle is put (default 0.40 to 0.95 in steps of 0.01).
    clearance : float
        Gap between the straight arm's capsules and the shape, m.

    Returns
    -------
    dict
        ``notch_fraction`` (the notch's area over the shape's), ``best`` (the largest fraction of
        the notch one attempt covers), ``best_base`` (its base pose), ``together`` (the fraction all
        attempts cover) and ``attempts`` (how many were played).

    Examples
    --------
    A 4-link arm of 0.1 m links beside a 0.1 m L whose notch faces away from its base:

    >>> from shapely import Polygon
    >>> from octocosim.grasp.planner import KinematicArm
    >>> arm = KinematicArm(np.full(4, 0.1), np.full(4, 0.025), np.full(4, 2.6))
    >>> l_shape = Polygon([(0.15, 0.05), (0.25, 0.05), (0.25, 0.1), (0.2, 0.1), (0.2, 0.15), (0.15, 0.15)])
    >>> r = notch_reach(arm, l_shape, headings=4, along=(0.5,))
    >>> round(r["notch_fraction"], 3), 0.0 <= r["best"] <= r["together"] <= 1.0
    (0.167, True)
    """
    import shapely

    from ..grasp.planner import DistanceField, _candidate_bases, kinematic_attempt

    hull_gap = shape.convex_hull.difference(shape)
    notch = shapely.union_all([g for g in getattr(hull_gap, "geoms", [hull_gap]) if g.area > 1e-12])
    out = {"notch_fraction": float(notch.area / shape.area), "best": 0.0, "best_base": None, "together": 0.0,
           "attempts": 0}
    if notch.is_empty:
        return out
    r_max = float(np.max(arm.radii))
    field = DistanceField(shape, margin=2 * r_max + 0.01, resolution=float(np.min(arm.radii)) / 10)
    along = tuple(np.arange(0.40, 0.955, 0.01)) if along is None else tuple(along)
    covered = []
    for base in _candidate_bases(shape, arm.reach, r_max, clearance, headings, along):
        q, stops = kinematic_attempt(arm, field, base)
        chains = [arm.chains(base, qs[None, :])[0] for _, qs in stops] + [arm.chains(base, q[None, :])[0]]
        pieces = [shapely.union_all(shapely.buffer(shapely.linestrings(np.stack([c[:-1], c[1:]], 1)), arm.radii))
                  .intersection(notch) for c in chains]
        out["attempts"] += 1
        best = max(p.area for p in pieces) / notch.area
        if best > out["best"]:
            out["best"], out["best_base"] = float(best), tuple(float(b) for b in base)
        covered += [p for p in pieces if not p.is_empty]
    if covered:
        out["together"] = float(shapely.union_all(covered).area / notch.area)
    return out
