"""Move timing within the motors' torque budget (octocosim.controller.profiles.move_time)."""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.controller.impedance import JointImpedanceController, impedance_gains
from octocosim.controller.profiles import min_jerk, move_time
from octocosim.fmu import build_fmu
from octocosim.fmu.instance import FMUInstance
from octocosim.physics.arm import load_arm


def _peak_ratio(arm, q0, q1, T, samples=801):
    """Largest |computed torque| / limit along the move, sampled far more densely than move_time does."""
    limit = arm.spec.link_array("torque_limit")
    return max(float(np.max(np.abs(arm.inverse_dynamics(*min_jerk(q0, q1, T, t))) / limit))
               for t in np.linspace(0.0, T, samples))


@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.3, -0.5)], ids=["level", "tilted"])  # tilted ~3 deg
@pytest.mark.parametrize("fraction", [0.3, 0.8])
def test_move_time_spends_exactly_the_torque_budget(models_dir, gravity, fraction):
    arm = load_arm(models_dir / "arm_4link.yaml", gravity=gravity)
    q0, q1 = np.array([0.4, -0.6, 0.9, -0.2]), np.zeros(4)
    T = move_time(arm, q0, q1, fraction)
    assert 0.0 < T < np.inf
    assert _peak_ratio(arm, q0, q1, T) == pytest.approx(fraction, rel=0.01)
    assert _peak_ratio(arm, q0, q1, 0.9 * T) > fraction * 1.05  # any faster overspends


def test_move_time_edge_cases(models_dir):
    arm = load_arm(models_dir / "arm_4link.yaml")
    assert move_time(arm, np.zeros(4), np.zeros(4)) == 0.0
    heavy = load_arm(models_dir / "arm_4link.yaml", gravity=(0.0, -200.0))  # gravity alone beyond the budget
    assert move_time(heavy, np.zeros(4), np.full(4, 0.1)) == np.inf


def _straighten(arm, fmu, q0, T):
    """Track a minimum-jerk straightening of `arm` (FMU) under the impedance controller (cuboid gains)."""
    n = arm.n
    ctrl = JointImpedanceController(arm, impedance_gains(arm, 2.0, damping_inertia="free"), 0.001)
    model = arm.ode_model()
    start = {v.name: v.start for v in model.parameters}
    start.update({f"q[{i + 1}]": float(q0[i]) for i in range(n)})
    inst = FMUInstance(fmu, "cs", start, [v.name for v in model.inputs], [v.name for v in model.outputs])
    worst, peak = 0.0, 0.0
    for k in range(int((T + 0.5) / 0.001)):
        qr, qdr, qddr = min_jerk(q0, np.zeros(n), T, k * 0.001)
        out = inst.outputs
        cmd = ctrl(out[:n], out[n:2 * n], out[2 * n:3 * n], qr, qdr, qddr)
        worst = max(worst, float(np.max(np.abs(out[:n] - qr))))
        peak = max(peak, float(np.max(np.abs(cmd))))
        if worst > 0.5:
            break
        inst.inputs[:n] = cmd
        inst.write_inputs()
        inst.do_step(0.001)
    return worst, peak


def test_a_budgeted_move_keeps_the_30_link_arm_stable_where_joint_speed_timing_does_not(models_dir):
    """Straightening 30 joints from a 0.1 rad curl at the sequence's joint-speed pace asks the base
    motors for more than their 3 N.m; the saturated arm loses control (radians of error).  Timed by
    move_time, the command stays within the limit and the arm tracks to a fraction of a milliradian."""
    arm = load_arm(models_dir / "arm_30link.yaml")
    fmu = build_fmu(arm.ode_model(), 2, "cs")
    q0 = -0.1 * np.random.default_rng(1).random(arm.n)
    by_speed = max(1.875 * float(np.max(np.abs(q0))) / 0.3, 0.3)
    budgeted = move_time(arm, q0, np.zeros(arm.n), 0.5)
    assert budgeted > 1.5 * by_speed
    err_fast, peak_fast = _straighten(arm, fmu, q0, by_speed)
    err_ok, peak_ok = _straighten(arm, fmu, q0, budgeted)
    assert peak_fast == pytest.approx(3.0) and err_fast > 0.1
    assert peak_ok < 3.0 and err_ok < 1e-3
