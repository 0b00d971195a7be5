"""Benchmark: a whole scenario run, co-simulated on FMUs beside the monolithic in-process integration.

Each run goes in a fresh process (``octocosim run``), so its peak memory is
its own; all use the same scenario, controller, sequence and detector, and
the FMUs (and the direct model's compiled step) are built and cached before
timing.  Printed per mode: simulated and wall time, real-time factor, peak
resident memory, the final area error, and the co-simulation's wall time
over the direct integration's, measured in this run.  The default scenario
is square_4link; ``--scenario scenarios/cuboid_30link.yaml`` runs the
paper's 30-link experiment (several minutes per mode, so only
Gauss-Seidel unless ``--modes`` asks for more).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["run", "run_in_process"]

_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "square_4link.yaml"


def run_in_process(scenario, mode: str, quick: bool) -> dict:
    """Run `scenario` in `mode` in a fresh Python process; returns its ``summary.json``.

    Parameters
    ----------
    scenario : path-like
        The scenario file.
    mode : str
        ``simulation.mode``.
    quick : bool
        One attempt at one position only.
    """
    cmd = [sys.executable, "-m", "octocosim.cli", "run", str(scenario), "-q", "--set", f"simulation.mode={mode}"]
    if quick:
        cmd += ["--set", "sequence.positions=1", "--set", "sequence.attempts_per_position=1"]
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.run(cmd + ["-o", out], capture_output=True, text=True)
        path = Path(out) / "summary.json"
        if not path.is_file():
            raise RuntimeError(f"octocosim run failed: {proc.stderr.strip()[-500:]}")
        return json.loads(path.read_text())


def run(quick: bool = False, scenario=None, modes=None) -> int:
    """Print the benchmark table; returns 0.

    Parameters
    ----------
    quick : bool
        Each run makes one attempt at one position only.
    scenario : path-like, optional
        The scenario file; default ``scenarios/square_4link.yaml``.
    modes : sequence of str, optional
        The ``simulation.mode`` values to time; default gauss-seidel, jacobi and direct for the
        default scenario, gauss-seidel only for another.
    """
    scenario = Path(scenario) if scenario else _SCENARIO
    if modes is None:
        modes = ("gauss-seidel", "jacobi", "direct") if scenario == _SCENARIO else ("gauss-seidel",)
    for mode in sorted(set(modes) | {"gauss-seidel"}):  # warm the caches (builds, compiled functions)
        run_in_process(scenario, mode, quick=True)
    rows = {}
    print(f"scenario {scenario.stem}{' (quick: one attempt)' if quick else ''}")
    print(f"{'mode':>13} {'simulated s':>12} {'wall s':>8} {'RTF':>6} {'peak MB':>8} {'area error %':>13}")
    for mode in modes:
        s = rows[mode] = run_in_process(scenario, mode, quick)
        err = s.get("area_error")
        print(f"{mode:>13} {s['simulated_time_s']:>12.1f} {s['wall_time_s']:>8.1f} {s['real_time_factor']:>6.1f} "
              f"{s.get('peak_memory_mb') or float('nan'):>8.0f} {'-' if err is None else f'{err:.2f}':>13}",
              flush=True)
    if "direct" in rows:
        for mode, s in rows.items():
            if mode != "direct":
                print(f"{mode:>13} / direct wall time: {s['wall_time_s'] / rows['direct']['wall_time_s']:.2f}")
    return 0
