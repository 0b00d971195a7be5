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

import numpy as np

from ..errors import OctocosimError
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

        self.scenario = scenario
        self.scene = Scene(scenario)
        self.progress = progress
        self.profile = profile
        self.rng = np.random.default_rng(scenario.sequence.seed)

    def controller(self):
        """The arm's controller and the detector's signal (see :meth:`Scene.controller`)."""
        return self.scene.controller()

    def calibrate(self):
        """The detection thresholds (:func:`octocosim.run.calibration.calibrate`)."""
        from .calibration import calibrate

        return calibrate(self.scene, self.controller)

    def _say(self, text: str) -> None:
        if self.progress:
            print(text, file=sys.stderr, flush=True)

    def _initial_configuration(self) -> np.ndarray:
        a = self.scenario.sequence.initial_amplitude
        # Clockwise only: the object lies on the counter-clockwise side of the straight arm.
        return -a * self.rng.random(self.scene.n)

    def execute(self) -> RunResult:
        """Run the whole scenario; failures are recorded in the result, not raised."""
        sc, scene = self.scenario, self.scene
        result = RunResult(sc, scene.n, true_initial=scene.object_spec.polygon(sc.object_pose))
        t_wall, t_cpu = time.perf_counter(), time.process_time()
        sim = seq = loop = None
        try:
            result.calibration = cal = self.calibrate()
            self._say(f"detection thresholds ({sc.detection.unit}): {np.array2string(cal.thresholds, precision=4)}")
            from ..grasp.detection import ContactDetector

            seq = scene.sequence(ContactDetector(cal.thresholds, sc.detection.hold_steps))
            result.sweeps, result.detections = seq.sweeps, seq.detections
            ctrl, signal = self.controller()
            sim = scene.simulation(tuple(sc.base_pose), self._initial_configuration(), sc.object_pose)
            loop = ControlLoop(sim, scene.arm_layout, ctrl, signal, seq, self._observers(result, ctrl, cal, signal),
                               compiled=sc.simulation.loop == "compiled", profile=self.profile)
            for position in range(sc.sequence.positions):
                self._start_position(result, loop, position)
                loop.run_until_done(sc.simulation.max_time, "simulation.max_time")
            result.status = "completed"
        except (TimeLimit, OctocosimError) as e:
            result.status = "failed"
            result.stopped = {**self._where(sim, seq), "reason": str(e)}
            self._say(f"run stopped: {e}")
        except KeyboardInterrupt:
            result.status = "interrupted"
            result.stopped = {**self._where(sim, seq), "reason": "interrupted by the user (Ctrl-C)"}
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
        return result

    def _observers(self, result: RunResult, ctrl, cal, signal) -> list:
        from .attempts import AttemptRecorder
        from .observers import GroundTruthRecorder, Progress, TrajectoryRecorder

        sc, scene = self.scenario, self.scene
        self._attempts = AttemptRecorder(scene, result.true_initial)
        truth = GroundTruthRecorder(scene, scene.loaded_torque(ctrl.gains, cal.thresholds))
        trajectory = TrajectoryRecorder(scene, signal.column, sc.simulation.record_every)
        result.attempts, result.reconstructions = self._attempts.attempts, self._attempts.reconstructions
        result.trajectory = trajectory.table
        self._truth = truth
        progress = ([Progress(sc.sequence.positions, sc.sequence.attempts_per_position, self._attempts)]
                    if self.progress else [])
        return [self._attempts, *progress, truth, trajectory]

    def _start_position(self, result: RunResult, loop: ControlLoop, position: int) -> None:
        """Place the base for `position` (0-based), reset the arm there, and begin the sequence."""
        from .base_placement import arm_reach, next_base_pose

        sc, sim = self.scenario, loop.sim
        if position == 0:
            base = true_base = tuple(sc.base_pose)
        else:
            model = self._attempts.latest_model()
            estimate = (model.centroid.x, model.centroid.y) if model is not None else tuple(sc.object_pose[:2])
            base, true_base = next_base_pose(sc.sequence, sc.base_pose, position, model, estimate,
                                             *arm_reach(self.scene.arm))
            sim.reset_arm(self.scene.arm_start(true_base, self._initial_configuration()))
            loop.controller.reset()
        result.position_start_times.append(sim.t)
        result.base_poses.append(tuple(float(b) for b in base))
        result.true_base_poses.append(tuple(float(b) for b in true_base))
        self._attempts.base = base
        loop.sequence.start_position(sim.t, loop.sensors()[0], position)
        loop.signal.reset(*loop.sensors())

    @staticmethod
    def _where(sim, seq) -> dict:
        """Where the run is: simulated time, position, attempt, phase and moving joint (1-based)."""
        if sim is None or seq is None:
            return {"t": 0.0, "phase": "set-up or calibration"}
        return {"t": round(sim.t, 6), "position": seq.position + 1, "attempt": seq.attempt + 1,
                "phase": seq.phase, "joint": seq.moving_joint + 1}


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
