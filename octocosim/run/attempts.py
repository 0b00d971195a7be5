"""Recording each attempt's end configuration and rebuilding the object's model after it.

When the sequence reports an attempt done, :class:`AttemptRecorder` keeps
what the arm knows -- its joint angles, the chain seen from the base it
believes it has, and the arm as it stood at each contact the attempt
detected -- and the truth beside it for scoring; then it rebuilds the model
of the object from every attempt so far (:func:`~octocosim.grasp.reconstruction.reconstruct`)
and scores it against the object's initial and current poses.
"""

from __future__ import annotations

import numpy as np

from ..errors import OctocosimError
from ..grasp.sequence import Event

__all__ = ["AttemptRecorder"]


class AttemptRecorder:
    """Observer of the control loop that records attempts and reconstructions.

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm, the object and their layouts.
    true_initial : shapely.Polygon
        The object at its initial pose (for scoring only).
    evidence : octocosim.run.evidence_recorder.EvidenceRecorder, optional
        The touch evidence (with ``hull.method: evidence``, for the planner, or for the motion
        estimate); the model is the evidence model only with ``hull.method: evidence``.

    Attributes
    ----------
    attempts : list of dict
        Per attempt: ``position``, ``attempt`` (1-based), ``t``, ``base_pose``
        (believed), ``q``, ``points`` (chain seen from the believed base),
        ``true_points`` and ``contact_points`` (the chain at each detected contact).
    reconstructions : list of dict
        After each attempt: ``polygon``, ``area_error_initial``, ``area_error_final``, or ``error``;
        with the inverse convex hull ``origin`` and ``a_exp``; with the evidence model
        (``hull.method: evidence``) the ``contacts`` kept and ``dropped``, and the inverse
        convex hull's errors beside (``area_error_ich_initial``, ``area_error_ich_final``), and
        those of the model held to the kept contacts' hull (:attr:`TouchModel.tight`:
        ``area_error_tight_initial``, ``area_error_tight_final``).
    touch_models : list of octocosim.grasp.touch_model.TouchModel
        Where evidence is gathered: the evidence model after each attempt (the run's model with
        ``hull.method: evidence``, the planner's otherwise).
    base : tuple
        The base pose the arm believes it has at the current position; set by the run.
    """

    acts_on_events_only = True  # attempts end on events: the compiled loop may skip the other periods

    def __init__(self, scene, true_initial, evidence=None):
        self.scene = scene
        self.evidence = evidence
        self.touch_models: list = []
        self.true_initial = true_initial
        self.attempts: list[dict] = []
        self.reconstructions: list[dict] = []
        self.base = tuple(scene.scenario.base_pose)

    def observe(self, p, loop) -> None:
        """Record the attempt when the period reports one done.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop, for its sequence.
        """
        if p.event == Event.ATTEMPT_DONE:
            self.record(p.t, loop.sequence, p.arm_outputs, p.object_outputs)

    def record(self, t: float, sequence, arm_out: np.ndarray, obj_out: np.ndarray) -> None:
        """Record the attempt `sequence` has just finished, and rebuild the model.

        Parameters
        ----------
        t : float
            Time, s.
        sequence : octocosim.grasp.sequence.OctograspSequence
            Its position, attempt and detections say which attempt it is and where it touched.
        arm_out, obj_out : ndarray
            The arm's and the object's output vectors now (the true chain and the object's pose,
            for scoring).
        """
        from ..grasp.metrics import area_error

        scene = self.scene
        position, attempt, base = sequence.position, sequence.attempt, self.base
        true_pts = scene.arm_layout.points_of(arm_out).copy()
        q = arm_out[scene.arm_layout.q].copy()
        # What the arm knows: its joint angles and where it believes its base is.
        pts = np.asarray(scene.arm.link_points(q, base_pose=tuple(base)), dtype=float)
        # The arm as it stood at each contact this attempt detected, seen from the same believed base.
        touched = [np.asarray(scene.arm.link_points(np.asarray(d.q), base_pose=tuple(base)), dtype=float).tolist()
                   for d in sequence.detections if (d.position, d.attempt) == (position, attempt)]
        self.attempts.append({"position": position + 1, "attempt": attempt + 1, "t": t,
                              "base_pose": [float(b) for b in base], "q": q.tolist(), "points": pts.tolist(),
                              "true_points": true_pts.tolist(), "contact_points": touched})
        final = scene.object_spec.polygon(obj_out[scene.object_layout.pose])
        entry = {"after_attempt": len(self.attempts), "position": position + 1, "t": t}
        # The model is the one hull.method names.  Evidence is also gathered for the planner and the
        # motion estimate; with the inverse convex hull as the method the evidence model is then
        # kept for the planner only.
        by_evidence = self.evidence is not None and scene.scenario.hull.method == "evidence"
        model = self._touch_model() if self.evidence is not None else None
        if model is not None and not model.polygon.is_empty:
            self.touch_models.append(model)
        try:
            ich = self._inverse_hull()
        except OctocosimError as e:
            ich = None
            if not by_evidence:
                self.reconstructions.append({**entry, "error": str(e)})
                return
            entry["ich_error"] = str(e)
        if not by_evidence:
            entry.update(polygon=ich.polygon, origin=ich.origin.tolist(), a_exp=ich.a_exp)
        else:
            if model.polygon.is_empty:
                self.reconstructions.append({**entry, "error": "no contact localised yet"})
                return
            entry.update(polygon=model.polygon, contacts=len(model.contacts), dropped=len(model.dropped))
            tight = model.tight
            if tight is not None and tight.geom_type == "Polygon" and tight.area > 0:
                # the model reaching nothing beyond the contacts' hull, scored beside it
                entry.update(tight=tight, area_error_tight_initial=area_error(tight, self.true_initial),
                             area_error_tight_final=area_error(tight, final))
            if ich is not None:
                # the paper's model of the same run, the baseline the evidence model is compared with
                entry.update(area_error_ich_initial=area_error(ich.polygon, self.true_initial),
                             area_error_ich_final=area_error(ich.polygon, final))
        entry.update(area_error_initial=area_error(entry["polygon"], self.true_initial),
                     area_error_final=area_error(entry["polygon"], final))
        self.reconstructions.append(entry)

    def _inverse_hull(self):
        """The paper's inverse convex hull of the end (and contact) configurations so far."""
        from ..grasp.reconstruction import reconstruct

        hull = self.scene.scenario.hull
        contacts = ([np.array(c) for a in self.attempts for c in a["contact_points"]]
                    if hull.configurations == "contacts" else [])
        return reconstruct([np.array(a["points"]) for a in self.attempts], hull.points_per_link, hull.a_exp,
                           radius=self.scene.radius, contacts=contacts)

    def _touch_model(self):
        """The model through the localised contacts, clear of the swept free space."""
        from ..grasp.touch_model import touch_model

        hull = self.scene.scenario.hull
        # a contact known along its link to within half a link radius is a point of the model, and
        # so is one that two other localisations place within that distance of it
        return touch_model(self.evidence.evidence, extent=self.scene.hull_extent(), convex=hull.convex,
                           point_uncertainty=0.5 * float(np.max(self.scene.radius)), corroborate=2)

    def latest_model(self):
        """The newest reconstruction's polygon, or None."""
        recs = [r for r in self.reconstructions if "polygon" in r]
        return recs[-1]["polygon"] if recs else None
