"""The couplings against model exchange at every impact of a scenario: the momentum each gives the object.

A closed-loop run cannot compare couplings impact by impact (the sequence's
decisions follow the smallest difference), so this replays them open loop:

1. :func:`capture` runs the scenario closed loop (fixed Gauss-Seidel, in the
   Python loop: the capturing observer has no C face) and, at every contact's
   first touch -- a period whose object outputs show a touching link after a
   period with none -- keeps both FMUs' states and parameters ``pre``
   periods earlier and the motor commands from there on, ``pre + post``
   periods.
2. :func:`replay` starts fresh FMUs from those states and feeds them the
   commands open loop, in any coupling; model exchange at ``me_rtol`` is the
   monolithic reference.
3. :func:`measure` takes each impact's window from its start to the end of
   the first contact in the reference (the first period after the touch in
   which no link touches; at most ``pre + post`` periods) and compares, per
   coupling, the impulse the object received from the arm over it (its
   momentum change from the contact: the sum of its links' impulse states)
   with the reference's, and its change of spin ``I dw`` in units of that
   impulse times the object's radius of gyration.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Impact", "capture", "replay", "measure", "run"]


@dataclass
class Impact:
    """A contact's first touch, as captured: where to start a replay and what to feed it.

    Parameters
    ----------
    t_touch, t0 : float
        Time of the period that first saw the touch, and of the replay's start, s.
    phase : str
        What the sequence was doing at the touch.
    arm, obj : dict
        The FMUs' parameters and states at ``t0``, by variable name.
    commands : list of ndarray
        The motor commands from ``t0``, one per period.
    """

    t_touch: float
    t0: float
    phase: str
    arm: dict
    obj: dict
    commands: list = field(default_factory=list)


class _Capture:
    """Observer: a ring of the last ``pre + 1`` periods' FMU values; an :class:`Impact` at every first touch."""

    def __init__(self, scene, pre: int, post: int):
        self.pre, self.post = pre, post
        self.arm_names = [v.name for v in scene.arm_model.parameters] + [v.name for v in scene.arm_model.states]
        self.obj_names = [v.name for v in scene.object_model.parameters] + [v.name for v in scene.object_model.states]
        self.flags = scene.object_layout.in_contact
        self.ring = deque(maxlen=pre + 1)
        self.impacts: list[Impact] = []
        self._open: list[Impact] = []
        self._touching = False

    def observe(self, p, loop) -> None:
        sim = loop.sim
        self.ring.append((p.t, sim.arm.get_values(self.arm_names), sim.obj.get_values(self.obj_names), p.cmd.copy()))
        for imp in self._open:
            imp.commands.append(p.cmd.copy())
        self._open = [imp for imp in self._open if len(imp.commands) < self.pre + self.post + 1]
        touching = bool(np.any(p.object_outputs[self.flags]))
        if touching and not self._touching and len(self.ring) == self.ring.maxlen:
            t0, arm, obj, _ = self.ring[0]
            imp = Impact(p.t, t0, str(p.phase), dict(zip(self.arm_names, arm)), dict(zip(self.obj_names, obj)),
                         [r[3] for r in self.ring])
            self.impacts.append(imp)
            self._open.append(imp)
        self._touching = touching


def capture(scenario, overrides: dict | None = None, pre: int = 5, post: int = 40) -> tuple[list[Impact], object]:
    """Run `scenario` closed loop and capture every contact's first touch (see the module docstring).

    Parameters
    ----------
    scenario : path-like or octocosim.files.scenario.Scenario
        The scenario.
    overrides : dict, optional
        Dotted scenario fields to set (``simulation.loop`` is set to ``python``).
    pre, post : int
        Periods kept before the touch, and after it.

    Returns
    -------
    impacts : list of Impact
    scene : octocosim.run.scene.Scene
        The run's scene (models and FMUs), for :func:`replay`.
    """
    from ..files.scenario import Scenario, load_scenario
    from ..run.scenario_run import ScenarioRun

    changes = {**(overrides or {}), "simulation.loop": "python"}
    sc = (scenario.with_changes(**changes) if isinstance(scenario, Scenario)
          else load_scenario(scenario, overrides=changes))

    class _Run(ScenarioRun):
        def _observers(self, result, ctrl, cal, signal):
            self.capture = _Capture(self.scene, pre, post)
            return super()._observers(result, ctrl, cal, signal) + [self.capture]

    run = _Run(sc)
    result = run.execute()
    if result.status != "completed":
        raise RuntimeError(f"capture run {result.status}: {result.stopped}")
    return run.capture.impacts, run.scene


def _simulation(scene, impact: Impact, mode: str, me_rtol: float, **options):
    from ..cosim.coupling import CoSimulation, impulse_names
    from ..cosim.error_control import ErrorControlledCoSimulation
    from ..cosim.model_exchange import ModelExchangeSimulation
    from ..fmu.instance import FMUInstance

    s = scene.scenario.simulation
    kind = "me" if mode == "model-exchange" else "cs"
    arm_start, obj_start = dict(impact.arm), dict(impact.obj)
    if kind == "cs":
        arm_start.update(s.integrators.arm.start_values())
        obj_start.update(s.integrators.object.start_values())
    arm_path, obj_path = scene.fmu_paths(kind)
    arm = FMUInstance(arm_path, kind, arm_start, [v.name for v in scene.arm_model.inputs],
                      [v.name for v in scene.arm_model.outputs], "arm", start_time=impact.t0)
    obj = FMUInstance(obj_path, kind, obj_start, [v.name for v in scene.object_model.inputs],
                      [v.name for v in scene.object_model.outputs] + impulse_names(scene.n), "object",
                      start_time=impact.t0)
    h = s.step
    if mode == "model-exchange":
        sim = ModelExchangeSimulation(arm, obj, h, scene.n, rtol=me_rtol, atol=me_rtol * 1e-3)
    elif mode == "error-controlled":
        low, high = s.coupling_steps
        sim = ErrorControlledCoSimulation(arm, obj, h, scene.n, order=s.order, tolerance=s.coupling_tolerance,
                                          min_step=low, max_step=high, **options)
    else:
        sim = CoSimulation(arm, obj, h, scene.n, mode=mode, order=s.order)
    sim.t = impact.t0
    return sim


def replay(scene, impact: Impact, mode: str, periods: int | None = None, me_rtol: float = 1e-9) -> dict:
    """Replay `impact` open loop in the coupling `mode`.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The scene :func:`capture` returned.
    impact : Impact
        What to replay.
    mode : str
        ``simulation.mode``: ``gauss-seidel``, ``jacobi``, ``error-controlled`` or ``model-exchange``
        (other settings from the scene's scenario).
    periods : int, optional
        Periods to replay (default all the impact's commands).
    me_rtol : float
        Relative tolerance of the model-exchange reference.

    Returns
    -------
    dict
        ``impulse`` (the impulse the object received from the arm, N.s, shape (2,)), ``spin`` (its change
        of angular momentum, N.m.s), ``touching`` (per period, any link in contact), ``wall`` (s) and, for
        the error-controlled coupling, ``statistics``.
    """
    sim = _simulation(scene, impact, mode, me_rtol)
    spec, n = scene.object_spec, scene.n
    names = ["omega"] + [f"impulse[{i}].{a}" for i in range(1, n + 1) for a in "xy"]
    flags = scene.object_layout.in_contact
    try:
        start = sim.obj.get_values(names)
        touching = []
        t0 = time.perf_counter()
        for cmd in impact.commands[:periods]:
            sim.step(cmd)
            touching.append(bool(np.any(sim.object_outputs[flags])))
        wall = time.perf_counter() - t0
        end = sim.obj.get_values(names)
        stats = sim.statistics() if hasattr(sim, "statistics") else {}
    finally:
        release = getattr(sim, "release", None)
        if release is not None:
            release()
        sim.arm.free()
        sim.obj.free()
    change = end - start
    return {"impulse": -change[1:].reshape(n, 2).sum(axis=0), "spin": spec.inertia * change[0],
            "touching": touching, "wall": wall, "statistics": stats}


def _window(touching: list[bool]) -> int:
    """Periods to the end of the first contact: the first period after a touch with no link touching."""
    seen = False
    for k, on in enumerate(touching):
        seen |= on
        if seen and not on:
            return k + 1
    return len(touching)


def measure(scenario, modes=("gauss-seidel", "jacobi", "error-controlled"), overrides: dict | None = None,
            pre: int = 5, post: int = 40, me_rtol: float = 1e-9, progress=None) -> list[dict]:
    """Every impact of `scenario`: the impulse each coupling gives the object against model exchange.

    Parameters
    ----------
    scenario : path-like or octocosim.files.scenario.Scenario
        The scenario.
    modes : sequence of str
        The couplings to compare with model exchange.
    overrides : dict, optional
        Dotted scenario fields to set, for the capture and the replays.
    pre, post : int
        Periods captured before and after each first touch.
    me_rtol : float
        Relative tolerance of the model-exchange reference.
    progress : callable, optional
        Called with each row as it is measured.

    Returns
    -------
    list of dict
        Per impact: ``t`` (the touch, s), ``phase``, ``periods`` (the window), ``impulse`` (the
        reference's, N.s), and per mode ``error[mode]`` (relative error of the impulse), ``spin_error[mode]``
        (error of the spin change over the reference impulse times the radius of gyration), ``wall[mode]``
        (s) and ``statistics[mode]``; ``wall['model-exchange']`` too.
    """
    impacts, scene = capture(scenario, overrides, pre, post)
    spec = scene.object_spec
    gyration = float(np.sqrt(spec.inertia / spec.mass))
    rows = []
    for imp in impacts:
        probe = replay(scene, imp, "model-exchange", me_rtol=me_rtol)
        periods = _window(probe["touching"][pre:]) + pre
        ref = replay(scene, imp, "model-exchange", periods, me_rtol)
        size = float(np.linalg.norm(ref["impulse"]))
        row = {"t": imp.t_touch, "phase": imp.phase, "periods": periods, "impulse": size,
               "error": {}, "spin_error": {}, "wall": {"model-exchange": ref["wall"]}, "statistics": {}}
        for mode in modes:
            r = replay(scene, imp, mode, periods, me_rtol)
            row["error"][mode] = float(np.linalg.norm(r["impulse"] - ref["impulse"])) / size if size else 0.0
            row["spin_error"][mode] = (r["spin"] - ref["spin"]) / (size * gyration) if size else 0.0
            row["wall"][mode] = r["wall"]
            row["statistics"][mode] = r["statistics"]
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def summary_lines(rows: list[dict], modes) -> list[str]:
    """The table :func:`run` prints for one scenario's rows.

    Parameters
    ----------
    rows : list of dict
        :func:`measure`'s rows.
    modes : sequence of str
        The couplings measured.
    """
    lines = [f"{'coupling':<18} {'impacts':>7} {'max %':>7} {'mean %':>7} {'over 1 %':>8} {'spin max %':>10} "
             f"{'replay s':>9}"]
    for mode in list(modes) + ["model-exchange"]:
        wall = sum(r["wall"][mode] for r in rows)
        if mode == "model-exchange":
            lines.append(f"{mode:<18} {len(rows):>7} {'(reference)':>35} {wall:>9.2f}")
            continue
        err = np.array([r["error"][mode] for r in rows]) * 100
        spin = np.array([abs(r["spin_error"][mode]) for r in rows]) * 100
        lines.append(f"{mode:<18} {len(rows):>7} {err.max(initial=0):>7.2f} {err.mean() if len(err) else 0:>7.2f} "
                     f"{int(np.sum(err > 1.0)):>8} {spin.max(initial=0):>10.2f} {wall:>9.2f}")
    return lines


def run(quick: bool = False, scenario=None, modes=None) -> int:
    """Print, per scenario, each coupling's impulse error against model exchange over every impact; returns 0.

    Parameters
    ----------
    quick : bool
        One attempt at one base position.
    scenario : path-like, optional
        Only this scenario (default square_4link and cuboid_30link).
    modes : list of str, optional
        The couplings (default gauss-seidel, jacobi, error-controlled).
    """
    from .run_timing import SCENARIOS

    paths = [scenario] if scenario else list(SCENARIOS.values())
    modes = [m for m in (modes or ("gauss-seidel", "jacobi", "error-controlled")) if m != "model-exchange"]
    overrides = {"sequence.positions": 1, "sequence.attempts_per_position": 1} if quick else None
    for path in paths:
        rows = measure(path, modes, overrides)
        print(f"-- impacts of {path}: the impulse the object receives, against model exchange", flush=True)
        for line in summary_lines(rows, modes):
            print(line, flush=True)
    return 0
