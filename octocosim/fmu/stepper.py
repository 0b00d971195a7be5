"""A thin, fast stepper over one co-simulation FMU (FMI 2.0 or 3.0).

fmpy's high-level calls (``fmu.setReal``/``doStep``/``getReal``) convert
Python lists to ctypes arrays and check every status in Python on each
call, which costs tens of microseconds per step.  :class:`FmuStepper` wraps
an :class:`octocosim.fmu.instance.FMUInstance` (raw exported functions,
preallocated buffers shared with numpy) in a small single-FMU interface:
write :attr:`u`, call :meth:`step`, read :attr:`y`, and roll back with
:meth:`get_state` / :meth:`set_state`.  Unlike the co-simulation master, it
hands non-finite inputs to the FMU, whose own check refuses them.
"""

from __future__ import annotations

import numpy as np

from .instance import FMUInstance

__all__ = ["FmuStepper"]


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
    >>> from octocosim.physics.ode_model import OdeModel, Variable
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
        self.instance = FMUInstance(fmu, "cs", start_values or {}, inputs, outputs, instance_name=name,
                                    start_time=start_time, check_inputs=False)

    @property
    def u(self) -> np.ndarray:
        return self.instance.inputs

    @property
    def y(self) -> np.ndarray:
        return self.instance.outputs

    @property
    def time(self) -> float:
        return self.instance.t

    @property
    def log(self) -> list[str]:
        return self.instance.log

    def step(self, h: float) -> np.ndarray:
        """Set :attr:`u`, advance by `h`, read the outputs into :attr:`y` and return it.

        Parameters
        ----------
        h : float
            Communication step, s.
        """
        self.instance.write_inputs()
        self.instance.do_step(h)
        return self.instance.outputs

    def get(self, names: list[str]) -> np.ndarray:
        """Current values of the real variables `names`.

        Parameters
        ----------
        names : list of str
            Variable names, any of the FMU's real variables.
        """
        return self.instance.get_values(names)

    def get_state(self):
        """Save the FMU state (with the time); pass the result to :meth:`set_state`."""
        return self.instance.get_state()

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`; the next step repeats bit for bit.

        Parameters
        ----------
        state : tuple
            As :meth:`get_state` returns it.
        """
        self.instance.set_state(state)

    def free_state(self, state) -> None:
        """Release a state from :meth:`get_state`.

        Parameters
        ----------
        state : tuple
            As :meth:`get_state` returns it.
        """
        self.instance.free_state(state)

    def close(self) -> None:
        """Terminate and free the instance and remove the unpacked FMU."""
        self.instance.free()

    def __enter__(self) -> "FmuStepper":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
