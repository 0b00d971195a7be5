"""Two model-exchange FMUs integrated as one ODE: the monolithic reference on FMUs.

fmpy's ``simulate_fmu`` integrates one FMU only.  :class:`ModelExchangeSimulation`
joins the states of the arm and object model-exchange FMUs into one vector
and integrates it with a single adaptive Dormand-Prince 5(4) solver whose
step size persists across communication points, so the coupling has no
communication-step error; the motor command is held over each control
period.  For stiff contact (a grasp: friction regularised at the links
couples the joint rates and the object's velocities stiffly, and holds
Dormand-Prince to steps of tens of microseconds) the compiled integrator
also offers the Rosenbrock-W method the co-simulation FMUs embed, on the
models' declared stiff states.
"""

from __future__ import annotations

import numpy as np

from ..errors import FMUError
from ..fmu.instance import FMUInstance
from .coupling import CoupledPair

__all__ = ["ModelExchangeSimulation", "JACOBIAN_EVERY"]

#: The Rosenbrock-W method's Jacobian (one right-hand side per stiff state, 33 for the 30-link arm)
#: is refreshed every this many communication intervals: a W-method keeps its order with a stale
#: matrix, and the refresh would otherwise be most of the cost.
JACOBIAN_EVERY = 30


class ModelExchangeSimulation(CoupledPair):
    """Arm and object model-exchange FMUs integrated as one ODE.

    A Dormand-Prince 5(4) solver with error control (relative tolerance
    `rtol`, absolute `atol`) integrates the joint state vector of both FMUs;
    its step size carries over from one communication interval to the next.
    The motor command is held constant over each interval.

    Parameters
    ----------
    arm, obj : FMUInstance
        Model-exchange instances; the arm's first `n_cmd` inputs are the motor commands, the
        rest are fed from the object's outputs by name.
    h : float
        Communication step (the control period), s.
    n_cmd : int
        Number of motor commands.
    rtol, atol : float
        Relative and absolute tolerance of the solver's error control, per state; state ``i``'s
        absolute tolerance is `atol` times the nominal value its FMU reports for it
        (``GetNominalsOfContinuousStates``).
    compiled : bool
        Integrate in C (``native/c/model_exchange.c``), bit for bit as the Python code here does.
    method : {'dopri5', 'rosenbrock'}
        The solver.  ``'rosenbrock'`` (compiled only) is the linearly implicit Rosenbrock-W RA34PW2
        with the Jacobian's columns at `stiff` by forward differences every :data:`JACOBIAN_EVERY`
        communication intervals; its error control is the same per-state norm.
    stiff : sequence of int, optional
        Indices in the joint state vector (the arm's states, then the object's) of the stiff states;
        required for ``'rosenbrock'``.
    """

    _A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
          [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
          [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
          [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
    _C = [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]
    _E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int, rtol: float = 1e-6,
                 atol: float = 1e-9, compiled: bool = True, method: str = "dopri5", stiff=None):
        super().__init__(arm, obj, h, n_cmd)
        self.rtol, self.atol = rtol, atol
        self.stiff = np.asarray([] if stiff is None else stiff, dtype=np.int64)
        self._compiled = bool(compiled)
        self.method = method
        self.n_steps = self.n_rejected = 0
        self.na = len(arm.md.derivatives)
        self.no = len(obj.md.derivatives)
        self._dt = h / 4
        # Per FMU: its state and derivative buffers, and where its states lie in the joint vector.
        self._parts = [(arm, np.zeros(self.na), np.zeros(self.na), slice(0, self.na)),
                       (obj, np.zeros(self.no), np.zeros(self.no), slice(self.na, None))]
        self.x = np.concatenate([self._get_states(arm), self._get_states(obj)])
        self._atol = np.zeros(self.na + self.no)
        self._read_nominals()
        self.n_rhs = 0
        self._eval(self.t, self.x)
        self._native = _NativeStep(self) if compiled else None

    @property
    def method(self) -> str:
        """The solver, ``'dopri5'`` or ``'rosenbrock'``; may be changed between steps."""
        return self._method

    @method.setter
    def method(self, value: str) -> None:
        if value not in ("dopri5", "rosenbrock"):
            raise ValueError(f"model exchange: method must be 'dopri5' or 'rosenbrock', not {value!r}")
        if value == "rosenbrock" and (not self._compiled or not len(self.stiff)):
            raise ValueError("model exchange: the Rosenbrock-W method needs the compiled integrator and the stiff "
                             "states")
        if value != getattr(self, "_method", value) and getattr(self, "_native", None) is not None:
            self._native.state.jac_age = -1  # a Jacobian from before a stretch of the other solver is stale
        self._method = value

    def _read_nominals(self) -> None:
        """Each state's absolute tolerance: `atol` times the nominal value its FMU gives it."""
        for inst, xb, _, sl in self._parts:
            nominal = np.zeros(len(xb))
            inst.get_nominals(nominal)
            self._atol[sl] = self.atol * nominal

    def _get_states(self, inst: FMUInstance) -> np.ndarray:
        x = next(p[1] for p in self._parts if p[0] is inst)
        inst.get_continuous_states(x)
        return x.copy()

    def _eval(self, t: float, x: np.ndarray) -> np.ndarray:
        """Derivatives of the coupled ODE; leaves both FMUs' outputs current."""
        self.n_rhs += 1
        arm, obj = self.arm, self.obj
        out = np.empty_like(x)
        for inst, xb, _, sl in self._parts:
            xb[:] = x[sl]
            inst.set_time(t)
            inst.set_continuous_states(xb)
        # The arm's outputs do not depend on its inputs, so it goes first.
        arm.read_outputs()
        obj.inputs[self._o_in] = arm.outputs[self._a_out]
        obj.write_inputs()
        obj.read_outputs()
        arm.inputs[self._a_in] = obj.outputs[self._o_out]
        arm.write_inputs()
        for inst, _, db, sl in self._parts:
            inst.get_derivatives(db)
            out[sl] = db
        if not np.isfinite(out).all():
            raise FMUError(f"model exchange: non-finite derivative at t={t:.4f} s")
        return out

    def step(self, tau_cmd: np.ndarray) -> None:
        """Integrate over one communication interval with the motor command held.

        Parameters
        ----------
        tau_cmd : array_like, shape (n_cmd,)
            Motor commands, N.m.
        """
        self.arm.inputs[: self.n_cmd] = tau_cmd
        if self._native is not None:
            self._native.step()
            return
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
            scale = self._atol + self.rtol * np.maximum(np.abs(x), np.abs(x_new))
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
        """Re-initialise the arm FMU at the current time and take its new states.

        Parameters
        ----------
        start_values : dict
            The arm FMU's start values by variable name, as for
            :meth:`octocosim.cosim.coupling.CoSimulation.reset_arm`.
        """
        self.arm.reset(start_values, self.t)
        self.x[:] = np.concatenate([self._get_states(self.arm), self.x[self.na:]])
        self._read_nominals()
        self._eval(self.t, self.x)


class _NativeStep:
    """:meth:`ModelExchangeSimulation.step` in C (``native/c/model_exchange.c``), bit for bit."""

    def __init__(self, sim: ModelExchangeSimulation):
        import ctypes

        from ..native.c_library import packaged_library
        from ..native.fmu_face import FmuFace, fmu_face, indices

        ll, d, p = ctypes.c_longlong, ctypes.c_double, ctypes.c_void_p

        class _Error(ctypes.Structure):
            _fields_ = [("kind", ll), ("fmu", ll), ("index", ll), ("status", ll), ("t", d)]

        class _State(ctypes.Structure):
            _fields_ = ([("arm", FmuFace), ("obj", FmuFace), ("set_time", p * 2), ("set_states", p * 2),
                         ("get_derivatives", p * 2)] + [(k, ll) for k in ("na", "no", "n_ao", "n_oa")]
                        + [(k, p) for k in ("a_out", "o_in", "o_out", "a_in", "x")] + [("xb", p * 2), ("db", p * 2)]
                        + [(k, p) for k in ("k", "xi", "x_new", "ev", "sq")]
                        + [(k, d) for k in ("t", "h", "dt", "rtol")] + [("n_rhs", ll), ("err", _Error)]
                        + [("ns", ll)] + [(k, p) for k in ("stiff", "jac", "lu", "piv", "gs")]
                        + [(k, ll) for k in ("n_steps", "n_rejected", "jac_every", "jac_age")]
                        + [("atol_vec", p)])

        self.sim, self.lib = sim, packaged_library("model_exchange")
        for f in (self.lib.me_step, self.lib.me_rw_step):
            f.argtypes = [ctypes.POINTER(_State)]
            f.restype = ll
        s = self.state = _State()
        n = sim.na + sim.no
        self._keep = [np.ascontiguousarray(indices(i, 10 ** 9)) for i in (sim._a_out, sim._o_in, sim._o_out,
                                                                           sim._a_in)]
        ns = len(sim.stiff)
        self._work = [np.zeros(7 * n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)]
        self._rw = [np.ascontiguousarray(sim.stiff), np.zeros(n * ns), np.zeros(ns * ns), np.zeros(ns, np.int64),
                    np.zeros(ns)]
        s.ns, s.jac_every, s.jac_age = ns, JACOBIAN_EVERY, -1
        s.stiff, s.jac, s.lu, s.piv, s.gs = (a.ctypes.data for a in self._rw)
        s.na, s.no, s.n_ao, s.n_oa = sim.na, sim.no, len(self._keep[0]), len(self._keep[2])
        s.a_out, s.o_in, s.o_out, s.a_in = (a.ctypes.data for a in self._keep)
        s.k, s.xi, s.x_new, s.ev, s.sq = (a.ctypes.data for a in self._work)
        for w, (inst, xb, db, _) in enumerate(sim._parts):
            dll = inst.dll
            v = "fmi2" if inst.fmi == 2 else "fmi3"
            s.set_time[w] = ctypes.cast(getattr(dll, f"{v}SetTime"), p).value
            s.set_states[w] = ctypes.cast(getattr(dll, f"{v}SetContinuousStates"), p).value
            deriv = "fmi2GetDerivatives" if inst.fmi == 2 else "fmi3GetContinuousStateDerivatives"
            s.get_derivatives[w] = ctypes.cast(getattr(dll, deriv), p).value
            s.xb[w], s.db[w] = xb.ctypes.data, db.ctypes.data
        s.h, s.rtol = sim.h, sim.rtol
        s.atol_vec = sim._atol.ctypes.data  # atol times the nominals, updated in place by _read_nominals
        self._fmu_face = fmu_face

    def step(self) -> None:
        sim, s = self.sim, self.state
        s.arm, s.obj = self._fmu_face(sim.arm), self._fmu_face(sim.obj)
        s.x = sim.x.ctypes.data
        s.t, s.dt, s.n_rhs = sim.t, sim._dt, sim.n_rhs
        code = (self.lib.me_rw_step if sim.method == "rosenbrock" else self.lib.me_step)(self.state)
        sim.arm.t, sim.obj.t, sim.n_rhs, sim._dt = s.arm.t, s.obj.t, s.n_rhs, s.dt
        sim.n_steps, sim.n_rejected = s.n_steps, s.n_rejected
        if code:
            raise self._error()
        sim.t = s.t

    def _error(self) -> Exception:
        e = self.state.err
        sim = self.sim
        if e.kind == 10:
            return FMUError(f"model exchange: non-finite derivative at t={e.t:.4f} s")
        if e.kind == 11:
            return FMUError(f"model exchange: step size underflow at t={e.t:.6f} s")
        if e.kind == 12:
            return FMUError(f"model exchange: singular Rosenbrock-W iteration matrix at t={e.t:.6f} s")
        inst = sim.arm if e.fmu == 0 else sim.obj
        inst.t = e.t
        if e.kind == 1:
            return FMUError(f"{inst.label}: input {inst.input_names[e.index]} is {inst.inputs[e.index]} "
                            f"at t={inst.t:.4f} s")
        if e.kind == 2:
            return FMUError(f"{inst.label}: output {inst.output_names[e.index]} is {inst.outputs[e.index]} "
                            f"at t={inst.t:.4f} s")
        what = {3: "setting inputs", 5: "getting outputs", 7: "setting time", 8: "setting states",
                9: "getting derivatives"}.get(e.kind, "model exchange")
        try:
            inst.check(int(e.status), what)
        except FMUError as err:
            return err
        return FMUError(f"model exchange: error {e.kind} at t={e.t:.4f} s")
