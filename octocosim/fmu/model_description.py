"""``modelDescription.xml`` (FMI 2.0 and 3.0) and ``buildDescription.xml`` for octocosim's FMUs.

Written from the variable table of :func:`octocosim.fmu.c_sources.generate_code`:
states are local continuous variables with ``initial="exact"`` (so a master
sets initial joint angles or the object pose through start values),
parameters are ``causality="parameter" variability="fixed"``, and the
ModelStructure dependencies come from the CasADi Jacobian sparsity.
"""

from __future__ import annotations

import math
import re
from datetime import datetime, timezone
from xml.sax.saxutils import quoteattr

from .._version import __version__
from ..physics.ode_model import OdeModel
from .c_sources import SOLVER_DEFAULTS, FmuVariable

__all__ = ["unit_base", "model_description_xml", "build_description_xml"]

_GENERATOR = f"octocosim {__version__}"

# SI base exponents (kg, m, s, A, K, mol, cd, rad) and factor of unit symbols
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[tuple[int, ...], float]] = {
    "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0),
    "g": ((1, 0, 0, 0, 0, 0, 0, 0), 1e-3),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0),
    "mm": ((0, 1, 0, 0, 0, 0, 0, 0), 1e-3),
    "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0),
    "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0),
    "mol": ((0, 0, 0, 0, 0, 1, 0, 0), 1.0),
    "cd": ((0, 0, 0, 0, 0, 0, 1, 0), 1.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0),
    "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180),
    "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0),
    "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0),
    "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    "Hz": ((0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    "V": ((1, 2, -3, -1, 0, 0, 0, 0), 1.0),
    "1": ((0,) * 8, 1.0),
}

_QUANTITY = {
    "rad": "Angle", "rad/s": "AngularVelocity", "rad/s2": "AngularAcceleration", "N.m": "Torque",
    "N": "Force", "m": "Length", "m/s": "Velocity", "m/s2": "Acceleration", "kg": "Mass",
    "kg.m2": "MomentOfInertia", "s": "Time", "N/m": "TranslationalSpringConstant",
    "N.s/m": "TranslationalDampingConstant", "N.m/rad": "RotationalSpringConstant",
    "N.m.s/rad": "RotationalDampingConstant", "1/s": "Frequency",
}


def unit_base(unit: str) -> tuple[dict[str, int], float] | None:
    """SI base exponents and factor of a unit string like ``"N.m/rad"``, or None if unknown.

    The grammar is that of FMI/Modelica unit strings: factors joined by
    ``.``, each a symbol with an optional integer exponent, divisors after
    ``/``.

    Parameters
    ----------
    unit : str
        The unit string.

    Examples
    --------
    >>> unit_base("N.m")
    ({'kg': 1, 'm': 2, 's': -2}, 1.0)
    >>> unit_base("rad/s2")
    ({'s': -2, 'rad': 1}, 1.0)
    >>> unit_base("furlong") is None
    True
    """
    parts = unit.split("/")
    exps = [0] * 8
    factor = 1.0
    for k, part in enumerate(parts):
        sign = 1 if k == 0 else -1
        for tok in part.split("."):
            m = re.fullmatch(r"([A-Za-z]+|1)(-?\d+)?", tok)
            if not m or m.group(1) not in _SYMBOLS:
                return None
            e = int(m.group(2) or 1) * sign
            base, f = _SYMBOLS[m.group(1)]
            exps = [a + e * b for a, b in zip(exps, base)]
            factor *= f**e
    return {n: e for n, e in zip(_BASE, exps) if e}, factor


def _type_name(unit: str) -> str:
    return _QUANTITY.get(unit) or "Real_" + (re.sub(r"\W", "_", unit) or "1")


def _fmt(v: float) -> str:
    return repr(float(v))


def _attrs(**kw) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None)


def _units_and_types(variables: list[FmuVariable], fmi_version: int) -> tuple[list[str], list[str]]:
    units = sorted({v.unit for v in variables if v.unit and v.declared and v.group != "integer"})
    unit_xml, type_xml = ["  <UnitDefinitions>"], ["  <TypeDefinitions>"]
    for u in units:
        base = unit_base(u)
        unit_xml.append(f"    <Unit{_attrs(name=u)}>")
        if base is not None:
            exps, factor = base
            fac = {"factor": _fmt(factor)} if factor != 1.0 else {}
            unit_xml.append(f"      <BaseUnit{_attrs(**exps, **fac)}/>")
        unit_xml.append("    </Unit>")
        quantity = _QUANTITY.get(u)
        if fmi_version == 2:
            type_xml.append(f"    <SimpleType{_attrs(name=_type_name(u))}>")
            type_xml.append(f"      <Real{_attrs(quantity=quantity, unit=u)}/>")
            type_xml.append("    </SimpleType>")
        else:
            type_xml.append(f"    <Float64Type{_attrs(name=_type_name(u), quantity=quantity, unit=u)}/>")
    unit_xml.append("  </UnitDefinitions>")
    type_xml.append("  </TypeDefinitions>")
    if not units:
        return [], []
    return unit_xml, type_xml


def _role(v: FmuVariable) -> dict[str, str | None]:
    """causality, variability and initial of a variable."""
    if v.group == "time":
        return dict(causality="independent", variability="continuous", initial=None)
    if v.group == "state":
        return dict(causality="local", variability="continuous", initial="exact")
    if v.group == "derivative":
        return dict(causality="local", variability="continuous", initial="calculated")
    if v.group == "input":
        return dict(causality="input", variability="continuous", initial=None)
    if v.group in ("parameter", "solver"):
        return dict(causality="parameter", variability="fixed", initial="exact")
    if v.group == "output":
        return dict(causality="output", variability="continuous", initial="calculated")
    if v.group == "integer":
        return dict(causality="local", variability="constant", initial="exact")
    raise ValueError(v.group)


def model_description_xml(model: OdeModel, variables: list[FmuVariable], fmi_version: int, kind: str,
                          identifier: str, token: str, source_file: str) -> str:
    """The ``modelDescription.xml`` text of one FMU variant.

    Parameters
    ----------
    model : OdeModel
        Its name and description head the file.
    variables : list of FmuVariable
        The variable table (``generate_code(...).variables``); only the declared ones are listed.
    fmi_version : {2, 3}
        FMI version.
    kind : {'cs', 'me'}
        Co-simulation or model exchange.
    identifier : str
        The model identifier (:func:`~octocosim.fmu.c_sources.model_identifier`), the name of the
        shared library.
    token : str
        The GUID (FMI 2.0) or instantiation token (FMI 3.0).
    source_file : str
        The C file under ``sources/`` that builds the FMU (listed by FMI 2.0 only).

    Examples
    --------
    >>> import casadi as ca
    >>> from octocosim.physics.ode_model import OdeModel, Variable
    >>> from octocosim.fmu.c_sources import generate_code
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    >>> m = OdeModel("decay", [Variable("x", 1.0, "m")], [Variable("u", 0.0, "m/s")],
    ...              [Variable("k", 2.0, "1/s")], [Variable("y", unit="m")],
    ...              ca.Function("rhs", [x, u, p], [-p * x + u]), ca.Function("out", [x, u, p], [x]))
    >>> code = generate_code(m, 3, "me")
    >>> xml = model_description_xml(m, code.variables, 3, "me", "decay_fmi3_me", code.token, "fmi3_wrapper.c")
    >>> '<Output valueReference="5" dependencies="1"/>' in xml
    True
    """
    # FMI 2.0 needs no independent variable, and FMI Library rejects one without a start value
    declared = [v for v in variables if v.declared and not (fmi_version == 2 and v.group == "time")]
    unit_xml, type_xml = _units_and_types(declared, fmi_version)
    stamp = datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    head = dict(fmiVersion=f"{fmi_version}.0", modelName=model.name)
    if fmi_version == 2:
        head["guid"] = token
    else:
        head["instantiationToken"] = token
    head.update(description=model.description or f"{model.name} (generated by octocosim from a CasADi model)",
                generationTool=_GENERATOR, generationDateAndTime=stamp, variableNamingConvention="structured")
    if fmi_version == 2:
        head["numberOfEventIndicators"] = "0"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<fmiModelDescription{_attrs(**head)}>"]

    if fmi_version == 2:
        common = dict(modelIdentifier=identifier, canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                      canNotUseMemoryManagementFunctions="true")
        if kind == "me":
            lines.append(f"  <ModelExchange{_attrs(**common)}>")
        else:
            lines.append(f"  <CoSimulation{_attrs(**common, canHandleVariableCommunicationStepSize='true')}>")
        lines += ["    <SourceFiles>", f"      <File{_attrs(name=source_file)}/>", "    </SourceFiles>"]
        lines.append("  </ModelExchange>" if kind == "me" else "  </CoSimulation>")
    else:
        common = dict(modelIdentifier=identifier, canGetAndSetFMUState="true", canSerializeFMUState="true")
        if kind == "me":
            lines.append(f"  <ModelExchange{_attrs(**common)}/>")
        else:
            lines.append(f"  <CoSimulation{_attrs(**common, canHandleVariableCommunicationStepSize='true')}/>")
    lines += unit_xml + type_xml
    lines += ["  <LogCategories>",
              '    <Category name="logStatusError" description="errors: non-finite values, misuse, failed steps"/>',
              '    <Category name="logAll" description="everything"/>',
              "  </LogCategories>"]
    lines.append(f"  <DefaultExperiment{_attrs(startTime='0.0', stopTime='1.0', tolerance=_fmt(SOLVER_DEFAULTS['rtol']), stepSize='0.001')}/>")

    index = {v.vr: i + 1 for i, v in enumerate(declared)}  # FMI 2.0 refers to 1-based positions
    state_ref = {v.index: v.vr for v in declared if v.group == "state"}
    lines.append("  <ModelVariables>")
    for v in declared:
        role = _role(v)
        start = None
        if v.start is not None and role["causality"] != "independent" and role["initial"] != "calculated":
            start = str(int(v.start)) if v.group == "integer" else _fmt(v.start)
        derivative = None
        if v.group == "derivative":
            derivative = index[state_ref[v.index]] if fmi_version == 2 else state_ref[v.index]
        has_unit = bool(v.unit) and v.group != "integer"
        typed = dict(declaredType=_type_name(v.unit) if has_unit else None, unit=v.unit if has_unit else None)
        if fmi_version == 2:
            lines.append(f"    <!-- {index[v.vr]} -->")
            lines.append(f"    <ScalarVariable{_attrs(name=v.name, valueReference=v.vr, description=v.description, **role)}>")
            tag = "Integer" if v.group == "integer" else "Real"
            if tag == "Integer":
                lines.append(f"      <Integer{_attrs(start=start)}/>")
            else:
                lines.append(f"      <Real{_attrs(**typed, derivative=derivative, start=start)}/>")
            lines.append("    </ScalarVariable>")
        else:
            tag = "Int32" if v.group == "integer" else "Float64"
            extra = typed if tag == "Float64" else {}
            lines.append(f"    <{tag}{_attrs(name=v.name, valueReference=v.vr, description=v.description, **role, **extra, start=start, derivative=derivative)}/>")
    lines.append("  </ModelVariables>")

    outputs = [v for v in declared if v.group == "output"]
    derivs = [v for v in declared if v.group == "derivative"]
    # states are initial="exact": the initial unknowns are the outputs and the derivatives
    initial = sorted(outputs + derivs, key=lambda v: index[v.vr])
    lines.append("  <ModelStructure>")
    if fmi_version == 2:
        def unknown(v, deps):
            return f"      <Unknown{_attrs(index=index[v.vr], dependencies=' '.join(str(index[d]) for d in deps))}/>"
        for tag, group, key in (("Outputs", outputs, "dependencies"), ("Derivatives", derivs, "dependencies"),
                                ("InitialUnknowns", initial, "initial_dependencies")):
            if group:
                lines.append(f"    <{tag}>")
                lines += [unknown(v, getattr(v, key)) for v in group]
                lines.append(f"    </{tag}>")
    else:
        def elem(tag, v, deps):
            return f"    <{tag}{_attrs(valueReference=v.vr, dependencies=' '.join(str(d) for d in deps))}/>"
        lines += [elem("Output", v, v.dependencies) for v in outputs]
        lines += [elem("ContinuousStateDerivative", v, v.dependencies) for v in derivs]
        lines += [elem("InitialUnknown", v, v.initial_dependencies) for v in initial]
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def build_description_xml(identifier: str, source_file: str) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0 format; FMI 2.0 FMUs carry it too).

    Parameters
    ----------
    identifier : str
        The model identifier.
    source_file : str
        The one C translation unit under ``sources/``.

    Examples
    --------
    >>> "fmi2_wrapper.c" in build_description_xml("m_fmi2_cs", "fmi2_wrapper.c")
    True
    """
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f"  <BuildConfiguration{_attrs(modelIdentifier=identifier, description='one translation unit; compile with the FMI headers in sources/')}>",
        '    <SourceFileSet language="C99">',
        f"      <SourceFile{_attrs(name=source_file)}/>",
        "    </SourceFileSet>",
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ])
