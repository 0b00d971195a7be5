"""Capsule-object contact geometry against shapely, the geometry oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from octocosim.files.object_file import ObjectSpec
from octocosim.physics.contact import contact_function
from octocosim.physics.object_model import object_model

CP = [1e7, 1.5, 5.0, 0.3, 1e-3]

SHAPES = [
    {"kind": "square", "side": 0.1},
    {"kind": "rectangle", "width": 0.15, "depth": 0.1},
    {"kind": "triangle", "side": 0.12},
    {"kind": "pentagon", "side": 0.08},
    {"kind": "circle", "radius": 0.05},
]


@pytest.fixture(scope="module")
def functions():
    return {K: contact_function(K) for K in (1, 3, 4, 5, 6, 7, 8)}


def _spec(shape, rounding=0.0):
    return ObjectSpec.from_dict({"name": "t", "mass": 0.2, "shape": shape, "rounding_radius": rounding})


def _core(spec, pose):
    """Shapely core (unrounded) geometry of the contact model at `pose`, and its rounding."""
    x, y, th = pose
    if spec.is_circle:
        return Point(x, y), spec.core_radius
    c, s = math.cos(th), math.sin(th)
    v = spec.vertices @ np.array([[c, s], [-s, c]]) + [x, y]
    return Polygon(v), spec.rounding_radius


def _eval(f, spec, a, b, pose, rl, va=(0, 0), vb=(0, 0), twist=(0, 0, 0)):
    out = f(a=a, b=b, va=va, vb=vb, pose=pose, twist=twist, vertices=spec.vertices.ravel(),
            rounding_radius=spec.core_radius, link_radius=rl, contact=CP)
    return {k: np.asarray(v.full()).ravel() for k, v in out.items()}


random_convex = st.lists(st.tuples(st.floats(-0.08, 0.08), st.floats(-0.08, 0.08)), min_size=3, max_size=12)


@st.composite
def cases(draw):
    pick = draw(st.integers(0, len(SHAPES)))
    if pick == len(SHAPES):
        hull = shapely.MultiPoint(draw(random_convex)).convex_hull
        assume(hull.geom_type == "Polygon" and hull.area > 1e-4)
        verts = np.asarray(hull.exterior.coords)[:-1]
        # Hulls with nearly collinear vertices are refused by the file validation: skip those.
        shape = {"kind": "polygon", "vertices": verts.tolist()}
        try:
            spec = _spec(shape, draw(st.sampled_from([0.0, 0.005])))
        except ValueError:
            assume(False)
        assume(len(spec.vertices) <= 8)
    else:
        spec = _spec(SHAPES[pick], draw(st.sampled_from([0.0, 0.0, 0.004])))
    pose = (draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5)), draw(st.floats(-math.pi, math.pi)))
    rl = draw(st.floats(0.003, 0.03))
    # A segment whose distance from the object's core is around the contact range.
    core, ro = _core(spec, pose)
    ang = draw(st.floats(-math.pi, math.pi))
    reach = math.sqrt(max(spec.area, 1e-4)) * 0.9 + draw(st.floats(-0.01, rl + ro + 0.01))
    mid = np.array([pose[0] + reach * math.cos(ang), pose[1] + reach * math.sin(ang)])
    phi = draw(st.floats(-math.pi, math.pi))
    half = draw(st.floats(0.005, 0.1))
    off = draw(st.floats(-1.0, 1.0))
    d = np.array([math.cos(phi), math.sin(phi)])
    a, b = mid + (off - 1) * half * d, mid + (off + 1) * half * d
    return spec, pose, rl, a, b


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(cases())
def test_depth_equals_radius_sum_minus_shapely_distance(functions, case):
    spec, pose, rl, a, b = case
    core, ro = _core(spec, pose)
    seg = LineString([a, b])
    dist = core.distance(seg)
    assume(dist > 1e-9)  # the core does not enter (covered by the separating-axis test below)
    out = _eval(functions[len(spec.vertices)], spec, a, b, pose, rl)
    if dist < rl + ro:
        assert out["depth"][0] == pytest.approx(rl + ro - dist, abs=1e-9)
        assert out["in_contact"][0] == 1.0
        # The normal joins shapely's closest points, from object to link.
        pb, pa = (np.asarray(p.coords[0]) for p in shapely.shortest_line(core, seg).boundary.geoms)
        if dist > 1e-6:
            np.testing.assert_allclose(out["normal"], (pa - pb) / dist, atol=1e-6)
        assert out["force"] @ out["normal"] > 0
        # The application point is on the link's axis side, halfway through the overlap.
        assert seg.distance(Point(out["point"])) <= abs(rl - out["depth"][0] / 2) + 1e-12
    else:
        assert out["depth"][0] == 0.0
        assert out["in_contact"][0] == 0.0
        assert np.all(out["force"] == 0.0)
        # Without contact the point is the link's surface point nearest the object.
        assert seg.distance(Point(out["point"])) == pytest.approx(rl, abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 3), st.floats(-math.pi, math.pi), st.floats(-0.03, 0.03), st.floats(-math.pi, math.pi))
def test_core_entering_the_polygon_stays_well_defined(functions, pick, heading, off, phi):
    spec = _spec(SHAPES[pick])
    pose = (0.1, -0.2, heading)
    core, _ = _core(spec, pose)
    d = np.array([math.cos(phi), math.sin(phi)])
    # Offset at right angles to the line, by less than every shape's inradius (the triangle's is 0.035 m):
    # the line passes through the core.  (An offset of `off` along both axes could leave the triangle.)
    centre = np.array(pose[:2]) + off * np.array([-d[1], d[0]])
    a, b = centre - 0.08 * d, centre + 0.08 * d
    assert core.intersects(LineString([a, b]))
    rl = 0.01
    out = _eval(functions[len(spec.vertices)], spec, a, b, pose, rl)
    assert all(np.all(np.isfinite(v)) for v in out.values())
    assert out["depth"][0] >= rl
    assert np.linalg.norm(out["normal"]) == pytest.approx(1.0, abs=1e-12)
    # The separating-axis depth is the least translation that separates the cores: pushing the
    # segment out by it along the normal leaves the cores just touching (shapely agrees).
    pen = out["depth"][0] - rl
    moved = LineString([a + pen * out["normal"], b + pen * out["normal"]])
    assert core.distance(moved) == pytest.approx(0.0, abs=1e-9)
    assert core.distance(LineString([a + (pen + 1e-6) * out["normal"], b + (pen + 1e-6) * out["normal"]])) > 0


def test_depth_is_continuous_when_the_core_enters(functions):
    spec = _spec(SHAPES[0])
    f = functions[4]
    ys = np.linspace(0.06, 0.04, 2001)  # the link axis crosses the top face at y = 0.05
    depths = [_eval(f, spec, (-0.03, y), (0.2, y + 0.01), (0, 0, 0), 0.01)["depth"][0] for y in ys]
    assert np.max(np.abs(np.diff(depths))) < 2 * (ys[0] - ys[1])


def test_point_moves_continuously_as_a_flat_link_tilts(functions):
    """A link lying on a face pushes at the overlap's middle, and the point slides as it tilts."""
    spec = _spec(SHAPES[0])
    f = functions[4]
    rl, y = 0.01, 0.05 + 0.01 - 2e-4
    xs = []
    for tilt in np.linspace(-1e-3, 1e-3, 401):
        a, b = np.array([-0.03, y - 0.05 * tilt]), np.array([0.07, y + 0.05 * tilt])
        xs.append(_eval(f, spec, a, b, (0, 0, 0), rl)["point"][0])
    assert xs[200] == pytest.approx(0.01, abs=1e-9)  # middle of the overlap [-0.03, 0.05]
    assert np.max(np.abs(np.diff(xs))) < 1e-3
    assert xs[0] > xs[100] > xs[200] > xs[300] > xs[-1]  # tilted: the point moves to the deeper end


@st.composite
def l_cases(draw):
    pose = (draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.3, 0.3)), draw(st.floats(-math.pi, math.pi)))
    ang, phi = draw(st.floats(-math.pi, math.pi)), draw(st.floats(-math.pi, math.pi))
    reach = draw(st.floats(0.03, 0.1))
    return pose, ang, phi, reach


@pytest.fixture(scope="module")
def l_shape(models_dir):
    from octocosim import load_object

    spec = load_object(models_dir / "l_shape.yaml")
    return spec, object_model(spec, 1)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(l_cases())
def test_concave_l_shape_depth_matches_shapely(l_shape, case):
    spec, model = l_shape
    pose, ang, phi, reach = case
    rl = 0.01
    mid = np.array(pose[:2]) + reach * np.array([math.cos(ang), math.sin(ang)])
    d = 0.03 * np.array([math.cos(phi), math.sin(phi)])
    a, b = mid - d, mid + d
    true = spec.polygon(pose)
    dist = true.distance(LineString([a, b]))
    assume(dist > 1e-9)
    p = spec.parameter_vector(1, link_radius=rl)
    y = np.asarray(model.out([*pose, 0, 0, 0, 0, 0, 0, 0, 0], [*a, *b, 0, 0, 0, 0, 0, 0, 0], p)).ravel()
    depth = y[model.index("outputs", "depth[1]")]
    if dist < rl:
        assert depth == pytest.approx(rl - dist, abs=1e-9)
    else:
        assert depth == 0.0
        assert y[model.index("outputs", "f_contact[1].x")] == 0.0
