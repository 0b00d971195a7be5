"""The compiled segment loop: the control periods between two Octograsp events, run in C.

:class:`ControlLoop` runs one period at a time in Python.  Between two
events of the sequence (a joint starts or stops, a move or settle ends, a
time limit) every period is the same arithmetic: the references follow a
known profile, detection is a threshold test.  :class:`CompiledSegments`
hands those periods to ``native/c/segment_loop.c``, which calls the two FMUs' own
FMI functions, the impulse coupling, the controller and the detector
signal's compiled CasADi functions, and records the trajectory, the ground
truth and the calibration errors into the observers' own buffers, until the
period in which something happens; Python then runs that period itself.  A
run with the compiled loop is bit for bit the run without it.

The compiled loop is used where every part has a C face: a
:class:`~octocosim.cosim.coupling.CoSimulation` of two FMUs (any FMUs with
the arm's and the object's variables), the
:class:`~octocosim.controller.impedance.JointImpedanceController`, either
detector signal, and observers that are compiled
(:class:`~octocosim.run.observers.TrajectoryRecorder`,
:class:`~octocosim.run.observers.GroundTruthRecorder`,
:class:`~octocosim.run.observers.WorstFreeMotionError`) or act on events
only (``acts_on_events_only = True``).  Otherwise :func:`compiled_segments`
returns None and the loop stays in Python.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..errors import FMUError, OctocosimError
from ..grasp.sequence import Phase
from ..native.fmu_face import FmuFace, fmu_face, indices

__all__ = ["CompiledSegments", "compiled_segments", "segment_library"]

_LL, _D, _P = ctypes.c_longlong, ctypes.c_double, ctypes.c_void_p

class _Fn(ctypes.Structure):
    _fields_ = [("fn", _P), ("mem", _P)]


def _fields(spec: str, kind):
    return [(name.strip(), kind) for name in spec.split(",")]


class _State(ctypes.Structure):
    """Mirror of ``seg_state`` in c/segment_loop.c (every field 8 bytes, so no padding)."""

    _fields_ = (_fields("n, mode, n_cmd, impulse, nl", _LL) + _fields("h, t", _D) + [("arm", FmuFace), ("obj", FmuFace)]
                + _fields("n_ao, n_oa", _LL) + _fields("a_out, o_in, o_out, a_in, imp, f_in, p_in, p_out, last, delta", _P)
                + _fields("q_at, qd_at, tau_at, pts_at", _LL) + [("ctrl", _Fn)]
                + _fields("c_q, c_qd, c_tm, c_qr, c_qdr, c_qddr, c_state, c_cmd, c_state_out", _P)
                + [("signal", _LL), ("ref", _Fn)] + _fields("r_x, r_refs, r_st, r_x_out, r_st_out, has_model", _P)
                + [("mom", _Fn)] + _fields("m_q, m_qd, m_mom, m_beta, o_r, o_p0, o_int, o_prev, o_base, o_work, "
                                           "o_started", _P)
                + _fields("o_dt, o_gain", _D) + _fields("kind, joint, hold_steps", _LL)
                + _fields("t0, duration, direction", _D) + _fields("q_from, q_to", _P)
                + _fields("s_sign, s_dist, s_speed, s_ramp, s_T", _D)
                + _fields("q_ref, qd_ref, qdd_ref, thresholds, count, level, errors", _P) + [("t_max", _D)]
                + _fields("traj_on, traj_every", _LL) + [("traj_count", _P)] + _fields("traj_fill, traj_cap, traj_width", _LL)
                + [("traj", _P)] + _fields("tr_q, tr_qd, tr_tau, tr_cmd, tr_qref, tr_pose, tr_contact, tr_signal", _LL)
                + _fields("pose_at, contact_at, fc_at, pc_at, truth_on, truth_fill, truth_cap", _LL)
                + _fields("truth_t, truth_marks, truth_flags, loaded_torque", _P) + [("worst_on", _LL)]
                + _fields("worst, reached", _P) + _fields("err_kind, err_fmu, err_index, err_status", _LL)
                + [("err_t", _D)] + _fields("periods, have_errors, timing", _LL)
                + _fields("t_arm, t_obj, t_coupling, t_ctrl, t_signal, t_record", _D)
                + [("localise", _LL), ("o_scratch", _P), ("ec", _P)])


class _Ec(ctypes.Structure):
    """Mirror of ``struct seg_ec`` in c/error_control.h (every field 8 bytes, so no padding)."""

    _fields_ = ([("on", _LL), ("get_state", _P * 2), ("set_state", _P * 2), ("state", _P * 2), ("saved_t", _D * 2)]
                + _fields("n_min, n_max, check, mode, steps, steps_start, known, settled_for", _LL)
                + _fields("rejected, refined, settled, substeps", _LL)
                + _fields("tol, floor, scale, h_prev, saved_h_prev, smallest, error_sum, impulse_sum", _D)
                + _fields("f_out, prev, saved_prev, y0, kept_arm_in, kept_obj_in, kept_last, history, links, "
                          "before, coarse_i, coarse_f, imp, force, run_links", _P))


#: The error-controlled coupling's scalars, as (field of _Ec, attribute of ErrorControlledCoSimulation).
_EC_SCALARS = [("mode", "_mode"), ("steps", "_steps"), ("steps_start", "_steps_start"), ("known", "_known"),
               ("settled_for", "_settled_for"), ("rejected", "rejected"), ("refined", "refined_periods"),
               ("settled", "settled_periods"), ("substeps", "substeps"), ("scale", "_scale"), ("h_prev", "_h_prev"),
               ("saved_h_prev", "_saved_h_prev"), ("smallest", "smallest"), ("error_sum", "error_sum"),
               ("impulse_sum", "impulse_sum")]


def _ec_face(sim, keep: list) -> _Ec:
    """The C view of an :class:`~octocosim.cosim.error_control.ErrorControlledCoSimulation` (its buffers)."""
    from ..cosim.error_control import CHECK

    e = _Ec()
    e.on, e.n_min, e.n_max, e.check, e.tol, e.floor = 1, sim.n_min, sim.n_max, CHECK, sim.tolerance, sim.floor
    for w, inst in enumerate((sim.arm, sim.obj)):
        v = "fmi2" if inst.fmi == 2 else "fmi3"
        fmu_state = "FMUstate" if inst.fmi == 2 else "FMUState"
        e.get_state[w] = ctypes.cast(getattr(inst.dll, f"{v}Get{fmu_state}"), _P).value
        e.set_state[w] = ctypes.cast(getattr(inst.dll, f"{v}Set{fmu_state}"), _P).value
    n2 = 2 * sim._n
    work = [np.zeros(5 * sim._n)] + [np.zeros(n2) for _ in range(4)] + [np.zeros(sim._n)]
    f_out = indices(sim._f_out, len(sim.obj.outputs))
    keep += [f_out] + work
    e.f_out = _ptr(f_out)
    e.prev, e.saved_prev, e.y0 = _ptr(sim._prev), _ptr(sim._saved_prev), _ptr(sim._y0)
    e.kept_arm_in, e.kept_obj_in, e.kept_last = (_ptr(a) for a in sim._kept)
    e.history, e.links = _ptr(sim._history), _ptr(sim._links)
    e.before, e.coarse_i, e.coarse_f, e.imp, e.force, e.run_links = (_ptr(a) for a in work)
    return e


def _ec_to_c(sim, e: _Ec) -> None:
    for field, attr in _EC_SCALARS:
        setattr(e, field, getattr(sim, attr))
    for w in range(2):
        handle, t = sim._states[w]
        e.state[w], e.saved_t[w] = handle.value, t


def _ec_from_c(sim, e: _Ec) -> None:
    for field, attr in _EC_SCALARS:
        setattr(sim, attr, type(getattr(sim, attr))(getattr(e, field)))
    for w in range(2):
        sim._states[w][0].value = e.state[w]
    sim._states = tuple((sim._states[w][0], e.saved_t[w]) for w in range(2))

#: The parts of a period the compiled loop times when profiling.
PARTS = ("t_arm", "t_obj", "t_coupling", "t_ctrl", "t_signal", "t_record")


BOUNDARY, MEASURED, TIME_LIMIT, BUFFER_FULL, ERROR = range(5)
_MOVES = {Phase.SWEEP: 1, Phase.SETTLE: 2, Phase.STRAIGHTEN: 3, Phase.UNWIND: 3}
_STATUS_WHAT = {3: "setting inputs", 5: "getting outputs", 12: "getting the FMU state", 13: "setting the FMU state"}


def segment_library():
    """The compiled segment loop (``native/c/segment_loop.c``, built on first use and cached)."""
    from ..native.c_library import packaged_library

    lib = packaged_library("segment_loop")
    lib.seg_run.argtypes = [ctypes.POINTER(_State)]
    lib.seg_run.restype = ctypes.c_longlong
    return lib


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def compiled_segments(loop, profile: bool = False):
    """A :class:`CompiledSegments` for `loop`, or None where some part of it has no C face.

    Parameters
    ----------
    loop : octocosim.run.loop.ControlLoop
        The loop to compile.
    profile : bool
        Time the parts of each compiled period (see :meth:`CompiledSegments.profile`).
    """
    from ..controller.impedance import JointImpedanceController
    from ..cosim.coupling import CoSimulation
    from ..cosim.error_control import ErrorControlledCoSimulation
    from ..grasp.detection import ModelSignal, ObserverSignal
    from .observers import GroundTruthRecorder, TrajectoryRecorder, WorstFreeMotionError

    compiled = (TrajectoryRecorder, GroundTruthRecorder, WorstFreeMotionError)
    if not (type(loop.sim) in (CoSimulation, ErrorControlledCoSimulation)
            and type(loop.controller) is JointImpedanceController
            and type(loop.signal) in (ModelSignal, ObserverSignal)
            and all(isinstance(o, compiled) or getattr(o, "acts_on_events_only", False) for o in loop.observers)):
        return None
    return CompiledSegments(loop, profile)


class CompiledSegments:
    """Runs `loop`'s periods in C between the sequence's events (see the module docstring).

    Parameters
    ----------
    loop : octocosim.run.loop.ControlLoop
        A loop every part of which has a C face (:func:`compiled_segments` checks).
    profile : bool
        Time the parts of each period (clock reads cost about 0.1 us a period).
    """

    def __init__(self, loop, profile: bool = False):
        from .observers import GroundTruthRecorder, TrajectoryRecorder, WorstFreeMotionError

        self.loop = loop
        self.lib = segment_library()
        sim, lay, n = loop.sim, loop.layout, loop.layout.n
        s = self.state = _State()
        s.n, s.n_cmd, s.h = n, sim.n_cmd, sim.h
        s.mode = 2 if sim.mode == "jacobi" else (0 if sim.order[0] == "arm" else 1)
        self._keep = []  # arrays the C side points into
        a_out, o_in, o_out, a_in = (self._array(indices(i, 10 ** 9)) for i in
                                    (sim._a_out, sim._o_in, sim._o_out, sim._a_in))
        s.n_ao, s.n_oa = len(a_out), len(a_in)
        s.a_out, s.o_in, s.o_out, s.a_in = (_ptr(a) for a in (a_out, o_in, o_out, a_in))
        s.impulse = int(sim.coupling == "impulse")
        if s.impulse:
            s.nl = sim._n
            n_obj_out = len(sim.obj.outputs)
            s.imp, s.f_in, s.p_in, s.p_out = (_ptr(self._array(indices(i, n_obj_out))) for i in
                                              (sim._imp, sim._f_in, sim._p_in, sim._p_out))
            s.last = _ptr(sim._last)
            s.delta = _ptr(self._array(np.zeros(5 * s.nl)))
        self._ec = _ec_face(sim, self._keep) if getattr(sim, "rollback", False) else None
        s.ec = ctypes.addressof(self._ec) if self._ec is not None else 0
        s.q_at, s.qd_at, s.tau_at, s.pts_at = lay.q.start, lay.qd.start, lay.tau.start, lay.points.start
        ctrl = loop.controller
        s.ctrl = _Fn(*ctrl._f.native())
        s.c_q, s.c_qd, s.c_tm, s.c_qr, s.c_qdr, s.c_qddr, s.c_state = (
            _ptr(b) for b in (ctrl._q, ctrl._qd, ctrl._tm, ctrl._qr, ctrl._qdr, ctrl._qddr, ctrl._state))
        s.c_cmd, s.c_state_out = _ptr(ctrl._out_cmd), _ptr(ctrl._out_state)
        self._signal_faces(loop.signal, n)
        self._periods = 0
        self._count = self._array(np.zeros(1, dtype=np.int64))
        self._level = self._array(np.zeros(1))
        self._errors = self._array(np.zeros(n))
        s.count, s.level, s.errors = _ptr(self._count), _ptr(self._level), _ptr(self._errors)
        self.trajectory = next((o for o in loop.observers if isinstance(o, TrajectoryRecorder)), None)
        self.truth = next((o for o in loop.observers if isinstance(o, GroundTruthRecorder)), None)
        self.worst = next((o for o in loop.observers if isinstance(o, WorstFreeMotionError)), None)
        self._recorder_faces(loop)
        s.timing = int(profile)

    def profile(self) -> dict:
        """Seconds spent so far in each part of the compiled periods (when built with ``profile=True``).

        Keys: ``arm`` and ``object`` (each FMU's inputs, doStep and outputs), ``coupling``,
        ``controller``, ``detector`` (the detector signal), ``recording``; and ``periods``.
        """
        s = self.state
        names = ("arm", "object", "coupling", "controller", "detector", "recording")
        out = {name: getattr(s, part) for name, part in zip(names, PARTS)}
        out["periods"] = self._periods
        return out

    def _array(self, a: np.ndarray) -> np.ndarray:
        self._keep.append(a)
        return a

    def _signal_faces(self, signal, n: int) -> None:
        s = self.state
        if hasattr(signal, "model"):
            s.signal = 0
            ref = signal.model
            s.ref = _Fn(*ref._f.native())
            s.r_x, s.r_refs, s.r_st = _ptr(ref._x), _ptr(ref._refs), _ptr(ref._st)
            s.r_x_out, s.r_st_out = _ptr(ref._out_x), _ptr(ref._out_st)
            self._has_model = self._array(np.zeros(1, dtype=np.int64))
            s.has_model = _ptr(self._has_model)
            if signal.localiser is not None:
                s.localise = 1
                s.o_scratch = _ptr(self._array(np.zeros(n)))
                self._observer_faces(signal.localiser, n)
        else:
            s.signal = 1
            self._observer_faces(signal.observer, n)

    def _observer_faces(self, obs, n: int) -> None:
        s = self.state
        s.mom = _Fn(*obs._f.native())
        s.m_q, s.m_qd, s.m_mom, s.m_beta = _ptr(obs._q), _ptr(obs._qd), _ptr(obs._mom), _ptr(obs._beta)
        s.o_dt, s.o_gain = obs.dt, obs.gain
        s.o_work = _ptr(self._array(np.zeros(n)))
        self._started = self._array(np.zeros(1, dtype=np.int64))
        s.o_started = _ptr(self._started)

    def _recorder_faces(self, loop) -> None:
        from ..physics.signals import block

        s = self.state
        olay = self._object_layout(loop)
        s.pose_at, s.contact_at = olay.pose.start, olay.in_contact.start
        s.fc_at, s.pc_at = olay.forces.start, olay.points.start
        if self.trajectory is not None:
            tr = self.trajectory
            cols = tr.table.columns
            joints = range(1, loop.layout.n + 1)
            s.traj_on, s.traj_every, s.traj_width = 1, tr.every, len(cols)
            s.traj_count = _ptr(tr.count)
            s.tr_q, s.tr_qd, s.tr_tau, s.tr_cmd, s.tr_qref = (
                block(cols, [f"{stem}{i}" for i in joints]).start for stem in ("q", "qd", "tau", "tau_cmd", "q_ref"))
            s.tr_pose = block(cols, ["object_x", "object_y", "object_heading"]).start
            s.tr_contact = block(cols, [f"contact{i}" for i in joints]).start
            s.tr_signal = block(cols, [f"{loop.signal.column}{i}" for i in joints]).start
        if self.truth is not None:
            s.truth_on = 1
            s.loaded_torque = _ptr(self._array(np.ascontiguousarray(self.truth.loaded_torque, dtype=float)))
        if self.worst is not None:
            s.worst_on = 1
            s.worst, s.reached = _ptr(self.worst.worst), _ptr(self.worst._reached)

    @staticmethod
    def _object_layout(loop):
        from ..physics.signals import ObjectLayout

        return ObjectLayout.from_names(loop.sim.obj.output_names)

    # -- one segment ----------------------------------------------------------------------
    def _before(self, t_max: float) -> None:
        """Point the C side at the sequence's current move and the observers' current buffers."""
        s, loop = self.state, self.loop
        sim, seq, m = loop.sim, loop.sequence, loop.sequence._move
        s.t, s.t_max = sim.t, t_max
        s.arm, s.obj = fmu_face(sim.arm), fmu_face(sim.obj)
        if self._ec is not None:
            _ec_to_c(sim, self._ec)
        s.kind, s.t0, s.duration = _MOVES[m.kind], m.t0, m.duration
        s.joint, s.direction = m.joint, m.direction
        s.q_ref, s.qd_ref, s.qdd_ref = _ptr(seq.q_ref), _ptr(seq.qd_ref), _ptr(seq.qdd_ref)
        s.q_from = _ptr(m.q_from) if m.q_from is not None else 0
        s.q_to = _ptr(m.q_to) if m.q_to is not None else 0
        if m.kind == Phase.SWEEP:
            f = m.profile
            s.s_sign, s.s_dist, s.s_speed, s.s_ramp, s.s_T = f.sign, f.distance, f.speed, f.ramp, f.duration
            det = seq.detector
            s.thresholds, s.hold_steps = _ptr(det.thresholds), det.hold_steps
            self._count[0], self._level[0] = det._count, det.level
        signal = loop.signal
        if s.signal == 0:
            self._has_model[0] = signal._q_model is not None
        if s.signal == 1 or s.localise:
            obs = signal.observer if s.signal == 1 else signal.localiser
            s.o_r, s.o_p0, s.o_int, s.o_prev = _ptr(obs.r), _ptr(obs._p0), _ptr(obs._integral), _ptr(obs._prev)
            s.o_base = _ptr(signal._base)
            self._started[0] = obs._started
        for arr in (seq.q_ref, seq.qd_ref, seq.qdd_ref):
            assert arr.dtype == np.float64 and arr.flags.c_contiguous
        if self.trajectory is not None:
            block, fill = self.trajectory.table.open_block()
            s.traj, s.traj_fill, s.traj_cap = _ptr(block), fill, len(block)
        if self.truth is not None:
            t_block, fill = self.truth._t.open_block()
            m_block, _ = self.truth._marks.open_block()
            f_block, _ = self.truth._flags.open_block()
            s.truth_t, s.truth_marks, s.truth_flags = _ptr(t_block), _ptr(m_block), _ptr(f_block)
            s.truth_fill, s.truth_cap = fill, len(t_block)

    def _after(self) -> None:
        """Hand what the C side changed back to the Python objects."""
        s, loop = self.state, self.loop
        sim = loop.sim
        sim.t, sim.arm.t, sim.obj.t = s.t, s.arm.t, s.obj.t
        if self._ec is not None:
            _ec_from_c(sim, self._ec)
        m = loop.sequence._move
        if m.kind == Phase.SWEEP:
            det = loop.sequence.detector
            det._count, det.level = int(self._count[0]), float(self._level[0])
        signal = loop.signal
        if s.signal == 0:
            signal._q_model = signal.model._x[:loop.layout.n] if self._has_model[0] else None
        if s.signal == 1 or s.localise:
            (signal.observer if s.signal == 1 else signal.localiser)._started = bool(self._started[0])
        if self.trajectory is not None:
            self.trajectory.table.filled(s.traj_fill)
        if self.truth is not None:
            for table in (self.truth._t, self.truth._marks, self.truth._flags):
                table.filled(s.truth_fill)

    def run_until_done(self, t_max: float, limit_name: str) -> None:
        """:meth:`ControlLoop.run_until_done`, with the periods between events in C.

        Parameters
        ----------
        t_max : float
            Simulated time at which to stop with :class:`~octocosim.run.loop.TimeLimit`.
        limit_name : str
            What `t_max` is called in the message.
        """
        from .loop import TimeLimit

        loop, s = self.loop, self.state
        while loop.sequence.phase != Phase.DONE:
            if loop.sequence._move is None:
                loop.period()
                continue
            self._before(t_max)
            code = self.lib.seg_run(ctypes.byref(s))
            self._periods += s.periods
            self._after()
            if code == BOUNDARY:
                loop.period()
            elif code == MEASURED:
                loop.period(errors=self._errors.copy() if s.have_errors else None, measured=True)
            elif code == TIME_LIMIT:
                raise TimeLimit(f"simulated time reached {limit_name} = {t_max} s")
            elif code == ERROR:
                raise self._error()
            elif code != BUFFER_FULL:
                raise OctocosimError(f"compiled segment loop: unknown return code {code}")

    def _error(self) -> Exception:
        s = self.state
        sim = self.loop.sim
        inst = sim.arm if s.err_fmu == 0 else sim.obj
        inst.t = s.err_t
        k = s.err_kind
        if k == 1:
            return FMUError(f"{inst.label}: input {inst.input_names[s.err_index]} is {inst.inputs[s.err_index]} "
                            f"at t={inst.t:.4f} s")
        if k == 2:
            return FMUError(f"{inst.label}: output {inst.output_names[s.err_index]} is "
                            f"{inst.outputs[s.err_index]} at t={inst.t:.4f} s")
        if k in (3, 4, 5, 12, 13):
            what = _STATUS_WHAT.get(k) or f"doStep({inst.t:.4f}, {s.h:g})"
            try:
                inst.check(int(s.err_status), what)
            except FMUError as e:
                return e
        return OctocosimError(f"compiled segment loop: a compiled function failed at t={s.err_t:.4f} s")
