"""The grasp executed on the FMUs (issue 18): the disturbance test, the true square's grasp, the CLI.

The grasp planned on the cuboid_30link reconstruction is in tests/test_paper_scenarios.py, beside
the session's full cuboid run it needs.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from reference import MODELS, SCENARIOS

from octocosim.cli import main
from octocosim.grasp.grasp_schedule import GraspSchedule
from octocosim.files.scenario import load_scenario
from octocosim.run.grasp_run import _plan, base_motor_force, resolve_grasp_settings, trial_settings
from octocosim.run.grasp_trial import hold_test, table_hold
from octocosim.run.scene import Scene

SQUARE_POSE = (0.75, 0.075, 0.0)  # beside the straight 30-link arm, 15 mm off its axis (tests/test_grasp_planning.py)
SQUARE_DIRECTIONS = [math.pi / 2, 3 * math.pi / 2]


def _scene(scenario, **changes):
    sc = load_scenario(SCENARIOS / scenario, {"simulation.mode": "model-exchange",
                                              "simulation.me_method": "rosenbrock", **changes})
    return Scene(sc)


def test_disturbance_alone_slips_the_object_at_the_table_friction():
    """No grasp at all: the ramp moves the object once it passes mu m g (regularised Coulomb friction)."""
    scene = _scene("square_4link.yaml", object_pose=[0.2, 0.45, 0.0])   # far beyond the straight arm's reach
    settings = resolve_grasp_settings(scene).model_copy(update={"approach_time": 0.1, "settle_time": 0.2,
                                                                "close_time": 0.1})
    limit = table_hold(scene.object_spec)
    rate = 0.2
    h = hold_test(scene, np.zeros(scene.n), scene.scenario.object_pose, 0.3, rate, 3 * limit, settings)
    assert h.reason == "translation" and h.contact_links == []
    # the ramp passes mu m g, then the object needs a moment to slide 5 mm: a few tenths of a second
    assert limit <= h.held <= limit + 0.6 * rate
    assert h.grip_offset < 1e-6


@pytest.fixture(scope="module")
def square_plan():
    """The true square's grasp planned beside the straight 30-link arm (each worker that runs a direction
    plans it: the two directions' trials can then run on two workers at once)."""
    scene = _scene("cuboid_30link.yaml", object=str(MODELS / "square_200g.yaml"), object_pose=list(SQUARE_POSE))
    settings = resolve_grasp_settings(scene)
    truth = scene.object_spec.polygon(SQUARE_POSE)
    plan = _plan(scene, "truth", truth, truth, float(scene.object_spec.contact.mu), settings, SQUARE_DIRECTIONS)
    run = trial_settings(scene, settings, plan)
    # the scenario's ramp: the base motor's force in grasp.ramp_time (8 s), 0.5 N/s here
    return scene, plan, run, base_motor_force(scene, truth) / settings.ramp_time



@pytest.mark.parametrize("k", [0, 1], ids=["push away from the arm", "push onto the arm"])
def test_grasp_of_the_true_square_holds_what_its_quality_predicts(square_plan, k):
    """Pushed up to 80 % of the prediction, the grasp must hold that much without slipping.  Both
    directions are limited by the base motor (4.0 N predicted); at the default pace (grasp.ramp_time 8 s)
    they held 4.76 and 4.70 N pushed to slipping; at twice that pace (4 s) 4.83 and 2.47 N."""
    scene, plan, run, rate = square_plan
    assert plan.success and plan.approach_clearance > 0.0
    predicted = plan.predicted[k]
    assert predicted > 1.0
    h = hold_test(scene, plan.q_reference, SQUARE_POSE, SQUARE_DIRECTIONS[k], rate, 0.8 * predicted, run,
                  q_pre=plan.q_pre, preload=plan.preload, polygon=plan.polygon)
    # the grasp holds its prediction within 20 % (the table holds mu m g of it whatever the grasp)
    assert h.reason == "limit" and h.held >= 0.8 * predicted - 1e-9
    assert h.held > 2 * table_hold(scene.object_spec)
    # closing the grasp moved the object little (it turns the square by about 0.01 rad: the goal bounds only
    # the motion while the disturbance is applied)
    assert h.grip_offset < 5e-3 and h.grip_turn < 0.1
    # and it had nearly come to rest when the push began (0.5 mm/s and 0.01 rad/s measured)
    assert h.drift_speed < 2e-3 and h.drift_rate < 0.03


# the disc where the placement study's 30-link run (seed 2030, evidence model, fixed schedule) left it
DISC_POSE = (0.40012, 0.08176, 2.92708)


def test_a_wrap_off_the_papers_placement_holds_the_disc_still(tmp_path):
    """Each joint integrating its own error (grasp.hold_internal 1) made this wrap oscillate until it let go:
    pushed with 0.01 N, the disc passed 5 mm within a second of the hold's start.  With the integral on the
    disc's motion it must stay put for two seconds under the same push."""
    path = tmp_path / "disc.yaml"
    path.write_text(f"name: disc_off_placement\narm: {MODELS / 'arm_30link.yaml'}\nobject: {MODELS / 'circle.yaml'}\n"
                    f"object_pose: {list(DISC_POSE)}\n")
    scene = Scene(load_scenario(path, {"simulation.mode": "model-exchange", "simulation.me_method": "rosenbrock"}))
    settings = resolve_grasp_settings(scene)
    assert settings.hold_internal < 1.0
    truth = scene.object_spec.polygon(DISC_POSE)
    plan = _plan(scene, "truth", truth, truth, float(scene.object_spec.contact.mu), settings, [math.pi / 2])
    run = trial_settings(scene, settings, plan)
    h = hold_test(scene, plan.q_reference, DISC_POSE, math.pi / 2, 0.01, 0.02, run, q_pre=plan.q_pre,
                  preload=plan.preload, polygon=plan.polygon)
    assert h.reason == "limit" and h.displacement < 1e-3 and abs(h.turn) < 0.01
    # the integral acted on the disc's motion (both translations; a turn only through the facets of its
    # polygon), not on the 30 joints' errors alike
    assert 2 <= h.object_freedoms <= 3


def test_the_close_stops_the_loaded_joints_and_the_next_one_where_they_are():
    g = SimpleNamespace(stiffness=np.full(4, 10.0), torque_limit=np.full(4, 10.0))
    s = GraspSchedule(np.zeros(4), np.ones(4), 1.0, 0.5, 10.0, g, 0.01, q_pre=np.full(4, 0.5), close_time=1.0,
                      stop_torque=0.1)
    s.step(0.5, np.zeros(4), errors=np.ones(4))       # the move to the pre-grasp does not stop
    assert not s.stopped.any()
    q = np.array([0.61, 0.62, 0.63, 0.64])
    ref, qd, _ = s.step(1.5, q, errors=np.array([0.5, 0.2, 0.05, 0.0]))   # joints 1-2 loaded
    assert s.stopped.tolist() == [True, True, True, False]
    assert ref[:3].tolist() == q[:3].tolist() and qd[:3].tolist() == [0.0] * 3
    assert ref[3] == pytest.approx(0.75) and qd[3] > 0       # halfway along the close's minimum-jerk move
    ref = s.step(1.7, q + 0.01, errors=np.array([0.5, 0.0, 0.0, 0.0]))[0]
    assert ref[:3].tolist() == q[:3].tolist()                # stopped joints stay where they stopped
    settle = s.step(2.2, q, errors=np.zeros(4))[0]
    assert settle.tolist() == [*q[:3].tolist(), 1.0]


@pytest.mark.parametrize("stop_force", [0.3, 0.0], ids=["the close stops on contact", "the springs yield"])
def test_a_wrap_planned_inside_the_object_closes_without_pushing_it(stop_force):
    """A grasp planned on the true square shrunk by 4 mm, as a model that lies inside the object at a face
    plans it: closed without stopping, the links meet the square early and press on by their springs (the
    hold's stiffening raises that to a push): 1.7 mm and 0.038 rad measured.  Stopping each loaded joint
    and the next one where it is (grasp.stop_force, off by default), it moved 0.3 mm and 0.002 rad."""
    scene = _scene("cuboid_30link.yaml", object=str(MODELS / "square_200g.yaml"), object_pose=list(SQUARE_POSE))
    settings = resolve_grasp_settings(scene).model_copy(update={"stop_force": stop_force})
    truth = scene.object_spec.polygon(SQUARE_POSE)
    shape = truth.buffer(-0.004, join_style=2)
    plan = _plan(scene, "model", shape, truth, float(scene.object_spec.contact.mu), settings, [math.pi / 2])
    h = hold_test(scene, plan.q_reference, SQUARE_POSE, math.pi / 2, 0.01, 0.002, trial_settings(scene, settings, plan),
                  q_pre=plan.q_pre, preload=plan.preload, polygon=plan.polygon)
    if stop_force > 0:
        assert h.stopped_joints > 0 and h.grip_offset < 0.6e-3 and h.grip_turn < 0.008
    else:
        assert h.stopped_joints == 0 and (h.grip_offset > 1e-3 or h.grip_turn > 0.02)


# the square where the placement study's 30-link run (seed 2031, evidence model, fixed schedule) left it
SQUARE_2031_POSE = (0.70367, 0.08552, 1.02516)


@pytest.mark.parametrize("friction", [0.5, 1.0], ids=["preload within half the cone", "preload on the whole cone"])
def test_a_squeeze_that_needs_the_friction_cones_edge_turns_the_object(friction):
    """The true square's wrap here touches three faces; any internal squeeze of its contacts needs 0.79 of their
    friction.  At the cone's edge the contacts slide (friction is regularised), and the squeeze turned the square
    through the settle: the grasp let go at 0.59 N of a predicted 4.26 N.  Within half the cone (the default) no
    squeeze fits, the preload is left out, and the square is at rest when the push begins."""
    path = MODELS / "square_200g.yaml"
    scene = _scene("cuboid_30link.yaml", object=str(path), object_pose=list(SQUARE_2031_POSE))
    settings = resolve_grasp_settings(scene).model_copy(update={"preload_friction": friction})
    truth = scene.object_spec.polygon(SQUARE_2031_POSE)
    plan = _plan(scene, "truth", truth, truth, float(scene.object_spec.contact.mu), settings, [math.pi / 2])
    assert plan.success and len(plan.contact_links) >= 3
    run = trial_settings(scene, settings, plan)
    h = hold_test(scene, plan.q_reference, SQUARE_2031_POSE, math.pi / 2, 0.01, 0.002, run, q_pre=plan.q_pre,
                  preload=plan.preload, polygon=plan.polygon)
    if friction < 1.0:
        assert not np.any(plan.preload)
        assert h.drift_rate < 0.01 and h.grip_turn < 0.02
    else:   # the old default: a squeeze of 0.3 of the largest, on cones used to their edge
        assert np.max(np.abs(plan.preload)) > 0.1
        assert h.drift_rate > 0.02


def test_grasp_cli_refuses_a_run_without_a_model(tmp_path, capsys):
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "square_4link", "status": "failed"}))
    assert main(["grasp", str(SCENARIOS / "square_4link.yaml"), "--run", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no reconstruction.geojson" in err[0] and str(tmp_path) in err[0]


def test_grasp_cli_refuses_bad_directions(capsys):
    assert main(["grasp", str(SCENARIOS / "square_4link.yaml"), "--directions", "north"]) == 2
    assert "north" in capsys.readouterr().err
