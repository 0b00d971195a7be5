"""Every FMI function that takes a real argument, driven with NaN, +inf and -inf.

The FMU binaries are called through ctypes, with no importer in between, in
all four variants (FMI 2.0 and 3.0, model exchange and co-simulation).  Each
abusive call must return an error status and log why; the instance must
survive it: later calls return (an error, in the error state) instead of
crashing, and after a reset the instance computes exactly what a fresh one
does.  Which functions take a real argument is read from the official FMI
headers, so a function missing here fails the coverage test.
"""

from __future__ import annotations

import ctypes
import math
import re
import struct
from ctypes import (
    CFUNCTYPE,
    POINTER,
    byref,
    c_bool,
    c_char_p,
    c_double,
    c_float,
    c_int,
    c_size_t,
    c_uint32,
    c_void_p,
)
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from octocosim.fmu import build_fmu, platform_dir
from octocosim.fmu.packaging import fmi_headers_dir

pytestmark = pytest.mark.xdist_group("fmus")  # shares a session fixture: one worker

BAD = [math.nan, math.inf, -math.inf]
ERROR = 3  # fmi2Error == fmi3Error
OK = 0
VARIANTS = [(2, "me"), (2, "cs"), (3, "me"), (3, "cs")]

fmi2Logger = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
fmi2Alloc = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
fmi2Free = CFUNCTYPE(None, c_void_p)
fmi2StepFinished = CFUNCTYPE(None, c_void_p, c_int)
fmi3Logger = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
fmi3IntermediateUpdate = CFUNCTYPE(None, c_void_p, c_double, c_bool, c_bool, c_bool, c_bool, POINTER(c_bool),
                                   POINTER(c_double))


class fmi2CallbackFunctions(ctypes.Structure):
    _fields_ = [("logger", fmi2Logger), ("allocateMemory", fmi2Alloc), ("freeMemory", fmi2Free),
                ("stepFinished", fmi2StepFinished), ("componentEnvironment", c_void_p)]


_libc = ctypes.CDLL(None)
_libc.calloc.restype = c_void_p
_libc.calloc.argtypes = [c_size_t, c_size_t]
_libc.free.argtypes = [c_void_p]


def _doubles(values):
    return (c_double * len(values))(*values)


def _vrs(values):
    return (c_uint32 * len(values))(*values)


class Fmu:
    """A loaded FMU binary and one instance at a time, with the FMU's log messages."""

    def __init__(self, path: Path, version: int, kind: str, unzip: Path):
        self.version, self.kind = version, kind
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.nx = self.md.numberOfContinuousStates
        self.states = [v.name for v in self.md.modelVariables if v.name in ("q[1]", "qd[1]")]
        self.outputs = [self.vr[v.name] for v in self.md.modelVariables if v.causality == "output"]
        extract(str(path), unzipdir=str(unzip))
        ident = (self.md.coSimulation or self.md.modelExchange).modelIdentifier
        self.lib = ctypes.CDLL(str(unzip / "binaries" / platform_dir(version) / f"{ident}.so"))
        self.uri = unzip.as_uri().encode()
        self.token = self.md.guid.encode()
        self.log: list[tuple[int, str]] = []
        self.inst = None
        if version == 2:
            def logger(env, name, status, category, message):
                self.log.append((status, message.decode()))

            self._cb_logger = fmi2Logger(logger)
            self._cb_alloc = fmi2Alloc(lambda n, size: _libc.calloc(n, size))
            self._cb_free = fmi2Free(lambda p: _libc.free(p))
            self._callbacks = fmi2CallbackFunctions(self._cb_logger, self._cb_alloc, self._cb_free,
                                                    fmi2StepFinished(), None)
        else:
            def logger(env, status, category, message):
                self.log.append((status, message.decode()))

            self._cb_logger = fmi3Logger(logger)
        self._setup_prototypes()

    def _fn(self, name, *argtypes, restype=c_int):
        f = getattr(self.lib, name)
        f.argtypes = [c_void_p, *argtypes]
        f.restype = restype
        return f

    def _setup_prototypes(self):
        p = self._fn
        if self.version == 2:
            self.lib.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p,
                                                 POINTER(fmi2CallbackFunctions), c_int, c_int]
            self.lib.fmi2Instantiate.restype = c_void_p
            p("fmi2FreeInstance", restype=None)
            p("fmi2SetupExperiment", c_int, c_double, c_double, c_int, c_double)
            for name in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2EnterContinuousTimeMode",
                         "fmi2Reset", "fmi2Terminate"):
                p(name)
            p("fmi2GetReal", POINTER(c_uint32), c_size_t, POINTER(c_double))
            p("fmi2SetReal", POINTER(c_uint32), c_size_t, POINTER(c_double))
            p("fmi2SetTime", c_double)
            p("fmi2SetContinuousStates", POINTER(c_double), c_size_t)
            p("fmi2GetContinuousStates", POINTER(c_double), c_size_t)
            p("fmi2GetDerivatives", POINTER(c_double), c_size_t)
            p("fmi2GetDirectionalDerivative", POINTER(c_uint32), c_size_t, POINTER(c_uint32), c_size_t,
              POINTER(c_double), POINTER(c_double))
            p("fmi2SetRealInputDerivatives", POINTER(c_uint32), c_size_t, POINTER(c_int), POINTER(c_double))
            p("fmi2DoStep", c_double, c_double, c_int)
            p("fmi2GetRealStatus", c_int, POINTER(c_double))
            p("fmi2GetFMUstate", POINTER(c_void_p))
            p("fmi2SetFMUstate", c_void_p)
            p("fmi2FreeFMUstate", POINTER(c_void_p))
            p("fmi2SerializedFMUstateSize", c_void_p, POINTER(c_size_t))
            p("fmi2SerializeFMUstate", c_void_p, ctypes.c_char_p, c_size_t)
            p("fmi2DeSerializeFMUstate", ctypes.c_char_p, c_size_t, POINTER(c_void_p))
        else:
            self.lib.fmi3InstantiateModelExchange.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool,
                                                              c_void_p, fmi3Logger]
            self.lib.fmi3InstantiateModelExchange.restype = c_void_p
            self.lib.fmi3InstantiateCoSimulation.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool,
                                                             c_bool, POINTER(c_uint32), c_size_t, c_void_p,
                                                             fmi3Logger, fmi3IntermediateUpdate]
            self.lib.fmi3InstantiateCoSimulation.restype = c_void_p
            p("fmi3FreeInstance", restype=None)
            p("fmi3EnterInitializationMode", c_bool, c_double, c_double, c_bool, c_double)
            for name in ("fmi3ExitInitializationMode", "fmi3EnterContinuousTimeMode", "fmi3Reset", "fmi3Terminate"):
                p(name)
            p("fmi3GetFloat64", POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t)
            p("fmi3SetFloat64", POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t)
            p("fmi3SetFloat32", POINTER(c_uint32), c_size_t, POINTER(c_float), c_size_t)
            p("fmi3SetTime", c_double)
            p("fmi3SetContinuousStates", POINTER(c_double), c_size_t)
            p("fmi3GetContinuousStates", POINTER(c_double), c_size_t)
            p("fmi3GetContinuousStateDerivatives", POINTER(c_double), c_size_t)
            for name in ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative"):
                p(name, POINTER(c_uint32), c_size_t, POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t,
                  POINTER(c_double), c_size_t)
            p("fmi3SetIntervalDecimal", POINTER(c_uint32), c_size_t, POINTER(c_double))
            p("fmi3SetShiftDecimal", POINTER(c_uint32), c_size_t, POINTER(c_double))
            p("fmi3ActivateModelPartition", c_uint32, c_double)
            p("fmi3DoStep", c_double, c_double, c_bool, POINTER(c_bool), POINTER(c_bool), POINTER(c_bool),
              POINTER(c_double))
            p("fmi3GetFMUState", POINTER(c_void_p))
            p("fmi3SetFMUState", c_void_p)
            p("fmi3FreeFMUState", POINTER(c_void_p))
            p("fmi3SerializedFMUStateSize", c_void_p, POINTER(c_size_t))
            p("fmi3SerializeFMUState", c_void_p, ctypes.c_char_p, c_size_t)
            p("fmi3DeserializeFMUState", ctypes.c_char_p, c_size_t, POINTER(c_void_p))

    def __call__(self, name, *args):
        """Call ``fmi<version><name>`` on the current instance; the status."""
        return getattr(self.lib, f"fmi{self.version}{name}")(self.inst, *args)

    # ---- life cycle ----

    def new(self):
        self.free()
        self.log.clear()
        if self.version == 2:
            self.inst = self.lib.fmi2Instantiate(b"abuse", 1 if self.kind == "cs" else 0, self.token, self.uri,
                                                 byref(self._callbacks), 0, 0)
        elif self.kind == "me":
            self.inst = self.lib.fmi3InstantiateModelExchange(b"abuse", self.token, self.uri, False, False, None,
                                                              self._cb_logger)
        else:
            self.inst = self.lib.fmi3InstantiateCoSimulation(b"abuse", self.token, self.uri, False, False, False,
                                                             False, None, 0, None, self._cb_logger,
                                                             fmi3IntermediateUpdate())
        assert self.inst
        return self

    def free(self):
        if self.inst:
            self("FreeInstance")
            self.inst = None

    def enter_init(self, start=0.0):
        if self.version == 2:
            assert self("SetupExperiment", 0, 0.0, start, 0, 0.0) == OK
            assert self("EnterInitializationMode") == OK
        else:
            assert self("EnterInitializationMode", False, 0.0, start, False, 0.0) == OK

    def ready(self, start=0.0):
        """Initialized: ready to step (CS) or in continuous-time mode (ME)."""
        self.enter_init(start)
        assert self("ExitInitializationMode") == OK
        if self.kind == "me":
            assert self("EnterContinuousTimeMode") == OK
        return self

    def get(self, vrs):
        out = (c_double * len(vrs))()
        st = (self("GetReal", _vrs(vrs), len(vrs), out) if self.version == 2
              else self("GetFloat64", _vrs(vrs), len(vrs), out, len(vrs)))
        return st, list(out)

    def set(self, vrs, values):
        if self.version == 2:
            return self("SetReal", _vrs(vrs), len(vrs), _doubles(values))
        return self("SetFloat64", _vrs(vrs), len(vrs), _doubles(values), len(values))

    def step(self, t, h):
        if self.version == 2:
            return self("DoStep", t, h, 1), None
        last = c_double(math.nan)
        flags = [c_bool(), c_bool(), c_bool()]
        st = self("DoStep", t, h, True, *(byref(f) for f in flags), byref(last))
        return st, last.value

    def last_successful_time(self):
        t = c_double(math.nan)
        assert self("GetRealStatus", 2, byref(t)) == OK  # fmi2LastSuccessfulTime
        return t.value

    def normal_run(self):
        """A short valid run from initialization on: (statuses, numbers it produced)."""
        self.ready()
        statuses, values = [], []
        statuses.append(self.set([self.vr["tau[1]"]], [0.25]))
        if self.kind == "cs":
            t = 0.0
            for _ in range(3):
                st, _ = self.step(t, 0.01)
                statuses.append(st)
                t += 0.01
        else:
            statuses.append(self("SetTime", 0.01))
            statuses.append(self("SetContinuousStates", _doubles([0.31, -0.02]), 2))
            dx = (c_double * 2)()
            statuses.append(self("GetDerivatives" if self.version == 2 else "GetContinuousStateDerivatives", dx, 2))
            values += list(dx)
        st, ys = self.get(self.outputs)
        statuses.append(st)
        return statuses, values + ys

    def state_blob(self):
        name = "FMUstate" if self.version == 2 else "FMUState"
        state, size = c_void_p(), c_size_t()
        assert self(f"Get{name}", byref(state)) == OK
        assert self(f"Serialized{name}Size", state, byref(size)) == OK
        buf = ctypes.create_string_buffer(size.value)
        assert self(f"Serialize{name}", state, buf, size) == OK
        return state, buf.raw


@pytest.fixture(scope="module")
def toy_fmus():
    from reference import toy_pendulum_model

    model = toy_pendulum_model()
    return {(v, k): build_fmu(model, v, k) for v, k in VARIANTS}


@pytest.fixture(scope="module")
def loaded(toy_fmus, tmp_path_factory):
    """``{(version, kind): Fmu}``, each binary loaded once."""
    out = {(v, k): Fmu(toy_fmus[(v, k)], v, k, tmp_path_factory.mktemp(f"fmi{v}_{k}")) for v, k in VARIANTS}
    yield out
    for f in out.values():
        f.free()


@pytest.fixture(params=VARIANTS, ids=[f"fmi{v}-{k}" for v, k in VARIANTS])
def fmu(request, loaded):
    return loaded[request.param]


# ---- the abusive calls: (FMI function, what it does with the bad value); each starts on a new instance ----

def _setup(arg):
    def call(f, bad):
        f.new()
        values = {"tolerance": 1e-6, "startTime": 0.0, "stopTime": 1.0, arg: bad}
        if f.version == 2:
            return f("SetupExperiment", 1, values["tolerance"], values["startTime"], 1, values["stopTime"])
        return f("EnterInitializationMode", True, values["tolerance"], values["startTime"], True, values["stopTime"])
    return call


def _set_real(var, stage):
    def call(f, bad):
        f.new()
        if stage == "init":
            f.enter_init()
        elif stage == "ready":
            f.ready()
        return f.set([next(vr for n, vr in f.vr.items() if n.startswith(var))], [bad])
    return call


def _set_time(f, bad):
    f.new().ready()
    return f("SetTime", bad)


def _set_states(f, bad):
    f.new().ready()
    return f("SetContinuousStates", _doubles([0.3, bad]), 2)


def _do_step(which):
    def call(f, bad):
        f.new().ready()
        st, _ = f.step(0.0, 0.01)
        assert st == OK
        args = {"currentCommunicationPoint": (bad, 0.01), "communicationStepSize": (0.01, bad)}[which]
        st, last = f.step(*args)
        # where the FMU reports how far it got, it is where the previous step ended
        if f.version == 3:
            assert last == 0.01
        else:
            assert f.last_successful_time() == 0.01
        return st
    return call


def _directional(name):
    def call(f, bad):
        f.new().ready()
        unknown, known = _vrs([f.vr["der(q[1])"]]), _vrs([f.vr["q[1]"]])
        out = (c_double * 1)()
        if f.version == 2:
            return f("GetDirectionalDerivative", unknown, 1, known, 1, _doubles([bad]), out)
        return f(name, unknown, 1, known, 1, _doubles([bad]), 1, out, 1)
    return call


def _input_derivatives(f, bad):
    f.new().ready()
    return f("SetRealInputDerivatives", _vrs([f.vr["tau[1]"]]), 1, (c_int * 1)(1), _doubles([bad]))


def _float32(f, bad):
    f.new().ready()
    return f("SetFloat32", _vrs([f.vr["tau[1]"]]), 1, (c_float * 1)(bad), 1)


def _decimal(name):
    def call(f, bad):
        f.new().ready()
        return f(name, _vrs([f.vr["tau[1]"]]), 1, _doubles([bad]))
    return call


def _activate(f, bad):
    f.new().ready()
    return f("ActivateModelPartition", 0, bad)


# function name (without the fmi2/fmi3 prefix), argument -> (versions, kinds, call)
ABUSE = {
    ("SetupExperiment", "tolerance"): ({2}, {"me", "cs"}, _setup("tolerance")),
    ("SetupExperiment", "startTime"): ({2}, {"me", "cs"}, _setup("startTime")),
    ("SetupExperiment", "stopTime"): ({2}, {"me", "cs"}, _setup("stopTime")),
    ("EnterInitializationMode", "tolerance"): ({3}, {"me", "cs"}, _setup("tolerance")),
    ("EnterInitializationMode", "startTime"): ({3}, {"me", "cs"}, _setup("startTime")),
    ("EnterInitializationMode", "stopTime"): ({3}, {"me", "cs"}, _setup("stopTime")),
    ("SetReal", "value"): ({2}, {"me", "cs"}, _set_real("tau[1]", "ready")),
    ("SetReal", "value:parameter"): ({2}, {"me", "cs"}, _set_real("g", "init")),
    ("SetReal", "value:state-start"): ({2}, {"me", "cs"}, _set_real("q[1]", "new")),
    ("SetReal", "value:solver-setting"): ({2}, {"cs"}, _set_real("solver.", "new")),
    ("SetFloat64", "values"): ({3}, {"me", "cs"}, _set_real("tau[1]", "ready")),
    ("SetFloat64", "values:parameter"): ({3}, {"me", "cs"}, _set_real("g", "init")),
    ("SetFloat64", "values:state-start"): ({3}, {"me", "cs"}, _set_real("q[1]", "new")),
    ("SetFloat64", "values:solver-setting"): ({3}, {"cs"}, _set_real("solver.", "new")),
    ("SetFloat32", "values"): ({3}, {"me", "cs"}, _float32),
    ("SetTime", "time"): ({2, 3}, {"me"}, _set_time),
    ("SetContinuousStates", "x"): ({2}, {"me"}, _set_states),
    ("SetContinuousStates", "continuousStates"): ({3}, {"me"}, _set_states),
    ("DoStep", "currentCommunicationPoint"): ({2, 3}, {"cs"}, _do_step("currentCommunicationPoint")),
    ("DoStep", "communicationStepSize"): ({2, 3}, {"cs"}, _do_step("communicationStepSize")),
    ("GetDirectionalDerivative", "dvKnown"): ({2}, {"me", "cs"}, _directional("GetDirectionalDerivative")),
    ("GetDirectionalDerivative", "seed"): ({3}, {"me", "cs"}, _directional("GetDirectionalDerivative")),
    ("GetAdjointDerivative", "seed"): ({3}, {"me", "cs"}, _directional("GetAdjointDerivative")),
    ("SetRealInputDerivatives", "value"): ({2}, {"cs"}, _input_derivatives),
    ("SetIntervalDecimal", "intervals"): ({3}, {"me", "cs"}, _decimal("SetIntervalDecimal")),
    ("SetShiftDecimal", "shifts"): ({3}, {"me", "cs"}, _decimal("SetShiftDecimal")),
    ("ActivateModelPartition", "activationTime"): ({3}, {"me", "cs"}, _activate),
}


def _real_input_arguments(version: int) -> set[tuple[str, str]]:
    """``(function, argument)`` for each real argument the importer passes in, from the FMI headers."""
    types = ("fmi2Real",) if version == 2 else ("fmi3Float64", "fmi3Float32")
    text = (fmi_headers_dir() / f"fmi{version}FunctionTypes.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    found = set()
    for m in re.finditer(rf"typedef\s+fmi{version}Status\s+fmi{version}(\w+)TYPE\s*\((.*?)\)\s*;", text, re.S):
        for param in m.group(2).split(","):
            toks = param.replace("[]", " [] ").replace("*", " * ").split()
            if any(t in types for t in toks) and (("[]" not in toks and "*" not in toks) or toks[0] == "const"):
                found.add((m.group(1), [t for t in toks if t not in ("[]", "*")][-1]))
    return found


@pytest.mark.parametrize("version", [2, 3])
def test_every_real_argument_of_the_fmi_api_is_abused(version):
    covered = {(fn, arg.split(":")[0]) for (fn, arg), (vs, _, _) in ABUSE.items() if version in vs}
    in_headers = _real_input_arguments(version)
    assert len(in_headers) >= 7
    assert in_headers == covered


CASES = [((v, k), key) for key, (vs, ks, _) in ABUSE.items() for v, k in VARIANTS if v in vs and k in ks]


@pytest.mark.parametrize("variant,key", CASES, ids=[f"fmi{v}{fn}-{k}-{arg}" for (v, k), (fn, arg) in CASES])
def test_nonfinite_argument_gives_error_and_the_instance_survives(loaded, variant, key):
    fmu = loaded[variant]
    call = ABUSE[key][2]
    fmu.new()
    want = fmu.normal_run()  # the reference: what a new instance computes
    assert all(st == OK for st in want[0]) and all(np.isfinite(want[1]))
    for bad in BAD:
        status = call(fmu, bad)
        assert status >= ERROR, f"fmi{fmu.version}{key[0]}({key[1]}={bad}) returned {status}"
        errors = [msg for st, msg in fmu.log if st >= ERROR]
        assert errors, f"fmi{fmu.version}{key[0]}({key[1]}={bad}) logged no error"
        # the instance answers later calls (with an error where it is in the error state) ...
        assert call(fmu, bad) >= ERROR
        fmu.get([0])
        fmu.set([fmu.vr["tau[1]"]], [0.1])
        if fmu.kind == "me":
            fmu("SetTime", 0.5)
        else:
            fmu.step(0.0, 0.01)
        # ... and after a reset it computes what a fresh instance does, to the bit
        assert fmu("Reset") == OK
        assert fmu.normal_run() == want


@pytest.mark.parametrize("bad", BAD)
def test_undefined_tolerance_and_stop_time_are_ignored(fmu, bad):
    """Arguments flagged as not defined carry no value: whatever they hold, the call succeeds."""
    fmu.new()
    if fmu.version == 2:
        assert fmu("SetupExperiment", 0, bad, 0.0, 0, bad) == OK
        assert fmu("EnterInitializationMode") == OK
    else:
        assert fmu("EnterInitializationMode", False, bad, 0.0, False, bad) == OK
    assert fmu("ExitInitializationMode") == OK


def _with(blob: bytes, value: float, bad: float) -> bytes:
    """`blob` with the first double equal to `value` replaced by `bad`.

    The time and the states lead the state's layout (derivatives and outputs,
    which may repeat a state's value, come after them).
    """
    mark = struct.pack("<d", value)
    assert mark in blob
    return blob.replace(mark, struct.pack("<d", bad), 1)


@pytest.mark.parametrize("what", ["time", "state"])
def test_state_with_nonfinite_values_is_refused(fmu, what):
    """A serialized state (or an FMU state edited in memory) holding NaN or inf is not restored."""
    name = "FMUstate" if fmu.version == 2 else "FMUState"
    deserialize = "DeSerializeFMUstate" if fmu.version == 2 else "DeserializeFMUState"
    marker = 0.4375 if what == "time" else 0.3125  # exact in binary, and no other field's value
    fmu.new()
    if what == "state":
        assert fmu.set([fmu.vr["q[1]"]], [marker]) == OK
    fmu.ready(start=marker if what == "time" else 0.0)
    state, blob = fmu.state_blob()
    good = c_void_p()
    assert fmu(deserialize, blob, len(blob), byref(good)) == OK  # the unchanged state is accepted
    assert fmu(f"Set{name}", good) == OK
    assert fmu(f"Free{name}", byref(good)) == OK
    for bad in BAD:
        forged = _with(blob, marker, bad)
        out = c_void_p()
        assert fmu(deserialize, forged, len(forged), byref(out)) >= ERROR
        assert not out.value  # nothing allocated for the caller
        # the same edit made to an FMU state in memory
        ctypes.memmove(state.value, forged, len(forged))
        assert fmu(f"Set{name}", state) >= ERROR
        ctypes.memmove(state.value, blob, len(blob))
        assert fmu(f"Set{name}", state) == OK
    assert fmu(f"Free{name}", byref(state)) == OK
    st, ys = fmu.get(fmu.outputs)
    assert st == OK and all(np.isfinite(ys))


@pytest.mark.parametrize("version", [2, 3])
def test_step_ending_beyond_the_largest_double_is_refused(loaded, version):
    fmu = loaded[(version, "cs")]
    fmu.new().ready(start=1e308)
    st, _ = fmu.step(1e308, 1e308)
    assert st >= ERROR and any("not finite" in msg for _, msg in fmu.log)
