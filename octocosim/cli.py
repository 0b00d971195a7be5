"""The ``octocosim`` command line.

This module only parses arguments and calls the library; each subcommand
imports what it needs when it runs, so ``octocosim --help`` is instant.
Errors a user can cause are printed as one line each, without a traceback,
and give a non-zero exit status.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading

__all__ = ["main"]

EXIT_ERROR = 2
EXIT_CHECK_FAILED = 1
#: A run that finished without a model of the object (the same code as a failed check).
EXIT_NO_RECONSTRUCTION = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM

_RUN_EXIT = {"completed": 0, "no_reconstruction": EXIT_NO_RECONSTRUCTION, "interrupted": EXIT_INTERRUPTED}


def _cmd_run(args):
    from .results.directory import run_scenario

    summary = run_scenario(args.scenario, out_dir=args.output, progress=not args.quiet,
                           overrides=dict(args.set or []), profile=args.profile)
    out = args.output if args.output is not None else os.path.join("results", summary.get("scenario", ""))
    status, stopped = summary.get("status"), summary.get("stopped") or {}
    reason = " ".join(str(stopped.get("reason", "")).split())
    if status == "failed":
        print(f"octocosim: error: the run failed at t={stopped.get('t', 0):g} s: {reason} (what it gathered is in "
              f"{out})", file=sys.stderr)
    elif status == "no_reconstruction":
        print(f"octocosim: error: no reconstruction: {reason} (results in {out})", file=sys.stderr)
    elif status == "interrupted":
        print(f"octocosim: {reason} (what it gathered is in {out})", file=sys.stderr)
    return _RUN_EXIT.get(status, EXIT_ERROR)


def _cmd_grasp(args):
    from .results.grasp_figures import grasp_cli

    return grasp_cli(args)


def _directions(text: str) -> list:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated angles in rad, e.g. 0,1.5708")


def _cmd_export(args):
    from .fmu.model_files import export_cli

    return export_cli(args)


def _cmd_study(args):
    from .studies.hull_studies import study_cli

    return study_cli(args)


def _cmd_check(args):
    from .controller.checks import check_cli

    return check_cli(args)


def _cmd_report(args):
    from .results.summary import report_cli

    return report_cli(args)


def _cmd_compare(args):
    from .results.summary import compare_cli

    return compare_cli(args)


def _cmd_sweep(args):
    from .studies.sweep import sweep_cli

    return sweep_cli(args)


def _cmd_schema(args):
    from .files.scenario import schema_cli

    return schema_cli(args)


def _cmd_bench(args):
    from .bench import bench_cli

    return bench_cli(args)


def _key_value(text: str):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text[:80]!r}")
    key, value = text.split("=", 1)
    key = key.strip()
    if not key or len(key) > 200 or not all(part.isidentifier() for part in key.split(".")):
        raise argparse.ArgumentTypeError(f"FIELD must be a dotted field name such as sequence.positions, "
                                         f"got {key[:80]!r}")
    from .files.safe_yaml import YAMLProblem, parse_yaml

    try:
        return key, parse_yaml(value)
    except YAMLProblem as e:
        raise argparse.ArgumentTypeError(f"{key}: the value {value[:80]!r} is {e}") from None


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as one ``octocosim: error:`` line like every other error."""

    def error(self, message):
        """Print the problem in one line (with where to find the usage) and exit with status 2.

        Parameters
        ----------
        message : str
            argparse's description of the problem.
        """
        self.exit(EXIT_ERROR, f"octocosim: error: {self.prog}: {' '.join(message.split())} "
                              f"(see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``octocosim`` command."""
    p = _Parser(prog="octocosim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("run", help="co-simulate a scenario: Octograsp then the inverse convex hull")
    s.add_argument("scenario", help="scenario YAML file, e.g. scenarios/square_4link.yaml")
    s.add_argument("-o", "--output", default=None, help="results directory (default results/<scenario name>)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    s.add_argument("--set", action="append", type=_key_value, metavar="FIELD=VALUE",
                   help="override a top-level scenario field (repeatable)")
    s.add_argument("--profile", action="store_true",
                   help="time the parts of each control period (summary.json: profile_us_per_period)")
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("grasp", help="plan a whole-arm grasp on the exploration's model, close it on the FMUs "
                                     "and push the object until it slips, beside the grasp planned on the truth")
    s.add_argument("scenario", help="scenario YAML file (its grasp section)")
    s.add_argument("--run", default=None, help="a finished run of the scenario to take the model from (default: "
                                               "run the exploration first)")
    s.add_argument("-o", "--output", default=None, help="directory for grasp.json and grasp.png (default: --run, "
                                                        "or results/<scenario name>)")
    s.add_argument("--directions", type=_directions, default=None, metavar="A,B,...",
                   help="disturbance directions, rad (default grasp.directions)")
    s.add_argument("--set", action="append", type=_key_value, metavar="FIELD=VALUE",
                   help="override a scenario field, e.g. grasp.ramp_time=2 (repeatable)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    s.set_defaults(func=_cmd_grasp)

    s = sub.add_parser("export", help="build an FMU (or an SSP) from a model file")
    s.add_argument("model", help="arm or object model YAML in models/")
    s.add_argument("--fmi", choices=["2", "3"], default="2", help="FMI version (default 2)")
    s.add_argument("--kind", choices=["me", "cs"], default="cs", help="model exchange or co-simulation (default cs)")
    s.add_argument("--n-links", type=int, default=None, help="object FMU: number of arm links it serves (default 4)")
    s.add_argument("--arm", metavar="FILE", default=None,
                   help="object FMU: serve this arm (an arm or a scenario file): its link count and capsule radii")
    s.add_argument("--arm-radius", type=float, metavar="R", default=None,
                   help="object FMU: capsule radius of the links in m (default the --arm's, else 0.01)")
    s.add_argument("--ssp", metavar="OBJECT", default=None,
                   help="write an SSP of the arm MODEL coupled to this object model instead")
    s.add_argument("-o", "--output", default=".", help="directory to write into (default .)")
    s.set_defaults(func=_cmd_export)

    s = sub.add_parser("study", help="inverse convex hull parameter studies (paper Section 3.2)")
    s.add_argument("name", choices=["discretisation", "timing", "aexp"])
    s.add_argument("-o", "--output", default=".", help="directory for <name>.csv and <name>.png")
    s.add_argument("--shape", action="append", default=None, metavar="WKT",
                   help="study this polygon (WKT) instead of the three built-in shapes (repeatable)")
    s.set_defaults(func=_cmd_study)

    s = sub.add_parser("check", help="controller checks against python-control models (Figures 10, 11)")
    s.add_argument("name", choices=["impedance", "torque"])
    s.add_argument("scenario", nargs="?", default=None, help="scenario whose arm and controller to check")
    s.add_argument("-o", "--output", default=".", help="directory for CSV and PNG")
    s.set_defaults(func=_cmd_check)

    s = sub.add_parser("report", help="rebuild the report of a results directory")
    s.add_argument("directory")
    s.set_defaults(func=_cmd_report)

    s = sub.add_parser("compare", help="two run summaries side by side")
    s.add_argument("first")
    s.add_argument("second")
    s.set_defaults(func=_cmd_compare)

    s = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    s.add_argument("sweep", help="sweep YAML file")
    s.add_argument("-o", "--output", default=None, help="results directory")
    s.add_argument("--workers", type=int, default=2, help="local cluster size (default 2)")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use an existing Dask scheduler")
    s.set_defaults(func=_cmd_sweep)

    s = sub.add_parser("schema", help="print the JSON Schema of scenario files")
    s.add_argument("-o", "--output", default=None, help="write to this file instead of stdout")
    s.set_defaults(func=_cmd_schema)

    s = sub.add_parser("bench", help="benchmarks (timings as ratios against baselines run alongside) and the "
                                     "placement study")
    s.add_argument("name", choices=["arm", "hull", "fmu", "run", "mujoco", "impacts", "placements", "grasp", "all"])
    s.add_argument("--quick", action="store_true", help="fewer repetitions")
    s.add_argument("--scenario", default=None, help="bench run: the scenario file (default square_4link)")
    s.add_argument("--modes", default=None, type=lambda v: v.split(","), metavar="MODE[,MODE]",
                   help="bench run/impacts: simulation modes to time and compare (default gauss-seidel,jacobi,"
                        "error-controlled,model-exchange)")
    s.add_argument("--count", type=int, default=None, help="bench placements: placements per arm and object")
    s.add_argument("--seed", type=int, default=None, help="bench placements: random seed of the placements")
    s.add_argument("--workers", type=int, default=None, help="bench placements: Dask workers (1: none)")
    s.add_argument("--arms", default=None, type=lambda v: v.split(","), metavar="N[,N]",
                   help="bench placements: arms by link count (default 4,30)")
    s.add_argument("--objects", default=None, type=lambda v: v.split(","), metavar="NAME[,NAME]",
                   help="bench placements: objects (default cuboid,square,triangle,pentagon,circle)")
    s.add_argument("-o", "--output", default=None, help="bench placements: results directory")
    s.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the ``octocosim`` command with `argv` (default ``sys.argv[1:]``).

    Returns the exit status instead of exiting, so tests call it in-process:
    0 success, 1 a check failed (``check``) or a run gave no model of the
    object, 2 an error (one ``octocosim: error:`` line each, no traceback),
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM).  SIGINT and SIGTERM
    raise an exception in the main thread, so a run frees its FMUs and
    writes what it gathered before the command ends.  Set
    ``OCTOCOSIM_TRACEBACK=1`` to see the traceback of an unexpected error.

    Parameters
    ----------
    argv : list of str, optional
        The command line after the program name, e.g. ``["run", "scenarios/square_4link.yaml", "-q"]``.
    """
    from .errors import RECEIVED_SIGNALS, OctocosimError, Terminated

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, or a usage error already printed
        return e.code if isinstance(e.code, int) else EXIT_ERROR
    del RECEIVED_SIGNALS[:]
    try:
        with _signals_raise(), _one_line_warnings():
            status = int(args.func(args) or 0)
        if status == 0 and RECEIVED_SIGNALS:  # a signal some library swallowed
            raise Terminated(RECEIVED_SIGNALS[-1]) if RECEIVED_SIGNALS[-1] != signal.SIGINT else KeyboardInterrupt
        if status == EXIT_INTERRUPTED and RECEIVED_SIGNALS[-1:] == [signal.SIGTERM]:
            status = EXIT_TERMINATED
        return status
    except OctocosimError as e:
        _error_lines(str(e).splitlines() or [type(e).__name__])
        return EXIT_ERROR
    except Terminated:
        print("octocosim: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("octocosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as e:  # the machine's doing (a file, a directory, the disk), not a bug
        where = f"{e.filename}: " if e.filename else ""
        _error_lines([f"{where}{e.strerror or ' '.join(str(e).split())}"])
        return EXIT_ERROR
    except Exception as e:  # a bug: still one line, unless asked for the traceback
        if os.environ.get("OCTOCOSIM_TRACEBACK"):
            raise
        _error_lines([f"internal error: {type(e).__name__}: {' '.join(str(e).split())[:500]} "
                      "(set OCTOCOSIM_TRACEBACK=1 for the traceback, and please report it)"])
        return EXIT_ERROR


def _error_lines(lines: list[str]) -> None:
    for line in lines:
        print(f"octocosim: error: {line}", file=sys.stderr)


@contextlib.contextmanager
def _signals_raise():
    """SIGINT raises KeyboardInterrupt and SIGTERM :class:`~octocosim.errors.Terminated` in the main thread.

    Each signal is also recorded (:data:`~octocosim.errors.RECEIVED_SIGNALS`)
    for the library to raise again where an extension swallowed it.  A
    signal the process ignores (``nohup``, a background job) stays ignored.
    """
    from .errors import RECEIVED_SIGNALS, Terminated

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_for(signum, frame):
        RECEIVED_SIGNALS.append(signum)
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, raise_for)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def _one_line_warnings():
    """Warnings (e.g. a damaged build cache entry being rebuilt) as one ``octocosim: warning:`` line."""
    import warnings

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"octocosim: warning: {' '.join(str(message).split())}", file=file or sys.stderr)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
