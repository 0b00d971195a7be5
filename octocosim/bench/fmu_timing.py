"""Benchmark: FMU build time (cold and cached) and the cost of one co-simulation step from Python.

Build: the arm and the object FMI 2.0 co-simulation FMUs for 4 and 30 links,
first into an empty cache, then again (a cache hit), then the same model's FMI
3.0 model-exchange FMU (a new FMU that reuses the compiled model functions).  Step: one 1 ms
communication step of the 4-link arm and object FMUs through fmpy's
high-level ``setReal``/``doStep``/``getReal``, through
:class:`octocosim.fmu.FmuStepper` (raw exported functions, preallocated
ctypes buffers), and ``DoStep`` alone; the baseline, measured in the same
run, is one evaluation of the model's CasADi ``rhs`` function from Python.
"""

from __future__ import annotations

import os
import tempfile
import time
import timeit
from pathlib import Path

__all__ = ["run"]

_MODELS = Path(__file__).resolve().parents[2] / "models"


def _models(n: int):
    from ..physics.arm import load_arm
    from ..physics.object_model import load_object, object_model

    arm_file = _MODELS / f"arm_{n}link.yaml"
    arm = load_arm(arm_file).ode_model() if arm_file.exists() else None
    if arm is None:
        from ..physics.arm import example_arm

        arm = example_arm(n).ode_model()
    return arm, object_model(load_object(_MODELS / "square_200g.yaml"), n)


def _build_times(sizes, skip_cold_object_above: int | None) -> None:
    from ..fmu.packaging import build_fmu

    # "next variant": the same model's FMI 3.0 model-exchange FMU right after, which links the
    # functions object the first build compiled (only the wrapper is compiled again)
    print(f"{'model':<16} {'C bytes':>9} {'first s':>8} {'cached s':>9} {'ratio':>7} {'next variant s':>15} "
          f"{'ratio':>6}")
    old = os.environ.get("OCTOCOSIM_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["OCTOCOSIM_CACHE"] = tmp
        try:
            for n in sizes:
                for model in _models(n):
                    from ..fmu.c_sources import generate_code

                    size = len(generate_code(model, 2, "cs").functions_c)
                    if (skip_cold_object_above is not None and n > skip_cold_object_above
                            and model.name.startswith("object")):
                        print(f"{model.name:<16} {size:>9} {'(skipped in --quick)':>27}")
                        continue
                    t0 = time.perf_counter()
                    build_fmu(model, 2, "cs")
                    first = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    build_fmu(model, 2, "cs")
                    cached = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    build_fmu(model, 3, "me")
                    variant = time.perf_counter() - t0
                    print(f"{model.name:<16} {size:>9} {first:>8.2f} {cached:>9.3f} {first / cached:>6.0f}x "
                          f"{variant:>15.2f} {variant / first:>5.2f}x", flush=True)
        finally:
            if old is None:
                os.environ.pop("OCTOCOSIM_CACHE", None)
            else:
                os.environ["OCTOCOSIM_CACHE"] = old


def _per_call(fn, number: int, repeat: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def _step_costs(number: int, repeat: int) -> None:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from ..fmu.packaging import build_fmu
    from ..fmu.stepper import FmuStepper

    arm, obj = _models(4)
    pose = {"x": 0.25, "y": 0.12, "heading": 0.0}
    print(f"{'FMU (4 links)':<16} {'casadi rhs us':>13} {'fmpy step us':>13} {'ratio':>6} "
          f"{'FmuStepper us':>14} {'ratio':>6} {'DoStep only us':>15} {'ratio':>6}")
    for model in (arm, obj):
        path = build_fmu(model, 2, "cs")
        ins, outs = [v.name for v in model.inputs], [v.name for v in model.outputs]
        start = pose if model is obj else {}
        x, u, p = model.x0.copy(), model.u0.copy(), model.p0
        for k, v in start.items():
            x[model.index("states", k)] = v
        base = _per_call(lambda: model.rhs(x, u, p), number, repeat)

        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        unzip = extract(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="bench")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for k, v in start.items():
            fmu.setReal([vr[k]], [v])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        vin, vout, uvals = [vr[n] for n in ins], [vr[n] for n in outs], list(u)
        clock = [0.0]

        def fmpy_step():
            fmu.setReal(vin, uvals)
            fmu.doStep(clock[0], 1e-3)
            clock[0] += 1e-3
            return fmu.getReal(vout)

        high = _per_call(fmpy_step, number, repeat)
        fmu.terminate()
        fmu.freeInstance()

        with FmuStepper(path, ins, outs, start) as s:
            s.u[:] = u
            fast = _per_call(lambda: s.step(1e-3), number, repeat)
            t_do = [s.time]
            calls = s.instance.calls

            def do_only():
                calls.do_step(t_do[0], 1e-3)
                t_do[0] += 1e-3

            do = _per_call(do_only, number, repeat)
        print(f"{model.name:<16} {base * 1e6:>13.1f} {high * 1e6:>13.1f} {high / base:>5.1f}x "
              f"{fast * 1e6:>14.1f} {fast / base:>5.1f}x {do * 1e6:>15.1f} {do / base:>5.1f}x", flush=True)


def run(quick: bool = False) -> int:
    """Print build times and per-step costs; returns 0.

    Parameters
    ----------
    quick : bool
        Fewer timed steps (300 x 3 instead of 3000 x 5), and the 30-link object FMU is not built.
    """
    number, repeat = (300, 3) if quick else (3000, 5)
    print("-- build time, FMI 2.0 co-simulation (first: empty cache; cached: second request) --")
    _build_times((4, 30), skip_cold_object_above=4 if quick else None)
    print("-- one 1 ms co-simulation step from Python (baseline: one casadi.Function rhs call) --")
    _step_costs(number, repeat)
    print("FmuStepper: one step = SetReal(all inputs) + DoStep + GetReal(all outputs) via raw ctypes")
    return 0
