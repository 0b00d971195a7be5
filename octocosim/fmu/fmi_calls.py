"""The FMI functions an :class:`~octocosim.fmu.instance.FMUInstance` calls: one call table per FMI version.

FMI 2.0 and 3.0 differ only in the signatures of the functions a master
calls (``fmi2SetReal(c, vr, n, values)`` against ``fmi3SetFloat64(c, vr, n,
values, n_values)``, the doStep flags, the state functions); each version's
table wraps its own, so the instance above them never branches on the
version.
"""

from __future__ import annotations

import ctypes
import functools

__all__ = ["Fmi2Calls", "Fmi3Calls", "CALL_TABLES"]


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

    def do_step(self, t: float, h: float, final: bool = True) -> int:
        """Co-simulation: one step from `t`; returns the status.

        Parameters
        ----------
        t : float
            Current communication point, s.
        h : float
            Communication step, s.
        final : bool
            The master will not set the state back before this step's end (``noSetFMUStatePriorToCurrentPoint``);
            False when the step may be rolled back and redone.
        """
        return self.dll.fmi2DoStep(self.c, t, h, 1 if final else 0)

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

    def get_nominals(self, x, n: int) -> int:
        """Model exchange: read the continuous states' nominal values into `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi2GetNominalsOfContinuousStates(self.c, x, n)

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

    def get_state(self, reuse=None):
        """A copy of the FMU's state, made by the FMU; fmpy raises if the call fails.

        Parameters
        ----------
        reuse : object, optional
            A state from an earlier call, overwritten with the current state (no allocation).
        """
        if reuse is None:
            return self.fmu.getFMUstate()
        self.fmu.fmi2GetFMUstate(self.c, ctypes.byref(reuse))
        return reuse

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

    def do_step(self, t: float, h: float, final: bool = True) -> int:
        """Co-simulation: one step from `t`; returns the status.

        Parameters
        ----------
        t : float
            Current communication point, s.
        h : float
            Communication step, s.
        final : bool
            The master will not set the state back before this step's end (``noSetFMUStatePriorToCurrentPoint``);
            False when the step may be rolled back and redone.
        """
        return self.dll.fmi3DoStep(self.c, t, h, bool(final), *self._flag_refs)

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

    def get_nominals(self, x, n: int) -> int:
        """Model exchange: read the continuous states' nominal values into `x`; returns the status.

        Parameters
        ----------
        x : ctypes pointer to c_double
            Buffer of `n` doubles.
        n : int
            Number of continuous states.
        """
        return self.dll.fmi3GetNominalsOfContinuousStates(self.c, x, n)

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

    def get_state(self, reuse=None):
        """A copy of the FMU's state, made by the FMU; fmpy raises if the call fails.

        Parameters
        ----------
        reuse : object, optional
            A state from an earlier call, overwritten with the current state (no allocation).
        """
        if reuse is None:
            return self.fmu.getFMUState()
        self.fmu.fmi3GetFMUState(self.c, ctypes.byref(reuse))
        return reuse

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


#: The call table of each FMI major version.
CALL_TABLES = {2: Fmi2Calls, 3: Fmi3Calls}
