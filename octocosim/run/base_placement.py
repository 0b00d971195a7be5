"""Where the base goes next: the paper's multiple-positions method.

After the attempts at one base position, the base is rotated by
``sequence.position_angle`` (times the position's index) about the current
estimate of the object, the centroid of its latest model.  The estimate of
a partly seen object is biased, so if the straightened arm would then come
closer to the model than ``sequence.base_clearance`` the base is moved out,
to the arm's clockwise side, until it clears.  The pose the base reaches
differs from the plan by ``sequence.base_position_error``, which the arm
does not know about.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rotate_pose_about", "next_base_pose", "planned_base_pose", "arm_reach"]


def rotate_pose_about(pose, centre, angle: float) -> tuple[float, float, float]:
    """Pose rotated by `angle` about the point `centre`.

    Parameters
    ----------
    pose : (x, y, heading)
        The pose to rotate.
    centre : (x, y)
        The centre of rotation.
    angle : float
        Counter-clockwise, rad.

    Examples
    --------
    >>> [round(v, 9) + 0.0 for v in rotate_pose_about((0.0, 0.0, 0.0), (0.2, 0.1), math.pi)]
    [0.4, 0.2, 3.141592654]
    """
    c, s = math.cos(angle), math.sin(angle)
    dx, dy = pose[0] - centre[0], pose[1] - centre[1]
    return (centre[0] + c * dx - s * dy, centre[1] + s * dx + c * dy, pose[2] + angle)


def next_base_pose(sequence_config, first_pose, position: int, model, estimate, reach: float, radius: float):
    """Planned and actual base pose for base position `position` (0-based).

    Parameters
    ----------
    sequence_config : octocosim.files.scenario.SequenceConfig
        ``position_angle``, ``base_clearance`` and ``base_position_error``.
    first_pose : (x, y, heading)
        The first base pose.
    position : int
        The position to plan, 0-based.
    model : shapely.Polygon or None
        The object's current model.
    estimate : (x, y)
        The object's current estimated centre.
    reach : float
        Length of the straight arm, m.
    radius : float
        The links' largest capsule radius, m.

    Returns
    -------
    tuple
        ``(planned, actual)`` poses.

    Examples
    --------
    >>> from octocosim.files.scenario import SequenceConfig
    >>> plan, actual = next_base_pose(SequenceConfig(), (0.0, 0.0, 0.0), 1, None, (0.2, 0.1), 0.4, 0.02)
    >>> [round(v, 6) + 0.0 for v in plan]
    [0.4, 0.2, 3.141593]
    """
    from shapely.geometry import LineString

    cfg = sequence_config
    plan = rotate_pose_about(tuple(first_pose), estimate, position * cfg.position_angle)
    if model is not None:
        x, y, h = plan
        c, s_ = math.cos(h), math.sin(h)
        for _ in range(100):
            gap = LineString([(x, y), (x + reach * c, y + reach * s_)]).distance(model) - radius
            if gap >= cfg.base_clearance:
                break
            step = cfg.base_clearance - gap + 1e-4
            x, y = x + step * s_, y - step * c
        plan = (x, y, h)
    err = cfg.base_position_error
    return plan, (plan[0] + err[0], plan[1] + err[1], plan[2] + err[2])


def arm_reach(arm) -> tuple[float, float]:
    """The straight arm's length and its links' largest capsule radius, m.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm.
    """
    from ..physics.arm import arm_parameter

    return float(np.sum(arm_parameter(arm, "length"))), float(np.max(arm_parameter(arm, "radius")))


def planned_base_pose(scene, touch):
    """Planned and actual base pose from the current touch model (:func:`octocosim.grasp.planner.plan_base_pose`).

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm (lengths, radii, sweep limits) and the scenario's sequence settings.
    touch : octocosim.grasp.touch_model.TouchModel
        The current model.

    Returns
    -------
    tuple or None
        ``(planned, actual, score)``, or None if nothing can be planned.
    """
    from ..grasp.planner import KinematicArm, plan_base_pose
    from ..physics.arm import arm_parameter

    cfg = scene.scenario.sequence
    arm = KinematicArm(arm_parameter(scene.arm, "length"), arm_parameter(scene.arm, "radius"), scene.sweep_limits())
    # a concave model is explored into its least evidenced parts, notches among them
    known = None if scene.scenario.hull.convex else float(np.max(arm.radii))
    best = plan_base_pose(touch, arm, cfg.attempts_per_position, cfg.back_amount, cfg.base_clearance, known=known)
    if best is None:
        return None
    plan = best.base
    err = cfg.base_position_error
    return plan, (plan[0] + err[0], plan[1] + err[1], plan[2] + err[2]), best.score
