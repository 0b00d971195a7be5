"""One instantiated FMU, called through its own shared library with preallocated buffers.

fmpy's Python wrappers cost several microseconds per call, and a
co-simulation master makes several calls per 1 ms step, so
:class:`FMUInstance` calls the FMU's exported C functions directly: the
value references and the numpy buffers for inputs and outputs are set up
once, and a step is one foreign call per FMI function.  fmpy is used only
to read ``modelDescription.xml``, to extract the archive and to load and
instantiate the library.

The FMI versions differ only in the signatures of their functions; each
version has one call table (:mod:`octocosim.fmu.fmi_calls`) and the
instance holds the one for its FMU, so no method branches on the version.
Every status is checked: a status worse than Warning raises
:class:`~octocosim.errors.FMUError` naming the instance, the call, the time
and the FMU's last log message, and a non-finite output names the variable.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import FMUError
from .fmi_calls import CALL_TABLES

__all__ = ["FMUInstance", "STATUS_NAMES"]

#: FMI status codes (shared by FMI 2.0 and 3.0) by name.
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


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
        self.calls = None
        self._unzipdir = ""
        try:
            self.md = read_model_description(str(self.path))
        except Exception as e:  # not a zip, no or a broken modelDescription.xml
            raise FMUError(f"{instance_name or self.path.name}: {self.path} is not a readable FMU: "
                           f"{type(e).__name__}: {' '.join(str(e).split())}") from None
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
        #: a master that may roll a step back and redo it sets this (doStep's noSetFMUStatePriorToCurrentPoint)
        self.may_redo = False
        # From here on every way out but success frees what was made: the extracted files above all.
        try:
            self._unzipdir = tempfile.mkdtemp(prefix="octocosim-fmu-")
            try:
                extract(str(self.path), unzipdir=self._unzipdir)
            except Exception as e:
                raise FMUError(f"{self.label}: cannot extract {self.path}: {type(e).__name__}: {e}") from None
            self.calls = CALL_TABLES[self.fmi].instantiate(self.md, kind, self._unzipdir, self.label, self._logged)
            self._in_vr = (ctypes.c_uint * len(inputs))(*[self.vr[n] for n in inputs])
            self._out_vr = (ctypes.c_uint * len(outputs))(*[self.vr[n] for n in outputs])
            self._write = self.calls.setter(self._in_vr, len(inputs), self.inputs.ctypes.data_as(_DOUBLE_P))
            self._read = self.calls.getter(self._out_vr, len(outputs), self.outputs.ctypes.data_as(_DOUBLE_P))
            self.t = float(start_time)
            self.initialize(start_values, start_time)
        except BaseException:
            self.free()
            raise

    # -- set-up ---------------------------------------------------------------
    def _logged(self, status: int, message) -> None:
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.log = self.log[-19:] + [f"[{STATUS_NAMES.get(status, status)}] {text}"]

    @property
    def can_roll_back(self) -> bool:
        """The FMU can get and set its state (``canGetAndSetFMUstate``)."""
        caps = self.md.coSimulation if self.kind == "cs" else self.md.modelExchange
        return bool(getattr(caps, "canGetAndSetFMUstate", False))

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
        except FMUError as e:  # a status check below already named the instance and quoted the FMU
            reason = str(e).removeprefix(f"{self.label}: ")
            raise FMUError(f"{self.label}: initialisation failed at t={t0:g} s: {reason}") from None
        except Exception as e:  # fmpy raises its own FMICallException
            said = f" (the FMU says: {self.log[-1]})" if self.log and self.log[-1] not in str(e) else ""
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
        st = self.calls.do_step(self.t, h) if not self.may_redo else self.calls.do_step(self.t, h, False)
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

    def get_nominals(self, x: np.ndarray) -> None:
        """Model exchange: read the continuous states' nominal values into the float64 array `x`.

        Parameters
        ----------
        x : numpy.ndarray
            Contiguous float64 buffer, one element per continuous state.
        """
        self.check(self.calls.get_nominals(self._pointer(x), len(x)), "getting the states' nominal values")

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
    def get_state(self, reuse=None):
        """Save the FMU state with the time; pass the result to :meth:`set_state`.

        Parameters
        ----------
        reuse : tuple, optional
            A state from an earlier call, overwritten (the FMU copies into the same memory).
        """
        return self.calls.get_state(None if reuse is None else reuse[0]), self.t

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
        try:
            if calls is not None:
                self.calls = None
                try:
                    calls.fmu.terminate()
                except Exception:  # an instance in error may refuse to terminate; it is freed all the same
                    pass
                calls.fmu.freeInstance()
        finally:
            if getattr(self, "_unzipdir", ""):
                shutil.rmtree(self._unzipdir, ignore_errors=True)
                self._unzipdir = ""
