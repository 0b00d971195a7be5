"""The build cache checks every entry against the manifest written at build time and rebuilds a damaged one.

Each way the issue found an entry broken -- a truncated, emptied or
overwritten ``.fmu``, a compiled ``.so`` cut short (SIGBUS when loaded), a
missing completion marker ("Directory not empty" for ever), an export of a
damaged entry -- is made here in a private cache and must end in a rebuilt,
working product.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
import zipfile

import pytest

from octocosim.errors import BuildCacheError
from octocosim.native.build_cache import MANIFEST, cached_build, verify_entry

from reference import MODELS, ROOT, toy_pendulum_model


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private, empty build cache."""
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _damage(path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 3])
    elif how == "emptied":
        path.write_bytes(b"")
    elif how == "garbage":  # same size, different bytes: only the hash can tell
        path.write_bytes(bytes((b + 1) % 256 for b in data))
    elif how == "deleted":
        path.unlink()
    else:
        raise ValueError(how)


class _Builder:
    """A build that writes one product and counts how often it ran."""

    def __init__(self):
        self.runs = 0

    def __call__(self, directory):
        self.runs += 1
        (directory / "product.bin").write_bytes(b"\x7fELF" + bytes(range(256)) * 40)


DAMAGES = ["truncated", "emptied", "garbage", "deleted", "no marker", "marker garbled", "old marker"]


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_entry_is_rebuilt_with_a_warning(cache, how):
    build = _Builder()
    entry = cached_build("demo", "k1", build)
    assert verify_entry(entry) is None and build.runs == 1
    assert cached_build("demo", "k1", build) == entry and build.runs == 1  # a sound entry is used as it is
    if how == "no marker":
        (entry / MANIFEST).unlink()
    elif how == "marker garbled":
        (entry / MANIFEST).write_text("{not json")
    elif how == "old marker":
        (entry / MANIFEST).write_text("ok\n")  # what octocosim wrote before the manifest
    else:
        _damage(entry / "product.bin", how)
    assert verify_entry(entry) is not None
    with pytest.warns(RuntimeWarning, match="demo/k1 cannot be used"):
        again = cached_build("demo", "k1", build)
    assert again == entry and build.runs == 2 and verify_entry(entry) is None
    assert (entry / "product.bin").read_bytes()[:4] == b"\x7fELF"
    assert sorted(p.name for p in entry.parent.iterdir()) == ["k1"]  # nothing set aside is left over


def test_the_manifest_records_size_and_hash_of_every_file(cache):
    entry = cached_build("demo", "k2", _Builder())
    manifest = json.loads((entry / MANIFEST).read_text())
    assert set(manifest["files"]) == {"product.bin"}
    assert manifest["files"]["product.bin"]["size"] == (entry / "product.bin").stat().st_size
    assert len(manifest["files"]["product.bin"]["sha256"]) == 64


def test_a_failed_build_leaves_nothing_and_an_unwritable_cache_is_one_line(cache, tmp_path, monkeypatch):
    def failing(directory):
        (directory / "half.bin").write_bytes(b"x")
        raise RuntimeError("compiler crashed")

    with pytest.raises(RuntimeError):
        cached_build("demo", "k3", failing)
    assert list((cache / "demo").iterdir()) == []
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(blocker))
    with pytest.raises(BuildCacheError, match="cannot write the build cache") as e:
        cached_build("demo", "k4", _Builder())
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("how", ["truncated", "emptied", "garbage"])
def test_a_damaged_fmu_is_rebuilt_and_loads(cache, how):
    from octocosim.fmu.instance import FMUInstance
    from octocosim.fmu.packaging import build_fmu

    model = toy_pendulum_model()
    fmu = build_fmu(model, 2, "cs")
    _damage(fmu, how)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        again = build_fmu(model, 2, "cs")
    assert again == fmu and zipfile.ZipFile(fmu).testzip() is None
    inst = FMUInstance(fmu, "cs", {}, ["tau[1]"], ["angle[1]"])
    inst.do_step(0.01)
    inst.free()


def test_export_of_a_damaged_entry_writes_a_sound_fmu(cache, tmp_path, capsys):
    from octocosim.cli import main

    assert main(["export", str(MODELS / "arm_4link.yaml"), "-o", str(tmp_path / "first")]) == 0
    (cached,) = cache.glob("fmu/*/arm_4link_fmi2_cs.fmu")
    _damage(cached, "truncated")
    capsys.readouterr()
    assert main(["export", str(MODELS / "arm_4link.yaml"), "-o", str(tmp_path / "second")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("octocosim: warning: build cache entry fmu/")
    exported = tmp_path / "second" / "arm_4link_fmi2_cs.fmu"
    assert zipfile.ZipFile(exported).testzip() is None
    first = zipfile.ZipFile(tmp_path / "first" / "arm_4link_fmi2_cs.fmu")
    assert zipfile.ZipFile(exported).namelist() == first.namelist()


_COMPILE = """
import casadi as ca
from octocosim.native.compiled_function import compile_functions
x = ca.SX.sym("x", 2)
f, = compile_functions([ca.Function("hostile_norm2", [x], [ca.dot(x, x)])], "hostile_norm2")
f.inputs[0][:] = [3.0, 4.0]
f()
print(float(f.outputs[0][0]))
"""


def test_a_compiled_library_cut_short_is_rebuilt_not_loaded(cache):
    """Loading a truncated .so killed the process with SIGBUS; each run is a fresh process."""
    env = {**os.environ, "OCTOCOSIM_CACHE": str(cache), "PYTHONPATH": str(ROOT)}

    def run():
        return subprocess.run([sys.executable, "-c", _COMPILE], capture_output=True, text=True, env=env,
                              timeout=120)

    first = run()
    assert first.returncode == 0 and first.stdout.strip() == "25.0", first.stderr
    (lib,) = cache.glob("casadi/*/hostile_norm2.so")
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])
    second = run()
    assert second.returncode == 0, (second.returncode, second.stderr[-2000:])
    assert second.stdout.strip() == "25.0" and "cannot be used (hostile_norm2.so has" in second.stderr
