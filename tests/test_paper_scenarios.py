"""The paper's experiments as scenario files: valid, documented, and as accurate as the paper says."""

from __future__ import annotations

import copy
import json
import math

import jsonschema
import pytest
import yaml

from octocosim.cli import main
from octocosim.files.scenario import load_scenario, scenario_schema

from reference import SCENARIOS

SCENARIO_FILES = sorted(SCENARIOS.glob("*.yaml"))


def test_the_paper_experiments_and_variants_are_all_there():
    names = {f.stem for f in SCENARIO_FILES}
    assert {"square_4link", "cuboid_30link", "triangle_4link", "pentagon_4link", "circle_4link",
            "l_shape_30link"} <= names


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_scenario_file_validates_against_the_json_schema_and_loads(path):
    data = yaml.safe_load(path.read_text())
    jsonschema.Draft202012Validator(scenario_schema()).validate(data)
    sc = load_scenario(path)
    assert sc.name == path.stem
    # documented: a header comment says what the experiment is and where the numbers come from
    header = [ln for ln in path.read_text().splitlines() if ln.startswith("#")]
    assert path.read_text().startswith("#") and len(header) >= 3


def test_the_schema_rejects_what_load_scenario_rejects(tmp_path):
    data = yaml.safe_load((SCENARIOS / "cuboid_30link.yaml").read_text())
    validator = jsonschema.Draft202012Validator(scenario_schema())
    for change in ({"colour": "red"}, {"sequence": {**data["sequence"], "back_amount": -0.1}},
                   {"simulation": {**data.get("simulation", {}), "mode": "fast"}}, {"object_pose": [0.1, 0.2]}):
        bad = {**copy.deepcopy(data), **change}
        assert not validator.is_valid(bad), change
        f = tmp_path / "bad.yaml"
        f.write_text(yaml.safe_dump({**bad, "arm": str(SCENARIOS / data["arm"]),
                                     "object": str(SCENARIOS / data["object"])}))
        assert main(["run", str(f), "-q"]) == 2


def test_schema_command_writes_the_schema(tmp_path):
    assert main(["schema", "-o", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text()) == json.loads(json.dumps(scenario_schema()))



# ---- accuracy targets (paper Section 6), on shortened runs ----

@pytest.mark.xdist_group("square")
def test_square_4link_second_position_cuts_the_error_by_at_least_30_percent(full_run):
    # Paper Section 6: moving the base to a second position rotated by pi "reduced [the error]
    # significantly ..., dropping by about 30%".  The run is the session's full FMU run.
    _, s, _ = full_run
    assert s["status"] == "completed" and s["attempts"] == 8
    errors = s["area_error_after_attempt"]
    assert errors[7] <= 0.7 * errors[3]
    # the paper's square moved less than 16 mm in four attempts
    assert s["object_displacement_first_position_m"] < 0.016


@pytest.fixture(scope="session")
def cuboid_run(tmp_path_factory):
    """The whole cuboid_30link scenario on the FMUs (1068 s simulated after a 600 s calibration).

    The trajectory is kept every 0.1 s instead of every 10 ms: the run is the same to the last
    digit (recording only observes the loop), and its trajectory.csv 28 MB instead of 281 MB.
    """
    out = tmp_path_factory.mktemp("cuboid_30link")
    status = main(["run", str(SCENARIOS / "cuboid_30link.yaml"), "-o", str(out), "-q",
                   "--set", "simulation.record_every=100"])
    return status, json.loads((out / "summary.json").read_text()), out


@pytest.mark.xdist_group("cuboid")
def test_cuboid_30link_grasp_on_the_reconstruction_holds_half_of_what_the_true_shapes_holds(cuboid_run):
    """Issue 18: plan on the run's final model and on the truth, close both on the FMUs, push.

    The true shape's grasp is pushed until the object slips; the model's only until it has held half
    of that (the goal), which saves a third of the time.  One direction (away from the arm, where
    the base motor limits the hold); the README gives all four.  The default ramp (grasp.ramp_time
    8 s) is quasi-static, as the prediction is: a ramp four times as fast (2 s) slipped at 1.8 N,
    against 6.2 N at 4 s, with either plan.
    """
    from octocosim.results.reader import load_results
    from octocosim.run.grasp_run import grasp

    _, _, out = cuboid_run
    res = load_results(out)
    g = grasp(load_scenario(SCENARIOS / "cuboid_30link.yaml"), res.reconstructions[-1][1], res.object_final_pose,
              directions=[math.pi / 2], stop_model_at=0.5)
    assert g.model.success and g.truth.success
    for m, t in zip(g.model.holds, g.truth.holds):
        # held: the largest force with the object within 5 mm and 0.05 rad of where the push found it
        assert m.reason == "limit" and m.held >= 0.5 * t.held
        assert t.held > 2 * g.table_hold
        assert m.grip_offset < 5e-3 and m.grip_turn < 0.05


@pytest.mark.xdist_group("cuboid")
def test_cuboid_30link_error_falls_with_each_position_and_ends_within_the_paper(cuboid_run):
    # Paper Section 6.1: 19.9 % after the first position, 9 % at the third attempt (the first
    # from the second position), 4 % after all six.  Measured here: 9.9, 8.3, 6.3, 6.4, 1.9,
    # 1.8 %; 4 % is the target, asserted as it stands.
    status, s, _ = cuboid_run
    assert status == 0 and s["status"] == "completed" and s["attempts"] == 6
    assert s["hull_configurations"] == "contacts"
    err = s["area_error_after_attempt"]
    assert err[2] <= 9.0 and err[2] < err[1] and err[3] < err[1]  # the second position helps
    assert err[4] < err[3]  # and the third
    assert err[5] <= 4.0
    # the detector, judged by the object's contact flags, and the object barely disturbed
    assert s["detection"]["precision"] >= 0.95 and s["detection"]["recall"] >= 0.99
    assert s["object_displacement_max_m"] < 0.005


@pytest.mark.xdist_group("cuboid")
def test_cuboid_30link_contact_configurations_touch_the_object_and_sharpen_the_model(cuboid_run):
    """Each attempt keeps the arm as it stood at each of its detected contacts: one per row of
    contacts.csv, and each touching the true object (shapely: some link's surface within 5 mm of
    it at its initial pose, which the run moves by under 2 mm and turns by under 0.04 rad, and
    none inside it by more than that).  The end configurations alone, rebuilt from the files,
    model the object worse."""
    import csv

    import numpy as np
    from shapely.geometry import LineString

    from octocosim.files.object_file import load_object
    from octocosim.grasp.metrics import area_error
    from octocosim.grasp.reconstruction import reconstruct
    from octocosim.physics.arm import arm_parameter, load_arm

    _, s, out = cuboid_run
    sc = load_scenario(SCENARIOS / "cuboid_30link.yaml")
    truth = load_object(sc.resolve("object")).polygon(sc.object_pose)
    radius = arm_parameter(load_arm(sc.resolve("arm")), "radius")
    attempts = json.loads((out / "attempts.json").read_text())["attempts"]
    with open(out / "contacts.csv") as f:
        rows = list(csv.DictReader(f))
    for a in attempts:
        mine = [r for r in rows if (int(r["position"]), int(r["attempt"])) == (a["position"], a["attempt"])]
        assert len(a["contact_points"]) == len(mine) > 0
        for chain in a["contact_points"]:
            p = np.asarray(chain)
            links = [LineString(p[k:k + 2]) for k in range(len(p) - 1)]
            assert min(lk.distance(truth) - r for lk, r in zip(links, radius)) < 0.005
            assert all(lk.buffer(r).intersection(truth).area < 0.005 * lk.length for lk, r in zip(links, radius))
    ends = reconstruct([np.array(a["points"]) for a in attempts], sc.hull.points_per_link, sc.hull.a_exp,
                       radius=radius)
    assert area_error(ends.polygon, truth) > s["area_error"] + 0.5
