"""The MuJoCo baseline (octocosim/bench_mujoco.py): the scene is the arm file's arm, and MuJoCo is a dynamics oracle.

MuJoCo's composite-rigid-body mass matrix and recursive Newton-Euler
inverse dynamics are an implementation independent of octocosim's CasADi
RNEA, so agreement to rounding validates both the scene and octocosim's
arm dynamics (armature included).
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from octocosim.bench.mujoco_scene import mujoco_scene_xml, run_case
from octocosim.files.object_file import load_object
from octocosim.physics.arm import load_arm

CASES = [("arm_4link", "square_200g", (0.1323, 0.1333, 0.35)), ("arm_30link", "cuboid", (0.6118, 0.2925, 0.35))]


def _scene(models_dir, arm_name, obj_name, pose, base_pose=(0.0, 0.0, 0.0)):
    arm = load_arm(models_dir / f"{arm_name}.yaml", base_pose=base_pose)
    obj = load_object(models_dir / f"{obj_name}.yaml")
    model = mujoco.MjModel.from_xml_string(mujoco_scene_xml(arm.spec, obj, pose, base_pose))
    return arm, obj, model


@pytest.mark.parametrize("arm_name,obj_name,pose", CASES)
def test_scene_parameters_are_the_files(models_dir, arm_name, obj_name, pose):
    arm, obj, m = _scene(models_dir, arm_name, obj_name, pose)
    n, spec = arm.n, arm.spec
    links = slice(1, n + 1)  # body 0 is the world
    assert m.nu == n and m.nv == n + 6
    np.testing.assert_allclose(m.body_mass[links], spec.link_array("mass"), rtol=1e-12)
    np.testing.assert_allclose(m.body_inertia[links, 2], spec.link_array("inertia"), rtol=1e-12)
    np.testing.assert_allclose(m.body_ipos[links, 0], spec.link_array("com"), rtol=1e-12)
    np.testing.assert_allclose(m.dof_armature[:n], spec.link_array("armature"), rtol=0, atol=0)
    np.testing.assert_allclose(m.dof_damping[:n], spec.link_array("viscous"), rtol=1e-12)
    np.testing.assert_allclose(m.dof_frictionloss[:n], spec.link_array("coulomb"), rtol=1e-12)
    np.testing.assert_allclose(m.jnt_range[:n], np.column_stack([spec.link_array("q_min"), spec.link_array("q_max")]))
    lim = spec.link_array("torque_limit")
    np.testing.assert_allclose(m.actuator_ctrlrange, np.column_stack([-lim, lim]))
    np.testing.assert_allclose(m.actuator_dynprm[:, 0], spec.link_array("motor_time_constant"))
    # The object: mass and planar inertia of the file, footprint of its shape.
    assert m.body_mass[n + 1] == pytest.approx(obj.mass, rel=1e-12)
    assert m.body_inertia[n + 1, 2] == pytest.approx(obj.inertia, rel=1e-12)
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    assert m.geom_type[box] == mujoco.mjtGeom.mjGEOM_BOX
    v = obj.vertices
    np.testing.assert_allclose(2 * m.geom_size[box, :2], v.max(axis=0) - v.min(axis=0), rtol=1e-12)
    caps = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"link{i + 1}") for i in range(n)]
    np.testing.assert_allclose(m.geom_size[caps, 0], spec.link_array("radius"))
    # Contacts: link-object and object-table only.
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")

    def collide(a, b):
        return bool(m.geom_contype[a] & m.geom_conaffinity[b] or m.geom_contype[b] & m.geom_conaffinity[a])

    assert collide(caps[0], box) and collide(box, table)
    assert not collide(caps[0], caps[-1]) and not collide(caps[0], table)


@pytest.mark.parametrize("obj_name,geom", [("circle", "mjGEOM_CYLINDER"), ("triangle", "mjGEOM_MESH"),
                                           ("l_shape", "mjGEOM_MESH")])
def test_other_shapes_load(models_dir, obj_name, geom):
    _, obj, m = _scene(models_dir, "arm_4link", obj_name, (0.3, 0.1, 0.2))
    types = {int(m.geom_type[g]) for g in range(m.ngeom) if (m.geom(g).name or "").startswith("object")}
    assert types == {int(getattr(mujoco.mjtGeom, geom))}
    assert m.body_mass[-1] == pytest.approx(obj.mass) and m.body_inertia[-1, 2] == pytest.approx(obj.inertia)


@pytest.mark.parametrize("arm_name,obj_name,pose", CASES)
def test_mujoco_is_a_dynamics_oracle(models_dir, arm_name, obj_name, pose):
    """mj_fullM and mj_inverse agree with arm.mass_matrix and arm.inverse_dynamics to 1e-9 relative."""
    arm, _, m = _scene(models_dir, arm_name, obj_name, pose, base_pose=(0.1, -0.2, 0.7))
    d = mujoco.MjData(m)
    n = arm.n
    off = mujoco.mjtDisableBit
    m.opt.disableflags |= int(off.mjDSBL_CONTACT) | int(off.mjDSBL_FRICTIONLOSS) | int(off.mjDSBL_LIMIT)
    visc = arm.spec.link_array("viscous")
    rng = np.random.default_rng(15)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2.5, 2.5, n), rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)
        d.qpos[:n], d.qvel[:] = q, 0.0
        d.qvel[:n], d.qacc[:] = qd, 0.0
        d.qacc[:n] = qdd
        mujoco.mj_inverse(m, d)
        full = np.zeros((m.nv, m.nv))
        try:
            mujoco.mj_fullM(m, d, full)  # MuJoCo 4
        except TypeError:
            mujoco.mj_fullM(m, full, d.qM)  # MuJoCo 3
        ours = arm.mass_matrix(q)
        assert np.max(np.abs(full[:n, :n] - ours)) <= 1e-9 * np.max(np.abs(ours))
        assert not full[:n, n:].any()  # the object is a separate tree
        # qfrc_inverse is what the motors must add: the rigid-body torque plus MuJoCo's joint damping.
        tau = arm.inverse_dynamics(q, qd, qdd) + visc * qd
        assert np.max(np.abs(d.qfrc_inverse[:n] - tau)) <= 1e-9 * np.max(np.abs(tau))


def test_short_run_touches_and_pushes_the_box():
    """Straight 4-link arm, 2 s: the base sweep meets the square, the detector stops it, the square moves."""
    r = run_case(4, 2.0, q0=np.zeros(4), record_every=10)
    assert r.contact_steps > 0 and r.first_contact < 1.9
    assert r.detections >= 1
    assert 2e-4 < r.box_displacement < 0.02
    assert r.peak_torque_ratio <= 1.0 + 1e-12
    assert r.extra["warnings"] == 0
    tr = r.extra["trace"]
    assert np.all(np.isfinite(tr))
    assert np.max(np.abs(tr[:, 1:5] - tr[:, 5:9])) < 0.1  # tracking: the arm follows its references
    assert set(r.split) == {"mujoco", "controller", "sequence", "detector", "python"}
    assert sum(r.split.values()) == pytest.approx(r.wall_time, rel=1e-6)
    # Sweeping through the contact pushes the square further.
    push = run_case(4, 2.0, q0=np.zeros(4), stop_on_contact=False)
    assert push.box_displacement > r.box_displacement
