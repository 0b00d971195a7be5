"""``octocosim run``: a scenario from files to results.

Builds (or takes from the cache) the arm and object FMUs, calibrates the
contact detector on free motion, runs the Octograsp sequence at every base
position through the co-simulation master, reconstructs the object with the
inverse convex hull after every attempt, and writes the results directory.

Nothing is lost when a run fails part-way: whatever was gathered is
written, and ``summary.json`` says where (time, position, attempt, phase)
and why the run stopped.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from .control import arm_parameter, joint_levers
from .errors import OctocosimError
from .hull import reconstruct

__all__ = ["run_scenario", "Run", "rotate_pose_about"]


def rotate_pose_about(pose, centre, angle: float) -> tuple[float, float, float]:
    """Pose rotated by `angle` about the point `centre`.

    Examples
    --------
    >>> [round(v, 9) + 0.0 for v in rotate_pose_about((0.0, 0.0, 0.0), (0.2, 0.1), math.pi)]
    [0.4, 0.2, 3.141592654]
    """
    c, s = math.cos(angle), math.sin(angle)
    dx, dy = pose[0] - centre[0], pose[1] - centre[1]
    return (centre[0] + c * dx - s * dy, centre[1] + s * dx + c * dy, pose[2] + angle)


class Run:
    """One scenario run: set-up, the stepping loop, and what it gathered.

    Most users call :func:`run_scenario`; tests and notebooks may drive a
    :class:`Run` directly to inspect its state.
    """

    def __init__(self, scenario, progress: bool = False):
        from .arm import load_arm
        from .contact import load_object, object_model

        self.scenario = sc = scenario
        self.progress = progress
        self.arm = load_arm(sc.resolve("arm"), base_pose=tuple(sc.base_pose))
        self.object_spec = load_object(sc.resolve("object"))
        self.n = self.arm.n
        self.arm_model = self.arm.ode_model()
        radius = arm_parameter(self.arm, "radius")
        self.object_model = object_model(self.object_spec, self.n)
        self._object_params = dict(self.object_spec.parameter_items(self.n, link_radius=radius))
        self.h = sc.simulation.step
        self.rng = np.random.default_rng(sc.sequence.seed)
        self.status = "running"
        self.where: dict = {}
        self.attempts: list[dict] = []
        self.reconstructions: list[dict] = []
        self.rows: list[np.ndarray] = []
        self.truth: list[np.ndarray] = []
        self.base_poses: list[tuple] = []  # where the base was meant to be (what the arm believes)
        self.true_base_poses: list[tuple] = []
        self.position_start_times: list[float] = []  # where it was (differs by sequence.base_position_error)
        self.thresholds = None
        self.wall_time = 0.0
        self.sim_time = 0.0

    # -- FMUs -------------------------------------------------------------------
    def _fmu_paths(self, kind: str) -> tuple[Path, Path]:
        from .fmu import build_fmu

        v = self.scenario.simulation.fmi_version
        return build_fmu(self.arm_model, v, kind), build_fmu(self.object_model, v, kind)

    def _arm_start(self, base_pose, q0) -> dict:
        values = {v.name: v.start for v in self.arm_model.parameters}
        values.update({"base.x": base_pose[0], "base.y": base_pose[1], "base.heading": base_pose[2]})
        values.update({f"q[{i + 1}]": float(q) for i, q in enumerate(q0)})
        values.update({f"qd[{i + 1}]": 0.0 for i in range(self.n)})
        values.update({f"tau_motor[{i + 1}]": 0.0 for i in range(self.n)})
        return values

    def _object_start(self, pose) -> dict:
        x, y, th = pose
        values = dict(self._object_params)
        values.update({v.name: 0.0 for v in self.object_model.states})
        values.update({"x": x, "y": y, "heading": th})
        return values

    def _make_simulation(self, base_pose, q0, object_pose):
        """The coupled simulation the scenario asks for, initialised."""
        from .master import CoSimulation, FMUInstance, ModelExchangeSimulation

        s = self.scenario.simulation
        arm_start = self._arm_start(base_pose, q0)
        obj_start = self._object_start(object_pose)
        if s.mode == "direct":
            from .direct import DirectSimulation

            return DirectSimulation(self.arm_model, self.object_model, arm_start, obj_start, self.h, substeps=8)
        kind = "me" if s.mode == "model-exchange" else "cs"
        arm_path, obj_path = self._fmu_paths(kind)
        arm = FMUInstance(arm_path, kind, arm_start, [v.name for v in self.arm_model.inputs],
                          [v.name for v in self.arm_model.outputs], instance_name="arm")
        from .master import impulse_names

        obj = FMUInstance(obj_path, kind, obj_start, [v.name for v in self.object_model.inputs],
                          [v.name for v in self.object_model.outputs] + impulse_names(self.n),
                          instance_name="object")
        if kind == "me":
            return ModelExchangeSimulation(arm, obj, self.h, self.n, rtol=s.me_rtol)
        return CoSimulation(arm, obj, self.h, self.n, mode=s.mode, order=s.order)

    @staticmethod
    def _free(sim) -> None:
        for inst in (getattr(sim, "arm", None), getattr(sim, "obj", None)):
            if inst is not None:
                inst.free()

    # -- controller and detector ------------------------------------------------
    def _controller(self):
        """The arm's controller and the detector's signal (:class:`_ModelSignal`, same law and gains,
        or :class:`_ObserverSignal`), as ``detection.method`` says."""
        from .control import JointImpedanceController, impedance_gains

        c = self.scenario.controller
        gains = impedance_gains(self.arm, c.tip_stiffness, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd,
                                c.damping_inertia)
        d = self.scenario.detection
        signal = (_ModelSignal(self.arm, gains, self.h, c.feed_forward) if d.method == "reference_model"
                  else _ObserverSignal(self.arm, self.h, d.observer_gain))
        return JointImpedanceController(self.arm, gains, self.h, feed_forward=c.feed_forward), signal

    def _move_time(self, q_from, q_to) -> float:
        from .control import move_time

        return move_time(self.arm, q_from, q_to, self.scenario.sequence.torque_budget)

    def _sweep_speeds(self) -> np.ndarray:
        """Each joint's sweep speed: joint_speed, or less where the tip would pass tip_speed."""
        seq = self.scenario.sequence
        speed = np.full(self.n, seq.joint_speed)
        if seq.tip_speed is not None:
            speed = np.minimum(speed, seq.tip_speed / joint_levers(self.arm))
        return speed

    def _sweep_limits(self) -> np.ndarray:
        limit = arm_parameter(self.arm, "q_max") - 0.05
        if self.scenario.sequence.sweep_limit is not None:
            limit = np.minimum(limit, self.scenario.sequence.sweep_limit)
        return limit

    def calibrate(self) -> np.ndarray:
        """Detection thresholds from a free-motion run of the arm alone.

        Each joint sweeps as in a grasp with contact forces zero; a joint's
        threshold is ``margin`` times the largest error between the reference
        model and the measured angle seen at that joint while it or a joint
        before it moved, plus ``floor`` (scenario ``detection``).
        """
        from .octograsp import ContactDetector, OctograspSequence

        d = self.scenario.detection
        if d.threshold != "auto":
            self.thresholds = np.full(self.n, float(d.threshold))
            return self.thresholds
        # The same coupled simulation, with the object far out of reach.
        far = tuple(self.scenario.object_pose)
        sim = self._make_simulation((0.0, 0.0, 0.0), np.zeros(self.n), (far[0] + 100.0, far[1], far[2]))
        try:
            ctrl, signal = self._controller()
            cfg = self.scenario.sequence.model_copy(update={"attempts_per_position": 1})
            # One sweep per joint over at most 1 rad shows the free-motion error without a full attempt's cost.
            seq = OctograspSequence(self.n, cfg, ContactDetector(np.full(self.n, np.inf)),
                                    np.minimum(self._sweep_limits(), 1.0), self._move_time, self._sweep_speeds())
            seq.start_position(0.0, np.zeros(self.n), 0)
            worst = np.zeros(self.n)
            n = self.n
            out = sim.arm_outputs
            signal.reset(out[:n], out[n:2 * n], out[2 * n:3 * n])
            while seq.phase != "done" and sim.t < 600.0:
                out = sim.arm_outputs
                q, qd, tau = out[:n], out[n:2 * n], out[2 * n:3 * n]
                errors = signal.measure(q, qd, tau)
                q_ref, qd_ref, qdd_ref = seq.step(sim.t, q, errors=errors)
                if seq.event == "sweep_started":
                    signal.restart(q, qd, tau, ctrl.state)
                j = seq.moving_joint
                if j >= 0 and errors is not None and seq.event != "sweep_started":
                    worst[j:] = np.maximum(worst[j:], np.abs(errors[j:]))
                cmd = ctrl(q, qd, tau, q_ref, qd_ref, qdd_ref)
                signal.advance(q_ref, qd_ref, qdd_ref, seq.phase == "sweep")
                sim.step(cmd)
        finally:
            self._free(sim)
        self.free_motion_error = worst
        self.thresholds = d.margin * worst + d.floor
        return self.thresholds

    # -- the run ----------------------------------------------------------------
    def _say(self, text: str) -> None:
        if self.progress:
            print(text, file=sys.stderr, flush=True)

    def execute(self) -> None:
        """Run the whole sequence; failures are recorded, not raised."""
        from .octograsp import ContactDetector, OctograspSequence

        sc = self.scenario
        seq_cfg = sc.sequence
        n = self.n
        t_wall = time.perf_counter()
        sim = None
        try:
            self.calibrate()
            self._say(f"detection thresholds ({sc.detection.unit}): "
                      f"{np.array2string(self.thresholds, precision=4)}")
            detector = ContactDetector(self.thresholds, sc.detection.hold_steps)
            self.sequence = seq = OctograspSequence(n, seq_cfg, detector, self._sweep_limits(), self._move_time,
                                                    self._sweep_speeds())
            ctrl, signal = self._controller()
            # Truth for scoring: a contact torque about the moving joint that the detector should see.
            self._loaded_torque = (ctrl.gains.stiffness * self.thresholds if sc.detection.unit == "rad"
                                   else self.thresholds)
            self._f_out = self.object_model.index("outputs", "f_contact[1].x")
            base = tuple(sc.base_pose)
            q0 = self._initial_configuration()
            sim = self.sim = self._make_simulation(base, q0, sc.object_pose)
            self.true_initial = self.object_spec.polygon(sc.object_pose)
            n_obj_pose = 3
            k = self.object_model.index("outputs", "in_contact[1]")
            flags = slice(k, k + n)
            rec_every = sc.simulation.record_every
            step = 0
            last_phase = None
            for position in range(seq_cfg.positions):
                if position > 0:
                    base, true_base = self._next_base(position)
                    q0 = self._initial_configuration()
                    sim.reset_arm(self._arm_start(true_base, q0))
                    ctrl.reset()
                else:
                    true_base = base
                self.position_start_times.append(sim.t)
                self.base_poses.append(tuple(float(b) for b in base))
                self.true_base_poses.append(tuple(float(b) for b in true_base))
                seq.start_position(sim.t, sim.arm_outputs[:n], position)
                out = sim.arm_outputs
                signal.reset(out[:n], out[n:2 * n], out[2 * n:3 * n])
                while seq.phase != "done":
                    t = sim.t
                    if t >= sc.simulation.max_time:
                        raise _Stop(f"simulated time reached simulation.max_time = {sc.simulation.max_time} s")
                    out = sim.arm_outputs
                    q, qd, tau = out[:n], out[n:2 * n], out[2 * n:3 * n]
                    errors = signal.measure(q, qd, tau)
                    q_ref, qd_ref, qdd_ref = seq.step(t, q, errors=errors)
                    if seq.event == "sweep_started":
                        signal.restart(q, qd, tau, ctrl.state)
                    elif seq.event == "attempt_done":
                        self._record_attempt(t, position, seq.attempt, base)
                    key = (seq.phase, seq.moving_joint, seq.attempt)
                    if key != last_phase:
                        last_phase = key
                        if seq.phase == "sweep":
                            self._say(f"t={t:8.3f} s  position {position + 1}/{seq_cfg.positions}  "
                                      f"attempt {seq.attempt + 1}/{seq_cfg.attempts_per_position}  "
                                      f"joint {seq.moving_joint + 1} sweeping")
                    record = step % rec_every == 0
                    if record:  # before advance: the model's prediction for this period
                        recorded_signal = signal.recorded(q)
                    cmd = ctrl(q, qd, tau, q_ref, qd_ref, qdd_ref)
                    signal.advance(q_ref, qd_ref, qdd_ref, seq.phase == "sweep")
                    objo = sim.object_outputs
                    self.truth.append(np.concatenate(([t, seq.moving_joint, self._loaded(seq.moving_joint, out, objo)],
                                                      objo[flags])))
                    if record:
                        self.rows.append(np.concatenate(([t], q, qd, tau, cmd, q_ref, objo[:n_obj_pose],
                                                         objo[flags], recorded_signal)))
                    sim.step(cmd)
                    step += 1
                self._say(f"t={sim.t:8.3f} s  position {position + 1} done")
            self.status = "completed"
        except (_Stop, OctocosimError) as e:
            self.status = "failed"
            self.where = {**self._where(sim), "reason": str(e)}
            self._say(f"run stopped: {e}")
        except KeyboardInterrupt:
            self.status = "interrupted"
            self.where = {**self._where(sim), "reason": "interrupted by the user (Ctrl-C)"}
        finally:
            self.wall_time = time.perf_counter() - t_wall
            self.sim_time = sim.t if sim is not None else 0.0
            self.final_object_pose = (tuple(float(v) for v in sim.object_outputs[:3]) if sim is not None
                                      else tuple(self.scenario.object_pose))
            if sim is not None:
                self._free(sim)

    def _where(self, sim) -> dict:
        """Where the run is: simulated time, position, attempt, phase and moving joint (1-based)."""
        seq = getattr(self, "sequence", None)
        if sim is None or seq is None:
            return {"t": 0.0, "phase": "set-up or calibration"}
        return {"t": round(sim.t, 6), "position": seq.position + 1, "attempt": seq.attempt + 1,
                "phase": seq.phase, "joint": seq.moving_joint + 1}

    def _loaded(self, j: int, arm_out: np.ndarray, obj_out: np.ndarray) -> float:
        """1 if the true contact torque about moving joint `j` (0-based) reaches K_j times its threshold.

        For evaluation only: it reads the object model's forces, which the
        sequence never sees.
        """
        if j < 0:
            return 0.0
        n = self.n
        k = self._f_out
        f = obj_out[k:k + 2 * n].reshape(n, 2)[j:]
        p = obj_out[k + 2 * n:k + 4 * n].reshape(n, 2)[j:]
        pivot = arm_out[3 * n + 2 * j:3 * n + 2 * j + 2]
        r = p - pivot
        torque = float(np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]))
        return 1.0 if abs(torque) >= self._loaded_torque[j] else 0.0

    def _initial_configuration(self) -> np.ndarray:
        a = self.scenario.sequence.initial_amplitude
        # Clockwise only: the object lies on the counter-clockwise side of the straight arm.
        return -a * self.rng.random(self.n)

    def _object_estimate(self) -> tuple[float, float]:
        if self.reconstructions:
            c = self.reconstructions[-1]["polygon"].centroid
            return (c.x, c.y)
        return tuple(self.scenario.object_pose[:2])

    def _next_base(self, position: int):
        """Planned and actual base pose for base position `position` (0-based).

        The first pose is rotated by ``position * position_angle`` about the
        object's current estimate (the centroid of the latest
        reconstruction).  The estimate of a partly seen object is biased, so
        if the straightened arm would then come closer to the current model
        of the object than ``sequence.base_clearance``, the base is moved
        out, to the arm's clockwise side, until it clears.  The actual pose
        differs from the plan by ``sequence.base_position_error``, which the
        arm does not know about.
        """
        from shapely.geometry import LineString

        sc = self.scenario
        plan = rotate_pose_about(tuple(sc.base_pose), self._object_estimate(), position * sc.sequence.position_angle)
        recs = [r for r in self.reconstructions if "polygon" in r]
        if recs:
            model = recs[-1]["polygon"]
            reach = float(np.sum(arm_parameter(self.arm, "length")))
            radius = float(np.max(arm_parameter(self.arm, "radius")))
            x, y, h = plan
            c, s_ = math.cos(h), math.sin(h)
            for _ in range(100):
                gap = LineString([(x, y), (x + reach * c, y + reach * s_)]).distance(model) - radius
                if gap >= sc.sequence.base_clearance:
                    break
                step = sc.sequence.base_clearance - gap + 1e-4
                x, y = x + step * s_, y - step * c
            plan = (x, y, h)
        err = sc.sequence.base_position_error
        return plan, (plan[0] + err[0], plan[1] + err[1], plan[2] + err[2])

    def _record_attempt(self, t: float, position: int, attempt: int, base) -> None:
        from .evaluate import area_error

        n = self.n
        true_pts = self.sim.arm_outputs[3 * n:3 * n + 2 * (n + 1)].reshape(n + 1, 2).copy()
        q = self.sim.arm_outputs[:n].copy()
        # What the arm knows: its joint angles and where it believes its base is.
        pts = np.asarray(self.arm.link_points(q, base_pose=tuple(base)), dtype=float)
        # The arm as it stood at each contact this attempt detected, seen from the same believed base.
        touched = [np.asarray(self.arm.link_points(np.asarray(d.q), base_pose=tuple(base)), dtype=float).tolist()
                   for d in self.sequence.detections if (d.position, d.attempt) == (position, attempt)]
        self.attempts.append({"position": position + 1, "attempt": attempt + 1, "t": t,
                              "base_pose": [float(b) for b in base], "q": q.tolist(), "points": pts.tolist(),
                              "true_points": true_pts.tolist(), "contact_points": touched})
        hull = self.scenario.hull
        contacts = ([np.array(c) for a in self.attempts for c in a["contact_points"]]
                    if hull.configurations == "contacts" else [])
        try:
            res = reconstruct([np.array(a["points"]) for a in self.attempts], hull.points_per_link, hull.a_exp,
                              radius=arm_parameter(self.arm, "radius"), contacts=contacts)
        except OctocosimError as e:
            self.reconstructions.append({"after_attempt": len(self.attempts), "error": str(e)})
            return
        final = self.object_spec.polygon(self.sim.object_outputs[:3])
        self.reconstructions.append({
            "after_attempt": len(self.attempts), "position": position + 1, "t": t, "polygon": res.polygon,
            "origin": res.origin.tolist(), "a_exp": res.a_exp,
            "area_error_initial": area_error(res.polygon, self.true_initial),
            "area_error_final": area_error(res.polygon, final)})
        self._say(f"t={t:8.3f} s  attempt {len(self.attempts)} recorded: area error "
                  f"{self.reconstructions[-1]['area_error_initial']:.1f} % (initial pose)")


class _ModelSignal:
    """The detector's errors by model reference: predicted minus measured angles (rad).

    The reference model restarts from the measured state at each sweep and
    predicts only while a joint sweeps.  Both signal classes give errors
    positive where a joint is held back in its positive direction.
    """

    def __init__(self, arm, gains, dt: float, feed_forward: bool):
        from .control import ReferenceModel

        self.model = ReferenceModel(arm, gains, dt, feed_forward=feed_forward)
        self._q_model = None

    def reset(self, q, qd, tau) -> None:
        """The arm was (re)placed, untouched, at the measured state."""
        self._q_model = None

    def measure(self, q, qd, tau):
        """The errors at this period (None while the model has no prediction)."""
        return None if self._q_model is None else self._q_model - q

    def restart(self, q, qd, tau, controller_state) -> None:
        """A sweep begins: the model takes the measured state."""
        self.model.sync(q, qd, tau, controller_state)

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        """After the controller: predict the next period, only while a joint sweeps."""
        self._q_model = self.model.step(q_ref, qd_ref, qdd_ref) if sweeping else None

    def recorded(self, q) -> np.ndarray:
        """The trajectory's detection columns: the model's angles (the measured ones when idle)."""
        return q if self._q_model is None else self._q_model.copy()


class _ObserverSignal:
    """The detector's errors by momentum observer: minus the change of the estimated
    external joint torques since the sweep began (N.m), so contacts that were
    already pressing when it began do not count again."""

    def __init__(self, arm, dt: float, gain: float):
        from .observer import MomentumObserver

        self.observer = MomentumObserver(arm, dt, gain)
        self._base = np.zeros(arm.n)

    def reset(self, q, qd, tau) -> None:
        self.observer.reset(q, qd, tau)
        self._base = self.observer.r.copy()

    def measure(self, q, qd, tau):
        return self._base - self.observer.update(q, qd, tau)

    def restart(self, q, qd, tau, controller_state) -> None:
        self._base = self.observer.r.copy()

    def advance(self, q_ref, qd_ref, qdd_ref, sweeping: bool) -> None:
        pass  # the observer only reads measurements

    def recorded(self, q) -> np.ndarray:
        return self.observer.r.copy()


class _Stop(Exception):
    pass


def run_scenario(path, out_dir=None, progress: bool = True, overrides: dict | None = None) -> dict:
    """Run a scenario file and write its results directory.

    Parameters
    ----------
    path : path-like
        Scenario YAML.
    out_dir : path-like, optional
        Results directory (default ``results/<scenario name>``).
    progress : bool
        Print progress lines (position, attempt, joint, simulated time) to stderr.
    overrides : dict, optional
        Dotted scenario fields to replace, e.g. ``{"sequence.positions": 1}``.

    Returns
    -------
    dict
        The summary also written to ``summary.json``.
    """
    from .report import write_results
    from .scenario import load_scenario

    scenario = load_scenario(path, overrides=overrides)
    out = Path(out_dir) if out_dir else Path("results") / scenario.name
    out.mkdir(parents=True, exist_ok=True)
    run = Run(scenario, progress=progress)
    run.execute()
    summary = write_results(run, out)
    if progress:
        from .report import print_summary

        print_summary(summary, out)
    return summary
