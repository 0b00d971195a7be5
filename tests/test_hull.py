"""Inverse convex hull: paper accuracy, invariances, 3-D, bad input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from shapely import MultiPoint, Point, Polygon

from octocosim.errors import GeometryError
from octocosim.grasp.inverse_hull import choose_a_exp, discretise_links, inverse_convex_hull
from octocosim.grasp.metrics import area_error, volume_error
from octocosim.studies.shapes import boundary_points, paper_shapes, random_links

# ---------------------------------------------------------------- paper, Section 3.2

@pytest.mark.parametrize("name", ["triangle", "square", "pentagon"])
@pytest.mark.parametrize("n", [100, 173, 300, 1000])
def test_perfect_information_error_below_2_percent(name, n):
    shape = paper_shapes()[name]
    res = inverse_convex_hull(boundary_points(shape, n), a_exp=0.05)
    assert 0 <= area_error(res, shape) < 2.0


@pytest.mark.parametrize("name", ["triangle", "square", "pentagon"])
def test_error_rises_with_a_exp(name):
    shape = paper_shapes()[name]
    pts = boundary_points(shape, 100)
    errs = [area_error(inverse_convex_hull(pts, a), shape) for a in (0.05, 0.1, 0.2, 0.4, 0.7, 1.0)]
    assert all(b > a for a, b in zip(errs, errs[1:])), errs


def test_perfect_information_model_lies_inside_shape():
    # vertices are boundary points of a convex shape, so the model is inside it
    for shape in paper_shapes().values():
        res = inverse_convex_hull(boundary_points(shape, 50))
        assert shape.buffer(1e-9).contains(res.polygon)
        assert res.polygon.is_valid


def test_corner_rounding_is_whole_error():
    # perfect information: what is lost lies at the corners
    shape = paper_shapes()["square"]
    res = inverse_convex_hull(boundary_points(shape, 200))
    lost = shape.difference(res.polygon)
    near = lost.intersection(MultiPoint(shape.exterior.coords[:-1]).buffer(0.1 * 1.4142))
    assert lost.area > 0
    assert near.area / lost.area > 0.999


# ---------------------------------------------------------------- mapping back

def test_diamond_with_outer_points_closed_form():
    inner = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], float)
    outer = 3 * inner + [[0.1, 0.1]]  # beyond the diamond, never innermost
    pts = np.vstack([outer, inner])
    res = inverse_convex_hull(pts, a_exp=1.0, origin=[0, 0])
    assert sorted(res.indices.tolist()) == [4, 5, 6, 7]
    np.testing.assert_allclose(res.points, pts[res.indices])
    assert res.polygon.area == pytest.approx(2.0)
    ang = np.arctan2(res.points[:, 1], res.points[:, 0])
    assert np.all(np.diff(ang) > 0)


def test_discretise_links_counts_and_ends():
    segs = np.array([[[0, 0, 0], [1, 2, 3]], [[1, 1, 1], [2, 2, 2]]], float)
    pts = discretise_links(segs, 10)
    assert pts.shape == (20, 3)
    np.testing.assert_allclose(pts[0], segs[0, 0])
    np.testing.assert_allclose(pts[9], segs[0, 1])
    np.testing.assert_allclose(np.diff(pts[:10], axis=0), np.tile((segs[0, 1] - segs[0, 0]) / 9, (9, 1)))


def test_links_model_contains_no_link_point():
    shape = paper_shapes()["pentagon"]
    pts = discretise_links(random_links(shape, 30, 0.6, seed=3), 10)
    res = inverse_convex_hull(pts)
    inner = res.polygon.buffer(-1e-9)
    assert not any(inner.contains(Point(p)) for p in pts)


# ---------------------------------------------------------------- properties

def _max_gap(angles):
    a = np.sort(angles)
    return float(np.max(np.diff(np.r_[a, a[0] + 2 * math.pi])))


def _star_points(draw_angles, draw_radii):
    ang = np.sort(np.asarray(draw_angles))
    r = np.asarray(draw_radii)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


point_sets = st.integers(8, 40).flatmap(lambda n: st.tuples(
    st.lists(st.floats(0, 2 * math.pi, allow_nan=False), min_size=n, max_size=n, unique=True),
    st.lists(st.floats(0.5, 2.0), min_size=n, max_size=n),
    st.sampled_from([0.05, 0.2, 1.0]),
)).filter(lambda t: _max_gap(t[0]) < 2.5)  # the origin must be strictly inside


def _same_polygon(p, q, tol=1e-9):
    # by the boundaries' distance, not by an overlay: GEOS's overlay can fail on two copies of one polygon
    # that differ by rounding (hypothesis found two 2e-16-apart copies whose intersection came out empty)
    size = math.sqrt(max(p.area, q.area))
    return p.hausdorff_distance(q) <= tol * size and abs(p.area - q.area) <= tol * max(p.area, q.area)


@settings(max_examples=60, deadline=None)
@given(point_sets, st.floats(-math.pi, math.pi), st.floats(-50, 50), st.floats(-50, 50))
# the case on which the overlay-based comparison failed (a fresh environment's run of the suite)
@example(([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 1.5, 1.25, 1.75, 1.875, 2.5, 2.75, 3.75, 3.734375, 4.5, 4.875,
           4.798830214860996, 5.25, 0.5, 0.25, 0.125, 0.0625, 0.015625],
          [1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.75, 1.0, 1.0, 1.0,
           0.515625, 1.0, 1.0, 1.0], 0.2), -1.5285392014549537, 0.0, 0.0)
def test_invariant_under_rotation_and_translation(data, theta, dx, dy):
    ang, r, a = data
    pts = _star_points(ang, r) + [0.3, -0.2]
    res = inverse_convex_hull(pts, a)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    moved = pts @ rot.T + [dx, dy]
    res2 = inverse_convex_hull(moved, a)
    back = Polygon((np.asarray(res2.polygon.exterior.coords) - [dx, dy]) @ rot)
    assert _same_polygon(res.polygon, back)
    np.testing.assert_allclose(res2.origin, res.origin @ rot.T + [dx, dy], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(point_sets, st.floats(1e-3, 1e3))
def test_invariant_under_scaling_about_origin(data, s):
    ang, r, a = data
    pts = _star_points(ang, r)
    res = inverse_convex_hull(pts, a, origin=[0, 0])
    res2 = inverse_convex_hull(pts * s, a, origin=[0, 0])
    # the same shape, scaled (not always the same vertex indices: when points lie on one circle about the
    # origin, as hypothesis found with every radius 1.0, rounding decides which of them the hull keeps as
    # vertices and which it drops as lying on an edge)
    assert _same_polygon(Polygon(np.asarray(res2.polygon.exterior.coords) / s), res.polygon)


@settings(max_examples=60, deadline=None)
@given(point_sets)
def test_subset_star_shaped_and_contains_origin(data):
    ang, r, a = data
    pts = _star_points(ang, r) + [5.0, 7.0]
    res = inverse_convex_hull(pts, a)
    assert set(res.indices.tolist()) <= set(range(len(pts)))
    assert len(set(res.indices.tolist())) == len(res.indices)
    np.testing.assert_array_equal(res.points, pts[res.indices])
    assert res.polygon.is_valid
    assert res.polygon.contains(Point(res.origin))
    assert res.measure == pytest.approx(res.polygon.area, rel=1e-9)
    # no input point strictly inside the model (the "contains no links" property)
    inner = res.polygon.buffer(-1e-7 * math.sqrt(res.polygon.area))
    assert not any(inner.contains(Point(p)) for p in pts)


@settings(max_examples=60, deadline=None)
@given(point_sets, st.lists(st.tuples(st.integers(0, 10_000), st.floats(1.01, 10.0)), min_size=1, max_size=20))
def test_points_farther_out_never_change_result(data, extra):
    ang, r, a = data
    pts = _star_points(ang, r)
    res = inverse_convex_hull(pts, a, origin=[0, 0])
    far = np.array([pts[i % len(pts)] * f for i, f in extra])
    res2 = inverse_convex_hull(np.vstack([pts, far]), a, origin=[0, 0])
    assert res2.indices.tolist() == res.indices.tolist()


# ---------------------------------------------------------------- 3-D

def _cube_face_points(n):
    g = np.linspace(-1, 1, n)
    u, v = (m.ravel() for m in np.meshgrid(g, g))
    faces = []
    for axis, sign in itertools.product(range(3), (-1.0, 1.0)):
        p = np.empty((len(u), 3))
        others = [i for i in range(3) if i != axis]
        p[:, axis], p[:, others[0]], p[:, others[1]] = sign, u, v
        faces.append(p)
    return np.unique(np.vstack(faces), axis=0)


def test_cube_faces_volume_error_below_2_percent():
    pts = _cube_face_points(31)
    res = inverse_convex_hull(pts)
    cube = np.array(list(itertools.product([-1, 1], repeat=3)), float)
    assert res.polygon is None and res.facets.shape[1] == 3
    assert volume_error(res, cube) < 2.0
    assert res.measure == pytest.approx(8.0, rel=0.02)  # closed form: side 2
    # facets wind positively seen from the origin
    assert np.all(np.linalg.det(res.points[res.facets] - res.origin) > 0)


def test_3d_outer_points_excluded():
    pts = _cube_face_points(11)
    far = pts * 2.5
    res = inverse_convex_hull(np.vstack([pts, far]), a_exp=0.05, origin=[0, 0, 0])
    assert res.indices.max() < len(pts)


# ---------------------------------------------------------------- bad input

SQUARE = [[1, 0], [0, 1], [-1, 0], [0, -1]]


@pytest.mark.parametrize("points, kwargs, match", [
    ([[0, 0], [1, 0]], {}, "need at least 3"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], {}, "need at least 4"),
    ([[0, 0], [1, 1], [2, 2], [3, 3]], {}, "collinear"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 3, 0]], {}, "coplanar"),
    (SQUARE + [[0, 0]], {}, "coincide with the origin"),
    (SQUARE + [[0.5, 0.5]], {"origin": [0.5, 0.5]}, "coincide with the origin"),
    (SQUARE + [[np.nan, 0]], {}, "NaN or inf"),
    (SQUARE + [[np.inf, 0]], {}, "NaN or inf"),
    (SQUARE, {"a_exp": 0.0}, "a_exp"),
    (SQUARE, {"a_exp": -0.5}, "a_exp"),
    (SQUARE, {"a_exp": float("nan")}, "a_exp"),
    (SQUARE, {"a_exp": "big"}, "a_exp"),
    (SQUARE, {"origin": [3.0, 3.0]}, "not strictly inside"),
    (SQUARE, {"origin": [0.5, 0.5]}, "not strictly inside"),  # on an edge
    (SQUARE, {"origin": [0.0]}, "origin"),
    ([[1e-150, 0], [0, 1e-150], [-1e-150, 0], [0, -1e-150]], {"a_exp": 3.0, "origin": [0, 0]}, "overflow"),
    ([1, 2, 3], {}, "shape"),
])
def test_bad_input_gives_geometry_error(points, kwargs, match):
    with pytest.raises(GeometryError, match=match):
        inverse_convex_hull(points, **kwargs)


@pytest.mark.parametrize("segments, n", [([[0, 0], [1, 1]], 5), ([[[0, 0], [1, 1]]], 1),
                                         ([[[0, 0], [np.nan, 1]]], 5)])
def test_bad_links(segments, n):
    with pytest.raises(GeometryError):
        discretise_links(segments, n)


def test_geometry_error_is_value_error():
    with pytest.raises(ValueError):
        inverse_convex_hull([[0, 0], [1, 1]])


# ---------------------------------------------------------------- a_exp="auto"

def test_auto_perfect_information_picks_smallest_and_beats_default():
    shape = paper_shapes()["triangle"]
    pts = boundary_points(shape, 100)
    auto = inverse_convex_hull(pts, "auto")
    assert auto.a_exp < 0.05
    assert area_error(auto, shape) < area_error(inverse_convex_hull(pts, 0.05), shape)


@pytest.mark.parametrize("name", ["square", "pentagon"])
def test_auto_no_worse_than_default_on_sparse_links(name):
    shape = paper_shapes()[name]
    e_auto, e_fixed = [], []
    for seed in range(10):
        pts = discretise_links(random_links(shape, 15, 0.8, seed=seed), 10)
        e_auto.append(area_error(inverse_convex_hull(pts, "auto"), shape))
        e_fixed.append(area_error(inverse_convex_hull(pts, 0.05), shape))
    assert np.mean(e_auto) < np.mean(e_fixed)


def test_auto_result_is_one_of_candidates():
    pts = boundary_points(paper_shapes()["square"], 20)
    res = choose_a_exp(pts, candidates=[0.3, 0.1])
    assert res.a_exp == 0.1
    direct = inverse_convex_hull(pts, 0.1)
    assert res.indices.tolist() == direct.indices.tolist()


# ---------------------------------------------------------------- the origin from end configurations

def test_reconstruction_origin_from_two_long_arms_lies_inside_the_object():
    """A long arm's end configuration, closed back to its base, also encloses the sliver between
    the arm and that closing line, so its centroid can fall outside the object (here by 0.45);
    with a second base position, the intersection pins the origin inside and the model is right."""
    from shapely import box

    from octocosim.grasp.reconstruction import reconstruct

    square = box(-1.0, -1.0, 1.0, 1.0)
    # links of radius 0.1 lying on the faces of the 2 x 2 square, counter-clockwise, from far bases
    a = np.array([[-10, -1.1], [-6, -1.1], [-2, -1.1], [1.1, -1.1], [1.1, 1.1], [-1.1, 1.1], [-1.1, -0.5]])
    b = np.array([[1.1, -10], [1.1, -6], [1.1, -2], [1.1, 1.1], [-1.1, 1.1], [-1.1, -1.1], [0.5, -1.1]])
    for c in (a, b):
        assert not square.contains(Polygon(np.vstack([c, c[:1]])).centroid)
    alone = reconstruct([a], 100, 0.05, radius=[0.1])
    assert not square.contains(Point(alone.origin))
    res = reconstruct([a, b], 100, 0.05, radius=[0.1])
    assert square.contains(Point(res.origin))
    assert area_error(res.polygon, square) < 1.0


def test_contact_configurations_refine_the_model_but_not_its_origin():
    """The end configuration of a wrap stands off one face (later sweeps pushed it off); the arm
    as it stood when that face's contact was detected lies on it.  Added as contact
    configurations, its links bring the model back to the face, while the origin is still the one
    the end configurations alone give (a part-wrapped arm encloses nothing useful)."""
    from shapely import box

    from octocosim.grasp.reconstruction import reconstruct

    square = box(-1.0, -1.0, 1.0, 1.0)
    # one wrap, counter-clockwise, links of radius 0.1; its first face stands 0.3 off at the end
    end = np.array([[-3.0, -1.4], [1.1, -1.4], [1.1, 1.1], [-1.1, 1.1], [-1.1, -0.9]])
    touched = np.array([[-3.0, -1.1], [1.1, -1.1], [1.5, 0.5], [1.0, 2.0], [0.0, 3.0]])
    far = np.array([[-3.0, -3.0], [-2.0, -3.0], [-1.0, -3.0], [0.0, -3.0], [1.0, -3.0]])
    alone = reconstruct([end], 100, 0.05, radius=[0.1])
    both = reconstruct([end], 100, 0.05, radius=[0.1], contacts=[touched, far])
    assert np.allclose(both.origin, alone.origin)
    # shapely: the end configuration alone over-covers the bottom face by 0.3 x 2 = 0.6 of 4
    assert area_error(alone.polygon, square) > 12.0
    assert area_error(both.polygon, square) < 3.0
    # a configuration that never came near the object changes nothing
    assert area_error(reconstruct([end], 100, 0.05, radius=[0.1], contacts=[far]).polygon, square) == \
        pytest.approx(area_error(alone.polygon, square), abs=1e-9)
