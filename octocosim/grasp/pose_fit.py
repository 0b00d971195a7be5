"""Fitting one attempt's object pose against a reference shape model (internal to :mod:`octocosim.grasp.shape_model`).

Residuals are distances from shapely (piecewise linear in the pose), so the
least squares uses forward differences; see
:func:`octocosim.grasp.shape_model.estimate_motion` for the formulation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["to_object_frame"]


def _affine(pose, inverse: bool):
    """shapely affine matrix of a planar pose (object frame -> world), or its inverse."""
    x, y, th = (float(v) for v in pose)
    c, s = np.cos(th), np.sin(th)
    if not inverse:
        return [c, -s, s, c, x, y]
    return [c, s, -s, c, -(c * x + s * y), s * x - c * y]


def to_object_frame(points, pose) -> np.ndarray:
    """World points to the frame of an object at world pose (x, y, heading).

    Parameters
    ----------
    points : array_like, shape (m, 2)
        World points, m.
    pose : (x, y, heading)
        The object frame's world pose, m and rad.

    Examples
    --------
    >>> to_object_frame([[1.0, 1.0]], (1.0, 0.0, np.pi / 2)).round(12).tolist()
    [[1.0, 0.0]]
    """
    m = _affine(pose, inverse=True)
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack([m[0] * p[:, 0] + m[1] * p[:, 1] + m[4], m[2] * p[:, 0] + m[3] * p[:, 1] + m[5]])


def _signed_distance(poly, boundary, pts):
    """Distance of points to a polygon's boundary, negative inside."""
    import shapely

    d = shapely.distance(boundary, shapely.points(pts))
    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    return np.where(inside, -d, d)


def _depth(poly, boundary, pts):
    """How deep points are inside a polygon (0 outside)."""
    import shapely

    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    out = np.zeros(len(pts))
    if inside.any():
        out[inside] = shapely.distance(boundary, shapely.points(pts[inside]))
    return out


def _compose(centre, v):
    """Pose (x, y, heading) of a rotation by v[2] about `centre` followed by a shift v[:2]."""
    c, s = np.cos(v[2]), np.sin(v[2])
    rc = np.array([c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]])
    return np.array([centre[0] - rc[0] + v[0], centre[1] - rc[1] + v[1], v[2]])


def _decompose(centre, pose):
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rc = np.array([c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]])
    return np.array([pose[0] - centre[0] + rc[0], pose[1] - centre[1] + rc[1], pose[2]])


def _planes(ref, p, n, match_radius, max_angle, k=3):
    """Associate contacts to reference contacts on the same face: (i, j) index pairs."""
    from scipy.spatial import cKDTree

    ok = np.all(np.isfinite(ref.contact_normals), axis=1)
    if not ok.any() or not len(p):
        return np.zeros(0, int), np.zeros(0, int)
    idx = np.flatnonzero(ok)
    tree = cKDTree(ref.contacts[idx])
    dist, near = tree.query(p, k=min(k * 3, len(idx)), distance_upper_bound=match_radius)
    dist, near = dist.reshape(len(p), -1), near.reshape(len(p), -1)
    ii, jj = [], []
    for i in range(len(p)):
        if not np.all(np.isfinite(n[i])):
            continue
        cand = near[i][np.isfinite(dist[i])]
        cand = idx[cand]
        good = cand[ref.contact_normals[cand] @ n[i] >= np.cos(max_angle)][:k]
        ii.extend([i] * len(good))
        jj.extend(good.tolist())
    return np.array(ii, int), np.array(jj, int)


def _fit_attempt(ref, contacts, unc, normals, free, x0, prior, centre, sigma_free, match_radius=0.02,
                 max_angle=0.3, normal_sigma=0.03):
    """Pose of one attempt against a reference model (object frame); returns (pose, cost, cost at x0).

    The costs are scipy's robust ``0.5 sum rho(r^2)`` (soft-L1 at a scale of 2, quadratic
    for residuals under it) over the residuals scaled by their uncertainties, the prior's
    included (zero at `x0`); ``2 (cost at x0 - cost)`` is the likelihood-ratio statistic of the
    move from `x0`.
    """
    import shapely
    from scipy.optimize import least_squares
    from scipy.spatial import cKDTree

    poly = ref.polygon
    pb = poly.boundary
    ref_free = ref.free_space
    rfb = None if ref_free.is_empty else ref_free.boundary
    fb = None if free.is_empty else free.boundary
    for g in (poly, pb, ref_free, rfb, free, fb):
        if g is not None and not g.is_empty:
            shapely.prepare(g)
    samples = ref.boundary
    # The reference's boundary is only known near its contacts: residuals
    # against it are scaled by its per-point uncertainty, so a hull chord
    # across unexplored space (or an uncarved notch) pulls weakly.
    tree = cKDTree(samples) if len(samples) else None
    samp_scale = np.sqrt(sigma_free ** 2 + ref.uncertainty ** 2)
    v0 = _decompose(centre, x0)
    ii = jj = np.zeros(0, int)
    plain = np.ones(len(contacts), bool)

    def residuals(v):
        pose = _compose(centre, v)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        parts = [(v - v0) / prior]
        if len(contacts):
            p = to_object_frame(contacts, pose)
            if len(ii):
                # point to plane: a contact on a face lies on the tangent
                # line of the reference contacts on that face, which runs
                # on past the hull's corner-cutting chords
                d = p[ii] - ref.contacts[jj]
                nn = ref.contact_normals[jj]
                along = np.abs(d[:, 0] * nn[:, 1] - d[:, 1] * nn[:, 0])
                scale = np.sqrt(unc[ii] ** 2 + ref.contact_uncertainty[jj] ** 2 + (normal_sigma * along) ** 2)
                parts.append(np.einsum("ij,ij->i", d, nn) / scale)
            if plain.any():
                # the attempt's contacts on the model's boundary ...
                q = p[plain]
                _, near = tree.query(q)
                parts.append(_signed_distance(poly, pb, q) / np.sqrt(unc[plain] ** 2 + ref.uncertainty[near] ** 2))
            # ... and outside the other attempts' free space
            if rfb is not None:
                parts.append(_depth(ref_free, rfb, p) / sigma_free)
        if fb is not None and len(samples):
            # the model, placed at this attempt's pose, out of its free space
            w = np.column_stack([c * samples[:, 0] - s * samples[:, 1] + pose[0],
                                 s * samples[:, 0] + c * samples[:, 1] + pose[1]])
            parts.append(_depth(free, fb, w) / samp_scale)
        return np.concatenate(parts)

    x = v0
    start = None
    for _ in range(3):
        # Faces are matched at the current pose and kept through each solve
        # (re-matching inside it would make the residuals jump).
        pose = _compose(centre, x)
        th = pose[2]
        n_obj = np.column_stack([np.cos(th) * normals[:, 0] + np.sin(th) * normals[:, 1],
                                 -np.sin(th) * normals[:, 0] + np.cos(th) * normals[:, 1]])
        ii, jj = _planes(ref, to_object_frame(contacts, pose), n_obj, match_radius, max_angle)
        plain = np.ones(len(contacts), bool)
        plain[ii] = False
        if start is None:
            z = (residuals(x) / 2.0) ** 2
            start = float(0.5 * 4.0 * np.sum(2.0 * (np.sqrt(1.0 + z) - 1.0)))
        # Distances are piecewise linear in the pose: forward differences of
        # 1e-6 m / rad stay inside one piece almost always.
        sol = least_squares(residuals, x, method="trf", loss="soft_l1", f_scale=2.0, diff_step=1e-6,
                            x_scale=np.array([1e-3, 1e-3, 1e-2]), xtol=1e-10, ftol=1e-10, max_nfev=200)
        done = np.all(np.abs(sol.x - x) < [1e-6, 1e-6, 1e-5])
        x = sol.x
        if done:
            break
    return _compose(centre, x), float(sol.cost), start
