"""An object model from the arm's own configurations: links to points to an inverse convex hull.

After each attempt the Octograsp's end configuration (and, optionally, the
arm as it stood at each detected contact) are what the arm knows about the
object: :func:`reconstruct` turns those chains of links into the inverse
convex hull of paper Section 3, choosing the centre of inversion where the
arm's curls agree.
"""

from __future__ import annotations

import numpy as np

from .inverse_hull import HullResult, discretise_links, inverse_convex_hull

__all__ = ["reconstruct"]


def reconstruct(configurations: list[np.ndarray], points_per_link: int, a_exp, radius=None,
                contacts=()) -> HullResult:
    """Inverse convex hull of an arm's discretised configurations (ends, and optionally contacts).

    Parameters
    ----------
    configurations : list of (n+1, 2) arrays
        Chain points (base, joints, tip) of each end configuration.
    points_per_link : int
    a_exp : float or 'auto'
    radius : array of n floats, optional
        The links' capsule radii.  A link touches the object with its
        surface, not its axis, so each link is first moved by its radius to
        its counter-clockwise side, the side an Octograsp meets the object
        with (every joint sweeps counter-clockwise); without this the model
        would be inflated by the radius all round.
    contacts : list of (n+1, 2) arrays, optional
        More configurations whose links join the model's points but not the
        choice of its origin: the arm as it stood when a contact was
        detected.  Every configuration of the arm lies outside the object,
        so each adds evidence of where the object is not; one taken as a
        joint stopped on contact has its links where they touched.

    Returns
    -------
    HullResult

    Notes
    -----
    The centre of inversion must lie inside the object.  The paper takes the
    mean of the contact locations, which touch alone does not give exactly;
    the mean of all link points is dragged towards the base by the part of
    the arm that reaches out to the object.  Here the origin is where the
    arm's curls agree: each end configuration, closed from tip back to base,
    encloses a region that holds the object; the regions of all attempts are
    intersected (skipping any that would empty it) and the origin is the
    centroid of what is left.  A long arm's region also holds the sliver
    between the arm and the closing line back to its base, so only the
    intersection over base positions pins the object down: the centroid of
    one such region can lie outside the object.  If no configuration
    encloses anything, the mean of the points is used.  Only the end
    configurations choose the origin: a configuration taken part-way through
    a wrap encloses a region that need not hold the object.

    Examples
    --------
    Four thick links lying counter-clockwise around a 2 x 2 square at the origin:

    >>> sq = [np.array([[-1.5, -1.1], [1.5, -1.1]]), np.array([[1.1, -1.5], [1.1, 1.5]]),
    ...       np.array([[1.5, 1.1], [-1.5, 1.1]]), np.array([[-1.1, 1.5], [-1.1, -1.5]])]
    >>> round(reconstruct(sq, 100, 0.05, radius=[0.1]).polygon.area, 1)
    4.0

    The top link stood 0.2 off the square at the end; as it was when its
    contact was detected, it lay on the face:

    >>> off = [c + [0.0, 0.2] if k == 2 else c for k, c in enumerate(sq)]
    >>> round(reconstruct(off, 100, 0.05, radius=[0.1]).polygon.area, 1)
    4.4
    >>> round(reconstruct(off, 100, 0.05, radius=[0.1], contacts=[sq[2]]).polygon.area, 1)
    4.0
    """
    from shapely.geometry import Polygon

    chains = list(configurations) + list(contacts)
    segments = np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in chains])
    if radius is not None:
        r = np.concatenate([np.broadcast_to(np.asarray(radius, float), (len(c) - 1,)) for c in chains])
        d = segments[:, 1] - segments[:, 0]
        left = np.column_stack([-d[:, 1], d[:, 0]]) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
        segments = segments + (r[:, None] * left)[:, None, :]
    points = discretise_links(segments, points_per_link)
    common = None
    for c in configurations:
        region = Polygon(np.vstack([c, c[:1]])).buffer(0)
        if region.area <= 0:
            continue
        if common is None:
            common = region
        elif common.intersection(region).area > 0:
            common = common.intersection(region)
    origin = None if common is None else np.array([common.centroid.x, common.centroid.y])
    return inverse_convex_hull(points, a_exp=a_exp, origin=origin)
