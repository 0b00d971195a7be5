"""Contact and table-friction dynamics: stiffness, momentum, passivity, breakaway, creep.

A free rigid capsule (a loose arm link: its own mass and inertia) and the object are integrated
together by CVODES with tight tolerances; the object is the symbolic object model itself.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from octocosim.files.object_file import load_object
from octocosim.physics.object_model import object_dynamics_function, object_model

from reference import ARM_LINK_LENGTH, ARM_LINK_MASS, ARM_LINK_RADIUS, MAX_ARM_FORCE

LINK_INERTIA = ARM_LINK_MASS * ARM_LINK_LENGTH ** 2 / 12


def _coupled(spec, overrides=None, link_radius=ARM_LINK_RADIUS, mc=ARM_LINK_MASS, Ic=LINK_INERTIA,
             length=ARM_LINK_LENGTH):
    """CVODES integrator of capsule (6 states) + object (6) + push work (1), parameter = push force."""
    model = object_model(spec, 1, link_radius=link_radius)
    p = spec.parameter_vector(1, link_radius=link_radius, **(overrides or {}))
    xc, xo, push = ca.SX.sym("xc", 6), ca.SX.sym("xo", 6), ca.SX.sym("push", 2)
    c, th, v, w = xc[0:2], xc[2], xc[3:5], xc[5]
    u = ca.vertcat(ca.cos(th), ca.sin(th))
    pu = ca.vertcat(-u[1], u[0])
    h = length / 2
    U = ca.vertcat(c - h * u, c + h * u, v - h * w * pu, v + h * w * pu, ca.DM.zeros(3))  # no disturbance
    xo_full = ca.vertcat(xo, ca.DM.zeros(len(model.states) - 6))  # impulse states start at zero
    y = model.out(xo_full, U, p)
    f, pt, depth = y[3:5], y[5:7], y[7]
    r = pt - c
    xdot_c = ca.vertcat(v, w, (f + push) / mc, (r[0] * f[1] - r[1] * f[0]) / Ic)
    x = ca.vertcat(xc, xo, ca.SX.sym("work"))
    ode = ca.vertcat(xdot_c, model.rhs(xo_full, U, p)[:6], ca.dot(push, v))
    k, e = p[model.index("parameters", "contact_stiffness")], p[model.index("parameters", "contact_exponent")]
    mo, Io = p[model.index("parameters", "mass")], p[model.index("parameters", "inertia")]
    energy = (0.5 * mc * ca.dot(v, v) + 0.5 * Ic * w ** 2 + 0.5 * mo * ca.dot(xo[3:5], xo[3:5])
              + 0.5 * Io * xo[5] ** 2 + k * depth ** (e + 1) / (e + 1))
    cr = lambda q, m: q[0] * m[1] - q[1] * m[0]  # noqa: E731
    momentum = ca.vertcat(mc * v + mo * xo[3:5],
                          Ic * w + mc * cr(c, v) + Io * xo[5] + mo * cr(xo[0:2], xo[3:5]))
    dae = {"x": x, "p": push, "ode": ode}
    diag = ca.Function("diag", [x], [energy, momentum, depth, f])

    def run(x0, t_end, n=400, push_force=(0.0, 0.0)):
        grid = np.linspace(0, t_end, n + 1)[1:]
        integ = ca.integrator("I", "cvodes", dae, 0.0, grid,
                              # A cap on the step: a free flight must not step over the ms-long contact.
                              {"abstol": 1e-13, "reltol": 1e-12, "max_num_steps": 200000,
                               "max_step_size": 2e-4})
        xs = np.asarray(integ(x0=x0, p=push_force)["xf"])
        xs = np.hstack([np.asarray(x0, float)[:, None], xs])
        out = [diag(xs[:, i]) for i in range(xs.shape[1])]
        return xs, {"energy": np.array([float(o[0]) for o in out]),
                    "momentum": np.array([np.asarray(o[1]).ravel() for o in out]),
                    "depth": np.array([float(o[2]) for o in out]),
                    "force": np.array([np.asarray(o[3]).ravel() for o in out])}

    return run


@pytest.fixture(scope="module")
def square(models_dir):
    return load_object(models_dir / "square_200g.yaml")


def test_largest_arm_force_penetrates_less_than_a_millimetre(square):
    """60 N (four 1.5 N.m motors at the 0.1 m lever) pressing a link flat onto the square."""
    run = _coupled(square, {"mass": 1e4, "inertia": 1e4})  # object held still by a huge mass
    y0 = 0.05 + ARM_LINK_RADIUS + 1e-4
    x0 = [0.0, y0, 0.0, 0, 0, 0] + [0] * 6 + [0]
    _, d = run(x0, 0.3, n=60, push_force=(0.0, -MAX_ARM_FORCE))
    assert d["force"][-1] == pytest.approx([0.0, MAX_ARM_FORCE], abs=1e-6)  # settled: forces balance
    assert 0 < d["depth"][-1] < 1e-3
    print(f"steady penetration at {MAX_ARM_FORCE:.0f} N: {d['depth'][-1] * 1e3:.3f} mm")


def test_largest_arm_force_at_a_corner(models_dir):
    """The same force on a triangle's corner (a point contact) also stays under 1 mm."""
    tri = load_object(models_dir / "triangle.yaml")
    run = _coupled(tri, {"mass": 1e4, "inertia": 1e4})
    apex = tri.vertices[:, 1].max()
    x0 = [0.0, apex + ARM_LINK_RADIUS + 1e-4, 0.0, 0, 0, 0] + [0] * 6 + [0]
    _, d = run(x0, 0.3, n=60, push_force=(0.0, -MAX_ARM_FORCE))
    assert d["force"][-1] == pytest.approx([0.0, MAX_ARM_FORCE], abs=1e-6)
    assert 0 < d["depth"][-1] < 1e-3


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_momentum_conserved_through_an_impact(square, mu):
    run = _coupled(square, {"table_mu": 0.0, "contact_mu": mu})
    # The link flies in obliquely and spinning, hits the square off-centre.
    x0 = [-0.14, 0.03, 0.4, 0.3, -0.05, 2.0] + [0.0, 0.0, 0.1, 0.0, 0.0, 0.0] + [0]
    xs, d = run(x0, 0.6)
    assert d["depth"].max() > 1e-6  # there was an impact
    assert np.hypot(xs[9, -1], xs[10, -1]) > 0.05 and abs(xs[11, -1]) > 0.05  # the square was knocked
    np.testing.assert_allclose(d["momentum"], np.broadcast_to(d["momentum"][0], d["momentum"].shape), atol=1e-9)


@pytest.mark.parametrize("start", [
    [-0.14, 0.03, 0.4, 0.0, 0.0, 0.0],     # oblique, onto a face near a corner
    [-0.12, 0.0, math.pi / 2, 0.0, 0.0, 0.5],  # flat onto a face, spinning
    [-0.13, 0.1, -0.7, 0.0, 0.0, 0.0],     # onto the corner
])
def test_passivity_link_driven_in_and_released(square, start):
    """Pushed towards the square for 0.15 s and released: the pair never holds more energy than it was given."""
    run = _coupled(square)
    x0 = start + [0.0] * 6 + [0]
    push = (6.0 * math.cos(0.0), 0.0)
    xs1, d1 = run(x0, 0.15, n=150, push_force=push)
    xs2, d2 = run(xs1[:, -1], 0.5, n=300)
    energy = np.concatenate([d1["energy"], d2["energy"]])
    work = np.concatenate([xs1[12], xs2[12]])
    assert max(d1["depth"].max(), d2["depth"].max()) > 1e-6
    excess = energy - work - energy[0]
    assert excess.max() <= 1e-9
    assert energy[-1] < work[-1]  # and something was lost


def test_elastic_contact_gives_back_no_more_than_it_took(square):
    """Without damping and friction, the energy after the impact is at most that before it."""
    run = _coupled(square, {"table_mu": 0.0, "contact_mu": 0.0, "contact_damping": 0.0})
    x0 = [-0.14, 0.03, 0.4, 0.3, -0.05, 2.0] + [0.0] * 6 + [0]
    _, d = run(x0, 0.6)
    assert d["depth"][-1] == 0.0 and d["depth"].max() > 0
    assert d["energy"][-1] <= d["energy"][0] * (1 + 1e-6)
    print(f"elastic impact: energy out/in = {d['energy'][-1] / d['energy'][0]:.9f}")


def _object_run(spec, force, t_end, x0=None, n=2000):
    f = object_dynamics_function()
    x, fp = ca.SX.sym("x", 6), ca.SX.sym("f", 3)
    prm = [spec.mass, spec.inertia, spec.table.mu, spec.table.stiction_velocity, spec.table.gravity,
           spec.friction_radius]
    grid = np.linspace(0, t_end, n + 1)[1:]
    integ = ca.integrator("I", "cvodes", {"x": x, "p": fp, "ode": f(x, fp, prm)}, 0.0, grid,
                          {"abstol": 1e-12, "reltol": 1e-10, "max_num_steps": 100000})
    x0 = np.zeros(6) if x0 is None else x0
    return np.concatenate([[0.0], grid]), np.hstack([x0[:, None], np.asarray(integ(x0=x0, p=force)["xf"])])


def test_released_object_decelerates_at_mu_g(square):
    mu, g, m = square.table.mu, square.table.gravity, square.mass
    _, xs = _object_run(square, [2 * mu * m * g, 0, 0], 0.2, n=10)
    t, xs = _object_run(square, [0, 0, 0], 0.3, x0=xs[:, -1], n=3000)
    v = xs[3]
    v0 = v[0]
    window = (v < 0.9 * v0) & (v > 0.1 * v0)
    a = -np.polyfit(t[window], v[window], 1)[0]
    assert a == pytest.approx(mu * g, rel=0.02)
    assert abs(xs[4]).max() < 1e-12 and abs(xs[5]).max() < 1e-12


@pytest.mark.parametrize("fraction", [0.5, 0.75, 0.9])
def test_below_breakaway_the_object_creeps_slower_than_1mm_per_s(square, fraction):
    mu, g, m = square.table.mu, square.table.gravity, square.mass
    _, xs = _object_run(square, [fraction * mu * m * g, 0, 0], 2.0, n=200)
    creep = xs[3, -1]
    assert 0 < creep < 1e-3
    print(f"creep at {fraction:.0%} of breakaway: {creep * 1e3:.3f} mm/s")


def test_spinning_object_stops_at_uniform_pressure_torque(square):
    """Friction torque while spinning = mu m g times the mean radius (uniform pressure)."""
    mu, g, m = square.table.mu, square.table.gravity, square.mass
    t, xs = _object_run(square, [0, 0, 0], 0.1, x0=np.array([0, 0, 0, 0, 0, 5.0]), n=1000)
    w = xs[5]
    window = (w < 4.5) & (w > 0.5)
    alpha = -np.polyfit(t[window], w[window], 1)[0]
    from reference import square_mean_radius

    side = 0.1
    assert alpha == pytest.approx(mu * m * g * square_mean_radius(side) / (m * side ** 2 / 6), rel=0.02)
