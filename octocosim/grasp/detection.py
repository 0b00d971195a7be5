"""Contact detection: a detector signal per method, and the threshold test on it.

The detector sees only what the arm's own sensors give.  Each detection
method turns the measured joint angles, rates and torque sensors into one
error per joint, positive where a joint is held back in its positive
direction, behind the :class:`DetectorSignal` protocol:

* :class:`ModelSignal` (``detection.method: reference_model``, the paper's,
  Section 2.1): the free-running reference model's angles minus the
  measured angles, rad;
* :class:`ObserverSignal` (``momentum_observer``): minus the change of the
  external joint torques the generalised-momentum observer estimates since
  the sweep began, N.m.

:class:`ContactDetector` declares a contact when the sweeping joint's
error, or a distal joint's, stays over its threshold.
"""

from __future__ import annotations

from typing import Optional, Protocol

import numpy as np

__all__ = ["ContactDetector", "DetectorSignal", "ModelSignal", "ObserverSignal", "detector_signal"]


class DetectorSignal(Protocol):
    """What the control period asks of a detection method's signal.

    ``reset`` when the arm is (re)placed untouched at a measured state;
    ``measure`` once a period before the sequence, giving the errors (or
    None while there is no prediction); ``restart`` when a joint begins to
    sweep; ``advance`` after the controller, with the references of the
    period; ``recorded`` gives the trajectory's detection columns.
    """

    unit: str

    def reset(self, q, qd, tau) -> None:
        """The arm was (re)placed, untouched, at the measured state.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        """

    def measure(self, q, qd, tau) -> Optional[np.ndarray]:
        """The errors at this period, one per joint in :attr:`unit`, or None while there is no prediction.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        """

    def restart(self, q, qd, tau, controller_state) -> None:
        """A joint begins to sweep.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        controller_state : ndarray, shape (2 n,)
            The controller's torque-loop memory
            (:attr:`~octocosim.controller.impedance.JointImpedanceController.state`).
        """

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        """After the controller, with the references of the period.

        Parameters
        ----------
        q_ref, qd_ref, qdd_ref : ndarray, shape (n,)
            Reference angles (rad), rates (rad/s) and accelerations (rad/s2).
        sweeping : bool
            Whether a joint sweeps in this period.
        """

    def recorded(self, q) -> np.ndarray:
        """The trajectory's detection columns for this period, one per joint.

        Parameters
        ----------
        q : ndarray, shape (n,)
            Measured joint angles, rad.
        """


class ModelSignal:
    """The detector's errors by model reference: predicted minus measured angles (rad).

    The reference model restarts from the measured state at each sweep and
    predicts only while a joint sweeps.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm whose controlled free motion the model predicts.
    gains : octocosim.controller.impedance.ImpedanceGains
        The controller's gains.
    dt : float
        Control period, s.
    feed_forward : bool
        The controller adds the computed torque of the reference.
    localiser_gain : float, optional
        Gain (1/s) of a momentum observer run beside the model, whose external torque estimate
        localises contacts (:meth:`external_torque`); none if not given.
    """

    unit = "rad"
    column = "q_model"

    def __init__(self, arm, gains, dt: float, feed_forward: bool, localiser_gain: float | None = None):
        from ..controller.momentum_observer import MomentumObserver
        from ..controller.reference_model import ReferenceModel

        self.model = ReferenceModel(arm, gains, dt, feed_forward=feed_forward)
        self._q_model = None
        # Detection compares angles; where contacts must be localised along the links, a
        # momentum observer runs beside the model for the external torques.
        self.localiser = None if localiser_gain is None else MomentumObserver(arm, dt, localiser_gain)
        self._base = np.zeros(arm.n)

    def reset(self, q, qd, tau) -> None:
        """The arm was (re)placed, untouched, at the measured state.

        Parameters
        ----------
        q, qd, tau : ndarray, shape (n,)
            Measured angles, rates and torques (the model waits for :meth:`restart`; the
            localiser, if any, starts again here).
        """
        self._q_model = None
        if self.localiser is not None:
            self.localiser.reset(q, qd, tau)
            self._base = self.localiser.r.copy()

    def measure(self, q, qd, tau):
        """The errors at this period (None while the model has no prediction).

        Parameters
        ----------
        q : ndarray, shape (n,)
            Measured joint angles, rad.
        qd, tau : ndarray, shape (n,)
            Measured rates (rad/s) and torques (N.m), read by the localiser only.
        """
        if self.localiser is not None:
            self.localiser.update(q, qd, tau)
        return None if self._q_model is None else self._q_model - q

    def external_torque(self):
        """The change of the estimated external joint torques since the sweep began (N.m), or None.

        Only with a localiser (``localiser_gain``).
        """
        return None if self.localiser is None else self.localiser.r - self._base

    def restart(self, q, qd, tau, controller_state) -> None:
        """A sweep begins: the model takes the measured state.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        controller_state : ndarray, shape (2 n,)
            The controller's torque-loop memory, which the model's controller takes over.
        """
        self.model.sync(q, qd, tau, controller_state)
        if self.localiser is not None:
            self._base = self.localiser.r.copy()

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        """After the controller: predict the next period, only while a joint sweeps.

        Parameters
        ----------
        q_ref, qd_ref, qdd_ref : ndarray, shape (n,)
            Reference angles (rad), rates (rad/s) and accelerations (rad/s2).
        sweeping : bool
            Whether a joint sweeps in this period.
        """
        self._q_model = self.model.step(q_ref, qd_ref, qdd_ref) if sweeping else None

    def recorded(self, q) -> np.ndarray:
        """The trajectory's detection columns: the model's angles (the measured ones when idle).

        Parameters
        ----------
        q : ndarray, shape (n,)
            Measured joint angles, rad.
        """
        return q if self._q_model is None else self._q_model.copy()


class ObserverSignal:
    """The detector's errors by momentum observer (N.m).

    Minus the change of the estimated external joint torques since the
    sweep began, so contacts that were already pressing when it began do
    not count again.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm whose momentum the observer tracks.
    dt : float
        Control period, s.
    gain : float
        Observer bandwidth, 1/s.
    """

    unit = "N.m"
    column = "tau_ext"

    def __init__(self, arm, dt: float, gain: float):
        from ..controller.momentum_observer import MomentumObserver

        self.observer = MomentumObserver(arm, dt, gain)
        self._base = np.zeros(arm.n)

    def reset(self, q, qd, tau) -> None:
        """The arm was (re)placed, untouched: the observer starts again there, reading no contact.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        """
        self.observer.reset(q, qd, tau)
        self._base = self.observer.r.copy()

    def measure(self, q, qd, tau):
        """Update the observer; the errors are minus the change of its residual since the sweep began, N.m.

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured joint angles (rad) and rates (rad/s).
        tau : ndarray, shape (n,)
            Joint torque sensors, N.m.
        """
        return self._base - self.observer.update(q, qd, tau)

    def external_torque(self):
        """The change of the estimated external joint torques since the sweep began, N.m."""
        return self.observer.r - self._base

    def restart(self, q, qd, tau, controller_state) -> None:
        """A sweep begins: the errors count from the present residual.

        Parameters
        ----------
        q, qd, tau : ndarray, shape (n,)
            Measured angles, rates and torques (unused).
        controller_state : ndarray
            The controller's torque-loop memory (unused).
        """
        self._base = self.observer.r.copy()

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        """Nothing to do: the observer reads measurements only.

        Parameters
        ----------
        q_ref, qd_ref, qdd_ref : ndarray, shape (n,)
            The period's references (unused).
        sweeping : bool
            Whether a joint sweeps (unused).
        """
        pass  # the observer only reads measurements

    def recorded(self, q) -> np.ndarray:
        """The trajectory's detection columns: the observer's residual, the estimated external torques, N.m.

        Parameters
        ----------
        q : ndarray, shape (n,)
            Measured joint angles (unused).
        """
        return self.observer.r.copy()


def detector_signal(method: str, arm, gains, dt: float, feed_forward: bool, observer_gain: float,
                    localise: bool = False) -> DetectorSignal:
    """The signal of detection `method` (``'reference_model'`` or ``'momentum_observer'``).

    Parameters
    ----------
    method : {'reference_model', 'momentum_observer'}
        The scenario's ``detection.method``.
    arm : octocosim.physics.arm.Arm
        The arm.
    gains : octocosim.controller.impedance.ImpedanceGains
        The controller's gains (the reference model runs the same law).
    dt : float
        Control period, s.
    feed_forward : bool
        The controller adds the computed torque of the reference.
    observer_gain : float
        Momentum observer bandwidth, 1/s.
    localise : bool
        The external torques are wanted too (:meth:`ModelSignal.external_torque`): the model
        reference then runs a momentum observer beside it.
    """
    if method == "reference_model":
        return ModelSignal(arm, gains, dt, feed_forward, observer_gain if localise else None)
    if method == "momentum_observer":
        return ObserverSignal(arm, dt, observer_gain)
    raise ValueError(f"detection method {method!r}: expected 'reference_model' or 'momentum_observer'")


class ContactDetector:
    """The threshold test on a detector signal (paper Section 2.1).

    With the model reference, the errors are the reference model's angles
    (the controlled arm's free response) minus the measured angles; with the
    momentum observer, minus the change of the external joint torques.
    While joint j sweeps, a contact on any link it moves (j to the
    tip) holds joint j back, or bends the compliant joints beyond it, so the
    detector watches joint j's error in the direction of the sweep (a
    positive lag) and the magnitude of the errors of the joints beyond it.
    When the largest of these, each divided by its joint's threshold,
    stays above 1 for ``hold_steps`` consecutive control steps, contact is
    declared.

    Parameters
    ----------
    thresholds : array
        One threshold per joint, in the signal's unit.
    hold_steps : int
        Consecutive periods over threshold before a contact counts.

    Examples
    --------
    >>> d = ContactDetector(np.array([0.01, 0.01]), hold_steps=2)
    >>> [d.update(0, np.array([0.02, 0.0])) for _ in range(3)]
    [False, True, True]
    >>> d.reset(); d.update(0, np.array([-0.05, 0.0])), d.update(0, np.array([-0.05, 0.0]))  # ahead: no contact
    (False, False)
    >>> d.reset(); d.update(0, np.array([0.0, -0.03])), d.update(0, np.array([0.0, -0.03]))  # a distal joint bent
    (False, True)
    """

    def __init__(self, thresholds: np.ndarray, hold_steps: int = 3):
        self.thresholds = np.asarray(thresholds, dtype=float)
        self.hold_steps = int(hold_steps)
        self._count = 0
        self.level = 0.0

    def reset(self) -> None:
        """Forget the periods counted over threshold."""
        self._count = 0

    def update(self, joint: int, errors: np.ndarray) -> bool:
        """Feed all joints' errors, the moving (0-based) joint's signed so that a lag is positive.

        Parameters
        ----------
        joint : int
            The sweeping joint, 0-based.
        errors : array
            One error per joint.

        Returns
        -------
        bool
            True once contact is declared.
        """
        self.level = float(max(errors[joint] / self.thresholds[joint],
                               np.max(np.abs(errors[joint + 1:]) / self.thresholds[joint + 1:], initial=0.0)))
        if self.level > 1.0:
            self._count += 1
        else:
            self._count = 0
        return self._count >= self.hold_steps
