"""The control period, written once: sense, sequence, detector signal, controller, step.

:class:`ControlLoop` runs one period of the arm's sampled controller at a
time (as libcosim's ``execution::step`` or dm_control's ``Environment.step``
do): it reads the arm's sensors, asks the Octograsp sequence for the
references, feeds the detector's signal, computes the motor command and
steps the coupled simulation.  Everything else a run does -- calibrating
the detector, recording the trajectory and the ground truth, printing
progress, recording attempts -- is an :class:`Observer` that sees each
:class:`Period` after the controller and before the simulation steps; none
of it is code inside the loop.  Calibration and the run use the same loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, Sequence

import numpy as np

from ..grasp.sequence import Event, OctograspSequence, Phase

__all__ = ["Period", "Observer", "ControlLoop", "TimeLimit"]


class TimeLimit(Exception):
    """The simulated time reached the limit a loop was given."""


@dataclass
class Period:
    """What one control period saw and did (arrays are views of the period's buffers: copy to keep).

    Parameters
    ----------
    t : float
        Time at the start of the period, s.
    q, qd, tau : ndarray, shape (n,)
        Measured joint angles (rad), rates (rad/s) and torque sensors (N.m).
    errors : ndarray, shape (n,) or None
        The detector signal's errors, None while it has no prediction.
    q_ref, qd_ref, qdd_ref : ndarray, shape (n,)
        The sequence's references (rad, rad/s, rad/s2).
    cmd : ndarray, shape (n,)
        The motor commands, N.m.
    event : Event or None
        What the sequence reported in this period.
    phase : Phase
        What the arm is doing.
    joint : int
        The sweeping joint, 0-based, -1 if none.
    arm_outputs, object_outputs : ndarray
        Both models' output vectors at `t`.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    errors: Optional[np.ndarray]
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    cmd: np.ndarray
    event: Optional[Event]
    phase: Phase
    joint: int  # the sweeping joint, 0-based, -1 if none
    arm_outputs: np.ndarray
    object_outputs: np.ndarray


class Observer(Protocol):
    """Anything that watches the control periods (recorders, progress, scoring)."""

    def observe(self, period: Period, loop: "ControlLoop") -> None:
        """See one period, after the controller and before the simulation steps.

        Parameters
        ----------
        period : Period
            What the period saw and did.
        loop : ControlLoop
            The loop, for its sequence, signal and simulation.
        """


class ControlLoop:
    """The arm's controller closed around a coupled simulation, one period at a time.

    Parameters
    ----------
    sim : CoSimulation, ModelExchangeSimulation or DirectSimulation
        The coupled arm and object (``step(cmd)``, ``arm_outputs``,
        ``object_outputs``, ``t``).
    layout : octocosim.physics.signals.ArmLayout
        Where the sensors lie in the arm's outputs.
    controller : octocosim.controller.impedance.JointImpedanceController
        The control law of one period.
    signal : octocosim.grasp.detection.DetectorSignal
        The detection method's signal.
    sequence : octocosim.grasp.sequence.OctograspSequence
        The reference generator.
    observers : sequence of Observer
        Called in order with every :class:`Period`.
    compiled : bool
        Run the periods between events in C where the parts allow it.
    profile : bool
        Time the parts of the compiled periods (:meth:`profile`).
    """

    def __init__(self, sim, layout, controller, signal, sequence: OctograspSequence,
                 observers: Sequence[Observer] = (), compiled: bool = True, profile: bool = False):
        self.sim, self.layout, self.controller = sim, layout, controller
        self.signal, self.sequence, self.observers = signal, sequence, list(observers)
        self.compiled, self._profile = compiled, profile
        self._segments = None

    def profile(self) -> dict:
        """Seconds spent in each part of the compiled periods so far (empty if not compiled or not profiled)."""
        return self._segments.profile() if self._segments and self._profile else {}

    def sensors(self):
        """The arm's measured joint angles, rates and torques now (views)."""
        y, lay = self.sim.arm_outputs, self.layout
        return y[lay.q], y[lay.qd], y[lay.tau]

    def period(self, errors=None, measured: bool = False) -> Period:
        """Run one control period and step the simulation to the next.

        Parameters
        ----------
        errors : array or None
            The detector signal's errors of this period, when already measured.
        measured : bool
            `errors` holds this period's measurement: the signal is not asked again.
        """
        sim, seq, signal = self.sim, self.sequence, self.signal
        t = sim.t
        q, qd, tau = self.sensors()
        if not measured:
            errors = signal.measure(q, qd, tau)
        q_ref, qd_ref, qdd_ref = seq.step(t, q, errors=errors)
        if seq.event == Event.SWEEP_STARTED:
            signal.restart(q, qd, tau, self.controller.state)
        cmd = self.controller(q, qd, tau, q_ref, qd_ref, qdd_ref)
        p = Period(t, q, qd, tau, errors, q_ref, qd_ref, qdd_ref, cmd, seq.event, seq.phase, seq.moving_joint,
                   sim.arm_outputs, sim.object_outputs)
        for observer in self.observers:
            observer.observe(p, self)
        signal.advance(q_ref, qd_ref, qdd_ref, p.phase == Phase.SWEEP)
        sim.step(cmd)
        return p

    def run_until_done(self, t_max: float, limit_name: str = "the time limit") -> None:
        """Periods until the sequence is done with this base position.

        With ``compiled=True`` (the default) the periods between the
        sequence's events run in C (:mod:`octocosim.run.compiled_loop`)
        where every part of the loop allows it, bit for bit as here.

        Parameters
        ----------
        t_max : float
            Simulated time at which to stop with :class:`TimeLimit` instead.
        limit_name : str
            What `t_max` is called in the message (e.g. the scenario field).
        """
        if self.compiled:
            from .compiled_loop import compiled_segments

            if self._segments is None:
                self._segments = compiled_segments(self, self._profile) or False
            if self._segments:
                return self._segments.run_until_done(t_max, limit_name)
        while self.sequence.phase != Phase.DONE:
            if self.sim.t >= t_max:
                raise TimeLimit(f"simulated time reached {limit_name} = {t_max} s")
            self.period()
