"""The object's motion per attempt, estimated from touch evidence alone, beside the truth (``hull.motion``).

:func:`~octocosim.grasp.shape_model.estimate_motion` fits the object's pose
at each attempt together with its shape in its own frame.  The truth it is
scored against is the object FMU's pose at the end of each attempt, which
the estimate never sees.  Both are given as the displacement of one point,
the model's centroid in the frame of the first attempt, and the change of
heading since the first attempt.

The free space is recorded where the arm stood, and in contact a stopping
arm stands a little inside the object: by about half a link radius, the
overshoot the derived sweep pace allows (:mod:`octocosim.run.defaults`).
So the free-space overlap is scaled by half the largest link radius, not
by the evidence's own margin, which is meant for exact geometry.
"""

from __future__ import annotations

import numpy as np

__all__ = ["motion_report"]


def _relative(pose0, pose):
    """The rigid motion taking the object at world pose `pose0` to `pose`, as (x, y, heading)."""
    dh = float(pose[2] - pose0[2])
    c, s = np.cos(dh), np.sin(dh)
    t = np.asarray(pose[:2], float) - np.array([[c, -s], [s, c]]) @ np.asarray(pose0[:2], float)
    return np.array([t[0], t[1], dh])


def _moved(g, point):
    c, s = np.cos(g[2]), np.sin(g[2])
    return np.array([c * point[0] - s * point[1] + g[0], s * point[0] + c * point[1] + g[1]])


def motion_report(recorder, radius: float, true_shape=None) -> dict | None:
    """Estimated and true displacement of the object at each attempt.

    Parameters
    ----------
    recorder : octocosim.run.evidence_recorder.EvidenceRecorder
        The run's evidence, with the attempts it belongs to and the true poses.
    radius : float
        The links' largest capsule radius, m.
    true_shape : shapely Polygon, optional
        The object at its true pose at the end of the first attempt (scoring only): adds
        ``area_error_object_frame`` (the estimated shape against it) and
        ``area_error_static`` (the same evidence carved as if the object had not moved).

    Returns
    -------
    dict or None
        ``attempts`` ((position, attempt), 1-based), ``estimated`` and ``true``
        (per attempt: dx, dy in m of the model's centroid, and the heading change
        in rad, since the first attempt), ``position_error_max_m``,
        ``heading_error_max_rad``, ``iterations``, and the estimated shape in the object's
        frame (the world frame of the first attempt): ``boundary`` (points along its outline,
        m) and ``boundary_uncertainty_m`` (per point, how far it is from a contact that shows
        the boundary there, plus that contact's uncertainty); None with fewer than two
        attempts or no model.

    Examples
    --------
    >>> _relative((1.0, 0.0, 0.0), (1.0, 0.0, 0.5)).round(3).tolist()
    [0.122, -0.479, 0.5]
    >>> _moved(_relative((1.0, 0.0, 0.0), (1.0, 0.0, 0.5)), (1.0, 0.0)).round(12).tolist()
    [1.0, 0.0]
    """
    from ..grasp.metrics import area_error
    from ..grasp.shape_model import carve_model, estimate_motion

    ev = recorder.evidence
    k = min(len(recorder.attempt_of), len(recorder.true_poses), len(ev.attempts))
    if k < 2:
        return None
    est = estimate_motion(ev, sigma_free=0.5 * float(radius))
    if est.model.polygon.is_empty:
        return None
    c = np.array(est.model.polygon.centroid.coords[0])
    truth0 = recorder.true_poses[0]
    estimated, true = [], []
    for i in range(k):
        g = est.poses[i]
        t = _relative(truth0, recorder.true_poses[i])
        estimated.append([*(_moved(g, c) - c), float(g[2])])
        true.append([*(_moved(t, c) - c), float(t[2])])
    e, t = np.array(estimated), np.array(true)
    scores = {}
    if true_shape is not None:
        scores = {"area_error_object_frame": float(area_error(est.model.polygon, true_shape)),
                  "area_error_static": float(area_error(carve_model(ev).polygon, true_shape))}
    return {**scores, "attempts": [list(a) for a in recorder.attempt_of[:k]],
            "estimated": e.round(6).tolist(), "true": t.round(6).tolist(),
            "position_error_max_m": float(np.max(np.hypot(*(e[:, :2] - t[:, :2]).T))),
            "heading_error_max_rad": float(np.max(np.abs(e[:, 2] - t[:, 2]))),
            "iterations": int(est.iterations),
            "boundary": np.round(est.model.boundary, 6).tolist(),
            "boundary_uncertainty_m": np.round(est.model.uncertainty, 6).tolist()}
