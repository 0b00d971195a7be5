"""A scenario run: calibration, then the Octograsp at every base position, to a :class:`RunResult`.

Builds (or takes from the cache) the arm and object FMUs, calibrates the
contact detector on free motion, runs the Octograsp sequence at every base
position through the control loop, and reconstructs the object after every
attempt.  A run that fails part-way keeps what it gathered and says where
(time, position, attempt, phase) and why it stopped;
:func:`octocosim.results.directory.run_scenario` writes it all to a results
directory.
"""

from __future__ import annotations

import sys
import time
import traceback

import numpy as np

from ..errors import OctocosimError, Terminated, raise_if_signalled
from .loop import ControlLoop, TimeLimit
from .result import RunResult

__all__ = ["ScenarioRun", "simulate"]


class ScenarioRun:
    """One scenario run: calibration, then every base position through the control loop.

    Most users call :func:`octocosim.run_scenario` (or :func:`simulate` for
    the typed result without files); tests and notebooks may subclass it to replace
    :meth:`controller` or :meth:`calibrate`.

    Parameters
    ----------
    scenario : octocosim.files.scenario.Scenario
        A validated scenario.
    progress : bool
        Print progress lines to stderr.
    profile : bool
        Time the parts of the compiled control periods (``RunResult.profile``).
    """

    def __init__(self, scenario, progress: bool = False, profile: bool = False):
        from .scene import Scene

        self.scene = Scene(scenario)
        self.scenario = self.scene.scenario   # with the derived defaults
        self.progress = progress
        self.profile = profile
        self.rng = np.random.default_rng(scenario.sequence.seed)

    def controller(self):
        """The arm's controller and the detector's signal (see :meth:`Scene.controller`)."""
        return self.scene.controller()

    def calibrate(self):
        """The detection thresholds (:func:`octocosim.run.calibration.calibrate`).

        Taken from the build cache, or stored there, unless a subclass replaces :meth:`controller`
        (the cache's key knows only the scene's own controller).
        """
        from .calibration import calibrate

        if type(self).controller is ScenarioRun.controller:
            return calibrate(self.scene, progress=self.progress, cache=True)
        return calibrate(self.scene, self.controller, progress=self.progress)

    def _say(self, text: str) -> None:
        if self.progress:
            print(text, file=sys.stderr, flush=True)

    def _initial_configuration(self) -> np.ndarray:
        a = self.scenario.sequence.initial_amplitude
        # Clockwise only: the object lies on the counter-clockwise side of the straight arm.
        return -a * self.rng.random(self.scene.n)

    def execute(self) -> RunResult:
        """Run the whole scenario; failures are recorded in the result, not raised.

        The result's status is ``completed`` (with a model of the object),
        ``no_reconstruction`` (the sequence finished but no attempt gave a
        model), ``failed`` (an error stopped it, with where and why; an
        unexpected exception is recorded with its traceback) or
        ``interrupted`` (Ctrl-C or SIGTERM).  The FMU instances are freed on
        every path.
        """
        sc, scene = self.scenario, self.scene
        result = RunResult(sc, scene.n, true_initial=scene.object_spec.polygon(sc.object_pose),
                           derived_defaults=dict(scene.derived))
        t_wall, t_cpu = time.perf_counter(), time.process_time()
        sim = seq = loop = None
        try:
            raise_if_signalled()
            if sc.detection.threshold == "auto":
                self._say(f"calibrating the contact detector on free motion (at most "
                          f"{min(sc.detection.calibration_time, sc.simulation.max_time):g} s simulated)")
            result.calibration = cal = self.calibrate()
            self._say(f"detection thresholds ({sc.detection.unit}): {np.array2string(cal.thresholds, precision=4)}")
            from ..grasp.detection import ContactDetector

            seq = scene.sequence(ContactDetector(cal.thresholds, sc.detection.hold_steps))
            result.sweeps, result.detections = seq.sweeps, seq.detections
            ctrl, signal = self.controller()
            sim = scene.simulation(tuple(sc.base_pose), self._initial_configuration(), sc.object_pose)
            loop = ControlLoop(sim, scene.arm_layout, ctrl, signal, seq, self._observers(result, ctrl, cal, signal),
                               compiled=sc.simulation.loop == "compiled", profile=self.profile)
            self._explore(result, loop)
            raise_if_signalled()
            result.status = "completed"
        except (TimeLimit, OctocosimError) as e:
            self._stop(result, "failed", sim, seq, str(e))
        except KeyboardInterrupt as e:
            self._stop(result, "interrupted", sim, seq, "terminated by signal SIGTERM" if isinstance(e, Terminated)
                       else "interrupted by the user (Ctrl-C)")
        except Exception as e:  # a bug, or an input no check foresaw: the run keeps what it gathered all the same
            self._stop(result, "failed", sim, seq, f"internal error: {type(e).__name__}: {' '.join(str(e).split())}")
            result.stopped["traceback"] = traceback.format_exc()
        finally:
            result.wall_time = time.perf_counter() - t_wall
            result.cpu_time = time.process_time() - t_cpu
            result.sim_time = sim.t if sim is not None else 0.0
            result.final_object_pose = (tuple(float(v) for v in sim.object_outputs[scene.object_layout.pose])
                                        if sim is not None else tuple(sc.object_pose))
            if sim is not None:
                result.coupling = sim.statistics() if hasattr(sim, "statistics") else {}
                scene.free(sim)
            if loop is not None:
                result.profile = loop.profile()
            truth = getattr(self, "_truth", None)
            result.truth = truth.table() if truth is not None else None
        if result.status == "completed" and sc.hull.motion and self._evidence is not None:
            from .motion_report import motion_report

            self._say("estimating the object's motion from the touch evidence")
            try:
                poses = self._evidence.true_poses
                truth = scene.object_spec.polygon(poses[0]) if poses else None
                result.motion = motion_report(self._evidence, float(np.max(scene.radius)), truth) or {}
            except Exception as e:  # an estimate that fails must not cost the run
                result.motion = {"error": f"{type(e).__name__}: {' '.join(str(e).split())}"}
        if result.status == "completed" and not result.models:
            failures = "; ".join(sorted({str(r.get("error", "no model")) for r in result.reconstructions}))
            result.status = "no_reconstruction"
            result.stopped = {"t": round(result.sim_time, 6), "phase": "done",
                              "reason": "the sequence finished but no attempt gave a model of the object"
                                        + (f" ({failures})" if failures else " (no attempt was recorded)")}
            self._say(f"no reconstruction: {result.stopped['reason']}")
        return result

    def _stop(self, result: RunResult, status: str, sim, seq, reason: str) -> None:
        result.status = status
        result.stopped = {**self._where(sim, seq), "reason": reason}
        self._say(f"run stopped: {reason}")

    def _observers(self, result: RunResult, ctrl, cal, signal) -> list:
        from .attempts import AttemptRecorder
        from .evidence_recorder import EvidenceRecorder
        from .observers import GroundTruthRecorder, Progress, TrajectoryRecorder

        sc, scene = self.scenario, self.scene
        truth = GroundTruthRecorder(scene, scene.loaded_torque(ctrl.gains, cal.thresholds))
        trajectory = TrajectoryRecorder(scene, signal.column, sc.simulation.record_every)
        self._evidence = (EvidenceRecorder(scene, trajectory.table, noise=self._torque_noise(cal),
                                           localise_from=self.scenario.hull.localise_from)
                          if scene.gathers_evidence else None)
        result.evidence = self._evidence
        self._attempts = AttemptRecorder(scene, result.true_initial, self._evidence)
        result.attempts, result.reconstructions = self._attempts.attempts, self._attempts.reconstructions
        result.touch_models = self._attempts.touch_models
        result.trajectory = trajectory.table
        self._truth = truth
        progress = ([Progress(sc.sequence.positions, sc.sequence.attempts_per_position, self._attempts)]
                    if self.progress else [])
        gather = [self._evidence] if self._evidence is not None else []
        return [*gather, self._attempts, *progress, truth, trajectory]

    def _explore(self, result: RunResult, loop: ControlLoop) -> None:
        """Every base position of the budget, planned or on the paper's schedule."""
        sc = self.scenario
        planned = sc.sequence.planner == "planned"
        loop.sequence.abandon_without_contact = planned
        counted = replanned = position = 0
        while counted < sc.sequence.positions:
            raise_if_signalled()
            before = self._attempts.latest_model()
            self._start_position(result, loop, position)
            loop.run_until_done(sc.simulation.max_time, "simulation.max_time")
            position += 1
            if loop.sequence.abandoned and replanned < sc.sequence.replans:
                replanned += 1
                self._say(f"position {position}: no contact; re-planning")
                result.replanned_positions.append(position)
                continue
            counted += 1
            after = self._attempts.latest_model()
            if planned and sc.sequence.converge > 0 and before is not None and after is not None and after.area > 0:
                change = float(before.symmetric_difference(after).area / after.area)
                if change < sc.sequence.converge:
                    result.converged = {"position": position, "change": change}
                    self._say(f"position {position} changed the model by {100 * change:.2f} %: converged")
                    break

    def _torque_noise(self, cal) -> float:
        """``hull.torque_noise``: as given, or the observer's calibrated free-motion error (at least 1e-4 N.m)."""
        sc = self.scenario
        if sc.hull.torque_noise != "auto":
            return float(sc.hull.torque_noise)
        worst = cal.free_motion_error if sc.detection.method == "momentum_observer" else np.zeros(0)
        return max(float(np.max(worst, initial=0.0)), 1e-4)

    def _start_position(self, result: RunResult, loop: ControlLoop, position: int) -> None:
        """Place the base for `position` (0-based), reset the arm there, and begin the sequence."""
        from .base_placement import arm_reach, next_base_pose, planned_base_pose

        sc, sim = self.scenario, loop.sim
        if position == 0:
            base = true_base = tuple(sc.base_pose)
        else:
            plan = None
            if sc.sequence.planner == "planned" and self._attempts.touch_models:
                plan = planned_base_pose(self.scene, self._attempts.touch_models[-1])
                if plan is not None:
                    result.plans.append({"position": position + 1, "base_pose": list(plan[0]), "score": plan[2]})
                    base, true_base = plan[0], plan[1]
            if plan is None:
                model = self._attempts.latest_model()
                estimate = (model.centroid.x, model.centroid.y) if model is not None else tuple(sc.object_pose[:2])
                # keep the straight arm clear of everywhere the object may still be: by the evidence
                # model's reach where it is the method (evidence gathered only for the motion
                # estimate must not change the paper's run)
                touch = (self._attempts.touch_models[-1] if self._attempts.touch_models
                         and sc.hull.method == "evidence" else None)
                clear_of = touch.upper if touch is not None and touch.upper is not None else model
                base, true_base = next_base_pose(sc.sequence, sc.base_pose, position, clear_of, estimate,
                                                 *arm_reach(self.scene.arm))
            sim.reset_arm(self.scene.arm_start(true_base, self._initial_configuration()))
            loop.controller.reset()
        result.position_start_times.append(sim.t)
        result.base_poses.append(tuple(float(b) for b in base))
        result.true_base_poses.append(tuple(float(b) for b in true_base))
        self._attempts.base = base
        if self._evidence is not None:
            self._evidence.set_base(sim.t, base)
        loop.sequence.start_position(sim.t, loop.sensors()[0], position)
        loop.signal.reset(*loop.sensors())

    @staticmethod
    def _where(sim, seq) -> dict:
        """Where the run is: simulated time, position, attempt, phase and the joint the attempt has got to
        (1-based: the one sweeping, or between sweeps the one swept last; 0 before the first)."""
        if sim is None or seq is None:
            return {"t": 0.0, "phase": "set-up or calibration"}
        return {"t": round(sim.t, 6), "position": seq.position + 1, "attempt": seq.attempt + 1,
                "phase": seq.phase, "joint": seq.last_joint + 1}


def simulate(scenario, overrides: dict | None = None, progress: bool = False, profile: bool = False) -> RunResult:
    """Run a scenario and return what it gathered, without writing files.

    Parameters
    ----------
    scenario : path-like or octocosim.files.scenario.Scenario
        A scenario file, or a loaded scenario.
    overrides : dict, optional
        Dotted scenario fields to replace, e.g. ``{"sequence.positions": 1}``.
    progress : bool
        Print progress lines to stderr.
    profile : bool
        Time the parts of the compiled control periods into ``RunResult.profile``.

    Returns
    -------
    RunResult
    """
    from ..files.scenario import Scenario, load_scenario

    if isinstance(scenario, Scenario):
        sc = scenario.with_changes(**overrides) if overrides else scenario
    else:
        sc = load_scenario(scenario, overrides=overrides)
    return ScenarioRun(sc, progress=progress, profile=profile).execute()
