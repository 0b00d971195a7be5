"""Equation (6), IoU and the 3-D volume error, against closed-form geometry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import box

from octocosim.errors import GeometryError
from octocosim.grasp.metrics import (
    area_error,
    convex_volume_intersection,
    intersection_over_union,
    volume_error,
    volume_intersection_over_union,
)

CUBE = np.array(list(itertools.product([0.0, 1.0], repeat=3)))


@settings(max_examples=50, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(0.2, 3), st.floats(0.2, 3))
def test_area_error_closed_form_rectangles(dx, dy, w, h):
    gen, act = box(dx, dy, dx + w, dy + h), box(0, 0, 1, 1)
    ix = max(0.0, min(dx + w, 1) - max(dx, 0))
    iy = max(0.0, min(dy + h, 1) - max(dy, 0))
    inter = ix * iy
    assert area_error(gen, act) == pytest.approx(100 * (w * h + 1 - 2 * inter), abs=1e-9)
    assert intersection_over_union(gen, act) == pytest.approx(inter / (w * h + 1 - inter), abs=1e-12)


# Two copies of one triangle, a few ulps apart (from a rigid move and a direct placement): GEOS
# 3.14's floating-point overlay intersects them in nothing (libgeos/geos#1344 is of this kind).
_TRIANGLE_A = ["0x1.13449a6cd94b7p-1", "-0x1.ea62d0bdb11ecp-5", "0x1.10e8afa3dcb59p-1", "0x1.0016c80c19eecp-4",
               "0x1.b7a56bde93fe0p-2", "-0x1.5cabf5a82bef0p-9"]
_TRIANGLE_B = ["0x1.13449a6cd94b7p-1", "-0x1.ea62d0bdb11ebp-5", "0x1.10e8afa3dcb59p-1", "0x1.0016c80c19eedp-4",
               "0x1.b7a56bde93fe0p-2", "-0x1.5cabf5a82bef0p-9"]


def test_area_error_of_nearly_identical_polygons_is_nearly_zero():
    a, b = (np.array([float.fromhex(v) for v in t]).reshape(3, 2) for t in (_TRIANGLE_A, _TRIANGLE_B))
    assert np.max(np.abs(a - b)) < 1e-16
    assert area_error(a, b) < 1e-9
    assert intersection_over_union(a, b) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-4, 4), st.integers(1, 4))
def test_area_error_of_a_polygon_and_its_copy_a_few_ulps_off(x, y, th, ulps):
    from shapely import affinity

    tri = affinity.translate(affinity.rotate(box(0, 0, 0.1, 0.05), th, origin=(0, 0), use_radians=True), x, y)
    p = np.array(tri.exterior.coords)[:-1]
    q = p.copy()
    for _ in range(ulps):
        q = np.nextafter(q, np.inf)
    assert area_error(p, q) < 1e-9


def test_area_error_accepts_vertices():
    assert area_error([[0, 0], [1, 0], [1, 1], [0, 1]], box(0, 0, 1, 1)) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(0.3, 2))
def test_volume_intersection_closed_form_boxes(dx, dy, dz, s):
    other = CUBE * s + [dx, dy, dz]
    inter = np.prod([max(0.0, min(o + s, 1) - max(o, 0)) for o in (dx, dy, dz)])
    assert convex_volume_intersection(other, CUBE) == pytest.approx(inter, abs=1e-9)
    assert volume_error(other, CUBE) == pytest.approx(100 * (s**3 + 1 - 2 * inter), abs=1e-7)
    assert volume_intersection_over_union(other, CUBE) == pytest.approx(inter / (s**3 + 1 - inter), abs=1e-9)


def test_volume_of_rotated_cube_against_octahedron():
    # octahedron |x|+|y|+|z| <= 1 inside cube [-1,1]^3: intersection is the octahedron (4/3)
    octa = np.vstack([np.eye(3), -np.eye(3)])
    cube = CUBE * 2 - 1
    assert convex_volume_intersection(octa, cube) == pytest.approx(4 / 3)


@pytest.mark.parametrize("bad", [[[0, 0], [1, 1]], box(0, 0, 0, 1), [[0, 0], [1, 1], [0, 1], [1, 0]]])
def test_bad_polygons(bad):
    with pytest.raises(GeometryError):
        area_error(bad, box(0, 0, 1, 1))


def test_bad_polyhedron():
    with pytest.raises(GeometryError):
        volume_error(CUBE[:4] * [1, 1, 0], CUBE)
