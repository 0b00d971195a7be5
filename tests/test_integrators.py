"""The FMUs' embedded integrators: Dormand-Prince 5(4) and the Rosenbrock-W RA34PW2 on the stiff states.

The object's regularised table friction is stiff at low speed (slope mu g / v_s, about 7000 1/s): the
explicit integrator is held to sub-millisecond steps by stability, not accuracy.  The linearly
implicit one takes about one step per millisecond; these tests check that it is as accurate.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest

from octocosim.cosim.coupling import CoSimulation, impulse_names
from octocosim.errors import FMUError
from octocosim.files.scenario import load_scenario
from octocosim.fmu import FmuStepper, build_fmu
from octocosim.fmu.instance import FMUInstance
from octocosim.physics.ode_model import OdeModel, Variable
from octocosim.run.scenario_run import ScenarioRun
from octocosim.run.scene import Scene

from reference import MODELS, SCENARIOS

TIGHT = {"solver.method": 0.0, "solver.rtol": 1e-10, "solver.atol": 1e-13}


def _damped_oscillator(jacobian=None, k=2e5):
    """x' = v, v' = -k x - c v with c = 5000 1/s (stiff in v): modes at about -k/c and -c, in closed form."""
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    rhs = ca.vertcat(x[1], -p[0] * x[0] - p[1] * x[1] + u[0])
    return OdeModel("stiff_oscillator", [Variable("x", 1.0), Variable("v", 0.0)], [Variable("u")],
                    [Variable("k", k), Variable("c", 5000.0)], [Variable("y")],
                    ca.Function("rhs", [x, u, p], [rhs]), ca.Function("out", [x, u, p], [x[0]]),
                    stiff_states=("v",), stiff_jacobian=jacobian)


def _exact(t, k=2e5, c=5000.0):
    l1, l2 = np.roots([1.0, c, k])  # x = A e^(l1 t) + B e^(l2 t), x(0) = 1, v(0) = 0
    a = -l2 / (l1 - l2)
    return a * np.exp(l1 * t) + (1 - a) * np.exp(l2 * t)


def _run(model, settings, seconds=0.1, h=1e-3):
    with FmuStepper(build_fmu(model, 2, "cs"), ["u"], ["y"], settings) as s:
        for _ in range(int(round(seconds / h))):
            y = s.step(h)
        return float(y[0])


def test_rosenbrock_w_is_third_order_where_dormand_prince_is_held_back_by_stability():
    model = _damped_oscillator()
    errors = []
    for h in (4e-3, 2e-3, 1e-3):  # steps of h inside each 20 ms communication step (loose tolerances)
        errors.append(abs(_run(model, {"solver.method": 1.0, "solver.rtol": 9e-3, "solver.atol": 9e-3,
                                       "solver.max_step": h}, seconds=0.04, h=0.02) - _exact(0.04)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 2.6), (errors, orders)
    # A slow mode (-k/c = -0.02 1/s) under stiff damping (-5000 1/s): accuracy allows 1 ms steps, but
    # the explicit method's stability needs h < 3.3 / 5000 s; the linearly implicit one takes the 1 ms.
    slow = build_fmu(_damped_oscillator(k=100.0), 2, "cs")
    steps = {}
    for method in (0.0, 1.0):
        with FmuStepper(slow, ["u"], ["y"], {"solver.method": method}) as s:
            for _ in range(1000):
                y = s.step(1e-3)
            steps[method] = _counters(s)
            assert abs(float(y[0]) - _exact(1.0, k=100.0)) < 1e-6
    assert steps[0.0] > 1500 and steps[1.0] < 1100, steps
    # at the default tolerance (rtol 1e-6) both meet the exact answer to a few millionths of it
    assert abs(_run(model, {"solver.method": 1.0}) - _exact(0.1)) < 1e-5 * abs(_exact(0.1))
    assert abs(_run(model, {"solver.method": 0.0}) - _exact(0.1)) < 1e-5 * abs(_exact(0.1))


def _counters(stepper) -> float:
    """Integrator steps taken so far (from the FMU's serialized state)."""
    inst = stepper.instance
    calls = inst.calls
    data = bytes(calls.fmu.serializeFMUstate(calls.get_state()))
    # ocs_snapshot: magic, token[40], then ocs_data: time, x, dx, u, p, y, solver[4], h_next, 4 ints, n_steps
    nx, nu, npar, ny = 2, 1, 2, 1
    offset = 48 + 8 * (1 + 2 * nx + nu + npar + ny + 4 + 1) + 16
    return float(np.frombuffer(data, dtype=float, count=1, offset=offset)[0])


def _rhs_evaluations(stepper) -> float:
    """Right-hand sides evaluated so far: ocs_data's last counter, the serialized state's last 8 bytes."""
    inst = stepper.instance
    data = bytes(inst.calls.fmu.serializeFMUstate(inst.calls.get_state()))
    return float(np.frombuffer(data[-8:], dtype=float)[0])


@pytest.mark.parametrize("method, stages", [(0.0, 6), (1.0, 4)], ids=["dopri5", "rosenbrock"])
def test_a_step_at_an_equilibrium_evaluates_one_right_hand_side_and_leaves_the_state(method, stages):
    """x' = -k x + u held at u = k x: an equilibrium, as an object at rest with nothing touching it (every
    calibration, every run until the first touch).  The state cannot move over the step, so either
    integrator takes none of its stages: one right-hand side a step, where the full methods take six
    (Dormand-Prince, first same as last) or four (Rosenbrock-W, and a Jacobian) a step and more.  Off
    the equilibrium the full method runs; the Rosenbrock-W's first stage reuses that right-hand side.
    The shortcut changes no result: square_4link's (with either integrator for the object) and
    cuboid_30link's trajectory.csv were the same to the byte with and without it."""
    x0, k = 1e-6, 50.0
    u = k * x0                                   # -k x0 + u is exactly 0
    with FmuStepper(build_fmu(_decay(), 2, "cs"), ["u"], ["y"], {"solver.method": method}) as s:
        start = _rhs_evaluations(s)
        s.u[:] = u
        for _ in range(50):
            y = s.step(1e-3)
        at_rest = _rhs_evaluations(s) - start
        assert float(y[0]) == x0                # not a bit moved
        assert at_rest == 50                    # one a communication step
        s.u[:] = 0.0                            # the decay begins
        for _ in range(50):
            y = s.step(1e-3)
        moving = _rhs_evaluations(s) - start - at_rest
    assert moving >= stages * 50
    assert float(y[0]) == pytest.approx(x0 * np.exp(-k * 0.05), rel=1e-5)


def test_a_w_method_keeps_its_accuracy_with_an_approximate_jacobian():
    """RA34PW2 is a W-method: a Jacobian that is only right about the stiff damping still gives the answer."""
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    rough = ca.Function("J", [x, u, p], [ca.vertcat(0, -p[1])])  # the damping alone, no stiffness term
    exact = _run(_damped_oscillator(), {"solver.method": 1.0})
    approx = _run(_damped_oscillator(rough), {"solver.method": 1.0})
    assert abs(approx - _exact(0.1)) < 1e-5 * abs(_exact(0.1)) and abs(approx - exact) < 1e-5 * abs(_exact(0.1))


def test_solver_method_is_validated():
    model = _damped_oscillator()
    path = build_fmu(model, 2, "cs")
    with pytest.raises(FMUError, match="solver.method"):
        FmuStepper(path, ["u"], ["y"], {"solver.method": 2.0})
    from reference import toy_pendulum_model

    with pytest.raises(FMUError, match="declares no stiff states"):
        FmuStepper(build_fmu(toy_pendulum_model(), 2, "cs"), ["tau[1]"], ["angle[1]"], {"solver.method": 1.0})


@pytest.fixture(scope="module")
def recorded_sweep():
    """The motor commands of square_4link's first attempt, every period, up to 0.5 s after its base
    sweep stopped on the square (a full sweep with contact)."""
    sc = load_scenario(SCENARIOS / "square_4link.yaml", overrides={
        "sequence.positions": 1, "sequence.attempts_per_position": 1, "simulation.record_every": 1,
        "detection.threshold": 1e-3})
    run = ScenarioRun(sc)
    result = run.execute()
    sweep = result.sweeps[0]
    assert sweep.ended_by == "contact"
    table = result.trajectory
    cmd = table.to_array()[:, [table.index(f"tau_cmd{i}") for i in range(1, 5)]]
    return sc, cmd[:int(round((sweep.t_end + 0.5) / sc.simulation.step))]


def _replay(sc, cmd, arm_solver, object_solver):
    """The commands replayed open loop through the co-simulation: joint angles and object pose per period."""
    scene = Scene(sc)
    q0 = -sc.sequence.initial_amplitude * np.random.default_rng(sc.sequence.seed).random(scene.n)
    arm_path, obj_path = scene.fmu_paths("cs")
    arm = FMUInstance(arm_path, "cs", {**scene.arm_start(tuple(sc.base_pose), q0), **arm_solver},
                      [v.name for v in scene.arm_model.inputs], [v.name for v in scene.arm_model.outputs], "arm")
    obj = FMUInstance(obj_path, "cs", {**scene.object_start(sc.object_pose), **object_solver},
                      [v.name for v in scene.object_model.inputs],
                      [v.name for v in scene.object_model.outputs] + impulse_names(scene.n), "object")
    sim = CoSimulation(arm, obj, sc.simulation.step, scene.n)
    q, pose = [], []
    try:
        for c in cmd:
            sim.step(c)
            q.append(sim.arm_outputs[scene.arm_layout.q].copy())
            pose.append(sim.object_outputs[scene.object_layout.pose].copy())
    finally:
        arm.free()
        obj.free()
    return np.array(q), np.array(pose)


def test_the_default_integrators_are_accurate_over_a_full_sweep_with_contact(recorded_sweep):
    """Against both FMUs at rtol 1e-10: joint angles within 1e-6 rad, object pose within 0.05 mm.

    Open loop (the closed-loop commands replayed): closed loop, the 1 ms controller amplifies any
    difference in the sensors, so two integrations of the same run part by 1e-5 rad within a second
    however tight both are (measured: rtol 1e-9 against 1e-10, 4e-5 rad), and no integrator could be
    judged that way.
    """
    sc, cmd = recorded_sweep
    q_ref, pose_ref = _replay(sc, cmd, TIGHT, TIGHT)
    assert np.max(np.hypot(*(pose_ref[:, :2] - pose_ref[0, :2]).T)) > 5e-4  # the square was pushed
    defaults = sc.simulation.integrators
    assert (defaults.arm.method, defaults.object.method) == ("dopri5", "rosenbrock")
    q, pose = _replay(sc, cmd, defaults.arm.start_values(), defaults.object.start_values())
    assert np.max(np.abs(q - q_ref)) < 1e-6
    assert np.max(np.hypot(*(pose[:, :2] - pose_ref[:, :2]).T)) < 5e-5
    assert np.max(np.abs(pose[:, 2] - pose_ref[:, 2])) < 1e-4


def _pressing(method: str, seconds: float = 0.5):
    """The straight 30-link arm's base motor presses link 19 on the 200 g square beside it (0.1 mm off),
    which slides on the table: model exchange with one solver for both FMUs."""
    from reference import MODELS

    sc = load_scenario(SCENARIOS / "cuboid_30link.yaml", {"simulation.mode": "model-exchange",
                                                          "simulation.me_method": method,
                                                          "object": str(MODELS / "square_200g.yaml"),
                                                          "object_pose": [0.75, 0.0601, 0.0]})
    scene = Scene(sc)
    sim = scene.simulation(sc.base_pose, np.zeros(scene.n), sc.object_pose)
    cmd = np.zeros(scene.n)
    cmd[0] = 3.0
    try:
        for _ in range(int(round(seconds / scene.h))):
            sim.step(cmd)
        return sim.x.copy(), scene.object_layout, sim.obj.outputs.copy()
    finally:
        scene.free(sim)


def test_model_exchange_rosenbrock_w_agrees_with_dormand_prince_on_a_pushing_contact():
    """The compiled model-exchange integrator's Rosenbrock-W (the grasp's, for sustained stiff friction)
    against its Dormand-Prince 5(4) at the same tolerance: the same push, to well within the tolerance's
    reach over 0.5 s (the link has pushed the object by 24 um and turned it by 0.5 mrad)."""
    a, lay, ya = _pressing("dopri5")
    b, _, yb = _pressing("rosenbrock")
    pa, pb = ya[lay.pose], yb[lay.pose]
    assert np.hypot(*(pa[:2] - (0.75, 0.0601))) > 1e-5 and abs(pa[2]) > 1e-4   # the contact mattered
    assert np.max(np.abs(pa[:2] - pb[:2])) < 1e-6 and abs(pa[2] - pb[2]) < 1e-5
    assert np.max(np.abs(a[:30] - b[:30])) < 1e-4                 # joint angles, rad


def test_model_exchange_rosenbrock_w_needs_the_compiled_integrator_and_the_stiff_states():
    from octocosim.cosim.model_exchange import ModelExchangeSimulation

    sc = load_scenario(SCENARIOS / "square_4link.yaml", {"simulation.mode": "model-exchange"})
    scene = Scene(sc)
    sim = scene.simulation(sc.base_pose, np.zeros(scene.n), sc.object_pose)
    try:
        assert len(scene.stiff_indices()) == scene.n + 3   # the joint rates and the object's velocities
        with pytest.raises(ValueError, match="compiled integrator"):
            ModelExchangeSimulation(sim.arm, sim.obj, scene.h, scene.n, compiled=False, method="rosenbrock",
                                    stiff=scene.stiff_indices())
        with pytest.raises(ValueError, match="'dopri5' or 'rosenbrock'"):
            ModelExchangeSimulation(sim.arm, sim.obj, scene.h, scene.n, method="rk4")
    finally:
        scene.free(sim)


def _decay(nominal=None):
    """x' = -k x from x(0) = 1e-6, so that the absolute tolerance, not the relative one, sets the steps."""
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    nom = None if nominal is None else ca.Function("nominal", [p], [p[1]])
    return OdeModel("decay_nominal" if nominal else "decay_plain", [Variable("x", 1e-6)], [Variable("u")],
                    [Variable("k", 50.0), Variable("n", 1.0 if nominal is None else nominal)], [Variable("y")],
                    ca.Function("rhs", [x, u, p], [-p[0] * x + u]), ca.Function("out", [x, u, p], [x]),
                    nominal=nom, stiff_states=("x",))


@pytest.mark.parametrize("method", [0.0, 1.0], ids=["dopri5", "rosenbrock"])
def test_the_integrators_allow_each_state_atol_times_its_nominal(method):
    """The same decay, tolerance and steps; a nominal of 1e4 (a parameter of the FMU) lets the error grow
    by orders of magnitude, and the loose answer is still within what its tolerance allows."""
    settings = {"solver.method": method, "solver.rtol": 1e-12, "solver.atol": 1e-12}
    exact = 1e-6 * np.exp(-50.0 * 0.2)
    plain = abs(_run(_decay(), settings, seconds=0.2, h=0.05) - exact)
    tight = abs(_run(_decay(1.0), settings, seconds=0.2, h=0.05) - exact)
    loose = abs(_run(_decay(1.0), {**settings, "n": 1e4}, seconds=0.2, h=0.05) - exact)
    assert tight == pytest.approx(plain, rel=1e-6, abs=1e-20)  # nominal 1 is the default
    assert loose > 100 * max(tight, 1e-18) and loose < 1e-5


def test_the_object_reports_the_nominals_its_integrators_use():
    """Heading and rate of turn: 1 / r_g, with r_g the radius of gyration of a uniform square
    (a / sqrt 6), following the inertia parameter; every other state 1."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    from octocosim.files.object_file import load_object
    from octocosim.physics.object_model import object_model

    spec = load_object(MODELS / "square_200g.yaml")  # side 0.1 m; the FMU tests' object, so a cached build
    assert spec.mass == 0.2
    path = build_fmu(object_model(spec, 4), 2, "me")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.modelExchange.modelIdentifier)
    fmu.instantiate()
    try:
        nx = md.numberOfContinuousStates
        got = []
        for inertia in (None, 4 * 0.2 * 0.1 ** 2 / 6):  # the spec's, then a ring-like body's
            if inertia is not None:
                fmu.setReal([vr["inertia"]], [inertia])
            nominals = (ctypes.c_double * nx)()
            fmu.getNominalsOfContinuousStates(nominals, nx)
            got.append(np.array(nominals))
    finally:
        fmu.freeInstance()
    for nominal, r_g in zip(got, (0.1 / np.sqrt(6), 0.2 / np.sqrt(6))):
        expected = np.ones(nx)
        expected[[2, 5]] = 1 / r_g
        np.testing.assert_allclose(nominal, expected, rtol=1e-12)


def test_the_model_exchange_integrator_takes_each_fmus_nominals():
    """square_4link's coupled pair: the square's heading and rate of turn (states 2 and 5 of the
    object, after the arm's) are allowed atol / r_g, r_g = a / sqrt 6 for the 0.1 m square; the
    arm's states atol."""
    sc = load_scenario(SCENARIOS / "square_4link.yaml", {"simulation.mode": "model-exchange"})
    scene = Scene(sc)
    sim = scene.simulation(sc.base_pose, np.zeros(scene.n), sc.object_pose)
    try:
        atol = sim._atol / sim.atol
        na = sim.na
        np.testing.assert_allclose(atol[:na], 1.0)
        np.testing.assert_allclose(atol[[na + 2, na + 5]], np.sqrt(6) / 0.1, rtol=1e-12)
        assert np.all(np.delete(atol[na:], [2, 5]) == 1.0)
    finally:
        scene.free(sim)
