"""Gathering touch evidence during a run: the swept free space and the localised contacts.

:class:`EvidenceRecorder` is an observer of the control loop.  It builds an
:class:`~octocosim.grasp.evidence.Evidence` from what the arm itself
measures:

* **free space** -- every recorded configuration (the trajectory's joint
  angles, every ``simulation.record_every`` periods), placed at the base the
  arm believes it has: its capsules cannot overlap the object;
* **contacts** -- at each detection, the change of the estimated external
  joint torques since the sweep began (the momentum observer's, the
  detector's own or one run beside the model reference) localises the new
  contact along its link (:func:`~octocosim.grasp.evidence.localise_contact`);
  the configuration at the detection joins the free space too.

A detection whose torques do not fit a single contact on a link (no torque
over the noise, or a fit whose residual is far beyond the noise) is kept in
:attr:`EvidenceRecorder.log` but not as a contact: a false detection adds no
boundary point.  The object's own outputs at each detection (which links it
touches and where) are logged beside, for scoring only; nothing the model
is built from reads them.

Attempts: the evidence of each attempt is kept apart (the object may be
pushed between attempts).  An attempt's evidence runs from the end of the
previous attempt's record (so it includes the unwind after it) to its own.
"""

from __future__ import annotations

import numpy as np

from ..grasp.sequence import Event

__all__ = ["EvidenceRecorder", "boundary_touched_by", "chain_points", "place_contact", "unfelt_contact_kept"]


def unfelt_contact_kept(arm, q, loc, joint: int, noise: float) -> bool:
    """Whether a localisation may stand for a new contact that the swept joints did not feel.

    A sweep of `joint` meets a contact on a link it moves, so the joints from `joint` on feel it.
    Where they read nothing over the noise, a fit on all joints stands only if it is on a moving
    link, predicts nothing over the noise at those joints, and lies near the sweeping joint's axis
    (within the link's length and radius), where a contact loads them little.  A force along a
    straight distal chain also leaves them unloaded; a fit pushed there (for instance by the
    free-space restriction on where a contact may be) puts the contact on the tip's cap, far from
    anything the arm touched.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    q : array_like, shape (n,)
        Joint angles at the detection.
    loc : octocosim.grasp.localisation.Localisation
        The fit on all joints.
    joint : int
        The sweeping joint, 1-based.
    noise : float
        Standard deviation of the torque estimate, N.m.

    Returns
    -------
    bool

    Examples
    --------
    A straight 4-link arm pushed along its axis at the tip's cap loads no joint; near joint 3,
    on link 3, a contact may stand, but not out at the tip:

    >>> from octocosim.grasp.localisation import Localisation
    >>> from octocosim.physics.arm import example_arm
    >>> arm, q = example_arm(4), np.zeros(4)
    >>> tip = Localisation(4, 0.1, np.array([0.425, 0.0]), np.array([-1.0, 0.0]), 0.0, 1e-3, True, on_cap=True)
    >>> near = Localisation(3, 0.002, np.array([0.202, 0.025]), np.array([-1e-3, 0.0]), 0.0, 1e-3, True)
    >>> unfelt_contact_kept(arm, q, tip, 3, 1e-4), unfelt_contact_kept(arm, q, near, 3, 1e-4)
    (False, True)
    """
    from ..physics.arm import arm_parameter

    pts = np.asarray(arm.link_points(np.asarray(q, dtype=float)), float)
    predicted = loc.joint_torques(pts)
    if loc.link < joint or np.max(np.abs(predicted[joint - 1:])) > 4.0 * noise:
        return False
    reach = arm_parameter(arm, "length")[joint - 1] + arm_parameter(arm, "radius")[joint - 1]
    return bool(np.hypot(*(loc.point - pts[joint - 1])) <= reach)


def place_contact(arm, q, tau, noise: float, joint: int, allowed=None, localise_from: str = "all",
                  min_snr: float = 20.0):
    """Where on the arm a new detection's contact is, from the external joint torques, or why not.

    The joints before the sweeping one also feel the contacts earlier sweeps made (the
    observer's estimate there lags their release), and the new contact is on a link the sweep
    moves.  So with ``localise_from="swept"``, where the joints from the sweeping one on place it
    on another link than all the joints do, they are right; where they feel nothing over the
    noise, the fit on all joints stands only as :func:`unfelt_contact_kept` allows.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    q, tau : array_like, shape (n,)
        Joint angles and external joint torques (N.m) at the detection.
    noise : float
        Standard deviation of the torque estimate, N.m.
    joint : int
        The sweeping joint, 1-based.
    allowed : callable, optional
        ``allowed(points)`` -> bool array: where a contact may be (e.g. outside the free space).
    localise_from : {'all', 'swept'}
    min_snr : float
        Torques whose largest is under this many times `noise` are too weak to localise.

    Returns
    -------
    (Localisation or None, str)
        The localisation, or None and the reason (``""`` with a localisation).

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(4)
    >>> place_contact(arm, np.zeros(4), np.full(4, 1e-4), 1e-4, 2)
    (None, 'torques too weak to localise')

    1 N across the straight arm 0.25 m out (on link 3, 0.05 m along it) loads the joints by
    0.25, 0.15, 0.05 and 0 N.m; the fit, with the sweep's friction prior, is within 6 mm:

    >>> loc, _ = place_contact(arm, np.zeros(4), np.array([0.25, 0.15, 0.05, 0.0]), 1e-4, 2, localise_from="swept")
    >>> loc.link, round(float(loc.s), 2)
    (3, 0.06)
    """
    from ..grasp.localisation import localise_contact

    if float(np.max(np.abs(tau))) < min_snr * noise:
        return None, "torques too weak to localise"
    loc = localise_contact(arm, q, tau, noise=noise, sweep=(joint, 1.0), allowed=allowed)
    if loc is None:
        return None, "no torque over the noise"
    moving = loc if localise_from == "all" else localise_contact(
        arm, q, tau, noise=noise, sweep=(joint, 1.0), allowed=allowed, first_joint=joint)
    if moving is None:
        if not unfelt_contact_kept(arm, q, loc, joint, noise):
            return None, "the swept links' joints felt no torque over the noise"
    elif moving.link != loc.link:
        loc = moving
    return loc, ""


def chain_points(q, lengths, base_pose) -> np.ndarray:
    """Chain points (base, joints, tip) of a planar serial arm, for one or many configurations.

    Parameters
    ----------
    q : array_like, shape (n,) or (m, n)
        Joint angles, rad.
    lengths : array_like, shape (n,)
        Link lengths, m.
    base_pose : (x, y, heading)
        The base's pose, m and rad.

    Returns
    -------
    ndarray, shape (n + 1, 2) or (m, n + 1, 2)

    Examples
    --------
    >>> chain_points([np.pi / 2, -np.pi / 2], [1.0, 1.0], (0.0, 0.0, 0.0)).round(12).tolist()
    [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
    """
    q = np.asarray(q, dtype=float)
    one = q.ndim == 1
    q = np.atleast_2d(q)
    ang = float(base_pose[2]) + np.cumsum(q, axis=1)
    L = np.asarray(lengths, dtype=float)
    steps = np.stack([L * np.cos(ang), L * np.sin(ang)], axis=-1)
    pts = np.concatenate([np.zeros((len(q), 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    pts += np.array([float(base_pose[0]), float(base_pose[1])])
    return pts[0] if one else pts


def boundary_touched_by(log, shape, within: float) -> float | None:
    """Fraction of the true object's boundary the arm touched at its detections (scoring only).

    Each detection's true contact points are taken into the object's own frame at its pose
    then, so a pushed object is scored on its own outline.

    Parameters
    ----------
    log : list of dict
        :attr:`EvidenceRecorder.log`: ``true_points`` and ``true_pose`` per detection.
    shape : shapely Polygon
        The object in its own frame.
    within : float
        How far along the boundary a contact counts, m.

    Returns
    -------
    float or None
        None without any true contact point.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> log = [{"true_points": [[1.05, 0.0]], "true_pose": [1.0, 0.0, 0.0]}]
    >>> round(boundary_touched_by(log, box(-0.05, -0.05, 0.05, 0.05), 0.01), 3)
    0.05
    """
    from ..grasp.metrics import boundary_touched
    from ..grasp.pose_fit import to_object_frame

    pts = [to_object_frame(e["true_points"], e["true_pose"]) for e in log if e.get("true_points")]
    return boundary_touched(shape, np.vstack(pts), within) if pts else None


class EvidenceRecorder:
    """Observer that gathers the run's free space and contacts (see the module docstring).

    Parameters
    ----------
    scene : octocosim.run.scene.Scene
        The arm (lengths, radii, dynamics for the localisation) and layouts.
    trajectory : octocosim.run.recording.ChunkedTable
        The trajectory recorder's table, whose joint-angle rows give the free space.
    noise : float
        Standard deviation of the external torque estimate, N.m (for the localisation's fit).
    margin : float
        Capsules shrink by this much before they count as free space, m.
    max_chi2 : float
        A localisation whose residual exceeds this (per joint) is not a contact.
    min_snr : float
        Torques whose largest is under this many times `noise` are too weak to localise.
    localise_from : {'all', 'swept'}
        ``hull.localise_from``: with ``swept``, the joints from the sweeping one on also place
        the contact (where they put it on another link, they decide; where they feel nothing,
        a contact off the moving links, or predicting more there than the noise, is dropped).

    Attributes
    ----------
    evidence : octocosim.grasp.evidence.Evidence
    log : list of dict
        One per detection: ``t``, ``position``, ``attempt`` (1-based), ``joint``, ``kept`` and,
        when localised, ``link``, ``s``, ``s_std``, ``point``, ``force``, ``chi2``; the truth
        beside: ``true_links`` (links in contact), ``true_points`` (the object's force application
        point on each of them) and ``true_point`` (the one on the localised link, if it touched);
        and what a localisation is made from: ``q``, ``base`` and ``tau_ext``.
    """

    acts_on_events_only = True

    def __init__(self, scene, trajectory, noise: float = 1e-4, margin: float = 5e-4, max_chi2: float = 25.0,
                 min_snr: float = 20.0, localise_from: str = "all"):
        from ..grasp.evidence import Evidence
        from ..physics.arm import arm_parameter

        self.scene = scene
        self.table = trajectory
        self.noise = float(noise)
        self.max_chi2 = float(max_chi2)
        self.min_snr = float(min_snr)
        self.localise_from = localise_from
        self.lengths = arm_parameter(scene.arm, "length")
        self.radius = arm_parameter(scene.arm, "radius")
        self.evidence = Evidence(margin=margin)
        self.log: list[dict] = []
        self._q_cols = [trajectory.index(f"q{i}") for i in range(1, scene.n + 1)]
        self._row = 0
        self._seen = 0
        self._new_attempt = False
        self._bases: list[tuple[float, tuple]] = [(-np.inf, tuple(scene.scenario.base_pose))]
        self.attempt_of: list[tuple[int, int]] = []   # evidence attempt -> (position, attempt), 1-based
        self.true_poses: list[tuple] = []              # the object's pose at each attempt's end (scoring only)

    def set_base(self, t: float, base) -> None:
        """The arm believes its base is at `base` from time `t` on.

        Parameters
        ----------
        t : float
            Time, s.
        base : (x, y, heading)
            The believed base pose.
        """
        self._bases.append((float(t), tuple(float(b) for b in base)))

    def _base_at(self, t: float):
        for t0, b in reversed(self._bases):
            if t >= t0:
                return b
        return self._bases[0][1]

    def _attempt(self) -> int:
        if self._new_attempt:
            self.evidence.begin_attempt()
            self._new_attempt = False
        return self.evidence.attempt

    def _consume_rows(self) -> None:
        rows = self.table.rows(self._row)
        self._row += len(rows)
        if not len(rows):
            return
        a = self._attempt()
        t = rows[:, 0]
        q = rows[:, self._q_cols]
        # Rows are grouped by the base believed at their time.
        starts = np.array([b[0] for b in self._bases])
        which = np.searchsorted(starts, t, side="right") - 1
        for k in np.unique(which):
            sel = which == k
            chains = chain_points(q[sel], self.lengths, self._bases[k][1])
            for ti, c in zip(t[sel], chains):
                self.evidence.add_configuration(c, self.radius, float(ti), attempt=a)

    def _to_base(self, points, base) -> np.ndarray:
        """Points of the arm's own frame (its first base pose) seen from the base `base`."""
        own = tuple(self.scene.scenario.base_pose)
        dh = base[2] - own[2]
        c, s = np.cos(dh), np.sin(dh)
        rel = np.asarray(points, float) - np.array(own[:2])
        return np.column_stack([c * rel[:, 0] - s * rel[:, 1] + base[0], s * rel[:, 0] + c * rel[:, 1] + base[1]])

    def _outside_free_space(self, attempt: int, base):
        """``allowed(points)`` for the localisation: not deeper than 1 mm in this attempt's free space so far."""
        import shapely

        free = self.evidence.free_space(attempt)
        if free.is_empty:
            return None
        shrunk = free.buffer(-1e-3)
        if shrunk.is_empty:
            return None
        shapely.prepare(shrunk)

        def allowed(points):
            w = self._to_base(points, base)
            return ~shapely.contains_xy(shrunk, w[:, 0], w[:, 1])
        return allowed

    def boundary_touched(self, within: float | None = None) -> float | None:
        """:func:`boundary_touched_by` this run's detections (scoring only).

        Parameters
        ----------
        within : float, optional
            How far along the boundary a contact counts, m (default half the links' largest
            capsule radius, the model's point uncertainty).
        """
        w = 0.5 * float(np.max(self.radius)) if within is None else float(within)
        return boundary_touched_by(self.log, self.scene.object_spec.polygon(), w)

    def observe(self, p, loop) -> None:
        """Add the period's detection, if any, and the recorded configurations at each event.

        Parameters
        ----------
        p : octocosim.run.loop.Period
            The period.
        loop : octocosim.run.loop.ControlLoop
            The loop, for its sequence and detector signal.
        """
        seq = loop.sequence
        if len(seq.detections) > self._seen:
            self._consume_rows()
            for d in seq.detections[self._seen:]:
                self._contact(d, p, loop)
            self._seen = len(seq.detections)
        if p.event in (Event.ATTEMPT_DONE, Event.POSITION_DONE):
            self._consume_rows()
            if p.event == Event.ATTEMPT_DONE:
                self.attempt_of.append((seq.position + 1, seq.attempt + 1))
                # the truth, for scoring the motion estimate only
                self.true_poses.append(tuple(float(v) for v in p.object_outputs[self.scene.object_layout.pose]))
                self._new_attempt = True

    def _contact(self, d, p, loop) -> None:
        scene = self.scene
        a = self._attempt()
        base = self._base_at(p.t)
        q = np.asarray(d.q, dtype=float)
        chain = chain_points(q, self.lengths, base)
        allowed = self._outside_free_space(a, base)
        self.evidence.add_configuration(chain, self.radius, d.t, attempt=a, force=True)
        entry = {"t": d.t, "position": d.position + 1, "attempt": d.attempt + 1, "joint": d.joint, "kept": False,
                 "q": q.tolist(), "base": list(base)}
        y = p.object_outputs
        touching = np.flatnonzero(y[scene.object_layout.in_contact] > 0.5) + 1
        entry["true_links"] = touching.tolist()
        entry["true_points"] = scene.object_layout.points_of(y)[touching - 1].tolist()
        entry["true_pose"] = [float(v) for v in y[scene.object_layout.pose]]
        tau = getattr(loop.signal, "external_torque", lambda: None)()
        if tau is None:
            entry["reason"] = "no external torque estimate"
            self.log.append(entry)
            return
        entry["tau_ext"] = np.asarray(tau, float).tolist()
        loc, reason = place_contact(scene.arm, q, np.asarray(tau, float), self.noise, d.joint, allowed,
                                    self.localise_from, self.min_snr)
        if loc is None:
            entry["reason"] = reason
            self.log.append(entry)
            return
        k, side = loc.link, loc.side
        point = self._to_base(loc.point[None, :], base)[0]
        entry.update(link=k, s=loc.s, s_std=loc.s_std, point=point.tolist(), force=loc.force.tolist(),
                     chi2=loc.residual, determined=loc.determined, side=side, on_cap=loc.on_cap)
        if k in touching:
            entry["true_point"] = scene.object_layout.points_of(y)[k - 1].tolist()
        if loc.residual > self.max_chi2 * scene.n:
            entry["reason"] = "torques do not fit one contact"
        else:
            unc = float(np.hypot(max(loc.s_std, 1e-3), 1e-3))
            self.evidence.add_contact(point, k, d.t, unc, configuration=chain, attempt=a)
            entry["kept"] = True
        self.log.append(entry)
