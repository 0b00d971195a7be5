"""Planned base positions: where to put the arm next so that it touches what the model knows least.

The paper rotates the base by a fixed angle about the object's estimate
(:mod:`octocosim.run.base_placement`, ``sequence.planner: fixed``).
:func:`plan_base_pose` (``sequence.planner: planned``) chooses from the
current model instead:

1. **Candidates.**  For each of `headings` arm directions the straight arm
   is laid so that the model lies on its counter-clockwise side (the side
   the Octograsp sweeps into), ``clearance`` beyond the links' capsules,
   with the model's middle at a fraction ``along`` of the arm's length.
2. **Predicted attempts.**  Each candidate's attempts are played
   kinematically against the model (:func:`kinematic_attempt`): from the
   straight arm, each joint in turn turns counter-clockwise until a capsule
   of the links it moves meets the model, or to its sweep limit; attempt
   ``k`` stops the base joint ``k * back_amount`` short of where attempt 0's
   met the model.
3. **Score.**  The model's boundary is sampled; each sample's weight is its
   distance to the nearest contact so far (capped at ``gap_cap``): the
   least evidenced parts weigh most.  A candidate scores the weight of the
   samples its predicted configurations at contact come within
   ``touch_distance`` of.  The best candidate is the plan.

**Looking into concavities** (``known`` set, the concave model).  A link
that bridged a notch lies on the model's boundary there, so a candidate whose
links would lie on the bridge again seems to touch it; and a straight chain
swept about a joint outside the object first meets the object's convex hull,
so only the last links, swept about a joint past a notch's lip, can reach into
it.  With ``known`` each stop predicts only what the detector records, one
contact, where the moving links first meet the model; a boundary sample weighs
its gap less ``known`` (zero within ``known`` of a contact, and not capped); a
candidate scores the largest weight one of its predicted contacts reaches (the
others only break ties); and the arm is also laid with the model near its tip (``probe_along``),
so that the last links can end on the least evidenced boundary, a bridged
notch's mouth among it: where the model is wrong there, they sweep on into the
notch.

Collision tests use a signed distance field of the model on a grid
(``resolution``), sampled along each link's axis at half the capsule radius
or finer, so a whole sweep is a few vectorised look-ups.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DistanceField", "KinematicArm", "kinematic_attempt", "PlanCandidate", "plan_base_pose"]


class DistanceField:
    """Signed distance to a polygon's boundary (negative inside) on a grid, interpolated bilinearly.

    Parameters
    ----------
    polygon : shapely Polygon or MultiPolygon
        The shape.
    margin : float
        The grid reaches this far beyond the shape's bounds, m; beyond it the distance is
        taken as `margin` (far enough for the tests it serves).
    resolution : float
        Grid spacing, m.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> f = DistanceField(box(0, 0, 1, 1), margin=0.2, resolution=0.01)
    >>> f(np.array([[0.5, 0.5], [1.1, 0.5], [5.0, 5.0]])).round(3).tolist()
    [-0.5, 0.1, 0.2]
    """

    def __init__(self, polygon, margin: float, resolution: float):
        import shapely

        x0, y0, x1, y1 = polygon.bounds
        self.margin, self.h = float(margin), float(resolution)
        self.x0, self.y0 = x0 - margin, y0 - margin
        nx = int(np.ceil((x1 - x0 + 2 * margin) / self.h)) + 1
        ny = int(np.ceil((y1 - y0 + 2 * margin) / self.h)) + 1
        gx = self.x0 + self.h * np.arange(nx)
        gy = self.y0 + self.h * np.arange(ny)
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        d = shapely.distance(polygon.boundary, shapely.points(X.ravel(), Y.ravel()))
        inside = shapely.contains_xy(polygon, X.ravel(), Y.ravel())
        self.grid = np.where(inside, -d, d).reshape(nx, ny)

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        """Signed distances at points ``(..., 2)``."""
        p = np.asarray(pts, float)
        u = (p[..., 0] - self.x0) / self.h
        v = (p[..., 1] - self.y0) / self.h
        nx, ny = self.grid.shape
        inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        i = np.clip(np.floor(u).astype(int), 0, nx - 2)
        k = np.clip(np.floor(v).astype(int), 0, ny - 2)
        fu, fv = np.clip(u - i, 0.0, 1.0), np.clip(v - k, 0.0, 1.0)
        g = self.grid
        val = ((1 - fu) * ((1 - fv) * g[i, k] + fv * g[i, k + 1]) + fu * ((1 - fv) * g[i + 1, k] + fv * g[i + 1, k + 1]))
        return np.where(inside, np.minimum(val, self.margin), self.margin)


@dataclass(frozen=True)
class KinematicArm:
    """The arm's geometry for kinematic planning.

    Parameters
    ----------
    lengths, radii : ndarray, shape (n,)
        Link lengths and capsule radii, m.
    sweep_limit : ndarray, shape (n,)
        Largest angle each joint sweeps to, rad.
    """

    lengths: np.ndarray
    radii: np.ndarray
    sweep_limit: np.ndarray

    @property
    def n(self) -> int:
        return len(self.lengths)

    @property
    def reach(self) -> float:
        return float(np.sum(self.lengths))

    def chains(self, base, q: np.ndarray) -> np.ndarray:
        """Chain points (joints and tip) of many configurations at one base pose.

        Parameters
        ----------
        base : array
            Base pose ``(x, y, heading)``.
        q : array
            Joint angles, shape ``(m, n)``.

        Returns
        -------
        array
            Shape ``(m, n + 1, 2)``: the base, each joint and the tip.
        """
        ang = float(base[2]) + np.cumsum(q, axis=-1)
        steps = np.stack([self.lengths * np.cos(ang), self.lengths * np.sin(ang)], axis=-1)
        pts = np.concatenate([np.zeros(q.shape[:-1] + (1, 2)), np.cumsum(steps, axis=-2)], axis=-2)
        return pts + np.array([base[0], base[1]])


def _sample_plan(lengths, radii, first: int):
    """Which link (0-based) and where along it (0..1) each axis sample of links ``first..n`` lies."""
    link, frac = [], []
    for k in range(first, len(lengths)):
        m = max(int(np.ceil(lengths[k] / (0.5 * radii[k]))), 1)
        link.append(np.full(m + 1, k))
        frac.append(np.linspace(0.0, 1.0, m + 1))
    return np.concatenate(link), np.concatenate(frac)


def _samples(chains: np.ndarray, plan, radii):
    """Axis samples of each chain ``(m, s, 2)`` and their radii ``(s,)``."""
    link, frac = plan
    a, b = chains[:, link, :], chains[:, link + 1, :]
    return a + frac[None, :, None] * (b - a), radii[link]


def _segment_distance(points: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """Distance from each point ``(p, 2)`` to each link axis of `chain` ``(n + 1, 2)``: ``(p, n)``."""
    a, d = chain[:-1], chain[1:] - chain[:-1]
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pnk,nk->pn", rel, d) / np.maximum(np.einsum("nk,nk->n", d, d), 1e-300), 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * d[None, :, :]).transpose(2, 0, 1))


def kinematic_attempt(arm: KinematicArm, field: DistanceField, base, base_limit: float | None = None,
                      tolerance: float = 1e-4, chunk: int = 64):
    """One Octograsp attempt played against a shape: configurations at each contact, and the end one.

    Parameters
    ----------
    arm : KinematicArm
        The arm.
    field : DistanceField
        The shape the arm meets.
    base : (x, y, heading)
        The base pose.
    base_limit : float, optional
        Where the base joint's sweep ends (default its sweep limit).
    tolerance : float
        Angular resolution of a stop, rad.
    chunk : int
        Sweep angles tested at once.

    Returns
    -------
    q_end : ndarray, shape (n,)
        The end configuration.
    stops : list of (int, ndarray)
        Each joint (0-based) that stopped on contact, with the configuration then.

    Examples
    --------
    A two-link arm along +x; a box above its second link stops the base joint (and then the
    second joint, already touching):

    >>> from shapely.geometry import box
    >>> arm = KinematicArm(np.array([0.2, 0.2]), np.array([0.01, 0.01]), np.array([1.5, 1.5]))
    >>> f = DistanceField(box(0.25, 0.05, 0.35, 0.15), margin=0.05, resolution=0.002)
    >>> q, stops = kinematic_attempt(arm, f, (0.0, 0.0, 0.0))
    >>> [j for j, _ in stops], round(float(stops[0][1][0]), 2)
    ([0, 1], 0.11)
    """
    n = arm.n
    q = np.zeros(n)
    stops = []
    for j in range(n):
        limit = float(arm.sweep_limit[j]) if not (j == 0 and base_limit is not None) else float(base_limit)
        if limit <= q[j]:
            continue
        plan = _sample_plan(arm.lengths, arm.radii, j)
        lever = max(float(np.sum(arm.lengths[j:])), 1e-9)
        step = 0.5 * float(np.min(arm.radii[j:])) / lever
        angles = np.arange(q[j] + step, limit + step, step)
        angles[-1] = min(angles[-1], limit)
        hit_at = None
        for c0 in range(0, len(angles), chunk):
            A = angles[c0:c0 + chunk]
            Q = np.repeat(q[None, :], len(A), axis=0)
            Q[:, j] = A
            pts, rad = _samples(arm.chains(base, Q), plan, arm.radii)
            hit = np.any(field(pts) < rad[None, :], axis=1)
            if hit.any():
                hit_at = c0 + int(np.argmax(hit))
                break
        if hit_at is None:
            q[j] = limit
            continue
        lo, hi = (q[j] if hit_at == 0 else angles[hit_at - 1]), angles[hit_at]
        while hi - lo > tolerance:
            # the first contact between lo (clear) and hi (touching), 32 angles at a time
            A = np.linspace(lo, hi, 34)[1:-1]
            Q = np.repeat(q[None, :], len(A), axis=0)
            Q[:, j] = A
            p, r = _samples(arm.chains(base, Q), plan, arm.radii)
            hit = np.any(field(p) < r[None, :], axis=1)
            if hit.any():
                first = int(np.argmax(hit))
                lo, hi = (lo if first == 0 else A[first - 1]), A[first]
            else:
                lo = A[-1]
        q[j] = lo
        stops.append((j, q.copy()))
    return q, stops


@dataclass(frozen=True)
class PlanCandidate:
    """One candidate base pose and its predicted worth.

    Parameters
    ----------
    base : tuple
        The base pose (x, y, heading).
    score : float
        Weight of the model's boundary its predicted contacts come near, m^2.
    touched : ndarray of bool
        Which boundary samples they come near.
    stops : int
        Predicted contact stops over its attempts.
    """

    base: tuple
    score: float
    touched: np.ndarray
    stops: int


def _candidate_bases(model, reach: float, radius: float, clearance: float, headings: int, along):
    import shapely

    pts = np.asarray(shapely.get_coordinates(model))
    for phi in np.linspace(0.0, 2 * np.pi, headings, endpoint=False):
        u = np.array([np.cos(phi), np.sin(phi)])
        left = np.array([-u[1], u[0]])
        side = float(np.min(pts @ left)) - (radius + clearance)
        a = pts @ u
        centre = 0.5 * (float(a.min()) + float(a.max()))
        for nu in along:
            start = centre - nu * reach
            if float(a.max()) - start > reach or float(a.min()) - start < 0.1 * reach:
                continue   # the model must lie along the arm, not past its tip or over its base
            b = start * u + side * left
            yield (float(b[0]), float(b[1]), float(phi))


def _first_contact(arm: KinematicArm, field: DistanceField, base, q: np.ndarray, joint: int) -> tuple:
    """Where the links a stopped joint moves come nearest the shape: their axis point and its radius."""
    plan = _sample_plan(arm.lengths, arm.radii, joint)
    pts, rad = _samples(arm.chains(base, q[None, :]), plan, arm.radii)
    i = int(np.argmin(field(pts[0]) - rad))
    return pts[0, i], float(rad[i])


PROBE_ALONG = (0.7, 0.76, 0.82, 0.88, 0.94)


def plan_base_pose(touch, arm: KinematicArm, attempts: int, back_amount: float, clearance: float,
                   headings: int = 16, along=(0.4, 0.6), touch_distance: float = 3e-3, gap_cap: float = 0.05,
                   resolution: float | None = None, known: float | None = None,
                   probe_along=PROBE_ALONG) -> PlanCandidate | None:
    """The base pose whose predicted attempts touch the least evidenced boundary (module docstring).

    Parameters
    ----------
    touch : octocosim.grasp.touch_model.TouchModel
        The current model (its polygon, boundary samples and their gaps).
    arm : KinematicArm
        The arm.
    attempts : int
        Attempts per base position.
    back_amount : float
        Base-joint restriction per attempt, rad.
    clearance : float
        Gap between the straight arm's capsules and where the object may be (the model's
        :attr:`~octocosim.grasp.touch_model.TouchModel.upper`), m.
    headings : int
        Arm directions tried.
    along : sequence of float
        Where along the arm (fraction of its length) the model's middle is put.
    touch_distance : float
        A boundary sample counts as touched within this distance of a capsule at contact, m.
    gap_cap : float
        Largest weight of a boundary sample, m.
    resolution : float, optional
        Distance-field spacing, m (default a fifth of the smallest capsule radius).
    known : float, optional
        Look into concavities (module docstring): boundary within this distance of a kept
        contact counts as known, m; each stop predicts one contact.  Default: off.
    probe_along : sequence of float
        With `known`: further positions of the model's middle along the arm, near its tip.

    Returns
    -------
    PlanCandidate or None
        None if the model is empty or no candidate touches it.
    """
    model = touch.polygon
    if model.is_empty or not len(touch.boundary):
        return None
    r_max, r_min = float(np.max(arm.radii)), float(np.min(arm.radii))
    field = DistanceField(model, margin=2 * r_max + 0.01, resolution=resolution or r_min / 5)
    weight = np.minimum(touch.boundary_gap, gap_cap)
    if known is not None:
        # uncapped: the single least evidenced place is the target
        weight = np.maximum(touch.boundary_gap - known, 0.0)
        along = tuple(along) + tuple(probe_along)
    best = None
    keep_clear = touch.upper if touch.upper is not None and not touch.upper.is_empty else model
    for base in _candidate_bases(keep_clear, arm.reach, r_max, clearance, headings, along):
        touched = np.zeros(len(touch.boundary), bool)
        base_contact, n_stops, single = None, 0, 0.0
        for k in range(attempts):
            limit = None
            if k > 0:
                reach0 = base_contact if base_contact is not None else float(arm.sweep_limit[0])
                limit = min(float(arm.sweep_limit[0]), reach0 - k * back_amount)
            _, stops = kinematic_attempt(arm, field, base, limit)
            n_stops += len(stops)
            for j, qs in stops:
                if k == 0 and j == 0:
                    base_contact = float(qs[0])
                if known is not None:
                    p, r = _first_contact(arm, field, base, qs, j)
                    near = np.hypot(*(touch.boundary - p).T) <= r + touch_distance
                    touched |= near
                    single = max(single, float(np.max(weight[near], initial=0.0)))
                    continue
                chain = arm.chains(base, qs[None, :])[0]
                d = np.min(_segment_distance(touch.boundary, chain) - arm.radii[None, :], axis=1)
                touched |= d <= touch_distance
        score = float(np.sum(weight[touched]))
        if known is not None:
            # the least evidenced place one predicted contact reaches, the rest breaking ties
            score = single + 1e-3 * score
        if best is None or score > best.score:
            best = PlanCandidate(base, score, touched, n_stops)
    return best if best is not None and best.score > 0 else None
