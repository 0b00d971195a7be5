"""Sweeps: validation, expansion, and a small sweep on a local Dask cluster of two worker processes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from octocosim.cli import main
from octocosim.errors import ScenarioError
from octocosim.files.scenario import load_scenario
from octocosim.files.sweep_file import expand_sweep, load_sweep
from octocosim.results.directory import run_scenario
from octocosim.studies.sweep import read_table, run_one, run_sweep

from reference import SCENARIOS, TINY_SQUARE

pytestmark = pytest.mark.xdist_group("tiny_square")  # shares a session fixture: one worker


def _write(path, text):
    path.write_text(text)
    return path


def test_every_problem_of_a_sweep_file_is_reported_at_once(tmp_path):
    f = _write(tmp_path / "bad.yaml", f"""
name: bad
scenario: {SCENARIOS / 'square_4link.yaml'}
colour: red
set: {{sequence.postions: 2}}
grid:
  sequence.back_amount: [0.1, -1.0]
  hull.a_exp: [0.05]
""")
    with pytest.raises(ScenarioError) as e:
        load_sweep(f)
    assert len(e.value.problems) == 1 and "colour" in e.value.problems[0]
    f = _write(tmp_path / "bad.yaml", f.read_text().replace("colour: red\n", ""))
    with pytest.raises(ScenarioError) as e:
        load_sweep(f)
    assert len(e.value.problems) == 1 and "set.sequence.postions" in e.value.problems[0]
    f = _write(tmp_path / "bad.yaml", f.read_text().replace("postions", "positions"))
    with pytest.raises(ScenarioError) as e:
        load_sweep(f)
    # only run 2 is invalid, and the line says which value of which field
    (line,) = e.value.problems
    assert "run 2" in line and "sequence.back_amount=-1" in line and str(f) in line
    for p in e.value.problems:
        assert "\n" not in p


def test_grid_and_random_are_exclusive(tmp_path):
    f = _write(tmp_path / "s.yaml", f"name: s\nscenario: {SCENARIOS / 'square_4link.yaml'}\n")
    with pytest.raises(ScenarioError, match="exactly one of 'grid' and 'random'"):
        load_sweep(f)


def test_grid_is_every_combination(tmp_path):
    f = _write(tmp_path / "g.yaml", f"""
name: g
scenario: {SCENARIOS / 'square_4link.yaml'}
grid:
  sequence.back_amount: [0.05, 0.1, 0.2]
  sequence.attempts_per_position: [2, 4]
repeats: 2
""")
    sweep, runs = load_sweep(f)
    assert len(runs) == 12
    combos = {(r["sequence.back_amount"], r["sequence.attempts_per_position"], r["sequence.seed"]) for r in runs}
    assert combos == {(b, a, s) for b in (0.05, 0.1, 0.2) for a in (2, 4) for s in (1, 2)}


def test_random_sample_is_reproducible_and_noise_is_centred_on_the_scenario(tmp_path):
    text = f"""
name: r
scenario: {SCENARIOS / 'square_4link.yaml'}
random:
  samples: 400
  seed: 7
  fields:
    sequence.back_amount: {{uniform: [0.0, 0.5]}}
    sequence.attempts_per_position: {{choice: [2, 3]}}
    object_pose: {{normal: {{std: [0.002, 0.002, 0.01]}}}}
"""
    _, runs = load_sweep(_write(tmp_path / "r.yaml", text))
    _, again = load_sweep(_write(tmp_path / "r2.yaml", text))
    assert runs == again
    back = np.array([r["sequence.back_amount"] for r in runs])
    assert back.min() >= 0.0 and back.max() <= 0.5 and np.ptp(back) > 0.4
    assert {r["sequence.attempts_per_position"] for r in runs} == {2, 3}
    poses = np.array([r["object_pose"] for r in runs])
    base = np.array(load_scenario(SCENARIOS / "square_4link.yaml").object_pose)
    # 400 samples: the mean is within 4 standard errors of the scenario's pose
    assert np.all(np.abs(poses.mean(axis=0) - base) < 4 * np.array([0.002, 0.002, 0.01]) / 20)
    assert poses.std(axis=0) == pytest.approx([0.002, 0.002, 0.01], rel=0.15)
    _, other = load_sweep(_write(tmp_path / "r3.yaml", text.replace("seed: 7", "seed: 8")))
    assert other != runs


def test_a_run_that_raises_is_a_row_with_its_error(tmp_path):
    row = run_one(str(tmp_path / "missing.yaml"), str(tmp_path / "out"), {"sequence.positions": 1})
    assert row["status"] == "error" and "file not found" in row["error"]


def test_sweep_on_a_two_worker_local_cluster_matches_runs_made_one_by_one(tmp_path, tiny_square_results):
    from dask.distributed import Client, LocalCluster

    sweep_file = _write(tmp_path / "tiny.yaml", f"""
name: tiny
scenario: {SCENARIOS / 'square_4link.yaml'}
set: {json.dumps(TINY_SQUARE)}
grid:
  simulation.max_time: [600.0, 30.0, 1.0]
""")
    out = tmp_path / "sweep"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        rows = run_sweep(sweep_file, out, client=client, progress=False)
    table = read_table(out / "sweep.csv")
    assert [r["run"] for r in table] == [r["run"] for r in rows]
    assert [r["simulation.max_time"] for r in table] == [600.0, 30.0, 1.0]
    assert [r["status"] for r in table] == ["completed", "failed", "failed"]
    assert "max_time" in table[1]["error"] and "max_time" in table[2]["error"]
    assert (out / "sweep.png").stat().st_size > 0

    # The same runs made one by one (the first is the session's tiny square run).
    alone = [json.loads((tiny_square_results / "summary.json").read_text()),
             run_scenario(SCENARIOS / "square_4link.yaml", tmp_path / "alone30", progress=False,
                          overrides={**TINY_SQUARE, "simulation.max_time": 30.0})]
    for row, summary in zip(table, alone):
        assert row["area_error"] == pytest.approx(summary["area_error"], rel=1e-7)
        errs = [float(e) for e in row["area_error_after_attempt"].split()]
        assert errs == pytest.approx(summary["area_error_after_attempt"], rel=1e-5)
        assert row["object_displacement_max_m"] == pytest.approx(summary["object_displacement_max_m"], rel=1e-7)
        assert row["attempts"] == summary["attempts"]
    assert table[2]["attempts"] == 0 and table[2]["area_error"] is None

    # Running it again finds every run finished: nothing is re-run, no cluster is needed.
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")}
    assert len(stamps) == 3
    again = run_sweep(sweep_file, out, client=None, scheduler="tcp://127.0.0.1:1", progress=False)
    assert [r["run"] for r in again] == [r["run"] for r in rows]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert read_table(out / "sweep.csv") == table


def test_sweep_command_reports_a_bad_file_in_one_line_per_problem(tmp_path, capsys):
    f = _write(tmp_path / "s.yaml", "name: s\nscenario: nowhere.yaml\ngrid: {hull.a_exp: [0.05]}\nextra: 1\n")
    assert main(["sweep", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("octocosim: error:") and "extra" in err[0]


def test_example_sweep_files_are_valid(root):
    files = sorted((root / "sweeps").glob("*.yaml"))
    assert files
    for f in files:
        sweep, runs = load_sweep(f)
        assert runs and f.read_text().startswith("#")
        assert len(runs) == len(expand_sweep(sweep, load_scenario(f.parent / sweep.scenario)))
