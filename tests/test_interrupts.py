"""Every failure and every signal leaves a readable summary.json and what was gathered, and no temporary directory.

SIGINT and SIGTERM are sent to a real ``octocosim run`` in a subprocess with
its own ``TMPDIR``; the rest (an interrupt while the results are written, a
re-run into a used directory, a run that cannot begin, an FMU that fails to
initialise) are made in-process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile

import pytest

from octocosim.cli import main
from octocosim.errors import CompilerError, FMUError, Terminated

from reference import ROOT, SCENARIOS, toy_pendulum_model

SQUARE = str(SCENARIOS / "square_4link.yaml")
ONE_ATTEMPT = ["--set", "sequence.positions=1", "--set", "sequence.attempts_per_position=1"]


def _summary(directory) -> dict:
    return json.loads((directory / "summary.json").read_text())


def _fmu_dirs(directory) -> list[str]:
    return [p.name for p in directory.iterdir() if p.name.startswith("octocosim-fmu-")]



def _as_in_a_terminal():
    """Ctrl-C as a terminal delivers it: a suite started in the background (``cmd &`` in a shell without
    job control) hands its children SIGINT ignored, and octocosim rightly leaves an ignored signal ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("signum, status, words", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "Ctrl-C")],
                         ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_run_leaves_the_summary_and_the_data_and_no_temporary_directory(tmp_path, signum, status,
                                                                                      words):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "octocosim.cli", "run", SQUARE, "-o", str(out), *ONE_ATTEMPT],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)},
                            preexec_fn=_as_in_a_terminal)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "attempt 1/1  joint 2 sweeping" in line:  # mid-run: calibration done, the FMUs extracted and stepping
            proc.send_signal(signum)
            break
    _, rest = proc.communicate(timeout=120)
    assert proc.returncode == status, "".join(seen) + rest
    assert "Traceback" not in rest
    s = _summary(out)
    assert s["status"] == "interrupted" and words in s["stopped"]["reason"]
    assert s["stopped"]["position"] == 1 and s["stopped"]["joint"] >= 2
    assert (out / "trajectory.csv").is_file() and (out / "sweeps.csv").is_file()
    assert _fmu_dirs(tmp) == []


_SWALLOWING_BUILD = """
import signal, sys
from octocosim.cli import main
from octocosim.run import scene

original = scene.Scene.__init__

def building(self, *args, **kwargs):
    try:
        signal.raise_signal(signal.SIGINT)  # Ctrl-C while CasADi builds the models ...
    except KeyboardInterrupt:
        pass                                # ... which swallows the exception, as it does
    original(self, *args, **kwargs)

scene.Scene.__init__ = building
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_swallowed_while_the_models_are_built_still_stops_the_run(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", _SWALLOWING_BUILD, "run", SQUARE, "-o", str(out), "-q",
                           *ONE_ATTEMPT], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, preexec_fn=_as_in_a_terminal)
    assert proc.returncode == 130, proc.stderr
    s = _summary(out)
    assert s["status"] == "interrupted" and s["stopped"]["phase"] == "set-up or calibration"


@pytest.fixture(scope="module")
def short_result():
    """A completed one-attempt run of the square (fixed thresholds: no calibration), as a RunResult."""
    from octocosim.run.scenario_run import simulate

    result = simulate(SQUARE, overrides={"sequence.positions": 1, "sequence.attempts_per_position": 1,
                                         "detection.threshold": 0.001})
    assert result.status == "completed" and result.models
    return result


@pytest.mark.parametrize("interrupt, word", [(KeyboardInterrupt, "interrupted"), (Terminated, "terminated")])
def test_an_interrupt_while_the_results_are_written_leaves_a_summary_saying_so(short_result, tmp_path,
                                                                              monkeypatch, interrupt, word):
    from octocosim.results import writer

    real = writer.write_table_csv_atomic

    def slow_trajectory(path, *args, **kwargs):
        if path.name == "trajectory.csv":
            raise interrupt()
        return real(path, *args, **kwargs)

    monkeypatch.setattr(writer, "write_table_csv_atomic", slow_trajectory)
    with pytest.raises(KeyboardInterrupt):
        writer.write_results(short_result, tmp_path)
    s = _summary(tmp_path)
    assert s["status"] == "interrupted" and s["results_complete"] is False
    assert s["stopped"]["run_status"] == "completed"
    assert s["stopped"]["reason"] == (f"{word} while the results were written: only summary.json, contacts.csv, "
                                      "sweeps.csv, attempts.json written")
    assert s["area_error_after_attempt"] == short_result.area_errors  # what the run found is not lost
    assert {"contacts.csv", "sweeps.csv", "attempts.json"} <= {p.name for p in tmp_path.iterdir()}


def test_a_failing_rerun_into_a_used_directory_leaves_none_of_the_earlier_runs_files(short_result, tmp_path):
    from octocosim.results.writer import write_results

    first = write_results(short_result, tmp_path)
    assert first["results_complete"] and (tmp_path / "reconstruction.wkt").is_file()
    assert (tmp_path / "end_configurations.png").is_file()
    failed = dataclasses.replace(short_result, status="failed", reconstructions=[], attempts=[], trajectory=None,
                                 stopped={"t": 0.5, "phase": "sweep", "reason": "made up"})
    (tmp_path / "notes.txt").write_text("mine")
    second = write_results(failed, tmp_path)
    assert second["status"] == "failed" and second["results_complete"]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["attempts.json", "contacts.csv", "notes.txt", "summary.json", "sweeps.csv"], left


def test_a_run_that_cannot_begin_writes_its_summary_and_says_why(tmp_path, monkeypatch, capsys):
    from octocosim.run import scene

    def no_compiler(self, scenario):
        raise CompilerError("no C compiler found: install gcc or clang")

    (tmp_path / "reconstruction.wkt").write_text("POLYGON EMPTY\n")  # an earlier run's
    monkeypatch.setattr(scene.Scene, "__init__", no_compiler)
    assert main(["run", SQUARE, "-o", str(tmp_path), "-q", *ONE_ATTEMPT]) == 2
    assert capsys.readouterr().err.splitlines() == ["octocosim: error: no C compiler found: install gcc or clang"]
    s = _summary(tmp_path)
    assert s["status"] == "failed" and s["stopped"] == {"t": 0.0, "phase": "set-up",
                                                         "reason": "no C compiler found: install gcc or clang"}
    assert not (tmp_path / "reconstruction.wkt").exists()


def test_an_fmu_that_fails_to_initialise_leaves_no_extracted_directory(tmp_path, monkeypatch):
    from octocosim.fmu.instance import FMUInstance
    from octocosim.fmu.packaging import build_fmu

    fmu = build_fmu(toy_pendulum_model(), 2, "cs")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(FMUError) as e:
        FMUInstance(fmu, "cs", {"g": float("nan")}, ["tau[1]"], ["angle[1]"])
    assert str(e.value).count("the FMU says") <= 1 and "initialisation failed" in str(e.value)
    assert _fmu_dirs(tmp_path) == []
    garbage = tmp_path / "garbage.fmu"
    garbage.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(FMUError, match="is not a readable FMU"):
        FMUInstance(garbage, "cs", {}, [], [])
    assert _fmu_dirs(tmp_path) == []
