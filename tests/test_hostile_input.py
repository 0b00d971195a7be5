"""Hostile but fair input: every case ends in one-line errors and a non-zero exit, or in a sane run.

A corpus of hostile files (encodings, alias bombs, deep nesting, sizes),
non-finite, boolean and extreme numbers in the scenario and in the arm and
object files, bad ``--set`` values and bad paths goes through the command
line in-process (``octocosim.cli.main`` returns the exit status); hypothesis
then draws scenario overrides, ``--set`` arguments, YAML text and model
files from the schemas.  A few cases run in a subprocess under a memory
limit, and a few valid but extreme scenarios run (shortened) to the end.

No traceback, no "internal error" (the command line's last resort for a
bug), no line over 400 characters, at most 31 lines.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from octocosim.cli import main
from octocosim.errors import ModelFileError, ScenarioError
from octocosim.files.scenario import Scenario, load_scenario, scenario_schema

from reference import MODELS, ROOT, SCENARIOS

SQUARE = SCENARIOS / "square_4link.yaml"
#: Shortens a run that passes validation to a few seconds.
SHORT = ["-q", "--set", "sequence.positions=1", "--set", "sequence.attempts_per_position=1",
         "--set", "simulation.max_time=5"]
FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def _errors_only(status: int, err: str, code: int = 2) -> list[str]:
    """Check a refused input: exit `code`, every stderr line an ``octocosim: error:`` line; returns them."""
    lines = err.strip().splitlines()
    assert status == code, (status, lines)
    assert lines and len(lines) <= 31, lines
    for line in lines:
        assert line.startswith("octocosim: error: ") and len(line) < 400, line
        assert "Traceback" not in line and "internal error" not in line, line
    return lines


def _refused(capsys, *argv, code: int = 2) -> list[str]:
    capsys.readouterr()
    return _errors_only(main([str(a) for a in argv]), capsys.readouterr().err, code)


# ---- the corpus: hostile files ---------------------------------------------------------------------

def _alias_bomb(levels: int = 9) -> str:
    """The classic "billion laughs": 10**levels values in about 600 bytes."""
    text = 'description: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for k in range(1, levels):
        a, b = chr(97 + k - 1), chr(97 + k)
        text += f"{b}: &{b} [" + ",".join([f"*{a}"] * 10) + "]\n"
    return text


BASE = {"name": "hostile", "arm": "arm.yaml", "object": "object.yaml", "object_pose": [0.1323, 0.1333, 0.35]}

HOSTILE_FILES = {
    "latin-1": lambda base: (base + "description: caf\xe9\n").encode("latin-1"),
    "utf-16": lambda base: base.encode("utf-16"),
    "utf-32": lambda base: base.encode("utf-32"),
    "binary": lambda base: b"\x7fELF\x02\x01\x01\x00" + bytes(range(256)) * 4,
    "alias bomb": lambda base: (base + _alias_bomb()).encode(),
    "recursive alias": lambda base: (base + "description: &r [*r]\n").encode(),
    "deep list": lambda base: (base + "description: " + "[" * 3000 + "]" * 3000 + "\n").encode(),
    "deep mapping": lambda base: (base + "description: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n").encode(),
    "deep block": lambda base: (base + "".join("  " * k + "a:\n" for k in range(200)) + "  " * 200 + "1\n").encode(),
    "too large": lambda base: (base + "# padding\n" * 40000).encode(),
    "many aliases": lambda base: (base + "x: &x 1\ny: [" + ",".join(["*x"] * 3000) + "]\n").encode(),
    "not a mapping": lambda base: b"- a\n- b\n",
    "invalid yaml": lambda base: (base + "description: [unclosed\n").encode(),
    "control character": lambda base: (base + "description: bell\x07\n").encode(),
    "python tag": lambda base: (base + "description: !!python/object/apply:os.system [ls]\n").encode(),
    "two documents": lambda base: (base + "---\nname: again\n").encode(),
    "empty": lambda base: b"",
}


def _scenario_dir(tmp_path, scenario: bytes | None = None, arm: bytes | None = None, obj: bytes | None = None):
    """A scenario with its own arm and object files, any of them replaced by hostile bytes."""
    d = tmp_path / "in"
    d.mkdir(exist_ok=True)
    (d / "arm.yaml").write_bytes(arm if arm is not None else (MODELS / "arm_4link.yaml").read_bytes())
    (d / "object.yaml").write_bytes(obj if obj is not None else (MODELS / "square_200g.yaml").read_bytes())
    (d / "scenario.yaml").write_bytes(scenario if scenario is not None else yaml.safe_dump(BASE).encode())
    return d / "scenario.yaml"


@pytest.mark.parametrize("which", ["scenario", "arm", "object"])
@pytest.mark.parametrize("kind", sorted(HOSTILE_FILES))
def test_a_hostile_file_is_one_line_of_error_before_anything_runs(tmp_path, capsys, kind, which):
    base = {"scenario": yaml.safe_dump(BASE), "arm": (MODELS / "arm_4link.yaml").read_text(),
            "object": (MODELS / "square_200g.yaml").read_text()}[which]
    content = HOSTILE_FILES[kind](base)
    path = _scenario_dir(tmp_path, **{"scenario" if which == "scenario" else ("arm" if which == "arm" else "obj"):
                                      content})
    out = tmp_path / "out"
    lines = _refused(capsys, "run", path, "-o", out, *SHORT)
    named = path.parent / {"scenario": "scenario.yaml", "arm": "arm.yaml", "object": "object.yaml"}[which]
    assert any(str(named) in line for line in lines), lines
    assert not out.exists()  # refused before the results directory is made


@pytest.mark.parametrize("kind", ["latin-1", "alias bomb", "deep list", "binary", "utf-16"])
def test_export_refuses_a_hostile_model_file_in_one_line(tmp_path, capsys, kind):
    model = tmp_path / "arm.yaml"
    model.write_bytes(HOSTILE_FILES[kind]((MODELS / "arm_4link.yaml").read_text()))
    _refused(capsys, "export", model, "-o", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_errors_name_the_problem(tmp_path, capsys):
    cases = {"latin-1": "not UTF-8 text: byte 0xe9", "utf-16": "UTF-16 text", "binary": "binary file",
             "alias bomb": "once its aliases are expanded", "deep list": "levels deep",
             "too large": "larger than 256 KiB", "recursive alias": "recursive alias",
             "many aliases": "more than 1000 aliases", "python tag": "could not determine a constructor"}
    for kind, words in cases.items():
        path = _scenario_dir(tmp_path, scenario=HOSTILE_FILES[kind](yaml.safe_dump(BASE)))
        (line,) = _refused(capsys, "run", path, *SHORT)
        assert words in line, (kind, line)


# ---- the corpus: numbers -------------------------------------------------------------------------------

BAD_SETTINGS = [
    "controller.tip_stiffness=.inf", "controller.torque_kp=.nan", "controller.torque_ki=-.inf",
    "controller.damping_ratio=1e300", "detection.threshold=.inf", "detection.margin=.nan", "detection.floor=.inf",
    "detection.observer_gain=.inf", "detection.calibration_time=.nan", "sequence.position_angle=.nan",
    "sequence.position_angle=1.0e300", "sequence.back_amount=.inf", "sequence.settle_time=.nan",
    "sequence.ramp_time=.inf", "sequence.joint_speed=.nan", "sequence.tip_speed=.inf", "sequence.sweep_limit=.nan",
    "sequence.base_clearance=1.0e300", "sequence.base_position_error=[.inf, 0, 0]",
    "sequence.base_position_error=[0, 0, .nan]", "simulation.max_time=.inf", "simulation.step=1e-9",
    "simulation.step=0", "simulation.step=.nan", "simulation.me_rtol=1.0e-300",
    "simulation.integrators.arm.rtol=1.0e-300", "hull.a_exp=.inf", "hull.a_exp=1.0e300",
    "object_pose=[1.0e300, 0, 0]", "base_pose=[0, .nan, 0]", "sequence.positions=true",
    "sequence.attempts_per_position=false", "simulation.record_every=true", "base_pose=[true, 0, 0]",
    "sequence.seed=-1", "sequence.seed=99999999999999999999999", "name=..", "name=" + "x" * 300,
    "sequence.positions=1.5", "simulation.fmi_version=true",
]


@pytest.mark.parametrize("setting", BAD_SETTINGS, ids=lambda s: s[:50])
def test_non_finite_boolean_and_extreme_settings_are_refused(capsys, setting, tmp_path):
    field = setting.split("=")[0]
    (line,) = _refused(capsys, "run", SQUARE, "-o", tmp_path / "out", *SHORT, "--set", setting)
    assert f"{SQUARE}: {field}" in line
    assert not (tmp_path / "out").exists()


ARM_FAULTS = [("radius", 1e-200), ("length", 1e300), ("mass", float("nan")), ("q_min", -float("inf")),
              ("inertia", True), ("torque_limit", -1.0), ("motor_time_constant", 0.0), ("com", "0.04")]
OBJECT_FAULTS = [({"shape": {"kind": "circle", "radius": 1e-200}}, "shape.circle.radius"),
                 ({"shape": {"kind": "square", "side": 1e300}}, "shape.square.side"),
                 ({"shape": {"kind": "polygon", "vertices": [[1e300, 0], [0, 1e300], [-1e300, 0]]}},
                  "shape.polygon.vertices"),
                 ({"shape": {"kind": "polygon", "vertices": [[0, 0], [1e-4, 0], [0, 1e-4]]}}, "shape.polygon.vertices"),
                 ({"mass": float("inf")}, "mass"), ({"rounding_radius": float("nan")}, "rounding_radius"),
                 ({"contact": {"stiffness": 1e300}}, "contact.stiffness"), ({"table": {"mu": True}}, "table.mu")]


@pytest.mark.parametrize("field, value", ARM_FAULTS, ids=[f for f, _ in ARM_FAULTS])
def test_hostile_arm_numbers_are_refused_naming_the_range(tmp_path, capsys, field, value):
    arm = yaml.safe_load((MODELS / "arm_4link.yaml").read_text())
    arm["links"] = [dict(link) for link in arm["links"]]  # the file reuses one block by an anchor
    arm["links"][1][field] = value
    path = _scenario_dir(tmp_path, arm=yaml.safe_dump(arm).encode())
    (line,) = _refused(capsys, "run", path, "-o", tmp_path / "out", *SHORT)
    assert f"arm.yaml: links[1].{field}: got" in line


@pytest.mark.parametrize("change, field", OBJECT_FAULTS, ids=[f for _, f in OBJECT_FAULTS])
def test_hostile_object_numbers_are_refused_naming_the_range(tmp_path, capsys, change, field):
    obj = {**yaml.safe_load((MODELS / "square_200g.yaml").read_text()), **change}
    path = _scenario_dir(tmp_path, obj=yaml.safe_dump(obj).encode())
    lines = _refused(capsys, "run", path, "-o", tmp_path / "out", *SHORT)
    assert any(f"object.yaml: {field}" in line for line in lines), lines


# ---- the corpus: --set and paths ----------------------------------------------------------------------

BAD_SET = ["sequence.positions=[1,", "sequence", "=3", "a..b=1", "sequence.positions=*x", "x=&a [*a]",
           "sequence.positions=" + "[" * 100, "description=" + _alias_bomb(6).split(": ", 1)[1].replace("\n", " "),
           "colour=red", "sequence.positions.x=1", "simulation=5", "sequence.positions=!!python/name:os.system",
           "sequence.positions=\x00"]


@pytest.mark.parametrize("setting", BAD_SET, ids=lambda s: repr(s[:30]))
def test_a_bad_set_is_one_line_of_error(capsys, setting, tmp_path):
    _refused(capsys, "run", SQUARE, "-o", tmp_path / "out", *SHORT, "--set", setting)
    assert not (tmp_path / "out").exists()


def _bad_outputs(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    read_only = tmp_path / "read_only"
    read_only.mkdir()
    read_only.chmod(0o555)
    if os.geteuid() == 0:  # root writes anywhere a mode forbids: a kernel directory refuses even root
        read_only = "/sys/kernel"
    return {"an existing file": a_file, "below a file": a_file / "out", "read-only": read_only,
            "too long a name": tmp_path / ("x" * 300), "too long a path": tmp_path.joinpath(*["y" * 200] * 25),
            "empty": ""}


@pytest.mark.parametrize("kind", ["an existing file", "below a file", "read-only", "too long a name",
                                  "too long a path", "empty"])
def test_a_bad_output_directory_is_refused_before_anything_is_simulated(tmp_path, capsys, monkeypatch, kind):
    from octocosim.run import scenario_run

    def never(*args, **kwargs):
        raise AssertionError("simulated although the results could not be written")

    monkeypatch.setattr(scenario_run, "simulate", never)
    (line,) = _refused(capsys, "run", SQUARE, "-o", _bad_outputs(tmp_path)[kind], *SHORT)
    assert "results directory" in line


@pytest.mark.parametrize("argv", [["run", "{tmp}"], ["run", "{tmp}/missing.yaml"], ["run", "/dev/null"],
                                  ["run", "bad\x00path.yaml"], ["report", "{tmp}/missing"],
                                  ["compare", "{tmp}", "{tmp}"], ["sweep", "{tmp}/missing.yaml"],
                                  ["export", "{tmp}"], ["check", "torque", "{tmp}/missing.yaml"],
                                  ["schema", "-o", "{tmp}/a_file/schema.json"], ["run"], ["frobnicate"],
                                  ["run", str(SQUARE), "--profile=yes"]],
                         ids=lambda a: " ".join(a)[:40])
def test_bad_paths_and_usage_are_one_line_of_error(tmp_path, capsys, argv):
    (tmp_path / "a_file").write_text("")
    _refused(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])


# ---- hypothesis over the schemas -------------------------------------------------------------------------

def _leaf_fields(model: type, prefix: str = "") -> list[str]:
    out = []
    for name, info in model.model_fields.items():
        sub = info.annotation
        if isinstance(sub, type) and hasattr(sub, "model_fields"):
            out += _leaf_fields(sub, f"{prefix}{name}.")
        else:
            out.append(prefix + name)
    return out


FIELDS = _leaf_fields(Scenario)
NUMBERS = st.one_of(st.floats(), st.integers(min_value=-2**70, max_value=2**70),
                    st.sampled_from([0, -0.0, 5e-324, 1e-300, 1e-9, 1e300, 2**63, -1, 0.5, 3.0]))
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=20),
                    st.sampled_from(["auto", ".inf", "nan", "1e-3", "1.0e-3", "gauss-seidel", "arm", "reverse", ""]))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.sampled_from(["x", "arm", "method", "rtol", "0"]), inner, max_size=3), max_leaves=8)
#: Values many fields accept, so that some drawn scenarios are valid and their bounds are checked.
PLAUSIBLE = st.one_of(st.floats(min_value=0.0, max_value=2.0), st.integers(1, 4),
                      st.sampled_from(["auto", "reverse", "contacts", "direct", "momentum_observer", "rosenbrock",
                                       [0.1, 0.1, 0.0], ["object", "arm"], 1e-4, 0.01]))


def _floats(data):
    if isinstance(data, float):
        yield data
    elif isinstance(data, dict):
        for v in data.values():
            yield from _floats(v)
    elif isinstance(data, (list, tuple)):
        for v in data:
            yield from _floats(v)


def _check_problems(problems: list[str], source) -> None:
    assert problems and len(problems) <= 31
    for line in problems:
        assert line.startswith(str(source)) and len(line) < 400 and "\n" not in line, line


@FUZZ
@given(overrides=st.dictionaries(st.sampled_from(FIELDS), st.one_of(PLAUSIBLE, VALUES), min_size=1, max_size=4))
def test_any_scenario_overrides_give_a_valid_scenario_or_one_line_problems(overrides):
    jsonschema = pytest.importorskip("jsonschema")
    try:
        sc = load_scenario(SQUARE, overrides=overrides)
    except ScenarioError as e:
        _check_problems(e.problems, SQUARE)
        return
    data = sc.model_dump(mode="json")
    assert all(math.isfinite(v) for v in _floats(data))
    jsonschema.validate(data, scenario_schema())  # within every bound the schema states, no bool for a number


@FUZZ
@given(text=st.text(max_size=60))
def test_any_set_argument_is_refused_in_one_line_or_validated(capsys, text):
    capsys.readouterr()
    # The last --set makes every scenario invalid, so nothing runs however good the first one is.
    status = main(["run", str(SQUARE), "-q", "--set", text, "--set", "simulation.max_time=-1"])
    _errors_only(status, capsys.readouterr().err)


YAMLISH = st.text(alphabet=list("[]{}:,&*!|>-?'\"#%@`\n\t ab01.e\\\x85\u2028\ufeff\x00"), max_size=80)


@FUZZ
@given(text=st.one_of(YAMLISH, st.binary(max_size=80).map(lambda b: b.decode("latin-1"))))
def test_any_yaml_text_is_a_scenario_or_one_line_problems(tmp_path, text):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(("name: fuzz\narm: ../in/arm.yaml\n" + text).encode("utf-8", "surrogatepass"))
    try:
        load_scenario(path)
    except ScenarioError as e:
        _check_problems(e.problems, path)


LENGTHS = st.one_of(NUMBERS, st.booleans())
SHAPES = st.one_of(
    st.fixed_dictionaries({"kind": st.just("square"), "side": LENGTHS}),
    st.fixed_dictionaries({"kind": st.just("rectangle"), "width": LENGTHS, "depth": LENGTHS}),
    st.fixed_dictionaries({"kind": st.sampled_from(["triangle", "pentagon"]), "side": LENGTHS}),
    st.fixed_dictionaries({"kind": st.just("regular_polygon"), "sides": st.integers(-2, 100), "side": LENGTHS}),
    st.fixed_dictionaries({"kind": st.just("circle"), "radius": LENGTHS}),
    st.fixed_dictionaries({"kind": st.just("polygon"), "allow_concave": st.booleans(),
                           "vertices": st.lists(st.tuples(NUMBERS, NUMBERS), min_size=0, max_size=7)}))


@FUZZ
@given(shape=SHAPES, mass=LENGTHS, rounding=st.one_of(st.just(0.0), NUMBERS))
def test_any_object_is_refused_in_one_line_or_has_finite_mass_properties(shape, mass, rounding):
    from octocosim.files.object_file import ObjectSpec

    try:
        spec = ObjectSpec.from_dict({"name": "fuzz", "mass": mass, "shape": shape, "rounding_radius": rounding})
    except ModelFileError as e:
        _check_problems(e.problems, "<dict>")
        return
    assert spec.area > 0 and spec.inertia > 0 and spec.friction_radius > 0
    values = spec.parameter_vector(4, link_radius=0.025)
    assert all(math.isfinite(v) for v in values)


LINK = {"length": 0.1, "mass": 0.418, "com": 0.04, "inertia": 4e-4, "viscous": 0.02, "coulomb": 0.02,
        "motor_time_constant": 0.02, "torque_limit": 1.5, "q_min": -2.6, "q_max": 2.6, "radius": 0.025}


@FUZZ
@given(changes=st.dictionaries(st.sampled_from(sorted(LINK) + ["armature"]), LENGTHS, min_size=1, max_size=4),
       n=st.one_of(st.integers(-3, 300), st.booleans()))
def test_any_arm_is_refused_in_one_line_or_has_finite_parameters(tmp_path, changes, n):
    from octocosim.files.arm_file import load_arm_spec

    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump({"n_links": n, "link": {**LINK, **changes}}))
    try:
        spec = load_arm_spec(path)
    except ModelFileError as e:
        _check_problems(e.problems, path)
        return
    assert 1 <= spec.n <= 200 and all(math.isfinite(v) for v in spec.parameter_vector())


# ---- in a subprocess, under a memory limit ---------------------------------------------------------------

_PEAK = ("import resource, sys\nfrom octocosim.cli import main\nstatus = main(sys.argv[1:])\n"
         "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)\nsys.exit(status)\n")


def _limited(*argv, memory_mb: int = 3072, timeout: float = 60):
    """Run the command line in a subprocess with at most `memory_mb` of address space: (status, stderr, peak MB)."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory_mb << 20, memory_mb << 20))

    proc = subprocess.run([sys.executable, "-c", _PEAK, *[str(a) for a in argv]], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return proc.returncode, proc.stderr, int(proc.stdout.split()[-1]) if proc.stdout.split() else None


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_AS and ru_maxrss in kB are Linux's")
@pytest.mark.parametrize("kind, which", [("alias bomb", "scenario"), ("alias bomb", "arm"),
                                         ("alias bomb", "object"), ("deep list", "arm"), ("too large", "object")])
def test_hostile_files_stay_within_memory_and_time(tmp_path, kind, which):
    base = {"scenario": yaml.safe_dump(BASE), "arm": (MODELS / "arm_4link.yaml").read_text(),
            "object": (MODELS / "square_200g.yaml").read_text()}[which]
    key = {"scenario": "scenario", "arm": "arm", "object": "obj"}[which]
    path = _scenario_dir(tmp_path, **{key: HOSTILE_FILES[kind](base)})
    status, err, peak = _limited("run", path, *SHORT)
    _errors_only(status, err)
    assert peak is not None and peak < 400, f"peak memory {peak} MB"


# ---- valid but extreme: shortened runs end sanely --------------------------------------------------------

SANE = {
    "the largest seed": ["--set", "sequence.seed=9223372036854775807"],
    "the smallest step": ["--set", "simulation.step=1.0e-4", "--set", "simulation.max_time=0.3"],
    "the stiffest arm": ["--set", "controller.tip_stiffness=1.0e5", "--set", "simulation.max_time=1"],
    "the object out of reach": ["--set", "object_pose=[50, 50, 0]", "--set", "detection.threshold=0.001"],
    "a 1-link arm, no settling": ["--set", f"arm={MODELS / 'arm_1link.yaml'}", "--set", "sequence.settle_time=0",
                                  "--set", "simulation.max_time=30", "--set", "detection.threshold=0.001"],
}
_STATUS = {0: "completed", 1: "no_reconstruction", 2: "failed"}


@pytest.mark.parametrize("case", sorted(SANE))
def test_valid_but_extreme_scenarios_end_sanely(tmp_path, capsys, monkeypatch, case):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    out = tmp_path / "out"
    capsys.readouterr()
    status = main(["run", str(SQUARE), "-o", str(out), *SHORT, *SANE[case]])
    err = capsys.readouterr().err.strip().splitlines()
    assert status in _STATUS, (status, err)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == _STATUS[status] and summary["results_complete"]
    if status:
        assert len(err) == 1 and err[0].startswith("octocosim: error: ") and "internal error" not in err[0], err
        assert summary["stopped"]["reason"] in err[0]
    else:
        assert err == [] and summary["area_error"] is not None
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("octocosim-fmu-")]


def test_a_run_that_gives_no_model_says_so_and_exits_1(tmp_path, capsys):
    status = main(["run", str(SQUARE), "-o", str(tmp_path), *SHORT, *SANE["a 1-link arm, no settling"]])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and line.startswith("octocosim: error: no reconstruction: ")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "no_reconstruction" and summary["area_error"] is None
    assert "no attempt gave a model of the object" in summary["stopped"]["reason"]
