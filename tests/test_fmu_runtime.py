"""FMU run time: rollback, non-finite values, libcosimpy, SSP, the export command, build errors."""

from __future__ import annotations

import ctypes
import os
import stat
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave

import octocosim.native.compiler as obuild
from octocosim.cli import main
from octocosim.errors import CompilerError, FMUError
from octocosim.fmu import PARAMETER_SET, FmuStepper, build_fmu, export_ssp, ssp_parameter_set
from octocosim.physics.arm import load_arm

pytestmark = pytest.mark.xdist_group("fmus")  # shares a session fixture: one worker

# The object's start pose and arm chain points that push link 2 into the square's lower edge
POSE = {"x": 0.2, "y": 0.12, "heading": 0.0}
PRESS = {"point[0].x": 0.0, "point[0].y": 0.0, "point[1].x": 0.1, "point[1].y": 0.0,
         "point[2].x": 0.2, "point[2].y": 0.06, "point[3].x": 0.3, "point[3].y": 0.12,
         "point[4].x": 0.4, "point[4].y": 0.12}


def _arm_io(model):
    ins = [v.name for v in model.inputs if v.name.startswith("tau_cmd")]
    outs = [v.name for v in model.outputs if v.name.startswith(("angle", "point["))]
    return ins, outs


@pytest.mark.parametrize("key,version", [("arm", 2), ("arm", 3), ("object", 2), ("object", 3)])
def test_rollback_reproduces_a_step_bit_for_bit(fmus, fmu_models, key, version):
    model = fmu_models[key]
    if key == "arm":
        ins, outs = _arm_io(model)
        start, u = {"q[2]": 0.3}, [0.4, -0.2, 0.1, 0.3]
    else:
        ins, outs = list(PRESS), [v.name for v in model.outputs]
        start, u = POSE, list(PRESS.values())
    with FmuStepper(fmus[(key, version, "cs")], ins, outs, start) as s:
        s.u[:] = u
        for _ in range(20):
            s.step(1e-3)
        state = s.get_state()
        first = s.step(1e-3).copy()
        states_first = s.get([v.name for v in model.states])
        for _ in range(5):  # wander off, then roll back
            s.step(1e-3)
        s.set_state(state)
        again = s.step(1e-3).copy()
        states_again = s.get([v.name for v in model.states])
        s.free_state(state)
    assert np.array_equal(first, again) and np.array_equal(states_first, states_again)
    if key == "object":
        assert np.abs(first[3:11]).max() > 0  # contact force acts: the rollback covers the contact model


def test_serialized_state_restores_in_a_new_instance(fmus):
    path = fmus[("arm", 2, "cs")]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    runs = []
    for restore in (None, "blob"):
        unzip = extract(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="a")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["tau_cmd[1]"]], [0.5])
        t = 0.0
        if restore is None:
            for _ in range(10):
                fmu.doStep(t, 1e-3)
                t += 1e-3
            blob = fmu.serializeFMUstate(fmu.getFMUstate())
        else:
            fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
            for _ in range(10):  # the same communication point, to the last bit
                t += 1e-3
        fmu.doStep(t, 1e-3)
        runs.append(fmu.getReal([vr["angle[1]"], vr["qd[1]"]]))
        fmu.terminate()
        fmu.freeInstance()
    assert runs[0] == runs[1]


@pytest.mark.parametrize("version", [2, 3])
def test_nonfinite_inputs_and_parameters_give_error_status(fmus, fmu_models, version):
    model = fmu_models["arm"]
    ins, outs = _arm_io(model)
    path = fmus[("arm", version, "cs")]
    with FmuStepper(path, ins, outs) as s:
        s.u[0] = np.nan
        with pytest.raises(FMUError, match="not finite"):
            s.step(1e-3)
        assert any("tau_cmd[1]" in line and "not finite" in line for line in s.log)
    with pytest.raises(FMUError, match="not finite"):
        FmuStepper(path, ins, outs, {"mass[1]": np.inf}).close()
    with FmuStepper(path, ins, outs) as s:  # a fresh instance is unaffected
        s.u[:] = 0.1
        assert np.all(np.isfinite(s.step(1e-3)))


def test_nonfinite_state_in_model_exchange_gives_error(fmus):
    path = fmus[("arm", 2, "me")]
    md = read_model_description(str(path))
    unzip = extract(str(path))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="me")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    x = np.zeros(md.numberOfContinuousStates)
    x[1] = np.inf
    with pytest.raises(Exception, match="fmi2SetContinuousStates"):
        fmu.setContinuousStates(x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(x))
    fmu.freeInstance()


def test_libcosimpy_runs_fmi2_cs_and_agrees_with_fmpy(fmus, fmu_models):
    pytest.importorskip("libcosimpy", reason="libcosimpy is a test dependency on Linux x86-64 only")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    arm_path, obj_path = fmus[("arm", 2, "cs")], fmus[("object", 2, "cs")]
    vr = {p: {v.name: v.valueReference for v in read_model_description(str(p)).modelVariables}
          for p in (arm_path, obj_path)}
    torques = [0.3, -0.2, 0.25, 0.1]
    ex = CosimExecution.from_step_size(step_size=int(1e6))  # 1 ms in nanoseconds
    arm = ex.add_local_slave(CosimLocalSlave(fmu_path=str(arm_path), instance_name="arm"))
    obj = ex.add_local_slave(CosimLocalSlave(fmu_path=str(obj_path), instance_name="object"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    for i, tq in enumerate(torques, 1):
        ex.real_initial_value(arm, vr[arm_path][f"tau_cmd[{i}]"], tq)
    for n, val in {**POSE, **PRESS}.items():
        ex.real_initial_value(obj, vr[obj_path][n], val)
    assert ex.simulate_until(target_time=int(0.2e9))
    arm_out = [f"angle[{i}]" for i in range(1, 5)]
    obj_out = ["pose.x", "pose.y", "pose.heading", "f_contact[2].y"]
    got_arm = obs.last_real_values(arm, [vr[arm_path][n] for n in arm_out])
    got_obj = obs.last_real_values(obj, [vr[obj_path][n] for n in obj_out])

    with FmuStepper(arm_path, [f"tau_cmd[{i}]" for i in range(1, 5)], arm_out) as s:
        s.u[:] = torques
        for _ in range(200):
            want_arm = s.step(1e-3).copy()
    with FmuStepper(obj_path, list(PRESS), obj_out, POSE) as s:
        s.u[:] = list(PRESS.values())
        for _ in range(200):
            want_obj = s.step(1e-3).copy()
    np.testing.assert_allclose(got_arm, want_arm, rtol=1e-9, atol=1e-12)
    # libcosim's integer-nanosecond clock gives communication points a rounding apart from ours, and the
    # stiff contact makes the adaptive integrator's steps differ: agreement is to the integrator tolerance
    np.testing.assert_allclose(got_obj, want_obj, rtol=0, atol=1e-5)
    assert abs(want_obj[1] - POSE["y"]) > 1e-4  # the pushed object moved


SSP_TAU = 0.3  # commanded on every joint: the arm curls into the square at SSP_POSE within 0.2 s
SSP_POSE = (0.3, 0.12, 0.0)


@pytest.fixture(scope="module")
def ssp_file(models_dir, tmp_path_factory):
    return export_ssp(models_dir / "arm_4link.yaml", models_dir / "square_200g.yaml", tmp_path_factory.mktemp("ssp"),
                      object_pose=SSP_POSE, inputs={f"tau_cmd[{i}]": SSP_TAU for i in range(1, 5)})


def test_ssp_has_no_system_connectors_and_sizes_the_object_to_the_arm(ssp_file):
    import xml.etree.ElementTree as ET

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    with zipfile.ZipFile(ssp_file) as zf:
        system = ET.fromstring(zf.read("SystemStructure.ssd")).find("ssd:System", ns)
        obj_fmu = next(n for n in zf.namelist() if n.startswith("resources/object") and n.endswith(".fmu"))
        with zf.open(obj_fmu) as f, zipfile.ZipFile(f) as fz:
            md = fz.read("modelDescription.xml").decode()
    assert system.find("ssd:Connectors", ns) is None
    conns = system.findall("ssd:Connections/ssd:Connection", ns)
    assert conns and all(c.get("startElement") in ("arm", "object") and c.get("endElement") in ("arm", "object")
                         for c in conns)
    pset = {p.name: float(p.value) for p in ssp_parameter_set(ssp_file).parameters}
    assert pset["object.y"] == 0.12 and pset["arm.tau_cmd[3]"] == SSP_TAU
    # the object's capsules are the arm file's (0.025 m), in the parameter set and in the FMU's start values
    assert [pset[f"object.link_radius[{i}]"] for i in range(1, 5)] == [0.025] * 4
    assert md.count('unit="m" start="0.025"') >= 4 and 'start="0.01"' not in md


def _ecospy():
    """ecospy, or skip: its binary needs libtbb.so.12 (the system's, or the PyPI package tbb's)."""
    import sys
    from pathlib import Path

    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if tbb.exists():
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    try:
        import ecospy
    except ImportError:
        pytest.skip("ecospy is not installed")
    except OSError as e:
        pytest.skip(f"ecospy does not load: {e}")
    return ecospy


def test_ssp_runs_alike_in_fmpy_libcosim_and_ecos(ssp_file):
    from fmpy.ssp.simulation import simulate_ssp
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    h, n = 1e-3, 200
    names = {"arm": [f"angle[{i}]" for i in range(1, 5)], "object": ["pose.x", "pose.y", "pose.heading"]}
    res = simulate_ssp(str(ssp_file), stop_time=n * h, step_size=h, parameter_set=ssp_parameter_set(ssp_file))
    got = {"fmpy": {c: [res[f"{c}.{v}"][-1] for v in vs] for c, vs in names.items()}}

    log_output_level(CosimLogLevel.ERROR)  # it warns that the pose in the parameter set is a state, not an input
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp_file), step_size=int(h * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(target_time=int(round(n * h * 1e9)))
    got["libcosim"] = {}
    for slave in ex.slave_infos():
        comp = slave.name.decode()
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(slave.index)}
        got["libcosim"][comp] = obs.last_real_values(slave.index, [vr[v] for v in names[comp]])

    ecospy = _ecospy()
    ecospy.EcosLib.set_log_level("err")
    with ecospy.EcosSimulation(step_size=h, ssp_path=str(ssp_file)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        assert sim.get_real("arm::tau_cmd[2]") == SSP_TAU and sim.get_real("object::link_radius[4]") == 0.025
        sim.step(n)  # step_until(0.2) stops a step short: ecos sums the step sizes
        assert abs(sim.get_time() - n * h) < 1e-12
        got["ecos"] = {c: [sim.get_real(f"{c}::{v}") for v in vs] for c, vs in names.items()}
        sim.terminate()

    want = got["fmpy"]
    # the arm touched the object and pushed it: the comparison is of a contact, not of free motion
    assert np.hypot(want["object"][0] - SSP_POSE[0], want["object"][1] - SSP_POSE[1]) > 0.05
    for tool in ("libcosim", "ecos"):
        for comp in names:
            # libcosim's integer-nanosecond clock puts the communication points a rounding off fmpy's (and ecos's
            # sum of step sizes): after the stiff contact that shows at about 1e-9; agreement to 1e-7 rad / m
            np.testing.assert_allclose(got[tool][comp], want[comp], rtol=0, atol=1e-7, err_msg=f"{tool} {comp}")


def test_ssp_runs_in_fmpy_and_matches_a_python_master(fmus, models_dir, ssp_file, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp

    ssp = ssp_file
    pset = ssp_parameter_set(ssp)
    tau = SSP_TAU
    res = simulate_ssp(str(ssp), stop_time=0.2, step_size=1e-3, parameter_set=pset)
    # the stiff contact throws the light object off within a step, so the pose shows the push best
    assert np.ptp(res["object.pose.y"]) > 1e-3 and np.ptp(res["object.pose.x"]) > 1e-3

    # the same Jacobi iteration by hand: both FMUs step with the other's last outputs
    arm_m = load_arm(models_dir / "arm_4link.yaml").ode_model()
    to_obj = [v.name for v in arm_m.outputs if v.name.startswith("point")]
    to_arm = [v.name for v in arm_m.inputs if v.name.startswith(("f_contact", "p_contact"))]
    arm_fmu = build_fmu(arm_m, 2, "cs")
    with zipfile.ZipFile(ssp) as zf:
        name = next(n for n in zf.namelist() if n.startswith("resources/object") and n.endswith(".fmu"))
        zf.extract(name, tmp_path)
        obj_fmu = tmp_path / name
    arm_s = FmuStepper(arm_fmu, [f"tau_cmd[{i}]" for i in range(1, 5)] + to_arm, to_obj)
    obj_s = FmuStepper(obj_fmu, to_obj, to_arm + ["pose.y"])
    try:
        arm_s.u[:] = 0.0  # fmpy feeds the connected inputs 0 in the first step
        arm_s.u[:4] = tau
        obj_s.u[:] = 0.0
        ys = []
        for _ in range(200):
            ya = arm_s.step(1e-3).copy()
            yo = obj_s.step(1e-3).copy()
            arm_s.u[:4] = tau
            arm_s.u[4:] = yo[:-1]
            obj_s.u[:] = ya
            ys.append(yo[-1])
    finally:
        arm_s.close()
        obj_s.close()
    np.testing.assert_allclose(res["object.pose.y"], ys, rtol=0, atol=1e-12)


def test_export_command_writes_named_fmu(fmus, models_dir, tmp_path, capsys):
    assert main(["export", str(models_dir / "arm_4link.yaml"), "--fmi", "3", "--kind", "cs", "-o",
                 str(tmp_path)]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(tmp_path / "arm_4link_fmi3_cs.fmu") and (tmp_path / "arm_4link_fmi3_cs.fmu").is_file()
    assert main(["export", str(models_dir / "square_200g.yaml"), "--fmi", "2", "--kind", "me", "-o",
                 str(tmp_path)]) == 0
    assert (tmp_path / "object_k4_l4_fmi2_me.fmu").is_file()
    assert not list(tmp_path.glob(".*part"))


def _link_radii(fmu_path):
    md = read_model_description(str(fmu_path))
    return [v.start for v in md.modelVariables if v.name.startswith("link_radius[")]


def test_export_command_sizes_object_links_to_the_arm(fmus, models_dir, scenarios_dir, tmp_path, capsys):
    obj = str(models_dir / "square_200g.yaml")
    fmu = tmp_path / "object_k4_l4_fmi2_cs.fmu"
    assert main(["export", obj, "-o", str(tmp_path)]) == 0
    assert _link_radii(fmu) == ["0.01"] * 4  # no arm given: the default
    assert main(["export", obj, "--arm", str(models_dir / "arm_4link.yaml"), "-o", str(tmp_path)]) == 0
    assert _link_radii(fmu) == ["0.025"] * 4
    assert main(["export", obj, "--arm", str(scenarios_dir / "square_4link.yaml"), "-o", str(tmp_path)]) == 0
    assert _link_radii(fmu) == ["0.025"] * 4
    assert main(["export", obj, "--arm", str(models_dir / "arm_1link.yaml"), "--arm-radius", "0.03", "-o",
                 str(tmp_path)]) == 0
    assert _link_radii(tmp_path / "object_k4_l1_fmi2_cs.fmu") == ["0.03"]
    capsys.readouterr()
    for bad, message in ((["--arm-radius", "-0.01"], "must be finite and > 0"),
                         (["--arm", str(models_dir / "arm_1link.yaml"), "--n-links", "4"], "disagrees"),
                         (["--arm", obj], "neither an arm file nor a scenario file")):
        assert main(["export", obj, *bad, "-o", str(tmp_path)]) == 2
        assert message in capsys.readouterr().err
    assert main(["export", str(models_dir / "arm_4link.yaml"), "--arm-radius", "0.03", "-o", str(tmp_path)]) == 2
    assert "object files only" in capsys.readouterr().err


@pytest.mark.parametrize("n_links", ["0", "-2"])
def test_export_with_no_links_is_a_one_line_error(tmp_path, models_dir, capsys, n_links):
    assert main(["export", str(models_dir / "square_200g.yaml"), "--n-links", n_links, "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "at least 1 link" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_exported_files_follow_the_umask(fmus, models_dir, ssp_file, tmp_path, umask):
    from octocosim.files.atomic import atomic_write, write_json_atomic

    old = os.umask(umask)
    try:
        written = [build_fmu(_unique_toy("pendulum"), 2, "cs", tmp_path / "fmu"),
                   export_ssp(models_dir / "arm_4link.yaml", models_dir / "square_200g.yaml", tmp_path / "ssp",
                              object_pose=SSP_POSE, inputs={f"tau_cmd[{i}]": SSP_TAU for i in range(1, 5)}),
                   write_json_atomic(tmp_path / "results" / "summary.json", {"a": 1})]
        with atomic_write(tmp_path / "results" / "figure.png", "wb") as f:
            f.write(b"png")
        written.append(tmp_path / "results" / "figure.png")
    finally:
        os.umask(old)
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path.name
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]  # no temporary file left behind


def test_export_command_rejects_a_non_model_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nfoo: 1\n")
    assert main(["export", str(bad), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "neither an arm file nor an object file" in err and "as an object" in err
    assert not list(tmp_path.glob("*.fmu"))


def _unique_toy(name):
    from reference import toy_pendulum_model

    m = toy_pendulum_model()
    m.name = name
    return m


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    obuild.find_c_compiler.cache_clear()
    import octocosim.fmu.packaging as fbuild

    fbuild._compiler_id.cache_clear()
    try:
        with pytest.raises(CompilerError, match="no C compiler"):
            build_fmu(_unique_toy("nocc"), 2, "cs", tmp_path / "out")
    finally:
        obuild.find_c_compiler.cache_clear()
        fbuild._compiler_id.cache_clear()
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_interrupted_build_leaves_nothing(tmp_path, monkeypatch):
    import octocosim.fmu.packaging as fbuild

    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path / "cache"))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fbuild, "compile_shared_library", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_fmu(_unique_toy("interrupted"), 3, "me", tmp_path / "out")
    from octocosim.native.build_cache import verify_entry

    # no FMU entry, and nothing half-written: what the cache holds is complete (the model's functions
    # object, compiled before the interrupted link, is a product of its own)
    cache = tmp_path / "cache"
    entries = [e for kind in cache.iterdir() for e in kind.iterdir()] if cache.exists() else []
    assert not (cache / "fmu").exists() or not list((cache / "fmu").iterdir())
    assert all(e.parent.name == "fmu_functions" and verify_entry(e) is None for e in entries), entries
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    monkeypatch.undo()
    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path / "cache"))
    path = build_fmu(_unique_toy("interrupted"), 3, "me", tmp_path / "out")  # and a retry succeeds
    assert path.name == "interrupted_fmi3_me.fmu"


def test_a_models_fmus_share_one_compiled_functions_object(tmp_path, monkeypatch):
    """FMI 2.0 and 3.0, ME and CS, and other start values: four FMUs and more, one compile of the functions."""
    import dataclasses

    monkeypatch.setenv("OCTOCOSIM_CACHE", str(tmp_path / "cache"))
    m = _unique_toy("shared")
    for version in (2, 3):
        for kind in ("me", "cs"):
            build_fmu(m, version, kind)
    m2 = _unique_toy("shared")
    m2.parameters[0] = dataclasses.replace(m2.parameters[0], start=3.7)   # another geometry, say
    fmu = build_fmu(m2, 2, "cs")
    assert len(list((tmp_path / "cache" / "fmu").iterdir())) == 5
    assert len(list((tmp_path / "cache" / "fmu_functions").iterdir())) == 1
    # and the new start value is the FMU's own, with the functions it shares
    from fmpy import simulate_fmu

    r = simulate_fmu(str(fmu), stop_time=0.5, output=["q[1]"])
    r0 = simulate_fmu(str(build_fmu(m, 2, "cs")), stop_time=0.5, output=["q[1]"])
    assert abs(r["q[1]"][-1] - r0["q[1]"][-1]) > 1e-3
    g = next(v for v in __import__("fmpy").read_model_description(str(fmu)).modelVariables if v.name == "g")
    assert float(g.start) == 3.7


def test_an_fmu_binary_exports_only_the_fmi_functions(tmp_path, fmus):
    """The model's CasADi functions and helpers stay inside the binary: two FMUs in one process cannot interpose."""
    import shutil
    import subprocess
    import zipfile

    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    for (key, version, kind), fmu in fmus.items():
        with zipfile.ZipFile(fmu) as z:
            name = next(n for n in z.namelist() if n.startswith("binaries/") and n.endswith(".so"))
            z.extract(name, tmp_path / key / str(version) / kind)
        out = subprocess.run([nm, "-D", "--defined-only", str(tmp_path / key / str(version) / kind / name)],
                             capture_output=True, text=True, check=True).stdout
        names = [line.split()[-1] for line in out.splitlines() if line.split()[1:2] in (["T"], ["D"], ["B"], ["R"])]
        assert names and all(n.startswith(f"fmi{version}") for n in names), (key, version, kind, names)
