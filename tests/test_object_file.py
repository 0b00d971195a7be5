"""Object files: validation messages and mass properties against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from octocosim.errors import ModelFileError
from octocosim.files.object_file import load_object
from octocosim.files.polygon_geometry import convex_decomposition, is_convex

from reference import regular_polygon_polar_moment, square_mean_radius

OBJECTS = ["square_200g", "cuboid", "triangle", "pentagon", "circle", "l_shape"]


@pytest.mark.parametrize("name", OBJECTS)
def test_every_object_file_loads(models_dir, name):
    spec = load_object(models_dir / f"{name}.yaml")
    assert spec.mass > 0 and spec.inertia > 0
    g = spec.polygon((0.3, -0.1, 0.7))
    assert g.is_valid
    assert g.centroid.distance(shapely.Point(0.3, -0.1)) < 1e-6


def test_the_experiments_square_weighs_200g(models_dir):
    spec = load_object(models_dir / "square_200g.yaml")
    assert spec.mass == 0.2
    assert spec.polygon().area == pytest.approx(0.01, rel=1e-12)


@pytest.mark.parametrize("name, expected", [
    ("square_200g", lambda s: s.mass * 0.1 ** 2 / 6),
    ("cuboid", lambda s: s.mass * (0.15 ** 2 + 0.10 ** 2) / 12),
    ("triangle", lambda s: regular_polygon_polar_moment(s.mass, 0.12247 / math.sqrt(3), 3)),
    ("pentagon", lambda s: regular_polygon_polar_moment(s.mass, 0.08311 / (2 * math.sin(math.pi / 5)), 5)),
    ("circle", lambda s: s.mass * 0.05 ** 2 / 2),
    # The L as two rectangles, by the parallel-axis theorem about the L's centroid.
    ("l_shape", lambda s: _l_inertia(s.mass)),
])
def test_inertia_of_uniform_lamina(models_dir, name, expected):
    spec = load_object(models_dir / f"{name}.yaml")
    assert spec.inertia == pytest.approx(expected(spec), rel=1e-9)


def _l_inertia(mass):
    rects = [((0.1, 0.05), (0.05, 0.025)), ((0.05, 0.05), (0.025, 0.075))]
    area = sum(w * h for (w, h), _ in rects)
    c = sum(w * h * np.array(p) for (w, h), p in rects) / area
    rho = mass / area
    return sum(rho * w * h * ((w * w + h * h) / 12 + np.sum((np.array(p) - c) ** 2)) for (w, h), p in rects)


def test_friction_radius_closed_forms(models_dir):
    assert load_object(models_dir / "square_200g.yaml").friction_radius == pytest.approx(square_mean_radius(0.1))
    assert load_object(models_dir / "circle.yaml").friction_radius == pytest.approx(2 * 0.05 / 3)


@pytest.mark.parametrize("name", ["triangle", "pentagon", "l_shape", "cuboid"])
def test_friction_radius_by_sampling(models_dir, name):
    """Mean distance from the centroid over the area, by a dense grid and shapely."""
    spec = load_object(models_dir / f"{name}.yaml")
    g = spec.polygon()
    x0, y0, x1, y1 = g.bounds
    xs, ys = np.meshgrid(np.linspace(x0, x1, 801), np.linspace(y0, y1, 801))
    inside = shapely.contains_xy(g, xs, ys)
    assert spec.friction_radius == pytest.approx(np.hypot(xs[inside], ys[inside]).mean(), rel=2e-3)


def test_rounded_square_mass_properties():
    from octocosim.files.object_file import ObjectSpec

    spec = ObjectSpec.from_dict({"name": "r", "mass": 1.0, "shape": {"kind": "square", "side": 0.1},
                                 "rounding_radius": 0.01})
    assert spec.area == pytest.approx(0.01 + 4 * 0.1 * 0.01 + math.pi * 0.01 ** 2, rel=1e-4)
    assert spec.core_radius == 0.01


BAD = [
    ("mass: -0.2\nshape: {kind: square, side: 0.1}\n", "mass", "-0.2"),
    ("mass: heavy\nshape: {kind: square, side: 0.1}\n", "mass", "'heavy'"),
    ("shape: {kind: square, side: 0.1}\n", "mass", "missing"),
    ("mass: 0.2\ncolour: red\nshape: {kind: square, side: 0.1}\n", "colour", "'red'"),
    ("mass: 0.2\nshape: {kind: square, sid: 0.1}\n", "shape.square.sid", "0.1"),
    ("mass: 0.2\nshape: {kind: hexagon, side: 0.1}\n", "shape", "hexagon"),
    ("mass: 0.2\nshape: {kind: circle, radius: 0}\n", "shape.circle.radius", "0"),
    ("mass: 0.2\nshape: {kind: polygon, vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]}\n",
     "shape.polygon.vertices", "self-intersecting"),
    ("mass: 0.2\nshape: {kind: polygon, vertices: [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]}\n",
     "shape.polygon.vertices", "allow_concave"),
    ("mass: 0.2\nshape: {kind: polygon, vertices: [[0, 0], [1, 0]]}\n", "shape.polygon.vertices", "at least 3"),
    ("mass: 0.2\nshape: {kind: square, side: 0.1}\ncontact: {stiffness: -1}\n", "contact.stiffness", "-1"),
    ("mass: 0.2\nshape: {kind: square, side: 0.1}\ntable: {mu: .nan}\n", "table.mu", "nan"),
    ("mass: 0.2\nshape: {kind: square, side: 0.1}\ncontact: {exponent: 5}\n", "contact.exponent", "3"),
]


@pytest.mark.parametrize("body, field, shown", BAD)
def test_bad_files_give_one_line_naming_file_field_value(tmp_path, body, field, shown):
    f = tmp_path / "bad.yaml"
    f.write_text("name: bad\n" + body)
    with pytest.raises(ModelFileError) as err:
        load_object(f)
    lines = [p for p in err.value.problems if f": {field}:" in p]
    assert len(lines) == 1, err.value.problems
    assert str(f) in lines[0] and shown in lines[0]
    assert "\n" not in lines[0]


def test_all_problems_reported_at_once(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: bad\nmass: -1\nshape: {kind: square, side: -3}\nfoo: 1\n")
    with pytest.raises(ModelFileError) as err:
        load_object(f)
    assert len(err.value.problems) == 3


@st.composite
def star_polygons(draw):
    n = draw(st.integers(4, 10))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    radii = draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n))
    pts = [(r * math.cos(a), r * math.sin(a)) for r, a in zip(radii, angles)]
    poly = Polygon(pts)
    if not poly.is_valid or poly.area < 0.05 or min(np.diff(angles + [angles[0] + 2 * math.pi])) < 0.05:
        return None
    return pts


@settings(max_examples=150, deadline=None)
@given(star_polygons())
def test_convex_decomposition_tiles_the_polygon(pts):
    if pts is None:
        return
    poly = Polygon(pts)
    pieces = convex_decomposition(pts)
    assert all(is_convex(p, tol=0) or Polygon(p).area < 1e-12 for p in pieces)
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(poly.area, rel=1e-9)
    assert shapely.union_all([Polygon(p) for p in pieces]).symmetric_difference(poly).area < 1e-9 * poly.area
