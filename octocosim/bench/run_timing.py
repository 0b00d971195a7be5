"""Benchmark: whole scenario runs on the FMUs, beside MuJoCo stepping the same scene from Python.

Each octocosim run goes in a fresh process (``octocosim run --profile``), so
its peak memory is its own, after one warm-up run that builds the caches.
Printed per scenario: simulated and wall time, real-time factor, peak
resident memory, the final area error and the cost of one compiled control
period split into the arm FMU, the object FMU, the coupling, the
controller, the detector signal and the recording (the rest of the wall
time: calibration, the Python periods at events, set-up and the files).

The baseline, measured in the same run (:mod:`octocosim.bench.mujoco_scene`):
MuJoCo stepping the same arm and a box of the object's size and mass on a
table with Coulomb friction, at 1 ms, from Python, under the same
controller law and Octograsp sequence, for 4 and 30 links; its real-time
factor with the Python loop, and that of ``mj_step`` alone.  Timings are
ratios against that baseline; they are never asserted.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["run", "run_in_process"]

_ROOT = Path(__file__).resolve().parents[2]
#: The scenarios timed, by link count.
SCENARIOS = {4: _ROOT / "scenarios" / "square_4link.yaml", 30: _ROOT / "scenarios" / "cuboid_30link.yaml"}


def run_in_process(scenario, overrides: dict | None = None, quick: bool = False) -> dict:
    """Run `scenario` in a fresh Python process with profiling on; returns its ``summary.json``.

    Parameters
    ----------
    scenario : path-like
        The scenario file.
    overrides : dict, optional
        Dotted scenario fields to set.
    quick : bool
        One attempt at one position only.
    """
    cmd = [sys.executable, "-m", "octocosim.cli", "run", str(scenario), "-q", "--profile"]
    sets = dict(overrides or {})
    if quick:
        sets.update({"sequence.positions": 1, "sequence.attempts_per_position": 1})
    for key, value in sets.items():
        cmd += ["--set", f"{key}={json.dumps(value)}"]
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.run(cmd + ["-o", out], capture_output=True, text=True)
        path = Path(out) / "summary.json"
        if not path.is_file():
            raise RuntimeError(f"octocosim run failed: {proc.stderr.strip()[-500:]}")
        return json.loads(path.read_text())


def _split(s: dict) -> str:
    p = s.get("profile_us_per_period") or {}
    parts = ("arm", "object", "coupling", "controller", "detector", "recording")
    compiled = sum(p.get(k, 0.0) for k in parts)
    per_period = 1e6 * s["wall_time_s"] / (s["simulated_time_s"] / 1e-3) if s["simulated_time_s"] else float("nan")
    cells = " ".join(f"{p.get(k, float('nan')):6.1f}" for k in parts)
    return f"{cells} {per_period - compiled:7.1f}"


def run(quick: bool = False, scenario=None, modes=None) -> int:
    """Print the benchmark tables; returns 0.

    Parameters
    ----------
    quick : bool
        One attempt per scenario, 5 s of MuJoCo per case.
    scenario : path-like, optional
        Only this scenario (then no MuJoCo rows for the other link count).
    modes : list of str, optional
        ``simulation.mode`` values to time for each scenario (default gauss-seidel, jacobi,
        error-controlled and model-exchange); the co-simulation modes are also compared with model
        exchange at every impact (:mod:`octocosim.bench.impact_accuracy`).
    """
    from .impact_accuracy import measure, summary_lines
    from .mujoco_scene import baseline_rows

    scenarios = {None: Path(scenario)} if scenario else SCENARIOS
    modes = list(modes or ["gauss-seidel", "jacobi", "error-controlled", "model-exchange"])
    print(f"{'scenario':<16} {'mode':<16} {'sim s':>7} {'wall s':>7} {'cpu s':>7} {'RTF':>6} {'/ GS':>5} "
          f"{'peak MB':>8} {'error %':>8} | us per period: {'arm':>6} {'object':>6} {'coupl':>6} {'ctrl':>6} "
          f"{'detect':>6} {'record':>6} {'rest':>7}")
    ours = {}
    for n, path in scenarios.items():
        run_in_process(path, quick=True)  # warm the caches: FMU builds, compiled functions
        for mode in modes:
            s = run_in_process(path, {"simulation.mode": mode}, quick=quick)
            ours[(n, mode)] = s
            err = s.get("area_error")
            base = ours.get((n, "gauss-seidel"))
            ratio = f"{s['wall_time_s'] / base['wall_time_s']:5.2f}" if base else "-"
            print(f"{path.stem:<16} {mode:<16} {s['simulated_time_s']:>7.1f} {s['wall_time_s']:>7.1f} "
                  f"{s.get('cpu_time_s') or float('nan'):>7.1f} {s['real_time_factor']:>6.1f} {ratio:>5} "
                  f"{s.get('peak_memory_mb') or float('nan'):>8.0f} {'-' if err is None else f'{err:.2f}':>8} | "
                  f"{'':15}{_split(s)}", flush=True)
    compared = [m for m in modes if m in ("gauss-seidel", "jacobi", "error-controlled")]
    for n, path in scenarios.items():
        if not compared:
            break
        rows = measure(path, compared, {"sequence.positions": 1, "sequence.attempts_per_position": 1} if quick
                       else None)
        print(f"-- {path.stem}: impulse the object receives at each impact, against model exchange "
              f"(open-loop replays)", flush=True)
        for line in summary_lines(rows, compared):
            print(line, flush=True)
    try:
        rows = baseline_rows(quick)
    except ImportError:
        print("MuJoCo baseline skipped: pip install 'octocosim[bench]' (mujoco)")
        return 0
    print(f"{'MuJoCo, same scene':<22} {'us/step':>8} {'RTF':>6} {'mj_step us':>11} {'mj_step RTF':>12} "
          f"| octocosim / MuJoCo: {'RTF':>5} {'vs mj_step':>10}")
    for row in rows:
        n = row["links"]
        mj = row["split_us"].get("mujoco", float("nan"))
        s = ours.get((n, "gauss-seidel")) if scenario is None else next(iter(ours.values()), None)
        ratio = f"{s['real_time_factor'] / row['rtf']:5.2f} {s['real_time_factor'] / (1e3 / mj):10.2f}" if s else "-"
        print(f"{n:>2} links{'':<14} {row['us_per_step']:>8.1f} {row['rtf']:>6.1f} {mj:>11.1f} {1e3 / mj:>12.1f} "
              f"| {'':20}{ratio}", flush=True)
    print("MuJoCo's loop runs the same controller law and sequence in Python; mj_step alone is its physics "
          "(semi-implicit Euler at 1 ms, no error control).")
    return 0
