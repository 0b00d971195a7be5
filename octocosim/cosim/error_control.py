"""Error-controlled co-simulation: the coupling refined inside the control period where it errs.

The fixed 1 ms coupling of :class:`~octocosim.cosim.coupling.CoSimulation`
is first order in the step: at an impact the object receives its impulse a
step before the arm feels it, and takes several per cent too much momentum.
:class:`ErrorControlledCoSimulation` keeps the arm's sampled controller at
its period (the motor command is held over it) and refines only the
coupling between the two FMUs, inside the period, where the contact needs it:

* **Free periods** (no impulse exchanged) are one Gauss-Seidel step of the
  period, exactly those of :class:`CoSimulation`, after a snapshot of both
  FMUs (get FMU state).  If the step exchanges an impulse, a contact has
  begun: both FMUs are set back to the snapshot and the period is redone
  refined.
* **Refined periods** are taken in ``n`` coupling steps of ``H / n``, each
  the *extrapolated* impulse coupling (:meth:`ErrorControlledCoSimulation._sub`):
  the object steps first, fed the arm's outputs extrapolated (first order,
  from their change over the previous step) to the middle of the step, the
  mean over the step of the linear extrapolation, since the FMU holds its
  inputs; then the arm steps under the object's mean force over that same
  step, so it receives exactly the impulse the object did (momentum is
  conserved at every step, whatever its size) and neither side lags the
  other.  The coupling error is second order in the step.
* **The error estimate** is step doubling over the period: the period in
  ``n`` steps and again, from the same snapshot, in ``2 n``; a third of
  their difference (the coupling is second order) estimates the error of
  the finer run in what the coupling exchanges: the impulse the object
  received on each link over the period, and the contact force it ends the
  period with (evaluated with the arm's outputs at the period's end, times
  the period: the impulse an error of the state would carry into the next
  one).  The finer run is kept if each is within ``tolerance`` of its own
  size (but not below a tenth of the contact's largest force times the
  period, so a contact's last grazing microseconds are not resolved without
  end); else both FMUs are set back again and the period is redone with
  twice the steps, down to ``min_step``.  The next period tries half the
  steps where the error was under an eighth of the tolerance (up to
  ``max_step``), and a contact's first period starts from the steps the last
  contact's first period needed.  The periods' errors add up over a contact,
  so its impulse is within about ``tolerance`` of the monolithic answer.  A
  period that neither exchanges an impulse nor ends in contact ends the
  refinement: the next one is a free period again.
* **Settled contacts.**  Where the coarse run of the fewest steps
  (``max_step``) was itself well within tolerance, the contact is settled:
  its periods are that one run, kept while the same links touch and the
  period's impulse follows the last two periods' in a straight line to the
  tolerance, and estimated by step doubling again at least every
  :data:`CHECK` periods.  A 30-link arm wrapped around an object spends
  half its time so.

Any co-simulation FMUs with state get/set (``canGetAndSetFMUstate``) can be
coupled so; without it the simulation warns and steps as
:class:`CoSimulation`.  Each step that may be redone is taken with
``noSetFMUStatePriorToCurrentPoint`` false.  :meth:`statistics` reports the
rejected runs, the smallest step and the estimated coupling error.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..fmu.instance import FMUInstance
from .coupling import CoSimulation

__all__ = ["ErrorControlledCoSimulation", "FLOOR", "CHECK"]

#: A contact's largest force times the period, times this, is the least size an error is measured against.
FLOOR = 0.1
#: A settled contact is estimated again by step doubling at least every this many periods.
CHECK = 32
FREE, REFINING, SETTLED = 0, 1, 2  # what the coupling is doing


def _norm(x: np.ndarray) -> float:
    """Euclidean norm, summed in order (the compiled loop sums alike, to the bit)."""
    acc = 0.0
    for v in x.tolist():
        acc += v * v
    return math.sqrt(acc)


def _fraction(err: float, size: float) -> float:
    return err / size if size > 0.0 else (0.0 if err == 0.0 else math.inf)


class ErrorControlledCoSimulation(CoSimulation):
    """Arm and object co-simulation FMUs, Gauss-Seidel at the period, refined in contact to a tolerance.

    See the module docstring for the scheme.  The interface is
    :class:`~octocosim.cosim.coupling.CoSimulation`'s.

    Parameters
    ----------
    arm, obj : FMUInstance
        Co-simulation instances, as for :class:`CoSimulation` (the object with its impulse states).
    h : float
        The control period, s: the motor command is held over it.
    n_cmd : int
        Number of motor commands, the arm's first inputs.
    order : tuple of {'arm', 'object'}
        Gauss-Seidel order of the free periods.
    tolerance : float
        Largest estimated coupling error of a refined period, relative to the impulse it exchanges.
    min_step, max_step : float, optional
        Smallest and largest coupling step in contact, s; ``h / min_step`` and ``h / max_step`` are powers
        of two (default ``h / 64`` and ``h``).
    """

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int, order=("arm", "object"),
                 tolerance: float = 0.005, min_step: float | None = None, max_step: float | None = None):
        super().__init__(arm, obj, h, n_cmd, mode="gauss-seidel", order=order, coupling="impulse")
        self.tolerance = float(tolerance)
        self.floor = FLOOR
        # the coarse run of a refined period takes n steps of h / n, its finer run 2 n: n_min <= n, 2 n <= n_max
        self.n_max = int(round(h / (h / 64 if min_step is None else min_step)))
        self.n_min = int(round(h / (h if max_step is None else max_step)))
        self.rollback = arm.can_roll_back and obj.can_roll_back
        if not self.rollback:
            warnings.warn(f"error-controlled coupling: {arm.label if not arm.can_roll_back else obj.label} cannot "
                          "get and set its FMU state; stepping at the fixed step instead", stacklevel=2)
        arm.may_redo = obj.may_redo = self.rollback
        n = self._n
        self._force, self._weight = self._parts[0], self._parts[2]
        self._f_out = np.array([obj.output_names.index(f"f_contact[{i}].{a}") for i in range(1, n + 1) for a in "xy"])
        # buffers (the compiled loop works in them too): the arm's outputs one coupling step ago, now and at the
        # snapshot; the snapshot's inputs and impulses; the impulses of the last two periods; the touching links
        self._prev = arm.outputs[self._a_out].copy()
        self._y0, self._saved_prev = self._prev.copy(), self._prev.copy()
        self._kept = (arm.inputs.copy(), obj.inputs.copy(), self._last.copy())
        self._history, self._links = np.zeros((2, 2 * n)), np.zeros(n)
        self._states = (arm.get_state(), obj.get_state()) if self.rollback else None
        self.rejected = self.refined_periods = self.settled_periods = self.substeps = 0
        self.smallest = self.h
        self.error_sum = self.impulse_sum = 0.0
        self._forget_contact()

    def _forget_contact(self) -> None:
        self._mode = FREE
        self._steps = self._steps_start = self.n_min  # steps of the coarse run: this period's, a contact's first
        self._scale = 0.0  # the contact's largest mean force, N
        self._known = self._settled_for = 0  # periods in the history; settled periods since the last estimate
        self._prev[:] = self.arm.outputs[self._a_out]
        self._h_prev = self._saved_h_prev = self.h

    def statistics(self) -> dict:
        """Periods refined and settled, coupling steps, rejected runs, smallest step (s), estimated error."""
        return {"refined_periods": self.refined_periods, "settled_periods": self.settled_periods,
                "coupling_steps": self.substeps, "rejected_steps": self.rejected, "smallest_step_s": self.smallest,
                "coupling_error_estimate": self.error_sum / self.impulse_sum if self.impulse_sum else 0.0,
                "coupling_error_estimate_ns": self.error_sum}

    # -- the snapshot at the period's start -----------------------------------------------------
    def _save(self) -> None:
        self._states = (self.arm.get_state(self._states[0]), self.obj.get_state(self._states[1]))
        for kept, now in zip(self._kept, (self.arm.inputs, self.obj.inputs, self._last)):
            kept[:] = now
        self._saved_prev[:] = self._prev
        self._saved_h_prev = self._h_prev

    def _restore(self) -> None:
        self.arm.set_state(self._states[0])
        self.obj.set_state(self._states[1])
        for kept, now in zip(self._kept, (self.arm.inputs, self.obj.inputs, self._last)):
            now[:] = kept
        self._prev[:] = self._saved_prev
        self._h_prev = self._saved_h_prev

    def _impulses(self) -> np.ndarray:
        return self.obj.outputs[self._imp]

    # -- one period -------------------------------------------------------------------------------
    def step(self, tau_cmd: np.ndarray) -> None:
        """Advance both FMUs over one control period with motor command `tau_cmd` held.

        Parameters
        ----------
        tau_cmd : array_like, shape (n_cmd,)
            Motor commands held over the period, N.m.
        """
        self.arm.inputs[: self.n_cmd] = tau_cmd
        H = self.h
        if not self.rollback:
            self._advance(H)
            self.t += H
            return
        self._save()
        coarse = None
        if self._mode == FREE:
            self._y0[:] = self.arm.outputs[self._a_out]
            before = self._impulses().copy()
            self._advance(H)
            if not np.any(self._impulses()[self._weight] - before[self._weight] > 1e-12):
                self._prev[:] = self._y0
                self._h_prev = H
                self.t += H
                return
            self._scale = _norm(self._impulses()[self._force] - before[self._force]) / H
            self._restore()
            self._steps, self._known = self._steps_start, 0
        elif self._mode == SETTLED:
            coarse = self._run(self.n_min)
            if not coarse[2] or self._smooth(*coarse):
                self._settled(coarse)
                self.t += H
                return
            self._restore()
            self._steps = self.n_min
        onset = self._mode == FREE
        self._mode = REFINING
        self.refined_periods += 1
        if not self._refine(onset, coarse):
            self._mode = FREE
            self._push_arm_to_object()
        self.t += H

    def _smooth(self, impulse, force, touching, links) -> bool:
        """A settled period keeps its one run if the same links touch and its impulse follows the last two
        periods' in a straight line, to the tolerance (and for at most CHECK periods)."""
        if self._settled_for >= CHECK or self._known < 2 or np.any(links != self._links):
            return False
        bend = _norm(impulse - 2.0 * self._history[0] + self._history[1])
        return bend <= self.tolerance * max(_norm(impulse), self.floor * self._scale * self.h)

    def _settled(self, run) -> None:
        self.settled_periods += 1
        self._settled_for += 1
        self._remember(run[0], run[3])
        if not run[2]:
            self._mode = FREE
            self._push_arm_to_object()

    def _remember(self, impulse, links) -> None:
        self._history[1] = self._history[0]
        self._history[0] = impulse
        self._links[:] = links
        self._known = min(2, self._known + 1)

    def _refine(self, onset: bool, coarse=None) -> bool:
        """Step doubling over the period until the finer run is within tolerance; False once contact is over."""
        n = self._steps
        coarse_impulse, coarse_force = (coarse or self._run(n))[:2]
        while True:
            self._restore()
            impulse, force, touching, links = self._run(2 * n)
            size_i, size_f = _norm(impulse), _norm(force)
            self._scale = max(self._scale, max(size_i, size_f) / self.h)
            floor = self.floor * self._scale * self.h
            err_i, err_f = _norm(coarse_impulse - impulse) / 3.0, _norm(coarse_force - force) / 3.0
            # the estimated errors as fractions of what the tolerance allows
            ratio = max(_fraction(err_i, max(size_i, floor)), _fraction(err_f, max(size_f, floor))) / self.tolerance
            if ratio <= 1.0 or 2 * n >= self.n_max:
                break
            self.rejected += 1
            coarse_impulse, coarse_force, n = impulse, force, 2 * n
        self.smallest = min(self.smallest, self.h / (2 * n))
        self.error_sum += max(err_i, err_f)
        self.impulse_sum += size_i
        self._remember(impulse, links)
        if onset:
            self._steps_start = n
        if 8.0 * ratio <= 1.0:
            if n == self.n_min:  # the coarse run alone is within tolerance: settled
                self._mode, self._settled_for = SETTLED, 0
            n = max(self.n_min, n // 2)
        self._steps = n
        return touching

    def _run(self, n: int):
        """The period in `n` coupling steps: the object's impulses over it, its end force (times the
        period), whether the contact went on, and which links took an impulse."""
        before = self._impulses().copy()
        h = self.h / n
        for _ in range(n):
            self._sub(h)
        # the object's outputs at the period's end, with the arm's outputs there
        self._push_arm_to_object()
        self.obj.write_inputs()
        self.obj.read_outputs()
        end = self.obj.outputs[self._f_out]
        links = self._impulses()[self._weight] - before[self._weight] > 1e-12
        touching = bool(np.any(links)) or bool(np.any(end != 0.0))
        return self._impulses()[self._force] - before[self._force], end * self.h, touching, links.astype(float)

    def _sub(self, h: float) -> None:
        """One coupling step of `h`: the object fed the arm's extrapolated outputs, then the arm its mean force."""
        arm, obj = self.arm, self.obj
        y0 = self._y0
        y0[:] = arm.outputs[self._a_out]
        obj.inputs[self._o_in] = y0 + (y0 - self._prev) * (0.5 * h / self._h_prev)
        obj.write_inputs()
        obj.do_step(h)
        self._push_object_to_arm(True, h)
        arm.write_inputs()
        arm.do_step(h)
        self._prev[:] = y0
        self._h_prev = h
        self.substeps += 1

    def release(self) -> None:
        """Free the FMU states kept for rollback (before the instances are freed)."""
        if self._states is not None:
            self.arm.free_state(self._states[0])
            self.obj.free_state(self._states[1])
            self._states = None

    def reset_arm(self, start_values: dict) -> None:
        """Re-initialise the arm at the current time and forget the contact.

        Parameters
        ----------
        start_values : dict
            The arm FMU's start values by variable name, as for :meth:`CoSimulation.reset_arm`.
        """
        super().reset_arm(start_values)
        self._forget_contact()
