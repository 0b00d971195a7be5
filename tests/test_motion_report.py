"""The run's motion report (``hull.motion``): estimated and true displacement per attempt (issue 17)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from shapely.affinity import affine_transform, translate
from shapely.geometry import Point
from synthetic_evidence import SHAPES, accumulating_pushes, make_evidence

from octocosim.run.motion_report import motion_report


@pytest.mark.parametrize("name, seed", [("square", 11), ("pentagon", 12)])
def test_the_report_gives_the_true_displacement_and_an_estimate_within_1_mm_and_10_mrad(name, seed):
    shape = translate(SHAPES[name](), 0.6, 0.3)
    rng = np.random.default_rng(seed)
    motion = accumulating_pushes(shape, rng, 4)
    ev, _ = make_evidence(shape, 120, 60, rng, poses=motion, corner_fraction=0.3, normal_noise=0.03)
    c0 = np.array(shape.centroid.coords[0])
    # the object FMU's pose output: its reference point (here the centroid) and heading, per attempt
    world = [(*affine_transform(Point(c0), [np.cos(m[2]), -np.sin(m[2]), np.sin(m[2]), np.cos(m[2]),
                                            m[0], m[1]]).coords[0], 0.2 + m[2]) for m in motion]
    rec = SimpleNamespace(evidence=ev, attempt_of=[(1, a + 1) for a in range(4)], true_poses=world)
    rep = motion_report(rec, radius=0.01)
    assert rep["attempts"] == [[1, 1], [1, 2], [1, 3], [1, 4]]
    true = np.array(rep["true"])
    # the truth, by shapely: where each push takes the report's reference point (near the centroid)
    for m, t in zip(motion, true):
        assert t[2] == pytest.approx(m[2], abs=1e-6)   # reported to 1e-6
    moved = [np.array(affine_transform(Point(c0), [np.cos(m[2]), -np.sin(m[2]), np.sin(m[2]), np.cos(m[2]),
                                                   m[0], m[1]]).coords[0]) - c0 for m in motion]
    assert np.allclose(true[:, :2], moved, atol=2e-4)   # the reference point is the model's centroid, not c0
    assert rep["position_error_max_m"] < 1e-3 and rep["heading_error_max_rad"] < 0.01
    # the shape in the object's frame (the first attempt's), point by point with its uncertainty: each
    # point within its uncertainty (and the estimate's millimetre) of the true outline, by shapely
    b, u = np.array(rep["boundary"]), np.array(rep["boundary_uncertainty_m"])
    assert len(b) == len(u) > 50 and np.all(u > 0)
    gap = shapely.distance(shape.boundary, shapely.points(b))
    assert np.all(gap <= u + 1e-3)
    assert np.median(u) < 0.01                          # 120 contacts round a 0.1 m object


def test_fewer_than_two_attempts_give_no_report():
    shape = translate(SHAPES["square"](), 0.6, 0.3)
    ev, _ = make_evidence(shape, 30, 10, np.random.default_rng(1))
    assert motion_report(SimpleNamespace(evidence=ev, attempt_of=[(1, 1)], true_poses=[(0.6, 0.3, 0.0)]),
                         radius=0.01) is None


def test_the_motion_estimate_leaves_the_inverse_convex_hull_the_model(tmp_path):
    """hull.motion gathers touch evidence, but with hull.method ich the run is the run without it: the
    same second base pose (placed clear of the inverse convex hull, not of the evidence model's reach)
    and the same polygons (the evidence model, which the run used to report in their place, differs
    from them)."""
    from octocosim.run.scenario_run import simulate

    from reference import SCENARIOS

    short = {"sequence.positions": 2, "sequence.attempts_per_position": 1}   # the base moves once
    plain = simulate(SCENARIOS / "square_4link.yaml", short)
    moving = simulate(SCENARIOS / "square_4link.yaml", {**short, "hull.motion": True})
    assert plain.status == moving.status == "completed"
    assert moving.base_poses == plain.base_poses
    assert moving.area_errors == plain.area_errors
    assert all(a["polygon"].equals(b["polygon"]) for a, b in zip(moving.models, plain.models))
    assert moving.touch_models and moving.motion and "estimated" in moving.motion
    assert not moving.touch_models[-1].polygon.equals(moving.models[-1]["polygon"])
