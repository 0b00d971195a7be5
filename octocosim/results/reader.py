"""Reading a results directory back: what the figures and reports need, from the files alone.

A run writes plain files (``summary.json``, ``attempts.json``,
``trajectory.csv``, ``reconstruction.geojson``, ...); :func:`load_results`
reads them into a :class:`Results`, so ``octocosim report DIR`` can redraw a
run without re-running it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["Results", "load_results", "moved_polygon"]


@dataclass
class Results:
    """What the figures need from a results directory.

    Parameters
    ----------
    attempts : list of dict
        ``position``, ``attempt``, ``t``, ``base_pose`` and ``points`` (the
        n+1 chain points: base, joints, tip) of each recorded attempt.
    reconstructions : list of (int, shapely Polygon)
        The reconstruction after each attempt (1-based attempt number).
    tight_models : list of (int, shapely Polygon)
        With the evidence model: the model held to the kept contacts' hull after each attempt
        (``hull.extent`` 0, from the same evidence).
    truth : shapely Polygon or None
        The true object at its initial pose.
    object_initial_pose, object_final_pose : tuple of 3 floats
    time, object_xy, object_heading : arrays
        The object's recorded pose over time (may be empty).
    summary : dict
        ``summary.json`` (empty if absent).
    """

    attempts: list = field(default_factory=list)
    reconstructions: list = field(default_factory=list)
    tight_models: list = field(default_factory=list)
    truth: Optional[object] = None
    object_initial_pose: tuple = (0.0, 0.0, 0.0)
    object_final_pose: tuple = (0.0, 0.0, 0.0)
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    object_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    object_heading: np.ndarray = field(default_factory=lambda: np.zeros(0))
    summary: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return str(self.summary.get("scenario", ""))

    def area_errors(self, against: str = "initial") -> list:
        """Area error (%) after each attempt, against the object's ``initial`` or ``final`` pose.

        Parameters
        ----------
        against : {'initial', 'final'}
            The pose of the true object compared with; without the summary's figures only
            ``'initial'`` can be computed (from :attr:`truth`), ``'final'`` gives ``[]``.
        """
        key = "area_error_after_attempt" if against == "initial" else "area_error_final_pose_after_attempt"
        if self.summary.get(key) is not None:
            return list(self.summary[key])
        if against != "initial" or self.truth is None:
            return []
        from ..grasp.metrics import area_error

        return [area_error(p, self.truth) for _, p in self.reconstructions]

    def position_starts(self) -> list[int]:
        """Attempt numbers (1-based) that begin a new base position, after the first."""
        return [k + 1 for k in range(1, len(self.attempts))
                if self.attempts[k]["position"] != self.attempts[k - 1]["position"]]


def _read_columns(path: Path, names: list[str]) -> dict:
    with open(path) as f:
        header = f.readline().strip().split(",")
    missing = [n for n in names if n not in header]
    if missing:
        return {}
    cols = [header.index(n) for n in names]
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=cols, ndmin=2)
    return {n: data[:, k] for k, n in enumerate(names)}


def load_results(directory) -> Results:
    """Read a results directory written by ``octocosim run``.

    Files that are missing leave the matching fields empty, so a run that
    stopped early can still be drawn.

    Parameters
    ----------
    directory : path-like
        The results directory.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> _ = (d / "attempts.json").write_text(json.dumps({"base_poses": [[0, 0, 0]],
    ...     "object_initial_pose": [0.2, 0.1, 0.0], "object_final_pose": [0.21, 0.1, 0.0],
    ...     "attempts": [{"position": 1, "attempt": 1, "t": 5.0, "base_pose": [0, 0, 0],
    ...                   "points": [[0, 0], [0.1, 0], [0.2, 0.05]]}]}))
    >>> r = load_results(d)
    >>> len(r.attempts), r.object_final_pose, r.truth is None
    (1, (0.21, 0.1, 0.0), True)
    """
    from shapely.geometry import shape

    d = Path(directory)
    r = Results()
    if (d / "summary.json").exists():
        r.summary = json.loads((d / "summary.json").read_text())
    if (d / "attempts.json").exists():
        att = json.loads((d / "attempts.json").read_text())
        r.attempts = att.get("attempts", [])
        r.object_initial_pose = tuple(att.get("object_initial_pose", r.object_initial_pose))
        r.object_final_pose = tuple(att.get("object_final_pose", r.object_initial_pose))
    if (d / "reconstruction.geojson").exists():
        for feat in json.loads((d / "reconstruction.geojson").read_text())["features"]:
            props = feat.get("properties") or {}
            if "after_attempt" in props:
                r.reconstructions.append((int(props["after_attempt"]), shape(feat["geometry"])))
            elif "tight_after_attempt" in props:
                r.tight_models.append((int(props["tight_after_attempt"]), shape(feat["geometry"])))
            else:
                r.truth = shape(feat["geometry"])
    if (d / "trajectory.csv").exists():
        cols = _read_columns(d / "trajectory.csv", ["t", "object_x", "object_y", "object_heading"])
        if cols:
            r.time = cols["t"]
            r.object_xy = np.column_stack([cols["object_x"], cols["object_y"]])
            r.object_heading = cols["object_heading"]
    return r


def moved_polygon(polygon, pose_from, pose_to):
    """`polygon` carried rigidly from the object pose `pose_from` to `pose_to`.

    The true object is stored at its initial pose; this draws it where the
    arm left it.

    Parameters
    ----------
    polygon : shapely geometry
        The object at `pose_from`.
    pose_from, pose_to : (x, y, heading)
        Object poses, m and rad.

    Examples
    --------
    >>> import math
    >>> from shapely.geometry import box
    >>> p = moved_polygon(box(-0.05, -0.05, 0.05, 0.05), (0, 0, 0), (1.0, 0.0, math.pi / 2))
    >>> [round(c, 6) + 0.0 for c in p.bounds]
    [0.95, -0.05, 1.05, 0.05]
    """
    from shapely import affinity

    x0, y0, th0 = (float(v) for v in pose_from)
    x1, y1, th1 = (float(v) for v in pose_to)
    g = affinity.rotate(polygon, th1 - th0, origin=(x0, y0), use_radians=True)
    return affinity.translate(g, x1 - x0, y1 - y0)
