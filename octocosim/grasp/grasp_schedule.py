"""The references of a grasp's execution: approach the planned wrap, settle on it, hold it.

A planned grasp is executed by the arm's own impedance controller
(:mod:`octocosim.controller.impedance`), driven by :class:`GraspSchedule`
in place of the Octograsp sequence:

1. **Approach**: a minimum-jerk joint move from the straight arm to a
   *pre-grasp*, the wrap planned on the model grown by a clearance, every
   joint at once, in the shortest time the sequence's torque budget allows;
   then, as slowly as the contacts need, a second minimum-jerk move from
   the pre-grasp to the reference, so that the links close on the object
   from a few millimetres away instead of sweeping onto it from the
   straight arm (measured on the cuboid: a direct move hit it with the
   distal links and pushed it 15 mm).  The reference is the wrap planned
   on the model, optionally *shrunk* by a small depth: a planned link that
   meets the object before its reference does stops there against its
   joint spring (the impedance law is what makes a link yield to a
   contact).  Such a geometric squeeze presses unevenly, by each link's
   stiffness (2 mm pushed the cuboid 41 mm), so by default the preload
   below does the squeezing.  With a *stop torque*, the close also stops
   on contact, as the Octograsp's sweeps do: when a joint's estimated
   external torque (the grasp's momentum observer, the detector's errors
   here) passes its threshold, that joint, every joint nearer the base and
   the next one stop where they are, and the links beyond close on.  A link
   that meets the object before its planned place then rests on it instead
   of pressing on by its spring's deflection, which stiffening for the hold
   would turn into a push.  (Off by default in ``octocosim grasp``: the
   stopped wraps are looser than planned and, measured, most of them held
   less.)
2. **Settle**: the reference is held until the arm and the object are at
   rest, while an optional *preload* -- the joint torques of the largest
   internal squeeze of the planned contacts
   (:meth:`~octocosim.grasp.wrench_quality.GraspWrenchSet.max_squeeze`,
   zero net wrench on the object), scaled -- is ramped in as a spring
   offset over the first half of it.  Friction at a contact can only hold
   what its normal force allows; the geometric squeeze alone presses
   lightly and unevenly.
3. **Hold**: the reference integrates the joint error from where the arm
   settled, ``q_ref += h rate G (q_held - q)``, bounded so that the spring
   never asks more than the motor's torque limit.  The joint springs alone
   are soft (their stiffness is bounded by the discrete loop's stability);
   the integral gives the grasp a static stiffness that is infinite until
   a motor saturates, which is what the torque-limited quality measure
   (:mod:`octocosim.grasp.wrench_quality`) assumes.  The gain ``G`` singles
   out the joint motions that follow a rigid motion of the object
   (:mod:`octocosim.grasp.hold_integral`): each joint integrating its own
   error fights the others through the closed wrap.

:func:`hold_gains` gives the joints a stiffer impedance than the
exploration's for the grasp: each joint at the same natural frequency for
the inertia it moves in the planned configuration.
"""

from __future__ import annotations

import numpy as np

from .hold_integral import hold_integral_gain
from .sequence import Phase

__all__ = ["GraspSchedule", "hold_gains", "minimum_jerk", "stop_torques"]


def minimum_jerk(s: float) -> tuple[float, float, float]:
    """The minimum-jerk profile ``b(s) = 10 s^3 - 15 s^4 + 6 s^5`` and its first two derivatives in `s`.

    Parameters
    ----------
    s : float
        Normalised time, clipped to [0, 1].

    Examples
    --------
    >>> minimum_jerk(0.5)
    (0.5, 1.875, 0.0)
    >>> minimum_jerk(2.0)
    (1.0, 0.0, 0.0)
    """
    s = min(max(float(s), 0.0), 1.0)
    return (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5, 30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4,
            60 * s - 180 * s ** 2 + 120 * s ** 3)


def hold_gains(arm, q, base, frequency: float = 25.0, damping_ratio: float = 1.0):
    """Impedance gains for holding a grasp at `q`: every joint at `frequency`.

    ``K_j = w^2 M_jj(q)`` (the inertia joint j moves with the others held)
    and ``B_j = 2 zeta sqrt(K_j / (M^-1)_jj)`` (damped for the far smaller
    inertia it moves with the others free, as the exploration's long-chain
    gains are); the torque loop and the limits are `base`'s.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm.
    q : array_like, shape (n,)
        The configuration held, rad.
    base : octocosim.controller.impedance.ImpedanceGains
        The exploration's gains, for the torque loop and the torque limits.
    frequency : float
        Natural frequency of every joint, rad/s.
    damping_ratio : float
        Damping ratio for the free inertia.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from octocosim.controller.impedance import impedance_gains
    >>> arm = example_arm(3)
    >>> g = hold_gains(arm, [0.0, 0.3, 0.3], impedance_gains(arm), frequency=10.0)
    >>> bool(np.allclose(g.stiffness, 100.0 * np.diag(arm.mass_matrix([0.0, 0.3, 0.3]))))
    True
    """
    from ..controller.impedance import ImpedanceGains

    M = np.asarray(arm.mass_matrix(np.asarray(q, float)), float)
    held = np.diag(M).copy()
    free = 1.0 / np.diag(np.linalg.inv(M))
    K = float(frequency) ** 2 * held
    B = 2.0 * float(damping_ratio) * np.sqrt(K * free)
    return ImpedanceGains(K, B, free, base.torque_kp, base.torque_ki, base.torque_kd, base.torque_limit)


def stop_torques(arm, q, polygon, force: float) -> np.ndarray:
    """Each joint's stop threshold for the close: the torque of `force` at the shape, N.m.

    A contact force ``f`` on the object loads joint j by about ``f`` times the joint's distance to
    the contact, so the lever is the joint's distance to `polygon` in the configuration `q` (at least
    its own link's length); every joint then passes its threshold at about the same contact force.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    q : array_like, shape (n,)
        The wrap the arm closes onto, rad.
    polygon : shapely Polygon or None
        The shape it was planned on, where the arm believes it lies (None: the links' lengths).
    force : float
        ``grasp.stop_force``, N.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(3)                     # 0.1 m links along x
    >>> stop_torques(arm, [0.0, 0.0, 0.0], box(0.25, 0.05, 0.35, 0.15), 0.5).round(4).tolist()
    [0.1275, 0.0791, 0.05]
    """
    from shapely.geometry import Point

    from ..physics.arm import arm_parameter

    lever = np.asarray(arm_parameter(arm, "length"), float).copy()
    if polygon is not None:
        joints = np.asarray(arm.link_points(np.asarray(q, float)), float)[:-1]
        lever = np.maximum(lever, [polygon.distance(Point(p)) for p in joints])
    return float(force) * lever


class GraspSchedule:
    """Approach, settle and hold references for the control loop (the sequence's interface).

    Parameters
    ----------
    q_start : array_like, shape (n,)
        The arm's configuration at the start, rad.
    q_target : array_like, shape (n,)
        The reference wrap (planned on the shrunk model), rad.
    approach_time : float
        Duration of the move to the pre-grasp (to `q_target` without one), s.
    settle_time : float
        Hold of the reference before the integral starts, s.
    hold_rate : float
        Rate of the reference's integral of the joint error, 1/s (0: a plain spring).
    gains : octocosim.controller.impedance.ImpedanceGains
        The controller's gains: the integral's bound is ``torque_limit / stiffness``.
    h : float
        Control period, s.
    q_pre : array_like, shape (n,), optional
        The pre-grasp, rad; none by default.
    close_time : float
        Duration of the move from the pre-grasp to `q_target`, s.
    preload : array_like, shape (n,), optional
        Joint torques of an internal squeeze, N.m, ramped in over the settle time and kept while
        holding (added to the spring's reference as ``preload / stiffness``).
    projector : callable, optional
        ``projector(q_held)`` gives the projector onto the joint motions that follow the object's
        rigid motion (:func:`~octocosim.grasp.hold_integral.object_motion_projector`), evaluated once
        where the arm settled; without one every joint's error is integrated alike.
    internal : float, optional
        Fraction of `hold_rate` for the joint errors outside the projector's range (default 1: every
        joint's error alike, and the projector is not evaluated).
    stop_torque : array_like, shape (n,), optional
        Per joint, the magnitude of the estimated external torque (the `errors` given to :meth:`step`)
        at which the close stops that joint, those nearer the base and the next one, N.m; none by
        default (the close never stops).

    Attributes
    ----------
    integral_gain : ndarray, shape (n, n) or None
        The hold integral's joint gain, set when the hold begins.
    projector_rank : int
        The rank of the object-motion projector the gain was built on (``n`` for the plain integral).
    stopped : ndarray of bool, shape (n,)
        The joints the close stopped on contact.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(stiffness=np.array([10.0]), torque_limit=np.array([10.0]))
    >>> s = GraspSchedule([0.0], [1.0], 1.0, 0.5, 10.0, g, 0.01)
    >>> float(s.step(0.5, np.array([0.5]))[0][0]), s.stage
    (0.5, 'approach')
    >>> float(s.step(1.6, np.array([0.9]))[0][0]), s.stage    # holds where it settled, 0.9
    (1.0, 'hold')
    >>> float(s.step(1.61, np.array([0.8]))[0][0])            # pulled back towards 0.9
    1.01
    """

    event = None  # the loop's sequence interface: a grasp reports no Octograsp events
    moving_joint = -1

    def __init__(self, q_start, q_target, approach_time: float, settle_time: float, hold_rate: float, gains,
                 h: float, q_pre=None, close_time: float = 0.0, preload=None, projector=None,
                 internal: float = 1.0, stop_torque=None):
        self.q_start = np.asarray(q_start, float).copy()
        self.q_target = np.asarray(q_target, float).copy()
        self.settle_time = float(settle_time)
        # the moves: (start time, duration, from, to)
        if q_pre is None:
            self._moves = [(0.0, float(approach_time), self.q_start, self.q_target)]
        else:
            pre = np.asarray(q_pre, float).copy()
            self._moves = [(0.0, float(approach_time), self.q_start, pre),
                           (float(approach_time), float(close_time), pre, self.q_target)]
        self.approach_time = sum(m[1] for m in self._moves)
        self.hold_rate, self.h = float(hold_rate), float(h)
        self._slack = np.asarray(gains.torque_limit, float) / np.asarray(gains.stiffness, float)
        self._offset = (np.zeros_like(self.q_target) if preload is None
                        else np.asarray(preload, float) / np.asarray(gains.stiffness, float))
        self._zero = np.zeros_like(self.q_target)
        self._projector, self.internal = projector, float(internal)
        self.integral_gain = None
        self.projector_rank = 0  # of the object-motion projector, once the hold has begun
        self.q_held = None
        self._ref = self.q_target.copy()
        self.stage = "approach"
        self._stop = None if stop_torque is None else np.broadcast_to(np.asarray(stop_torque, float),
                                                                      self.q_target.shape)
        self._closing_from = self._moves[-1][0] if len(self._moves) > 1 else float("inf")
        self.stopped = np.zeros(self.q_target.shape, bool)
        self._goal = self.q_target.copy()   # q_target, but where the close stopped a joint

    @property
    def hold_start(self) -> float:
        """Time the hold begins, s."""
        return self.approach_time + self.settle_time

    @property
    def phase(self) -> Phase:
        """What the arm is doing, in the loop's terms (never a sweep: no detection runs)."""
        return Phase.STRAIGHTEN if self.stage == "approach" else Phase.SETTLE

    def _stop_loaded(self, q, errors) -> None:
        """Stop, where they are, the joints up to one beyond the last whose external torque passes its threshold."""
        over = np.flatnonzero(np.abs(errors) > self._stop)
        if over.size:
            # a contact on link k loads every joint up to k, but joint k itself only by the contact's
            # distance along its link: near that link's proximal end, hardly at all, so the joint beyond
            # the last loaded one stops too.  Where the joint is, not where its reference had got to:
            # the reference leads by the tracking lag, and a spring pulled on to it would push the object on
            new = ~self.stopped & (np.arange(self.stopped.size) <= over[-1] + 1)
            self._goal[new], self.stopped[new] = np.asarray(q, float)[new], True

    def step(self, t: float, q, errors=None):
        """References ``(q_ref, qd_ref, qdd_ref)`` at time `t` for the measured angles `q`.

        Parameters
        ----------
        t : float
            Time, s.
        q : ndarray, shape (n,)
            Measured joint angles, rad.
        errors : ndarray, shape (n,), optional
            The detector's errors (the loop's interface): with `stop_torque`, the estimated external
            joint torques or their negatives, N.m; ignored otherwise.
        """
        if self._stop is not None and errors is not None and self._closing_from <= t < self.approach_time:
            self._stop_loaded(q, errors)
        if t < self.approach_time:
            t0, T, a, b_ = next(m for m in self._moves if t < m[0] + m[1])
            b, bd, bdd = minimum_jerk((t - t0) / T)
            d = b_ - a
            ref, qd_ref, qdd_ref = a + b * d, bd / T * d, bdd / T ** 2 * d
            if self.stopped.any():
                ref = np.where(self.stopped, self._goal, ref)
                qd_ref, qdd_ref = np.where(self.stopped, 0.0, qd_ref), np.where(self.stopped, 0.0, qdd_ref)
            return ref, qd_ref, qdd_ref
        if t < self.hold_start:
            self.stage = "settle"
            b = minimum_jerk(2.0 * (t - self.approach_time) / self.settle_time)[0]
            return self._goal + b * self._offset, self._zero, self._zero
        if self.q_held is None:
            self.stage = "hold"
            self._ref = self._goal.copy()
            self.q_held = np.array(q, float)
            n = self.q_held.size
            plain = self._projector is None or self.internal >= 1.0
            P = np.eye(n) if plain else np.asarray(self._projector(self.q_held), float)
            self.integral_gain = hold_integral_gain(P, self.internal)
            self.projector_rank = int(round(np.trace(P)))  # a projector's trace is its rank
        ref = self._ref + self.h * self.hold_rate * (self.integral_gain @ (self.q_held - q))
        # the integral holds the joints where they settled; the preload's spring offset rides on top
        lo, hi = q - self._slack - self._offset, q + self._slack - self._offset
        self._ref = np.clip(ref, lo, hi)
        return self._ref + self._offset, self._zero, self._zero
