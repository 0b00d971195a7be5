"""Grasp quality of a whole-arm grasp: the torque-limited contact wrench set.

Conventions
-----------
A :class:`Contact` is a point ``p`` on the object's boundary (world frame)
touched by link ``link`` (1-based, as :meth:`octocosim.physics.arm.Arm.point_jacobian`),
with the object's *inward* unit normal ``n`` there and a Coulomb friction
coefficient ``mu``.  ``f_c`` is the force **the link exerts on the object**;
the object pushes back on the link with ``-f_c`` at the same point (the point
is rigidly attached to the link).  Planar friction cone: ``f_c = a1 e1 + a2 e2``
with ``a >= 0`` and edges ``e1,2 = n +- mu t`` (``t`` the counter-clockwise
perpendicular of ``n``), so ``a1 + a2`` is the normal force; frictionless:
one edge ``n``.

Wrenches on the object are ``(fx, fy, tz / L)`` about a reference point
``o`` (usually the centroid): ``tz = (p - o) x f``.  The torque is divided by
a characteristic length ``L`` (default: the largest contact distance from
``o``; :func:`evaluate_grasp` uses the object's circumradius, as Ferrari and
Canny do), so every coordinate is in newtons and a ball in wrench space is
meaningful.

Arm statics (no gravity in the plane, arm at rest): the motors balance the
reaction ``-f_c`` of every contact, ``tau = sum_c J_c(q)^T f_c`` with
``J_c`` the 2 x n Jacobian of the contact point on its link, and each motor
is limited to ``|tau_j| <= tau_max_j``.

The torque-limited contact wrench set is the polytope

    W = { G a : a >= 0, |T a| <= tau_max, a <= cap }

(``G`` the object wrench of each cone edge, ``T`` the joint torque of each
edge).  ``cap`` (default 1e3 N per edge) only matters where a force needs no
motor torque at all (a force along a straight chain through every joint);
it stands in for the links' strength and keeps every LP bounded.

Quality measures
----------------
* :meth:`GraspWrenchSet.max_disturbance`: the largest ``s`` such that the
  disturbance ``s d`` (a physical wrench ``(fx, fy, tz)``) is resisted:
  ``max s`` s.t. ``G a = -s d_scaled`` and the cone and torque limits, one
  :func:`scipy.optimize.linprog` call.
* :meth:`GraspWrenchSet.epsilon`: the Ferrari-Canny measure with the
  torque-limited set in place of the unit-force set: the radius of the
  largest ball about the origin inside ``W``, i.e. ``min_|u|=1 h_W(u)``
  (``h_W`` the support function, one LP per direction).  ``W`` is a
  projection of a polytope in edge space, so its facets are not known in
  advance; they are found lazily.  The convex hull of support points found
  so far (and the origin) is inside ``W``, so its nearest facet distance is
  a lower bound; the LP support value in that facet's normal is an upper
  bound.  When they agree the facet is a facet of ``W`` and the answer is
  exact; otherwise the new support point joins the hull.  Zero when the
  origin is not interior (no force closure).
* :meth:`GraspWrenchSet.max_squeeze`: the largest preload the arm can hold
  on every contact with zero net wrench on the object (internal forces).

References: C. Ferrari and J. Canny, "Planning optimal grasps", ICRA 1992
(epsilon quality); J. K. Salisbury, "Whole arm manipulation", 1987.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from .friction_cones import Contact, contact_edges

__all__ = ["Contact", "Disturbance", "EpsilonResult", "GraspWrenchSet", "contact_edges"]

#: Default bound on each cone-edge force (N); see the module docstring.
FORCE_CAP = 1e3


@dataclass(frozen=True)
class Disturbance:
    """Result of :meth:`GraspWrenchSet.max_disturbance`.

    ``scale`` is the largest multiple of the disturbance resisted (``inf``
    if unbounded, which the edge cap prevents); ``forces`` the (m, 2) world
    contact forces on the object that resist it, ``torques`` their joint
    torques (or other limited quantities).

    Parameters
    ----------
    scale : float
        Largest multiple of the disturbance resisted.
    forces : ndarray, shape (m, 2)
        Contact forces on the object, world frame, N.
    torques : ndarray, shape (r,)
        The limited quantities (joint torques, N.m) of those forces.
    status : str
        ``'optimal'``, ``'unbounded'`` or ``'no contacts'``.
    """

    scale: float
    forces: np.ndarray
    torques: np.ndarray
    status: str


@dataclass(frozen=True)
class EpsilonResult:
    """Result of :meth:`GraspWrenchSet.epsilon`.

    ``epsilon`` (N, torque scaled by the length) is the ball radius;
    ``direction`` the unit scaled wrench normal of the nearest facet (the
    direction the grasp can push least: a disturbance along ``-direction``
    is the hardest); ``n_lp`` the LPs solved; ``converged`` false if the
    iteration limit stopped the refinement (then ``epsilon`` is a lower
    bound).

    Parameters
    ----------
    epsilon : float
        The ball radius, N.
    direction : ndarray, shape (3,)
        Unit normal of the nearest facet, in scaled wrench space.
    n_lp : int
        LPs solved.
    converged : bool
        False if `max_lp` stopped the refinement.
    """

    epsilon: float
    direction: np.ndarray
    n_lp: int
    converged: bool


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class GraspWrenchSet:
    """The contact wrench set ``{G a : a >= 0, |T a| <= limits, a <= cap}``.

    Parameters
    ----------
    contacts : sequence of Contact
    limit_matrix : (r, 2m) array
        Maps the stacked contact forces ``(f1x, f1y, f2x, ...)`` to the
        limited quantities (joint torques for an arm: rows of ``[J_1^T ... J_m^T]``).
    limits : (r,) array
        ``|limit_matrix @ f| <= limits``.
    reference : (x, y)
        Point about which torques are taken, m.
    length : float, optional
        Torque scale ``L`` (m); default the largest contact distance from `reference`.
    cap : float
        Bound on each cone-edge force (N).

    Examples
    --------
    Four frictionless contacts round a unit circle, each pushing at most 1 N:

    >>> cs = [Contact(1, (np.cos(a), np.sin(a)), (-np.cos(a), -np.sin(a))) for a in np.arange(4) * np.pi / 2]
    >>> W = GraspWrenchSet.force_limited(cs, 1.0)
    >>> round(W.max_disturbance((1.0, 0.0, 0.0)).scale, 6)   # one contact pushes back
    1.0
    >>> W.epsilon().epsilon    # normal forces through the centre: no torque, no force closure
    0.0
    """

    def __init__(self, contacts: Sequence[Contact], limit_matrix, limits, reference=(0.0, 0.0),
                 length: float | None = None, cap: float = FORCE_CAP):
        self.contacts = list(contacts)
        m = len(self.contacts)
        self.reference = np.asarray(reference, float).reshape(2)
        self.limits = np.asarray(limits, float).reshape(-1)
        self.limit_matrix = np.asarray(limit_matrix, float).reshape(len(self.limits), 2 * m)
        if self.limits.shape[0] != self.limit_matrix.shape[0]:
            raise ValueError("limits and limit_matrix rows differ")
        if np.any(self.limits < 0):
            raise ValueError("limits must be >= 0")
        arms = [c.point - self.reference for c in self.contacts]
        if length is None:
            length = max((float(np.hypot(*a)) for a in arms), default=1.0) or 1.0
        if length <= 0:
            raise ValueError(f"length must be positive, got {length}")
        self.length = float(length)
        self.cap = float(cap)
        self.edges, self.owner = contact_edges(self.contacts)
        ne = self.edges.shape[1]
        # Forces of the edges stacked per contact (2m x ne): a -> (f1x, f1y, f2x, ...).
        self.edge_forces = np.zeros((2 * m, ne))
        for e in range(ne):
            self.edge_forces[2 * self.owner[e]:2 * self.owner[e] + 2, e] = self.edges[:, e]
        torque = np.array([_cross(arms[self.owner[e]], self.edges[:, e]) for e in range(ne)]).reshape(ne)
        self.G = np.vstack([self.edges, torque / self.length]) if ne else np.zeros((3, 0))
        self.T = self.limit_matrix @ self.edge_forces
        self._support_cache: dict = {}

    # ---- constructors ----
    @classmethod
    def force_limited(cls, contacts: Sequence[Contact], f_max, reference=(0.0, 0.0), length=None,
                      cap: float = FORCE_CAP) -> GraspWrenchSet:
        """Each contact's normal force at most ``f_max`` (scalar or per contact): the hand-made case.

        Parameters
        ----------
        contacts : sequence of Contact
            The contacts.
        f_max : float or array_like, shape (m,)
            Largest normal force of every contact, or of each, N.
        reference, length, cap
            As for :class:`GraspWrenchSet`.

        Examples
        --------
        >>> W = GraspWrenchSet.force_limited([Contact(1, (1, 0), (-1, 0))], 2.0)
        >>> round(W.max_disturbance((1.0, 0.0, 0.0)).scale, 6), W.max_disturbance((-1.0, 0.0, 0.0)).scale
        (2.0, 0.0)
        """
        m = len(contacts)
        f = np.broadcast_to(np.asarray(f_max, float), (m,))
        rows = np.zeros((m, 2 * m))
        for i, c in enumerate(contacts):
            rows[i, 2 * i:2 * i + 2] = c.normal  # the normal force n . f
        return cls(contacts, rows, f, reference, length, cap)

    @classmethod
    def from_arm(cls, arm, q, contacts: Sequence[Contact], reference=(0.0, 0.0), length=None,
                 torque_limit=None, cap: float = FORCE_CAP) -> GraspWrenchSet:
        """Joint torques ``tau = sum_c J_c(q)^T f_c`` limited by the arm's ``torque_limit``.

        Parameters
        ----------
        arm : octocosim.physics.arm.Arm
            The arm; its point Jacobians give the joint torques.
        q : array_like, shape (n,)
            Joint angles, rad.
        contacts : sequence of Contact
            The contacts, each on its link.
        reference, length
            As for :class:`GraspWrenchSet`.
        torque_limit : float or array_like, shape (n,), optional
            Motor limits, N.m; default the arm's.
        cap : float
            As for :class:`GraspWrenchSet`.

        Examples
        --------
        >>> from octocosim.physics.arm import example_arm
        >>> arm = example_arm(2)          # two 0.1 m links along x, 2 N.m motors
        >>> W = GraspWrenchSet.from_arm(arm, [0.0, 0.0], [Contact(2, (0.2, 0.0), (0.0, 1.0))], reference=(0.2, 0.0))
        >>> round(W.max_disturbance((0.0, -1.0, 0.0)).scale, 6)   # base motor: 2 N.m / 0.2 m
        10.0
        """
        from ..physics.arm import arm_parameter

        q = np.asarray(q, float)
        lim = arm_parameter(arm, "torque_limit") if torque_limit is None else np.broadcast_to(
            np.asarray(torque_limit, float), (arm.n,))
        cols = [np.asarray(arm.point_jacobian(q, c.link, c.point), float).T for c in contacts]
        rows = np.hstack(cols) if cols else np.zeros((arm.n, 0))
        return cls(contacts, rows, lim, reference, length, cap)

    # ---- helpers ----
    def scaled(self, wrench) -> np.ndarray:
        """Physical wrench ``(fx, fy, tz)`` -> scaled ``(fx, fy, tz / L)``.

        Parameters
        ----------
        wrench : array_like, shape (3,)
            ``(fx, fy, tz)``, N and N.m.
        """
        w = np.asarray(wrench, float).reshape(3).copy()
        w[2] /= self.length
        return w

    def wrench(self, forces) -> np.ndarray:
        """Physical object wrench ``(fx, fy, tz)`` of (m, 2) contact forces on the object.

        Parameters
        ----------
        forces : array_like, shape (m, 2)
            One force per contact, world frame, N; the torque is about :attr:`reference`.

        Examples
        --------
        >>> W = GraspWrenchSet.force_limited([Contact(1, (1, 0), (-1, 0))], 2.0)
        >>> W.wrench([[-1.0, 0.5]]).tolist()   # tz = (1, 0) x (-1, 0.5) about the origin
        [-1.0, 0.5, 0.5]
        """
        f = np.asarray(forces, float).reshape(-1, 2)
        tz = sum(_cross(c.point - self.reference, fc) for c, fc in zip(self.contacts, f))
        return np.array([*f.sum(axis=0), tz])

    def _lp(self, c, A_eq=None, b_eq=None, extra_ub=None):
        """Solve ``min c.x`` over ``x = (a, extra...)`` with the torque limits on ``a``."""
        ne = self.G.shape[1]
        nx = len(c)
        T = np.hstack([self.T, np.zeros((self.T.shape[0], nx - ne))])
        A_ub, b_ub = np.vstack([T, -T]), np.concatenate([self.limits, self.limits])
        if extra_ub is not None:
            A_ub, b_ub = np.vstack([A_ub, extra_ub[0]]), np.concatenate([b_ub, extra_ub[1]])
        bounds = [(0.0, self.cap)] * ne + [(None, None)] * (nx - ne)
        return linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")

    def _forces(self, a) -> np.ndarray:
        return (self.edge_forces @ a).reshape(-1, 2)

    # ---- measures ----
    def max_disturbance(self, direction) -> Disturbance:
        """Largest ``s`` such that the physical disturbance wrench ``s * direction`` is resisted.

        Parameters
        ----------
        direction : array_like, shape (3,)
            The disturbance ``(fx, fy, tz)`` on the object, N and N.m.

        Examples
        --------
        Two opposed contacts squeezing with 1 N each hold ``2 mu`` sideways by friction:

        >>> cs = [Contact(1, (1, 0), (-1, 0), mu=0.5), Contact(1, (-1, 0), (1, 0), mu=0.5)]
        >>> round(GraspWrenchSet.force_limited(cs, 1.0).max_disturbance((0.0, 1.0, 0.0)).scale, 6)
        1.0
        """
        d = self.scaled(direction)
        ne = self.G.shape[1]
        if ne == 0:
            return Disturbance(0.0, np.zeros((0, 2)), np.zeros(len(self.limits)), "no contacts")
        c = np.zeros(ne + 1)
        c[-1] = -1.0
        A_eq = np.hstack([self.G, d[:, None]])   # G a + s d = 0
        bounds_s = np.zeros((1, ne + 1))
        bounds_s[0, -1] = -1.0                   # s >= 0 (a = 0, s = 0 is always feasible)
        res = self._lp(c, A_eq, np.zeros(3), (bounds_s, np.zeros(1)))
        if res.status == 3:
            return Disturbance(float("inf"), np.zeros((len(self.contacts), 2)), np.zeros(len(self.limits)),
                               "unbounded")
        if res.status != 0:
            raise RuntimeError(f"max_disturbance LP failed: {res.message}")
        a = res.x[:ne]
        return Disturbance(max(float(res.x[-1]), 0.0) + 0.0, self._forces(a), self.T @ a, "optimal")

    def support(self, u) -> tuple[float, np.ndarray]:
        """Support function ``h_W(u) = max_{w in W} u . w`` (scaled wrench space) and its maximiser.

        Parameters
        ----------
        u : array_like, shape (3,)
            Direction in scaled wrench space.
        """
        u = np.asarray(u, float).reshape(3)
        if self.G.shape[1] == 0:
            return 0.0, np.zeros(3)
        res = self._lp(-(u @ self.G))
        if res.status != 0:
            raise RuntimeError(f"support LP failed: {res.message}")
        w = self.G @ res.x
        return float(u @ w), w

    def epsilon(self, tol: float = 1e-7, max_lp: int = 400) -> EpsilonResult:
        """Radius of the largest origin-centred ball in ``W`` (scaled wrench space, N).

        `tol` is relative to the largest support value.  See the module
        docstring for the lazy facet refinement.

        Parameters
        ----------
        tol : float
            Relative gap between the lower and the upper bound at which a facet counts as found.
        max_lp : int
            Largest number of LPs; reaching it returns the lower bound, not converged.

        Examples
        --------
        Three contacts with friction round a disc hold it in every direction:

        >>> cs = [Contact(1, (np.cos(a), np.sin(a)), (-np.cos(a), -np.sin(a)), mu=0.5)
        ...       for a in 2 * np.pi * np.arange(3) / 3]
        >>> eps = GraspWrenchSet.force_limited(cs, 1.0).epsilon()
        >>> eps.converged, 0.0 < eps.epsilon < 1.0
        (True, True)
        """
        dirs = [np.array(v, float) for v in np.vstack([np.eye(3), -np.eye(3)])]
        dirs += [np.array(s) / np.sqrt(3) for s in np.array(np.meshgrid(*[[-1, 1]] * 3)).T.reshape(-1, 3)]
        pts, n_lp = [np.zeros(3)], 0
        for u in dirs:
            pts.append(self.support(u)[1])
            n_lp += 1
        scale = max(float(np.max(np.abs(pts))), 1e-300)
        atol = tol * scale
        checked: list[np.ndarray] = []
        while True:
            try:
                hull = ConvexHull(np.array(pts))
            except QhullError:
                # The support points are flat (or one point): W has no interior at all.
                return EpsilonResult(0.0, np.zeros(3), n_lp, True)
            nrm, off = hull.equations[:, :3], hull.equations[:, 3]
            dist = -off / np.linalg.norm(nrm, axis=1)
            order = np.argsort(dist)
            k = order[0]
            nu = nrm[k] / np.linalg.norm(nrm[k])
            # the same facet again (allclose's default rtol of 1e-5 took a neighbouring facet, 1e-6
            # away, for it, and stopped 1.6e-6 short of the answer)
            if any(np.allclose(nu, v, rtol=0.0, atol=1e-12) for v in checked) or n_lp >= max_lp:
                return EpsilonResult(float(dist[k]), nu, n_lp, n_lp < max_lp)
            h, w = self.support(nu)
            n_lp += 1
            if h <= dist[k] + atol:
                # A true facet of W (zero when the origin is on W's boundary: no force closure).
                return EpsilonResult(max(float(dist[k]), 0.0) if dist[k] > atol else 0.0, nu, n_lp, True)
            checked.append(nu)
            pts.append(w)

    def max_squeeze(self, friction: float = 1.0) -> Disturbance:
        """Largest preload ``t`` on every contact's normal force with zero net object wrench.

        The arm can then squeeze the object with ``t`` per contact (within the
        torque limits) without pushing it anywhere.

        Parameters
        ----------
        friction : float
            Fraction of each contact's friction the internal forces may use, in ``(0, 1]``: at the
            cone's edge a squeeze holds the object only on the verge of sliding.  Where none fits
            in the narrower cones, ``0`` and no forces.

        Examples
        --------
        >>> cs = [Contact(1, (1, 0), (-1, 0)), Contact(1, (-1, 0), (1, 0))]
        >>> round(GraspWrenchSet.force_limited(cs, [1.0, 3.0]).max_squeeze().scale, 6)
        1.0
        >>> cs = [Contact(1, (-1, 0), (1, 0), mu=0.3), Contact(1, (1, 0), (-1, 0.2), mu=0.3)]  # needs mu 0.2
        >>> W = GraspWrenchSet.force_limited(cs, 1.0)
        >>> W.max_squeeze().scale > 0.9, W.max_squeeze(friction=0.5).scale
        (True, 0.0)
        """
        if not 0.0 < friction <= 1.0:
            raise ValueError(f"friction must be in (0, 1], got {friction}")
        if friction < 1.0:
            narrow = [replace(c, mu=c.mu * friction) for c in self.contacts]
            sq = GraspWrenchSet(narrow, self.limit_matrix, self.limits, self.reference, self.length,
                                self.cap).max_squeeze()
            # at t = 0 the LP may still return an internal force on some of the contacts
            return sq if sq.scale > 1e-9 else Disturbance(0.0, 0 * sq.forces, 0 * sq.torques, sq.status)
        m, ne = len(self.contacts), self.G.shape[1]
        if m == 0:
            return Disturbance(0.0, np.zeros((0, 2)), np.zeros(len(self.limits)), "no contacts")
        c = np.zeros(ne + 1)
        c[-1] = -1.0
        A_eq = np.hstack([self.G, np.zeros((3, 1))])
        # t - sum of the contact's edge coefficients (its normal force) <= 0
        A = np.zeros((m, ne + 1))
        A[self.owner, np.arange(ne)] = -1.0
        A[:, -1] = 1.0
        res = self._lp(c, A_eq, np.zeros(3), (A, np.zeros(m)))
        if res.status != 0:
            raise RuntimeError(f"max_squeeze LP failed: {res.message}")
        a = res.x[:ne]
        return Disturbance(max(float(res.x[-1]), 0.0) + 0.0, self._forces(a), self.T @ a, "optimal")
