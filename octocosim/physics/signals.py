"""Named signal layouts: where each arm and object signal lies in a model's output vector.

The arm and object models (and their FMUs) exchange flat vectors of named
variables (``angle[1]``, ``point[0].x``, ``f_contact[3].y``, ...).  The rest of
the code asks for signals by meaning -- joint angles, chain points, contact
forces -- through a layout built once from the model's own variable names,
so no other module slices a vector by position.  Each field of a layout is
a slice into the output vector (a view, no copy), and the ``*_of`` methods
give the signal shaped as it is used (chain points as ``(n + 1, 2)``).

Examples
--------
>>> from octocosim.physics.arm import example_arm
>>> lay = ArmLayout.of(example_arm(2).ode_model())
>>> lay.n, lay.q, lay.points
(2, slice(0, 2, None), slice(6, 12, None))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["ArmLayout", "ObjectLayout", "block"]


def block(names: Sequence[str], wanted: Sequence[str]) -> slice:
    """The slice of `names` that holds exactly `wanted`, in order (they must be consecutive).

    Parameters
    ----------
    names : sequence of str
        A model's variable names, in vector order.
    wanted : sequence of str
        The names of one signal, in the order the signal uses.

    Raises
    ------
    KeyError
        If a name is missing or the names are not consecutive in order.

    Examples
    --------
    >>> block(["a", "x[1]", "x[2]", "b"], ["x[1]", "x[2]"])
    slice(1, 3, None)
    """
    where = {name: i for i, name in enumerate(names)}
    missing = [w for w in wanted if w not in where]
    if missing:
        raise KeyError(f"no variable named {missing[0]!r} ({len(missing)} missing)")
    first = where[wanted[0]]
    if [where[w] for w in wanted] != list(range(first, first + len(wanted))):
        raise KeyError(f"variables {wanted[0]!r} ... {wanted[-1]!r} are not consecutive")
    return slice(first, first + len(wanted))


def _count(names: Sequence[str], stem: str) -> int:
    return sum(1 for name in names if name.startswith(stem + "[") and name.endswith("]") and "." not in name)


def _xy(stem: str, indices) -> list[str]:
    return [f"{stem}[{i}].{c}" for i in indices for c in "xy"]


@dataclass(frozen=True)
class ArmLayout:
    """The arm's outputs: joint angles, rates, torque sensors, chain points and their velocities.

    Parameters
    ----------
    n : int
        Number of joints.
    q, qd, tau : slice
        ``angle[1..n]``, ``rate[1..n]``, ``torque[1..n]``.
    points, point_velocities : slice
        ``point[0..n].x/y`` and ``point_velocity[0..n].x/y`` (2 (n + 1) each).
    """

    n: int
    q: slice
    qd: slice
    tau: slice
    points: slice
    point_velocities: slice

    @classmethod
    def from_names(cls, names: Sequence[str]) -> "ArmLayout":
        """The layout of an arm output vector with these variable names.

        Parameters
        ----------
        names : sequence of str
            The output names, in vector order; the count of ``angle[i]`` gives `n`.
        """
        n = _count(names, "angle")
        idx = range(1, n + 1)
        return cls(n, block(names, [f"angle[{i}]" for i in idx]), block(names, [f"rate[{i}]" for i in idx]),
                   block(names, [f"torque[{i}]" for i in idx]), block(names, _xy("point", range(n + 1))),
                   block(names, _xy("point_velocity", range(n + 1))))

    @classmethod
    def of(cls, model) -> "ArmLayout":
        """The layout of an arm :class:`~octocosim.physics.ode_model.OdeModel`'s outputs.

        Parameters
        ----------
        model : OdeModel
            The arm model (or anything with ``outputs`` of named variables).
        """
        return cls.from_names([v.name for v in model.outputs])

    def points_of(self, y: np.ndarray) -> np.ndarray:
        """The chain points in `y` as an ``(n + 1, 2)`` view: base, joints 2..n, tip.

        Parameters
        ----------
        y : ndarray
            An arm output vector.
        """
        return y[self.points].reshape(self.n + 1, 2)

    def joint_point(self, y: np.ndarray, j: int) -> np.ndarray:
        """World position of joint `j` (0-based; joint 0 is the base) in `y`.

        Parameters
        ----------
        y : ndarray
            An arm output vector.
        j : int
            The joint, 0-based; ``j = n`` gives the tip.
        """
        return y[self.points.start + 2 * j:self.points.start + 2 * j + 2]


@dataclass(frozen=True)
class ObjectLayout:
    """The object's outputs: its pose and, per link, contact force, point, depth and flag.

    Parameters
    ----------
    n : int
        Number of arm links the object model serves.
    pose : slice
        ``pose.x``, ``pose.y``, ``pose.heading``.
    forces, points : slice
        ``f_contact[1..n].x/y`` and ``p_contact[1..n].x/y`` (2 n each).
    depth, in_contact : slice
        ``depth[1..n]`` and ``in_contact[1..n]``.
    """

    n: int
    pose: slice
    forces: slice
    points: slice
    depth: slice
    in_contact: slice

    @classmethod
    def from_names(cls, names: Sequence[str]) -> "ObjectLayout":
        """The layout of an object output vector with these variable names.

        Parameters
        ----------
        names : sequence of str
            The output names, in vector order; the count of ``depth[i]`` gives `n`.
        """
        n = _count(names, "depth")
        idx = range(1, n + 1)
        return cls(n, block(names, ["pose.x", "pose.y", "pose.heading"]), block(names, _xy("f_contact", idx)),
                   block(names, _xy("p_contact", idx)), block(names, [f"depth[{i}]" for i in idx]),
                   block(names, [f"in_contact[{i}]" for i in idx]))

    @classmethod
    def of(cls, model) -> "ObjectLayout":
        """The layout of an object :class:`~octocosim.physics.ode_model.OdeModel`'s outputs.

        Parameters
        ----------
        model : OdeModel
            The object model (or anything with ``outputs`` of named variables).
        """
        return cls.from_names([v.name for v in model.outputs])

    def forces_of(self, y: np.ndarray) -> np.ndarray:
        """The contact force on each link in `y`, ``(n, 2)``.

        Parameters
        ----------
        y : ndarray
            An object output vector.
        """
        return y[self.forces].reshape(self.n, 2)

    def points_of(self, y: np.ndarray) -> np.ndarray:
        """The point of application on each link in `y`, ``(n, 2)``.

        Parameters
        ----------
        y : ndarray
            An object output vector.
        """
        return y[self.points].reshape(self.n, 2)
