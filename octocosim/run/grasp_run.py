"""The grasp the exploration was for: planned on the model, closed on the real object, pushed until it slips.

:func:`grasp` takes a scenario and its exploration (a finished run's
directory, or a fresh run), and for two shapes -- the exploration's final
model and, as the reference, the true object where the exploration left
it -- plans a whole-arm wrap (:func:`~octocosim.grasp.wrap_planning.plan_grasp`)
at the scenario's first base pose, reports its torque-limited quality on
the shape it was planned on and re-evaluated on the true object, and then
executes it on the FMUs (:func:`~octocosim.run.grasp_trial.hold_test`)
once per disturbance direction.  Each test starts from the straight arm
and the object at rest at its final pose: the exploration's last base
position is elsewhere, and the arm's base is put back where the plan
assumes it.

The disturbance rate is the same for both plans: the force the base motor
alone could hold at the object's distance, ``tau_max_1 / |r|``, reached in
``grasp.ramp_time``.  The predicted hold per direction is the
:meth:`~octocosim.grasp.wrench_quality.GraspWrenchSet.max_disturbance` of
the planned configuration on the true object (friction ``contact.mu`` of
the object file).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..physics.arm import arm_parameter

__all__ = ["APPROACH_SPEED", "GraspReport", "PlannedGrasp", "approach_time", "base_motor_force", "grasp",
           "pregrasp_shape", "resolve_grasp_settings", "trial_settings"]


@dataclass
class PlannedGrasp:
    """One shape's plan, its quality and its disturbance tests.

    Parameters
    ----------
    shape : str
        ``'model'`` or ``'truth'``.
    polygon : shapely Polygon
        The shape planned on, world frame.
    q : ndarray, shape (n,)
        The planned wrap, rad.
    q_reference : ndarray, shape (n,)
        The wrap planned on the shape shrunk by ``grasp.squeeze``: the reference executed, rad.
    quality : float
        Torque-limited Ferrari-Canny epsilon on the shape planned on, N.
    quality_on_truth : float
        The same configuration's epsilon re-evaluated on the true object, N.
    contact_links : list of int
        Links in contact with the shape planned on.
    predicted : list of float
        The largest force along each direction the plan resists on the true object, N.
    q_pre : ndarray, shape (n,) or None
        The pre-grasp, planned on the shape grown by ``grasp.clearance`` (at most half the straight
        arm's gap to the shape; none if that is under 0.5 mm), rad.
    approach_clearance : float
        The smallest clearance between the links and the true object along the move from the
        straight arm to the pre-grasp (or to the reference without one), m; negative: the move sweeps
        a link through the object.
    preload : ndarray, shape (n,) or None
        Joint torques of the squeeze: ``grasp.preload`` times the largest internal squeeze of the
        contacts on the shape planned on within ``grasp.preload_friction`` of their friction cones
        (zeros where none fits), N.m.
    holds : list of octocosim.run.grasp_trial.HoldResult
        The disturbance tests, one per direction.
    success : bool
        Whether both plans' optimisations converged.
    """

    shape: str
    polygon: object
    q: np.ndarray
    q_reference: np.ndarray
    quality: float
    quality_on_truth: float
    contact_links: list
    predicted: list
    q_pre: object = None
    approach_clearance: float = math.nan
    preload: object = None
    holds: list = field(default_factory=list)
    success: bool = True

    def to_dict(self) -> dict:
        """A JSON-ready summary."""
        return {"shape": self.shape, "success": self.success, "quality_N": self.quality,
                "quality_on_truth_N": self.quality_on_truth, "contact_links": self.contact_links,
                "q": self.q.tolist(), "q_reference": self.q_reference.tolist(),
                "q_pre": None if self.q_pre is None else self.q_pre.tolist(),
                "approach_clearance_m": self.approach_clearance, "predicted_N": self.predicted,
                "preload_Nm": None if self.preload is None else self.preload.tolist(),
                "holds": [h.to_dict() for h in self.holds]}


@dataclass
class GraspReport:
    """The grasp on the model beside the grasp on the true object.

    Parameters
    ----------
    scenario : str
        Scenario name.
    object_pose : tuple
        Where the object lay for the grasp, m and rad.
    directions : list of float
        Disturbance directions, rad.
    table_hold : float
        What the table's friction alone holds, N.
    model, truth : PlannedGrasp
        The two plans.
    settings : dict
        The grasp settings used, ``auto`` resolved.
    wall_time : float
        Seconds.
    scene : octocosim.run.scene.Scene
        The arm and object used (for the figures).
    """

    scenario: str
    object_pose: tuple
    directions: list
    table_hold: float
    model: PlannedGrasp
    truth: PlannedGrasp
    settings: dict
    wall_time: float = 0.0
    scene: object = field(default=None, repr=False)

    @property
    def ratios(self) -> list:
        """Force held by the model's grasp over the true shape's grasp, per direction."""
        return [m.held / t.held if t.held > 0 else math.nan for m, t in zip(self.model.holds, self.truth.holds)]

    def to_dict(self) -> dict:
        """A JSON-ready summary (``grasp.json``)."""
        return {"scenario": self.scenario, "object_pose": list(self.object_pose), "directions_rad": self.directions,
                "table_hold_N": self.table_hold, "settings": self.settings, "held_ratio_model_to_truth": self.ratios,
                "model": self.model.to_dict(), "truth": self.truth.to_dict(), "wall_time_s": self.wall_time}


def resolve_grasp_settings(scene):
    """``scenario.grasp`` with its ``auto`` fields resolved from the arm.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The scenario's arm and object.

    Returns
    -------
    GraspConfig
        ``clearance``: one link radius; ``close_time``: the links close
        ``clearance + squeeze`` at 1 cm/s (at least 0.5 s); ``approach_time`` is filled in per plan
        (left ``'auto'``).
    """
    g = scene.scenario.grasp
    r = float(np.max(scene.radius))
    update = {}
    if g.clearance == "auto":
        update["clearance"] = r
    g = g.model_copy(update=update)
    if g.close_time == "auto":
        g = g.model_copy(update={"close_time": max((g.clearance + g.squeeze) / 0.01, 0.5)})
    return g


#: Peak joint speed of the automatic approach, rad/s.
APPROACH_SPEED = 0.5


def approach_time(scene, q_end) -> float:
    """The automatic approach time to `q_end` from the straight arm, s.

    The shortest minimum-jerk move within ``sequence.torque_budget``
    (:meth:`~octocosim.run.scene.Scene.move_time`), and no joint faster than
    :data:`APPROACH_SPEED` at the profile's peak (1.875 times its mean):
    the torque budget alone allowed 0.78 s for a 1.46 rad wrap of a cuboid,
    whose held-joint springs then saturated and flung it.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm.
    q_end : array_like, shape (n,)
        Where the move ends, rad.
    """
    q_end = np.asarray(q_end, float)
    return max(scene.move_time(np.zeros(scene.n), q_end), 1.875 * float(np.max(np.abs(q_end))) / APPROACH_SPEED)


def base_motor_force(scene, polygon) -> float:
    """The force the base motor alone could hold at `polygon`'s centroid, N: its torque limit over the distance.

    The disturbance ramp reaches it in ``grasp.ramp_time``.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm (its base motor's limit) and the scenario (its first base pose).
    polygon : shapely Polygon
        The object, world frame.
    """
    lever = float(np.hypot(*(np.asarray(polygon.centroid.coords[0]) - np.asarray(scene.scenario.base_pose[:2]))))
    return float(arm_parameter(scene.arm, "torque_limit")[0]) / max(lever, 1e-6)


def trial_settings(scene, settings, plan: PlannedGrasp):
    """`settings` with the approach time of `plan`'s disturbance tests filled in where it is ``'auto'``.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm.
    settings : octocosim.files.scenario.GraspConfig
        As :func:`resolve_grasp_settings` gives them.
    plan : PlannedGrasp
        The plan: the approach ends at its pre-grasp, or at its reference without one.
    """
    if settings.approach_time != "auto":
        return settings
    end = plan.q_reference if plan.q_pre is None else plan.q_pre
    return settings.model_copy(update={"approach_time": approach_time(scene, end)})


def _plan(scene, name, polygon, truth, mu, settings, directions) -> PlannedGrasp:
    from ..errors import OctocosimError
    from ..grasp.wrap_planning import evaluate_grasp, plan_grasp, wrap_configuration

    arm = scene.arm
    try:
        plan = plan_grasp(arm, polygon, mu=mu)
    except ValueError as e:
        raise OctocosimError(f"{scene.scenario.name}: no grasp planned on the {name}: {e}") from None
    inner_poly = polygon.buffer(-settings.squeeze, join_style=2) if settings.squeeze > 0 else polygon
    inner = plan_grasp(arm, inner_poly, mu=mu) if settings.squeeze > 0 else plan
    # a waypoint: the wrap's geometry on the grown shape, without its forces
    grown = pregrasp_shape(arm, polygon, settings.clearance, scene.radius)
    pre = wrap_configuration(arm, grown) if grown is not None else None
    on_truth = evaluate_grasp(arm, plan.q, truth, mu=mu)
    W = on_truth.wrench_set
    predicted = [float(W.max_disturbance([math.cos(a), math.sin(a), 0.0]).scale) if on_truth.contacts else 0.0
                 for a in directions]
    preload = None
    if settings.preload > 0 and plan.model.contacts:
        # the arm knows the shape it planned on, not the truth: the squeeze is that shape's
        squeeze = plan.model.wrench_set.max_squeeze(friction=settings.preload_friction)
        preload = settings.preload * squeeze.torques
    return PlannedGrasp(name, polygon, plan.q, inner.q, float(plan.quality), float(on_truth.epsilon),
                        plan.model.contact_links, predicted, pre, _path_clearance(arm, truth, inner.q if pre is None
                                                                                  else pre, scene.radius),
                        preload, success=bool(plan.success and inner.success))


def pregrasp_shape(arm, polygon, clearance: float, radius, smallest: float = 5e-4):
    """The shape the pre-grasp wraps: `polygon` grown by up to `clearance`, or None if that is under `smallest`.

    The wrap starts from the straight arm, so the grown shape must leave it clear: by at least
    half the arm's gap to `polygon`.  A mitred corner reaches further than the growth (twice as
    far at 60 degrees), so the growth is halved until the grown shape itself keeps that gap.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    polygon : shapely Polygon
        The shape the grasp is planned on, world frame.
    clearance : float
        The growth wanted (``grasp.clearance``), m.
    radius : float or array
        The links' capsule radii, m.
    smallest : float
        Growths below this give no pre-grasp, m.

    Returns
    -------
    shapely Polygon or None

    Examples
    --------
    A triangle whose corner points at the straight 8-link arm from 4 mm off its capsules:
    grown by 2 mm with a mitre, the corner would touch the arm; grown by 1 mm it keeps 2 mm.

    >>> from shapely.geometry import Polygon
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(8)
    >>> tri = Polygon([(0.45, 0.024), (0.40, 0.1106), (0.50, 0.1106)])
    >>> grown = pregrasp_shape(arm, tri, 0.01, 0.02)
    >>> round(_clearance(arm, grown, np.zeros(8), 0.02), 4)
    0.002
    """
    gap = _clearance(arm, polygon, np.zeros(arm.n), radius)
    c = min(float(clearance), 0.5 * gap)
    while c >= smallest:
        grown = polygon.buffer(c, join_style=2)
        if _clearance(arm, grown, np.zeros(arm.n), radius) >= 0.5 * gap - 1e-6:
            return grown
        c *= 0.5
    return None


def _clearance(arm, polygon, q, radius) -> float:
    """Capsule clearance of the arm at `q` to `polygon`, m (negative: a link overlaps it)."""
    from shapely import distance
    from shapely.geometry import LineString

    pts = np.asarray(arm.link_points(np.asarray(q, float)))
    return float(distance(polygon, LineString(pts))) - float(np.max(radius))


def _path_clearance(arm, polygon, q_end, radius, samples: int = 40) -> float:
    """Smallest capsule clearance to `polygon` along the straight joint path from the straight arm to `q_end`, m."""
    q_end = np.asarray(q_end, float)
    return min(_clearance(arm, polygon, s * q_end, radius) for s in np.linspace(0.0, 1.0, samples + 1))


def grasp(scenario, model=None, object_pose=None, directions=None, progress: bool = False,
          stop_model_at: float | None = None) -> GraspReport:
    """Plan, execute and load the grasp on the exploration's model and on the true object.

    Parameters
    ----------
    scenario : octocosim.files.scenario.Scenario
        The scenario (its ``grasp`` section).
    model : shapely Polygon, optional
        The exploration's final model, world frame (e.g. from a finished run's directory, as
        :func:`octocosim.results.grasp_figures.grasp_cli` reads it).  Without it the exploration runs first.
    object_pose : (x, y, heading), optional
        Where the exploration left the object (with `model`).
    directions : list of float, optional
        Disturbance directions, rad; default ``grasp.directions``.
    progress : bool
        Print a line per test.
    stop_model_at : float, optional
        End each test of the model's grasp once it holds this fraction of what the true shape's grasp
        held in the same direction (reason ``'limit'``): a quicker check of the goal's ratio.  Default:
        push it until it slips too.

    Returns
    -------
    GraspReport
    """
    from ..errors import OctocosimError
    from .grasp_trial import hold_test, table_hold
    from .scene import Scene

    wall = time.perf_counter()
    if model is not None:
        if object_pose is None:
            raise ValueError("grasp: a model needs the object_pose the exploration left the object at")
        pose = tuple(float(v) for v in object_pose)
    else:
        from .scenario_run import simulate

        res = simulate(scenario, progress=progress)
        recs = [r for r in res.reconstructions if "polygon" in r]
        if not recs:
            raise OctocosimError(f"{scenario.name}: the exploration produced no model to grasp")
        model, pose = recs[-1]["polygon"], tuple(res.final_object_pose)
    scene = Scene(scenario.with_changes(**{"simulation.mode": scenario.grasp.coupling,
                                           "simulation.me_method": scenario.grasp.integrator}))
    settings = resolve_grasp_settings(scene)
    dirs = list(settings.directions if directions is None else directions)
    truth = scene.object_spec.polygon(pose)
    mu = float(scene.object_spec.contact.mu)
    plans = [_plan(scene, name, poly, truth, mu, settings, dirs) for name, poly in (("model", model),
                                                                                      ("truth", truth))]
    scale = base_motor_force(scene, truth)
    rate = scale / settings.ramp_time
    table = table_hold(scene.object_spec)
    for p in (plans[1], plans[0]):  # the truth first: the model's tests may stop at a fraction of its holds
        run = trial_settings(scene, settings, p)
        for k, (a, pred) in enumerate(zip(dirs, plans[1].predicted)):
            top = 1.5 * max(pred, scale) + table
            if p.shape == "model" and stop_model_at is not None:
                top = stop_model_at * plans[1].holds[k].held
            h = hold_test(scene, p.q_reference, pose, a, rate, top, run, q_pre=p.q_pre, preload=p.preload,
                          polygon=p.polygon)
            p.holds.append(h)
            if progress:
                print(f"{p.shape}: {math.degrees(a):6.1f} deg held {h.held:.3f} N ({h.reason}), "
                      f"predicted {pred:.3f} N", flush=True)
    used = {**settings.model_dump(), "ramp_rate_N_per_s": rate, "contact_mu": mu}
    return GraspReport(scenario.name, pose, dirs, table, plans[0], plans[1], used, time.perf_counter() - wall,
                       scene)

