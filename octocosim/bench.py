"""``octocosim bench NAME``: benchmarks, never pass/fail tests.

Each benchmark lives in ``octocosim/benchmarks/<name>.py`` with a
``run(quick: bool) -> int`` function.  Benchmarks print timings as ratios
against a baseline measured in the same run, because the machines they run
on are shared and noisy.
"""

from __future__ import annotations

import importlib

__all__ = ["bench_cli", "BENCHMARKS"]

BENCHMARKS = ("arm", "hull", "fmu", "run")


def bench_cli(args) -> int:
    """Run the benchmark named by ``args.name`` (or all of them)."""
    names = BENCHMARKS if args.name == "all" else (args.name,)
    status = 0
    for name in names:
        mod = importlib.import_module(f"octocosim.benchmarks.{name}")
        print(f"== benchmark: {name} ==", flush=True)
        status |= int(mod.run(quick=args.quick) or 0)
    return status
