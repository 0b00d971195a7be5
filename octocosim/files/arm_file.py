"""Arm definition files: the typed, validated description of a planar arm.

An arm file (``models/arm_*.yaml``) lists the links of a planar serial arm
with revolute joints.  Each link has a length, mass, centre-of-mass offset,
planar inertia, joint friction, a motor (first-order lag and torque limit),
joint limits and a capsule radius for contact.  Two forms are accepted:

* explicit: ``links:`` is a list with one mapping per link (``n_links`` is
  optional and, if given, must match the list length);
* compact: ``n_links: N`` and one ``link:`` mapping used for every link.

The base pose and gravity are scenario settings, not part of the arm.
Loading collects every problem and raises one :class:`ModelFileError`
whose lines name the file, the field, the value and what is allowed.

The dynamics (:mod:`octocosim.physics.arm`) are symbolic in a flat parameter vector
whose layout is given by :func:`arm_parameter_names`, so one compiled
function or FMU serves every arm with the same number of links.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..errors import ModelFileError
from .validation import bounded_number, load_yaml_model

__all__ = ["LinkSpec", "ArmSpec", "arm_parameter_names", "load_arm_spec", "LINK_FIELDS",
           "PARAMETER_UNITS"]

# Physical ranges, wide enough for any arm of modules on a table, narrow enough that the dynamics stay finite.
_Length = bounded_number(1e-3, 10.0, "m")
_Mass = bounded_number(1e-6, 1e3, "kg")
_Offset = bounded_number(0.0, 10.0, "m")
_Inertia = bounded_number(0.0, 1e3, "kg.m2", True)
_Armature = bounded_number(0.0, 1e3, "kg.m2")
_Viscous = bounded_number(0.0, 1e3, "N.m.s/rad")
_Coulomb = bounded_number(0.0, 1e3, "N.m")
_TimeConstant = bounded_number(1e-4, 10.0, "s")
_Torque = bounded_number(0.0, 1e4, "N.m", True)
_Angle = bounded_number(-10.0, 10.0, "rad")
_Radius = bounded_number(1e-4, 1.0, "m")
_Velocity = bounded_number(1e-6, 10.0, "rad/s")

#: Per-link fields in parameter-vector order, with SI unit and description.
LINK_FIELDS: dict[str, tuple[str, str]] = {
    "length": ("m", "distance between joint i and joint i+1 (or the tip)"),
    "mass": ("kg", "link mass, including its module's motor, gearbox and sensors"),
    "com": ("m", "centre-of-mass offset along the link from its joint"),
    "inertia": ("kg.m2", "planar moment of inertia about the centre of mass"),
    "armature": ("kg.m2", "reflected rotor inertia at the joint (rotor inertia x gear ratio squared)"),
    "viscous": ("N.m.s/rad", "joint viscous friction coefficient"),
    "coulomb": ("N.m", "joint Coulomb friction torque"),
    "motor_time_constant": ("s", "time constant of the motor's first-order torque lag"),
    "torque_limit": ("N.m", "motor torque saturation"),
    "q_min": ("rad", "lower joint limit"),
    "q_max": ("rad", "upper joint limit"),
    "radius": ("m", "radius of the link's contact capsule"),
}

_GLOBAL_FIELDS: dict[str, tuple[str, str]] = {
    "base.x": ("m", "base position, world x"),
    "base.y": ("m", "base position, world y"),
    "base.heading": ("rad", "base heading: world angle of link 1 when q[1] = 0"),
    "gravity.x": ("m/s2", "gravity, world x"),
    "gravity.y": ("m/s2", "gravity, world y"),
    "coulomb_velocity": ("rad/s", "regularisation velocity of tanh Coulomb friction"),
}

#: Unit and description of every parameter name stem.
PARAMETER_UNITS: dict[str, tuple[str, str]] = {**LINK_FIELDS, **_GLOBAL_FIELDS}


class LinkSpec(BaseModel):
    """One link of the arm; every field is required, finite and numeric.

    Examples
    --------
    >>> LinkSpec(length=0.1, mass=0.4, com=0.05, inertia=3e-4, viscous=0.01, coulomb=0.005,
    ...          motor_time_constant=0.02, torque_limit=2.0, q_min=-2.0, q_max=2.0, radius=0.02).mass
    0.4
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    length: _Length
    mass: _Mass
    com: _Offset
    inertia: _Inertia
    #: Optional (0 = direct drive): a geared motor's rotor spins `ratio` times faster than the
    #: joint, so it adds ``rotor_inertia * ratio**2`` to that joint's diagonal of M only.
    armature: _Armature = 0.0
    viscous: _Viscous
    coulomb: _Coulomb
    motor_time_constant: _TimeConstant
    torque_limit: _Torque
    q_min: _Angle
    q_max: _Angle
    radius: _Radius

    @field_validator("q_max")
    @classmethod
    def _limits_ordered(cls, v: float, info: pydantic.ValidationInfo) -> float:
        lo = info.data.get("q_min")
        if lo is not None and not v > lo:
            raise ValueError(f"must be greater than q_min = {lo}")
        return v


class ArmSpec(BaseModel):
    """A validated arm definition (see the module docstring for the file forms).

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> spec = example_arm(2).spec
    >>> spec.n, len(spec.parameter_vector()) == len(arm_parameter_names(2))
    (2, True)
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("arm", min_length=1, max_length=100)
    description: str = Field("", max_length=10000)
    n_links: Optional[Annotated[int, Field(strict=True, ge=1, le=200)]] = None
    coulomb_velocity: _Velocity = 0.01
    links: Optional[list[LinkSpec]] = None
    link: Optional[LinkSpec] = None

    @model_validator(mode="after")
    def _one_form(self) -> "ArmSpec":
        if self.links is not None and self.link is not None:
            raise ValueError("give either 'links' (a list) or 'n_links' with one 'link', not both")
        if self.links is None and self.link is None:
            raise ValueError("missing 'links' (a list of links) or 'n_links' with one 'link' block")
        if self.link is not None:
            if self.n_links is None:
                raise ValueError("'link' (compact form) needs 'n_links', the number of links")
            object.__setattr__(self, "links", [self.link] * self.n_links)
            object.__setattr__(self, "link", None)
        elif not self.links:
            raise ValueError("'links' is empty: an arm needs at least one link")
        elif self.n_links is not None and self.n_links != len(self.links):
            raise ValueError(f"'links' has {len(self.links)} entries but n_links = {self.n_links}")
        object.__setattr__(self, "n_links", len(self.links))
        return self

    @property
    def n(self) -> int:
        """Number of links."""
        return len(self.links)

    def link_array(self, field: str) -> np.ndarray:
        """Values of one per-link field, links 1..n, as an array.

        Parameters
        ----------
        field : str
            A key of :data:`LINK_FIELDS`, e.g. ``'length'``.
        """
        return np.array([getattr(lk, field) for lk in self.links], dtype=float)

    def parameter_vector(self, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> np.ndarray:
        """The parameter vector in the order of :func:`arm_parameter_names`.

        Parameters
        ----------
        base_pose : (x, y, heading)
            Base position (m) and heading (rad) in the world frame.
        gravity : (gx, gy)
            Gravity in the world frame, m/s^2 (zero for an arm on a table).
        """
        bx, by, bh = (float(v) for v in base_pose)
        gx, gy = (float(v) for v in gravity)
        blocks = [self.link_array(f) for f in LINK_FIELDS]
        return np.concatenate(blocks + [np.array([bx, by, bh, gx, gy, self.coulomb_velocity])])

    @property
    def total_mass(self) -> float:
        return float(self.link_array("mass").sum())


def arm_parameter_names(n: int) -> list[str]:
    """Names of the arm parameter vector for `n` links (FMI structured names, 1-based).

    Parameters
    ----------
    n : int
        Number of links.

    Examples
    --------
    >>> names = arm_parameter_names(2)
    >>> names[:3], names[-6:]
    (['length[1]', 'length[2]', 'mass[1]'], ['base.x', 'base.y', 'base.heading', 'gravity.x', 'gravity.y', 'coulomb_velocity'])
    """
    names = [f"{f}[{i}]" for f in LINK_FIELDS for i in range(1, n + 1)]
    return names + list(_GLOBAL_FIELDS)


def load_arm_spec(path: str | os.PathLike) -> ArmSpec:
    """Read and validate an arm file.

    Parameters
    ----------
    path : str or os.PathLike
        The arm file (YAML).

    Raises
    ------
    ModelFileError
        Listing every problem, one line each (file, field, value, what is allowed).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "arm.yaml"
    >>> _ = f.write_text("n_links: 2\\nlink: {length: 0.1, mass: -1}\\n")
    >>> try:
    ...     load_arm_spec(f)
    ... except ModelFileError as e:
    ...     print(e.problems[0].split(": ", 1)[1])
    link.mass: got -1: must be >= 1e-06 and <= 1000 kg
    """
    return load_yaml_model(Path(path), ArmSpec, error=ModelFileError)
