"""The compiled segment loop (octocosim.run.compiled_loop) against the Python loop it replaces."""

from __future__ import annotations

import json

import numpy as np
import pytest

from octocosim.errors import FMUError
from octocosim.files.scenario import load_scenario
from octocosim.results.directory import run_scenario
from octocosim.run.scenario_run import ScenarioRun, simulate

from reference import SCENARIOS


@pytest.fixture(scope="module")
def python_loop_run(tmp_path_factory):
    """square_4link's first base position (4 of its 8 attempts) with every period in Python; the session's
    full_run is compiled.  The second position repeats the first's kinds of period and event, at twice
    the cost."""
    out = tmp_path_factory.mktemp("square_python_loop")
    summary = run_scenario(SCENARIOS / "square_4link.yaml", out, progress=False,
                           overrides={"simulation.loop": "python", "sequence.positions": 1})
    return summary, out


@pytest.mark.xdist_group("square")
def test_compiled_and_python_loops_run_the_same_square_4link(full_run, python_loop_run):
    _, compiled, c_out = full_run
    python, p_out = python_loop_run
    assert compiled["status"] == python["status"] == "completed"
    a = json.loads((c_out / "attempts.json").read_text())["attempts"]
    b = json.loads((p_out / "attempts.json").read_text())["attempts"]
    gaps = [np.max(np.hypot(*(np.array(x["true_points"]) - np.array(y["true_points"])).T)) for x, y in zip(a, b)]
    assert len(a) == 8 and len(b) == 4 and max(gaps) <= 1e-9, gaps
    # every contact declared at the same step, on the same joint, at the same angles
    c_contacts, p_contacts = ((d / "contacts.csv").read_text().splitlines() for d in (c_out, p_out))
    assert len(p_contacts) > 5 and c_contacts[:len(p_contacts)] == p_contacts
    # every recorded period the same, to the last digit written, up to the Python run's last row
    c_rows, p_rows = ((d / "trajectory.csv").read_bytes().splitlines() for d in (c_out, p_out))
    assert len(p_rows) > 1000 and c_rows[:len(p_rows) - 1] == p_rows[:-1]
    assert compiled["area_error_after_attempt"][:4] == python["area_error_after_attempt"]


@pytest.mark.parametrize("changes", [{"simulation.mode": "jacobi"}, {"simulation.order": ["object", "arm"]},
                                     {"simulation.fmi_version": 3}], ids=["jacobi", "object_first", "fmi3"])
def test_compiled_loop_matches_python_in_every_coupling_and_fmi_version(changes):
    # the threshold square_4link's calibration gives (its floor): the calibration in both loops is the
    # whole-run test's; here it would only double the time
    one = {"sequence.positions": 1, "sequence.attempts_per_position": 1, "simulation.record_every": 1,
           "detection.threshold": 1e-4, **changes}
    a = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "python"})
    b = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "compiled"})
    assert a.status == b.status == "completed"
    np.testing.assert_array_equal(a.trajectory.to_array(), b.trajectory.to_array())
    np.testing.assert_array_equal(a.truth.flags, b.truth.flags)
    np.testing.assert_array_equal(a.truth.loaded, b.truth.loaded)
    assert [(d.t, d.joint) for d in a.detections] == [(d.t, d.joint) for d in b.detections]


def test_compiled_loop_matches_python_with_the_momentum_observer():
    one = {"sequence.positions": 1, "sequence.attempts_per_position": 1, "detection.method": "momentum_observer",
           "simulation.record_every": 1}
    a = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "python"})
    b = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "compiled"})
    np.testing.assert_array_equal(a.calibration.thresholds, b.calibration.thresholds)
    np.testing.assert_array_equal(a.trajectory.to_array(), b.trajectory.to_array())
    assert [(d.t, d.joint, d.level) for d in a.detections] == [(d.t, d.joint, d.level) for d in b.detections]


def test_a_nan_inside_a_compiled_segment_stops_the_run_naming_the_fmu_the_variable_and_the_time():
    """The controller's gain and torque limit on joint 3 are NaN (the saturation alone would turn one
    NaN into the limit): its first command is NaN, and the compiled loop refuses it before the FMU
    sees it, as the Python loop does."""
    sc = load_scenario(SCENARIOS / "square_4link.yaml", overrides={"sequence.positions": 1})

    class NaNGain(ScenarioRun):
        def controller(self):
            ctrl, signal = super().controller()
            n = self.scene.n
            ctrl._f.inputs[7][[2, 2 * n + 2]] = np.nan  # K and the torque limit of joint 3
            return ctrl, signal

    for loop in ("compiled", "python"):
        run = NaNGain(sc.with_changes(**{"simulation.loop": loop, "detection.threshold": 1e-3}))
        result = run.execute()
        assert result.status == "failed"
        assert result.stopped["reason"].startswith("arm: input tau_cmd[3] is nan at t=0.0000 s"), result.stopped


def test_an_fmu_error_status_inside_a_segment_names_the_fmu_and_the_call():
    """A co-simulation step the object FMU cannot take (its integrator may take one step per call)."""
    import octocosim.run.scene as scene_mod

    sc = load_scenario(SCENARIOS / "square_4link.yaml", overrides={"sequence.positions": 1,
                                                                     "detection.threshold": 1e-3})
    orig = scene_mod.Scene.object_start

    def starved(self, pose):
        return {**orig(self, pose), "solver.max_step": 1e-9}  # more steps than the FMU allows per call

    scene_mod.Scene.object_start = starved
    try:
        result = ScenarioRun(sc).execute()
    finally:
        scene_mod.Scene.object_start = orig
    assert result.status == "failed"
    assert result.stopped["reason"].startswith("object: doStep(0.0000, 0.001) returned Error at t=0.0000 s"), \
        result.stopped
    assert "(the FMU says:" in result.stopped["reason"]
    with pytest.raises(FMUError):
        raise FMUError(result.stopped["reason"])


def test_compiled_model_exchange_integration_matches_python():
    """The two model-exchange FMUs' joint Dormand-Prince integration, in C and in Python, bit for bit."""
    one = {"simulation.mode": "model-exchange", "sequence.positions": 1, "sequence.attempts_per_position": 1,
           "simulation.record_every": 1, "simulation.max_time": 2.0, "detection.threshold": 1e-3}
    a = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "python"})
    b = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "compiled"})
    assert a.stopped["reason"] == b.stopped["reason"] == "simulated time reached simulation.max_time = 2.0 s"
    np.testing.assert_array_equal(a.trajectory.to_array(), b.trajectory.to_array())
    assert a.final_object_pose == b.final_object_pose
