"""The ``octocosim`` command line.

This module only parses arguments and calls the library; each subcommand
imports what it needs when it runs, so ``octocosim --help`` is instant.
Errors a user can cause are printed as one line each, without a traceback,
and give a non-zero exit status.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]

EXIT_ERROR = 2
EXIT_CHECK_FAILED = 1


def _cmd_run(args):
    from .results.directory import run_scenario

    summary = run_scenario(args.scenario, out_dir=args.output, progress=not args.quiet,
                           overrides=dict(args.set or []), profile=args.profile)
    return 0 if summary.get("status") == "completed" else EXIT_ERROR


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
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    import yaml

    return key.strip(), yaml.safe_load(value)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``octocosim`` command."""
    p = argparse.ArgumentParser(prog="octocosim", description=__doc__.splitlines()[0])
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

    s = sub.add_parser("bench", help="benchmarks (timings as ratios against baselines run alongside)")
    s.add_argument("name", choices=["arm", "hull", "fmu", "run", "mujoco", "impacts", "all"])
    s.add_argument("--quick", action="store_true", help="fewer repetitions")
    s.add_argument("--scenario", default=None, help="bench run: the scenario file (default square_4link)")
    s.add_argument("--modes", default=None, type=lambda v: v.split(","), metavar="MODE[,MODE]",
                   help="bench run/impacts: simulation modes to time and compare (default gauss-seidel,jacobi,"
                        "error-controlled,model-exchange)")
    s.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the ``octocosim`` command with `argv` (default ``sys.argv[1:]``).

    Returns the exit status instead of exiting, so tests call it in-process.

    Parameters
    ----------
    argv : list of str, optional
        The command line after the program name, e.g. ``["run", "scenarios/square_4link.yaml", "-q"]``.
    """
    from .errors import OctocosimError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except OctocosimError as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            print(f"octocosim: error: {line}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("octocosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
