"""Section 3.2 studies: in-process CLI runs produce parseable CSV and PNG."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from octocosim.cli import main
from octocosim.studies.hull_studies import aexp_study, discretisation_study, timing_study, write_study
from octocosim.studies.shapes import paper_shapes

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("name, column", [("discretisation", "area_error_pct"), ("aexp", "area_error_pct"),
                                          ("timing", "seconds")])
def test_study_cli_writes_csv_and_png(tmp_path, capsys, name, column):
    assert main(["study", name, "-o", str(tmp_path)]) == 0
    rows = _read(tmp_path / f"{name}.csv")
    assert {r["shape"] for r in rows} == {"triangle", "square", "pentagon"}
    assert all(np.isfinite(float(r[column])) and float(r[column]) >= 0 for r in rows)
    assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    out = capsys.readouterr().out
    assert str(tmp_path / f"{name}.csv") in out
    assert not list(tmp_path.glob(".*.tmp"))


def test_study_cli_wkt_shapes(tmp_path):
    wkt = ["POLYGON ((0 0, 2 0, 2 1, 0 1, 0 0))", "POLYGON ((0 0, 3 0, 0 3, 0 0))"]
    assert main(["study", "aexp", "-o", str(tmp_path), "--shape", wkt[0], "--shape", wkt[1]]) == 0
    rows = _read(tmp_path / "aexp.csv")
    assert {r["shape"] for r in rows} == {"shape1", "shape2"}


def test_study_cli_bad_wkt(tmp_path, capsys):
    assert main(["study", "aexp", "-o", str(tmp_path), "--shape", "POLYGON ((0 0, 1 1, 0 1, 1 0, 0 0))"]) == 2
    assert "invalid" in capsys.readouterr().err
    assert not (tmp_path / "aexp.csv").exists()


def test_discretisation_study_matches_paper_claims():
    rows = discretisation_study(paper_shapes(), [100, 300, 1000])
    assert all(r["area_error_pct"] < 2 for r in rows)
    # with perfect information the whole error is corner rounding
    assert all(r["corner_share"] > 0.99 for r in rows)


def test_aexp_study_error_rises():
    rows = aexp_study(paper_shapes(), [0.05, 0.5, 1.0])
    for shape in ("triangle", "square", "pentagon"):
        e = [r["area_error_pct"] for r in rows if r["shape"] == shape]
        assert e[0] < e[1] < e[2]


def test_timing_study_counts_points(tmp_path):
    rows = timing_study({"square": paper_shapes()["square"]}, [10, 50], repeats=1)
    assert [r["points"] for r in rows] == [40, 200]
    csv_path, png_path = write_study("timing", rows, tmp_path)
    assert len(_read(csv_path)) == 2 and png_path.stat().st_size > 0
