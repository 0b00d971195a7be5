"""Parameter sweeps: many independent scenario runs on a Dask cluster, one table.

The runs come from a sweep file (:mod:`octocosim.files.sweep_file`).  Every
run is independent and writes its own results directory ``runs/<run id>/``;
``sweep.csv`` has one row per run (a run that raised is a row with its
error) and ``sweep.png`` plots the final area error against each swept
field.  Running the same sweep again skips the runs whose results are
already there.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from ..files.sweep_file import load_sweep, run_id

__all__ = ["run_one", "run_sweep", "sweep_cli", "read_table", "TABLE_COLUMNS"]

TABLE_COLUMNS = ["run", "status", "error", "area_error", "area_error_vs_final_pose", "area_error_after_attempt",
                 "attempts", "object_displacement_max_m", "detection_precision", "detection_recall",
                 "simulated_time_s", "wall_time_s", "directory"]
_FINISHED = ("completed", "no_reconstruction", "failed")


def run_one(scenario_path: str, out_dir: str, overrides: dict) -> dict:
    """Run one scenario and return its table row; never raises for a failed run.

    This is the function the Dask workers execute.  The row holds the run's
    status and, if it raised, the error instead of the results.

    Parameters
    ----------
    scenario_path : str
        The scenario file.
    out_dir : str
        The run's results directory, created if missing; ``overrides.json`` is written into it first.
    overrides : dict
        Dotted-key scenario overrides of this run.
    """
    from ..results.directory import run_scenario

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "overrides.json").write_text(json.dumps(overrides, indent=2, sort_keys=True) + "\n")
    t0 = time.perf_counter()
    try:
        summary = run_scenario(scenario_path, out, progress=False, overrides=overrides)
    except Exception as e:  # the sweep records it as a row
        return {"status": "error", "error": f"{type(e).__name__}: {e}".replace("\n", "; "),
                "wall_time_s": time.perf_counter() - t0, "directory": str(out)}
    return _row_from_summary(summary, out)


def _row_from_summary(summary: dict, out: Path) -> dict:
    det = summary.get("detection") or {}
    stopped = summary.get("stopped") or {}
    errs = summary.get("area_error_after_attempt") or []
    return {"status": summary.get("status"), "error": stopped.get("reason", ""),
            "area_error": summary.get("area_error"), "area_error_vs_final_pose": summary.get("area_error_vs_final_pose"),
            "area_error_after_attempt": " ".join(f"{e:.6g}" for e in errs), "attempts": summary.get("attempts"),
            "object_displacement_max_m": summary.get("object_displacement_max_m"),
            "detection_precision": det.get("precision"), "detection_recall": det.get("recall"),
            "simulated_time_s": summary.get("simulated_time_s"), "wall_time_s": summary.get("wall_time_s"),
            "directory": str(out)}


def _finished_row(out: Path, overrides: dict) -> Optional[dict]:
    try:
        done = json.loads((out / "overrides.json").read_text()) == json.loads(json.dumps(overrides))
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if done and summary.get("status") in _FINISHED:
        return _row_from_summary(summary, out)
    return None


def _flat(key: str, value) -> dict:
    if isinstance(value, (list, tuple)):
        return {f"{key}[{i}]": v for i, v in enumerate(value)}
    return {key: value}


def _write_table(path: Path, rows: list[dict], fields: list[str]) -> None:
    from ..files.atomic import atomic_write

    cols = ["run"] + fields + [c for c in TABLE_COLUMNS if c != "run"]
    with atomic_write(path) as f:
        w = csv.DictWriter(f, cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else (f"{r[k]:.9g}" if isinstance(r[k], float) else r[k]))
                        for k in cols})


def read_table(path) -> list[dict]:
    """Rows of a ``sweep.csv``, with numbers as floats and empty cells as None.

    Parameters
    ----------
    path : path-like
        The ``sweep.csv``.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = p.write_text("run,area_error,status\\nrun0001,4.5,completed\\nrun0002,,error\\n")
    >>> [(r["run"], r["area_error"]) for r in read_table(p)]
    [('run0001', 4.5), ('run0002', None)]
    """
    def conv(v):
        if v == "":
            return None
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as f:
        return [{k: (v if k in ("run", "status", "error", "directory", "area_error_after_attempt") else conv(v))
                 for k, v in row.items()} for row in csv.DictReader(f)]


def _plot(path: Path, rows: list[dict], fields: list[str], title: str) -> Optional[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files.atomic import save_figure

    numeric = [c for c in fields if any(isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool)
                                        for r in rows)
               and len({r.get(c) for r in rows}) > 1]
    if not numeric:
        numeric = fields[:1]
    if not numeric:
        return None
    fig, axes = plt.subplots(1, len(numeric), figsize=(4.2 * len(numeric), 3.6), squeeze=False)
    for ax, c in zip(axes[0], numeric):
        ok = [r for r in rows if isinstance(r.get("area_error"), (int, float))]
        bad = [r for r in rows if not isinstance(r.get("area_error"), (int, float))]
        xs = [r.get(c) for r in ok]
        if all(isinstance(x, (int, float)) for x in xs + [r.get(c) for r in bad]):
            ax.plot(xs, [r["area_error"] for r in ok], "o", color="tab:red", alpha=0.8, label="final area error")
            if bad:
                ax.plot([r.get(c) for r in bad], [0.0] * len(bad), "x", color="k", label="run failed")
            uniq = sorted({x for x in xs})
            if len(uniq) < len(xs):
                means = [np.mean([r["area_error"] for r in ok if r.get(c) == u]) for u in uniq]
                ax.plot(uniq, means, "-", color="tab:red", lw=1.0, label="mean")
        ax.set_xlabel(c)
        ax.set_ylabel("final area error (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def _client(workers: int, scheduler: Optional[str]):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        from ..errors import OctocosimError

        raise OctocosimError("sweeps need Dask: pip install 'dask[distributed]' (or octocosim[sweep])") from None
    if scheduler:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def run_sweep(path, out_dir=None, workers: int = 2, scheduler: Optional[str] = None, client=None,
              progress: bool = True) -> list[dict]:
    """Run every run of a sweep file on Dask; write ``sweep.csv`` and ``sweep.png``.

    Parameters
    ----------
    path : path-like
        Sweep YAML.
    out_dir : path-like, optional
        Results directory (default ``results/sweeps/<sweep name>``).
    workers : int
        Size of the local cluster started when neither `scheduler` nor `client` is given.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its
        workers must see the same files (scenario, models, `out_dir`).
    client : dask.distributed.Client, optional
        An existing client to submit to.
    progress : bool
        Print a line per finished run, and the totals, on stderr.

    Returns
    -------
    list of dict
        The table rows, in run order.
    """
    sweep, runs = load_sweep(path)
    path = Path(path).resolve()
    scenario_path = str((path.parent / sweep.scenario).resolve())
    out = Path(out_dir) if out_dir else Path("results") / "sweeps" / sweep.name
    out = out.resolve()
    (out / "runs").mkdir(parents=True, exist_ok=True)
    fields = sweep.fields
    rows: list[Optional[dict]] = [None] * len(runs)
    todo = []
    for k, o in enumerate(runs):
        rid = run_id(k, o)
        done = _finished_row(out / "runs" / rid, o)
        if done is not None:
            rows[k] = done
        else:
            todo.append(k)
    for k in range(len(runs)):
        if rows[k] is not None:
            rows[k] = _decorate(rows[k], k, runs[k], fields)
    columns = [c for key in fields for c in _flat(key, runs[0].get(key))] if runs else []

    def say(text):
        if progress:
            print(text, file=sys.stderr, flush=True)

    say(f"sweep {sweep.name}: {len(runs)} runs, {len(runs) - len(todo)} already finished")
    table = out / "sweep.csv"
    if todo:
        own = client is None
        cluster = None
        if own:
            client, cluster = _client(workers, scheduler)
        try:
            futures = {client.submit(run_one, scenario_path, str(out / "runs" / run_id(k, runs[k])), runs[k],
                                     pure=False, key=f"octocosim-{sweep.name}-{run_id(k, runs[k])}"): k
                       for k in todo}
            from dask.distributed import as_completed

            for fut in as_completed(list(futures)):
                k = futures[fut]
                try:
                    row = fut.result()
                except Exception as e:  # a lost worker must cost one row, not the sweep
                    row = {"status": "error", "error": f"{type(e).__name__}: {e}".replace("\n", "; ")}
                rows[k] = _decorate(row, k, runs[k], fields)
                say(f"  {rows[k]['run']}: {rows[k]['status']}"
                    + (f", area error {rows[k]['area_error']:.2f} %" if rows[k].get("area_error") is not None else "")
                    + (f" ({rows[k]['error']})" if rows[k].get("error") else ""))
                _write_table(table, [r for r in rows if r is not None], columns)
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    _write_table(table, rows, columns)
    try:
        _plot(out / "sweep.png", rows, columns, f"sweep {sweep.name}: {len(runs)} runs")
    except Exception as e:  # the table is what matters
        say(f"  plot not drawn: {e}")
    say(f"table in {table}")
    return rows


def _decorate(row: dict, k: int, overrides: dict, fields: list[str]) -> dict:
    out = {"run": run_id(k, overrides)}
    for key in fields:
        out.update(_flat(key, overrides.get(key)))
    out.update(row)
    return out


def sweep_cli(args) -> int:
    """``octocosim sweep SWEEP.yaml [-o DIR] [--workers N] [--scheduler ADDRESS]``.

    Returns 0 if every run completed, else 1.

    Parameters
    ----------
    args : argparse.Namespace
        ``sweep`` (the file), ``output``, ``workers`` and ``scheduler``, as for :func:`run_sweep`.
    """
    rows = run_sweep(args.sweep, out_dir=args.output, workers=args.workers, scheduler=args.scheduler)
    bad = sum(1 for r in rows if r.get("status") != "completed")
    print(f"{len(rows)} runs, {len(rows) - bad} completed, {bad} failed")
    return 0 if bad == 0 else 1
