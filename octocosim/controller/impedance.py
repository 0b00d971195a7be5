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
``tip_stiffness`` (N/m) at its tip to a force at right angles, every joint
taking an equal share of the compliance.  A tip force F bends joint j by
``F r_j / K_j`` and moves the tip by ``F r_j**2 / K_j``, with ``r_j`` the
distance from joint j to the tip; the n joints act in series, so
``K_j = n * k_tip * r_j**2`` gives ``sum_j r_j**2 / K_j = 1 / k_tip``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics.arm import arm_parameter

__all__ = ["derived_tip_stiffness", 
    "tip_to_joint_stiffness",
    "joint_to_tip_stiffness",
    "joint_levers",
    "free_joint_inertia",
    "ImpedanceGains",
    "impedance_gains",
    "controller_function",
    "gain_vector",
    "JointImpedanceController",
]


def tip_to_joint_stiffness(k_tip: float, lever: float | np.ndarray) -> float | np.ndarray:
    """Joint stiffness (N.m/rad) that gives `k_tip` (N/m) at distance `lever` (m).

    A small rotation ``dq`` moves a point at distance ``r`` by ``r dq``, and a
    force ``F`` there makes a torque ``F r``, so ``K = k r**2``.

    Parameters
    ----------
    k_tip : float
        Stiffness at the point, N/m, for motion at right angles to the lever.
    lever : float or ndarray
        Distance from the joint to the point, m.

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
    """Inverse of :func:`tip_to_joint_stiffness`: N.m/rad at a joint to N/m at `lever` m.

    Parameters
    ----------
    k_joint : float or ndarray
        Joint stiffness, N.m/rad.
    lever : float or ndarray
        Distance from the joint to the point, m.
    """
    out = np.asarray(k_joint, dtype=float) / np.square(lever)
    return float(np.round(out, 12)) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class ImpedanceGains:
    """Per-joint impedance and torque-loop gains.

    Parameters
    ----------
    stiffness : ndarray, shape (n,)
        Joint stiffness K, N.m/rad.
    damping : ndarray, shape (n,)
        Joint damping B, N.m.s/rad.
    inertia : ndarray, shape (n,)
        The straight arm's inertia seen by each joint, the one `damping` is sized for, kg.m2.
    torque_kp : float
        Proportional gain of the torque loop, on the torque error (dimensionless).
    torque_ki : float
        Integral gain of the torque loop, 1/s.
    torque_kd : float
        Derivative gain of the torque loop, s.
    torque_limit : ndarray, shape (n,)
        Largest motor command, N.m.
    """

    stiffness: np.ndarray  # N.m/rad
    damping: np.ndarray  # N.m.s/rad
    inertia: np.ndarray  # kg.m2, the straight arm's inertia seen by each joint
    torque_kp: float
    torque_ki: float
    torque_kd: float
    torque_limit: np.ndarray  # N.m


def joint_levers(arm) -> np.ndarray:
    """Distance from each joint to the tip of the straight arm, m.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its link lengths.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> joint_levers(example_arm(3)).round(3).tolist()
    [0.3, 0.2, 0.1]
    """
    return np.cumsum(arm_parameter(arm, "length")[::-1])[::-1]


def free_joint_inertia(arm) -> np.ndarray:
    """``1 / (M^-1)_jj`` of the straight arm: the inertia each joint moves with the others free, kg.m2.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its mass matrix at ``q = 0``.
    """
    return 1.0 / np.diag(np.linalg.inv(arm.mass_matrix(np.zeros(arm.n))))


def impedance_gains(arm, tip_stiffness: float = 20.0, damping_ratio: float = 1.0,
                    torque_kp: float = 10.0, torque_ki: float = 1000.0, torque_kd: float = 0.0,
                    damping_inertia: str = "held") -> ImpedanceGains:
    """Gains of the joint-based impedance law for `arm`.

    ``K_j = n k_tip r_j**2`` (the module docstring says why) and
    ``B_j = 2 zeta sqrt(K_j I_j)``, with ``I_j`` the inertia joint j sees in
    the straight arm.

    Parameters
    ----------
    arm : octocosim.Arm
        Loaded arm (see :func:`octocosim.load_arm`).
    tip_stiffness : float
        N/m at the tip of the straight arm, for every joint.
    damping_ratio : float
        Damping ratio of each joint's impedance about the straight arm.
    torque_kp : float
        Proportional gain of the torque loop (dimensionless).
    torque_ki : float
        Integral gain of the torque loop, 1/s.
    torque_kd : float
        Derivative gain of the torque loop, s.
    damping_inertia : {'held', 'free'}
        ``'held'``: the diagonal of the mass matrix, the inertia joint j moves
        when every other joint is held.  ``'free'``: ``1 / (M^-1)_jj``, the
        far smaller inertia it moves when the others are free, as they are
        at the high frequencies a discrete controller must not excite.  Long
        chains of light links need ``'free'`` to be stable at a 1 ms control
        step (30 links of 50 g: ``'held'`` puts discrete closed-loop poles
        far outside the unit circle); short heavy arms are better damped
        with ``'held'``.
    """
    K = arm.n * tip_to_joint_stiffness(tip_stiffness, joint_levers(arm))
    if damping_inertia == "held":
        inertia = np.diag(arm.mass_matrix(np.zeros(arm.n))).copy()
    elif damping_inertia == "free":
        inertia = free_joint_inertia(arm)
    else:
        raise ValueError(f"damping_inertia={damping_inertia!r}: expected 'held' or 'free'")
    B = 2.0 * damping_ratio * np.sqrt(K * inertia)
    return ImpedanceGains(np.asarray(K, float), B, inertia, float(torque_kp), float(torque_ki),
                          float(torque_kd), arm_parameter(arm, "torque_limit"))


def derived_tip_stiffness(arm, natural_frequency: float = 12.0) -> float:
    """The tip stiffness that puts the straight arm's base joint at `natural_frequency`, N/m.

    With ``K_1 = n k_tip R**2`` (``R`` the straight arm's length) and ``I_1``
    the inertia the base joint moves with every other joint held,
    ``w_1 = sqrt(K_1 / I_1)``, so ``k_tip = w_1**2 I_1 / (n R**2)``.  The
    paper's 4-link arm at 20 N/m and the 30-link arm at 2 N/m both sit at
    11-12.5 rad/s: 12 rad/s keeps the joints compliant and the discrete
    loop at 1 ms far from its limits.

    Parameters
    ----------
    arm : octocosim.Arm
        The arm.
    natural_frequency : float
        The base joint's natural frequency, rad/s.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> round(derived_tip_stiffness(example_arm(4)), 1)
    20.1
    """
    inertia = float(arm.mass_matrix(np.zeros(arm.n))[0, 0])
    reach = float(np.sum(arm_parameter(arm, "length")))
    return natural_frequency ** 2 * inertia / (arm.n * reach ** 2)


def controller_function(arm):
    """The control law of one period as a CasADi function, for code generation.

    ``ctrl(q, qd, tau_meas, q_ref, qd_ref, qdd_ref, state, gains, p) -> (tau_cmd, state_next, tau_des)``
    where ``state = [integral(e) (n), e_prev (n)]``, ``gains = [K (n), B (n),
    limit (n), kp, ki, kd, dt, feed_forward]`` and ``p`` is the arm's parameter
    vector.  Gains are inputs, so changing them needs no new compilation.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its number of joints and its recursive Newton-Euler function (the feed-forward).
    """
    import casadi as ca

    n = arm.n
    sym = ca.SX.sym
    q, qd, tm, qr, qdr, qddr = (sym(k, n) for k in ("q", "qd", "tau_meas", "q_ref", "qd_ref", "qdd_ref"))
    st = sym("state", 2 * n)
    g = sym("gains", 3 * n + 5)
    p = sym("p", len(arm.p))
    K, B, lim = g[:n], g[n:2 * n], g[2 * n:3 * n]
    kp, ki, kd, dt, ff = (g[3 * n + k] for k in range(5))
    tau = K * (qr - q) + B * (qdr - qd) + ff * arm.functions.rnea(qr, qdr, qddr, p, ca.SX.zeros(n, 4))
    err = tau - tm
    # Anti-windup: the integral alone may never ask for more than the motor has.
    wind = lim / ca.fmax(ki, 1e-12)
    integ = ca.fmin(ca.fmax(st[:n] + err * dt, -wind), wind)
    cmd = tau + kp * err + ki * integ + kd * (err - st[n:]) / dt
    cmd = ca.fmin(ca.fmax(cmd, -lim), lim)
    return ca.Function("impedance_control", [q, qd, tm, qr, qdr, qddr, st, g, p],
                       [cmd, ca.vertcat(integ, err), tau],
                       ["q", "qd", "tau_meas", "q_ref", "qd_ref", "qdd_ref", "state", "gains", "p"],
                       ["tau_cmd", "state_next", "tau_des"])


def gain_vector(gains: ImpedanceGains, dt: float, feed_forward: bool) -> np.ndarray:
    """The ``gains`` argument of :func:`controller_function`: ``[K, B, limit, kp, ki, kd, dt, feed_forward]``.

    Parameters
    ----------
    gains : ImpedanceGains
        Per-joint gains.
    dt : float
        Control period, s.
    feed_forward : bool
        Add the computed torque of the reference.
    """
    return np.concatenate([gains.stiffness, gains.damping, gains.torque_limit,
                           [gains.torque_kp, gains.torque_ki, gains.torque_kd, dt, 1.0 if feed_forward else 0.0]])


class JointImpedanceController:
    """Discrete controller: feed-forward RNE + joint impedance + torque PID.

    The law (:func:`controller_function`) runs as generated C, one foreign
    call per period.

    Parameters
    ----------
    arm : octocosim.Arm
        Its recursive Newton-Euler dynamics give the feed-forward.
    gains : ImpedanceGains
    dt : float
        Control period, s.
    feed_forward : bool
        Add the computed torque of the reference motion.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(2)
    >>> ctrl = JointImpedanceController(arm, impedance_gains(arm), 0.001)
    >>> z = np.zeros(2)
    >>> ctrl(z, z, z, np.array([0.01, 0.0]), z, z).round(4).tolist()   # K e (1 + kp + ki dt), K = 2 k r**2
    [0.192, 0.0]
    """

    def __init__(self, arm, gains: ImpedanceGains, dt: float, feed_forward: bool = True):
        from ..native.compiled_function import compile_functions

        self.arm = arm
        self.gains = gains
        self.dt = float(dt)
        self.feed_forward = feed_forward
        (self._f,) = compile_functions([controller_function(arm)], f"impedance_control{arm.n}")
        ins = self._f.inputs
        self._q, self._qd, self._tm, self._qr, self._qdr, self._qddr, self._state = ins[:7]
        ins[7][:] = gain_vector(gains, dt, feed_forward)
        ins[8][:] = arm.p
        self._call = self._f.raw_call
        self._out_cmd, self._out_state, self._out_tau = self._f.outputs
        self.reset()

    def reset(self) -> None:
        """Forget the torque loop's integral and previous error."""
        self._state[:] = 0.0

    def set_gains(self, gains: ImpedanceGains) -> None:
        """Use `gains` from the next period on (the compiled law takes them as an input).

        Parameters
        ----------
        gains : ImpedanceGains
            The new gains.
        """
        self.gains = gains
        self._f.inputs[7][:] = gain_vector(gains, self.dt, self.feed_forward)

    @property
    def tau_des(self) -> np.ndarray:
        """Desired joint torque of the last period (feed-forward plus impedance)."""
        return self._out_tau

    @property
    def integral(self) -> np.ndarray:
        return self._state[: self.arm.n]

    @property
    def state(self) -> np.ndarray:
        """The torque loop's memory: integral of the error, then the previous error."""
        return self._state

    def __call__(self, q, qd, tau_meas, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Motor command for one control period."""
        self._q[:] = q
        self._qd[:] = qd
        self._tm[:] = tau_meas
        self._qr[:] = q_ref
        self._qdr[:] = qd_ref
        self._qddr[:] = qdd_ref
        if self._call():
            raise RuntimeError("impedance_control failed")
        self._state[:] = self._out_state
        return self._out_cmd
