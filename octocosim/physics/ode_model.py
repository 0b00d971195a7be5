"""The ODE model description that links the CasADi models to the FMUs.

The arm (:mod:`octocosim.physics.arm`) and the object (:mod:`octocosim.physics.object_model`) each
describe themselves as an :class:`OdeModel`: named, documented variables and
two CasADi functions, ``rhs(x, u, p) -> xdot`` and ``out(x, u, p) -> y``.
The FMU generator (:mod:`octocosim.fmu`) and the monolithic integration
(:mod:`octocosim.cosim.monolithic`) consume nothing else, so a model is
written once and packaged many ways.  :func:`rk4_steps` is the fixed-step
integrator the compiled in-process models share.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Variable", "OdeModel", "rk4_steps"]


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an :class:`OdeModel`.

    Parameters
    ----------
    name : str
        FMI-style structured name, e.g. ``"q[1]"`` or ``"link[2].force.x"``.
    start : float
        Start value (initial state, default input, parameter value).
    unit : str
        SI unit symbol, ``""`` for dimensionless.
    description : str
        Human-readable description written into ``modelDescription.xml``.
    """

    name: str
    start: float = 0.0
    unit: str = ""
    description: str = ""


@dataclass
class OdeModel:
    """An explicit ODE with inputs, parameters and outputs.

    ``xdot = rhs(x, u, p)``, ``y = out(x, u, p)``; both are
    :class:`casadi.Function` with three dense column-vector inputs and one
    dense column-vector output, sized to match the variable lists.

    Parameters
    ----------
    name : str
        Model name; it gives the FMU's model identifier.
    states, inputs, parameters, outputs : list of Variable
        The variables, in the order of ``x``, ``u``, ``p`` and ``y``.
    rhs : casadi.Function
        ``rhs(x, u, p) -> xdot``.
    out : casadi.Function
        ``out(x, u, p) -> y``.
    description : str
        One line for ``modelDescription.xml``.
    integer_parameters : dict
        Name to value of integer constants of the model's structure, exported as constant
        integer variables of the FMU (no model uses any yet).
    expand : bool
        False if the functions hold lazy branches (``casadi.Function.conditional``) that code
        generation must keep: expanding them to SX would evaluate every branch.
    stiff_states : tuple of str
        States whose Jacobian columns the Rosenbrock-W integrator uses (those that
        hold an explicit integrator to tiny steps, e.g. velocities under stiff
        regularised friction).
    default_solver_method : int
        The co-simulation FMU's default ``solver.method`` (0 Dormand-Prince 5(4),
        1 Rosenbrock-W).
    stiff_jacobian : casadi.Function, optional
        ``J(x, u, p)``, the columns of d(rhs)/dx at `stiff_states`; an
        approximation that captures the stiffness will do (a W-method).  Default:
        exact, by automatic differentiation.
    nominal : casadi.Function, optional
        ``nominal(p)``, one positive value per state: the size of a change in
        the state that matters as much as a change of 1 in a state of nominal
        1.  The co-simulation FMU's integrators allow state ``i`` an absolute
        error of ``atol * nominal_i``, and ``GetNominalsOfContinuousStates``
        returns it.  Default: 1 for every state.

    Examples
    --------
    >>> import casadi as ca
    >>> x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    >>> m = OdeModel("decay", [Variable("x", 1.0)], [Variable("u")], [Variable("k", 2.0)],
    ...              [Variable("y")], ca.Function("rhs", [x, u, p], [-p * x + u]),
    ...              ca.Function("out", [x, u, p], [x]))
    >>> m.check()
    >>> float(m.rhs(m.x0, m.u0, m.p0))
    -2.0
    """

    name: str
    states: list[Variable]
    inputs: list[Variable]
    parameters: list[Variable]
    outputs: list[Variable]
    rhs: object
    out: object
    description: str = ""
    integer_parameters: dict[str, int] = field(default_factory=dict)
    #: False if the functions hold lazy branches (``casadi.Function.conditional``) that
    #: code generation must keep: expanding them to SX would evaluate every branch.
    expand: bool = True
    #: States whose Jacobian columns a linearly implicit integrator should use (those that
    #: make an explicit one take tiny steps, e.g. velocities under stiff regularised friction).
    stiff_states: tuple[str, ...] = ()
    #: The co-simulation FMU's default ``solver.method`` (0 Dormand-Prince 5(4), 1 Rosenbrock-W).
    default_solver_method: int = 0
    #: ``J(x, u, p)``, columns of d(rhs)/dx at `stiff_states`, for the Rosenbrock-W integrator; it
    #: is a W-method, so an approximation that captures the stiffness will do (default: exact, by AD).
    stiff_jacobian: object = None
    #: ``nominal(p)``: per state, the change that matters as much as 1 in a state of nominal 1;
    #: the embedded integrators' absolute tolerance on state i is ``atol * nominal_i`` (default: 1).
    nominal: object = None

    @property
    def x0(self) -> np.ndarray:
        return np.array([v.start for v in self.states], dtype=float)

    @property
    def u0(self) -> np.ndarray:
        return np.array([v.start for v in self.inputs], dtype=float)

    @property
    def p0(self) -> np.ndarray:
        return np.array([v.start for v in self.parameters], dtype=float)

    def index(self, kind: str, name: str) -> int:
        """Position of variable `name` in the list `kind` ('states', 'inputs', ...).

        Parameters
        ----------
        kind : {'states', 'inputs', 'parameters', 'outputs'}
            The variable list.
        name : str
            The variable's name.

        Raises
        ------
        KeyError
            If `kind` has no variable `name`.
        """
        for i, v in enumerate(getattr(self, kind)):
            if v.name == name:
                return i
        raise KeyError(f"{self.name}: no {kind[:-1]} named {name!r}")

    def check(self) -> None:
        """Raise ``ValueError`` if the functions do not match the variable lists."""
        sizes = [len(self.states), len(self.inputs), len(self.parameters)]
        for fname, fun, nout in (("rhs", self.rhs, len(self.states)), ("out", self.out, len(self.outputs))):
            if fun.n_in() != 3 or fun.n_out() != 1:
                raise ValueError(f"{self.name}.{fname}: expected 3 inputs and 1 output")
            got = [fun.size1_in(i) for i in range(3)]
            if got != sizes:
                raise ValueError(f"{self.name}.{fname}: input sizes {got}, expected {sizes}")
            if fun.size1_out(0) != nout:
                raise ValueError(f"{self.name}.{fname}: output size {fun.size1_out(0)}, expected {nout}")
        if self.nominal is not None and (self.nominal.n_in() != 1 or self.nominal.n_out() != 1
                                         or self.nominal.size1_in(0) != len(self.parameters)
                                         or self.nominal.size1_out(0) != len(self.states)):
            raise ValueError(f"{self.name}.nominal: expected p ({len(self.parameters)}) -> one value per state "
                             f"({len(self.states)})")
        names = [v.name for v in self.states + self.inputs + self.parameters + self.outputs]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"{self.name}: duplicate variable names {sorted(dup)}")


def rk4_steps(f, x, h: float, substeps: int, *args):
    """`substeps` classical Runge-Kutta steps of ``xdot = f(x, *args)`` over a time `h`.

    Works on CasADi expressions (to build one compiled step function) and
    on numpy arrays alike; `args` are held constant over the interval.

    Parameters
    ----------
    f : callable
        ``f(x, *args) -> xdot``.
    x : casadi.MX, casadi.SX or numpy.ndarray
        State at the start.
    h : float
        Length of the interval.
    substeps : int
        Number of equal Runge-Kutta steps.
    *args
        Further arguments of `f`.

    Examples
    --------
    >>> import math
    >>> x = rk4_steps(lambda x, k: -k * x, np.array([1.0]), 1.0, 10, 2.0)
    >>> abs(float(x[0]) - math.exp(-2.0)) < 1e-5
    True
    """
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(x, *args)
        k2 = f(x + dt / 2 * k1, *args)
        k3 = f(x + dt / 2 * k2, *args)
        k4 = f(x + dt * k3, *args)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
