"""C code and variable table of an FMU, generated from an :class:`~octocosim.physics.ode_model.OdeModel`.

CasADi's :class:`casadi.CodeGenerator` writes ``ocs_functions.c`` with the two
functions ``ocs_rhs(x, u, p) -> xdot`` and ``ocs_out(x, u, p) -> y``; octocosim
writes ``ocs_config.h`` with the sizes, value references and start values the
hand-written wrappers in ``octocosim/fmu/c/`` need.  The variable table
(:class:`FmuVariable`) is the single source of names, value references and
dependencies for both the C configuration and ``modelDescription.xml``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field

import casadi as ca

from ..native.compiled_function import inline_min_max
from ..physics.ode_model import OdeModel

__all__ = ["FmuVariable", "GeneratedCode", "SOLVER_DEFAULTS", "generate_code", "model_identifier"]

#: Defaults of the co-simulation integrator settings ``solver.rtol``,
#: ``solver.atol``, ``solver.max_step`` (0: no limit besides the
#: communication step) and ``solver.method`` (0: Dormand-Prince 5(4);
#: 1: Rosenbrock-W, for models that declare stiff states).
SOLVER_DEFAULTS = {"rtol": 1e-6, "atol": 1e-8, "max_step": 0.0, "method": 0.0}

_MAX_STEPS = 500000


@dataclass(frozen=True)
class FmuVariable:
    """One FMU variable: a model variable placed at a value reference.

    ``group`` is one of ``time``, ``state``, ``derivative``, ``input``,
    ``parameter``, ``output``, ``solver``, ``integer``; ``index`` is the
    position within its group; ``dependencies`` (for derivatives and outputs)
    and ``initial_dependencies`` list the value references the variable
    depends on, from the CasADi Jacobian sparsity.

    Parameters
    ----------
    name : str
        FMI structured name, e.g. ``q[1]`` or ``der(q[1])``.
    vr : int
        Value reference.
    group : str
        The variable's group (above).
    index : int
        Position within `group`.
    start : float or int or None
        Start value; None for time, derivatives and outputs.
    unit : str
        SI unit, ``''`` if none.
    description : str
        One line for ``modelDescription.xml``.
    dependencies : tuple of int
        Value references the variable depends on.
    initial_dependencies : tuple of int
        Value references it depends on during initialisation.
    declared : bool
        Whether ``modelDescription.xml`` lists it; the solver settings exist in the C
        configuration of every variant but are declared for co-simulation only.
    """

    name: str
    vr: int
    group: str
    index: int
    start: float | int | None
    unit: str
    description: str
    dependencies: tuple[int, ...] = ()
    initial_dependencies: tuple[int, ...] = ()
    declared: bool = True


@dataclass
class GeneratedCode:
    """The generated C sources and the variable table of one FMU variant.

    Parameters
    ----------
    functions_c : str
        ``ocs_functions.c``, the CasADi-generated model functions.
    config_h : str
        ``ocs_config.h``, sizes, value references and start values for the C wrappers.
    variables : list of FmuVariable
        The variable table, by value reference.
    token : str
        The GUID (FMI 2.0) or instantiation token (FMI 3.0): a digest of the code and the table.
    """

    functions_c: str
    config_h: str
    variables: list[FmuVariable] = field(default_factory=list)
    token: str = ""


def model_identifier(model: OdeModel, fmi_version: int, kind: str) -> str:
    """The FMI model identifier, a C identifier, e.g. ``arm_4link_fmi2_cs``.

    Parameters
    ----------
    model : OdeModel
        Its ``name`` gives the stem.
    fmi_version : {2, 3}
        FMI version.
    kind : {'cs', 'me'}
        Co-simulation or model exchange.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> model_identifier(SimpleNamespace(name="arm 4-link"), 3, "me")
    'arm_4_link_fmi3_me'
    """
    base = re.sub(r"\W+", "_", model.name).strip("_") or "model"
    if base[0].isdigit():
        base = "m_" + base
    return f"{base}_fmi{fmi_version}_{kind}"


def _as_sx(fun: ca.Function, name: str, expand: bool = True) -> ca.Function:
    """`fun` renamed to `name`, expanded to SX when possible (faster, exact sparsity) and allowed."""
    if fun.is_a("MXFunction") and not expand:
        ins = [ca.MX.sym(f"i{i}", fun.sparsity_in(i)) for i in range(fun.n_in())]
        return ca.Function(name, ins, fun.call(ins), ["x", "u", "p"], ["o"])
    if fun.is_a("MXFunction"):
        try:
            fun = fun.expand()
        except Exception:  # some MX operations have no SX form; MX code is fine too
            ins = [ca.MX.sym(f"i{i}", fun.sparsity_in(i)) for i in range(fun.n_in())]
            return ca.Function(name, ins, fun.call(ins), ["x", "u", "p"], ["o"])
    ins = [ca.SX.sym(f"i{i}", fun.sparsity_in(i)) for i in range(fun.n_in())]
    return ca.Function(name, ins, fun.call(ins), ["x", "u", "p"], ["o"])


def _stiff_jacobian(rhs: ca.Function, stiff: list[int]) -> ca.Function:
    """``ocs_jac(x, u, p)``: the columns of d(rhs)/dx at the `stiff` states, dense (a zero column if none).

    The state enters as separate symbols for the stiff states and the runs between them, so the
    derivative is taken in the stiff directions only (a Jacobian in all of x and then a selection of
    columns would cost a derivative per state).
    """
    sym = ca.SX.sym if rhs.is_a("SXFunction") else ca.MX.sym
    nx = rhs.size1_in(0)
    u, p = sym("u", rhs.size1_in(1)), sym("p", rhs.size1_in(2))
    if not stiff:
        x = sym("x", nx)
        return ca.Function("ocs_jac", [x, u, p], [ca.densify(0 * rhs(x, u, p)[:, 0])], ["x", "u", "p"], ["J"])
    pieces, stiff_syms, start = [], [], 0
    for i in sorted(stiff):
        if i > start:
            pieces.append(sym(f"x{start}", i - start))
        stiff_syms.append(sym(f"s{i}"))
        pieces.append(stiff_syms[-1])
        start = i + 1
    if start < nx:
        pieces.append(sym(f"x{start}", nx - start))
    x = ca.vertcat(*pieces)
    xdot = rhs(x, u, p)
    order = {i: k for k, i in enumerate(sorted(stiff))}
    jac = ca.densify(ca.jacobian(xdot, ca.vertcat(*[stiff_syms[order[i]] for i in stiff])))
    return ca.Function("ocs_jac", [x, u, p], [jac], ["x", "u", "p"], ["J"])


def _nominal(model: OdeModel) -> ca.Function:
    """``ocs_nominal(p)``: the states' nominal values (:attr:`OdeModel.nominal`, default 1 each), dense."""
    p = ca.SX.sym("p", len(model.parameters))
    fun = model.nominal
    if fun is None:
        value = ca.SX.ones(len(model.states), 1)
    else:
        value = (fun.expand() if fun.is_a("MXFunction") else fun)(p)
    return ca.Function("ocs_nominal", [p], [ca.densify(value)], ["p"], ["nominal"])


def _deps(fun: ca.Function, iind: int, nrows: int) -> list[list[int]]:
    """For each output row of `fun`, the columns of input `iind` it depends on."""
    if fun.size1_in(iind) == 0 or nrows == 0:
        return [[] for _ in range(nrows)]
    sp = fun.jac_sparsity(0, iind)
    rows = [[] for _ in range(nrows)]
    for r, c in zip(*sp.get_triplet()):
        rows[r].append(c)
    return rows


def _c_doubles(values) -> str:
    vals = [repr(float(v)) for v in values] or ["0.0"]
    return "{" + ", ".join(vals) + "}"


def _c_string(s: str) -> str:
    return json.dumps(s)  # a JSON string literal is a valid C string literal for ASCII text


def generate_code(model: OdeModel, fmi_version: int, kind: str) -> GeneratedCode:
    """Generate ``ocs_functions.c``, ``ocs_config.h`` and the variable table.

    Parameters
    ----------
    model : OdeModel
        The model; checked with :meth:`OdeModel.check`.
    fmi_version : {2, 3}
    kind : {'me', 'cs'}
        Model exchange or co-simulation; only co-simulation declares the
        integrator settings.

    Examples
    --------
    >>> import casadi as ca
    >>> from octocosim.physics.ode_model import OdeModel, Variable
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    >>> m = OdeModel("decay", [Variable("x", 1.0)], [Variable("u")], [Variable("k", 2.0)],
    ...              [Variable("y")], ca.Function("rhs", [x, u, p], [-p * x + u]),
    ...              ca.Function("out", [x, u, p], [2 * x]))
    >>> code = generate_code(m, 2, "cs")
    >>> [(v.name, v.vr, v.dependencies) for v in code.variables if v.group in ("derivative", "output")]
    [('der(x)', 2, (1, 3)), ('y', 5, (1,))]
    >>> "ocs_rhs" in code.functions_c and "#define OCS_NX 1" in code.config_h
    True
    """
    if fmi_version not in (2, 3) or kind not in ("me", "cs"):
        raise ValueError(f"fmi_version must be 2 or 3 and kind 'me' or 'cs', got {fmi_version!r}, {kind!r}")
    model.check()
    rhs = _as_sx(model.rhs, "ocs_rhs", model.expand)
    out = _as_sx(model.out, "ocs_out", model.expand)
    nx, nu, npar, ny = len(model.states), len(model.inputs), len(model.parameters), len(model.outputs)

    vr_x = 1
    vr_dx = vr_x + nx
    vr_u = vr_dx + nx
    vr_p = vr_u + nu
    vr_y = vr_p + npar
    vr_s = vr_y + ny
    vr_i = vr_s + len(SOLVER_DEFAULTS)
    ints = list(model.integer_parameters.items())
    vr_end = vr_i + len(ints)
    bases = (vr_x, vr_u, vr_p)

    def dep_vrs(fun, nrows, with_params):
        per_input = [_deps(fun, i, nrows) for i in range(3 if with_params else 2)]
        return [tuple(sorted(bases[i] + c for i, d in enumerate(per_input) for c in d[r])) for r in range(nrows)]

    dx_deps, dx_init = dep_vrs(rhs, nx, False), dep_vrs(rhs, nx, True)
    y_deps, y_init = dep_vrs(out, ny, False), dep_vrs(out, ny, True)

    V = FmuVariable
    table: list[FmuVariable] = [V("time", 0, "time", 0, None, "s", "simulation time")]
    for i, v in enumerate(model.states):
        table.append(V(v.name, vr_x + i, "state", i, float(v.start), v.unit, v.description or f"state {v.name}"))
    for i, v in enumerate(model.states):
        table.append(V(f"der({v.name})", vr_dx + i, "derivative", i, None, _per_second(v.unit),
                       f"time derivative of {v.name}", dx_deps[i], dx_init[i]))
    for i, v in enumerate(model.inputs):
        table.append(V(v.name, vr_u + i, "input", i, float(v.start), v.unit, v.description or f"input {v.name}"))
    for i, v in enumerate(model.parameters):
        table.append(V(v.name, vr_p + i, "parameter", i, float(v.start), v.unit,
                       v.description or f"parameter {v.name}"))
    for i, v in enumerate(model.outputs):
        table.append(V(v.name, vr_y + i, "output", i, None, v.unit, v.description or f"output {v.name}",
                       y_deps[i], y_init[i]))
    solver_doc = {
        "rtol": "relative tolerance of the embedded integrator",
        "atol": "absolute tolerance of the embedded integrator",
        "max_step": "largest integrator step (0: limited by the communication step only)",
        "method": "embedded integrator: 0 Dormand-Prince 5(4), 1 Rosenbrock-W RA34PW2 (linearly implicit in the "
                  "stiff states" + (": " + ", ".join(model.stiff_states) if model.stiff_states else "; none here")
                  + ")",
    }
    for i, (key, default) in enumerate(SOLVER_DEFAULTS.items()):
        table.append(V(f"solver.{key}", vr_s + i, "solver", i, default, "s" if key == "max_step" else "",
                       solver_doc[key], declared=kind == "cs"))
    for i, (name, value) in enumerate(ints):
        table.append(V(name, vr_i + i, "integer", i, int(value), "", f"structural constant {name}"))

    cg = ca.CodeGenerator("ocs_functions.c", {"casadi_real": "double", "casadi_int": "long long int",
                                               "prefix": "ocs_", "with_header": False})
    cg.add(rhs)
    cg.add(out)
    stiff = [model.index("states", name) for name in model.stiff_states]
    jac = (_stiff_jacobian(rhs, stiff) if model.stiff_jacobian is None
           else _as_sx(model.stiff_jacobian, "ocs_jac", model.expand))
    cg.add(jac)
    nominal = _nominal(model)
    cg.add(nominal)
    functions_c = inline_min_max(cg.dump())

    names = [""] * vr_end
    for v in table:
        names[v.vr] = v.name
    # the token identifies this exact variable table and code: a binary refuses other modelDescriptions
    from ..native.build_cache import content_hash

    digest = content_hash(functions_c, [repr(v) for v in table], str(fmi_version), kind)
    token = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[:12]}" + "}"
    cfg = [
        f"/* generated by octocosim for model {model.name} (FMI {fmi_version}, {kind}) */",
        "#ifndef OCS_CONFIG_H",
        "#define OCS_CONFIG_H",
        f"#define OCS_TOKEN {_c_string(token)}",
        f"#define OCS_IS_CS {1 if kind == 'cs' else 0}",
        f"#define OCS_NX {nx}",
        f"#define OCS_NU {nu}",
        f"#define OCS_NP {npar}",
        f"#define OCS_NY {ny}",
        f"#define OCS_NI {len(ints)}",
        f"#define OCS_VR_X {vr_x}",
        f"#define OCS_VR_DX {vr_dx}",
        f"#define OCS_VR_U {vr_u}",
        f"#define OCS_VR_P {vr_p}",
        f"#define OCS_VR_Y {vr_y}",
        f"#define OCS_VR_S {vr_s}",
        f"#define OCS_VR_I {vr_i}",
        f"#define OCS_VR_END {vr_end}",
        f"#define OCS_SZ_ARG {max(rhs.sz_arg(), out.sz_arg(), jac.sz_arg(), nominal.sz_arg(), 3)}",
        f"#define OCS_SZ_RES {max(rhs.sz_res(), out.sz_res(), jac.sz_res(), nominal.sz_res(), 1)}",
        f"#define OCS_SZ_IW {max(rhs.sz_iw(), out.sz_iw(), jac.sz_iw(), nominal.sz_iw())}",
        f"#define OCS_SZ_W {max(rhs.sz_w(), out.sz_w(), jac.sz_w(), nominal.sz_w())}",
        f"#define OCS_NS {len(stiff)}",
        "#define OCS_STIFF {" + (", ".join(str(i) for i in stiff) or "0") + "}",
        f"#define OCS_DEFAULT_METHOD {float(model.default_solver_method)!r}",
        f"#define OCS_MAX_STEPS {_MAX_STEPS}",
        f"#define OCS_DEFAULT_RTOL {SOLVER_DEFAULTS['rtol']!r}",
        f"#define OCS_DEFAULT_ATOL {SOLVER_DEFAULTS['atol']!r}",
        f"#define OCS_DEFAULT_MAX_STEP {SOLVER_DEFAULTS['max_step']!r}",
        f"#define OCS_START_X {_c_doubles(model.x0)}",
        f"#define OCS_START_U {_c_doubles(model.u0)}",
        f"#define OCS_START_P {_c_doubles(model.p0)}",
        "#define OCS_INT_VALUES {" + (", ".join(str(int(v)) for _, v in ints) or "0") + "}",
        "#define OCS_NAMES {" + ", ".join(_c_string(n) for n in names) + "}",
        "#endif",
        "",
    ]
    return GeneratedCode(functions_c, "\n".join(cfg), table, token)


def _per_second(unit: str) -> str:
    """Unit of the time derivative of a quantity in `unit`.

    Examples
    --------
    >>> [_per_second(u) for u in ("rad", "rad/s", "m", "", "kg.m/s")]
    ['rad/s', 'rad/s2', 'm/s', '1/s', 'kg.m/s2']
    """
    if not unit or unit == "1":
        return "1/s"
    if unit.endswith("/s"):
        return unit + "2"
    m = re.fullmatch(r"(.*)/s(\d+)", unit)
    if m:
        return f"{m.group(1)}/s{int(m.group(2)) + 1}"
    return unit + "/s"
