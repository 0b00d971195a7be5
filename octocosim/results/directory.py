"""``octocosim run``: a scenario file in, a results directory out.

Nothing is lost when a run fails part-way: whatever was gathered is
written, and ``summary.json`` says where (time, position, attempt, phase)
and why the run stopped.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["run_scenario"]


def run_scenario(path, out_dir=None, progress: bool = True, overrides: dict | None = None,
                 profile: bool = False) -> dict:
    """Run a scenario file and write its results directory.

    Parameters
    ----------
    path : path-like
        Scenario YAML.
    out_dir : path-like, optional
        Results directory (default ``results/<scenario name>``).
    progress : bool
        Print progress lines (position, attempt, joint, simulated time) to stderr.
    overrides : dict, optional
        Dotted scenario fields to replace, e.g. ``{"sequence.positions": 1}``.
    profile : bool
        Time the parts of the compiled control periods; ``summary.json`` gets ``profile_us_per_period``.

    Returns
    -------
    dict
        The summary also written to ``summary.json``.
    """
    from ..files.scenario import load_scenario
    from ..run.scenario_run import simulate
    from .summary import print_summary
    from .writer import write_results

    scenario = load_scenario(path, overrides=overrides)
    out = Path(out_dir) if out_dir else Path("results") / scenario.name
    out.mkdir(parents=True, exist_ok=True)
    result = simulate(scenario, progress=progress, profile=profile)
    summary = write_results(result, out)
    if progress:
        print_summary(summary, out)
    return summary
