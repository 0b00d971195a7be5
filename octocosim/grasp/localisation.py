"""Where along which link a single contact acts, from the estimated external joint torques.

A world force ``f`` on the arm at point ``p`` of link k gives
``tau_j = (p - P_{j-1}) x f`` for joints ``j <= k`` and 0 beyond.  With
``m = tau_k`` the moment about link k's own joint,
``tau_j = (P_{k-1} - P_{j-1}) x f + m``: linear in ``(f, m)``, so each
candidate link is a closed-form least-squares problem.  ``(f, m)`` give the
force's line of action; the contact is where that line enters the link's
capsule: on its flat side, or on the round cap at the arm's tip.

Conditioning.  The joints before k give ``k - 1`` equations for the two
force components.  With ``k >= 3`` and the joints ``P_0 .. P_{k-1}`` not
collinear the force is determined by the data; otherwise a *friction prior*
closes it: the tangential force along the link,
``f_t ~ N(mean, sd)``.  Without more knowledge ``mean = 0`` and
``sd = friction |f_n|``.  When the sweeping joint is known (an Octograsp
contact is met by a sweep), the link slides over the object in a known
sense, and friction opposes that: ``mean = -friction |f_n| sign(v_t) / 2``,
``sd = friction |f_n| / 2`` (a coefficient anywhere in ``[0, friction]``
within one standard deviation).  This matters through the capsule's
radius: the line of action meets the surface ``r f_t / f_n`` away from
where a normal force would, 7.5 mm at r = 25 mm and ``f_t = 0.3 f_n``.

A contact on link 1 gives one equation (the moment about the base): its
position is unobservable; `s_prior` (default mid-link) is returned with
``s_std = L / sqrt(12)`` and ``determined=False``.  The contact's tangent
line (the capsule's side) is known even then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError

__all__ = ["Localisation", "localise_contact"]


@dataclass(frozen=True)
class Localisation:
    """Result of :func:`localise_contact`; unpacks as ``(link, s, point, force, residual)``.

    Parameters
    ----------
    link : int
        Link carrying the contact (1-based).
    s : float
        Distance from the link's proximal joint along it (m), in ``[0, L]``
        (``L`` for a contact on the tip's round cap).
    point : ndarray, shape (2,)
        World contact point on the link's capsule surface.
    force : ndarray, shape (2,)
        World force on the arm (N).
    residual : float
        Weighted sum of squared torque residuals (chi-square, ~ n if the
        model fits and `noise` is right).
    s_std : float
        Uncertainty of the point (m): how far from it over the link's surface the fit's
        chi-square stays within 4 of its least (two standard deviations).
    determined : bool
        False if `s` came from the prior (a contact on link 1).
    side : float
        +1 if the contact is on the link's left (counter-clockwise) side, -1 on its right.
    on_cap : bool
        The contact is on the round cap at the arm's tip.
    first_joint : int
        The first joint (1-based) whose torque the fit used: joints nearer the base may also
        feel other contacts.
    """

    link: int
    s: float
    point: np.ndarray
    force: np.ndarray
    residual: float
    s_std: float
    determined: bool
    side: float = 1.0
    on_cap: bool = False
    first_joint: int = 1

    def __iter__(self):
        return iter((self.link, self.s, self.point, self.force, self.residual))

    def joint_torques(self, points) -> np.ndarray:
        """The joint torques this contact's force gives, ``(p - P_{j-1}) x f`` up to its link, 0 beyond.

        Parameters
        ----------
        points : array_like, shape (n + 1, 2)
            The arm's chain points (base, joints, tip) in the frame of :attr:`point`.

        Returns
        -------
        ndarray, shape (n,)

        Examples
        --------
        >>> loc = Localisation(2, 0.05, np.array([0.15, 0.01]), np.array([0.0, -1.0]), 0.0, 1e-3, True)
        >>> loc.joint_torques(np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.3, 0.0]])).round(3).tolist()
        [-0.15, -0.05, 0.0]
        """
        pts = np.asarray(points, dtype=float)
        out = np.zeros(len(pts) - 1)
        a = self.point - pts[:self.link]
        out[:self.link] = a[:, 0] * self.force[1] - a[:, 1] * self.force[0]
        return out


def _cross_rows(a: np.ndarray) -> np.ndarray:
    """Rows [-a_y, a_x]: ``row @ f == a x f``."""
    return np.column_stack([-a[:, 1], a[:, 0]])


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _surface(pts, k, L, r, last, step):
    """Candidate contact points on link k's capsule: its two flat sides and, at the tip, its cap.

    Returns points (C, 2), inward unit normals (C, 2), arc position along the
    link (C,) (``s``; ``L`` on the cap), side (C,) (+1 left, -1 right, 0 cap)
    and cap angle (C,) (nan off the cap).
    """
    e = (pts[k] - pts[k - 1]) / L
    nrm = np.array([-e[1], e[0]])
    s = np.linspace(0.0, L, max(int(np.ceil(L / step)), 2) + 1)
    parts = []
    for side in (1.0, -1.0):
        p = pts[k - 1] + s[:, None] * e + side * r * nrm
        parts.append((p, np.tile(-side * nrm, (len(s), 1)), s, np.full(len(s), side), np.full(len(s), np.nan)))
    if last:
        phi = np.linspace(-np.pi / 2, np.pi / 2, max(int(np.ceil(np.pi * r / step)), 2) + 1)[1:-1]
        out = np.cos(phi)[:, None] * e + np.sin(phi)[:, None] * nrm
        parts.append((pts[k] + r * out, -out, np.full(len(phi), L), np.zeros(len(phi)), phi))
    return tuple(np.concatenate([part[i] for part in parts]) for i in range(5))


def _fit_points(pts, k, tau, sigma, p, inward, slide, friction, friction_sd, j0=0):
    """Best force at each candidate point: (chi2 (C,), f_n (C,), f_t (C,)) in the point's own frame.

    Only joints ``j0 + 1 .. k`` (1-based) are fitted; those beyond k must read nothing.
    """
    tangent = np.column_stack([-inward[:, 1], inward[:, 0]])
    a = p[:, None, :] - pts[None, j0:k, :]                      # (C, w, 2): p - P_{j-1}
    # a x f = f_n (a x nu) + f_t (a x t)
    An = (a[..., 0] * inward[:, None, 1] - a[..., 1] * inward[:, None, 0]) / sigma
    At = (a[..., 0] * tangent[:, None, 1] - a[..., 1] * tangent[:, None, 0]) / sigma
    b = tau[j0:k] / sigma
    far = float(np.sum(tau[k:] ** 2)) / sigma ** 2              # joints beyond k must see nothing
    mu = np.where(slide != 0, friction * slide, 0.0)            # prior: f_t = -mu f_n
    spread = np.where(slide != 0, friction_sd, friction)
    w = np.zeros(len(p))
    for _ in range(3):
        # normal equations of [An At] [f_n f_t] = b with the prior row w [mu 1] [f_n f_t] = 0
        nn = np.sum(An * An, 1) + (w * mu) ** 2
        nt = np.sum(An * At, 1) + w * w * mu
        tt = np.sum(At * At, 1) + w * w
        rn, rt = An @ b, At @ b
        det = nn * tt - nt * nt
        ok = np.abs(det) > 1e-300
        det = np.where(ok, det, 1.0)
        fn = np.where(ok, (tt * rn - nt * rt) / det, 0.0)
        ft = np.where(ok, (nn * rt - nt * rn) / det, 0.0)
        w = 1.0 / np.maximum(spread * np.abs(fn), 1e-9)
    res = b[None, :] - An * fn[:, None] - At * ft[:, None]
    chi2 = np.sum(res * res, 1) + (w * (ft + mu * fn)) ** 2 + far
    # contact forces push: a pulling fit is no contact there
    chi2 = np.where(fn > 0, chi2, np.inf)
    return chi2, fn, ft


def _slides(pts, k, p, inward, sweep):
    """Sign of the arm's sliding speed along each candidate point's tangent (0 where unknown)."""
    if sweep is None or not 1 <= sweep[0] <= k:
        return np.zeros(len(p))
    # the sweeping joint turns p about P_{j-1}: v = w z x (p - P_{j-1}); along the tangent t
    a = p - pts[sweep[0] - 1]
    t = np.column_stack([-inward[:, 1], inward[:, 0]])
    return np.sign(sweep[1] * (-a[:, 1] * t[:, 0] + a[:, 0] * t[:, 1]))


class _Surface:
    """Candidate contact points on one link's capsule, with what the fit needs of them."""

    def __init__(self, pts, k, L, r, last, step, sweep, allowed):
        self.p, self.inward, self.s, self.side, self.phi = _surface(pts, k, L, r, last, step)
        if allowed is not None:
            ok = np.asarray(allowed(self.p), bool)
            self.p, self.inward, self.s, self.side, self.phi = (
                a[ok] for a in (self.p, self.inward, self.s, self.side, self.phi))
        self.slide = _slides(pts, k, self.p, self.inward, sweep)

    def near(self, point, radius):
        keep = np.hypot(*(self.p - point).T) <= radius
        out = object.__new__(_Surface)
        out.p, out.inward, out.s, out.side, out.phi, out.slide = (
            a[keep] for a in (self.p, self.inward, self.s, self.side, self.phi, self.slide))
        return out


def _fit_link(pts, lengths, radii, k, tau, sigma, friction, friction_sd, s_prior, sweep, last, allowed=None,
              lowest: int = 0):
    """The best contact on link k (1-based): a :class:`Localisation`, or None."""
    L, r = float(lengths[k - 1]), float(radii[k - 1])
    e = (pts[k] - pts[k - 1]) / L
    nrm = np.array([-e[1], e[0]])
    if k - lowest < 2:
        # One equation m = tau_1: the force is not observable, so s is the
        # prior and the force follows from a normal force at it.
        s = float(np.clip(L / 2 if s_prior is None else s_prior, 0, L))
        fn = tau[k - 1] / s if s > 0 else 0.0
        side = 1.0 if fn < 0 else -1.0  # a force along -n pushes on the left side
        return Localisation(k, s, pts[k - 1] + s * e + side * r * nrm, fn * nrm,
                            float(np.sum(tau[k:] ** 2)) / sigma ** 2, float(L / np.sqrt(12.0)), False, side,
                            first_joint=k)
    step = min(L, 2 * r) / 40.0
    coarse = _Surface(pts, k, L, r, last, step, sweep, allowed)
    if not len(coarse.p):
        return None

    def fit(surf, j0):
        chi2, fn, ft = _fit_points(pts, k, tau, sigma, surf.p, surf.inward, surf.slide, friction, friction_sd, j0)
        return chi2, fn, ft

    # The window of joints fitted: the last ones before the contact first, then more while
    # each added joint fits the same single contact (a joint nearer the base may also feel
    # other contacts, which a longer window would wrongly average in).
    j0 = max(k - 3, lowest)
    chi2 = fit(coarse, j0)[0]
    best = float(np.min(chi2))
    while j0 > lowest and np.isfinite(best):
        trial = max(j0 - max(1, (k - j0) // 2), lowest)
        c2 = fit(coarse, trial)[0]
        if float(np.min(c2)) > best + 9.0 * (j0 - trial):
            break
        j0, chi2, best = trial, c2, float(np.min(c2))
    if not np.isfinite(best):
        return None
    i = int(np.argmin(chi2))
    fine = _Surface(pts, k, L, r, last, step / 10.0, sweep, allowed).near(coarse.p[i], 3 * step)
    c2, fn, ft = fit(fine, j0)
    if not len(c2) or not np.isfinite(np.min(c2)):
        fine, c2, (fn, ft) = coarse, chi2, fit(coarse, j0)[1:]
    i = int(np.argmin(c2))
    # spread: how far over the link's surface the fit stays within four units of chi-square
    # (two standard deviations; a second minimum, e.g. on the tip's cap, widens it)
    within = chi2 <= c2[i] + 4.0
    spread = float(np.max(np.hypot(*(coarse.p[within] - fine.p[i]).T), initial=0.0))
    f = fn[i] * fine.inward[i] + ft[i] * np.array([-fine.inward[i, 1], fine.inward[i, 0]])
    on_cap = bool(fine.side[i] == 0)
    side = float(fine.side[i]) if not on_cap else (1.0 if float(np.sin(fine.phi[i])) >= 0 else -1.0)
    return Localisation(k, float(fine.s[i]), fine.p[i].copy(), f, float(c2[i]), max(spread, step / 2), True,
                        side, on_cap, j0 + 1)


def localise_contact(arm, q, tau_ext, link_hint: int | None = None, noise: float = 1e-3, friction: float = 0.3,
                     s_prior: float | None = None, sweep: tuple[int, float] | None = None,
                     friction_sd: float | None = None, allowed=None,
                     first_joint: int | None = None) -> Localisation | None:
    """Which link carries a single contact, where along it, and its force.

    See the module docstring for the formulation.  Measured on exact
    torques of known contacts with 1e-3 N m noise, forces 1-5 N and
    ``|f_t| <= 0.1 f_n`` on links 3 and beyond: along-arm error median
    0.4 mm, 95th percentile 2 mm on the 4-link arm, 0.2 and 1 mm on the
    30-link arm (``tests/test_localisation.py``).

    Which link: joints beyond the contact feel nothing, so the last joint
    whose ``|tau|`` exceeds ``10 noise`` bounds it from below.  Every link
    from there to the tip is fitted (the chi-square counts the torques
    beyond it as residuals), and a more distal link replaces the best so far
    only if its chi-square is lower by more than 4: near a shared joint both
    fit, and the proximal one is kept.  No torque above ``4 noise``: no
    contact.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    q : array_like, shape (n,)
    tau_ext : array_like, shape (n,)
        Estimated external joint torques (N m), e.g. the momentum observer's.
    link_hint : int, optional
        Only fit this link (1-based).
    noise : float
        Standard deviation of `tau_ext` (N m).
    friction : float
        Ratio of the tangential to the normal contact force: with `sweep`, the expected one of a
        sliding contact (the prior's mean); without, the prior's spread.
    s_prior : float, optional
        Position used when it is unobservable (link 1).
    sweep : (int, float), optional
        The joint (1-based) that was sweeping when the contact was met and its
        direction (+1 counter-clockwise): the sense of sliding, which friction opposes.
    friction_sd : float, optional
        Spread of that ratio about `friction` when the sense of sliding is known (default half of `friction`).
    allowed : callable, optional
        ``allowed(points) -> bool array``: where on the links' surfaces a contact may be (e.g. not
        inside free space the arm swept before).
    first_joint : int, optional
        Fit no joint before this one (1-based), nor count its torques: joints nearer the base also
        feel the contacts earlier sweeps made (and the observer's estimate there lags their
        release).  Default: every joint may be fitted.

    Returns
    -------
    Localisation or None
        None if no joint torque exceeds the noise bound.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(4)
    >>> q = np.array([0.3, 0.4, 0.3, 0.2])
    >>> P = arm.link_points(q)
    >>> e = (P[3] - P[2]) / 0.1; n = np.array([-e[1], e[0]])
    >>> p = P[2] + 0.06 * e + 0.02 * n            # on link 3's left surface
    >>> f_ext = np.zeros((4, 4)); f_ext[2] = [*(-2.0 * n), *p]
    >>> loc = localise_contact(arm, q, arm.generalized_force(q, f_ext))
    >>> loc.link, round(loc.s, 4), loc.side, loc.force.round(3).tolist() == (-2.0 * n).round(3).tolist()
    (3, 0.06, 1.0, True)
    """
    q = np.asarray(q, dtype=float)
    tau = np.asarray(tau_ext, dtype=float).reshape(-1)
    n = arm.n
    if tau.shape != (n,) or q.shape != (n,):
        raise GeometryError(f"q, tau_ext: expected {n} values each, got {q.shape} and {tau.shape}")
    lowest = 0 if first_joint is None else int(np.clip(int(first_joint) - 1, 0, n - 1))
    pts = np.asarray(arm.link_points(q), dtype=float)
    lengths = arm.spec.link_array("length")
    radii = arm.spec.link_array("radius")
    if link_hint is not None:
        if not 1 <= int(link_hint) <= n:
            raise GeometryError(f"link_hint: got {link_hint!r}: must be in 1..{n}")
        candidates = [int(link_hint)]
    else:
        if not np.any(np.abs(tau[lowest:]) > 4.0 * noise):
            return None
        # Every link from the last joint that surely felt the force (10
        # sigma: no noise spike) on is a candidate; a lone 4-sigma spike
        # beyond the contact must not decide it.
        sure = np.flatnonzero(np.abs(tau) > 10.0 * noise)
        sure = sure[sure >= lowest]
        candidates = list(range(int(sure[-1]) + 1 if len(sure) else lowest + 1, n + 1))
    best = _best_link(pts, lengths, radii, candidates, tau, float(noise), friction, friction_sd, s_prior, sweep, n,
                      allowed, lowest)
    if best is not None and best.determined:
        # Torques from impacts fit a single steady contact less well than the sensors' noise
        # says (the point and friction change during the impact): scale the noise so that
        # the best fit's chi-square per degree of freedom is one, and fit again.
        dof = max(n - best.first_joint + 1 - 2, 1)
        if best.residual > dof:
            best = _best_link(pts, lengths, radii, candidates, tau, float(noise) * np.sqrt(best.residual / dof),
                              friction, friction_sd, s_prior, sweep, n, allowed, lowest) or best
    return best


def _best_link(pts, lengths, radii, candidates, tau, noise, friction, friction_sd, s_prior, sweep, n, allowed,
               lowest=0):
    fsd = 0.5 * friction if friction_sd is None else friction_sd
    fits = []
    for k in candidates:
        fit = _fit_link(pts, lengths, radii, k, tau, noise, float(friction), float(fsd), s_prior, sweep, k == n,
                        allowed, lowest)
        if fit is not None:
            fits.append(fit)
    if not fits:
        return None
    # Compare the candidates on the same joints: from the earliest any of them fitted on, each
    # one's single force predicts every joint up to its link, and nothing beyond.
    j0 = min(f.first_joint for f in fits)
    best, best_chi2 = None, np.inf
    for fit in fits:
        pred = fit.joint_torques(pts)
        chi2 = float(np.sum((tau[j0 - 1:] - pred[j0 - 1:]) ** 2)) / noise ** 2
        # a more distal link wins only on clearly better evidence: near a shared joint both fit
        if best is None or chi2 < best_chi2 - 4.0:
            best, best_chi2 = fit, chi2
    return best
