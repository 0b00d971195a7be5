"""``octocosim report`` and ``octocosim compare``: results directories looked at without re-running."""

from __future__ import annotations

import json
import shutil

import pytest

from octocosim.cli import main
from octocosim.results.figures import FIGURES
from octocosim.results.summary import compare_rows

pytestmark = pytest.mark.xdist_group("tiny_square")  # shares a session fixture: one worker

DATA_FILES = ("summary.json", "attempts.json", "trajectory.csv", "contacts.csv", "sweeps.csv",
              "reconstruction.wkt", "reconstruction.geojson")


def test_report_rebuilds_the_pictures_and_leaves_the_data_alone(tiny_square_results, tmp_path, capsys):
    d = tmp_path / "r"
    shutil.copytree(tiny_square_results, d)
    for name in FIGURES:
        (d / name).unlink()
    before = {f: (d / f).read_bytes() for f in DATA_FILES}
    assert main(["report", str(d)]) == 0
    out = capsys.readouterr().out
    for name in FIGURES:
        assert (d / name).stat().st_size > 1000
        assert name in out
    assert {f: (d / f).read_bytes() for f in DATA_FILES} == before
    summary = json.loads(before["summary.json"])
    assert f"{summary['area_error_after_attempt'][-1]:.1f}" in out


def test_report_of_a_directory_without_results_is_one_error_line(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "summary.json" in err[0]


def test_compare_shows_per_attempt_errors_detection_and_displacement(tiny_square_results, tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    s = json.loads((tiny_square_results / "summary.json").read_text())
    t = dict(s, area_error_after_attempt=s["area_error_after_attempt"][:1] + [1.0, 0.5],
             object_displacement_max_m=0.0, hull_configurations="contacts")
    (other / "summary.json").write_text(json.dumps(t))
    assert main(["compare", str(tiny_square_results), str(other)]) == 0
    lines = capsys.readouterr().out.splitlines()

    def row(label):
        (line,) = [ln for ln in lines if ln.startswith(label)]
        return line[len(label):].split()

    e = s["area_error_after_attempt"]
    assert row("area error after attempt 1 (%)") == [f"{e[0]:.4g}", f"{e[0]:.4g}", "0"]
    assert row("area error after attempt 3 (%)") == ["-", "0.5"]
    d_mm = 1000 * s["object_displacement_max_m"]
    assert row("object displacement max (mm)") == [f"{d_mm:.4g}", "0", f"{-d_mm:.4g}"]
    assert row("detection precision")[0] == f"{s['detection']['precision']:.4g}"
    assert any(ln.startswith("missed contacts") for ln in lines)
    assert row("model built from") == [s["hull_configurations"], "contacts"] == ["end", "contacts"]


def test_compare_rows_of_identical_runs_have_no_difference(tiny_square_results):
    s = json.loads((tiny_square_results / "summary.json").read_text())
    rows = compare_rows(s, s)
    assert len(rows) > 15
    assert all(a == b for _, a, b in rows)
    labels = [r[0] for r in rows]
    assert labels.count("area error after attempt 1 (%)") == 1 and "detection recall" in labels


def test_compare_needs_two_results_directories(tiny_square_results, tmp_path, capsys):
    assert main(["compare", str(tiny_square_results), str(tmp_path)]) == 2
    assert "summary.json" in capsys.readouterr().err


def test_summary_prints_when_detection_is_undefined(tmp_path, capsys):
    """A run in which every detection was false has no recall and no delay: still one clean summary."""
    from octocosim.results.summary import print_summary

    s = {"scenario": "s", "status": "completed", "stopped": None, "area_error_after_attempt": [50.0],
         "detection": {"precision": 0.0, "recall": None, "max_delay": None},
         "object_displacement_max_m": 0.0, "real_time_factor": None}
    print_summary(s, tmp_path)
    out = capsys.readouterr().out
    assert "precision 0.00, recall n/a, max delay n/a" in out
