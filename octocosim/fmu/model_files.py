"""FMUs and SSPs from model files, as ``octocosim export`` writes them.

:func:`load_model_file` reads an arm or an object file into its
:class:`~octocosim.physics.ode_model.OdeModel`; :func:`export_fmu` and
:func:`export_ssp` package it (see :mod:`octocosim.fmu.packaging` and
:mod:`octocosim.fmu.ssp`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from ..errors import ModelFileError
from ..physics.ode_model import OdeModel
from .packaging import build_fmu
from .ssp import build_ssp

__all__ = ["load_model_file", "export_fmu", "export_ssp", "export_cli", "arm_link_radii", "DEFAULT_LINK_RADIUS"]


#: Capsule radius of the links an object FMU serves when no arm is given (m).
DEFAULT_LINK_RADIUS = 0.01


def load_model_file(path: str | os.PathLike, n_links: int | None = None,
                    link_radius: float | Sequence[float] | None = None) -> OdeModel:
    """The :class:`OdeModel` of an arm or an object YAML file (detected by trying both).

    Parameters
    ----------
    path : path
        ``models/arm_*.yaml`` or an object file such as ``models/square_200g.yaml``.
    n_links : int, optional
        Object files only: the number of arm links the object FMU serves
        (default 4).
    link_radius : float or sequence of float, optional
        Object files only: the capsule radius of the links (one value, or one
        per link), the start value of the FMU's ``link_radius[i]`` (default
        0.01 m).

    Raises
    ------
    ModelFileError
        If the file is neither, with the problems of both readings, or
        `n_links` or `link_radius` do not fit.

    Examples
    --------
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> load_model_file(models / "arm_4link.yaml").name
    'arm_4link'
    >>> len(load_model_file(models / "square_200g.yaml", n_links=2).inputs)
    15
    """
    from ..files.object_file import load_object
    from ..physics.arm import load_arm
    from ..physics.object_model import object_model

    if n_links is not None and int(n_links) < 1:
        raise ModelFileError([f"--n-links {n_links}: an object FMU serves at least 1 link"])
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
        n = 4 if n_links is None else int(n_links)
        return object_model(spec, n, _link_radii(link_radius, n))
    if n_links is not None and n_links != len(arm.ode_model().states) // 3:
        raise ModelFileError([f"{path}: --n-links applies to object files only (this arm has its own links)"])
    if link_radius is not None:
        raise ModelFileError([f"{path}: --arm and --arm-radius apply to object files only (this arm has its own radii)"])
    return arm.ode_model()


def _link_radii(link_radius, n: int) -> list[float]:
    """`link_radius` (None: 0.01 m, one value or one per link) as `n` radii; ModelFileError if it does not fit."""
    import numpy as np

    if link_radius is None:
        link_radius = DEFAULT_LINK_RADIUS
    radii = [float(r) for r in np.atleast_1d(np.asarray(link_radius, dtype=float))]
    if len(radii) == 1:
        radii *= n
    if len(radii) != n:
        raise ModelFileError([f"--arm-radius: {len(radii)} radii for {n} links"])
    if not all(np.isfinite(r) and r > 0 for r in radii):
        raise ModelFileError([f"--arm-radius {link_radius}: capsule radii must be finite and > 0"])
    return radii


def arm_link_radii(path: str | os.PathLike) -> list[float]:
    """The capsule radius of each link of an arm file, or of a scenario file's arm.

    Parameters
    ----------
    path : str or os.PathLike
        An arm file or a scenario file.

    Raises
    ------
    ModelFileError
        If the file is neither, with the problems of both readings.

    Examples
    --------
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> arm_link_radii(models / "arm_4link.yaml")
    [0.025, 0.025, 0.025, 0.025]
    """
    from ..physics.arm import arm_parameter, load_arm

    try:
        arm = load_arm(path)
    except ModelFileError as arm_error:
        from ..errors import ScenarioError
        from ..files.scenario import load_scenario

        try:
            arm = load_arm(load_scenario(path).resolve("arm"))
        except ScenarioError as sc_error:
            raise ModelFileError(
                [f"{path}: neither an arm file nor a scenario file"]
                + [f"as an arm: {p}" for p in arm_error.problems]
                + [f"as a scenario: {p}" for p in sc_error.problems]) from None
    return [float(r) for r in arm_parameter(arm, "radius")]


def export_fmu(path: str | os.PathLike, fmi_version: int = 2, kind: str = "cs", out_dir: str | os.PathLike = ".",
               n_links: int | None = None, link_radius: float | Sequence[float] | None = None) -> Path:
    """Build the FMU of a model file into `out_dir`; return the ``.fmu`` path.

    `n_links` and `link_radius` apply to object files (:func:`load_model_file`).

    Parameters
    ----------
    path : str or os.PathLike
        An arm or an object file.
    fmi_version : {2, 3}
        FMI version.
    kind : {'cs', 'me'}
        Co-simulation or model exchange.
    out_dir : str or os.PathLike
        Directory the ``.fmu`` is written into.
    n_links : int, optional
        Object files: the number of arm links served (default 4).
    link_radius : float or sequence of float, optional
        Object files: the links' capsule radii, m (default 0.01 m).

    Examples
    --------
    >>> import tempfile
    >>> models = Path(__file__).resolve().parents[2] / "models"
    >>> export_fmu(models / "arm_4link.yaml", 3, "me", tempfile.mkdtemp()).name
    'arm_4link_fmi3_me.fmu'
    """
    return build_fmu(load_model_file(path, n_links, link_radius), int(fmi_version), kind, out_dir)


def export_ssp(arm_path: str | os.PathLike, object_path: str | os.PathLike, out_dir: str | os.PathLike = ".",
               object_pose=None, inputs: dict[str, float] | None = None) -> Path:
    """Write the SSP of an arm file coupled to an object file; return its path.

    The object serves the arm's links with the arm's capsule radii.
    `inputs` holds arm inputs no connection feeds, the commanded torques
    ``tau_cmd[i]``, at the given values (default 0); see :func:`build_ssp`.

    Parameters
    ----------
    arm_path : str or os.PathLike
        The arm file.
    object_path : str or os.PathLike
        The object file.
    out_dir : str or os.PathLike
        Directory the ``.ssp`` is written into.
    object_pose : (x, y, heading), optional
        Initial object pose, m and rad; default
        :func:`~octocosim.fmu.ssp.default_object_pose`.
    inputs : dict, optional
        Arm input name to value, e.g. ``{"tau_cmd[1]": 0.3}`` (N.m).
    """
    from ..files.object_file import load_object
    from ..physics.arm import arm_parameter, load_arm
    from ..physics.object_model import object_model

    arm = load_arm(arm_path)
    arm_model = arm.ode_model()
    obj_spec = load_object(object_path)
    obj_model = object_model(obj_spec, arm.n, [float(r) for r in arm_parameter(arm, "radius")])
    return build_ssp(arm_model, obj_model, out_dir, object_pose, name=f"{arm_model.name}_{obj_spec.name}",
                     inputs=inputs)


def export_cli(args) -> int:
    """``octocosim export``: write the FMU (or with ``--ssp``, the SSP) and print its path.

    For an object file, ``--arm FILE`` (an arm or a scenario file) gives the
    link count and the capsule radii of that arm, ``--arm-radius R`` the
    radius (overriding the arm's).

    Parameters
    ----------
    args : argparse.Namespace
        ``model`` (the model file), ``fmi``, ``kind``, ``output`` (the directory), ``n_links``,
        ``ssp`` (the object file to couple the arm MODEL to, or None) and, optionally, ``arm``
        and ``arm_radius``.
    """
    n_links, radius = args.n_links, getattr(args, "arm_radius", None)
    if getattr(args, "arm", None):
        radii = arm_link_radii(args.arm)
        if n_links is not None and n_links != len(radii):
            raise ModelFileError([f"--n-links {n_links} disagrees with --arm {args.arm} ({len(radii)} links)"])
        n_links = len(radii)
        radius = radii if radius is None else radius
    if args.ssp:
        if n_links is not None or radius is not None:
            raise ModelFileError(["--ssp takes the links and radii from the arm MODEL: "
                                  "--n-links, --arm and --arm-radius do not apply"])
        path = export_ssp(args.model, args.ssp, args.output)
    else:
        path = export_fmu(args.model, int(args.fmi), args.kind, args.output, n_links, radius)
    print(path)
    return 0
