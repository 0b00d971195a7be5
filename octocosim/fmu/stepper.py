"""A thin, fast stepper over one co-simulation FMU (FMI 2.0 or 3.0).

fmpy's high-level calls (``fmu.setReal``/``doStep``/``getReal``) convert
Python lists to ctypes arrays and check every status in Python on each
call, which costs tens of microseconds per step.  :class:`FmuStepper` is
the master's own :class:`octocosim.master.FMUInstance` (raw exported
functions, preallocated buffers shared with numpy) with a small
single-FMU interface: write :attr:`u`, call :meth:`step`, read :attr:`y`,
and roll back with :meth:`get_state` / :meth:`set_state`.  Unlike the
master, it hands non-finite inputs to the FMU, whose own check refuses them.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..master import FMUInstance

__all__ = ["FmuStepper"]


class FmuStepper(FMUInstance):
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
        Input values (start values at first), written into the FMU by
        :meth:`step`; assign with ``stepper.u[:] = ...``.
    y : numpy.ndarray
        Output values after the last step.
    time : float
        Current communication point.
    log : list of str
        The last messages the FMU logged.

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
        super().__init__(fmu, "cs", start_values or {}, inputs, outputs, instance_name=name,
                         start_time=start_time, check_inputs=False)

    @property
    def u(self) -> np.ndarray:
        return self.inputs

    @property
    def y(self) -> np.ndarray:
        return self.outputs

    @property
    def time(self) -> float:
        return self.t

    def step(self, h: float) -> np.ndarray:
        """Set :attr:`u`, advance by `h`, read the outputs into :attr:`y` and return it."""
        self.write_inputs()
        self.do_step(h)
        return self.outputs

    def get(self, names: list[str]) -> np.ndarray:
        """Current values of the real variables `names`."""
        vr = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
        val = (ctypes.c_double * len(names))()
        extra = [len(names)] if self.fmi == 3 else []
        self._check(self._get(self._c, vr, len(names), val, *extra), "get values")
        return np.array(val[:])

    def get_state(self):
        """Save the FMU state (with the time); pass the result to :meth:`set_state`."""
        fmu = self._fmu
        return (fmu.getFMUState() if self.fmi == 3 else fmu.getFMUstate()), self.t

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`; the next step repeats bit for bit."""
        handle, t = state
        if self.fmi == 3:
            self._fmu.setFMUState(handle)
        else:
            self._fmu.setFMUstate(handle)
        self.t = t

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`."""
        if self.fmi == 3:
            self._fmu.freeFMUState(state[0])
        else:
            self._fmu.freeFMUstate(state[0])

    def close(self) -> None:
        """Terminate and free the instance and remove the unpacked FMU."""
        self.free()

    def __enter__(self) -> "FmuStepper":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
