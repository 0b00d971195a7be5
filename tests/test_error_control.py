"""The error-controlled coupling (octocosim.cosim.error_control) against model exchange, the monolithic reference.

The reference experiment: the straight 4-link arm, frictionless and unpowered, coasts at 0.6 rad/s
about its base into the free 200 g square (table friction off), which link 3 knocks away and link 2
knocks again 20 ms later; after 0.1 s the contacts are over and the square's momentum is what the
coupling handed it.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from octocosim.cosim.coupling import CoSimulation, impulse_names
from octocosim.cosim.error_control import ErrorControlledCoSimulation
from octocosim.cosim.model_exchange import ModelExchangeSimulation
from octocosim.errors import ScenarioError
from octocosim.files.object_file import load_object
from octocosim.files.scenario import load_scenario
from octocosim.fmu import build_fmu
from octocosim.fmu.instance import FMUInstance
from octocosim.physics.arm import load_arm
from octocosim.physics.object_model import object_model
from octocosim.run.scenario_run import simulate

from reference import MODELS, SCENARIOS

H = 0.001


@pytest.fixture(scope="module")
def models():
    arm = load_arm(MODELS / "arm_4link.yaml")
    spec = load_object(MODELS / "square_200g.yaml")
    am, om = arm.ode_model(), object_model(spec, 4)
    return arm, spec, am, om, {k: (build_fmu(am, 2, k), build_fmu(om, 2, k)) for k in ("cs", "me")}


def _coasting(models, kind: str, speed: float = 0.6):
    """Fresh instances: the arm straight, frictionless, its base joint at `speed`; the square 3 mm off link 2."""
    arm, spec, am, om, fmus = models
    arm_start = {"qd[1]": speed, **{f"{p}[{i}]": 0.0 for p in ("viscous", "coulomb") for i in range(1, 5)}}
    obj_start = dict(spec.parameter_items(4, link_radius=0.025))
    obj_start.update({"x": 0.17, "y": 0.078, "heading": 0.0, "table_mu": 0.0})
    a = FMUInstance(fmus[kind][0], kind, arm_start, [v.name for v in am.inputs], [v.name for v in am.outputs], "arm")
    o = FMUInstance(fmus[kind][1], kind, obj_start, [v.name for v in om.inputs],
                    [v.name for v in om.outputs] + impulse_names(4), "object")
    return a, o


def _momentum(models, o: FMUInstance) -> np.ndarray:
    spec = models[1]
    vx, vy, w = o.get_values(["vx", "vy", "omega"])
    return np.array([spec.mass * vx, spec.mass * vy, spec.inertia * w])


def _impact(models, make, kind="cs", h=H, periods=100, each=None):
    """The square's momentum (px, py, L) after the impact, from the simulation `make(arm, obj)` makes."""
    a, o = _coasting(models, kind)
    sim = make(a, o)
    try:
        for k in range(periods):
            for _ in range(int(round(H / h))):
                sim.step(np.zeros(4))
            if each is not None:
                each(k, sim)
        return _momentum(models, o), sim
    finally:
        if hasattr(sim, "release"):
            sim.release()
        a.free()
        o.free()


@pytest.fixture(scope="module")
def monolithic(models):
    return _impact(models, lambda a, o: ModelExchangeSimulation(a, o, H, 4, rtol=1e-10, atol=1e-13), kind="me")[0]


def _error(p, ref) -> float:
    return float(np.linalg.norm(p[:2] - ref[:2]) / np.linalg.norm(ref[:2]))


def test_fixed_coupling_hands_too_much_momentum_and_its_error_is_first_order_in_the_step(models, monolithic):
    errors = [_error(_impact(models, lambda a, o, h=h: CoSimulation(a, o, h, 4), h=h)[0], monolithic)
              for h in (H, H / 2, H / 4)]
    assert errors[0] > 0.04, errors  # 5.3 %
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(0.7 < q < 1.4 for q in orders), (errors, orders)  # 5.3, 2.4, 1.3 %: halving the step halves it
    p = _impact(models, lambda a, o: CoSimulation(a, o, H, 4), h=H)[0]
    assert np.linalg.norm(p[:2]) > np.linalg.norm(monolithic[:2])  # too much, not too little


def test_error_controlled_coupling_lands_within_one_percent_of_model_exchange(models, monolithic):
    p, sim = _impact(models, lambda a, o: ErrorControlledCoSimulation(a, o, H, 4))
    assert _error(p, monolithic) < 0.01  # 0.004 %
    gyration = math.sqrt(models[1].inertia / models[1].mass)
    assert abs(p[2] - monolithic[2]) < 0.01 * np.linalg.norm(monolithic[:2]) * gyration
    stats = sim.statistics()
    assert stats["rejected_steps"] > 0 and stats["smallest_step_s"] < H / 4
    assert 0 < stats["coupling_error_estimate"] < sim.tolerance
    assert stats["refined_periods"] < 20  # two contacts of about 3 ms: the other 90 periods are free


def test_energy_never_rises_by_more_than_one_percent_during_the_contact(models):
    """Frictionless, unpowered and without table friction, the contact can only take energy away (its
    damping); the fixed coupling makes some (the square gets its impulse a step before the arm feels it)."""
    arm = models[0]
    q_names, qd_names = [f"q[{i}]" for i in range(1, 5)], [f"qd[{i}]" for i in range(1, 5)]

    def peak(make):
        energy = []

        def kinetic(k, sim):
            spec = models[1]
            vx, vy, w = sim.obj.get_values(["vx", "vy", "omega"])
            e = arm.kinetic_energy(sim.arm.get_values(q_names), sim.arm.get_values(qd_names))
            energy.append(e + 0.5 * spec.mass * (vx * vx + vy * vy) + 0.5 * spec.inertia * w * w)

        _impact(models, make, each=kinetic)
        e0 = 0.5 * 0.6 ** 2 * arm.mass_matrix(np.zeros(4))[0, 0]
        return max(energy) / e0 - 1.0

    assert peak(lambda a, o: ErrorControlledCoSimulation(a, o, H, 4)) < 0.01
    assert peak(lambda a, o: CoSimulation(a, o, H, 4)) > 0.02  # +4.5 %


def _snapshot(sim) -> tuple:
    return sim.arm.outputs.copy(), sim.obj.outputs.copy(), sim.arm.inputs.copy()


def test_rollback_redoes_a_period_bit_for_bit(models):
    """From one snapshot, the period in the same steps twice gives the same outputs to the bit."""
    a, o = _coasting(models, "cs")
    sim = ErrorControlledCoSimulation(a, o, H, 4)
    for _ in range(23):
        sim.step(np.zeros(4))  # to the middle of the first contact
    assert sim._mode != 0
    sim._save()
    first = sim._run(4)
    once = _snapshot(sim)
    sim._restore()
    second = sim._run(4)
    assert all(np.array_equal(x, y) for x, y in zip(once, _snapshot(sim)))
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    sim.release()
    a.free()
    o.free()


def test_a_rejected_run_leaves_no_trace(models):
    """The same impact, the second time told each period's accepted steps in advance (so nothing is
    rejected): every period ends in the same outputs to the bit."""
    accepted, seen = [], []

    class Recording(ErrorControlledCoSimulation):
        def _refine(self, onset, coarse=None):
            touching = super()._refine(onset, coarse)
            accepted.append(self._accepted)
            return touching

        def _remember(self, impulse, links):
            self._accepted = int(round(self.h / self._kept_h))
            super()._remember(impulse, links)

        def _sub(self, h):
            self._kept_h = h
            super()._sub(h)

    class Told(ErrorControlledCoSimulation):
        def _refine(self, onset, coarse=None):
            self._steps = accepted[len(seen)] // 2  # the coarse run of the accepted pair
            seen.append(self._steps)
            return super()._refine(onset, None)

    trace_a, trace_b = [], []
    _, first = _impact(models, lambda a, o: Recording(a, o, H, 4), each=lambda k, s: trace_a.append(_snapshot(s)))
    _, told = _impact(models, lambda a, o: Told(a, o, H, 4), each=lambda k, s: trace_b.append(_snapshot(s)))
    assert first.rejected > 0 and told.rejected == 0
    assert len(trace_a) == len(trace_b) == 100
    for k, (x, y) in enumerate(zip(trace_a, trace_b)):
        assert all(np.array_equal(u, v) for u, v in zip(x, y)), k


def test_free_periods_are_the_fixed_coupling_bit_for_bit(models):
    """Before the first touch the error-controlled coupling is the fixed Gauss-Seidel step exactly."""
    outs = []
    for make in (lambda a, o: CoSimulation(a, o, H, 4), lambda a, o: ErrorControlledCoSimulation(a, o, H, 4)):
        trace = []
        _impact(models, make, periods=20, each=lambda k, s: trace.append(_snapshot(s)))
        outs.append(trace)
    for x, y in zip(*outs):
        assert all(np.array_equal(u, v) for u, v in zip(x, y))


def test_fmus_without_state_get_set_fall_back_to_fixed_steps_with_a_warning(models, monolithic):
    a, o = _coasting(models, "cs")
    o.md.coSimulation.canGetAndSetFMUstate = False
    with pytest.warns(UserWarning, match="object cannot get and set its FMU state"):
        sim = ErrorControlledCoSimulation(a, o, H, 4)
    for _ in range(100):
        sim.step(np.zeros(4))
    p = _momentum(models, o)
    a.free()
    o.free()
    fixed = _impact(models, lambda a, o: CoSimulation(a, o, H, 4))[0]
    assert np.array_equal(p, fixed)


def test_scenario_fields_select_and_tune_the_error_controlled_coupling():
    sc = load_scenario(SCENARIOS / "square_4link.yaml", overrides={"simulation.mode": "error-controlled",
                                                                     "simulation.min_step": 1 / 32e3})
    assert sc.simulation.coupling_steps == pytest.approx((H / 32, H))
    assert sc.simulation.coupling_tolerance == 0.005
    for bad in ({"simulation.min_step": 3e-4}, {"simulation.max_step": 2e-3},
                {"simulation.min_step": 5e-4, "simulation.max_step": 2.5e-4}):
        with pytest.raises(ScenarioError):
            load_scenario(SCENARIOS / "square_4link.yaml", overrides=bad)


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_scenario_run_reports_the_coupling_and_the_compiled_loop_is_the_python_loop(fmi):
    from octocosim.grasp.metrics import detection_scores
    from octocosim.results.writer import summary_of

    one = {"sequence.positions": 1, "sequence.attempts_per_position": 1, "simulation.record_every": 1,
           "simulation.mode": "error-controlled", "simulation.fmi_version": fmi,
           "detection.threshold": 1e-4}  # the calibrated one (its floor), without the calibration's time
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "python"})
        b = simulate(SCENARIOS / "square_4link.yaml", overrides={**one, "simulation.loop": "compiled"})
    assert not [w for w in caught if "FMU state" in str(w.message)]  # both FMU versions roll back
    assert a.status == b.status == "completed"
    np.testing.assert_array_equal(a.trajectory.to_array(), b.trajectory.to_array())
    np.testing.assert_array_equal(a.truth.flags, b.truth.flags)
    assert a.coupling == b.coupling
    t = b.trajectory.column("t")
    np.testing.assert_allclose(np.diff(t), H, rtol=1e-6)  # one row per period: no trace of the rejected runs
    stats = b.coupling
    assert stats["rejected_steps"] > 0 and stats["refined_periods"] > 0 and stats["smallest_step_s"] <= H / 4
    scores = detection_scores(b.sweeps, b.truth)
    scores.pop("sweeps")
    summary = summary_of(b, scores)
    assert summary["coupling"]["rejected_steps"] == stats["rejected_steps"]
    assert summary["coupling"]["coupling_error_estimate"] < 0.005
