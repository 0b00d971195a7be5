"""Touch evidence: the free space the arm swept and the contacts it made.

Every configuration the arm passed through is free space: its capsules
cannot overlap the object.  Contacts are where the object's boundary is.
:class:`Evidence` keeps both, per attempt (the object may be pushed between
attempts, so each attempt's evidence is only valid at that attempt's object
pose; :mod:`octocosim.grasp.shape_model` maps them into the object's frame).

Free space is the union of the link capsules (``LineString.buffer(r)``),
grown from proprioception alone.  It is kept cheap for long runs:

* a configuration is only added when some chain point moved more than
  ``min_motion * r`` since the last one kept (the capsules of the skipped
  ones lie within that distance of kept ones, so skipping only loses free
  space, which is the safe direction);
* a chain of equal radii is buffered as one polyline (round joins and caps
  make that exactly the union of its capsules) and chains are unioned in
  batches with :func:`shapely.union_all`, each batch simplified with a
  tolerance (default 0.05 mm) well under the contact margin and then
  unioned into the accumulated free space (which therefore only grows);
  about 0.5 ms of CPU per kept configuration of a 30-link arm;
* capsules are shrunk by ``margin`` (default 0.5 mm) because a contact is
  detected a few ms late and the link may press that far in; the buffer's
  polygon is inscribed in the true capsule, which errs the same safe way.

:func:`octocosim.grasp.localisation.localise_contact` finds where along which
link a single contact acts from the estimated external joint torques.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError

__all__ = ["Contact", "Evidence"]


@dataclass(frozen=True)
class Contact:
    """One contact: a point on the object's boundary at time `t`.

    Parameters
    ----------
    point : ndarray, shape (2,)
        World position (m).
    link : int
        Link that carried it (1-based; 0 if unknown).
    t : float
        Time (s).
    uncertainty : float
        Radius (m) within which the true boundary point lies.
    normal : ndarray, shape (2,) or None
        The object's outward unit normal there (pointing at the arm), if known.
    attempt : int
        The attempt it belongs to.
    """

    point: np.ndarray
    link: int
    t: float
    uncertainty: float
    normal: np.ndarray | None
    attempt: int


class Evidence:
    """Swept free space and contacts of an exploration, per attempt.

    Parameters
    ----------
    margin : float
        Capsules are shrunk by this much (m) before they count as free
        space: the depth a link may press in before the contact is detected.
    min_motion : float
        A configuration is kept only when a chain point moved more than
        ``min_motion`` times the smallest link radius since the last kept one.
    batch : int
        Capsule chains unioned at once.
    simplify_tolerance : float
        Douglas-Peucker tolerance (m) for each batch's union.
    quad_segs : int
        Segments per quarter circle of the capsules' round ends (8 keeps the
        inscribed polygon within 0.2 % of r of the true capsule).

    Examples
    --------
    >>> ev = Evidence(margin=0.0)
    >>> ev.add_configuration([[0, 0], [0.1, 0], [0.2, 0]], 0.01, t=0.0)
    True
    >>> ev.add_configuration([[0, 0], [0.1, 0], [0.2, 0.0005]], 0.01, t=0.001)  # moved too little
    False
    >>> round(ev.free_space().area, 5)   # 0.2 x 0.02 plus the round caps
    0.00431
    >>> c = ev.add_contact([0.2, 0.02], link=2, t=0.001, uncertainty=0.001)
    >>> ev.contact_points().tolist()
    [[0.2, 0.02]]
    """

    def __init__(self, margin: float = 5e-4, min_motion: float = 0.25, batch: int = 256,
                 simplify_tolerance: float = 5e-5, quad_segs: int = 8):
        if not (margin >= 0 and min_motion >= 0 and batch >= 1 and simplify_tolerance >= 0 and quad_segs >= 1):
            raise GeometryError("Evidence: margin, min_motion, simplify_tolerance must be >= 0, batch, quad_segs >= 1")
        self.margin = float(margin)
        self.min_motion = float(min_motion)
        self.batch = int(batch)
        self.simplify_tolerance = float(simplify_tolerance)
        self.quad_segs = int(quad_segs)
        self.contacts: list[Contact] = []
        self.attempt = 0
        self._free: dict[int, object] = {}      # attempt -> accumulated union
        self._pending: dict[int, list] = {}     # attempt -> capsule chains not yet unioned
        self._last: dict[int, np.ndarray] = {}  # attempt -> last kept chain
        self._times: dict[int, list] = {}       # attempt -> times of kept configurations
        self.n_offered = 0
        self.n_kept = 0

    # -- attempts -----------------------------------------------------------
    def begin_attempt(self) -> int:
        """Start a new attempt (the object may have moved); returns its index.

        The first attempt is 0 and needs no call.
        """
        if self._free or self._pending or self.contacts:
            self.attempt += 1
        return self.attempt

    @property
    def attempts(self) -> list[int]:
        """Attempt indices that hold any evidence, ascending."""
        a = set(self._free) | set(self._pending) | {c.attempt for c in self.contacts}
        return sorted(a)

    # -- free space ---------------------------------------------------------
    def add_configuration(self, chain_points, radius, t: float, attempt: int | None = None,
                          force: bool = False) -> bool:
        """Add one arm configuration to the swept free space.

        Parameters
        ----------
        chain_points : array_like, shape (n+1, 2)
            Base, joints and tip (``Arm.link_points(q)``).
        radius : float or array_like, shape (n,)
            Capsule radius of each link.
        t : float
            Time (s).
        attempt : int, optional
            Default the current attempt.
        force : bool
            Keep it even if the arm barely moved (e.g. the configuration at
            a contact).

        Returns
        -------
        bool
            Whether it was kept.
        """
        pts = np.asarray(chain_points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise GeometryError(f"chain_points: got shape {pts.shape}: expected finite (n+1, 2), n >= 1")
        r = np.broadcast_to(np.asarray(radius, dtype=float), (len(pts) - 1,))
        if not np.all(r > 0):
            raise GeometryError("radius: must be > 0")
        a = self.attempt if attempt is None else int(attempt)
        self.n_offered += 1
        last = self._last.get(a)
        if (not force and last is not None and last.shape == pts.shape
                and np.max(np.hypot(*(pts - last).T)) <= self.min_motion * float(r.min())):
            return False
        self._last[a] = pts.copy()
        self._times.setdefault(a, []).append(float(t))
        self._pending.setdefault(a, []).append(self._capsules(pts, r))
        self.n_kept += 1
        if len(self._pending[a]) >= self.batch:
            self._flush(a)
        return True

    def _capsules(self, pts: np.ndarray, r: np.ndarray):
        import shapely

        rr = r - self.margin
        if np.any(rr <= 0):
            raise GeometryError(f"radius: {float(r.min())} is not larger than the margin {self.margin}")
        if np.all(rr == rr[0]):
            # one polyline: round joins/caps make it the union of its capsules
            return shapely.buffer(shapely.linestrings(pts), float(rr[0]), quad_segs=self.quad_segs)
        segs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
        return shapely.union_all(shapely.buffer(segs, rr, quad_segs=self.quad_segs))

    def _flush(self, a: int) -> None:
        import shapely

        pend = self._pending.pop(a, [])
        if not pend:
            return
        u = shapely.union_all(pend)
        if self.simplify_tolerance > 0:
            # Only the new batch is simplified: the accumulated free space
            # then only ever grows, so a model carved from it only shrinks.
            u = shapely.simplify(u, self.simplify_tolerance, preserve_topology=True)
        acc = self._free.get(a)
        self._free[a] = u if acc is None else shapely.union(acc, u)

    def free_space(self, attempt: int | None = None):
        """The swept free space (world frame) of one attempt, or of all.

        Parameters
        ----------
        attempt : int, optional
            The attempt; default all of them.

        Returns
        -------
        shapely geometry
            A (Multi)Polygon, empty if nothing was swept.
        """
        import shapely
        from shapely import Polygon

        keys = list(set(self._free) | set(self._pending)) if attempt is None else [int(attempt)]
        for a in keys:
            self._flush(a)
        parts = [self._free[a] for a in keys if a in self._free]
        if not parts:
            return Polygon()
        return parts[0] if len(parts) == 1 else shapely.union_all(parts)

    # -- contacts -----------------------------------------------------------
    def add_contact(self, point, link: int, t: float, uncertainty: float, normal=None, configuration=None,
                    attempt: int | None = None) -> Contact:
        """Record a contact: a point of the object's boundary.

        Parameters
        ----------
        point : array_like, shape (2,)
            World position of the contact (on the link's surface).
        link : int
            Link carrying it (1-based; 0 if unknown).
        t : float
        uncertainty : float
            Radius (m) within which the true boundary point lies (> 0).
        normal : array_like, shape (2,), optional
            The object's outward normal.  If omitted and `configuration` is
            given, it is the direction from the point to the nearest point
            of `link`'s centreline (the arm is outside the object).
        configuration : array_like, shape (n+1, 2), optional
            Chain points at the contact (only used for the normal).  Add it
            to the free space too, with ``add_configuration(..., force=True)``:
            that pressed-in capsule is what puts the model's boundary within
            ``margin`` of the contact.
        attempt : int, optional
        """
        p = np.asarray(point, dtype=float).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise GeometryError(f"point: got {np.asarray(point).tolist()!r}: expected 2 finite coordinates")
        if not (np.isfinite(uncertainty) and uncertainty > 0):
            raise GeometryError(f"uncertainty: got {uncertainty!r}: must be > 0")
        n = None
        if normal is not None:
            n = np.asarray(normal, dtype=float).reshape(2)
            n = n / np.hypot(*n)
        elif configuration is not None and link >= 1:
            c = np.asarray(configuration, dtype=float)
            a, b = c[link - 1], c[link]
            d = b - a
            s = np.clip(np.dot(p - a, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
            v = a + s * d - p
            if np.hypot(*v) > 0:
                n = v / np.hypot(*v)
        con = Contact(p, int(link), float(t), float(uncertainty), n, self.attempt if attempt is None else int(attempt))
        self.contacts.append(con)
        return con

    def times(self, attempt: int | None = None) -> np.ndarray:
        """Times of the kept configurations of one attempt (or all), in order of addition.

        Parameters
        ----------
        attempt : int, optional
            The attempt; default all of them.
        """
        keys = sorted(self._times) if attempt is None else [int(attempt)]
        return np.array([t for a in keys for t in self._times.get(a, [])], dtype=float)

    def contact_points(self, attempt: int | None = None) -> np.ndarray:
        """(m, 2) contact positions of one attempt (or all), in insertion order.

        Parameters
        ----------
        attempt : int, optional
            The attempt; default all of them.
        """
        pts = [c.point for c in self.contacts if attempt is None or c.attempt == attempt]
        return np.array(pts, dtype=float).reshape(-1, 2)

    def contact_normals(self, attempt: int | None = None) -> np.ndarray:
        """(m, 2) outward normals in the order of :meth:`contact_points`; NaN where unknown.

        Parameters
        ----------
        attempt : int, optional
            The attempt; default all of them.
        """
        nan = np.full(2, np.nan)
        return np.array([nan if c.normal is None else c.normal for c in self.contacts
                         if attempt is None or c.attempt == attempt], dtype=float).reshape(-1, 2)

    def contact_uncertainties(self, attempt: int | None = None) -> np.ndarray:
        """(m,) contact uncertainties, in the order of :meth:`contact_points`.

        Parameters
        ----------
        attempt : int, optional
            The attempt; default all of them.
        """
        return np.array([c.uncertainty for c in self.contacts if attempt is None or c.attempt == attempt], float)
