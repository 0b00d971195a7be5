"""The ODE model description that links the CasADi models to the FMUs.

The arm (:mod:`octocosim.arm`) and the object (:mod:`octocosim.contact`) each
describe themselves as an :class:`OdeModel`: named, documented variables and
two CasADi functions, ``rhs(x, u, p) -> xdot`` and ``out(x, u, p) -> y``.
The FMU generator (:mod:`octocosim.fmu`) and the direct-integration baseline
consume nothing else, so a model is written once and packaged many ways.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Variable", "OdeModel"]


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
        """Position of variable `name` in the list `kind` ('states', 'inputs', ...)."""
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
        names = [v.name for v in self.states + self.inputs + self.parameters + self.outputs]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"{self.name}: duplicate variable names {sorted(dup)}")
