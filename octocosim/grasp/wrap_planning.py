"""Whole-arm grasp planning on a polygon model (CasADi + IPOPT).

Given the arm (its base pose fixed) and a polygon model of the object in
the world frame, :func:`plan_grasp` finds joint angles that wrap the model
with contacts on many links and a strong torque-limited grasp.

1. **Initial wrap**: :func:`octocosim.grasp.wrap_geometry.wrap_guess`, a
   geometric Octograsp (each joint from the base turns towards the object
   until the straight chain beyond it touches).  Its links within 1 mm of
   the model form the contact set ``C`` (one contact per link).
2. **Phase 1, geometry** (same constraints as below, no forces): minimise
   ``sum(e_k) + 0.1 |theta - theta_0|^2``, closing the guess's contacts
   exactly.  Contact forces for phase 2 start from the LP of
   :meth:`~octocosim.grasp.wrench_quality.GraspWrenchSet.max_disturbance` for
   each disturbance at that configuration.
3. **Phase 2, holding**, over absolute link angles ``theta``, chain points
   ``P_k`` (lifted, so the KKT system stays sparse), separating lines,
   contact points, contact forces and ``t``:

   * *Kinematics*: ``P_k = P_k-1 + l_k (cos theta_k, sin theta_k)``, joint
     limits on ``q_k = theta_k - theta_k-1``.
   * *No penetration*, exact for a convex piece ``K`` by the separating
     axis theorem: a capsule (segment ``[P_k, P_k+1]``, radius ``r``) misses
     ``K``'s interior iff some line ``nu . x = b`` has ``K`` on one side and
     the segment at least ``r`` beyond it: ``nu . v_i <= b`` for every vertex
     and ``nu . P_k, nu . P_k+1 >= b + r``, with ``nu = (cos phi, sin phi)``;
     ``phi, b`` are variables per link and piece (non-convex models are
     cut into convex pieces), for every link.  Non-adjacent link pairs
     closer than 3 cm in the initial wrap get such a line between their
     capsules (``2 r`` apart).
   * *Contact* on each link of ``C``: a point ``x_k = P_k + s_k (P_k+1 - P_k)``
     and the object point ``y_k = x_k - r nu_k`` must lie in ``K`` up to a
     slack ``e_k >= 0`` (``A y_k <= c + e_k``).  With the separation this
     puts ``y_k`` on the separating line: ``e_k = 0`` is exact contact with
     inward normal ``n_k = -nu_k`` at ``y_k``.  The exact penalty
     ``rho sum(e_k)`` keeps the problem feasible if a contact must go.
   * *Holding*: for each disturbance ``w_d`` of a set ``D`` (default the 14
     unit directions of the axes and cube diagonals in ``(fx, fy, tz / L)``,
     1 N) contact forces ``f_kd`` in the friction cone
     (``n_k . f >= 0``, ``|t_k . f| <= mu n_k . f``) balance it,
     ``sum_k f_kd = -F_d`` and ``sum_k (y_k - o) x f_kd = -tz_d``, with joint
     torques ``tau_jd = sum_{k >= j} (y_k - P_j) x f_kd`` (``J^T f``, as in
     :mod:`octocosim.grasp.wrench_quality`; the suffix sums of force and moment
     are lifted variables too) within ``|tau_jd| <= t tau_max_j``.
   * Minimise ``t + effort * mean((tau_jd / tau_max_j)^2) + rho sum(e_k)``
     ``+ 1e-3 |theta - theta_1|^2``.  ``t`` is the smallest fraction of the
     motors' torque that resists every disturbance of ``D`` (a
     minimum-torque encirclement); forces scale, so the grasp resists
     ``1/t`` newtons along each direction of ``D``.  The base motor carries
     the moment of every disturbance about the base whatever the grasp, so
     ``t`` alone is flat once the wrap is force-closed; the mean squared
     torque picks the wrap that loads the other motors least, and the last
     term only keeps links without contact near the wrap.
4. **Evaluation** (:func:`evaluate_grasp`): contacts detected by geometry
   (segment ends and the vertices' feet on each link within ``tol``,
   merged per link within ``merge``) and the Ferrari-Canny-style epsilon of
   :class:`~octocosim.grasp.wrench_quality.GraspWrenchSet` on them, about the
   centroid with the circumradius as torque length.  The same function
   re-evaluates the planned ``q`` on the true object.

Lengths in the slacks are in millimetres: in metres they sit far below
IPOPT's barrier parameter, which then pushes the contacts open.  The
model is simplified by ``simplify`` (0.1 mm) and the links planned that
much fatter.  Joint torques hold the arm at rest without gravity (a
planar arm on a table); self-contact is avoided, not used for holding.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..physics.arm import arm_parameter
from .grasp_evaluation import GraspEvaluation, evaluate_grasp
from .wrap_geometry import (
    chain_points,
    close_pairs,
    convex_pieces,
    wrap_guess,
)
from .wrench_quality import Contact, GraspWrenchSet

__all__ = ["GraspEvaluation", "GraspPlan", "default_disturbances", "evaluate_grasp", "plan_grasp",
           "wrap_configuration"]


@dataclass(frozen=True)
class GraspPlan:
    """Result of :func:`plan_grasp`.

    ``q`` joint angles; ``model`` the :class:`GraspEvaluation` on the model
    (``model.epsilon`` is the reported quality); ``torque_ratio`` the NLP's
    ``t`` (motor torque fraction to resist 1 N along every disturbance);
    ``status`` IPOPT's return status and ``success`` whether it converged;
    ``q_initial`` the geometric wrap it started from; ``planned_links``
    the links given contact constraints; ``solve_time`` (s) both NLPs and the LPs between.

    Parameters
    ----------
    q : ndarray, shape (n,)
        Planned joint angles, rad.
    model : GraspEvaluation
        The plan evaluated on the model.
    torque_ratio : float
        The NLP's ``t``; inf without contacts.
    status : str
        IPOPT's return status.
    success : bool
        Whether IPOPT converged.
    iterations : int
        IPOPT iterations of both NLPs.
    solve_time : float
        Time of both NLPs and the LPs between, s.
    q_initial : ndarray, shape (n,)
        The configuration it started from.
    planned_links : list of int
        Links (1-based) given contact constraints.
    """

    q: np.ndarray
    model: GraspEvaluation
    torque_ratio: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    q_initial: np.ndarray
    planned_links: list

    @property
    def quality(self) -> float:
        """The model's epsilon (N)."""
        return self.model.epsilon


def default_disturbances() -> np.ndarray:
    """The 14 unit scaled wrenches ``(fx, fy, tz / L)``: 6 axis and 8 diagonal directions.

    Examples
    --------
    >>> d = default_disturbances()
    >>> d.shape, bool(np.allclose(np.linalg.norm(d, axis=1), 1.0))
    ((14, 3), True)
    """
    diag = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).T.reshape(-1, 3) / np.sqrt(3)
    return np.vstack([np.eye(3), -np.eye(3), diag])


class _Problem:
    """Variables and constraints of the NLP, collected as CasADi SX with their bounds and start."""

    def __init__(self):
        self.xs, self.x0, self.lbx, self.ubx, self.g, self.lbg, self.ubg = [], [], [], [], [], [], []
        self.index: dict[str, int] = {}

    def var(self, name, size, init, lo=-np.inf, hi=np.inf):
        v = ca.SX.sym(name, size)
        self.index[name] = sum(x.numel() for x in self.xs)
        self.xs.append(v)
        for lst, val in ((self.x0, init), (self.lbx, lo), (self.ubx, hi)):
            lst.extend(np.broadcast_to(np.asarray(val, float).ravel(), (size,)))
        return v

    def con(self, expr, lo=-np.inf, hi=np.inf):
        expr = ca.vec(expr)
        self.g.append(expr)
        for lst, val in ((self.lbg, lo), (self.ubg, hi)):
            lst.extend(np.broadcast_to(np.asarray(val, float).ravel(), (expr.numel(),)))

    def solve(self, objective, max_iter, verbose):
        opts = {"ipopt.max_iter": max_iter, "ipopt.print_level": 5 if verbose else 0, "print_time": verbose,
                "ipopt.sb": "yes", "ipopt.tol": 1e-8,
                "ipopt.mu_strategy": "adaptive"}
        solver = ca.nlpsol("grasp", "ipopt", {"x": ca.vertcat(*self.xs), "f": objective,
                                              "g": ca.vertcat(*self.g)}, opts)
        sol = solver(x0=np.array(self.x0), lbx=np.array(self.lbx), ubx=np.array(self.ubx),
                     lbg=np.array(self.lbg), ubg=np.array(self.ubg))
        return np.array(sol["x"]).ravel(), solver.stats()


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _geometry(pb, arm, pieces, shp, q0, C, pairs, rp):
    """Kinematics, separation and contact constraints; returns chain points, contact points and normals."""
    from shapely.geometry import LineString
    from shapely.ops import nearest_points

    n = arm.n
    lengths = arm_parameter(arm, "length")
    qmin, qmax = arm_parameter(arm, "q_min"), arm_parameter(arm, "q_max")
    base, heading = np.asarray(arm.base_pose[:2]), arm.base_pose[2]
    pts0 = chain_points(arm, q0)
    # Lifted kinematics keep the KKT system sparse: absolute link angles and chain points.
    th = pb.var("theta", n, heading + np.cumsum(q0))
    pb.con(th - ca.vertcat(heading, th[:-1]), qmin, qmax)
    P = [ca.DM(base)]
    for k in range(n):
        Pk = pb.var(f"P_{k + 1}", 2, pts0[k + 1])
        pb.con(Pk - P[k] - lengths[k] * ca.vertcat(ca.cos(th[k]), ca.sin(th[k])), 0.0, 0.0)
        P.append(Pk)

    def line(name, a, b, poly, offset=0.0):
        """Separating-line variables (unit normal, offset), started from the nearest points."""
        y, x = (np.asarray(pt.coords[0]) for pt in nearest_points(poly, LineString([a, b])))
        nu0 = x - y if np.hypot(*(x - y)) > 1e-12 else 0.5 * (a + b) - np.asarray(poly.centroid.coords[0])
        phi0 = np.arctan2(nu0[1], nu0[0])
        b0 = float(np.max(np.asarray(poly.exterior.coords) @ [np.cos(phi0), np.sin(phi0)])) + offset
        phi = pb.var(f"phi_{name}", 1, phi0)
        return ca.vertcat(ca.cos(phi), ca.sin(phi)), pb.var(f"b_{name}", 1, b0), nu0 / np.hypot(*nu0)

    nus, nu0s = {}, {}
    for k in range(n):
        for ip, (pv, _, _) in enumerate(pieces):
            nu, b, nus0 = line(f"{k}_{ip}", pts0[k], pts0[k + 1], shp[ip])
            pb.con(ca.DM(pv) @ nu - b, hi=0.0)                                   # piece behind the line
            pb.con(ca.vertcat(nu.T @ P[k], nu.T @ P[k + 1]) - b - rp, lo=0.0)    # capsule beyond it
            nus[k, ip], nu0s[k, ip] = nu, nus0
    for i, j in pairs:
        nu, b, _ = line(f"self_{i}_{j}", pts0[j], pts0[j + 1], LineString(pts0[i:i + 2]).buffer(1e-9), rp)
        pb.con(ca.vertcat(nu.T @ P[i], nu.T @ P[i + 1]) - b + rp, hi=0.0)
        pb.con(ca.vertcat(nu.T @ P[j], nu.T @ P[j + 1]) - b - rp, lo=0.0)

    ys, ns, slacks, start = {}, {}, [], {}
    for k, ip in C.items():
        _, A, cc = pieces[ip]
        seg = LineString(pts0[k:k + 2])
        xk, yk = (np.asarray(pt.coords[0]) for pt in nearest_points(seg, shp[ip]))
        s = pb.var(f"s_{k}", 1, seg.project(LineString([xk, xk]).centroid, normalized=True), 0.0, 1.0)
        # The slack is in millimetres: in metres it sits far below IPOPT's barrier scale.
        e = pb.var(f"e_{k}", 1, 1e3 * max(float(np.max(A @ yk - cc)), 0.0), 0.0)
        y = pb.var(f"y_{k}", 2, yk)
        pb.con(y - (P[k] + s * (P[k + 1] - P[k]) - rp * nus[k, ip]), 0.0, 0.0)
        pb.con(ca.DM(A) @ y - ca.DM(cc) - 1e-3 * e, hi=0.0)                 # object point in the piece
        ys[k], ns[k] = y, -nus[k, ip]
        start[k] = (yk, -nu0s[k, ip])
        slacks.append(e)
    return P, ys, ns, ca.vertcat(*slacks) if slacks else ca.SX.zeros(0), start


def _holding(pb, arm, P, ys, ns, C, D, o, L, mu, init):
    """Contact forces resisting each disturbance within ``t`` times the torque limits; returns (t, effort)."""
    n = arm.n
    tmax = arm_parameter(arm, "torque_limit")
    t = pb.var("t", 1, init.get("t", 1.0), 0.0)
    eff = 0
    for i_d, d in enumerate(D):
        S, M = ca.DM.zeros(2), 0   # suffix sums of force and of moment about the world origin
        S0, M0 = np.zeros(2), 0.0
        taus = [None] * n
        for j in reversed(range(n)):
            if j in C:
                f0 = init.get(("f", i_d, j), np.zeros(2))
                f = pb.var(f"f_{i_d}_{j}", 2, f0)
                nk = ns[j]
                fn, ft = nk.T @ f, _cross(nk, f)   # normal and tangential (t = perp(n)) components
                pb.con(fn, lo=0.0)
                pb.con(ca.vertcat(mu * fn - ft, mu * fn + ft), lo=0.0)
                S0, M0 = S0 + f0, M0 + _cross(init.get(("y", j), np.zeros(2)), f0)
                S_new, M_new = pb.var(f"S_{i_d}_{j}", 2, S0), pb.var(f"M_{i_d}_{j}", 1, M0)
                pb.con(S_new - S - f, 0.0, 0.0)
                pb.con(M_new - M - _cross(ys[j], f), 0.0, 0.0)
                S, M = S_new, M_new
            taus[j] = M - _cross(P[j], S)   # J^T f at joint j: moment about P_j of the forces on links j..
        pb.con(S + ca.DM(d[:2]), 0.0, 0.0)                  # force balance
        pb.con(M - _cross(ca.DM(o), S) + d[2] * L, 0.0, 0.0)   # moment balance about o
        tau = ca.vertcat(*taus) / ca.DM(tmax)
        pb.con(tau - t, hi=0.0)
        pb.con(tau + t, lo=0.0)
        eff += ca.sumsqr(tau)
    return t, eff / (n * len(D))


def plan_grasp(arm, polygon, mu: float = 0.3, disturbances=None, q0=None, rho: float = 1e3,
               effort: float = 0.1, simplify: float = 1e-4, contact_within: float = 1e-3,
               self_within: float = 0.03, max_iter: int = 1500, verbose: bool = False) -> GraspPlan:
    """Plan a whole-arm wrap of `polygon` (world frame) with `arm` (base pose as loaded).

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm at its base pose; its largest link radius and its torque limits count.
    polygon : shapely Polygon
        The object model, world frame.
    mu : float
        Friction coefficient of every contact.
    disturbances : array_like, shape (D, 3), optional
        Scaled unit wrenches ``(fx, fy, tz / L)``; default
        :func:`default_disturbances`.  ``L`` is the polygon's circumradius
        about its centroid.
    q0 : array_like, shape (n,), optional
        Starting configuration; default :func:`wrap_guess`.
    rho : float
        Penalty (per metre) on the contact slacks.
    effort : float
        Weight of the mean squared torque ratio ``(tau_jd / tau_max_j)**2``
        added to ``t``: the largest torque is set by the joint nearest the
        base (it carries every net force), so without it the optimum is flat.
    simplify : float
        The polygon is simplified by this much (m) for the NLP and the
        links planned that much fatter, so the plan clears the original.
    contact_within : float
        Links whose clearance at `q0` is below this (m) get contact constraints.
    self_within : float
        Link pairs closer than this (m) at `q0` get separation constraints.
    max_iter : int
        IPOPT's iteration limit, for each of the two NLPs (a converging solve stops sooner; at 500
        the plan on a disc left 0.4 m out by a placement run stopped unconverged).
    verbose : bool
        Let IPOPT print its iterations and CasADi its timings.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from shapely.geometry import box
    >>> plan = plan_grasp(example_arm(8), box(0.4, 0.025, 0.5, 0.125))   # 0.8 m arm, 0.1 m square
    >>> plan.success, plan.model.penetration < 5e-4, plan.model.contact_links
    (True, True, [5, 6, 8])
    >>> round(plan.quality, 2)    # N: the base motor (2 N.m) holding the square 0.45 m out
    4.33
    """
    n = arm.n
    tic = time.perf_counter()
    w = _tighten(arm, polygon, q0, simplify, contact_within, self_within, max_iter, verbose)
    pieces, shp, C, pairs, rp, r, q0, q1, st1 = w
    o = np.asarray(polygon.centroid.coords[0])
    L = float(np.max(np.linalg.norm(np.asarray(polygon.exterior.coords) - o, axis=1)))
    D = default_disturbances() if disturbances is None else np.asarray(disturbances, float).reshape(-1, 3)
    heading = arm.base_pose[2]

    # Forces to start from: the LP of each disturbance at the tightened configuration.
    pb = _Problem()
    P, ys, ns, slack, start = _geometry(pb, arm, pieces, shp, q1, C, pairs, rp)
    init = _initial_forces(arm, q1, start, D, o, L, mu)
    t, eff = _holding(pb, arm, P, ys, ns, C, D, o, L, mu, init)
    # The small pull towards the tightened wrap only keeps the links without contact tidy.
    tidy = 1e-3 * ca.sumsqr(pb.xs[0] - pb.x0[:n])
    x2, st2 = pb.solve(t + effort * eff + 1e-3 * rho * ca.sum1(slack) + tidy, max_iter, verbose)
    elapsed = time.perf_counter() - tic
    qopt = np.diff(np.concatenate([[heading], x2[:n]]))
    t_opt = float(x2[pb.index["t"]]) if C else float("inf")
    ev = evaluate_grasp(arm, qopt, polygon, mu=mu, reference=o, length=L, radius=r)
    return GraspPlan(qopt, ev, t_opt, str(st2["return_status"]), bool(st2["success"]),
                     int(st1.get("iter_count", 0)) + int(st2.get("iter_count", 0)), elapsed, q0,
                     [k + 1 for k in C])


def wrap_configuration(arm, polygon, q0=None, simplify: float = 1e-4, contact_within: float = 1e-3,
                       self_within: float = 0.03, max_iter: int = 500) -> np.ndarray:
    """The geometry-only wrap of `polygon`: :func:`plan_grasp`'s first stage, without the forces.

    The links that :func:`wrap_guess` brings within `contact_within` of the
    model are laid on it exactly, staying near the guess; no force closure is
    sought.  A waypoint (the grasp's pre-grasp on a grown model) needs no more,
    at a third of the cost of a whole plan.

    Parameters
    ----------
    arm, polygon, q0, simplify, contact_within, self_within, max_iter
        As for :func:`plan_grasp`.

    Returns
    -------
    ndarray, shape (n,)
        Joint angles, rad.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from shapely.geometry import box
    >>> q = wrap_configuration(example_arm(8), box(0.4, 0.025, 0.5, 0.125))
    >>> q.shape, bool(abs(q[0]) < 1.0)
    ((8,), True)
    """
    return _tighten(arm, polygon, q0, simplify, contact_within, self_within, max_iter, False)[7]


def _tighten(arm, polygon, q0, simplify, contact_within, self_within, max_iter, verbose):
    """Stage 1 of the plan: the guess's contacts closed exactly, staying near it."""
    from shapely.geometry import LineString, Polygon

    n = arm.n
    r = float(np.max(arm_parameter(arm, "radius")))
    heading = arm.base_pose[2]
    model = polygon.simplify(simplify, preserve_topology=True) if simplify > 0 else polygon
    rp = r + simplify
    q0 = wrap_guess(arm, model, radius=rp)[0] if q0 is None else np.asarray(q0, float)
    pieces = convex_pieces(model)
    shp = [Polygon(p) for p, _, _ in pieces]
    pts0 = chain_points(arm, q0)
    gap0 = np.array([[s.distance(LineString(pts0[k:k + 2])) - rp for s in shp] for k in range(n)])
    C = {k: int(np.argmin(gap0[k])) for k in range(n) if gap0[k].min() < contact_within}
    pairs = close_pairs(pts0, rp, self_within)
    pb = _Problem()
    _, _, _, slack, _ = _geometry(pb, arm, pieces, shp, q0, C, pairs, rp)
    x1, st1 = pb.solve(ca.sum1(slack) + 0.1 * ca.sumsqr(pb.xs[0] - pb.x0[:n]), max_iter, verbose)
    q1 = np.diff(np.concatenate([[heading], x1[:n]]))
    return pieces, shp, C, pairs, rp, r, q0, q1, st1


def _initial_forces(arm, q, start, D, o, L, mu) -> dict:
    """Start values for the holding forces: LP forces resisting each disturbance, scaled to it."""
    links = sorted(start)
    if not links:
        return {}
    contacts = [Contact(k + 1, start[k][0], start[k][1], mu) for k in links]
    W = GraspWrenchSet.from_arm(arm, q, contacts, reference=o, length=L)
    init, ratios = {("y", k): start[k][0] for k in links}, []
    for i_d, d in enumerate(D):
        res = W.max_disturbance((d[0], d[1], d[2] * L))
        if not np.isfinite(res.scale) or res.scale <= 1e-9:
            continue
        for k, f in zip(links, res.forces / res.scale):
            init["f", i_d, k] = f
        ratios.append(float(np.max(np.abs(res.torques) / W.limits)) / res.scale)
    init["t"] = max(ratios, default=1.0)
    return init
