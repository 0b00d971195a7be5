"""Arm dynamics against Pinocchio, and physical consistency checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from octocosim.files.arm_file import ArmSpec, LinkSpec
from octocosim.physics.arm import Arm
from octocosim.physics.rigid_body import arm_functions

from reference import pinocchio_chain, pinocchio_external_forces

SIZES = (1, 2, 4, 10, 30)
GRAVITY = (3.1, -9.81)  # non-zero along both in-plane axes


def random_spec(n: int, seed: int, friction: bool = True) -> ArmSpec:
    rng = np.random.default_rng(seed)
    links = []
    for _ in range(n):
        length = rng.uniform(0.03, 0.2)
        mass = rng.uniform(0.05, 0.6)
        links.append(LinkSpec(length=length, mass=mass, com=rng.uniform(0.0, 1.2) * length,
                              inertia=mass * length ** 2 * rng.uniform(0.02, 0.2),
                              armature=rng.choice([0.0, rng.uniform(1e-4, 2e-2)]),
                              viscous=rng.uniform(0, 0.05) * friction, coulomb=rng.uniform(0, 0.02) * friction,
                              motor_time_constant=0.02, torque_limit=3.0, q_min=-2.5, q_max=2.5, radius=0.02))
    return ArmSpec(name=f"random{n}", links=links)


@pytest.fixture(scope="session", params=SIZES, ids=[f"n{n}" for n in SIZES])
def arm_case(request):
    n = request.param
    spec = random_spec(n, seed=100 + n)
    base = (0.3, -0.2, 0.7)
    arm = Arm(spec, base_pose=base, gravity=GRAVITY).compile()
    model = pinocchio_chain(spec, base, GRAVITY)
    return arm, model, model.createData(), np.random.default_rng(n)


def random_state(rng, n):
    return rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-10, 10, n)


def random_forces(rng, arm, q):
    pts = arm.link_points(q)
    f = np.zeros((arm.n, 4))
    f[:, :2] = rng.uniform(-5, 5, (arm.n, 2))
    # Points on the segment and off it (the link's rigid extension).
    s = rng.uniform(-0.5, 1.5, arm.n)
    f[:, 2:] = pts[:-1] + s[:, None] * (pts[1:] - pts[:-1]) + rng.uniform(-0.05, 0.05, (arm.n, 2))
    return f


def test_inverse_dynamics_matches_pinocchio_rnea(arm_case):
    arm, model, data, rng = arm_case
    for _ in range(5):
        q, qd, qdd = random_state(rng, arm.n)
        expected = pin.rnea(model, data, q, qd, qdd)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), expected, rtol=1e-9, atol=1e-9)


def test_inverse_dynamics_with_external_forces_matches_pinocchio(arm_case):
    arm, model, data, rng = arm_case
    for _ in range(5):
        q, qd, qdd = random_state(rng, arm.n)
        f_ext = random_forces(rng, arm, q)
        expected = pin.rnea(model, data, q, qd, qdd, pinocchio_external_forces(model, data, q, f_ext))
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd, f_ext), expected, rtol=1e-9, atol=1e-9)
    # A later call without forces must not reuse the previous call's forces.
    q, qd, qdd = random_state(rng, arm.n)
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), pin.rnea(model, data, q, qd, qdd),
                               rtol=1e-9, atol=1e-9)


def test_mass_matrix_spd_and_matches_crba(arm_case):
    arm, model, data, rng = arm_case
    for _ in range(3):
        q, _, _ = random_state(rng, arm.n)
        m = arm.mass_matrix(q)
        upper = pin.crba(model, data, q)
        expected = np.triu(upper) + np.triu(upper, 1).T
        np.testing.assert_allclose(m, expected, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(m).min() > 0


def test_mass_matrix_times_qdd_plus_bias_is_tau(arm_case):
    arm, _, _, rng = arm_case
    q, qd, qdd = random_state(rng, arm.n)
    tau = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(arm.mass_matrix(q) @ qdd + arm.bias(q, qd), tau, rtol=1e-9, atol=1e-9)


def test_forward_then_inverse_returns_torque(arm_case):
    arm, model, data, rng = arm_case
    q, qd, _ = random_state(rng, arm.n)
    tau = rng.uniform(-2, 2, arm.n)
    f_ext = random_forces(rng, arm, q)
    for f in (None, f_ext):
        qdd = arm.forward_dynamics(q, qd, tau, f)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd, f), tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), pin.aba(model, data, q, qd, tau),
                               rtol=1e-8, atol=1e-8)


def test_kinematics_and_energy_match_pinocchio(arm_case):
    arm, model, data, rng = arm_case
    q, qd, _ = random_state(rng, arm.n)
    pin.forwardKinematics(model, data, q, qd)
    joints = np.array([data.oMi[i].translation[:2] for i in range(1, model.njoints)])
    np.testing.assert_allclose(arm.link_points(q)[:-1], joints, atol=1e-12)
    assert np.allclose(arm.link_points(q)[0], arm.base_pose[:2])
    np.testing.assert_allclose(arm.kinetic_energy(q, qd), pin.computeKineticEnergy(model, data, q, qd),
                               rtol=1e-10)
    np.testing.assert_allclose(arm.potential_energy(q), pin.computePotentialEnergy(model, data, q),
                               rtol=1e-10, atol=1e-12)


def test_point_velocities_are_derivatives_of_points(arm_case):
    arm, _, _, rng = arm_case
    q, qd, _ = random_state(rng, arm.n)
    h = 1e-6
    fd = (arm.link_points(q + h * qd) - arm.link_points(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(arm.point_velocities(q, qd), fd, atol=1e-7)


def _material_point(arm, q, q_new, k, point):
    """Where `point`, rigidly attached to link k (1-based) at q, is once the arm moves to q_new."""
    def frame(qq):
        pts = arm.link_points(qq)
        theta = arm.base_pose[2] + np.sum(qq[:k])
        c, s = np.cos(theta), np.sin(theta)
        return pts[k - 1], np.array([[c, -s], [s, c]])

    o, r = frame(q)
    o2, r2 = frame(q_new)
    return o2 + r2 @ (r.T @ (point - o))


def test_external_force_mapping_equals_virtual_work(arm_case):
    arm, _, _, rng = arm_case
    q, qd, qdd = random_state(rng, arm.n)
    f_ext = random_forces(rng, arm, q)
    gen = arm.generalized_force(q, f_ext)
    h = 1e-6
    for _ in range(3):
        dq = rng.normal(size=arm.n)
        work = 0.0
        for k in range(1, arm.n + 1):
            fx, fy, px, py = f_ext[k - 1]
            plus = _material_point(arm, q, q + h * dq, k, np.array([px, py]))
            minus = _material_point(arm, q, q - h * dq, k, np.array([px, py]))
            work += np.dot([fx, fy], (plus - minus) / (2 * h))
        np.testing.assert_allclose(gen @ dq, work, rtol=1e-6, atol=1e-8)
    # External forces enter inverse dynamics as -J^T F.
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd) - arm.inverse_dynamics(q, qd, qdd, f_ext), gen,
                               rtol=1e-9, atol=1e-9)


def test_point_jacobian_of_tip(arm_case):
    arm, _, _, rng = arm_case
    q, qd, _ = random_state(rng, arm.n)
    tip = arm.link_points(q)[-1]
    jac = arm.point_jacobian(q, arm.n, tip)
    np.testing.assert_allclose(jac @ qd, arm.point_velocities(q, qd)[-1], atol=1e-12)
    with pytest.raises(ValueError, match="link index"):
        arm_functions(arm.n).point_jacobian(arm.n + 1)


@pytest.mark.parametrize("n", [4, 10])
def test_passive_motion_conserves_energy(n):
    arm = Arm(random_spec(n, seed=7 + n, friction=False), gravity=GRAVITY).compile()
    rng = np.random.default_rng(3)
    x0 = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
    zero = np.zeros(n)

    def rhs(_, x):
        return np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], zero)])

    def energy(x):
        return arm.kinetic_energy(x[:n], x[n:]) + arm.potential_energy(x[:n])

    sol = solve_ivp(rhs, (0.0, 5.0), x0, method="DOP853", rtol=1e-11, atol=1e-11, t_eval=np.linspace(0, 5, 21))
    assert sol.success
    e = np.array([energy(x) for x in sol.y.T])
    scale = max(abs(e[0]), arm.kinetic_energy(x0[:n], x0[n:]))
    assert np.max(np.abs(e - e[0])) / scale < 1e-6
    # The motion must be non-trivial for the check to mean anything.
    assert np.ptp(sol.y[:n], axis=1).max() > 0.5

