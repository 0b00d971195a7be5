"""End to end: the paper's experiment (square_4link) co-simulated on the FMUs, and the coupling modes.

The whole scenario runs once per session (about a minute); the mode comparisons use one attempt.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from shapely import wkt

from octocosim import load_object
from octocosim.results.directory import run_scenario

pytestmark = pytest.mark.xdist_group("square")  # shares a session fixture: one worker

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "square_4link.yaml"


def test_full_run_completes_and_writes_every_result(full_run):
    status, s, out = full_run
    assert status == 0 and s["status"] == "completed"
    for name in ("summary.json", "contacts.csv", "sweeps.csv", "attempts.json", "trajectory.csv",
                 "reconstruction.wkt", "reconstruction.geojson", "end_configurations.png"):
        assert (out / name).stat().st_size > 0, name
    attempts = json.loads((out / "attempts.json").read_text())["attempts"]
    assert [(a["position"], a["attempt"]) for a in attempts] == [(p, k) for p in (1, 2) for k in (1, 2, 3, 4)]
    assert all(np.array(a["points"]).shape == (5, 2) for a in attempts)
    traj = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert traj["t"][-1] == pytest.approx(s["simulated_time_s"], abs=0.05)
    with open(out / "contacts.csv") as f:
        assert len(list(csv.DictReader(f))) == sum(1 for _ in csv.DictReader(open(out / "sweeps.csv"))
                                                   if _["ended_by"] == "contact")


def test_area_error_is_equation_6_checked_with_shapely(full_run):
    """Recompute the final error by another route: the symmetric difference's area over the true area."""
    _, s, out = full_run
    poly = wkt.loads((out / "reconstruction.wkt").read_text())
    spec = load_object(ROOT / "models" / "square_200g.yaml")
    true = spec.polygon(json.loads((out / "attempts.json").read_text())["object_initial_pose"])
    assert s["area_error"] == pytest.approx(100 * poly.symmetric_difference(true).area / true.area, rel=1e-9)


def test_area_error_falls_with_attempts_and_with_the_second_position(full_run):
    _, s, _ = full_run
    err = s["area_error_after_attempt"]
    assert len(err) == 8
    assert err[3] < err[0]  # more orientations from the first position help
    # The paper: the error drops by about 30 % when the base moves to the second position.
    assert err[7] <= 0.7 * err[3], err


def test_contact_detection_matches_the_ground_truth(full_run):
    """Detection sees only joint angles; the object's contact flags (never used by the sequence) judge it.

    The delay asserted runs from the moment the contact pushed back on the moving joint as hard
    as the joint's impedance does at the threshold (``max_loaded_delay``); the delay from first
    touch, which includes contacts that graze a link without resisting it, is reported beside it.
    """
    _, s, _ = full_run
    d = s["detection"]
    assert d["true_positives"] >= 20
    assert d["precision"] >= 0.95 and d["recall"] >= 0.95, d
    assert d["max_loaded_delay"] <= 0.020, d
    assert d["mean_delay"] <= 0.020, d


def test_object_displacement_over_the_first_four_attempts(full_run):
    """The paper's Figure 14: under 16 mm after four attempts from the first position."""
    _, s, _ = full_run
    assert 0.0 < s["object_displacement_first_position_m"] < 0.016


# -- coupling modes and FMI versions on one attempt ---------------------------------------------

ONE_ATTEMPT = {"sequence.positions": 1, "sequence.attempts_per_position": 1}


@pytest.fixture(scope="session")
def one_attempt(tmp_path_factory):
    runs = {}

    def get(label, **changes):
        if label not in runs:
            out = tmp_path_factory.mktemp(label)
            summary = run_scenario(SCENARIO, out_dir=out, progress=False, overrides={**ONE_ATTEMPT, **changes})
            assert summary["status"] == "completed", summary["stopped"]
            runs[label] = (summary, json.loads((out / "attempts.json").read_text())["attempts"][0])
        return runs[label]
    return get


# Documented tolerance on the end configuration (chain points) against Gauss-Seidel FMI 2.0: a
# coupling that differs by one communication step (1 ms) can shift when a contact is detected by a
# step, and the joint then stops up to joint_speed * 1 ms = 0.3 mrad later, i.e. 0.3 mm at the tip.
MODES = [("jacobi", {"simulation.mode": "jacobi"}, 2e-3),
         ("object_first", {"simulation.order": ["object", "arm"]}, 2e-3),
         ("fmi3", {"simulation.fmi_version": 3}, 1e-6),
         ("model_exchange", {"simulation.mode": "model-exchange"}, 3e-3),
         ("direct", {"simulation.mode": "direct"}, 3e-3)]


@pytest.mark.parametrize("label, changes, tol", MODES, ids=[m[0] for m in MODES])
def test_modes_and_fmi_versions_agree_on_the_end_configuration(one_attempt, label, changes, tol):
    base, base_att = one_attempt("gauss_seidel")
    other, att = one_attempt(label, **changes)
    gap = np.max(np.hypot(*(np.array(att["points"]) - np.array(base_att["points"])).T))
    assert gap <= tol, (label, gap)
    assert [d > 0 for d in [other["detection"]["true_positives"]]] == [True]
