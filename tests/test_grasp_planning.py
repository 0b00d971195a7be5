"""Whole-arm grasp planning (octocosim/grasp_planning.py) with the 30-link arm.

The object lies beside the straight arm as in scenarios/cuboid_30link.yaml:
base at the origin heading along +x, the object's centre 0.75 m out and its
lower side 15 mm above the arm's axis (5 mm clear of the 10 mm capsules).

Expected quality: whatever the grasp, the base motor alone balances the
moment of the disturbance about the base, so a scaled unit wrench
``u = (fx, fy, tz / L)`` needs ``|r x F + tz| <= tau_max`` with ``r`` the
object's centre from the base, and the largest such moment over ``|u| = 1``
is ``sqrt(|r|**2 + L**2)``.  The ball measure can therefore not exceed
``tau_max / sqrt(|r|**2 + L**2)``; a good wrap reaches it (the distal links
then hold the object more firmly than the base can).
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, box

from octocosim.files.object_file import load_object
from octocosim.grasp.wrap_geometry import chain_points, wrap_guess
from octocosim.grasp.wrap_planning import evaluate_grasp, plan_grasp
from octocosim.physics.arm import arm_parameter, example_arm, load_arm

POSE = (0.75, 0.075, 0.0)


@pytest.fixture(scope="module")
def arm30(models_dir):
    return load_arm(models_dir / "arm_30link.yaml", base_pose=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def plans(arm30, models_dir):
    out = {}
    for name, path in (("square", "square_200g.yaml"), ("circle", "circle.yaml")):
        poly = load_object(models_dir / path).polygon(POSE)
        out[name] = (poly, plan_grasp(arm30, poly))
    return out


def base_bound(arm, poly):
    r = np.asarray(poly.centroid.coords[0]) - np.asarray(arm.base_pose[:2])
    L = float(np.max(np.linalg.norm(np.asarray(poly.exterior.coords) - poly.centroid.coords[0], axis=1)))
    return arm_parameter(arm, "torque_limit")[0] / np.hypot(np.linalg.norm(r), L)


def test_chain_points_match_the_arm(arm30):
    q = np.random.default_rng(0).uniform(-1, 1, arm30.n)
    assert np.allclose(chain_points(arm30, q), arm30.link_points(q), atol=1e-12)


@pytest.mark.parametrize("name", ["square", "circle"])
def test_plan_wraps_without_penetration(plans, arm30, name):
    poly, plan = plans[name]
    assert plan.success, plan.status
    r = arm_parameter(arm30, "radius")
    pts = arm30.link_points(plan.q)
    # No capsule reaches 0.5 mm into the object (independent shapely check).
    inner = poly.buffer(-5e-4)
    for k in range(arm30.n):
        capsule = LineString(pts[k:k + 2]).buffer(r[k], quad_segs=64)
        assert not capsule.intersects(inner), f"link {k + 1} penetrates"
    assert plan.model.penetration < 5e-4
    assert np.all(plan.q >= arm_parameter(arm30, "q_min") - 1e-9)
    assert np.all(plan.q <= arm_parameter(arm30, "q_max") + 1e-9)
    assert len(plan.model.contact_links) >= 5


@pytest.mark.parametrize("name", ["square", "circle"])
def test_plan_quality_reaches_base_bound(plans, arm30, name):
    poly, plan = plans[name]
    bound = base_bound(arm30, poly)
    assert plan.quality > 0
    assert plan.quality <= bound * (1 + 1e-6)
    assert plan.quality >= 0.97 * bound
    assert plan.model.squeeze > 0          # the wrap can preload every contact
    # The NLP's own figure: 1 N along every disturbance needs at most t of the motors' torque.
    assert 0 < plan.torque_ratio < 1


def test_wrap_guess_touches_without_penetration(arm30, models_dir):
    poly = load_object(models_dir / "square_200g.yaml").polygon(POSE)
    q, links = wrap_guess(arm30, poly)
    ev = evaluate_grasp(arm30, q, poly)
    assert ev.penetration < 1e-6
    assert len(links) >= 5 and links[0] >= 15   # the approach links stay straight


def test_evaluate_hand_made():
    arm = example_arm(2)       # two 0.1 m links along x, radius 0.02 m
    ev = evaluate_grasp(arm, [0.0, 0.0], box(0.05, 0.02, 0.15, 0.12))
    assert ev.contact_links == [1, 2]
    assert all(np.allclose(c.normal, [0.0, 1.0]) for c in ev.contacts)
    # Link 1 is flat under the box from x = 0.05 to 0.1, link 2 from 0.1 to 0.15: two ends each.
    xs = sorted(round(float(c.point[0]), 6) for c in ev.contacts)
    assert xs == [0.05, 0.1, 0.1, 0.15]
    assert ev.epsilon == 0.0 and ev.penetration == pytest.approx(0.0, abs=1e-12)
    ev = evaluate_grasp(arm, [0.0, 0.0], box(0.05, 0.015, 0.15, 0.12))
    assert ev.penetration == pytest.approx(0.005, abs=1e-6)


def test_re_evaluation_on_a_different_object(plans, arm30):
    """The plan against an object 1 mm larger or smaller than the model it was planned on."""
    poly, plan = plans["square"]
    bigger = evaluate_grasp(arm30, plan.q, poly.buffer(1e-3, join_style=2))
    assert bigger.penetration == pytest.approx(1e-3, abs=3e-4)
    smaller = evaluate_grasp(arm30, plan.q, poly.buffer(-1e-3, join_style=2))
    assert smaller.penetration == 0.0 and smaller.epsilon == 0.0 and not smaller.contacts
    # Within a contact tolerance that covers the model error, the grasp is back.
    loose = evaluate_grasp(arm30, plan.q, poly.buffer(-1e-3, join_style=2), tol=3e-3)
    assert loose.epsilon > 0.9 * plan.quality


def test_the_pre_grasp_shape_leaves_the_straight_arm_clear_at_a_sharp_corner(arm30):
    """A triangle's corner 3 mm off the straight 30-link arm (seed 2030's placement triangle after its
    fixed run ended there): grown by half the gap with a mitre, its corner reached the arm and the
    pre-grasp's wrap refused to start ("the straight arm already touches the object")."""
    from shapely import affinity
    from shapely.geometry import Polygon

    from octocosim.grasp.wrap_planning import wrap_configuration
    from octocosim.run.grasp_run import _clearance, pregrasp_shape

    r = float(np.max(arm_parameter(arm30, "radius")))
    side = 0.1
    tri = Polygon([(0.0, 0.0), (-side / 2, side * np.sqrt(3) / 2), (side / 2, side * np.sqrt(3) / 2)])
    tri = affinity.translate(tri, 0.6, r + 0.003)
    gap = _clearance(arm30, tri, np.zeros(arm30.n), r)
    assert gap == pytest.approx(0.003, abs=1e-9)
    naive = tri.buffer(0.5 * gap, join_style=2)
    assert _clearance(arm30, naive, np.zeros(arm30.n), r) < 2e-4      # the old pre-grasp shape touched
    with pytest.raises(ValueError, match="already touches"):
        wrap_configuration(arm30, naive)
    grown = pregrasp_shape(arm30, tri, 0.01, r)
    assert grown is not None and grown.contains(tri)
    assert _clearance(arm30, grown, np.zeros(arm30.n), r) >= 0.5 * gap - 1e-6
    q = wrap_configuration(arm30, grown)
    assert q.shape == (arm30.n,) and np.all(np.isfinite(q))


def test_the_plan_converges_on_a_disc_where_a_placement_run_left_it(arm30, models_dir):
    """Seed 2030's 30-link placement disc at the end of its fixed run: at IPOPT's 500 iterations
    the plan stopped unconverged (epsilon 0, 'Maximum_Iterations_Exceeded'); it converges within
    the default, to at least half the base motor's bound (``base_bound``)."""
    disc = load_object(models_dir / "circle.yaml").polygon((0.40078346, 0.07611070, 2.89345773))
    plan = plan_grasp(arm30, disc)
    assert plan.success, plan.status
    assert plan.quality > 0.5 * base_bound(arm30, disc)
