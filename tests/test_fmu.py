"""FMU generation: validation, model structure, accuracy against CasADi, rebuild from sources."""

from __future__ import annotations

import shutil
import zipfile

import casadi as ca
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from reference import FMU_VARIANTS

pytestmark = pytest.mark.xdist_group("fmus")  # shares a session fixture: one worker

MODELS = ["toy", "arm", "object"]


@pytest.mark.parametrize("key", MODELS)
@pytest.mark.parametrize("version,kind", FMU_VARIANTS)
def test_fmu_validates(fmus, key, version, kind):
    path = fmus[(key, version, kind)]
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    plat = "linux64" if version == 2 else "x86_64-linux"
    md = read_model_description(str(path))
    ident = (md.coSimulation or md.modelExchange).modelIdentifier
    assert f"binaries/{plat}/{ident}.so" in names
    assert {"sources/buildDescription.xml", "sources/ocs_functions.c", f"sources/fmi{version}Functions.h",
            f"sources/fmi{version}_wrapper.c"} <= names
    assert (md.coSimulation is not None) == (kind == "cs") and (md.modelExchange is not None) == (kind == "me")


@pytest.mark.parametrize("version,kind", FMU_VARIANTS)
def test_model_description_roles_and_units(fmus, fmu_models, version, kind):
    md = read_model_description(str(fmus[("arm", version, kind)]))
    model = fmu_models["arm"]
    by_name = {v.name: v for v in md.modelVariables}
    units = {u.name for u in md.unitDefinitions}
    assert {"rad", "rad/s", "N.m", "N", "m", "kg"} <= units
    for v in model.states:
        var = by_name[v.name]
        assert (var.causality, var.variability, var.initial) == ("local", "continuous", "exact")
        assert float(var.start) == v.start and var.unit == v.unit
        assert by_name[f"der({v.name})"].derivative is var
    for v in model.parameters:
        var = by_name[v.name]
        assert (var.causality, var.variability) == ("parameter", "fixed")
        assert float(var.start) == pytest.approx(v.start, rel=1e-15)
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [v.name for v in model.inputs]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == [v.name for v in model.outputs]
    assert {"q[1]", "f_contact[2].y", "point[0].x", "der(q[1])"} <= set(by_name)
    assert ("solver.rtol" in by_name) == (kind == "cs")


def test_toy_dependencies_are_exact(fmus):
    # der(q) = qd; der(qd) = -g sin q - d qd + k tau; outputs q, qd, cos q, 2 tau + q
    for version, kind in FMU_VARIANTS:
        md = read_model_description(str(fmus[("toy", version, kind)]))
        deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
        assert deps == {"angle[1]": ["q[1]"], "rate[1]": ["qd[1]"], "point[0].x": ["q[1]"],
                        "f_contact[1].x": ["q[1]", "tau[1]"]}
        der = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
        assert der == {"der(q[1])": ["qd[1]"], "der(qd[1])": ["q[1]", "qd[1]", "tau[1]"]}
        init = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
        assert init["der(qd[1])"] == ["d", "g", "k", "q[1]", "qd[1]", "tau[1]"]


@pytest.mark.parametrize("key", ["arm", "object"])
def test_declared_dependencies_cover_numerical_ones(fmus, fmu_models, key):
    """Every output that moves when an input or state is perturbed lists it as a dependency."""
    model = fmu_models[key]
    md = read_model_description(str(fmus[(key, 2, "me")]))
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs + md.derivatives}
    rng = np.random.default_rng(1)
    x = model.x0 + 0.05 * rng.standard_normal(len(model.x0))
    u = model.u0 + 0.01 * rng.standard_normal(len(model.u0))
    if key == "object":  # put the first link through the object so contact terms are active
        x[:3] = [0.2, 0.12, 0.1]
        u[:4] = [0.1, 0.09, 0.3, 0.09]
    base = [np.array(model.rhs(x, u, model.p0)).ravel(), np.array(model.out(x, u, model.p0)).ravel()]
    names = [[f"der({v.name})" for v in model.states], [v.name for v in model.outputs]]
    for group, vec, vars_ in (("x", x, model.states), ("u", u, model.inputs)):
        for j, var in enumerate(vars_):
            xp, up = x.copy(), u.copy()
            (xp if group == "x" else up)[j] += 1e-6
            new = [np.array(model.rhs(xp, up, model.p0)).ravel(), np.array(model.out(xp, up, model.p0)).ravel()]
            for b, n, nm in zip(base, new, names):
                for i in np.flatnonzero(np.abs(n - b) > 1e-12):
                    assert var.name in declared[nm[i]], (nm[i], var.name)


def _zoh_profile(n_inputs, T=2.0, dt=0.05, amp=0.05, seed=0):
    rng = np.random.default_rng(seed)
    tk = np.arange(0.0, T + 1e-12, dt)
    uk = amp * rng.uniform(-1, 1, (len(tk), n_inputs))
    return tk, uk


def _reference(model, tk, uk, tgrid, input_index):
    """Direct CasADi CVODES integration with the zero-order-hold torque profile."""
    xs, us = ca.SX.sym("x", len(model.states)), ca.SX.sym("u", len(model.inputs))
    out = {}
    dt = tgrid[1] - tgrid[0]
    integ = ca.integrator("ref", "cvodes", {"x": xs, "p": us, "ode": model.rhs(xs, us, model.p0)}, 0.0, dt,
                          {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 100000})
    x = model.x0.copy()
    traj = [np.array(model.out(x, _u_at(model, tk, uk, 0.0, input_index), model.p0)).ravel()]
    for t in tgrid[:-1]:
        u = _u_at(model, tk, uk, t, input_index)
        x = np.array(integ(x0=x, p=u)["xf"]).ravel()
        traj.append(np.array(model.out(x, u, model.p0)).ravel())
    out["y"] = np.array(traj)
    return out


def _u_at(model, tk, uk, t, input_index):
    u = model.u0.copy()
    k = min(int(np.floor(t / (tk[1] - tk[0]) + 1e-9)), len(tk) - 1)
    u[input_index] = uk[k]
    return u


def _fmpy_input(names, tk, uk):
    rows = []
    for k in range(len(tk) - 1):
        rows.append((tk[k], *uk[k]))
        rows.append((tk[k + 1], *uk[k]))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


@pytest.mark.parametrize("key", ["toy", "arm"])
@pytest.mark.parametrize("version,kind", FMU_VARIANTS)
def test_simulation_matches_casadi(fmus, fmu_models, key, version, kind):
    """Free motion under a zero-order-hold torque profile, 2 s, against CVODES at 1e-12."""
    model = fmu_models[key]
    torque = [i for i, v in enumerate(model.inputs) if v.name.startswith(("tau", "tau_cmd"))]
    names = [model.inputs[i].name for i in torque]
    angle_names = [v.name for v in model.outputs if v.name.startswith("angle[")]
    angle_idx = [model.index("outputs", n) for n in angle_names]
    T, dt = 2.0, 0.01
    tk, uk = _zoh_profile(len(torque), T=T, amp=0.05 if key == "arm" else 0.5)
    tgrid = np.round(np.arange(0.0, T + 1e-12, dt), 12)
    ref = _reference(model, tk, uk, tgrid, torque)["y"][:, angle_idx]
    if kind == "me":
        opts = [dict(relative_tolerance=1e-10)]
        bounds = [1e-6]
    else:  # the defaults (rtol 1e-6, atol 1e-8) measured 6e-9 rad on the arm; tightened, 1e-11 rad
        opts = [dict(), dict(start_values={"solver.rtol": 1e-10, "solver.atol": 1e-12})]
        bounds = [1e-6, 1e-8]
    for opt, bound in zip(opts, bounds):
        res = simulate_fmu(str(fmus[(key, version, kind)]), stop_time=T, output_interval=dt,
                           input=_fmpy_input(names, tk, uk), output=angle_names, **opt)
        got = np.column_stack([np.interp(tgrid, res["time"], res[n]) for n in angle_names])
        assert np.abs(ref).max() > 0.05  # the arm does move
        assert np.max(np.abs(got - ref)) < bound, (opt, np.max(np.abs(got - ref)))


@pytest.mark.parametrize("key,version,kind", [("toy", 2, "me"), ("arm", 3, "cs")])
def test_rebuild_from_sources(fmus, tmp_path, key, version, kind):
    """The FMU's own sources/ compile (fmpy's CMake build) into a binary that gives the same results."""
    from fmpy.build import build_platform_binary

    path = fmus[(key, version, kind)]
    unzip = tmp_path / "fmu"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(unzip)
    shutil.rmtree(unzip / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzip, build_dir=tmp_path / "build")
    md = read_model_description(str(unzip))
    ident = (md.coSimulation or md.modelExchange).modelIdentifier
    plat = "linux64" if version == 2 else "x86_64-linux"
    assert (unzip / "binaries" / plat / f"{ident}.so").is_file()
    outs = [v.name for v in md.modelVariables if v.causality == "output"][:3]
    a = simulate_fmu(str(unzip), stop_time=0.2, output_interval=0.01, output=outs)
    b = simulate_fmu(str(path), stop_time=0.2, output_interval=0.01, output=outs)
    for n in outs:
        np.testing.assert_allclose(a[n], b[n], rtol=0, atol=1e-12)
