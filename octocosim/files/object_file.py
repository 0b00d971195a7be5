"""Object model files: the free-moving object's shape, mass and friction.

An object file in ``models/`` describes a planar rigid body lying on the
table (a uniform lamina): its outline, its mass, the table friction and the
parameters of the contact with the arm's links.  :func:`load_object` reads
and validates such a file into an :class:`ObjectSpec`, which computes the
mass properties from the shape and lays out the parameter vector of the
object model (:func:`octocosim.physics.object_model.object_model`).

The body origin is the centroid, so the vertices written in the file may be
in any frame: they are shifted to the centroid when loaded.

Shapes
------
``square`` (``side``), ``rectangle`` (``width`` along body x, ``depth``
along body y; the cuboid's footprint), ``triangle`` and ``pentagon``
(regular, ``side``, a vertex on body +y), ``regular_polygon`` (``sides``,
``side``), ``polygon`` (``vertices``) and ``circle`` (``radius``).  Any shape
may be rounded by ``rounding_radius`` (the Minkowski sum with a disc).
A concave polygon is refused unless ``allow_concave: true``; it is then split
into convex pieces for the contact model (see :func:`convex_decomposition`).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal, Sequence, Union

import numpy as np
import pydantic
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict

from ..errors import ModelFileError
from .polygon_geometry import convex_decomposition, is_convex, polygon_mass_properties, signed_area
from .validation import bounded_number, load_yaml_model

__all__ = ["ObjectSpec", "load_object"]

_YAML11_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def _yaml11_float(v):
    # PyYAML (YAML 1.1) reads "1.0e7" (no exponent sign) as a string; accept exactly that spelling.
    if isinstance(v, str) and _YAML11_FLOAT.match(v.strip()):
        return float(v)
    return v


_Num = BeforeValidator(_yaml11_float)


def _number(low: float, high: float, unit: str, low_open: bool = False):
    """A finite number (not a bool; a YAML 1.1 '1.0e7' string is read as a number) in ``[low, high]``."""
    return bounded_number(low, high, unit, low_open, _Num)


# Physical ranges: objects a planar arm can explore on a table, and numbers the contact model keeps finite.
Length = _number(1e-3, 10.0, "m")              # sides, widths, radii
Coordinate = _number(-10.0, 10.0, "m")         # polygon vertices
Mass = _number(1e-6, 1e4, "kg")
Inertia = _number(0.0, 1e4, "kg.m2", True)
Rounding = _number(0.0, 1.0, "m")
Coefficient = _number(0.0, 10.0, "")           # friction coefficients
Speed = _number(1e-7, 1.0, "m/s")              # regularisation velocities
Gravity = _number(0.0, 100.0, "m/s2", True)
Stiffness = _number(1.0, 1e12, "N/m^p")
Damping = _number(0.0, 1e6, "s/m")
#: Smallest polygon area, m2 (a 1 mm square).
MIN_AREA = 1e-6

_CFG = ConfigDict(extra="forbid", allow_inf_nan=False)


class TableSpec(BaseModel):
    """Regularised Coulomb friction between the object and the table.

    ``stiction_velocity`` is the regularisation speed: below breakaway the
    object creeps at about ``stiction_velocity * f / sqrt(1 - f**2)`` for a
    push ``f`` times the breakaway force (0.45 mm/s at f = 0.75, 0.83 mm/s at
    f = 0.9).  It also sets how stiff the friction is at rest (time constant
    ``stiction_velocity / (mu g)``, 0.14 ms here), which the co-simulation FMU's
    explicit integrator must resolve: smaller is truer but slower.
    """

    model_config = _CFG
    mu: Coefficient = 0.3
    stiction_velocity: Speed = 4e-4
    gravity: Gravity = 9.81


class ContactSpec(BaseModel):
    """Hunt-Crossley normal force ``k d**p (1 + c d')`` and regularised Coulomb friction.

    Defaults: at 60 N (four 1.5 N.m motors at a 0.1 m lever) the static
    penetration is ``(60 / 1e7) ** (1 / 1.5) = 0.33 mm``; ``p = 1.5`` makes the
    force and its slope continuous at first touch; ``c = 5 s/m`` gives a
    coefficient of restitution of about 0.87 at 40 mm/s.
    """

    model_config = _CFG
    stiffness: Stiffness = 1.0e7
    exponent: _number(1.0, 3.0, "") = 1.5
    damping: Damping = 5.0
    mu: Coefficient = 0.3
    velocity: Speed = 1.0e-3


class _Square(BaseModel):
    model_config = _CFG
    kind: Literal["square"]
    side: Length


class _Rectangle(BaseModel):
    model_config = _CFG
    kind: Literal["rectangle"]
    width: Length
    depth: Length
    height: Length | None = None  # of the cuboid; informative only (the model is planar)


class _Triangle(BaseModel):
    model_config = _CFG
    kind: Literal["triangle"]
    side: Length


class _Pentagon(BaseModel):
    model_config = _CFG
    kind: Literal["pentagon"]
    side: Length


class _Regular(BaseModel):
    model_config = _CFG
    kind: Literal["regular_polygon"]
    sides: Annotated[int, Strict(), Field(ge=3, le=64)]
    side: Length


class _Circle(BaseModel):
    model_config = _CFG
    kind: Literal["circle"]
    radius: Length


class _Polygon(BaseModel):
    model_config = _CFG
    kind: Literal["polygon"]
    allow_concave: bool = False
    vertices: list[tuple[Coordinate, Coordinate]] = Field(..., max_length=256)

    @pydantic.field_validator("vertices")
    @classmethod
    def _check(cls, v, info):
        problem = _polygon_problem(np.asarray(v, float), bool(info.data.get("allow_concave", False)))
        if problem:
            raise ValueError(problem)
        return v


Shape = Annotated[Union[_Square, _Rectangle, _Triangle, _Pentagon, _Regular, _Circle, _Polygon],
                  Field(discriminator="kind")]


def _regular(n: int, side: float) -> np.ndarray:
    r = side / (2.0 * math.sin(math.pi / n))
    ang = math.pi / 2 + 2 * math.pi * np.arange(n) / n
    if n % 2 == 0:  # an edge, not a vertex, faces +y: squares sit axis-aligned
        ang = ang + math.pi / n
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def _polygon_problem(v: np.ndarray, allow_concave: bool) -> str:
    from shapely.geometry import LinearRing, Polygon

    allowed = "at least 3 distinct [x, y] vertices forming a simple, convex polygon"
    if v.ndim != 2 or v.shape[0] < 3:
        return f"needs {allowed}"
    if len({tuple(p) for p in v.tolist()}) != len(v):
        return f"repeated vertex; needs {allowed}"
    if not LinearRing(v).is_simple:
        return f"polygon is self-intersecting; needs {allowed}"
    if abs(Polygon(v).area) < MIN_AREA:
        return f"polygon area {abs(Polygon(v).area):.3g} m2 is below {MIN_AREA:g} m2 (a 1 mm square); needs {allowed}"
    if not is_convex(v):
        if not allow_concave:
            return ("polygon is not convex (or has collinear vertices) and the contact model needs a convex one; "
                    f"needs {allowed}, or set allow_concave: true to split it into convex pieces")
    return ""


class ObjectSpec(BaseModel):
    """A validated object file.

    Use :func:`load_object` to read one; :meth:`from_dict` builds one in code.

    Examples
    --------
    >>> spec = ObjectSpec.from_dict({"name": "sq", "mass": 0.2, "shape": {"kind": "square", "side": 0.1}})
    >>> round(spec.inertia * 1e6, 3)          # m a**2 / 6, in g.m**2 * 1e3
    333.333
    >>> round(spec.polygon((1.0, 0.0, 0.3)).centroid.x, 12)
    1.0
    """

    model_config = _CFG
    name: str = Field(..., min_length=1, max_length=100)
    description: str = Field("", max_length=10000)
    mass: Mass
    shape: Shape
    rounding_radius: Rounding = 0.0
    inertia_override: Inertia | None = Field(default=None, alias="inertia")
    table: TableSpec = TableSpec()
    contact: ContactSpec = ContactSpec()

    @classmethod
    def from_dict(cls, data: dict) -> "ObjectSpec":
        """Validate a dict (as read from YAML); raises ModelFileError like :func:`load_object`.

        Parameters
        ----------
        data : dict
            The fields of an object file.
        """
        from .validation import format_validation_errors

        try:
            return cls.model_validate(data)
        except pydantic.ValidationError as e:
            raise ModelFileError(format_validation_errors("<dict>", e)) from None

    # -- geometry ---------------------------------------------------------------------------------
    def _raw_outline(self) -> np.ndarray | None:
        s = self.shape
        if isinstance(s, _Square):
            return _regular(4, s.side)
        if isinstance(s, _Rectangle):
            w, d = s.width / 2, s.depth / 2
            return np.array([[-w, -d], [w, -d], [w, d], [-w, d]])
        if isinstance(s, _Triangle):
            return _regular(3, s.side)
        if isinstance(s, _Pentagon):
            return _regular(5, s.side)
        if isinstance(s, _Regular):
            return _regular(s.sides, s.side)
        if isinstance(s, _Circle):
            return None
        v = np.asarray(s.vertices, float)
        return v[::-1] if signed_area(v) < 0 else v

    @property
    def is_circle(self) -> bool:
        return isinstance(self.shape, _Circle)

    @property
    def core_radius(self) -> float:
        """Rounding radius of the contact model (a circle's radius plus any rounding)."""
        return self.rounding_radius + (self.shape.radius if self.is_circle else 0.0)

    def _props(self) -> tuple[float, np.ndarray, float, float]:
        if self.is_circle:
            r = self.core_radius
            return math.pi * r * r, np.zeros(2), math.pi * r ** 4 / 2, 2 * r / 3
        raw = self._raw_outline()
        if self.rounding_radius > 0:
            from shapely.geometry import Polygon
            # The rounded outline, finely polygonised: mass properties to ~1e-5 relative.
            g = Polygon(raw).buffer(self.rounding_radius, quad_segs=256)
            return polygon_mass_properties(np.asarray(g.exterior.coords)[:-1])
        return polygon_mass_properties(raw)

    @property
    def vertices(self) -> np.ndarray:
        """Outline vertices (K x 2, counter-clockwise) in the body frame; one vertex at 0 for a circle."""
        if self.is_circle:
            return np.zeros((1, 2))
        return self._raw_outline() - self._props()[1]

    @property
    def pieces(self) -> list[np.ndarray]:
        """Convex pieces used by the contact model (one piece unless the outline is concave)."""
        return convex_decomposition(self.vertices) if not self.is_circle else [self.vertices]

    @property
    def piece_sizes(self) -> tuple[int, ...]:
        return tuple(len(p) for p in self.pieces)

    @property
    def area(self) -> float:
        return self._props()[0]

    @property
    def inertia(self) -> float:
        """Planar inertia about the centroid (kg m**2), uniform lamina unless overridden."""
        if self.inertia_override is not None:
            return self.inertia_override
        area, _, j, _ = self._props()
        return self.mass * j / area

    @property
    def friction_radius(self) -> float:
        """Mean distance of the area from the centroid: friction torque = mu m g times this."""
        return self._props()[3]

    def polygon(self, pose: Sequence[float] = (0.0, 0.0, 0.0)):
        """The true shape (shapely geometry) with its centroid at ``pose = (x, y, heading)``.

        Parameters
        ----------
        pose : (x, y, heading)
            World position of the centroid (m) and heading (rad).
        """
        from shapely import affinity
        from shapely.geometry import Point, Polygon

        if self.is_circle:
            g = Point(0.0, 0.0).buffer(self.core_radius, quad_segs=64)
        else:
            g = Polygon(self.vertices)
            if self.rounding_radius > 0:
                g = g.buffer(self.rounding_radius, quad_segs=64)
        x, y, th = (float(p) for p in pose)
        g = affinity.rotate(g, th, origin=(0.0, 0.0), use_radians=True)
        return affinity.translate(g, x, y)

    def parameter_vector(self, n_links: int, link_radius: float | Sequence[float] = 0.01,
                         **overrides: float) -> np.ndarray:
        """Parameter values in the order of ``object_model(self, n_links).parameters``.

        ``overrides`` replace values by variable name, with ``[`` ``]`` ``.``
        spelt ``_`` (e.g. ``table_mu=0.0``, ``gravity=0.0``).

        Parameters
        ----------
        n_links : int
            Number of arm links the object model serves.
        link_radius : float or sequence of float
            Contact capsule radius of every link, or of each, m.
        **overrides : float
            Values that replace the file's, by spelt name.

        Examples
        --------
        >>> spec = ObjectSpec.from_dict({"name": "c", "mass": 0.2, "shape": {"kind": "circle", "radius": 0.05}})
        >>> p = spec.parameter_vector(2, link_radius=0.01, table_mu=0.0)
        >>> p[:6].tolist()
        [0.2, 0.00025, 0.0, 0.0, 0.05, 0.01]
        """
        names, values = zip(*self.parameter_items(n_links, link_radius))
        values = list(values)
        keys = [n.replace("[", "_").replace("]", "").replace(".", "_") for n in names]
        for k, val in overrides.items():
            if k not in keys:
                raise KeyError(f"parameter_vector: no parameter {k!r}; known: {keys}")
            values[keys.index(k)] = float(val)
        return np.array(values, float)

    def parameter_items(self, n_links: int, link_radius: float | Sequence[float] = 0.01) -> list[tuple[str, float]]:
        """(name, value) pairs of the object model's parameters, in order.

        Parameters
        ----------
        n_links, link_radius
            As :meth:`parameter_vector`.
        """
        radii = [float(link_radius)] * n_links if np.isscalar(link_radius) else [float(r) for r in link_radius]
        if len(radii) != n_links:
            raise ValueError(f"parameter_vector: {len(radii)} link radii for {n_links} links")
        items = [("mass", self.mass), ("inertia", self.inertia)]
        k = 0
        for piece in self.pieces:
            for vx, vy in piece:
                k += 1
                items += [(f"vertex[{k}].x", float(vx)), (f"vertex[{k}].y", float(vy))]
        items.append(("rounding_radius", self.core_radius))
        items += [(f"link_radius[{i + 1}]", r) for i, r in enumerate(radii)]
        t, c = self.table, self.contact
        items += [("table_mu", t.mu), ("stiction_velocity", t.stiction_velocity), ("gravity", t.gravity),
                  ("friction_radius", self.friction_radius),
                  ("contact_stiffness", c.stiffness), ("contact_exponent", c.exponent),
                  ("contact_damping", c.damping), ("contact_mu", c.mu), ("contact_velocity", c.velocity)]
        return items


def load_object(path) -> ObjectSpec:
    """Read and validate an object file.

    Parameters
    ----------
    path : str or os.PathLike
        The object file (YAML).

    Raises
    ------
    ModelFileError
        Listing every problem, one line each naming file, field, value and what is allowed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "tri.yaml"
    >>> _ = f.write_text("name: tri\\nmass: 0.2\\nshape: {kind: triangle, side: 0.1}\\n")
    >>> load_object(f).vertices.shape
    (3, 2)
    >>> _ = f.write_text("name: tri\\nmass: -1\\nshape: {kind: triangle, sid: 0.1}\\n")
    >>> try:
    ...     load_object(f)
    ... except ModelFileError as e:
    ...     print(len(e.problems))
    3
    """
    return load_yaml_model(path, ObjectSpec, error=ModelFileError)
