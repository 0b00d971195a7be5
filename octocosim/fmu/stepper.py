"""A thin, fast co-simulation stepper over a co-simulation FMU (FMI 2.0 or 3.0).

fmpy's high-level calls (``fmu.setReal``/``doStep``/``getReal``) convert
Python lists to ctypes arrays and check every status in Python on each call,
which costs tens of microseconds per step.  :class:`FmuStepper` loads the
FMU with fmpy once, then calls the raw exported functions with preallocated
ctypes buffers that share memory with numpy arrays, so one step is three
foreign calls: set inputs, ``DoStep``, get outputs.
"""

from __future__ import annotations

import ctypes
import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import FMUError

__all__ = ["FmuStepper"]

_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


class FmuStepper:
    """Step one co-simulation FMU from Python with minimal per-call overhead.

    Parameters
    ----------
    fmu : path
        A co-simulation FMU (FMI 2.0 or 3.0).
    inputs, outputs : list of str
        Variable names set before each step (from :attr:`u`) and read after it
        (into :attr:`y`).
    start_values : dict, optional
        Start values (parameters, initial states, inputs) set before
        initialization.
    start_time : float
        Time of the first communication point.
    name : str
        Instance name used in log messages.

    Attributes
    ----------
    u : numpy.ndarray
        Input values, written into the FMU by :meth:`step`; assign with
        ``stepper.u[:] = ...`` (the array shares memory with the C buffer).
    y : numpy.ndarray
        Output values after the last step (same memory as the C buffer).
    time : float
        Current communication point.
    log : list of str
        Messages the FMU logged.

    Examples
    --------
    >>> import casadi as ca
    >>> from octocosim.model import OdeModel, Variable
    >>> from octocosim.fmu import build_fmu
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    >>> m = OdeModel("decay", [Variable("x", 1.0)], [Variable("u")], [Variable("k", 2.0)],
    ...              [Variable("y")], ca.Function("rhs", [x, u, p], [-p * x + u]),
    ...              ca.Function("out", [x, u, p], [x]))
    >>> with FmuStepper(build_fmu(m, 2, "cs"), ["u"], ["y"], {"k": 1.0}) as s:
    ...     for _ in range(100):
    ...         y = s.step(0.01)
    ...     print(round(float(y[0]), 6), round(s.time, 9))
    0.367879 1.0
    """

    def __init__(self, fmu, inputs: list[str], outputs: list[str], start_values: dict | None = None,
                 start_time: float = 0.0, name: str = "instance"):
        from fmpy import extract, read_model_description

        self.log: list[str] = []
        self._unzip = extract(str(fmu))
        try:
            md = read_model_description(self._unzip, validate=False)
            if md.coSimulation is None:
                raise FMUError(f"{fmu}: not a co-simulation FMU")
            self._vars = {v.name: v for v in md.modelVariables}
            missing = [n for n in list(inputs) + list(outputs) + list(start_values or {}) if n not in self._vars]
            if missing:
                raise FMUError(f"{Path(fmu).name}: no variables named {missing}")
            self.version = int(md.fmiVersion[0])
            kw = dict(guid=md.guid, unzipDirectory=self._unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
            if self.version == 2:
                self._open2(kw)
            else:
                self._open3(kw)
        except BaseException:
            shutil.rmtree(self._unzip, ignore_errors=True)
            raise
        self._vr_in = self._vr_array(inputs)
        self._vr_out = self._vr_array(outputs)
        self._buf_in = (ctypes.c_double * max(len(inputs), 1))()
        self._buf_out = (ctypes.c_double * max(len(outputs), 1))()
        self.u = np.frombuffer(self._buf_in, dtype=np.float64)[:len(inputs)]
        self.y = np.frombuffer(self._buf_out, dtype=np.float64)[:len(outputs)]
        self._n_in, self._n_out = len(inputs), len(outputs)
        self.time = float(start_time)
        self._initialize(start_values or {}, start_time)
        self.u[:] = [float(self._vars[n].start or 0.0) for n in inputs]
        self._get(self._vr_out, self._buf_out, self._n_out)

    # -- loading -------------------------------------------------------------------------
    def _logger(self, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.log.append(f"[{_LABELS[status] if 0 <= status < 6 else status}] {text}")

    def _open2(self, kw):
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        self._fmu = FMU2Slave(**kw)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._logger(st, cat, msg))
        self._fmu.instantiate(callbacks=cb)
        self._callbacks = cb  # keep the callback alive as long as the instance
        dll, comp = self._fmu.dll, self._fmu.component
        self._comp = ctypes.c_void_p(comp)
        self._set_real = dll.fmi2SetReal
        self._get_real = dll.fmi2GetReal
        self._do_step = dll.fmi2DoStep
        for f in (self._set_real, self._get_real):
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                          ctypes.POINTER(ctypes.c_double)]
            f.restype = ctypes.c_int
        self._do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        self._do_step.restype = ctypes.c_int

    def _open3(self, kw):
        from fmpy.fmi3 import FMU3Slave

        self._fmu = FMU3Slave(**kw)
        self._fmu.instantiate(logMessage=lambda env, st, cat, msg: self._logger(st, cat, msg))
        dll = self._fmu.dll
        self._comp = ctypes.c_void_p(self._fmu.component)
        self._set_real = dll.fmi3SetFloat64
        self._get_real = dll.fmi3GetFloat64
        self._do_step = dll.fmi3DoStep
        for f in (self._set_real, self._get_real):
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                          ctypes.POINTER(ctypes.c_double), ctypes.c_size_t]
            f.restype = ctypes.c_int
        b = ctypes.POINTER(ctypes.c_bool)
        self._do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool, b, b, b,
                                  ctypes.POINTER(ctypes.c_double)]
        self._do_step.restype = ctypes.c_int
        self._flags = [ctypes.c_bool() for _ in range(3)]
        self._last = ctypes.c_double()
        self._flag_refs = [ctypes.byref(f) for f in self._flags] + [ctypes.byref(self._last)]

    def _vr_array(self, names):
        arr = (ctypes.c_uint * max(len(names), 1))()
        for i, n in enumerate(names):
            arr[i] = self._vars[n].valueReference
        return arr

    def _check(self, status, what):
        if status > 1:
            tail = "; ".join(self.log[-3:]) or "no log message"
            raise FMUError(f"{what} returned {_LABELS[status] if status < 6 else status}: {tail}")

    def _set(self, vrs, buf, n):
        if self.version == 2:
            return self._check(self._set_real(self._comp, vrs, n, buf), "SetReal")
        return self._check(self._set_real(self._comp, vrs, n, buf, n), "SetFloat64")

    def _get(self, vrs, buf, n):
        if self.version == 2:
            return self._check(self._get_real(self._comp, vrs, n, buf), "GetReal")
        return self._check(self._get_real(self._comp, vrs, n, buf, n), "GetFloat64")

    def _initialize(self, start_values, start_time):
        names = list(start_values)
        if names:
            vrs = self._vr_array(names)
            vals = (ctypes.c_double * len(names))(*[float(start_values[n]) for n in names])
            self._set(vrs, vals, len(names))
        try:
            if self.version == 2:
                self._fmu.setupExperiment(startTime=start_time)
                self._fmu.enterInitializationMode()
                self._fmu.exitInitializationMode()
            else:
                self._fmu.enterInitializationMode(startTime=start_time)
                self._fmu.exitInitializationMode()
        except Exception as e:
            raise FMUError(f"initialization failed: {e}; {'; '.join(self.log[-3:])}") from None

    # -- stepping ------------------------------------------------------------------------
    def step(self, h: float) -> np.ndarray:
        """Set :attr:`u`, advance by `h`, read the outputs into :attr:`y` and return it."""
        comp = self._comp
        if self.version == 2:
            if self._set_real(comp, self._vr_in, self._n_in, self._buf_in) > 1:
                self._check(3, "SetReal")
            st = self._do_step(comp, self.time, h, 1)
        else:
            if self._set_real(comp, self._vr_in, self._n_in, self._buf_in, self._n_in) > 1:
                self._check(3, "SetFloat64")
            st = self._do_step(comp, self.time, h, True, *self._flag_refs)
        if st > 1:
            self._check(st, "DoStep")
        self.time += h
        self._get(self._vr_out, self._buf_out, self._n_out)
        return self.y

    def get(self, names: list[str]) -> np.ndarray:
        """Current values of the real variables `names`."""
        vrs = self._vr_array(names)
        buf = (ctypes.c_double * max(len(names), 1))()
        self._get(vrs, buf, len(names))
        return np.array(buf[:len(names)])

    def get_state(self):
        """Save the FMU state (with the time); pass the result to :meth:`set_state`."""
        return (self._fmu.getFMUState() if self.version == 3 else self._fmu.getFMUstate()), self.time

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`; the next step repeats bit for bit."""
        handle, t = state
        if self.version == 3:
            self._fmu.setFMUState(handle)
        else:
            self._fmu.setFMUstate(handle)
        self.time = t

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`."""
        if self.version == 3:
            self._fmu.freeFMUState(state[0])
        else:
            self._fmu.freeFMUstate(state[0])

    def close(self) -> None:
        """Terminate and free the instance and remove the unpacked FMU."""
        if getattr(self, "_fmu", None) is not None:
            try:
                self._fmu.terminate()
            except Exception:
                pass
            self._fmu.freeInstance()
            self._fmu = None
        if os.path.isdir(self._unzip):
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> "FmuStepper":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
