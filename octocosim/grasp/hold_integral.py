"""Which joint errors a grasp's hold integrates: those a rigid motion of the held object explains.

A wrap is a closed chain: every contact ties a link to the object.  An
integral on each joint's own error then fights the others -- a joint that
gives way to its neighbour's push through the object is driven back by its
own integral, which its neighbour answers in turn.  Measured on wraps off the
paper's placement (the README, issue 18), that can wind up into a slow
oscillation that grows until the wrap lets go, with no disturbance at all.
What the hold must stop is the object moving, and that is a three-dimensional
motion: the integral is applied to the part of the joint error that a rigid
displacement of the object explains, and (at a small fraction of the rate) to
the rest.

The contacts come from the shape the grasp was planned on, at the
configuration the arm settled in (the arm's own data; the true object is never
consulted).  With ``A`` the contacts' normal rows ``n_i^T J_i(q)`` and ``G^T``
the normal components of the object's displacement at each contact
(``[n_i, r_i x n_i]``), ``S = K^-1 A^T (A K^-1 A^T)^+ G^T`` are the joint
motions of least spring energy with which the links follow a rigid
displacement of the object (as the compliant arm does when the object is
pushed), and the projector onto their range is orthogonal in the joints'
stiffness ``K``: ``P = U (U^T K U)^-1 U^T K`` with ``U`` an orthonormal basis of
it.  A joint motion that moves no contact along its normal (a free link, a
link sliding along a face) is left out of ``P``: only the small fraction
integrates it.  ``K P`` is symmetric and positive semi-definite, so the integral stays a
spring-like action (until a joint's reference reaches its torque bound, which
is clipped joint by joint); an oblique projector would not be.
"""

from __future__ import annotations

import numpy as np

__all__ = ["object_motion_projector", "hold_integral_gain"]


def object_motion_projector(arm, q, polygon, stiffness, tol: float | None = None) -> np.ndarray:
    """Stiffness-orthogonal projector onto the joint motions that follow a rigid motion of `polygon`.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm (with its base pose).
    q : array_like, shape (n,)
        The configuration held, rad.
    polygon : shapely Polygon
        The shape the grasp was planned on, where the arm believes it lies (world frame).
    stiffness : array_like, shape (n,)
        The joints' impedance stiffness, N.m/rad: the projector's metric.
    tol : float, optional
        Clearance within which a link counts as touching, m (default: the largest link radius,
        since the links stop on the real object, not on the model).

    Returns
    -------
    ndarray, shape (n, n)
        ``P`` with ``P @ P == P`` and ``K @ P`` symmetric, onto the range of ``S`` (of rank 3 where the
        contacts see the object's translations and turn, less where they cannot: a single face).
        The identity where no link touches, or no touching link sees the object move: there is no
        object motion to single out, and every joint's error is integrated alike (the plain hold).

    Raises
    ------
    ValueError
        If `stiffness` is not a vector of positive values, one per joint.

    Examples
    --------
    A three-link arm lying along a square's lower face: a push along the face is invisible to the
    normals, so only the motions normal to it and the square's turn are singled out.

    >>> from shapely.geometry import box
    >>> from octocosim.physics.arm import arm_parameter, example_arm
    >>> arm = example_arm(3)
    >>> r = float(arm_parameter(arm, "radius").max())
    >>> K = np.diag([3.0, 2.0, 1.0])
    >>> P = object_motion_projector(arm, [0.0, 0.0, 0.0], box(0.05, r, 0.25, r + 0.2), np.diag(K))
    >>> bool(np.allclose(P @ P, P)), bool(np.allclose(K @ P, (K @ P).T)), int(round(np.trace(P)))
    (True, True, 2)
    """
    from .grasp_evaluation import grasp_contacts

    q = np.asarray(q, float)
    k = np.asarray(stiffness, float)
    n = q.size
    if k.shape != (n,) or not np.all(k > 0):
        raise ValueError(f"object_motion_projector: stiffness must be {n} positive values, not {k.tolist()}")
    K = np.diag(k)
    if tol is None:
        tol = float(np.max(_radius(arm)))
    contacts = grasp_contacts(arm, q, polygon, tol=tol)[0]  # the contacts alone: no quality LPs
    if not contacts:
        return np.eye(n)
    centre = np.asarray(polygon.centroid.coords[0], float)
    A, GT = [], []
    for c in contacts:
        J = np.asarray(arm.point_jacobian(q, c.link, c.point), float).reshape(2, n)
        r = np.asarray(c.point, float) - centre
        A.append(c.normal @ J)
        GT.append([c.normal[0], c.normal[1], r[0] * c.normal[1] - r[1] * c.normal[0]])
    # the stiffness-weighted smallest joint motions that follow each object motion along the normals
    # (a joint motion that moves no contact, A e = 0, is then K-orthogonal to all of them), as
    # K^-1/2 (A K^-1/2)^+ G^T: the same S without squaring the condition number of A
    w = 1.0 / np.sqrt(k)
    S = w[:, None] * (np.linalg.pinv(np.array(A) * w, rcond=1e-9) @ np.array(GT))
    # an orthonormal basis of the object motions the contacts can see.  A polygon's facets make even
    # a disc's turn visible (weakly), so a model of a disc keeps three
    u, s, _ = np.linalg.svd(S, full_matrices=False)
    S = u[:, s > 1e-9 * max(s.max(), 1e-300)]
    if S.shape[1] == 0:
        return np.eye(n)
    return S @ np.linalg.solve(S.T @ K @ S, S.T @ K)


def hold_integral_gain(projector: np.ndarray, internal: float) -> np.ndarray:
    """The hold integral's joint gain: the object's motion at the full rate, the rest at `internal` of it.

    Parameters
    ----------
    projector : ndarray, shape (n, n)
        From :func:`object_motion_projector`.
    internal : float
        Fraction of the rate for the joint errors the object's motion does not explain (1: every joint's
        error alike, the plain joint integral).

    Returns
    -------
    ndarray, shape (n, n)
        ``P + internal (I - P)``.

    Examples
    --------
    >>> P = np.array([[1.0, 0.0], [0.0, 0.0]])
    >>> hold_integral_gain(P, 0.1).tolist()
    [[1.0, 0.0], [0.0, 0.1]]
    """
    P = np.asarray(projector, float)
    return P + float(internal) * (np.eye(len(P)) - P)


def _radius(arm) -> np.ndarray:
    from ..physics.arm import arm_parameter

    return arm_parameter(arm, "radius")
