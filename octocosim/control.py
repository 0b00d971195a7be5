"""The arm's controller: feed-forward computed torque, joint-based impedance, torque PID.

The paper (Sections 2 and 5) drives each joint with a computed-torque
feed-forward from the recursive Newton-Euler dynamics, a joint-space
impedance law that yields when the joint is blocked, and a secondary PID
on the measured joint torque that rejects disturbances (friction, motor
lag).  The controller is discrete, running once per communication step as
the paper's PC did::

    tau_des = RNE(q_ref, qd_ref, qdd_ref) + K (q_ref - q) + B (qd_ref - qd)
    e       = tau_des - tau_measured
    tau_cmd = clip(tau_des + Kp e + Ki sum(e) h + Kd (e - e_prev) / h, +-limit)

The joint stiffness is chosen so that the arm, held straight, presents
``tip_stiffness`` (N/m) at its tip to a force at right angles:
``K_j = k_tip * r_j**2`` with ``r_j`` the distance from joint j to the tip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "tip_to_joint_stiffness",
    "joint_to_tip_stiffness",
    "ImpedanceGains",
    "impedance_gains",
    "JointImpedanceController",
]


def tip_to_joint_stiffness(k_tip: float, lever: float | np.ndarray) -> float | np.ndarray:
    """Joint stiffness (N.m/rad) that gives `k_tip` (N/m) at distance `lever` (m).

    A small rotation ``dq`` moves a point at distance ``r`` by ``r dq``, and a
    force ``F`` there makes a torque ``F r``, so ``K = k r**2``.

    Examples
    --------
    >>> round(tip_to_joint_stiffness(20.0, 0.1), 12)
    0.2
    >>> joint_to_tip_stiffness(tip_to_joint_stiffness(20.0, 0.4), 0.4)
    20.0
    """
    out = k_tip * np.square(lever)
    return float(out) if np.ndim(out) == 0 else out


def joint_to_tip_stiffness(k_joint: float | np.ndarray, lever: float | np.ndarray) -> float | np.ndarray:
    """Inverse of :func:`tip_to_joint_stiffness`: N.m/rad at a joint to N/m at `lever` m."""
    out = np.asarray(k_joint, dtype=float) / np.square(lever)
    return float(np.round(out, 12)) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class ImpedanceGains:
    """Per-joint impedance and torque-loop gains."""

    stiffness: np.ndarray  # N.m/rad
    damping: np.ndarray  # N.m.s/rad
    inertia: np.ndarray  # kg.m2, the straight arm's inertia seen by each joint
    torque_kp: float
    torque_ki: float
    torque_kd: float
    torque_limit: np.ndarray  # N.m


def impedance_gains(arm, tip_stiffness: float = 20.0, damping_ratio: float = 1.0,
                    torque_kp: float = 2.0, torque_ki: float = 40.0, torque_kd: float = 0.0) -> ImpedanceGains:
    """Gains of the joint-based impedance law for `arm`.

    The inertia seen by joint j is the diagonal of the straight arm's mass
    matrix (every other joint held), and ``B_j = 2 zeta sqrt(K_j I_j)``.

    Parameters
    ----------
    arm : octocosim.Arm
        Loaded arm (see :func:`octocosim.load_arm`).
    tip_stiffness : float
        N/m at the tip of the straight arm, for every joint.
    damping_ratio : float
        Damping ratio of each joint's impedance about the straight arm.
    """
    n = arm.n
    lengths = arm_parameter(arm, "length")
    lever = np.cumsum(lengths[::-1])[::-1]  # joint j to tip
    K = tip_to_joint_stiffness(tip_stiffness, lever)
    inertia = np.diag(arm.mass_matrix(np.zeros(n))).copy()
    B = 2.0 * damping_ratio * np.sqrt(K * inertia)
    return ImpedanceGains(np.asarray(K, float), B, inertia, float(torque_kp), float(torque_ki),
                          float(torque_kd), arm_parameter(arm, "torque_limit"))


def arm_parameter(arm, name: str) -> np.ndarray:
    """The per-link values of parameter `name` (e.g. ``"length"``) of `arm`."""
    from .arm import arm_parameter_names

    names = arm_parameter_names(arm.n)
    return np.array([arm.p[names.index(f"{name}[{i + 1}]")] for i in range(arm.n)], dtype=float)


class JointImpedanceController:
    """Discrete controller: feed-forward RNE + joint impedance + torque PID.

    Parameters
    ----------
    arm : octocosim.Arm
        Its compiled inverse dynamics gives the feed-forward.
    gains : ImpedanceGains
    dt : float
        Control period, s.
    feed_forward : bool
        Add the computed torque of the reference motion.
    """

    def __init__(self, arm, gains: ImpedanceGains, dt: float, feed_forward: bool = True):
        self.arm = arm
        self.gains = gains
        self.dt = float(dt)
        self.feed_forward = feed_forward
        self._zeros = np.zeros(arm.n)
        self.reset()

    def reset(self) -> None:
        """Forget the torque loop's integral and previous error."""
        self.integral = np.zeros(self.arm.n)
        self.prev_error = np.zeros(self.arm.n)
        self.tau_des = np.zeros(self.arm.n)

    def __call__(self, q, qd, tau_meas, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Motor command for one control period."""
        g = self.gains
        tau = g.stiffness * (q_ref - q) + g.damping * (qd_ref - qd)
        if self.feed_forward:
            tau = tau + self.arm.inverse_dynamics(q_ref, qd_ref, qdd_ref)
        self.tau_des = tau
        err = tau - tau_meas
        lim = g.torque_limit
        # Anti-windup: the integral alone may never ask for more than the motor has.
        if g.torque_ki > 0.0:
            self.integral = np.clip(self.integral + err * self.dt, -lim / g.torque_ki, lim / g.torque_ki)
        cmd = tau + g.torque_kp * err + g.torque_ki * self.integral
        if g.torque_kd:
            cmd = cmd + g.torque_kd * (err - self.prev_error) / self.dt
        self.prev_error = err
        return np.clip(cmd, -lim, lim)
