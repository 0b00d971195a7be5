"""The co-simulation master: stepping the arm and object FMUs, coupled by name.

Two coupled subsystems, the arm (inputs: motor commands and contact
forces; outputs: joint measurements and chain points) and the object
(inputs: chain points; outputs: contact forces), are connected wherever an
output of one has the name of an input of the other.

* :class:`CoSimulation` steps two co-simulation FMUs at a fixed
  communication step, Gauss-Seidel in a declared order or Jacobi.
* :class:`ModelExchangeSimulation` integrates two model-exchange FMUs as one
  ODE with a single adaptive Dormand-Prince 5(4) solver whose step size
  persists across communication points (fmpy's ``simulate_fmu`` integrates
  one FMU only).

Both present the same small interface to the runner: ``step(tau_cmd)``,
``arm_outputs``, ``object_outputs``, ``reset_arm(...)``, ``t``.  Every FMI
status is checked, and a non-finite output stops the run with an
:class:`~octocosim.errors.FMUError` naming the FMU, the variable and the time.

Calls into the FMUs go straight to the shared library's C functions with
preallocated ctypes buffers: fmpy's Python wrappers cost several
microseconds per call, and the master makes six calls per step.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import FMUError

__all__ = ["FMUInstance", "CoSimulation", "ModelExchangeSimulation", "connect_by_name", "impulse_names"]

_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def connect_by_name(outputs: list[str], inputs: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(out_idx, in_idx)`` of the outputs that feed inputs of the same name.

    Examples
    --------
    >>> connect_by_name(["a", "b", "c"], ["c", "x", "a"])
    (array([2, 0]), array([0, 2]))
    """
    where = {name: i for i, name in enumerate(outputs)}
    pairs = [(where[name], j) for j, name in enumerate(inputs) if name in where]
    if not pairs:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    o, i = zip(*pairs)
    return np.array(o), np.array(i)


class FMUInstance:
    """One instantiated FMU (FMI 2.0 or 3.0, co-simulation or model exchange).

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    kind : {'cs', 'me'}
    start_values : dict
        Name to value, applied before initialisation (parameters, initial states).
    inputs, outputs : list of str
        Names of the variables read and written every step, in the order the
        caller's arrays use.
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
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="octocosim-fmu-"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        for name in list(inputs) + list(outputs) + list(start_values):
            if name not in self.vr:
                raise FMUError(f"{self.label}: FMU {self.path.name} has no variable named {name!r}")
        self.input_names = list(inputs)
        self.output_names = list(outputs)
        n_in, n_out = len(inputs), len(outputs)
        self._in_vr = (ctypes.c_uint * n_in)(*[self.vr[n] for n in inputs])
        self._out_vr = (ctypes.c_uint * n_out)(*[self.vr[n] for n in outputs])
        self.inputs = np.zeros(n_in)
        self.outputs = np.zeros(n_out)
        self._in_ptr = self.inputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._out_ptr = self.outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._n_in, self._n_out = n_in, n_out
        starts = {v.name: v.start for v in self.md.modelVariables}
        self.inputs[:] = [float(starts[n]) if starts[n] is not None else 0.0 for n in inputs]
        self._fmu = self._instantiate()
        self.t = float(start_time)
        self.initialize(start_values, start_time)

    # -- set-up ---------------------------------------------------------------
    def _instantiate(self):
        from fmpy import fmi2, fmi3

        common = dict(guid=self.md.guid, unzipDirectory=self._unzipdir,
                      instanceName=self.label)
        if self.fmi == 2:
            ident = (self.md.coSimulation if self.kind == "cs" else self.md.modelExchange).modelIdentifier
            cls = fmi2.FMU2Slave if self.kind == "cs" else fmi2.FMU2Model
        else:
            ident = (self.md.coSimulation if self.kind == "cs" else self.md.modelExchange).modelIdentifier
            cls = fmi3.FMU3Slave if self.kind == "cs" else fmi3.FMU3Model
        fmu = cls(modelIdentifier=ident, **common)
        self.log: list[str] = []
        if self.fmi == 2:
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._logged(st, msg))
            self._callbacks = cb  # the callback must live as long as the instance
            fmu.instantiate(loggingOn=False, callbacks=cb)
        else:
            self._callbacks = lambda env, st, cat, msg: self._logged(st, msg)
            fmu.instantiate(loggingOn=False, logMessage=self._callbacks)
        self._dll = fmu.dll
        self._c = fmu.component
        if self.fmi == 2:
            self._set = self._dll.fmi2SetReal
            self._get = self._dll.fmi2GetReal
        else:
            self._set = self._dll.fmi3SetFloat64
            self._get = self._dll.fmi3GetFloat64
        return fmu

    def _logged(self, status: int, message) -> None:
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.log = self.log[-19:] + [f"[{_STATUS.get(status, status)}] {text}"]

    def initialize(self, start_values: dict, t0: float = 0.0) -> None:
        """Set start values, then enter and leave initialisation mode at `t0`."""
        fmu = self._fmu
        self.t = float(t0)
        try:
            if self.fmi == 2:
                fmu.setupExperiment(startTime=t0)
                self._set_by_name(start_values)
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
                if self.kind == "me":
                    self._new_discrete_states()
                    fmu.enterContinuousTimeMode()
            else:
                self._set_by_name(start_values)
                fmu.enterInitializationMode(startTime=t0)
                fmu.exitInitializationMode()
                if self.kind == "me":
                    fmu.updateDiscreteStates()
                    fmu.enterContinuousTimeMode()
        except Exception as e:  # fmpy raises its own FMICallException
            said = f" (the FMU says: {self.log[-1]})" if self.log else ""
            raise FMUError(f"{self.label}: initialisation failed at t={t0:g} s: {e}{said}") from None
        self._read_outputs()

    def _new_discrete_states(self):
        from fmpy.fmi2 import fmi2EventInfo, fmi2True

        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = fmi2True
        while info.newDiscreteStatesNeeded == fmi2True:
            self._fmu.fmi2NewDiscreteStates(self._c, ctypes.byref(info))

    def _set_by_name(self, values: dict) -> None:
        if not values:
            return
        names = list(values)
        vr = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
        val = (ctypes.c_double * len(names))(*[float(values[n]) for n in names])
        self._check(self._set(self._c, vr, len(names), val, *([len(names)] if self.fmi == 3 else [])),
                    "set start values")

    def reset(self, start_values: dict, t0: float) -> None:
        """Reset the instance and initialise it again with new start values at `t0`."""
        self._check(self._dll.fmi2Reset(self._c) if self.fmi == 2 else self._dll.fmi3Reset(self._c), "reset")
        self.initialize(start_values, t0)

    # -- every step -------------------------------------------------------------
    def _check(self, status: int, what: str) -> None:
        if status > 1:
            said = f" (the FMU says: {self.log[-1]})" if self.log else ""
            raise FMUError(f"{self.label}: {what} returned {_STATUS.get(status, status)} at t={self.t:.4f} s{said}")

    def write_inputs(self) -> None:
        """Send :attr:`inputs` to the FMU; a non-finite input is refused, naming it."""
        if self._n_in:
            # One dot product is cheaper than isfinite().all(); NaN and inf survive it (a huge but
            # finite value may overflow it, hence the exact check behind).
            if (self.check_inputs and not math.isfinite(self.inputs.dot(self.inputs))
                    and not np.isfinite(self.inputs).all()):
                k = int(np.flatnonzero(~np.isfinite(self.inputs))[0])
                raise FMUError(f"{self.label}: input {self.input_names[k]} is {self.inputs[k]} at t={self.t:.4f} s")
            if self.fmi == 2:
                st = self._set(self._c, self._in_vr, self._n_in, self._in_ptr)
            else:
                st = self._set(self._c, self._in_vr, self._n_in, self._in_ptr, self._n_in)
            if st > 1:
                self._check(st, "setting inputs")

    def _read_outputs(self) -> None:
        if self.fmi == 2:
            st = self._get(self._c, self._out_vr, self._n_out, self._out_ptr)
        else:
            st = self._get(self._c, self._out_vr, self._n_out, self._out_ptr, self._n_out)
        if st > 1:
            self._check(st, "getting outputs")
        if not math.isfinite(self.outputs.dot(self.outputs)) and not np.isfinite(self.outputs).all():
            bad = self.output_names[int(np.flatnonzero(~np.isfinite(self.outputs))[0])]
            raise FMUError(f"{self.label}: output {bad} is {self.outputs[self.output_names.index(bad)]} "
                           f"at t={self.t:.4f} s")

    def do_step(self, h: float) -> None:
        """Advance a co-simulation FMU by `h` and read its outputs."""
        if self.fmi == 2:
            st = self._dll.fmi2DoStep(self._c, self.t, h, 1)
        else:
            if not hasattr(self, "_flags"):
                self._flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
                self._flag_refs = [ctypes.byref(f) for f in self._flags]
            st = self._dll.fmi3DoStep(self._c, self.t, h, True, *self._flag_refs)
        if st > 1:
            self._check(st, f"doStep({self.t:.4f}, {h:g})")
        self.t += h
        self._read_outputs()

    def free(self) -> None:
        """Terminate and free the instance and its extracted files (again is harmless)."""
        if getattr(self, "_fmu", None) is not None:
            try:
                self._fmu.terminate()
            except Exception:  # an instance in error may refuse to terminate; it is freed all the same
                pass
            self._fmu.freeInstance()
            self._fmu = None
        shutil.rmtree(self._unzipdir, ignore_errors=True)


def _as_slice(index: np.ndarray):
    """A slice for consecutive indices (a view, cheaper than fancy indexing), else the indices."""
    if len(index) and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def _coupling(arm: FMUInstance, obj: FMUInstance):
    a_out, o_in = connect_by_name(arm.output_names, obj.input_names)
    o_out, a_in = connect_by_name(obj.output_names, arm.input_names)
    return a_out, o_in, o_out, a_in


def impulse_names(n_links: int) -> list[str]:
    """Names of the object model's impulse states, in the order :class:`CoSimulation` reads them."""
    names = [f"impulse[{i}].{a}" for i in range(1, n_links + 1) for a in "xy"]
    names += [f"impulse_point[{i}].{a}" for i in range(1, n_links + 1) for a in "xy"]
    return names + [f"impulse_weight[{i}]" for i in range(1, n_links + 1)]


class _Coupled:
    """What both couplings share: two instances, their name-matched connections, the outputs."""

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int):
        self.arm, self.obj, self.h, self.n_cmd = arm, obj, float(h), n_cmd
        self._a_out, self._o_in, self._o_out, self._a_in = _coupling(arm, obj)
        self.t = 0.0

    @property
    def arm_outputs(self) -> np.ndarray:
        return self.arm.outputs

    @property
    def object_outputs(self) -> np.ndarray:
        return self.obj.outputs


class CoSimulation(_Coupled):
    """Arm and object co-simulation FMUs stepped at a fixed communication step.

    Parameters
    ----------
    arm, obj : FMUInstance
        Co-simulation instances; the arm's first `n_cmd` inputs are the motor
        commands, the rest are fed from the object's outputs by name.
    h : float
        Communication step, s.
    mode : {'gauss-seidel', 'jacobi'}
    order : tuple of {'arm', 'object'}
        Gauss-Seidel order.
    coupling : {'impulse', 'sample'}
        How the contact force reaches the arm.  ``'sample'`` passes the force
        at the communication point.  ``'impulse'`` (default, needs the object's
        impulse states among `obj`'s outputs) passes the force averaged over
        the object's last step, and the force-weighted mean point: a contact
        stiffer than the communication step can resolve may start and end
        within one step, and sampling would then lose its momentum; the
        average hands the arm exactly the impulse the object received.
    """

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int,
                 mode: str = "gauss-seidel", order=("arm", "object"), coupling: str = "impulse"):
        super().__init__(arm, obj, h, n_cmd)
        self.mode = mode
        self.order = tuple(order)
        self.coupling = coupling
        if coupling == "impulse":
            n = sum(1 for name in arm.input_names if name.startswith("f_contact[")) // 2
            names = impulse_names(n)
            missing = [m for m in names if m not in obj.output_names]
            if missing:
                raise FMUError(f"impulse coupling needs the object's {missing[0]} (and {len(missing) - 1} more)")
            self._imp = np.array([obj.output_names.index(m) for m in names])
            self._f_in = np.array([arm.input_names.index(f"f_contact[{i}].{a}") for i in range(1, n + 1)
                                   for a in "xy"])
            self._p_in = np.array([arm.input_names.index(f"p_contact[{i}].{a}") for i in range(1, n + 1)
                                   for a in "xy"])
            self._p_out = np.array([obj.output_names.index(f"p_contact[{i}].{a}") for i in range(1, n + 1)
                                    for a in "xy"])
            self._n = n
            self._imp, self._f_in, self._p_in, self._p_out = (_as_slice(i) for i in
                                                                (self._imp, self._f_in, self._p_in, self._p_out))
            self._last = obj.outputs[self._imp].copy()
        self._push_arm_to_object()
        self._push_object_to_arm()

    def _push_arm_to_object(self):
        self.obj.inputs[self._o_in] = self.arm.outputs[self._a_out]

    def _push_object_to_arm(self, averaged: bool = False):
        self.arm.inputs[self._a_in] = self.obj.outputs[self._o_out]
        if averaged and self.coupling == "impulse":
            n = self._n
            now = self.obj.outputs[self._imp]
            delta = now - self._last
            self._last[:] = now
            self.arm.inputs[self._f_in] = delta[:2 * n] * (1.0 / self.h)
            weight = delta[4 * n:]
            touched = weight > 1e-12
            if touched.any():
                point = delta[2 * n:4 * n].reshape(n, 2) / np.maximum(weight, 1e-300)[:, None]
                inst = self.obj.outputs[self._p_out].reshape(n, 2)
                self.arm.inputs[self._p_in] = np.where(touched[:, None], point, inst).ravel()
            else:
                self.arm.inputs[self._p_in] = self.obj.outputs[self._p_out]

    def step(self, tau_cmd: np.ndarray) -> None:
        """Advance both FMUs by one communication step with motor command `tau_cmd`."""
        arm, obj, h = self.arm, self.obj, self.h
        arm.inputs[: self.n_cmd] = tau_cmd
        if self.mode == "jacobi":
            arm.write_inputs()
            obj.write_inputs()
            arm.do_step(h)
            obj.do_step(h)
            self._push_arm_to_object()
            self._push_object_to_arm(averaged=True)
        elif self.order[0] == "arm":
            arm.write_inputs()
            arm.do_step(h)
            self._push_arm_to_object()
            obj.write_inputs()
            obj.do_step(h)
            self._push_object_to_arm(averaged=True)
        else:
            obj.write_inputs()
            obj.do_step(h)
            self._push_object_to_arm(averaged=True)
            arm.write_inputs()
            arm.do_step(h)
            self._push_arm_to_object()
        self.t += h

    def reset_arm(self, start_values: dict) -> None:
        """Re-initialise the arm (e.g. at a new base position) at the current time."""
        self.arm.reset(start_values, self.t)
        self._push_arm_to_object()
        self.obj.write_inputs()


class ModelExchangeSimulation(_Coupled):
    """Arm and object model-exchange FMUs integrated as one ODE.

    A Dormand-Prince 5(4) solver with error control (relative tolerance
    `rtol`, absolute `atol`) integrates the joint state vector of both FMUs;
    its step size carries over from one communication interval to the next.
    The motor command is held constant over each interval.
    """

    _A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
          [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
          [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
          [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
    _C = [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]
    _E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int, rtol: float = 1e-6,
                 atol: float = 1e-9):
        super().__init__(arm, obj, h, n_cmd)
        self.rtol, self.atol = rtol, atol
        self.na = len(arm.md.derivatives)
        self.no = len(obj.md.derivatives)
        self._dt = h / 4
        self._bufs = {}
        for inst, n in ((arm, self.na), (obj, self.no)):
            x = np.zeros(n)
            dx = np.zeros(n)
            self._bufs[id(inst)] = (x, dx, x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                    dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        self.x = np.concatenate([self._get_states(arm), self._get_states(obj)])
        self.n_rhs = 0
        self._eval(self.t, self.x)

    def _get_states(self, inst: FMUInstance) -> np.ndarray:
        x, _, xp, _ = self._bufs[id(inst)]
        f = inst._dll.fmi2GetContinuousStates if inst.fmi == 2 else inst._dll.fmi3GetContinuousStates
        inst._check(f(inst._c, xp, len(x)), "getting states")
        return x.copy()

    def _set_time(self, inst, t):
        f = inst._dll.fmi2SetTime if inst.fmi == 2 else inst._dll.fmi3SetTime
        inst._check(f(inst._c, t), "setting time")

    def _eval(self, t: float, x: np.ndarray) -> np.ndarray:
        """Derivatives of the coupled ODE; leaves both FMUs' outputs current."""
        self.n_rhs += 1
        arm, obj = self.arm, self.obj
        out = np.empty_like(x)
        for inst, sl in ((arm, slice(0, self.na)), (obj, slice(self.na, None))):
            xb, _, xp, _ = self._bufs[id(inst)]
            xb[:] = x[sl]
            inst.t = t
            self._set_time(inst, t)
            f = inst._dll.fmi2SetContinuousStates if inst.fmi == 2 else inst._dll.fmi3SetContinuousStates
            inst._check(f(inst._c, xp, len(xb)), "setting states")
        # The arm's outputs do not depend on its inputs, so it goes first.
        arm._read_outputs()
        obj.inputs[self._o_in] = arm.outputs[self._a_out]
        obj.write_inputs()
        obj._read_outputs()
        arm.inputs[self._a_in] = obj.outputs[self._o_out]
        arm.write_inputs()
        for inst, sl in ((arm, slice(0, self.na)), (obj, slice(self.na, None))):
            _, db, _, dp = self._bufs[id(inst)]
            f = inst._dll.fmi2GetDerivatives if inst.fmi == 2 else inst._dll.fmi3GetContinuousStateDerivatives
            inst._check(f(inst._c, dp, len(db)), "getting derivatives")
            out[sl] = db
        if not np.isfinite(out).all():
            raise FMUError(f"model exchange: non-finite derivative at t={t:.4f} s")
        return out

    def step(self, tau_cmd: np.ndarray) -> None:
        """Integrate over one communication interval with the motor command held."""
        self.arm.inputs[: self.n_cmd] = tau_cmd
        t_end = self.t + self.h
        t, x = self.t, self.x
        k0 = self._eval(t, x)
        while t < t_end - 1e-15:
            dt = min(self._dt, t_end - t)
            ks = [k0]
            for i in range(1, 7):
                xi = x + dt * sum(a * k for a, k in zip(self._A[i], ks))
                ks.append(self._eval(t + self._C[i] * dt, xi))
            x_new = x + dt * sum(b * k for b, k in zip(self._A[6], ks[:6]))
            err_vec = dt * sum(e * k for e, k in zip(self._E, ks))
            scale = self.atol + self.rtol * np.maximum(np.abs(x), np.abs(x_new))
            err = float(np.sqrt(np.mean((err_vec / scale) ** 2)))
            if err <= 1.0:
                t, x, k0 = t + dt, x_new, ks[6]
            factor = 0.9 * err ** -0.2 if err > 0 else 5.0
            self._dt = dt * min(5.0, max(0.2, factor))
            if self._dt < 1e-12:
                raise FMUError(f"model exchange: step size underflow at t={t:.6f} s")
        self.t, self.x = t_end, x
        self._eval(t_end, x)

    def reset_arm(self, start_values: dict) -> None:
        """Re-initialise the arm FMU at the current time and take its new states."""
        self.arm.reset(start_values, self.t)
        self.x = np.concatenate([self._get_states(self.arm), self.x[self.na:]])
        self._eval(self.t, self.x)
