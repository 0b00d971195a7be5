"""The coupled arm-plus-object system as an SSP 1.0 file (``.ssp``).

The archive holds both FMI 2.0 co-simulation FMUs under ``resources/``, a
``SystemStructure.ssd`` that connects them by name (arm output
``point[j].x`` to object input ``point[j].x``, object output
``f_contact[i].x`` to arm input ``f_contact[i].x``, ...; the remaining inputs,
the motor commands ``tau_cmd[i]``, are inputs of the system) and one ``.ssv``
parameter set per component with every parameter value and the object's
initial pose.  FMI 2.0 co-simulation is what :func:`fmpy.ssp.simulate_ssp`
runs; the object FMU inside the SSP has the pose as its state start values,
so the system starts right even where the parameter sets are not applied.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .._version import __version__
from ..physics.ode_model import OdeModel
from .packaging import build_fmu

__all__ = ["connections", "default_object_pose", "build_ssp", "ssp_parameter_set"]

_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


def connections(arm: OdeModel, obj: OdeModel) -> list[tuple[str, str, str, str]]:
    """``(start element, start connector, end element, end connector)`` for every matching name.

    An output of one model feeds the input of the other with the same name.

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
    """A pose beside the straight arm, clear of it: half its reach along it, a third of it aside."""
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


def _ssv(name: str, values: dict[str, float]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet {_NS} version="1.0" name={quoteattr(name)}>', "  <ssv:Parameters>"]
    for k, v in values.items():
        lines.append(f"    <ssv:Parameter name={quoteattr(k)}><ssv:Real value=\"{float(v)!r}\"/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def _connectors(model: OdeModel) -> list[str]:
    lines = []
    for kind, vs in (("input", model.inputs), ("output", model.outputs)):
        for v in vs:
            unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
            lines.append(f"          <ssd:Connector name={quoteattr(v.name)} kind=\"{kind}\"><ssc:Real{unit}/>"
                         "</ssd:Connector>")
    return lines


def build_ssp(arm: OdeModel, obj: OdeModel, out_dir: str | os.PathLike, object_pose=None,
              name: str | None = None) -> Path:
    """Write ``<name>.ssp`` with the arm and object FMI 2.0 co-simulation FMUs coupled by name.

    Parameters
    ----------
    arm, obj : OdeModel
        The arm and the object model (built for the arm's link count).
    out_dir : path
        Directory to write into; the file appears atomically.
    object_pose : (x, y, heading), optional
        Initial object pose; default :func:`default_object_pose`.
    name : str, optional
        System name, default ``<arm>_<object>``.

    Returns
    -------
    Path
        The ``.ssp`` file.
    """
    pose = tuple(object_pose) if object_pose is not None else default_object_pose(arm)
    obj = _with_pose(obj, pose)
    name = name or f"{arm.name}_{obj.name}"
    arm_fmu = build_fmu(arm, 2, "cs")
    obj_fmu = build_fmu(obj, 2, "cs")
    conns = connections(arm, obj)
    ssd = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(name)} '
           f'generationTool="octocosim {__version__}">',
           f"  <ssd:System name={quoteattr(name)} description=\"arm and object, coupled by contact\">"]
    # fmpy needs every component input connected: the free ones (motor commands) become system inputs
    fed = {(b, bc) for _, _, b, bc in conns}
    free = [(comp, v) for comp, model in (("arm", arm), ("object", obj)) for v in model.inputs
            if (comp, v.name) not in fed]
    if free:
        ssd.append("    <ssd:Connectors>")
        for _, v in free:
            unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
            ssd.append(f"      <ssd:Connector name={quoteattr(v.name)} kind=\"input\"><ssc:Real{unit}/></ssd:Connector>")
        ssd.append("    </ssd:Connectors>")
    ssd.append("    <ssd:Elements>")
    for comp, model, fmu in (("arm", arm, arm_fmu), ("object", obj, obj_fmu)):
        ssd.append(f"      <ssd:Component name=\"{comp}\" type=\"application/x-fmu-sharedlibrary\" "
                   f"source=\"resources/{fmu.name}\">")
        ssd.append("        <ssd:Connectors>")
        ssd += _connectors(model)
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
    for comp, v in free:
        ssd.append(f"      <ssd:Connection startConnector={quoteattr(v.name)} endElement=\"{comp}\" "
                   f"endConnector={quoteattr(v.name)}/>")
    ssd += ["    </ssd:Connections>", "  </ssd:System>",
            '  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>', "</ssd:SystemStructureDescription>", ""]
    arm_values = {v.name: v.start for v in arm.parameters}
    obj_values = {v.name: v.start for v in obj.parameters}
    obj_values.update({v.name: v.start for v in obj.states})

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    final = out / f"{name}.ssp"
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".ssp.part", dir=out)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", "\n".join(ssd))
            zf.write(arm_fmu, f"resources/{arm_fmu.name}")
            zf.write(obj_fmu, f"resources/{obj_fmu.name}")
            zf.writestr("resources/arm.ssv", _ssv("arm", arm_values))
            zf.writestr("resources/object.ssv", _ssv("object", obj_values))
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
