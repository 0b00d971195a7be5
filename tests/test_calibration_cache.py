"""The detection calibration, computed once per arm and settings and kept in the build cache."""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.files.scenario import load_scenario
from octocosim.run.calibration import calibrate, calibration_key
from octocosim.run.scenario_run import ScenarioRun
from octocosim.run.scene import Scene

from reference import MODELS, SCENARIOS


def _scene(**changes):
    return Scene(load_scenario(SCENARIOS / "square_4link.yaml", changes))


def test_a_cached_calibration_is_the_calibration_made_afresh_where_the_object_lies_elsewhere():
    """The cache is shared by runs that place the object elsewhere or model it otherwise: what it gives
    them must be what they would have computed, to the last bit."""
    first = calibrate(_scene(), cache=True)          # computed or taken from an earlier run of this session
    other = _scene(object_pose=[0.05, 0.3, 2.0],
                   **{"hull.method": "evidence", "sequence.planner": "planned", "sequence.positions": 3,
                      "sequence.attempts_per_position": 2, "simulation.record_every": 1})
    cached = calibrate(other, cache=True)
    assert cached.cached
    fresh = calibrate(other)
    assert not fresh.cached
    np.testing.assert_array_equal(cached.thresholds, fresh.thresholds)
    np.testing.assert_array_equal(cached.free_motion_error, fresh.free_motion_error)
    np.testing.assert_array_equal(first.thresholds, fresh.thresholds)
    assert cached.joints_reached == fresh.joints_reached == 4
    assert fresh.free_motion_error.max() > 0        # a calibration that measured something


@pytest.mark.parametrize("changes", [
    {"sequence.joint_speed": 0.05}, {"sequence.torque_budget": 0.3}, {"controller.tip_stiffness": 3.0},
    {"sequence.tip_speed": 0.01}, {"sequence.ramp_time": 0.5}, {"simulation.step": 5e-4},
    {"simulation.fmi_version": 3}, {"detection.method": "momentum_observer"},
    {"arm": str(MODELS / "arm_30link.yaml")},
    # the controller's model of the arm stands at the base pose: a calibration from another base pose
    # differs in the eighth digit (measured: 1.7e-8 relative)
    {"base_pose": [0.1, -0.2, 0.7]}, {"object": str(MODELS / "triangle.yaml")},
], ids=lambda c: next(iter(c)))
def test_the_key_changes_with_what_the_calibration_reads(changes):
    assert calibration_key(_scene(**changes)) != calibration_key(_scene())


def test_the_margin_and_the_floor_make_the_thresholds_from_the_cached_errors():
    base = calibrate(_scene(), cache=True)
    other = calibrate(_scene(**{"detection.margin": 4.0, "detection.floor": 2e-4}), cache=True)
    assert other.cached
    np.testing.assert_array_equal(other.free_motion_error, base.free_motion_error)
    np.testing.assert_array_equal(other.thresholds, 4.0 * base.free_motion_error + 2e-4)
    np.testing.assert_array_equal(other.thresholds,
                                  calibrate(_scene(**{"detection.margin": 4.0, "detection.floor": 2e-4})).thresholds)


def test_a_calibration_is_shared_by_every_time_limit_it_finishes_within_and_a_cut_one_by_its_own():
    import json

    from octocosim.native.build_cache import cache_dir

    full = calibrate(_scene(), cache=True)
    data = json.loads((cache_dir() / "calibration" / calibration_key(_scene()) / "calibration.json").read_text())
    assert 0 < data["finished_at"] < 100.0           # four sweeps of at most 1 rad
    # a run of more positions has a longer derived time limit, one of fewer a shorter one: the same calibration
    assert calibrate(_scene(**{"detection.calibration_time": 150.0}), cache=True).cached
    short = _scene(**{"detection.calibration_time": 0.2 * data["finished_at"]})
    cut = calibrate(short, cache=True)               # not the finished one
    assert cut.joints_reached < full.joints_reached
    again = calibrate(short, cache=True)
    assert again.cached and again.joints_reached == cut.joints_reached
    np.testing.assert_array_equal(again.thresholds, cut.thresholds)
    np.testing.assert_array_equal(cut.thresholds, calibrate(short).thresholds)


def test_a_damaged_entry_is_calibrated_again_and_a_replaced_controller_is_never_cached(tmp_path):
    import json

    from octocosim.native.build_cache import cache_dir

    scene = _scene(**{"detection.observer_gain": 101.0})    # a key of this test's own
    a = calibrate(scene, cache=True)
    entry = cache_dir() / "calibration" / calibration_key(scene)
    data = json.loads((entry / "calibration.json").read_text())
    data["free_motion_error"][0] *= 10.0             # a changed value: the manifest no longer matches
    (entry / "calibration.json").write_text(json.dumps(data))
    with pytest.warns(RuntimeWarning, match="cannot be used"):
        b = calibrate(scene, cache=True)
    assert not b.cached
    np.testing.assert_array_equal(a.thresholds, b.thresholds)
    assert (entry / "calibration.json").stat().st_mode & 0o044 == 0o044   # readable by others

    class Stiffer(ScenarioRun):
        def controller(self):
            return self.scene.controller()

    run = Stiffer(scene.scenario)
    calls = []
    original = run.scene.controller

    def counting():
        calls.append(1)
        return original()

    run.scene.controller = counting
    assert not run.calibrate().cached and calls    # it calibrated with its own controller
