"""``octocosim run``: a scenario file in, a results directory out.

Nothing is lost when a run fails part-way, is interrupted (Ctrl-C, SIGTERM)
or cannot even begin: whatever was gathered is written, and ``summary.json``
says where (time, position, attempt, phase) and why the run stopped.  A
results directory that cannot be written is an error before anything is
simulated.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import OutputError

__all__ = ["run_scenario", "prepare_results_dir"]


def run_scenario(path, out_dir=None, progress: bool = True, overrides: dict | None = None,
                 profile: bool = False) -> dict:
    """Run a scenario file and write its results directory.

    The scenario and its arm and object files are validated, and the
    results directory is made and checked writable, before anything is
    simulated.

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

    Raises
    ------
    InputFileError
        The scenario, arm or object file is invalid (nothing is written).
    OutputError
        The results directory cannot be made or written (nothing is simulated).
    """
    from ..files.scenario import load_scenario
    from ..run.scenario_run import simulate
    from .summary import print_summary
    from .writer import write_results, write_setup_failure

    scenario = load_scenario(path, overrides=overrides)
    _check_model_files(scenario)
    out = prepare_results_dir(out_dir, scenario.name)
    try:
        result = simulate(scenario, progress=progress, profile=profile)
    except BaseException as e:  # the models could not be built: say so in summary.json, then stop
        write_setup_failure(out, scenario, e)
        raise
    summary = write_results(result, out)
    if progress:
        print_summary(summary, out)
    return summary


def _check_model_files(scenario) -> None:
    """Validate the scenario's arm and object files, raising every problem of both at once."""
    from ..errors import ModelFileError
    from ..files.arm_file import load_arm_spec
    from ..files.object_file import load_object

    problems = []
    for field, load in (("arm", load_arm_spec), ("object", load_object)):
        try:
            load(scenario.resolve(field))
        except ModelFileError as e:
            problems += e.problems
    if problems:
        raise ModelFileError(problems)


def prepare_results_dir(out_dir, name: str) -> Path:
    """Make the results directory (``results/<name>`` by default) and check that files can be written in it.

    Parameters
    ----------
    out_dir : path-like or None
        The directory asked for; None for the default.  An empty path is refused.
    name : str
        The scenario's name, for the default.

    Raises
    ------
    OutputError
        One line naming the directory and why it cannot be used.

    Examples
    --------
    >>> import tempfile
    >>> d = prepare_results_dir(Path(tempfile.mkdtemp()) / "a" / "b", "s")
    >>> d.is_dir()
    True
    >>> try:
    ...     prepare_results_dir("", "s")
    ... except OutputError as e:
    ...     print(e)
    results directory: got an empty path: give a directory (default results/<scenario name>)
    """
    import os

    from ..files.atomic import new_file_beside

    if out_dir is not None and not str(out_dir).strip():
        raise OutputError("results directory: got an empty path: give a directory (default results/<scenario name>)")
    out = Path(out_dir) if out_dir is not None else Path("results") / name
    try:
        is_file = out.exists() and not out.is_dir()
        if not is_file:
            out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"results directory {_short(out)}: cannot be made: {e.strerror or e}") from None
    if is_file:
        raise OutputError(f"results directory {_short(out)}: exists and is not a directory")
    try:
        fd, probe = new_file_beside(out / "summary.json", suffix=".probe")
        os.close(fd)
        probe.unlink()
    except OSError as e:
        raise OutputError(f"results directory {_short(out)}: cannot be written: {e.strerror or e}") from None
    return out


def _short(path: Path) -> str:
    text = str(path)
    return text if len(text) <= 200 else f"{text[:100]}...{text[-60:]} ({len(text)} characters)"
