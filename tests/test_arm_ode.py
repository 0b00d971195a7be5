"""The arm as an OdeModel (the FMU's contract): layout, motor lag, friction, joint limits."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from octocosim.files.arm_file import arm_parameter_names
from octocosim.physics.arm import LIMIT_DEFLECTION, example_arm, load_arm


@pytest.fixture(scope="module")
def arm3():
    return example_arm(3, base_pose=(0.2, -0.1, 0.4), gravity=(1.5, -9.81)).compile()


@pytest.fixture(scope="module")
def model3(arm3):
    m = arm3.ode_model()
    m.check()
    return m


def test_variable_layout(model3):
    n = 3
    assert [v.name for v in model3.states] == (
        [f"q[{i}]" for i in (1, 2, 3)] + [f"qd[{i}]" for i in (1, 2, 3)] + [f"tau_motor[{i}]" for i in (1, 2, 3)])
    assert [v.name for v in model3.inputs] == (
        [f"tau_cmd[{i}]" for i in (1, 2, 3)] + [f"f_contact[{i}].{c}" for i in (1, 2, 3) for c in "xy"]
        + [f"p_contact[{i}].{c}" for i in (1, 2, 3) for c in "xy"])
    assert [v.name for v in model3.parameters] == arm_parameter_names(n)
    names = [v.name for v in model3.outputs]
    assert names[:9] == [f"{s}[{i}]" for s in ("angle", "rate", "torque") for i in (1, 2, 3)]
    assert names[9:17] == [f"point[{j}].{c}" for j in range(4) for c in "xy"]
    assert names[17:] == [f"point_velocity[{j}].{c}" for j in range(4) for c in "xy"]
    assert all(v.unit for v in model3.states + model3.inputs + model3.parameters + model3.outputs
               if not v.name.startswith("xx"))


def test_parameter_start_values_come_from_the_arm(arm3, model3):
    np.testing.assert_array_equal(model3.p0, arm3.p)
    assert model3.p0[model3.index("parameters", "base.heading")] == 0.4


def test_no_direct_feedthrough(model3):
    assert model3.out.jac_sparsity(0, 1).nnz() == 0


def _split(n, x):
    return x[:n], x[n:2 * n], x[2 * n:]


def test_rhs_and_outputs_match_the_arm(arm3, model3):
    n, rng = 3, np.random.default_rng(5)
    spec = arm3.spec
    q = rng.uniform(-1, 1, n)  # inside the joint limits
    qd, tm = rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)
    tau_cmd = np.array([5.0, -0.3, -7.0])  # two beyond the torque limit
    pts = arm3.link_points(q)
    fc = rng.uniform(-3, 3, (n, 2))
    pc = pts[:-1] + 0.5 * (pts[1:] - pts[:-1])
    u = np.concatenate([tau_cmd, fc.ravel(), pc.ravel()])
    x = np.concatenate([q, qd, tm])
    xdot = np.array(model3.rhs(x, u, model3.p0)).ravel()
    friction = spec.link_array("viscous") * qd + spec.link_array("coulomb") * np.tanh(qd / spec.coulomb_velocity)
    np.testing.assert_allclose(xdot[:n], qd)
    expected_qdd = arm3.forward_dynamics(q, qd, tm - friction, np.hstack([fc, pc]))
    np.testing.assert_allclose(xdot[n:2 * n], expected_qdd, rtol=1e-10, atol=1e-10)
    limit = spec.link_array("torque_limit")
    np.testing.assert_allclose(xdot[2 * n:], (np.clip(tau_cmd, -limit, limit) - tm)
                               / spec.link_array("motor_time_constant"))
    y = np.array(model3.out(x, u, model3.p0)).ravel()
    np.testing.assert_allclose(y[:n], q)
    np.testing.assert_allclose(y[n:2 * n], qd)
    np.testing.assert_allclose(y[2 * n:3 * n], tm - friction)
    np.testing.assert_allclose(y[3 * n:3 * n + 2 * (n + 1)], pts.ravel(), atol=1e-14)
    np.testing.assert_allclose(y[3 * n + 2 * (n + 1):], arm3.point_velocities(q, qd).ravel(), atol=1e-12)


def test_joint_limit_stops_the_joint(models_dir):
    arm = load_arm(models_dir / "arm_4link.yaml")
    m = arm.ode_model()
    n, spec = arm.n, arm.spec
    u = np.zeros(5 * n)
    u[1] = spec.links[1].torque_limit * 3  # saturated push on joint 2 towards q_max
    rhs = ca.Function("f", [m.rhs.sx_in(0)], [m.rhs(m.rhs.sx_in(0), u, m.p0)])
    sol = solve_ivp(lambda t, x: np.array(rhs(x)).ravel(), (0, 1.5), m.x0, method="LSODA",
                    rtol=1e-8, atol=1e-10, max_step=0.01)
    assert sol.success
    q2 = sol.y[1]
    q_max = spec.links[1].q_max
    assert q2.max() > q_max  # it reached the limit ...
    # ... and did not run through it: the joint arrives at speed after a 2.6 rad swing under full
    # torque (an undamped stop of this stiffness would let it 0.3 rad past); the damper holds it close.
    assert q2.max() < q_max + 0.1
    # Resting against the stop, the spring balances the motor torque.
    assert q2[-1] == pytest.approx(q_max + LIMIT_DEFLECTION, abs=0.3 * LIMIT_DEFLECTION)
