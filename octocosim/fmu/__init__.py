"""FMUs (FMI 2.0 and 3.0, model exchange and co-simulation) generated from CasADi models.

The core is :func:`build_fmu`, ``OdeModel -> .fmu path`` (cached on disk by
content hash).  Every FMU carries C code that CasADi generated from the
model's ``rhs`` and ``out`` functions, octocosim's own FMI wrapper (no Python
and no fmpy at run time), the official FMI headers and a
``buildDescription.xml`` in ``sources/``, and a binary for this platform.
Co-simulation FMUs embed an adaptive Dormand-Prince 5(4) integrator whose
tolerances are the FMU parameters ``solver.rtol`` (default 1e-6),
``solver.atol`` (1e-8) and ``solver.max_step`` (0: no limit); it never
steps past the communication point.

:func:`export_fmu` and :func:`export_ssp` work from model files, as the
``octocosim export`` command does; :class:`FmuStepper` steps a
co-simulation FMU from Python with three foreign calls per step.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ModelFileError
from ..model import OdeModel
from .build import build_fmu, platform_dir
from .codegen import SOLVER_DEFAULTS
from .ssp import build_ssp, connections, ssp_parameter_set
from .stepper import FmuStepper

__all__ = ["build_fmu", "export_fmu", "export_ssp", "export_cli", "load_model_file", "platform_dir",
           "SOLVER_DEFAULTS", "FmuStepper", "build_ssp", "connections", "ssp_parameter_set"]


def load_model_file(path: str | os.PathLike, n_links: int | None = None) -> OdeModel:
    """The :class:`OdeModel` of an arm or an object YAML file (detected by trying both).

    Parameters
    ----------
    path : path
        ``models/arm_*.yaml`` or an object file such as ``models/square_200g.yaml``.
    n_links : int, optional
        Object files only: the number of arm links the object FMU serves
        (default 4).

    Raises
    ------
    ModelFileError
        If the file is neither, with the problems of both readings.

    Examples
    --------
    >>> from pathlib import Path
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> load_model_file(models / "arm_4link.yaml").name
    'arm_4link'
    >>> len(load_model_file(models / "square_200g.yaml", n_links=2).inputs)
    12
    """
    from ..arm import load_arm
    from ..contact import load_object, object_model

    try:
        arm = load_arm(path)
    except ModelFileError as arm_error:
        try:
            spec = load_object(path)
        except ModelFileError as obj_error:
            raise ModelFileError(
                [f"{path}: neither an arm file nor an object file"]
                + [f"as an arm: {p}" for p in arm_error.problems]
                + [f"as an object: {p}" for p in obj_error.problems]) from None
        return object_model(spec, 4 if n_links is None else int(n_links))
    if n_links is not None and n_links != len(arm.ode_model().states) // 3:
        raise ModelFileError([f"{path}: --n-links applies to object files only (this arm has its own links)"])
    return arm.ode_model()


def export_fmu(path: str | os.PathLike, fmi_version: int = 2, kind: str = "cs", out_dir: str | os.PathLike = ".",
               n_links: int | None = None) -> Path:
    """Build the FMU of a model file into `out_dir`; return the ``.fmu`` path.

    Examples
    --------
    >>> import tempfile
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> export_fmu(models / "arm_4link.yaml", 3, "me", tempfile.mkdtemp()).name
    'arm_4link_fmi3_me.fmu'
    """
    return build_fmu(load_model_file(path, n_links), int(fmi_version), kind, out_dir)


def export_ssp(arm_path: str | os.PathLike, object_path: str | os.PathLike, out_dir: str | os.PathLike = ".",
               object_pose=None) -> Path:
    """Write the SSP of an arm file coupled to an object file (sized to the arm); return its path."""
    from ..arm import load_arm
    from ..contact import load_object, object_model

    arm = load_arm(arm_path).ode_model()
    n = sum(1 for v in arm.inputs if v.name.startswith("tau_cmd["))
    obj_spec = load_object(object_path)
    return build_ssp(arm, object_model(obj_spec, n), out_dir, object_pose,
                     name=f"{arm.name}_{obj_spec.name}")


def export_cli(args) -> int:
    """``octocosim export``: write the FMU (or with ``--ssp``, the SSP) and print its path."""
    if args.ssp:
        path = export_ssp(args.model, args.ssp, args.output)
    else:
        path = export_fmu(args.model, int(args.fmi), args.kind, args.output, args.n_links)
    print(path)
    return 0
