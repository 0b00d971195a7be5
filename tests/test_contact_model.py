"""The object OdeModel's interface and Newton's third law between its outputs and its dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.files.object_file import load_object
from octocosim.physics.object_model import object_model, object_state

N = 4


@pytest.fixture(scope="module")
def square(models_dir):
    spec = load_object(models_dir / "square_200g.yaml")
    return spec, object_model(spec, N)


def test_variable_names_are_the_interface(square):
    _, m = square
    m.check()
    assert [v.name for v in m.states][:6] == ["x", "y", "heading", "vx", "vy", "omega"]
    assert [v.name for v in m.states][6:6 + 2 * N:2] == [f"impulse[{i}].x" for i in range(1, N + 1)]
    assert [v.name for v in m.inputs] == ([f"point[{j}].{a}" for j in range(N + 1) for a in "xy"]
                                          + [f"point_velocity[{j}].{a}" for j in range(N + 1) for a in "xy"]
                                          + ["disturbance.fx", "disturbance.fy", "disturbance.tz"])
    names = {v.name for v in m.parameters}
    need = {"mass", "inertia", "rounding_radius", "table_mu", "stiction_velocity", "gravity",
            "contact_stiffness", "contact_exponent", "contact_damping", "contact_mu", "contact_velocity"}
    need |= {f"vertex[{k}].{a}" for k in range(1, 5) for a in "xy"} | {f"link_radius[{i}]" for i in range(1, N + 1)}
    assert need <= names
    outs = [v.name for v in m.outputs]
    assert outs[:3] == ["pose.x", "pose.y", "pose.heading"]
    for i in range(1, N + 1):
        for n in (f"f_contact[{i}].x", f"f_contact[{i}].y", f"p_contact[{i}].x", f"p_contact[{i}].y",
                  f"depth[{i}]", f"in_contact[{i}]"):
            assert n in outs


def test_same_structure_serves_every_object_with_the_same_vertex_count(models_dir):
    sq = object_model(load_object(models_dir / "square_200g.yaml"), N)
    cub = object_model(load_object(models_dir / "cuboid.yaml"), N)
    assert sq.name == cub.name
    assert [v.name for v in sq.parameters] == [v.name for v in cub.parameters]


def _chain(y0, angles, length=0.1, base=(-0.25, 0.0)):
    pts = [np.array(base, float) + [0, y0]]
    th = 0.0
    for a in angles:
        th += a
        pts.append(pts[-1] + length * np.array([np.cos(th), np.sin(th)]))
    return np.array(pts)


def test_no_contact_gives_exact_zero_and_a_point_on_the_link(square):
    spec, m = square
    pts = _chain(0.2, [0.0] * N)
    u = np.concatenate([pts.ravel(), np.zeros(2 * (N + 1)), np.zeros(3)])
    y = np.asarray(m.out(object_state(n_links=N), u, m.p0)).ravel()
    for i in range(1, N + 1):
        assert y[m.index("outputs", f"f_contact[{i}].x")] == 0.0 == y[m.index("outputs", f"f_contact[{i}].y")]
        assert y[m.index("outputs", f"in_contact[{i}]")] == 0.0
        p = np.array([y[m.index("outputs", f"p_contact[{i}].x")], y[m.index("outputs", f"p_contact[{i}].y")]])
        # finite, on the link's surface (the arm's radius there is the 0.01 m default)
        a, b = pts[i - 1], pts[i]
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        assert np.linalg.norm(p - (a + t * (b - a))) == pytest.approx(0.01, abs=1e-12)
    xdot = np.asarray(m.rhs(object_state(n_links=N), u, m.p0)).ravel()
    assert np.all(xdot == 0.0)


def test_force_on_object_is_minus_the_forces_on_the_links(square):
    spec, m = square
    # The chain lies across the square's top face, two links pressing into it, moving and turning.
    pts = _chain(0.05 + 0.01 - 3e-4, [0.0, 0.0, -0.3, 0.2], base=(-0.15, 0.0))
    vel = np.random.default_rng(1).normal(scale=0.05, size=(N + 1, 2))
    u = np.concatenate([pts.ravel(), vel.ravel(), np.zeros(3)])
    x = object_state((0.0, 0.0, 0.0), (0.01, -0.02, 0.3), n_links=N)
    p = spec.parameter_vector(N, table_mu=0.0)
    y = np.asarray(m.out(x, u, p)).ravel()
    xdot = np.asarray(m.rhs(x, u, p)).ravel()
    f = np.array([[y[m.index("outputs", f"f_contact[{i}].{a}")] for a in "xy"] for i in range(1, N + 1)])
    pt = np.array([[y[m.index("outputs", f"p_contact[{i}].{a}")] for a in "xy"] for i in range(1, N + 1)])
    flags = [y[m.index("outputs", f"in_contact[{i}]")] for i in range(1, N + 1)]
    assert sum(flags) >= 2
    np.testing.assert_allclose(spec.mass * xdot[3:5], -f.sum(axis=0), rtol=1e-12, atol=1e-12)
    r = pt - x[:2]
    torque = float(np.sum(r[:, 0] * -f[:, 1] - r[:, 1] * -f[:, 0]))
    assert spec.inertia * xdot[5] == pytest.approx(torque, rel=1e-12, abs=1e-15)


def test_l_shape_concave_corner_touches_both_pieces(models_dir):
    spec = load_object(models_dir / "l_shape.yaml")
    assert spec.piece_sizes == (4, 4)
    m = object_model(spec, 1)
    # The L's reflex corner: the outline vertex nearest the centroid (the body origin).
    verts = spec.vertices
    corner = verts[np.argmin(np.hypot(verts[:, 0], verts[:, 1]))]
    np.testing.assert_allclose(corner, [0.05 - 0.125 / 3, 0.05 - 0.125 / 3], atol=1e-12)
    # A link along the notch's bisector, its end 0.0098 m from both inner faces, touches both pieces.
    delta = 0.01 - 2e-4
    a = corner + delta
    b = a + 0.1 * np.array([1.0, 1.0]) / np.sqrt(2)
    y = np.asarray(m.out(object_state(n_links=1), [*a, *b, 0, 0, 0, 0, 0, 0, 0], spec.parameter_vector(1))).ravel()
    f = y[3:5]
    assert y[m.index("outputs", "in_contact[1]")] == 1.0
    assert y[m.index("outputs", "depth[1]")] == pytest.approx(2e-4, abs=1e-12)
    # One push from each inner face: (k d^p) along +x and along +y.
    fn = spec.contact.stiffness * 2e-4 ** spec.contact.exponent
    np.testing.assert_allclose(f, [fn, fn], rtol=1e-9)


def test_disturbance_input_is_a_wrench_at_the_centroid(square):
    """Newton and Euler for the external wrench input alone (no table friction, no contact)."""
    spec, m = square
    pts = _chain(0.2, [0.0] * N)
    f = np.array([0.7, -0.4, 0.03])
    u = np.concatenate([pts.ravel(), np.zeros(2 * (N + 1)), f])
    names = [v.name for v in m.inputs][-3:]
    assert names == ["disturbance.fx", "disturbance.fy", "disturbance.tz"]
    p = spec.parameter_vector(N, table_mu=0.0)
    xdot = np.asarray(m.rhs(object_state((0.0, 0.0, 0.4), n_links=N), u, p)).ravel()
    assert xdot[3:6] == pytest.approx([f[0] / spec.mass, f[1] / spec.mass, f[2] / spec.inertia], rel=1e-12)
