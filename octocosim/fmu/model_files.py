"""FMUs and SSPs from model files, as ``octocosim export`` writes them.

:func:`load_model_file` reads an arm or an object file into its
:class:`~octocosim.physics.ode_model.OdeModel`; :func:`export_fmu` and
:func:`export_ssp` package it (see :mod:`octocosim.fmu.packaging` and
:mod:`octocosim.fmu.ssp`).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ModelFileError
from ..physics.ode_model import OdeModel
from .packaging import build_fmu
from .ssp import build_ssp

__all__ = ["load_model_file", "export_fmu", "export_ssp", "export_cli"]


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
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> load_model_file(models / "arm_4link.yaml").name
    'arm_4link'
    >>> len(load_model_file(models / "square_200g.yaml", n_links=2).inputs)
    12
    """
    from ..physics.arm import load_arm
    from ..physics.object_model import load_object, object_model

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
    from ..physics.arm import load_arm
    from ..physics.object_model import load_object, object_model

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
