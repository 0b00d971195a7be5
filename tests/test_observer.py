"""The generalised-momentum observer (octocosim.controller.momentum_observer), checked against Pinocchio and the arm FMU."""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.controller.impedance import JointImpedanceController, impedance_gains
from octocosim.controller.momentum_observer import MomentumObserver, momentum_function
from octocosim.fmu import build_fmu
from octocosim.fmu.instance import FMUInstance
from octocosim.physics.arm import load_arm

from reference import pinocchio_chain, pinocchio_external_forces


@pytest.mark.parametrize("arm_file, gravity", [("arm_4link.yaml", (0.0, 0.0)), ("arm_4link.yaml", (0.4, -9.81)),
                                               ("arm_30link.yaml", (0.0, -1.0))])
def test_momentum_and_beta_match_pinocchio(models_dir, arm_file, gravity):
    """p = M(q) qd and beta = g(q) - C(q, qd)^T qd, with C Pinocchio's Coriolis matrix."""
    import pinocchio as pin

    arm = load_arm(models_dir / arm_file, gravity=gravity)
    model = pinocchio_chain(arm.spec, gravity=gravity)
    data = model.createData()
    f = momentum_function(arm.n)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-1.5, 1.5, arm.n), rng.uniform(-2.0, 2.0, arm.n)
        mom, beta = (np.array(v).ravel() for v in f(q, qd, arm.p))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, qd)
        g = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(mom, M @ qd, atol=1e-10)
        np.testing.assert_allclose(beta, g - C.T @ qd, atol=1e-9)


def _drive(arm, fmu, seconds, force_link=None, force=(0.0, 0.0), point=None, gain=100.0):
    """Sweep joint 1 of the arm FMU under the impedance controller; optionally push link `force_link`
    (1-based) with a constant world force at a world point.  Returns the measured angles and the
    observer's residual at the end."""
    n, h = arm.n, 0.001
    model = arm.ode_model()
    start = {v.name: v.start for v in model.parameters}
    names = [v.name for v in model.inputs]
    inst = FMUInstance(fmu, "cs", start, names, [v.name for v in model.outputs])
    ctrl = JointImpedanceController(arm, impedance_gains(arm, 20.0), h)
    obs = MomentumObserver(arm, h, gain)
    if force_link is not None:
        k = force_link
        for name, v in ((f"f_contact[{k}].x", force[0]), (f"f_contact[{k}].y", force[1]),
                        (f"p_contact[{k}].x", point[0]), (f"p_contact[{k}].y", point[1])):
            inst.inputs[names.index(name)] = v
    worst = 0.0
    for step in range(int(round(seconds / h))):
        out = inst.outputs
        q, qd, tau = out[:n], out[n:2 * n], out[2 * n:3 * n]
        r = obs.update(q, qd, tau)
        worst = max(worst, float(np.max(np.abs(r))))
        t = step * h
        # Joint 1 keeps moving, so the whole chain is dynamic; the reference starts smoothly (zero
        # rate and acceleration), as the sequence's sweeps do.
        q_ref, qd_ref, qdd_ref = np.zeros(n), np.zeros(n), np.zeros(n)
        q_ref[0] = 0.2 * (t - np.sin(2.0 * t) / 2.0)
        qd_ref[0] = 0.2 * (1.0 - np.cos(2.0 * t))
        qdd_ref[0] = 0.4 * np.sin(2.0 * t)
        inst.inputs[:n] = ctrl(q, qd, tau, q_ref, qd_ref, qdd_ref)
        inst.write_inputs()
        inst.do_step(h)
    out = inst.outputs
    return out[:n].copy(), obs.update(out[:n], out[n:2 * n], out[2 * n:3 * n]), worst


@pytest.fixture(scope="module")
def arm4_fmu(models_dir):
    arm = load_arm(models_dir / "arm_4link.yaml")
    return arm, build_fmu(arm.ode_model(), 2, "cs")


def test_free_motion_residual_is_orders_below_a_contact(arm4_fmu):
    """Untouched, the residual is the FMU's integration and sampling error only (about 1e-6 N.m);
    a contact of 1 N at a lever of 0.1 m would read 0.1 N.m."""
    arm, fmu = arm4_fmu
    _, _, worst = _drive(arm, fmu, 1.0)
    assert worst < 1e-5


@pytest.mark.parametrize("link", [2, 3])
def test_residual_settles_to_the_generalised_contact_force(arm4_fmu, link):
    """A constant 0.8 N push on link `link` of the moving arm: the residual reaches J^T F (Pinocchio's
    external-force RNEA), and the joints beyond the pushed link read nothing."""
    import pinocchio as pin

    arm, fmu = arm4_fmu
    # The force acts at a fixed world point; it stays close to the link over the short run, and the
    # oracle uses the same point, so the lever is exact either way.
    pts = arm.link_points(np.zeros(arm.n))
    point = 0.5 * (pts[link - 1] + pts[link])
    force = (0.3, 0.8)
    q, r, _ = _drive(arm, fmu, 0.6, link, force, point, gain=100.0)
    model = pinocchio_chain(arm.spec)
    data = model.createData()
    f_ext = np.zeros((arm.n, 4))
    f_ext[link - 1] = (*force, *point)
    fs = pinocchio_external_forces(model, data, q, f_ext)
    zero = np.zeros(arm.n)
    # J^T F = rnea(q, 0, 0) - rnea(q, 0, 0, f_ext): the torques the force produces, no gravity here.
    expected = pin.rnea(model, data, q, zero, zero) - pin.rnea(model, data, q, zero, zero, fs)
    assert np.max(np.abs(expected[:link])) > 0.05
    np.testing.assert_allclose(r, expected, atol=2e-3 * np.max(np.abs(expected)))
    assert np.all(np.abs(r[link:]) < 1e-4)
