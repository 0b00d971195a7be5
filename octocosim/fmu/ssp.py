"""The coupled arm-plus-object system as an SSP 1.0 file (``.ssp``).

The archive holds both FMI 2.0 co-simulation FMUs under ``resources/``, a
``SystemStructure.ssd`` that connects them by name (arm output
``point[j].x`` to object input ``point[j].x``, object output
``f_contact[i].x`` to arm input ``f_contact[i].x``, ...) and one ``.ssv``
parameter set per component, both named :data:`PARAMETER_SET`, with every
parameter value, the commanded torques ``tau_cmd[i]`` and the object's
initial pose.

The system has no connectors of its own: libcosim and ecos accept only
connections between components.  The inputs no connection feeds, the motor
commands ``tau_cmd[i]``, are held at the values given to :func:`build_ssp`
(default 0) and are not listed as connectors (fmpy would otherwise feed them
a 0 each step).  The object FMU inside the SSP has the pose and the arm's
capsule radii as start values and the arm FMU the commanded torques, so the
system starts right even where the parameter sets are not applied.  It runs
in :func:`fmpy.ssp.simulate_ssp` (with :func:`ssp_parameter_set`), in
libcosim (``CosimExecution.from_ssp_file``) and in ecos
(``EcosSimulation(ssp_path=...)``, ``init(parameter_set=PARAMETER_SET)``).
"""

from __future__ import annotations

import dataclasses
import os
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .._version import __version__
from ..files.atomic import new_file_beside
from ..physics.ode_model import OdeModel
from .packaging import build_fmu

__all__ = ["connections", "default_object_pose", "build_ssp", "ssp_parameter_set", "PARAMETER_SET"]

#: The name of both components' parameter sets (ecos applies sets by name).
PARAMETER_SET = "initialValues"

_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


def connections(arm: OdeModel, obj: OdeModel) -> list[tuple[str, str, str, str]]:
    """``(start element, start connector, end element, end connector)`` for every matching name.

    An output of one model feeds the input of the other with the same name.

    Parameters
    ----------
    arm, obj : OdeModel
        The two models; their elements are named ``'arm'`` and ``'object'``.

    Examples
    --------
    >>> from types import SimpleNamespace as N
    >>> v = lambda *names: [N(name=n) for n in names]
    >>> arm = N(inputs=v("f_contact[1].x", "tau_cmd[1]"), outputs=v("point[0].x", "angle[1]"))
    >>> obj = N(inputs=v("point[0].x"), outputs=v("f_contact[1].x", "pose.x"))
    >>> connections(arm, obj)
    [('arm', 'point[0].x', 'object', 'point[0].x'), ('object', 'f_contact[1].x', 'arm', 'f_contact[1].x')]
    """
    out = []
    for src, src_m, dst, dst_m in (("arm", arm, "object", obj), ("object", obj, "arm", arm)):
        ins = {v.name for v in dst_m.inputs}
        out += [(src, v.name, dst, v.name) for v in src_m.outputs if v.name in ins]
    return out


def default_object_pose(arm: OdeModel) -> tuple[float, float, float]:
    """A pose beside the straight arm, clear of it: half its reach along it, a third of it aside.

    Parameters
    ----------
    arm : OdeModel
        The arm model; its chain points at its start values (base pose included) give the reach.
    """
    y = np.array(arm.out(arm.x0, arm.u0, arm.p0)).ravel()
    xs = [y[arm.index("outputs", v.name)] for v in arm.outputs if v.name.startswith("point[")]
    pts = np.array(xs).reshape(-1, 2)
    reach = float(np.max(np.linalg.norm(pts - pts[0], axis=1))) or 1.0
    return (float(pts[0, 0] + 0.5 * reach), float(pts[0, 1] + 0.3 * reach), 0.0)


def _with_pose(obj: OdeModel, pose) -> OdeModel:
    states = list(obj.states)
    for i, value in enumerate(pose):
        states[i] = dataclasses.replace(states[i], start=float(value))
    return dataclasses.replace(obj, states=states)


def _with_input_starts(model: OdeModel, values: dict[str, float]) -> OdeModel:
    """`model` with the start values of the inputs named in `values` replaced."""
    names = {v.name for v in model.inputs}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"build_ssp: {model.name} has no input {', '.join(unknown)}")
    if not values:
        return model
    inputs = [dataclasses.replace(v, start=float(values[v.name])) if v.name in values else v for v in model.inputs]
    return dataclasses.replace(model, inputs=inputs)


def _ssv(values: dict[str, float]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet {_NS} version="1.0" name={quoteattr(PARAMETER_SET)}>', "  <ssv:Parameters>"]
    for k, v in values.items():
        lines.append(f"    <ssv:Parameter name={quoteattr(k)}><ssv:Real value=\"{float(v)!r}\"/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def _connectors(model: OdeModel, inputs: set[str]) -> list[str]:
    lines = []
    for kind, vs in (("input", [v for v in model.inputs if v.name in inputs]), ("output", model.outputs)):
        for v in vs:
            unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
            lines.append(f"          <ssd:Connector name={quoteattr(v.name)} kind=\"{kind}\"><ssc:Real{unit}/>"
                         "</ssd:Connector>")
    return lines


def build_ssp(arm: OdeModel, obj: OdeModel, out_dir: str | os.PathLike, object_pose=None,
              name: str | None = None, inputs: dict[str, float] | None = None) -> Path:
    """Write ``<name>.ssp`` with the arm and object FMI 2.0 co-simulation FMUs coupled by name.

    Parameters
    ----------
    arm, obj : OdeModel
        The arm and the object model (built for the arm's link count and capsule radii).
    out_dir : path
        Directory to write into; the file appears atomically.
    object_pose : (x, y, heading), optional
        Initial object pose; default :func:`default_object_pose`.
    name : str, optional
        System name, default ``<arm>_<object>``.
    inputs : dict, optional
        Values of the arm inputs that no connection feeds, e.g.
        ``{"tau_cmd[1]": 0.3}``; they hold for the whole run (default: the
        inputs' start values, 0).

    Returns
    -------
    Path
        The ``.ssp`` file.
    """
    pose = tuple(object_pose) if object_pose is not None else default_object_pose(arm)
    obj = _with_pose(obj, pose)
    name = name or f"{arm.name}_{obj.name}"
    conns = connections(arm, obj)
    fed = {(b, bc) for _, _, b, bc in conns}
    arm = _with_input_starts(arm, dict(inputs or {}))
    arm_fmu = build_fmu(arm, 2, "cs")
    obj_fmu = build_fmu(obj, 2, "cs")
    ssd = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(name)} '
           f'generationTool="octocosim {__version__}">',
           f"  <ssd:System name={quoteattr(name)} description=\"arm and object, coupled by contact\">"]
    ssd.append("    <ssd:Elements>")
    for comp, model, fmu in (("arm", arm, arm_fmu), ("object", obj, obj_fmu)):
        ssd.append(f"      <ssd:Component name=\"{comp}\" type=\"application/x-fmu-sharedlibrary\" "
                   f"source=\"resources/{fmu.name}\">")
        ssd.append("        <ssd:Connectors>")
        ssd += _connectors(model, {bc for b, bc in fed if b == comp})
        ssd.append("        </ssd:Connectors>")
        ssd.append("        <ssd:ParameterBindings>")
        ssd.append(f"          <ssd:ParameterBinding source=\"resources/{comp}.ssv\"/>")
        ssd.append("        </ssd:ParameterBindings>")
        ssd.append("      </ssd:Component>")
    ssd.append("    </ssd:Elements>")
    ssd.append("    <ssd:Connections>")
    for a, ac, b, bc in conns:
        ssd.append(f"      <ssd:Connection startElement=\"{a}\" startConnector={quoteattr(ac)} "
                   f"endElement=\"{b}\" endConnector={quoteattr(bc)}/>")
    ssd += ["    </ssd:Connections>", "  </ssd:System>",
            '  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>', "</ssd:SystemStructureDescription>", ""]
    arm_values = {v.name: v.start for v in arm.parameters}
    obj_values = {v.name: v.start for v in obj.parameters}
    obj_values.update({v.name: v.start for v in obj.states[:len(pose)]})  # the pose (libcosim skips it: a state)
    # the inputs no connection feeds hold their values over the run
    for comp, model, values in (("arm", arm, arm_values), ("object", obj, obj_values)):
        values.update({v.name: v.start for v in model.inputs if (comp, v.name) not in fed})

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    final = out / f"{name}.ssp"
    fd, tmp = new_file_beside(final, suffix=".part")  # mode 0666 less the umask, as any output
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", "\n".join(ssd))
            zf.write(arm_fmu, f"resources/{arm_fmu.name}")
            zf.write(obj_fmu, f"resources/{obj_fmu.name}")
            zf.writestr("resources/arm.ssv", _ssv(arm_values))
            zf.writestr("resources/object.ssv", _ssv(obj_values))
        os.replace(tmp, final)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return final


def ssp_parameter_set(ssp: str | os.PathLike):
    """The SSP's component parameter sets as one fmpy ``ParameterSet`` for ``simulate_ssp``.

    fmpy's :func:`fmpy.ssp.simulate_ssp` reads the parameter bindings but
    applies only the ``parameter_set`` it is given, with names prefixed by
    the component name; this collects the bindings in that form.

    Parameters
    ----------
    ssp : str or os.PathLike
        The ``.ssp`` file.
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    merged = ParameterSet(name="octocosim")
    for comp in ssd.system.elements:
        for binding in comp.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    merged.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value))
    return merged
