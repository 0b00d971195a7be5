"""Scenario files: every scenario in scenarios/ loads; each kind of fault gives its one-line error."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from octocosim.cli import main
from octocosim.errors import ScenarioError
from octocosim.files.scenario import load_scenario, scenario_schema

ROOT = Path(__file__).resolve().parent.parent


def _write(tmp_path: Path, **changes) -> Path:
    """A copy of square_4link.yaml in tmp_path with top-level or dotted changes (None deletes)."""
    data = yaml.safe_load((ROOT / "scenarios" / "square_4link.yaml").read_text())
    data["arm"] = str(ROOT / "models" / "arm_4link.yaml")
    data["object"] = str(ROOT / "models" / "square_200g.yaml")
    for key, value in changes.items():
        node = data
        parts = key.split("__")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        if value is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = value
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    sc = load_scenario(path)
    assert sc.resolve("arm").is_file() and sc.resolve("object").is_file()


# Each fault: the change, then words the one-line error must contain (field, value, what is allowed).
FAULTS = [
    ({"sequence__back_amount": -0.1}, ["sequence.back_amount", "-0.1", "greater than or equal to 0"]),
    ({"sequence__attempts_per_position": 0}, ["sequence.attempts_per_position", "0", "greater than 0"]),
    ({"sequence__attempts_per_position": "four"}, ["sequence.attempts_per_position", "'four'", "integer"]),
    ({"simulation__mode": "euler"}, ["simulation.mode", "'euler'", "gauss-seidel"]),
    ({"simulation__step": 0.5}, ["simulation.step", "0.5", "less than or equal to 0.01"]),
    ({"simulation__order": ["arm", "arm"]}, ["simulation", "order must name arm and object once each"]),
    ({"object_pose": None}, ["object_pose", "missing required field"]),
    ({"object_pose": [0.1, 0.2]}, ["object_pose"]),
    ({"colour": "red"}, ["colour", "'red'", "unknown field"]),
    ({"controller__gain": 3}, ["controller.gain", "unknown field"]),
    ({"arm": "no_such_arm.yaml"}, ["arm file", "no_such_arm.yaml", "not found"]),
    ({"hull__a_exp": 0}, ["hull.a_exp"]),
    ({"detection__margin": 0.5}, ["detection.margin", "0.5", "greater than or equal to 1"]),
    ({"detection__method": "vision"}, ["detection.method", "'vision'", "momentum_observer"]),
    ({"sequence__unwind": "spiral"}, ["sequence.unwind", "'spiral'", "reverse"]),
    ({"sequence__tip_speed": -0.1}, ["sequence.tip_speed", "-0.1", "greater than 0"]),
]


@pytest.mark.parametrize("changes, words", FAULTS, ids=[next(iter(c)) for c, _ in FAULTS])
def test_each_fault_gives_its_clear_error(tmp_path, changes, words):
    path = _write(tmp_path, **changes)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    lines = exc.value.problems
    assert len(lines) == 1, lines
    assert lines[0].startswith(str(path))
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_all_problems_are_reported_at_once(tmp_path):
    path = _write(tmp_path, sequence__back_amount=-1, colour="red", simulation__mode="x")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert len(exc.value.problems) == 3


def test_cli_reports_bad_scenario_in_one_line_without_traceback(tmp_path, capsys):
    path = _write(tmp_path, sequence__back_amount=-1)
    status = main(["run", str(path), "-o", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert status == 2
    assert "Traceback" not in err
    assert err.strip().splitlines() == [f"octocosim: error: {path}: sequence.back_amount: got -1: "
                                        "Input should be greater than or equal to 0"]


def test_not_yaml_and_not_a_mapping(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)
    bad.write_text("- a\n- b\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(bad)


def test_overrides_are_validated_like_the_file(tmp_path):
    path = _write(tmp_path)
    sc = load_scenario(path, overrides={"sequence.positions": 1, "hull.a_exp": 0.1})
    assert sc.sequence.positions == 1 and sc.hull.a_exp == 0.1
    assert sc.sequence.back_amount == 0.1  # untouched fields stay
    with pytest.raises(ScenarioError, match="sequence.positions"):
        load_scenario(path, overrides={"sequence.positions": -3})


def test_schema_is_valid_json_schema_and_matches_the_files():
    jsonschema = pytest.importorskip("jsonschema")
    schema = scenario_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    good = yaml.safe_load((ROOT / "scenarios" / "square_4link.yaml").read_text())
    jsonschema.validate(good, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**good, "colour": "red"}, schema)


def test_schema_command_writes_the_schema(tmp_path, capsys):
    out = tmp_path / "schema.json"
    assert main(["schema", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["title"] == "octocosim scenario"
