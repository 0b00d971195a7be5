"""Contact detection from the joint torques: the generalised-momentum observer.

The model-reference detector (:class:`octocosim.controller.reference_model.ReferenceModel`)
runs a free copy of the arm open-loop from the start of each sweep.  On a
long chain pressed against an object at a few links, that copy drifts: the
held joints' impedance springs are preloaded by contact forces the model
does not have, and the unbalanced springs shake the joints beyond the
contact through the inertial coupling, so those joints see errors over
threshold with nothing touching them.

The generalised-momentum observer (De Luca and Mattone, ICRA 2005) needs no
free-running copy.  With ``p = M(q) qd`` the arm obeys
``dp/dt = tau + C(q, qd)^T qd - g(q) + tau_ext``, so the residual

``r(t) = K (p(t) - p(0) - int_0^t (tau - beta(q, qd) + r) ds)``,
``beta = g - C^T qd``,

follows ``dr/dt = K (tau_ext - r)``: a first-order low-pass of the external
joint torque, computed from the measured state and the joint torque sensors
alone, without acceleration.  Its key property for Octograsp: a contact on
link k loads joints 1..k only, so the joints beyond every contact read zero
however hard the proximal links press.  ``tau`` is the torque the joint
delivers to the link (motor torque less friction), which is what the arm's
torque sensors read, so joint friction needs no model here.

``beta`` comes from the same RNEA as the feed-forward:
``C qd + g = rnea(q, qd, 0)`` and ``C + C^T = dM/dt``, so
``beta = rnea(q, qd, 0) - (dM/dt) qd`` with ``(dM/dt) qd`` the directional
derivative of ``M(q) v`` along ``qd``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["momentum_function", "MomentumObserver"]


def momentum_function(n: int):
    """``momentum(q, qd, p) -> (M(q) qd, beta(q, qd))`` as a :class:`casadi.Function`.

    Parameters
    ----------
    n : int
        Number of joints; ``p`` is the arm's parameter vector for `n` links.

    Examples
    --------
    >>> import numpy as np
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(3)
    >>> f = momentum_function(3)
    >>> q, qd = np.array([0.2, -0.4, 0.7]), np.array([0.5, 1.0, -0.3])
    >>> mom, beta = (np.array(v).ravel() for v in f(q, qd, arm.p))
    >>> bool(np.allclose(mom, arm.mass_matrix(q) @ qd))
    True
    """
    import casadi as ca

    from ..files.arm_file import arm_parameter_names
    from ..physics.rigid_body import rnea_expression, unpack_parameters

    q, qd, v = (ca.SX.sym(s, n) for s in ("q", "qd", "v"))
    p = ca.SX.sym("p", len(arm_parameter_names(n)))
    par = unpack_parameters(p, n)
    mv = rnea_expression(q, ca.SX.zeros(n), v, par, n, gravity=False)  # M(q) v
    mdot_qd = ca.substitute(ca.jtimes(mv, q, qd), v, qd)
    mom = ca.substitute(mv, v, qd)
    beta = rnea_expression(q, qd, ca.SX.zeros(n), par, n) - mdot_qd
    return ca.Function(f"arm_momentum{n}", [q, qd, p], [mom, beta], ["q", "qd", "p"], ["momentum", "beta"])


class MomentumObserver:
    """Residual estimate of the external joint torques, one update per control period.

    Parameters
    ----------
    arm : octocosim.Arm
    dt : float
        Control period, s.
    gain : float
        Observer bandwidth K, 1/s: the residual follows the external torque
        with time constant 1/K.

    Examples
    --------
    A 2-link arm at rest, gravity off, pushed at its tip by 1 N along y:
    the residual settles to the generalised force ``J^T F``.

    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(2)
    >>> obs = MomentumObserver(arm, dt=0.001, gain=200.0)
    >>> f = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.2, 0.0]])
    >>> q = np.zeros(2); qd = np.zeros(2); obs.reset(q, qd, np.zeros(2))
    >>> for _ in range(200):
    ...     qd = qd + 0.001 * arm.forward_dynamics(q, qd, np.zeros(2), f)
    ...     q = q + 0.001 * qd
    ...     r = obs.update(q, qd, np.zeros(2))
    >>> np.round(r, 2).tolist()
    [0.2, 0.1]
    """

    def __init__(self, arm, dt: float, gain: float = 100.0):
        from ..native.compiled_function import compile_functions

        self.n = n = arm.n
        self.dt = float(dt)
        self.gain = float(gain)
        (self._f,) = compile_functions([momentum_function(n)], f"arm_momentum{n}", opt="-O2" if n <= 12 else "-O1")
        self._f.inputs[2][:] = arm.p
        self._q, self._qd = self._f.inputs[:2]
        self._call = self._f.raw_call
        self._mom, self._beta = self._f.outputs
        self.r = np.zeros(n)
        self._p0 = np.zeros(n)
        self._integral = np.zeros(n)
        self._prev = np.zeros(n)
        self._started = False

    def _terms(self, q, qd, tau):
        self._q[:] = q
        self._qd[:] = qd
        if self._call():
            raise RuntimeError("arm_momentum failed")
        return self._mom.copy(), np.asarray(tau, dtype=float) - self._beta

    def reset(self, q, qd, tau) -> None:
        """Start again from the measured state (e.g. after the arm is moved), assuming no contact.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        tau : array_like, shape (n,)
            Joint torque sensors, N.m.
        """
        self._p0, self._prev = self._terms(q, qd, tau)
        self._integral[:] = 0.0
        self.r = np.zeros(self.n)
        self._started = True

    def update(self, q, qd, tau) -> np.ndarray:
        """Take one period's measurement (angles, rates, joint torque sensors); returns the residual, N.m.

        The first call after construction resets the observer instead (see :meth:`reset`).

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        tau : array_like, shape (n,)
            Joint torque sensors, N.m.
        """
        if not self._started:
            self.reset(q, qd, tau)
            return self.r
        mom, drive = self._terms(q, qd, tau)
        # Trapezoidal rule for the measured terms; the residual itself is held over the period.
        self._integral += 0.5 * self.dt * (self._prev + drive) + self.dt * self.r
        self._prev = drive
        self.r = self.gain * (mom - self._p0 - self._integral)
        return self.r
