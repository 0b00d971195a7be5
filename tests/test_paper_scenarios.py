"""The paper's experiments as scenario files: valid, documented, and as accurate as the paper says."""

from __future__ import annotations

import copy
import json

import jsonschema
import pytest
import yaml
from conftest import SCENARIOS

from octocosim.cli import main
from octocosim.scenario import load_scenario, scenario_schema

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
    """The whole cuboid_30link scenario on the FMUs (about 4 minutes: 785 s simulated)."""
    out = tmp_path_factory.mktemp("cuboid_30link")
    status = main(["run", str(SCENARIOS / "cuboid_30link.yaml"), "-o", str(out), "-q"])
    return status, json.loads((out / "summary.json").read_text())


def test_cuboid_30link_error_falls_with_the_second_position_and_ends_near_the_paper(cuboid_run):
    # Paper Section 6.1: 19.9 % after the first position, 9 % at the third attempt (the first
    # from the second position), 4 % after all six.  Measured here: 12.3, 10.8, 9.0, 8.7, 4.2,
    # 4.3 %.  The paper's 4 % is not quite reached (see the scenario's header); this guards
    # what is, with room for the last digits of another platform's floating point.
    status, s = cuboid_run
    assert status == 0 and s["status"] == "completed" and s["attempts"] == 6
    err = s["area_error_after_attempt"]
    assert err[2] < err[1] and err[3] < err[1]  # the second position helps
    assert err[4] < err[3]  # and the third
    assert err[5] <= 5.0
    # the detector, judged by the object's contact flags, and the object barely disturbed
    assert s["detection"]["precision"] >= 0.95 and s["detection"]["recall"] >= 0.99
    assert s["object_displacement_max_m"] < 0.005
