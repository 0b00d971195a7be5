"""The report pictures: drawn from a results directory's files alone (paper Figures 12-15)."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from octocosim.files.object_file import load_object
from octocosim.grasp.metrics import area_error
from octocosim.results.figures import FIGURES, make_figures
from octocosim.results.reader import load_results, moved_polygon

from reference import MODELS

pytestmark = pytest.mark.xdist_group("tiny_square")  # shares a session fixture: one worker


def _png(path):
    import matplotlib.image

    img = matplotlib.image.imread(path)
    return img


def test_every_figure_is_drawn_from_the_files(tiny_square_results, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(tiny_square_results, d)
    for name in FIGURES:
        (d / name).unlink(missing_ok=True)
    made = make_figures(d)
    assert sorted(p.name for p in made) == sorted(FIGURES)
    for p in made:
        img = _png(p)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
        # not a blank canvas: something was drawn in colour
        assert np.ptp(img[..., :3]) > 0.5


def test_results_read_back_match_the_summary(tiny_square_results):
    r = load_results(tiny_square_results)
    summary = json.loads((tiny_square_results / "summary.json").read_text())
    assert len(r.attempts) == summary["attempts"] == 2
    assert [a["position"] for a in r.attempts] == [1, 2]
    assert r.position_starts() == [2]
    # The stored geometries, measured again by shapely, give the errors the run reported.
    again = [area_error(p, r.truth) for _, p in r.reconstructions]
    assert again == pytest.approx(summary["area_error_after_attempt"], rel=1e-9, abs=1e-9)
    assert len(r.time) > 10 and r.object_xy.shape == (len(r.time), 2)
    # The recorded path ends near where the run says the object stopped.
    assert np.hypot(*(r.object_xy[-1] - summary["object_final_pose"][:2])) < 0.02


def test_figures_of_a_run_stopped_before_any_attempt(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "s", "status": "failed",
                                                       "area_error_after_attempt": []}))
    (tmp_path / "attempts.json").write_text(json.dumps({"base_poses": [], "object_initial_pose": [0, 0, 0],
                                                        "object_final_pose": [0, 0, 0], "attempts": []}))
    assert make_figures(tmp_path) == []


@settings(max_examples=40, deadline=None)
@given(x0=st.floats(-1, 1), y0=st.floats(-1, 1), th0=st.floats(-4, 4),
       x1=st.floats(-1, 1), y1=st.floats(-1, 1), th1=st.floats(-4, 4),
       name=st.sampled_from(["cuboid", "triangle", "l_shape"]))
def test_moved_polygon_is_the_object_at_its_final_pose(x0, y0, th0, x1, y1, th1, name):
    spec = _spec(name)
    moved = moved_polygon(spec.polygon((x0, y0, th0)), (x0, y0, th0), (x1, y1, th1))
    truth = spec.polygon((x1, y1, th1))
    # vertex to vertex, not by overlay: GEOS can fail on copies a few ulps apart (test_evaluate.py)
    assert moved.hausdorff_distance(truth) < 1e-12
    assert math.isclose(moved.area, truth.area, rel_tol=1e-9)


_SPECS: dict = {}


def _spec(name):
    if name not in _SPECS:
        _SPECS[name] = load_object(MODELS / f"{name}.yaml")
    return _SPECS[name]
