"""Compiled CasADi functions: numerics equal casadi's own evaluation, the cache, no-compiler error."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from octocosim.errors import CompilerError
from octocosim.native import compiler as build
from octocosim.native.compiled_function import compile_functions


def _functions():
    x = ca.SX.sym("x", 3)
    a = ca.SX.sym("a", 2, 3)
    sparse = ca.SX(3, 3)
    sparse[0, 0], sparse[2, 1] = x[0] * x[1], ca.sin(x[2])
    return [ca.Function("cg_mat", [x, a], [a @ x, a.T @ a], ["x", "a"], ["ax", "ata"]),
            ca.Function("cg_sparse", [x], [sparse], ["x"], ["s"])]


def test_compiled_equals_casadi_evaluation(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path))
    funs = _functions()
    mat, sparse = compile_functions(funs, "cg_test")
    rng = np.random.default_rng(0)
    x, a = rng.normal(size=3), rng.normal(size=(2, 3))
    ax, ata = mat.evaluate(x, a)
    want_ax, want_ata = funs[0](x, a)
    np.testing.assert_allclose(ax, np.array(want_ax).ravel(), rtol=1e-14)
    np.testing.assert_allclose(ata, np.array(want_ata), rtol=1e-14)  # column-major 2-D input and output
    (s,) = sparse.evaluate(x)
    np.testing.assert_allclose(s, np.array(ca.densify(funs[1](x))), rtol=1e-14)
    assert s.shape == (3, 3) and s[1, 1] == 0.0


def test_library_is_cached_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path))
    compile_functions(_functions(), "cg_cache")
    libs = sorted((tmp_path / "casadi").glob("*/cg_cache.so"))
    assert len(libs) == 1
    stamp = libs[0].stat().st_mtime_ns
    compile_functions(_functions(), "cg_cache")
    assert libs[0].stat().st_mtime_ns == stamp
    y = ca.SX.sym("y")
    compile_functions([ca.Function("cg_other", [y], [2 * y])], "cg_cache")
    assert len(list((tmp_path / "casadi").glob("*/cg_cache.so"))) == 2


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty directory: no cc, gcc or clang
    build.find_c_compiler.cache_clear()
    try:
        with pytest.raises(CompilerError, match="no C compiler found"):
            compile_functions(_functions(), "cg_nocc")
    finally:
        build.find_c_compiler.cache_clear()
    assert not list(tmp_path.glob("casadi/*/cg_nocc.so"))


def test_written_out_fmax_and_fmin_keep_c99_semantics(tmp_path, monkeypatch):
    """The compiled fmax/fmin (inline_min_max) against numpy's, which follow C99: a NaN argument
    gives the other one, and only two NaNs give NaN."""
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path))
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    (f,) = compile_functions([ca.Function("cg_minmax", [x, y], [ca.vertcat(ca.fmax(x, y), ca.fmin(x, y))],
                                          ["x", "y"], ["m"])], "cg_minmax")
    nan, inf = float("nan"), float("inf")
    for a, b in [(1.0, 2.0), (2.0, 1.0), (-3.0, -3.0), (nan, 1.0), (1.0, nan), (nan, nan), (-inf, 0.5), (inf, nan)]:
        (got,) = f.evaluate(a, b)
        np.testing.assert_array_equal(got, [np.fmax(a, b), np.fmin(a, b)], err_msg=f"{a}, {b}")
