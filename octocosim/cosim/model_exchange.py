"""Two model-exchange FMUs integrated as one ODE: the monolithic reference on FMUs.

fmpy's ``simulate_fmu`` integrates one FMU only.  :class:`ModelExchangeSimulation`
joins the states of the arm and object model-exchange FMUs into one vector
and integrates it with a single adaptive Dormand-Prince 5(4) solver whose
step size persists across communication points, so the coupling has no
communication-step error; the motor command is held over each control
period.
"""

from __future__ import annotations

import numpy as np

from ..errors import FMUError
from ..fmu.instance import FMUInstance
from .coupling import CoupledPair

__all__ = ["ModelExchangeSimulation"]


class ModelExchangeSimulation(CoupledPair):
    """Arm and object model-exchange FMUs integrated as one ODE.

    A Dormand-Prince 5(4) solver with error control (relative tolerance
    `rtol`, absolute `atol`) integrates the joint state vector of both FMUs;
    its step size carries over from one communication interval to the next.
    The motor command is held constant over each interval.

    Parameters
    ----------
    arm, obj : FMUInstance
        Model-exchange instances; the arm's first `n_cmd` inputs are the motor commands, the
        rest are fed from the object's outputs by name.
    h : float
        Communication step (the control period), s.
    n_cmd : int
        Number of motor commands.
    rtol, atol : float
        Relative and absolute tolerance of the solver's error control, per state.
    """

    _A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
          [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
          [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
          [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
    _C = [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]
    _E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int, rtol: float = 1e-6,
                 atol: float = 1e-9):
        super().__init__(arm, obj, h, n_cmd)
        self.rtol, self.atol = rtol, atol
        self.na = len(arm.md.derivatives)
        self.no = len(obj.md.derivatives)
        self._dt = h / 4
        # Per FMU: its state and derivative buffers, and where its states lie in the joint vector.
        self._parts = [(arm, np.zeros(self.na), np.zeros(self.na), slice(0, self.na)),
                       (obj, np.zeros(self.no), np.zeros(self.no), slice(self.na, None))]
        self.x = np.concatenate([self._get_states(arm), self._get_states(obj)])
        self.n_rhs = 0
        self._eval(self.t, self.x)

    def _get_states(self, inst: FMUInstance) -> np.ndarray:
        x = next(p[1] for p in self._parts if p[0] is inst)
        inst.get_continuous_states(x)
        return x.copy()

    def _eval(self, t: float, x: np.ndarray) -> np.ndarray:
        """Derivatives of the coupled ODE; leaves both FMUs' outputs current."""
        self.n_rhs += 1
        arm, obj = self.arm, self.obj
        out = np.empty_like(x)
        for inst, xb, _, sl in self._parts:
            xb[:] = x[sl]
            inst.set_time(t)
            inst.set_continuous_states(xb)
        # The arm's outputs do not depend on its inputs, so it goes first.
        arm.read_outputs()
        obj.inputs[self._o_in] = arm.outputs[self._a_out]
        obj.write_inputs()
        obj.read_outputs()
        arm.inputs[self._a_in] = obj.outputs[self._o_out]
        arm.write_inputs()
        for inst, _, db, sl in self._parts:
            inst.get_derivatives(db)
            out[sl] = db
        if not np.isfinite(out).all():
            raise FMUError(f"model exchange: non-finite derivative at t={t:.4f} s")
        return out

    def step(self, tau_cmd: np.ndarray) -> None:
        """Integrate over one communication interval with the motor command held.

        Parameters
        ----------
        tau_cmd : array_like, shape (n_cmd,)
            Motor commands, N.m.
        """
        self.arm.inputs[: self.n_cmd] = tau_cmd
        t_end = self.t + self.h
        t, x = self.t, self.x
        k0 = self._eval(t, x)
        while t < t_end - 1e-15:
            dt = min(self._dt, t_end - t)
            ks = [k0]
            for i in range(1, 7):
                xi = x + dt * sum(a * k for a, k in zip(self._A[i], ks))
                ks.append(self._eval(t + self._C[i] * dt, xi))
            x_new = x + dt * sum(b * k for b, k in zip(self._A[6], ks[:6]))
            err_vec = dt * sum(e * k for e, k in zip(self._E, ks))
            scale = self.atol + self.rtol * np.maximum(np.abs(x), np.abs(x_new))
            err = float(np.sqrt(np.mean((err_vec / scale) ** 2)))
            if err <= 1.0:
                t, x, k0 = t + dt, x_new, ks[6]
            factor = 0.9 * err ** -0.2 if err > 0 else 5.0
            self._dt = dt * min(5.0, max(0.2, factor))
            if self._dt < 1e-12:
                raise FMUError(f"model exchange: step size underflow at t={t:.6f} s")
        self.t, self.x = t_end, x
        self._eval(t_end, x)

    def reset_arm(self, start_values: dict) -> None:
        """Re-initialise the arm FMU at the current time and take its new states.

        Parameters
        ----------
        start_values : dict
            The arm FMU's start values by variable name, as for
            :meth:`octocosim.cosim.coupling.CoSimulation.reset_arm`.
        """
        self.arm.reset(start_values, self.t)
        self.x = np.concatenate([self._get_states(self.arm), self.x[self.na:]])
        self._eval(self.t, self.x)
