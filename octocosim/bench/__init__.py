"""``octocosim bench NAME``: benchmarks, never pass/fail tests.

Each benchmark is a module of this package with a ``run(quick: bool) ->
int`` function: ``arm`` (:mod:`.rnea_timing`), ``hull``
(:mod:`.hull_timing`), ``fmu`` (:mod:`.fmu_timing`), ``run``
(:mod:`.run_timing`), ``mujoco`` (:mod:`.mujoco_scene`) and ``grasp``
(:mod:`.grasp_timing`) print timings as
ratios against a baseline measured in the same run, because the machines
they run on are shared and noisy; ``impacts`` (:mod:`.impact_accuracy`) sets
the couplings against model exchange at every impact (``run`` prints it
too), and ``placements`` (:mod:`.placement_bench`) is an accuracy study over
random object placements.
"""

from __future__ import annotations

import importlib

__all__ = ["bench_cli", "BENCHMARKS"]

BENCHMARKS = {"arm": "rnea_timing", "hull": "hull_timing", "fmu": "fmu_timing", "run": "run_timing",
              "mujoco": "mujoco_scene", "impacts": "impact_accuracy", "placements": "placement_bench",
              "grasp": "grasp_timing"}


def bench_cli(args) -> int:
    """Run the benchmark named by ``args.name`` (or all of them).

    Parameters
    ----------
    args : argparse.Namespace
        ``octocosim bench``'s arguments: ``name`` (a key of :data:`BENCHMARKS`, or ``'all'``) and
        ``quick``; for ``run`` also ``scenario`` and ``modes`` (each may be absent or None).
    """
    # 'all' is the timings; the placement study takes hours and is asked for by name
    names = [b for b in BENCHMARKS if b != "placements"] if args.name == "all" else [args.name]
    status = 0
    for name in names:
        mod = importlib.import_module(f"{__name__}.{BENCHMARKS[name]}")
        print(f"== benchmark: {name} ==", flush=True)
        extra = ({"scenario": getattr(args, "scenario", None), "modes": getattr(args, "modes", None)}
                 if name in ("run", "impacts") else {})
        if name == "placements":
            extra = {k: getattr(args, k, None) for k in ("count", "seed", "workers", "arms", "objects", "output")}
        status |= int(mod.run(quick=args.quick, **extra) or 0)
    return status
