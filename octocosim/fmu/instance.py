"""One instantiated FMU, called through its own shared library with preallocated buffers.

fmpy's Python wrappers cost several microseconds per call, and a
co-simulation master makes several calls per 1 ms step, so
:class:`FMUInstance` calls the FMU's exported C functions directly: the
value references and the numpy buffers for inputs and outputs are set up
once, and a step is one foreign call per FMI function.  fmpy is used only
to read ``modelDescription.xml``, to extract the archive and to load and
instantiate the library.

The FMI versions differ only in the signatures of their functions; each
version has one call table (:class:`Fmi2Calls`, :class:`Fmi3Calls`) and the
instance holds the one for its FMU, so no method branches on the version.
Every status is checked: a status worse than Warning raises
:class:`~octocosim.errors.FMUError` naming the instance, the call, the time
and the FMU's last log message, and a non-finite output names the variable.
"""

from __future__ import annotations

import ctypes
import functools
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import FMUError

__all__ = ["FMUInstance", "Fmi2Calls", "Fmi3Calls", "STATUS_NAMES"]

#: FMI status codes (shared by FMI 2.0 and 3.0) by name.
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class _Calls:
    """What both call tables share: the loaded fmpy object, its library and component."""

    version = 0

    def __init__(self, fmu):
        self.fmu = fmu
        self.dll = fmu.dll
        self.c = fmu.component


class Fmi2Calls(_Calls):
    """The FMI 2.0 functions an :class:`FMUInstance` calls, with their 2.0 signatures."""

    version = 2

    @staticmethod
    def instantiate(md, kind: str, unzipdir: str, label: str, on_log):
        """Load the FMU's library and instantiate it (logging off; `on_log` still receives messages).

        Parameters
        ----------
        md : fmpy.model_description.ModelDescription
            The FMU's model description.
        kind : {'cs', 'me'}
            Co-simulation or model exchange.
        unzipdir : str
            Directory the FMU archive was extracted into.
        label : str
            Instance name.
        on_log : callable
            Called as ``on_log(status, message)`` for each message the FMU logs.

        Returns
        -------
        Fmi2Calls
            The call table of the new instance.
        """
        from fmpy import fmi2
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        cls = fmi2.FMU2Slave if kind == "cs" else fmi2.FMU2Model
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName=label)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: on_log(st, msg))
        fmu.instantiate(loggingOn=False, callbacks=cb)
        calls = Fmi2Calls(fmu)
        calls.keep = cb  # the callback must live as long as the instance
        return calls

    def initialize(self, t0: float, set_start, model_exchange: bool) -> None:
        """Initialise at `t0`: `set_start` sets the start values, then initialisation mode is entered and left.

        Parameters
        ----------
        t0 : float
            Start time, s.
        set_start : callable
            Sets the start values when called with no arguments.
        model_exchange : bool
            Also settle the discrete states and enter continuous-time mode.
        """
        from fmpy.fmi2 import fmi2EventInfo, fmi2True

        self.fmu.setupExperiment(startTime=t0)
        set_start()
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        if model_exchange:
            info = fmi2EventInfo()
            info.newDiscreteStatesNeeded = fmi2True
            while info.newDiscreteStatesNeeded == fmi2True:
                self.fmu.fmi2NewDiscreteStates(self.c, ctypes.byref(info))
            self.fmu.enterContinuousTimeMode()

    def setter(self, vr, n: int, values):
        """A zero-argument call that sets the reals `values` (n) at `vr`; returns the status.

        Parameters
        ----------
        vr : ctypes array of c_uint
            Value references.
        n : int
            Number of values.
        values : ctypes pointer or array of c_double
            The values, read again at every call.
        """
        return functools.partial(self.dll.fmi2SetReal, self.c, vr, n, values)

    def getter(self, vr, n: int, values):
        """A zero-argument call that reads the reals at `vr` into `values`; returns the status.

        Parameters
        ----------
        vr : ctypes array of c_uint
            Value references.
        n : int
            Number of values.
        values : ctypes pointer or array of c_double
            Where the values go, at every call.
        """
        return functools.partial(self.dll.fmi2GetReal, self.c, vr, n, values)

    def do_step(self, t: float, h: float) -> int:
        """Co-simulation: one step from `t`; returns the status.

        Parameters
        ----------
        t : float
            Current communication point, s.
        h : float
            Communication step, s.
        """
        return self.dll.fmi2DoStep(self.c, t, h, 1)

    def reset(self) -> int:
        """Reset the instance to its state after instantiation; returns the status."""
        return self.dll.fmi2Reset(self.c)

    def set_time(self, t: float) -> int:
        """Model exchange: set the time; returns the status.

        Parameters
        ----------
        t : float
            Time, s.
        """
        return self.dll.fmi2SetTime(self.c, t)

    def get_continuous_states(self, x, n: int) -> int:
        """Model exchange: read the continuous states into `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi2GetContinuousStates(self.c, x, n)

    def set_continuous_states(self, x, n: int) -> int:
        """Model exchange: set the continuous states from `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi2SetContinuousStates(self.c, x, n)

    def get_derivatives(self, dx, n: int) -> int:
        """Model exchange: read the state derivatives into `dx`; returns the status.

        Parameters
        ----------
        dx : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi2GetDerivatives(self.c, dx, n)

    def get_state(self):
        """A copy of the FMU's state, made by the FMU; fmpy raises if the call fails."""
        return self.fmu.getFMUstate()

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : object
            The FMU state handle.
        """
        self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`.

        Parameters
        ----------
        state : object
            The FMU state handle.
        """
        self.fmu.freeFMUstate(state)


class Fmi3Calls(_Calls):
    """The FMI 3.0 functions an :class:`FMUInstance` calls, with their 3.0 signatures."""

    version = 3

    @staticmethod
    def instantiate(md, kind: str, unzipdir: str, label: str, on_log):
        """Load the FMU's library and instantiate it (logging off; `on_log` still receives messages).

        Parameters
        ----------
        md : fmpy.model_description.ModelDescription
            The FMU's model description.
        kind : {'cs', 'me'}
            Co-simulation or model exchange.
        unzipdir : str
            Directory the FMU archive was extracted into.
        label : str
            Instance name.
        on_log : callable
            Called as ``on_log(status, message)`` for each message the FMU logs.

        Returns
        -------
        Fmi3Calls
            The call table of the new instance.
        """
        from fmpy import fmi3

        cls = fmi3.FMU3Slave if kind == "cs" else fmi3.FMU3Model
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName=label)
        keep = lambda env, st, cat, msg: on_log(st, msg)  # noqa: E731  (must live as long as the instance)
        fmu.instantiate(loggingOn=False, logMessage=keep)
        calls = Fmi3Calls(fmu)
        calls.keep = keep
        calls._flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
        calls._flag_refs = [ctypes.byref(f) for f in calls._flags]
        return calls

    def initialize(self, t0: float, set_start, model_exchange: bool) -> None:
        """Initialise at `t0`: `set_start` sets the start values, then initialisation mode is entered and left.

        Parameters
        ----------
        t0 : float
            Start time, s.
        set_start : callable
            Sets the start values when called with no arguments.
        model_exchange : bool
            Also settle the discrete states and enter continuous-time mode.
        """
        set_start()
        self.fmu.enterInitializationMode(startTime=t0)
        self.fmu.exitInitializationMode()
        if model_exchange:
            self.fmu.updateDiscreteStates()
            self.fmu.enterContinuousTimeMode()

    def setter(self, vr, n: int, values):
        """A zero-argument call that sets the float64s `values` (n) at `vr`; returns the status.

        Parameters
        ----------
        vr : ctypes array of c_uint
            Value references.
        n : int
            Number of values.
        values : ctypes pointer or array of c_double
            The values, read again at every call.
        """
        return functools.partial(self.dll.fmi3SetFloat64, self.c, vr, n, values, n)

    def getter(self, vr, n: int, values):
        """A zero-argument call that reads the float64s at `vr` into `values`; returns the status.

        Parameters
        ----------
        vr : ctypes array of c_uint
            Value references.
        n : int
            Number of values.
        values : ctypes pointer or array of c_double
            Where the values go, at every call.
        """
        return functools.partial(self.dll.fmi3GetFloat64, self.c, vr, n, values, n)

    def do_step(self, t: float, h: float) -> int:
        """Co-simulation: one step from `t`; returns the status.

        Parameters
        ----------
        t : float
            Current communication point, s.
        h : float
            Communication step, s.
        """
        return self.dll.fmi3DoStep(self.c, t, h, True, *self._flag_refs)

    def reset(self) -> int:
        """Reset the instance to its state after instantiation; returns the status."""
        return self.dll.fmi3Reset(self.c)

    def set_time(self, t: float) -> int:
        """Model exchange: set the time; returns the status.

        Parameters
        ----------
        t : float
            Time, s.
        """
        return self.dll.fmi3SetTime(self.c, t)

    def get_continuous_states(self, x, n: int) -> int:
        """Model exchange: read the continuous states into `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi3GetContinuousStates(self.c, x, n)

    def set_continuous_states(self, x, n: int) -> int:
        """Model exchange: set the continuous states from `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi3SetContinuousStates(self.c, x, n)

    def get_derivatives(self, dx, n: int) -> int:
        """Model exchange: read the state derivatives into `dx`; returns the status.

        Parameters
        ----------
        dx : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi3GetContinuousStateDerivatives(self.c, dx, n)

    def get_state(self):
        """A copy of the FMU's state, made by the FMU; fmpy raises if the call fails."""
        return self.fmu.getFMUState()

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : object
            The FMU state handle.
        """
        self.fmu.setFMUState(state)

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`.

        Parameters
        ----------
        state : object
            The FMU state handle.
        """
        self.fmu.freeFMUState(state)


_CALLS = {2: Fmi2Calls, 3: Fmi3Calls}


class FMUInstance:
    """One instantiated FMU (FMI 2.0 or 3.0, co-simulation or model exchange).

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    kind : {'cs', 'me'}
        Co-simulation or model exchange.
    start_values : dict
        Name to value, applied before initialisation (parameters, initial states).
    inputs, outputs : list of str
        Names of the variables written and read every step, in the order
        of :attr:`inputs` and :attr:`outputs`.
    instance_name : str, optional
        Name in messages (default the model name).
    start_time : float
        Time of initialisation.
    check_inputs : bool
        Refuse non-finite inputs before they reach the FMU, naming them.

    Attributes
    ----------
    inputs, outputs : numpy.ndarray
        The buffers the FMU's inputs are sent from and its outputs read into.
    t : float
        The instance's current time.
    log : list of str
        The last messages the FMU logged.
    """

    def __init__(self, path, kind: str, start_values: dict, inputs: list[str], outputs: list[str],
                 instance_name: str | None = None, start_time: float = 0.0, check_inputs: bool = True):
        from fmpy import extract, read_model_description

        self.path = Path(path)
        self.kind = kind
        self.check_inputs = check_inputs
        self.md = read_model_description(str(self.path))
        self.fmi = int(self.md.fmiVersion[0])
        self.label = instance_name or self.md.modelName
        if (self.md.coSimulation if kind == "cs" else self.md.modelExchange) is None:
            what = "co-simulation" if kind == "cs" else "model exchange"
            raise FMUError(f"{self.label}: {self.path.name} is not a {what} FMU")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        for name in list(inputs) + list(outputs) + list(start_values):
            if name not in self.vr:
                raise FMUError(f"{self.label}: FMU {self.path.name} has no variable named {name!r}")
        self.input_names = list(inputs)
        self.output_names = list(outputs)
        self.inputs = np.zeros(len(inputs))
        self.outputs = np.zeros(len(outputs))
        starts = {v.name: v.start for v in self.md.modelVariables}
        self.inputs[:] = [float(starts[n]) if starts[n] is not None else 0.0 for n in inputs]
        self.log: list[str] = []
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="octocosim-fmu-"))
        self.calls = _CALLS[self.fmi].instantiate(self.md, kind, self._unzipdir, self.label, self._logged)
        self._in_vr = (ctypes.c_uint * len(inputs))(*[self.vr[n] for n in inputs])
        self._out_vr = (ctypes.c_uint * len(outputs))(*[self.vr[n] for n in outputs])
        self._write = self.calls.setter(self._in_vr, len(inputs), self.inputs.ctypes.data_as(_DOUBLE_P))
        self._read = self.calls.getter(self._out_vr, len(outputs), self.outputs.ctypes.data_as(_DOUBLE_P))
        self.t = float(start_time)
        self.initialize(start_values, start_time)

    # -- set-up ---------------------------------------------------------------
    def _logged(self, status: int, message) -> None:
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.log = self.log[-19:] + [f"[{STATUS_NAMES.get(status, status)}] {text}"]

    @property
    def dll(self):
        """The FMU's loaded shared library (ctypes), for calls the instance does not wrap."""
        return self.calls.dll

    @property
    def component(self):
        """The FMU's instance handle, the first argument of every FMI function."""
        return self.calls.c

    def initialize(self, start_values: dict, t0: float = 0.0) -> None:
        """Set start values, then enter and leave initialisation mode at `t0`.

        Parameters
        ----------
        start_values : dict
            Name to value.
        t0 : float
            Start time.
        """
        self.t = float(t0)
        try:
            self.calls.initialize(t0, lambda: self.set_values(start_values), self.kind == "me")
        except Exception as e:  # fmpy raises its own FMICallException
            said = f" (the FMU says: {self.log[-1]})" if self.log else ""
            raise FMUError(f"{self.label}: initialisation failed at t={t0:g} s: {e}{said}") from None
        self.read_outputs()

    def set_values(self, values: dict) -> None:
        """Set real variables by name (parameters, start values, inputs).

        Parameters
        ----------
        values : dict
            Variable name to value.
        """
        if not values:
            return
        names = list(values)
        vr = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
        val = (ctypes.c_double * len(names))(*[float(values[n]) for n in names])
        self.check(self.calls.setter(vr, len(names), val)(), "set start values")

    def get_values(self, names: list[str]) -> np.ndarray:
        """Current values of the real variables `names`.

        Parameters
        ----------
        names : list of str
            Variable names.
        """
        vr = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
        val = (ctypes.c_double * len(names))()
        self.check(self.calls.getter(vr, len(names), val)(), "get values")
        return np.array(val[:])

    def reset(self, start_values: dict, t0: float) -> None:
        """Reset the instance and initialise it again with new start values at `t0`.

        Parameters
        ----------
        start_values : dict
            Name to value, as for :meth:`initialize`.
        t0 : float
            Start time, s.
        """
        self.check(self.calls.reset(), "reset")
        self.initialize(start_values, t0)

    # -- every step -------------------------------------------------------------
    def check(self, status: int, what: str) -> None:
        """Raise :class:`FMUError` for a status worse than Warning, with the FMU's last message.

        Parameters
        ----------
        status : int
            An FMI status (see :data:`STATUS_NAMES`).
        what : str
            The call, for the message.
        """
        if status > 1:
            said = f" (the FMU says: {self.log[-1]})" if self.log else ""
            raise FMUError(f"{self.label}: {what} returned {STATUS_NAMES.get(status, status)} "
                           f"at t={self.t:.4f} s{said}")

    def write_inputs(self) -> None:
        """Send :attr:`inputs` to the FMU; a non-finite input is refused, naming it."""
        if len(self.inputs):
            # One dot product is cheaper than isfinite().all(); NaN and inf survive it (a huge but
            # finite value may overflow it, hence the exact check behind).
            if (self.check_inputs and not math.isfinite(self.inputs.dot(self.inputs))
                    and not np.isfinite(self.inputs).all()):
                k = int(np.flatnonzero(~np.isfinite(self.inputs))[0])
                raise FMUError(f"{self.label}: input {self.input_names[k]} is {self.inputs[k]} at t={self.t:.4f} s")
            st = self._write()
            if st > 1:
                self.check(st, "setting inputs")

    def read_outputs(self) -> None:
        """Read the FMU's outputs into :attr:`outputs`; a non-finite output stops, naming it."""
        st = self._read()
        if st > 1:
            self.check(st, "getting outputs")
        if not math.isfinite(self.outputs.dot(self.outputs)) and not np.isfinite(self.outputs).all():
            k = int(np.flatnonzero(~np.isfinite(self.outputs))[0])
            raise FMUError(f"{self.label}: output {self.output_names[k]} is {self.outputs[k]} at t={self.t:.4f} s")

    def do_step(self, h: float) -> None:
        """Advance a co-simulation FMU by `h` and read its outputs.

        Parameters
        ----------
        h : float
            Communication step, s.
        """
        st = self.calls.do_step(self.t, h)
        if st > 1:
            self.check(st, f"doStep({self.t:.4f}, {h:g})")
        self.t += h
        self.read_outputs()

    # -- model exchange ---------------------------------------------------------
    def _pointer(self, array: np.ndarray):
        # Model exchange calls these many times per step on the same few buffers.
        cache = self.__dict__.setdefault("_pointers", {})
        hit = cache.get(id(array))
        if hit is None or hit[0] is not array:
            hit = cache[id(array)] = (array, array.ctypes.data_as(_DOUBLE_P))
        return hit[1]

    def set_time(self, t: float) -> None:
        """Model exchange: set the instance's time.

        Parameters
        ----------
        t : float
            Time, s.
        """
        self.t = t
        self.check(self.calls.set_time(t), "setting time")

    def get_continuous_states(self, x: np.ndarray) -> None:
        """Model exchange: read the continuous states into the float64 array `x`.

        Parameters
        ----------
        x : numpy.ndarray
            Contiguous float64 buffer, one element per continuous state.
        """
        self.check(self.calls.get_continuous_states(self._pointer(x), len(x)), "getting states")

    def set_continuous_states(self, x: np.ndarray) -> None:
        """Model exchange: set the continuous states from the float64 array `x`.

        Parameters
        ----------
        x : numpy.ndarray
            Contiguous float64 buffer, one element per continuous state.
        """
        self.check(self.calls.set_continuous_states(self._pointer(x), len(x)), "setting states")

    def get_derivatives(self, dx: np.ndarray) -> None:
        """Model exchange: read the state derivatives into the float64 array `dx`.

        Parameters
        ----------
        dx : numpy.ndarray
            Contiguous float64 buffer, one element per continuous state.
        """
        self.check(self.calls.get_derivatives(self._pointer(dx), len(dx)), "getting derivatives")

    # -- rollback ---------------------------------------------------------------
    def get_state(self):
        """Save the FMU state with the time; pass the result to :meth:`set_state`."""
        return self.calls.get_state(), self.t

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`; the next step repeats bit for bit.

        Parameters
        ----------
        state : tuple
            ``(FMU state handle, time)`` as :meth:`get_state` returns it.
        """
        handle, t = state
        self.calls.set_state(handle)
        self.t = t
        self.read_outputs()

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`.

        Parameters
        ----------
        state : tuple
            ``(FMU state handle, time)`` as :meth:`get_state` returns it.
        """
        self.calls.free_state(state[0])

    def free(self) -> None:
        """Terminate and free the instance and its extracted files (again is harmless)."""
        calls = getattr(self, "calls", None)
        if calls is not None:
            try:
                calls.fmu.terminate()
            except Exception:  # an instance in error may refuse to terminate; it is freed all the same
                pass
            calls.fmu.freeInstance()
            self.calls = None
        shutil.rmtree(getattr(self, "_unzipdir", ""), ignore_errors=True)
