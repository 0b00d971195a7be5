"""The coupled arm-and-object model integrated monolithically, in one process, without FMUs.

This is a reference the co-simulation is measured against: the same two
:class:`~octocosim.physics.ode_model.OdeModel` objects, coupled by variable
name as the master couples their FMUs, but integrated together by a
fixed-step classical Runge-Kutta scheme (``substeps`` per communication
step) that CasADi generates as one C function.  It has the same interface
as :class:`octocosim.cosim.coupling.CoSimulation`, so a run can use either
(``simulation.mode: direct``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..physics.ode_model import rk4_steps

__all__ = ["coupled_step_function", "DirectSimulation"]


def _by_name(names_from: list[str], names_to: list[str]) -> list[int | None]:
    where = {n: i for i, n in enumerate(names_from)}
    return [where.get(n) for n in names_to]


def _object_feeds(arm_model, object_model) -> list:
    """For each object input, the arm output that feeds it, or None for a disturbance input (held at zero)."""
    from ..physics.object_model import DISTURBANCE_INPUTS

    free = {name for name, _, _ in DISTURBANCE_INPUTS}
    o_in = _by_name([v.name for v in arm_model.outputs], [v.name for v in object_model.inputs])
    missing = [v.name for v, i in zip(object_model.inputs, o_in) if i is None and v.name not in free]
    if missing:
        raise ValueError("object inputs not all provided by arm outputs: " + ", ".join(missing))
    return o_in


def coupled_step_function(arm_model, object_model, h: float, substeps: int = 4) -> ca.Function:
    """CasADi function ``(x, tau, pa, po) -> (x_next, ya, yo)`` for one step of length `h`.

    ``x`` stacks the arm's and the object's states; ``tau`` is the motor
    command held over the step; ``ya``, ``yo`` are both models' outputs at
    the end of the step.

    Parameters
    ----------
    arm_model, object_model : OdeModel
        Coupled by variable name: every object input but the disturbance (zero here) must be an
        arm output; the arm's inputs that
        no object output feeds are the motor commands ``tau_cmd[i]``, first.
    h : float
        Step, s.
    substeps : int
        Classical Runge-Kutta steps per `h`.
    """
    na, no = len(arm_model.states), len(object_model.states)
    n_cmd = sum(1 for v in arm_model.inputs if v.name.startswith("tau_cmd["))
    o_in = _object_feeds(arm_model, object_model)
    o_names = [v.name for v in object_model.outputs]
    a_in = _by_name(o_names, [v.name for v in arm_model.inputs])

    # The coupled right-hand side as one function that the Runge-Kutta stages call, so the generated
    # C holds the model once instead of 4 * substeps inlined copies.  It is MX, like the object
    # model, so the object's lazy broad phase survives code generation.
    xs = ca.MX.sym("x", na + no)
    taus = ca.MX.sym("tau", n_cmd)
    pas = ca.MX.sym("pa", len(arm_model.parameters))
    pos = ca.MX.sym("po", len(object_model.parameters))
    xa, xo = xs[:na], xs[na:]
    ya = arm_model.out(xa, ca.DM.zeros(len(arm_model.inputs)), pas)
    uo = ca.vertcat(*[0.0 if i is None else ya[i] for i in o_in])
    yo = object_model.out(xo, uo, pos)
    ua = ca.vertcat(*[taus[k] if i is None else yo[i] for k, i in enumerate(a_in)])
    xdot = ca.vertcat(arm_model.rhs(xa, ua, pas), object_model.rhs(xo, uo, pos))
    f = ca.Function("coupled_rhs", [xs, taus, pas, pos], [xdot])
    g = ca.Function("coupled_out", [xs, pas, pos], [ya, yo])

    x = ca.MX.sym("x", na + no)
    tau = ca.MX.sym("tau", n_cmd)
    pa = ca.MX.sym("pa", len(arm_model.parameters))
    po = ca.MX.sym("po", len(object_model.parameters))
    xk = rk4_steps(f, x, h, substeps, tau, pa, po)
    ya_end, yo_end = g(xk, pa, po)
    return ca.Function("coupled_step", [x, tau, pa, po], [xk, ya_end, yo_end], ["x", "tau", "pa", "po"],
                       ["x_next", "ya", "yo"])


class DirectSimulation:
    """Arm and object integrated together as one compiled CasADi step.

    Parameters
    ----------
    arm_model, object_model : OdeModel
    arm_start, object_start : dict
        Start values by name (parameters and initial states), as for the FMUs.
    h : float
        Step, s.
    substeps : int
        Runge-Kutta steps per `h`.
    """

    def __init__(self, arm_model, object_model, arm_start: dict, object_start: dict, h: float,
                 substeps: int = 4):
        from ..native.compiled_function import compile_functions

        self.arm_model, self.object_model = arm_model, object_model
        self.h = float(h)
        self.na = len(arm_model.states)
        fun = coupled_step_function(arm_model, object_model, h, substeps)
        (self._f,) = compile_functions([fun], f"coupled_{arm_model.name}_{object_model.name}_{substeps}")
        self._f.inputs[2][:] = self._values(arm_model.parameters, arm_start)
        self._f.inputs[3][:] = self._values(object_model.parameters, object_start)
        x0 = np.concatenate([self._values(arm_model.states, arm_start),
                             self._values(object_model.states, object_start)])
        self.t = 0.0
        self._set_state(x0)

    @staticmethod
    def _values(variables, start: dict) -> np.ndarray:
        return np.array([float(start.get(v.name, v.start)) for v in variables])

    def _set_state(self, x: np.ndarray) -> None:
        f = self._f
        f.inputs[0][:] = x
        f.inputs[1][:] = 0.0
        # A zero-length evaluation is not possible with a fixed step; outputs at the current state are
        # obtained by evaluating the model's output functions directly once.
        xa, xo = x[: self.na], x[self.na:]
        pa, po = f.inputs[2], f.inputs[3]
        ya = np.array(self.arm_model.out(xa, np.zeros(len(self.arm_model.inputs)), pa)).ravel()
        uo = np.array([0.0 if i is None else ya[i] for i in _object_feeds(self.arm_model, self.object_model)])
        yo = np.array(self.object_model.out(xo, uo, po)).ravel()
        self.arm_outputs = ya
        self.object_outputs = yo

    def step(self, tau_cmd: np.ndarray) -> None:
        """Advance by one step with the motor command held.

        Parameters
        ----------
        tau_cmd : array_like
            Motor commands, N.m.
        """
        f = self._f
        f.inputs[1][:] = tau_cmd
        f()
        f.inputs[0][:] = f.outputs[0]
        self.arm_outputs = f.outputs[1]
        self.object_outputs = f.outputs[2]
        self.t += self.h

    def reset_arm(self, arm_start: dict) -> None:
        """New arm parameters and state (e.g. a new base position); the object keeps its state.

        Parameters
        ----------
        arm_start : dict
            Start values by name (parameters and initial states); the arm model's defaults for the rest.
        """
        f = self._f
        f.inputs[2][:] = self._values(self.arm_model.parameters, arm_start)
        x = f.inputs[0].copy()
        x[: self.na] = self._values(self.arm_model.states, arm_start)
        self._set_state(x)
