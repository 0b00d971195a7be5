"""Arm definition files: the shipped models load, and every kind of bad field is a clear error."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from octocosim.errors import ModelFileError
from octocosim.files.arm_file import arm_parameter_names, load_arm_spec
from octocosim.physics.arm import load_arm

from reference import PAPER_ARM_LINKS, PAPER_ARM_MASS_KG


def test_paper_arm_file(models_dir):
    arm = load_arm(models_dir / "arm_4link.yaml", base_pose=(0.1, 0.2, 0.3), gravity=(0, -9.81))
    assert arm.n == PAPER_ARM_LINKS
    assert arm.spec.total_mass == pytest.approx(PAPER_ARM_MASS_KG, abs=1e-12)
    names = arm_parameter_names(arm.n)
    assert len(arm.p) == len(names)
    assert arm.p[names.index("base.heading")] == 0.3
    assert arm.p[names.index("gravity.y")] == -9.81
    assert arm.p[names.index("mass[3]")] == pytest.approx(PAPER_ARM_MASS_KG / 4)


def test_compact_thirty_link_file(models_dir):
    spec = load_arm_spec(models_dir / "arm_30link.yaml")
    assert spec.n == 30
    assert np.all(spec.link_array("length") == spec.links[0].length)


def _write(tmp_path, data, name="arm.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture
def good(models_dir):
    data = yaml.safe_load((models_dir / "arm_4link.yaml").read_text())
    data["links"] = [dict(lk) for lk in data["links"]]  # break the YAML aliases
    return data


def _problems(tmp_path, data):
    path = _write(tmp_path, data)
    with pytest.raises(ModelFileError) as info:
        load_arm(path)
    for line in info.value.problems:
        assert line.startswith(str(path) + ": ") and "\n" not in line
    return info.value.problems


def test_missing_field(tmp_path, good):
    del good["links"][1]["mass"]
    (line,) = _problems(tmp_path, good)
    assert "links[1].mass: missing required field" in line


def test_negative_field(tmp_path, good):
    good["links"][2]["length"] = -0.1
    (line,) = _problems(tmp_path, good)
    assert "links[2].length: got -0.1" in line and "must be >= 0.001 and <= 10 m" in line


def test_negative_friction(tmp_path, good):
    good["links"][0]["viscous"] = -1
    (line,) = _problems(tmp_path, good)
    assert "links[0].viscous: got -1" in line and "must be >= 0 and <= 1000 N.m.s/rad" in line


def test_non_numeric_field(tmp_path, good):
    good["links"][0]["inertia"] = "heavy"
    (line,) = _problems(tmp_path, good)
    assert "links[0].inertia: got 'heavy'" in line and "valid number" in line


def test_numeric_string_is_rejected(tmp_path, good):
    good["links"][0]["mass"] = "0.4"
    (line,) = _problems(tmp_path, good)
    assert "links[0].mass: got '0.4'" in line


def test_non_finite_field(tmp_path, good):
    good["links"][3]["torque_limit"] = float("inf")
    (line,) = _problems(tmp_path, good)
    assert "links[3].torque_limit" in line and "finite" in line


def test_unknown_field(tmp_path, good):
    good["links"][0]["colour"] = "red"
    good["base_pose"] = [0, 0, 0]
    lines = _problems(tmp_path, good)
    assert any("links[0].colour: got 'red': unknown field" in ln for ln in lines)
    assert any("base_pose: got [0, 0, 0]: unknown field" in ln for ln in lines)


def test_wrong_list_length(tmp_path, good):
    good["n_links"] = 5
    (line,) = _problems(tmp_path, good)
    assert "'links' has 4 entries but n_links = 5" in line


def test_joint_limits_out_of_order(tmp_path, good):
    good["links"][2]["q_min"] = 1.0
    good["links"][2]["q_max"] = 1.0
    (line,) = _problems(tmp_path, good)
    assert "links[2].q_max: got 1.0: must be greater than q_min = 1.0" in line


def test_compact_form_needs_n_links(tmp_path, good):
    data = {"name": "x", "link": good["links"][0]}
    (line,) = _problems(tmp_path, data)
    assert "needs 'n_links'" in line


def test_both_forms_rejected(tmp_path, good):
    data = copy.deepcopy(good)
    data["link"] = good["links"][0]
    (line,) = _problems(tmp_path, data)
    assert "either 'links'" in line


def test_no_links(tmp_path):
    (line,) = _problems(tmp_path, {"name": "empty"})
    assert "missing 'links'" in line
    (line,) = _problems(tmp_path, {"name": "empty", "links": []})
    assert "'links' is empty" in line


def test_bad_n_links(tmp_path, good):
    data = {"n_links": 2.5, "link": good["links"][0]}
    (line,) = _problems(tmp_path, data)
    assert "n_links: got 2.5" in line


def test_all_problems_reported_at_once(tmp_path, good):
    good["links"][0]["mass"] = -1
    good["links"][3]["radius"] = "wide"
    del good["links"][2]["com"]
    lines = _problems(tmp_path, good)
    assert len(lines) == 3
    assert [f for f in ("links[0].mass", "links[3].radius", "links[2].com") if not any(f in ln for ln in lines)] == []


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ModelFileError, match="file not found"):
        load_arm(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("links: [\n")
    with pytest.raises(ModelFileError, match="not valid YAML"):
        load_arm(bad)
