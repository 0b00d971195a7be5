"""The co-simulation master: coupling by name, momentum through the impulse coupling, FMU errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from octocosim.cosim.coupling import CoSimulation, impulse_names
from octocosim.errors import FMUError
from octocosim.files.object_file import load_object
from octocosim.fmu import build_fmu
from octocosim.fmu.instance import FMUInstance
from octocosim.physics.arm import load_arm
from octocosim.physics.object_model import object_model

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def pair():
    arm = load_arm(ROOT / "models" / "arm_4link.yaml")
    spec = load_object(ROOT / "models" / "square_200g.yaml")
    am, om = arm.ode_model(), object_model(spec, 4)
    return arm, spec, am, om, build_fmu(am, 2, "cs"), build_fmu(om, 2, "cs")


def _instances(pair, object_start=None, arm_start=None):
    arm, spec, am, om, arm_fmu, obj_fmu = pair
    ostart = dict(spec.parameter_items(4, link_radius=0.025))
    ostart.update(object_start or {})
    a = FMUInstance(arm_fmu, "cs", arm_start or {}, [v.name for v in am.inputs], [v.name for v in am.outputs], "arm")
    o = FMUInstance(obj_fmu, "cs", ostart, [v.name for v in om.inputs], [v.name for v in om.outputs] + impulse_names(4),
                    "object")
    return a, o


def _push(sim, a, o, am):
    """Swing the base joint into the square for 0.15 s, then let go; returns the impulse fed to the arm."""
    fed = np.zeros(2)
    f_idx = [am.index("inputs", f"f_contact[{i}].{c}") for i in range(1, 5) for c in "xy"]
    flag = [o.output_names.index(f"in_contact[{i}]") for i in range(1, 5)]
    touched = False
    for k in range(600):
        sim.step(np.array([0.4 if k < 150 else -0.4 if k < 300 else 0.0, 0.0, 0.0, 0.0]))
        f = a.inputs[f_idx].reshape(4, 2)
        fed += f.sum(axis=0) * 0.001
        touched |= bool(np.any(f != 0.0))
    assert touched
    assert not np.any(o.outputs[flag]), "contact should be over"
    return fed


@pytest.mark.parametrize("mode, order", [("gauss-seidel", ("arm", "object")), ("gauss-seidel", ("object", "arm")),
                                         ("jacobi", ("arm", "object"))])
def test_impulse_coupling_hands_the_arm_all_the_momentum_the_object_got(pair, mode, order):
    """Links 2-3 knock a free square (table friction off) and swing back: once the contact is over,
    the impulse the arm was fed equals minus the momentum the object FMU integrated on its own."""
    arm, spec, am, om, _, _ = pair
    # The square sits 3 mm beyond link 2's surface on the counter-clockwise side of the straight arm.
    a, o = _instances(pair, {"x": 0.17, "y": 0.025 + 0.05 + 0.003, "heading": 0.0, "table_mu": 0.0})
    sim = CoSimulation(a, o, 0.001, 4, mode=mode, order=order)
    fed = _push(sim, a, o, am)
    momentum = spec.mass * _read(o, ["vx", "vy"])
    assert np.linalg.norm(momentum) > 1e-3
    np.testing.assert_allclose(fed, -momentum, rtol=1e-6, atol=1e-10)
    a.free()
    o.free()


def _read(inst: FMUInstance, names: list[str]) -> np.ndarray:
    return inst.get_values(names)


def test_sampled_coupling_loses_momentum_that_impulse_coupling_keeps(pair):
    """Why the impulse coupling exists: sampling the stiff contact at 1 ms misses most of it."""
    arm, spec, am, om, _, _ = pair
    a, o = _instances(pair, {"x": 0.17, "y": 0.078, "heading": 0.0, "table_mu": 0.0})
    sim = CoSimulation(a, o, 0.001, 4, coupling="sample")
    fed = _push(sim, a, o, am)
    momentum = spec.mass * _read(o, ["vx", "vy"])
    assert np.linalg.norm(momentum) > 1e-3
    assert np.linalg.norm(fed + momentum) > 0.2 * np.linalg.norm(momentum)
    a.free()
    o.free()


def test_nan_input_is_refused_naming_fmu_variable_and_time(pair):
    a, o = _instances(pair)
    sim = CoSimulation(a, o, 0.001, 4)
    sim.step(np.zeros(4))
    with pytest.raises(FMUError, match=r"arm: input tau_cmd\[3\] is nan at t=0\.0010 s"):
        sim.step(np.array([0.0, 0.0, np.nan, 0.0]))
    a.free()
    o.free()


def test_fmu_error_status_carries_the_fmus_own_message(pair):
    a, _ = _instances(pair)
    # Going around the master's own finiteness check: the FMU itself must refuse.
    a.inputs[0] = np.inf
    import ctypes

    vr = (ctypes.c_uint * 1)(a.vr["tau_cmd[1]"])
    val = (ctypes.c_double * 1)(np.inf)
    with pytest.raises(FMUError, match=r"arm: set returned Error at t=0\.0000 s \(the FMU says: .*tau_cmd\[1\]"):
        a.check(a.dll.fmi2SetReal(a.component, vr, 1, val), "set")
    a.free()


def test_a_run_stopped_by_an_fmu_error_leaves_a_readable_summary(tmp_path):
    """Fault injection at the controller: after 1 s it commands NaN, the master refuses it, the run
    stops, and summary.json says where (time, position, attempt, phase) and why."""
    from octocosim.files.scenario import load_scenario
    from octocosim.results.writer import write_results
    from octocosim.run.calibration import Calibration
    from octocosim.run.scenario_run import ScenarioRun

    class Broken:
        def __init__(self, ctrl):
            self.ctrl, self.calls = ctrl, 0

        def __call__(self, *args):
            self.calls += 1
            cmd = self.ctrl(*args)
            return cmd * np.nan if self.calls > 1000 else cmd

        def __getattr__(self, name):
            return getattr(self.ctrl, name)

    class BrokenRun(ScenarioRun):
        def controller(self):
            ctrl, model = super().controller()
            return Broken(ctrl), model

        def calibrate(self):
            return Calibration(np.full(self.scene.n, 1e-3), np.zeros(0), self.scene.n)

    sc = load_scenario(ROOT / "scenarios" / "square_4link.yaml", overrides={"sequence.positions": 1})
    result = BrokenRun(sc).execute()
    summary = write_results(result, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert on_disk["status"] == "failed"
    stop = on_disk["stopped"]
    assert stop["t"] == pytest.approx(1.0, abs=0.002)
    assert stop["position"] == 1 and stop["attempt"] == 1 and stop["phase"] in ("straighten", "settle", "sweep")
    assert "arm: input tau_cmd[1] is nan" in stop["reason"]
    # What was gathered before the fault is kept.
    traj = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    assert traj["t"][-1] == pytest.approx(1.0, abs=0.02)
