"""Benchmark: the whole square_4link run, co-simulated on FMUs beside the direct in-process integration.

Both runs use the same scenario, controller, sequence and detector; the
FMUs (and the direct model's compiled step) are built and cached before
timing.  Printed: wall time, real-time factor, and the ratio of the
co-simulation's cost to the direct integration's, measured in this run.
Targets (issue 6): real-time factor at least 50, co-simulation at most 2x
the direct integration.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

__all__ = ["run"]

_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "square_4link.yaml"


def _one(mode: str, quick: bool) -> dict:
    from ..runner import run_scenario

    overrides = {"simulation.mode": mode}
    if quick:
        overrides.update({"sequence.positions": 1, "sequence.attempts_per_position": 1})
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        s = run_scenario(_SCENARIO, out_dir=out, progress=False, overrides=overrides)
        s["outer_wall_s"] = time.perf_counter() - t0
    return s


def run(quick: bool = False) -> int:
    """Print the benchmark table; returns 0."""
    # Warm the caches (FMU builds, compiled controller, reference model, direct step).
    for mode in ("gauss-seidel", "direct"):
        _one(mode, quick=True)
    rows = []
    for mode in ("gauss-seidel", "jacobi", "direct"):
        s = _one(mode, quick)
        rows.append((mode, s))
        print(f"{mode:>13}: {s['simulated_time_s']:7.1f} s simulated in {s['wall_time_s']:6.1f} s "
              f"(real-time factor {s['real_time_factor']:5.1f}), final area error {s['area_error']:.1f} %",
              flush=True)
    direct = dict(rows)["direct"]
    for mode, s in rows[:-1]:
        ratio = s["wall_time_s"] / direct["wall_time_s"]
        print(f"{mode:>13} / direct wall time: {ratio:.2f} (target <= 2)")
    return 0
