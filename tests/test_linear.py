"""Linear models (octocosim.controller.linear_models) against independent routes: hand formulas, the mass matrix, the FMU."""

from __future__ import annotations

import control
import numpy as np
import pytest

from octocosim.controller.impedance import impedance_gains, tip_to_joint_stiffness
from octocosim.controller.linear_models import (
    closed_loop,
    impedance_parameters,
    linearise_plant,
    static_tip_stiffness,
    target_admittance,
    target_impedance,
    torque_loop,
)
from octocosim.files.scenario import load_scenario
from octocosim.physics.arm import Arm, load_arm


@pytest.mark.parametrize("k", [10.0, 20.0, 40.0])
def test_admittance_dc_gain_is_compliance(arm1, k):
    m, b, kt = impedance_parameters(impedance_gains(arm1, k), 0, lever=0.1)
    assert kt == pytest.approx(k, rel=1e-12)
    assert float(control.dcgain(target_admittance(m, b, kt))) == pytest.approx(1.0 / k, rel=0.01)
    z = target_impedance(m, b, kt)
    s = 3.0j
    assert complex(z(s)) == pytest.approx(m * s * s + b * s + kt)
    # tip units from joint units: M = I / L^2 with I about the joint (parallel axis)
    spec = arm1.spec.links[0]
    assert m == pytest.approx((spec.inertia + spec.mass * spec.com ** 2) / 0.1 ** 2)


def test_plant_against_mass_matrix(arm4):
    """Acceleration rows of the linearised ODE (articulated-body algorithm) are M^-1 from the RNEA mass matrix."""
    q0 = np.array([0.3, -0.5, 0.2, 0.4])
    g = linearise_plant(arm4, q0, friction="viscous")
    n = 4
    Minv = np.linalg.inv(arm4.mass_matrix(q0))
    A = np.asarray(g.A)
    assert np.allclose(A[n:2 * n, 2 * n:], Minv, rtol=1e-9, atol=1e-9)
    visc = arm4.spec.link_array("viscous")
    assert np.allclose(A[n:2 * n, n:2 * n], -Minv * visc, atol=1e-9)
    tau_m = arm4.spec.link_array("motor_time_constant")
    assert np.allclose(np.asarray(g.B)[2 * n:, :n], np.diag(1 / tau_m))
    # tip force column: M^-1 J^T
    tip = arm4.link_points(q0)[n]
    J = arm4.point_jacobian(q0, n, tip)
    assert np.allclose(np.asarray(g.B)[n:2 * n, n:], Minv @ J.T, atol=1e-9)
    # the tangent friction adds coulomb / coulomb_velocity of viscous damping
    gt = linearise_plant(arm4, q0, friction="tangent")
    extra = arm4.spec.link_array("coulomb") / arm4.spec.coulomb_velocity
    assert np.allclose(np.asarray(gt.A)[n:2 * n, n:2 * n], -Minv * (visc + extra), atol=1e-8)


def test_blocked_torque_loop_matches_hand_transfer_function(arm4):
    """Blocked joint, continuous PI on a first-order motor: (s(1+kp) + ki) / (T s^2 + (1+kp) s + ki)."""
    g = impedance_gains(arm4, 20.0, 1.0, 2.0, 40.0)
    T = arm4.spec.links[0].motor_time_constant
    hand = control.tf([3.0, 40.0], [T, 3.0, 40.0])
    model = torque_loop(arm4, g, 0, dt=None)
    w = 2 * np.pi * np.array([0.5, 5.0, 20.0, 50.0])
    a = np.asarray(model.frequency_response(w).complex).ravel()
    b = np.asarray(hand.frequency_response(w).complex).ravel()
    assert np.allclose(a, b, rtol=1e-9)
    # the discrete model lags more, by at most the hold's half sample (less inside the loop's bandwidth)
    d = np.asarray(torque_loop(arm4, g, 0, dt=0.001).frequency_response(w).complex).ravel()
    extra = np.angle(b) - np.angle(d)
    assert np.all(extra > 0) and np.all(extra < w * 0.0005)
    assert extra[-1] > 0.8 * w[-1] * 0.0005


def test_static_tip_stiffness_of_joints_in_series(arm4):
    """Tip compliance of the straight arm is sum_j r_j^2 / K_j (independent of the closed-loop matrices)."""
    lengths = arm4.spec.link_array("length")
    lever = np.cumsum(lengths[::-1])[::-1]
    g = impedance_gains(arm4, 20.0)
    expected = 1.0 / np.sum(lever ** 2 / g.stiffness)
    assert static_tip_stiffness(arm4, g) == pytest.approx(expected, rel=1e-9)
    # impedance_gains shares the compliance equally among the joints in series: the arm presents 20 N/m.
    assert expected == pytest.approx(20.0, rel=1e-12)
    assert np.allclose(g.stiffness, 4 * tip_to_joint_stiffness(20.0, lever))


def test_discrete_and_continuous_models_agree_at_low_frequency(arm1):
    g = impedance_gains(arm1, 20.0, 1.0, 2.0, 40.0, 0.001)
    sd, sc = closed_loop(arm1, g, dt=0.001), closed_loop(arm1, g, dt=None)
    assert sd.dt == 0.001 and sc.dt == 0
    assert max(abs(sd.poles())) < 1 and max(sc.poles().real) < 0
    io = (["tip_y"], ["f_tip_y"])
    assert float(control.dcgain(sd[io])) == pytest.approx(1 / 20.0, rel=1e-9)
    assert float(control.dcgain(sc[io])) == pytest.approx(1 / 20.0, rel=1e-9)
    w = np.array([1.0, 5.0, 13.7])
    a = np.asarray(sd[io].frequency_response(w).complex).ravel()
    b = np.asarray(sc[io].frequency_response(w).complex).ravel()
    assert np.allclose(a, b, rtol=0.03)


def test_discrete_closed_loop_predicts_the_fmu(arm1):
    """Coulomb-free arm FMU under the real controller against the ZOH-discretised linear closed loop."""
    from octocosim.controller.tip_stiffness import impedance_step

    s = impedance_step(arm1, impedance_gains(arm1, 20.0), parameters={"coulomb[1]": 0.0})
    err = np.abs(s.model_displacement - s.displacement).max() / np.abs(s.displacement).max()
    assert err < 0.01


def test_bad_arguments(arm1, models_dir):
    with pytest.raises(ValueError, match="friction"):
        linearise_plant(arm1, friction="coulomb")
    grav = load_arm(models_dir / "arm_1link.yaml", gravity=(0.0, -9.81))
    # at rest under gravity the motor torque balances it: still an equilibrium
    g = linearise_plant(grav, [0.0])
    assert g.nstates == 3


def _without_armature(arm):
    spec = arm.spec.model_copy(update={"links": [lk.model_copy(update={"armature": 0.0}) for lk in arm.spec.links]})
    return Arm(spec).compile()


def test_free_inertia_damping_stabilises_a_long_light_chain_at_1ms(models_dir):
    """30 links of 50 g, direct drive: damping sized for the held-joint inertia (diagonal of M) puts
    discrete poles far outside the unit circle at the 1 ms control step; sized for the free inertia
    1/(M^-1)_jj the loop stays on or inside it."""
    arm30 = _without_armature(load_arm(models_dir / "arm_30link.yaml"))
    held = impedance_gains(arm30, 2.0, 1.0, 2.0, 40.0, damping_inertia="held")
    free = impedance_gains(arm30, 2.0, 1.0, 2.0, 40.0, damping_inertia="free")
    assert np.all(free.damping < held.damping)
    assert max(abs(closed_loop(arm30, held, dt=0.001, friction="tangent").poles())) > 10
    assert max(abs(closed_loop(arm30, free, dt=0.001, friction="tangent").poles())) < 1 + 1e-3
    with pytest.raises(ValueError, match="damping_inertia"):
        impedance_gains(arm30, damping_inertia="diagonal")


@pytest.mark.parametrize("name, q0", [("straight", np.zeros(30)),
                                      ("curled", -0.1 * np.random.default_rng(1).random(30)),
                                      ("wrapped", np.r_[np.zeros(10), np.full(20, 0.3)])])
def test_cuboid_scenario_gains_are_stable_with_geared_joints(models_dir, scenarios_dir, name, q0):
    """The cuboid scenario's gains on the 30-link arm as modelled (geared joints, armature 1e-3 kg.m2)
    keep every discrete closed-loop pole inside the unit circle in the straight, curled and wrapped
    arm; without the armature the same gains leave poles outside it."""
    sc = load_scenario(scenarios_dir / "cuboid_30link.yaml")
    c = sc.controller
    arm30 = load_arm(models_dir / "arm_30link.yaml")
    args = (c.tip_stiffness, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd, c.damping_inertia)
    geared = closed_loop(arm30, impedance_gains(arm30, *args), q0=q0, dt=0.001, friction="tangent")
    assert max(abs(geared.poles())) < 1.0
    bare = _without_armature(arm30)
    direct = closed_loop(bare, impedance_gains(bare, *args), q0=q0, dt=0.001, friction="tangent")
    assert max(abs(direct.poles())) > 1.005
