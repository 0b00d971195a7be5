"""What a run gathered, as one typed object: the input of every results writer."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """Everything a scenario run gathered, whether it completed or stopped part-way.

    Parameters
    ----------
    scenario : octocosim.files.scenario.Scenario
        What was run.
    n : int
        Number of arm joints.
    status : str
        ``'completed'``, ``'failed'`` or ``'interrupted'`` (``'running'`` while it runs).
    stopped : dict
        Where and why a run that did not complete stopped: ``t``, ``position``,
        ``attempt``, ``phase``, ``joint`` (1-based), ``reason``.
    calibration : octocosim.run.calibration.Calibration or None
        The detection thresholds used.
    attempts, reconstructions : list of dict
        See :class:`octocosim.run.attempts.AttemptRecorder`.
    sweeps, detections : list
        The sequence's :class:`~octocosim.grasp.sequence.SweepRecord` and
        :class:`~octocosim.grasp.sequence.Detection` records.
    trajectory : octocosim.run.recording.ChunkedTable or None
        The recorded trajectory (columns of :func:`~octocosim.run.observers.trajectory_columns`).
    truth : octocosim.run.observers.GroundTruth or None
        Per period contact truth, for scoring.
    base_poses, true_base_poses : list of tuple
        Where the base was meant to be at each position (what the arm
        believes), and where it was.
    position_start_times : list of float
        When each base position began, s.
    final_object_pose : tuple
        The object's pose at the end.
    true_initial : shapely.Polygon or None
        The object at its initial pose.
    sim_time, wall_time, cpu_time : float
        Simulated, wall-clock and this process's CPU time, s.
    profile : dict
        With profiling on: seconds spent in each part of the compiled control periods.
    evidence : octocosim.run.evidence_recorder.EvidenceRecorder or None
        The touch evidence gathered (``hull.method: evidence`` or ``sequence.planner: planned``).
    plans : list of dict
        Each planned base position: ``position`` (1-based), ``base_pose``, ``score``.
    replanned_positions : list of int
        Base positions (1-based) whose first attempt touched nothing and were re-planned.
    converged : dict
        If the run stopped early because the model stopped changing: ``position``, ``change``.
    derived_defaults : dict
        The scenario fields left at ``auto`` and what was derived for them (:mod:`octocosim.run.defaults`).
    touch_models : list of octocosim.grasp.touch_model.TouchModel
        With the evidence model: the model after each attempt.
    motion : dict
        With ``hull.motion``: the object's motion per attempt estimated from the evidence beside the
        truth (:func:`octocosim.run.motion_report.motion_report`).
    coupling : dict
        The error-controlled coupling's statistics (``simulation.mode: error-controlled``):
        ``refined_periods``, ``coupling_steps``, ``rejected_steps``, ``smallest_step_s``,
        ``coupling_error_estimate`` (the estimated errors of the refined periods over the impulse they
        exchanged) and ``coupling_error_estimate_ns`` (their sum, N.s); empty in the other modes.
    """

    scenario: object
    n: int
    status: str = "running"
    stopped: dict = field(default_factory=dict)
    calibration: Optional[object] = None
    attempts: list = field(default_factory=list)
    reconstructions: list = field(default_factory=list)
    sweeps: list = field(default_factory=list)
    detections: list = field(default_factory=list)
    trajectory: Optional[object] = None
    truth: Optional[object] = None
    base_poses: list = field(default_factory=list)
    true_base_poses: list = field(default_factory=list)
    position_start_times: list = field(default_factory=list)
    final_object_pose: tuple = (0.0, 0.0, 0.0)
    true_initial: Optional[object] = None
    sim_time: float = 0.0
    wall_time: float = 0.0
    cpu_time: float = 0.0
    profile: dict = field(default_factory=dict)
    evidence: Optional[object] = None
    plans: list = field(default_factory=list)
    replanned_positions: list = field(default_factory=list)
    converged: dict = field(default_factory=dict)
    derived_defaults: dict = field(default_factory=dict)
    touch_models: list = field(default_factory=list)
    motion: dict = field(default_factory=dict)
    coupling: dict = field(default_factory=dict)

    @property
    def models(self) -> list[dict]:
        """The reconstructions that produced a model (each with its ``polygon``)."""
        return [r for r in self.reconstructions if "polygon" in r]

    @property
    def area_errors(self) -> list[float]:
        """Area error (%) after each attempt, against the object's initial pose."""
        return [r["area_error_initial"] for r in self.models]
