"""The package's shape: a curated public API, fast imports, modules and classes a newcomer can read."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import octocosim

from reference import ROOT

PACKAGE = ROOT / "octocosim"

PUBLIC_API = ["load_scenario", "Scenario", "run_scenario", "simulate", "RunResult", "load_arm", "load_object",
              "build_fmu", "export_fmu", "export_ssp", "reconstruct", "inverse_convex_hull", "area_error",
              "intersection_over_union", "run_sweep", "OctocosimError"]

#: The stages of the data flow, in order, each a subpackage (``native`` supports them with compiled C).
STAGES = ["files", "native", "physics", "fmu", "cosim", "controller", "grasp", "run", "results", "studies", "bench"]


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py") if "c" not in p.relative_to(PACKAGE).parts[:-1])


def test_the_public_api_is_exactly_the_listed_entry_points():
    assert octocosim.__all__ == PUBLIC_API
    for name in PUBLIC_API:
        obj = getattr(octocosim, name)
        assert obj.__name__ == name
    assert isinstance(octocosim.__version__, str)
    with pytest.raises(AttributeError):
        octocosim.Run  # noqa: B018  (the old names are gone, not re-exported)


def _imported_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "; import sys; print(' '.join(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return {m.split(".")[0] for m in out.stdout.split()}


def test_import_octocosim_does_not_import_the_heavy_libraries():
    loaded = _imported_after("import octocosim")
    assert not loaded & {"control", "matplotlib", "dask", "casadi", "numpy", "scipy", "shapely", "fmpy"}


def test_the_cli_answers_help_without_importing_the_library_behind_it():
    loaded = _imported_after("import contextlib, io\nfrom octocosim.cli import main\n"
                             "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
                             "    main(['--help'])")
    assert not loaded & {"control", "matplotlib", "dask", "casadi", "numpy", "pydantic", "yaml"}


def test_one_version_string():
    from octocosim._version import __version__

    written = [p for p in list(_modules()) + [ROOT / "pyproject.toml"]
               if __version__ in p.read_text() and p.name != "_version.py"]
    assert written == [], written


def test_the_tree_has_one_subpackage_per_stage_and_no_module_at_the_top_but_the_entry_points():
    subpackages = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert sorted(STAGES) == subpackages
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "_lazy.py", "_version.py", "cli.py", "errors.py"]


def test_no_two_modules_share_a_base_name():
    names = [p.stem for p in _modules() if p.name != "__init__.py"]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_and_classes_stay_small(path):
    text = path.read_text()
    assert len(text.splitlines()) <= 520, "module over ~500 lines"
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            assert _code_lines(node, text) <= 200, f"class {node.name} has more than 200 lines of code"


def _code_lines(node, text: str) -> int:
    """Lines of `node` that hold code: no blank lines, comments or docstrings."""
    lines = text.splitlines()[node.lineno - 1:node.end_lineno]
    docs = set()
    for sub in ast.walk(node):
        body = getattr(sub, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and \
                isinstance(getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
            docs.update(range(body[0].lineno, body[0].end_lineno + 1))
    return sum(1 for k, line in enumerate(lines, start=node.lineno)
               if line.strip() and not line.strip().startswith("#") and k not in docs)


def test_the_control_period_reads_in_one_screen():
    from octocosim.run.loop import ControlLoop

    source = inspect.getsource(ControlLoop.period)
    assert len(source.splitlines()) <= 30


def test_only_the_layouts_slice_signal_vectors_by_arithmetic_on_the_link_count():
    """``out[2*n:3*n]``-style slicing lives in physics/signals.py alone."""
    import re

    pattern = re.compile(r"\[[^\]\[]*\d\s*\*\s*n\s*(?:\+\s*\d+\s*)?:[^\]\[]*\d?\s*\*?\s*n[^\]\[]*\]")
    offenders = []
    for path in _modules():
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in ("physics/signals.py",):
            continue
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line) and "ca." not in line and "SX" not in line and "MX" not in line:
                offenders.append(f"{rel}:{k}: {line.strip()}")
    # Symbolic model definitions (CasADi, in physics/ and controller/) lay out their own vectors.
    offenders = [o for o in offenders if not o.startswith(("physics/", "controller/", "cosim/monolithic"))]
    assert offenders == []


def test_lower_stages_do_not_import_later_ones():
    order = {s: k for k, s in enumerate(STAGES)}
    backwards = []
    for path in _modules():
        rel = path.relative_to(PACKAGE).parts
        if len(rel) < 2 or rel[0] not in order:
            continue
        here = order[rel[0]]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level >= 2 and node.module:
                target = node.module.split(".")[0]
                if target in order and order[target] > here:
                    backwards.append(f"{'/'.join(rel)} imports {node.module}")
    assert backwards == []


def test_every_stage_subpackage_says_what_it_holds():
    for stage in STAGES:
        doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text()))
        assert doc and len(doc) > 40, stage


def test_the_readme_layout_section_lists_every_stage():
    readme = (ROOT / "README.md").read_text()
    layout = readme[readme.index("## Layout"):]
    for stage in STAGES:
        assert f"octocosim/{stage}/" in layout, stage


def test_tests_share_reference_objects_through_one_helper_module():
    for path in (ROOT / "tests").glob("test_*.py"):
        assert "from conftest" + " import" not in path.read_text(), path.name


def test_no_helper_in_the_tests_carries_a_parametrize_mark():
    for path in (ROOT / "tests").glob("test_*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("test"):
                marks = [ast.unparse(d) for d in node.decorator_list]
                assert not any("parametrize" in m for m in marks), f"{path.name}: {node.name}"


def test_optional_test_dependencies_are_skipped_when_absent_not_failed():
    """libcosimpy is installed on Linux x86-64 only: its test must skip elsewhere."""
    text = (ROOT / "tests" / "test_fmu_runtime.py").read_text()
    assert 'pytest.importorskip("libcosimpy"' in text


def test_pyproject_reads_the_version_from_the_package():
    text = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in text and "octocosim._version.__version__" in text
    assert Path(octocosim.__file__).parent == PACKAGE
