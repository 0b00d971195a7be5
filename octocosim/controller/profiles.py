"""Reference profiles: minimum-jerk moves, smooth sweeps, and moves timed within a torque budget.

The Octograsp sequence (:mod:`octocosim.grasp.sequence`) drives the joints
with these: straighten and unwind moves are minimum-jerk
(:func:`min_jerk`), each lasting at least :func:`move_time` so that the
motors stay within a share of their limits; a sweep runs at constant speed
with cubic speed-up and slow-down (:func:`smooth_sweep`).
"""

from __future__ import annotations

import numpy as np

from ..physics.arm import arm_parameter

__all__ = ["min_jerk", "smooth_sweep", "SweepProfile", "move_time"]


def min_jerk(q0: np.ndarray, q1: np.ndarray, duration: float, t: float):
    """Minimum-jerk move from `q0` to `q1`: position, velocity, acceleration at time `t`.

    Parameters
    ----------
    q0, q1 : ndarray
        Start and end, rad.
    duration : float
        Length of the move, s.
    t : float
        Time since the start, s; before 0 the move is at `q0`, after `duration` at `q1`, at rest.

    Examples
    --------
    >>> p, v, a = min_jerk(np.array([0.0]), np.array([1.0]), 2.0, 1.0)
    >>> float(p[0]), float(v[0]), float(a[0])
    (0.5, 0.9375, 0.0)
    """
    tau = min(max(t / duration, 0.0), 1.0)
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration ** 2
    if t >= duration:
        ds = dds = 0.0
    d = q1 - q0
    return q0 + s * d, ds * d, dds * d


class SweepProfile:
    """Distance, speed and acceleration of a smooth sweep at time `t` (see :func:`smooth_sweep`).

    Parameters
    ----------
    sign : float
        +1 or -1, the direction of the sweep.
    distance : float
        Its length, >= 0.
    speed : float
        Its cruising speed.
    ramp : float
        Its speed-up and slow-down time, s.
    duration : float
        Its whole duration, s.
    """

    __slots__ = ("sign", "distance", "speed", "ramp", "duration")

    def __init__(self, sign, distance, speed, ramp, duration):
        self.sign, self.distance, self.speed, self.ramp, self.duration = sign, distance, speed, ramp, duration

    def _ramp_up(self, t):
        speed, ramp = self.speed, self.ramp
        tau = t / ramp
        return (speed * ramp * (tau ** 3 - 0.5 * tau ** 4), speed * (3 * tau ** 2 - 2 * tau ** 3),
                speed / ramp * (6 * tau - 6 * tau ** 2))

    def __call__(self, t):
        """``(distance, speed, acceleration)`` at time `t` from the start."""
        speed, ramp, T = self.speed, self.ramp, self.duration
        t = min(max(t, 0.0), T)
        if t < ramp:
            p, v, a = self._ramp_up(t)
        elif t > T - ramp:
            p, v, a = self._ramp_up(T - t)
            p, a = self.distance - p, -a
        else:
            p, v, a = speed * ramp / 2 + speed * (t - ramp), speed, 0.0
        return self.sign * p, self.sign * v, self.sign * a


def smooth_sweep(distance: float, speed: float, ramp: float):
    """Profile of a sweep over `distance` at `speed` with smooth speed-up and slow-down.

    Speed follows a cubic smoothstep over `ramp` seconds at each end, so the
    acceleration is continuous.

    Parameters
    ----------
    distance : float
        Signed length of the sweep (rad, or any unit).
    speed : float
        Cruising speed (unit/s); slowed where the sweep is too short to reach it.
    ramp : float
        Time to reach the speed, and to stop from it, s.

    Returns
    -------
    tuple
        ``(duration, f)`` where ``f(t)`` (a :class:`SweepProfile`) gives
        distance, speed and acceleration at time `t`.

    Examples
    --------
    >>> T, f = smooth_sweep(1.0, 0.5, 0.2)
    >>> round(T, 6), [round(float(x), 6) + 0.0 for x in f(T)]
    (2.2, [1.0, 0.0, 0.0])
    >>> [round(float(x), 6) for x in f(1.1)]
    [0.5, 0.5, 0.0]
    """
    sign = 1.0 if distance >= 0 else -1.0
    D = abs(distance)
    if D <= speed * ramp:
        speed = D / ramp if ramp > 0 else 0.0
    T = (D / speed if speed > 0 else 0.0) + ramp
    return T, SweepProfile(sign, D, speed, ramp, T)


def move_time(arm, q_from, q_to, fraction: float = 0.5, samples: int = 41) -> float:
    """Shortest minimum-jerk move from `q_from` to `q_to` whose computed torque stays in budget.

    Along a straight joint-space path every velocity and acceleration term
    of the inverse dynamics scales as ``1 / T**2``, so one evaluation of the
    path at ``T = 1`` gives the shortest ``T`` for which no joint's torque
    exceeds ``fraction`` of its motor limit (gravity, which does not scale,
    is taken off the budget first).  A long chain needs this: straightening
    30 small curls together turns the tip through their sum, and a move timed
    by the largest joint change alone asks the base motor for several times
    its limit; a saturated motor leaves its joint unregulated and the light
    joints beyond it whip.

    Returns 0.0 when the move needs no torque at all (nothing moves), and
    ``inf`` when gravity alone takes the whole budget.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its inverse dynamics and torque limits.
    q_from, q_to : array_like, shape (n,)
        Start and end of the move, rad.
    fraction : float
        Share of each motor's torque limit the move may use.
    samples : int
        Points along the path at which the torque is evaluated.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(2)
    >>> T = move_time(arm, np.zeros(2), np.array([1.0, 0.0]))
    >>> peak = max(abs(arm.inverse_dynamics(*min_jerk(np.zeros(2), np.array([1.0, 0.0]), T, t))).max()
    ...            for t in np.linspace(0, T, 41))
    >>> round(float(peak / 2.0), 3)   # half the 2 N.m limit, reached at a sample
    0.5
    """
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    if not np.any(q_to != q_from):
        return 0.0
    budget = fraction * arm_parameter(arm, "torque_limit")
    zero = np.zeros(arm.n)
    need = 0.0
    for t in np.linspace(0.0, 1.0, samples):
        q, qd, qdd = min_jerk(q_from, q_to, 1.0, t)
        static = arm.inverse_dynamics(q, zero, zero)
        spare = budget - np.abs(static)
        if np.any(spare <= 0):
            return float("inf")
        need = max(need, float(np.max(np.abs(arm.inverse_dynamics(q, qd, qdd) - static) / spare)))
    return float(np.sqrt(need))
