"""Planar polygon geometry for object files: convexity, mass properties, convex decomposition.

An object file's outline is checked (:func:`is_convex`), its mass
properties computed as a uniform lamina (:func:`polygon_mass_properties`)
and a concave outline split into convex pieces for the contact model
(:func:`convex_decomposition`).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import GeometryError

__all__ = ["is_convex", "polygon_mass_properties", "convex_decomposition", "signed_area"]


def signed_area(v: np.ndarray) -> float:
    """Signed area of the polygon with vertices `v` (counter-clockwise positive).

    Parameters
    ----------
    v : ndarray, shape (n, 2)
        The vertices, in order.

    Examples
    --------
    >>> signed_area(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    0.5
    """
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def is_convex(vertices: Sequence[Sequence[float]], tol: float = 1e-12) -> bool:
    """Whether a simple polygon (either orientation) is convex.

    Parameters
    ----------
    vertices : sequence of (x, y)
        The outline, in order.
    tol : float
        Smallest cross product of consecutive edges, relative to the square of the largest
        coordinate, that counts as a turn; collinear vertices make the polygon not convex.

    Examples
    --------
    >>> is_convex([(0, 0), (1, 0), (1, 1), (0, 1)])
    True
    >>> is_convex([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    False
    """
    v = np.asarray(vertices, float)
    if signed_area(v) < 0:
        v = v[::-1]
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    scale = float(np.max(np.abs(v))) ** 2 or 1.0
    return bool(np.all(cross > tol * scale))


def _fan_integrals(v: np.ndarray) -> tuple[float, float]:
    """Exact integrals of r**2 and r over a simple polygon (r from the origin)."""
    a, b = v, np.roll(v, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    # Second moment: classic triangle-fan (Green's theorem) formula.
    i2 = float(np.sum(cross * (a[:, 0] ** 2 + a[:, 0] * b[:, 0] + b[:, 0] ** 2
                               + a[:, 1] ** 2 + a[:, 1] * b[:, 1] + b[:, 1] ** 2)) / 12.0)
    # First moment of r: integrate rho(theta)**3 / 3 over each signed fan triangle in closed form.
    i1 = 0.0
    for p, q, c in zip(a, b, cross):
        e = q - p
        length = math.hypot(*e)
        h = abs(c) / length if length > 0 else 0.0
        if h <= 1e-15 * max(1.0, length):
            continue
        t = e / length
        s1, s2 = float(np.dot(p, t)), float(np.dot(q, t))
        prim = lambda s: h * s * math.hypot(h, s) + h ** 3 * math.asinh(s / h)  # noqa: E731
        i1 += math.copysign(1.0, c) * (prim(s2) - prim(s1)) / 6.0
    return i2, i1


def polygon_mass_properties(vertices: Sequence[Sequence[float]]) -> tuple[float, np.ndarray, float, float]:
    """Area, centroid, polar second moment and mean radius of a uniform lamina.

    The second moment ``J = integral of r**2 dA`` and the mean radius
    ``integral of r dA / area`` are both about the centroid; the inertia is
    ``mass * J / area`` and the mean radius is the lever arm of the table
    friction torque under uniform pressure.

    Parameters
    ----------
    vertices : sequence of (x, y)
        A simple polygon, either orientation, m.

    Examples
    --------
    >>> area, c, J, rbar = polygon_mass_properties([(0, 0), (2, 0), (2, 2), (0, 2)])
    >>> round(area, 12), c.tolist(), round(J, 12)
    (4.0, [1.0, 1.0], 2.666666666667)
    >>> round(float(rbar) / 2, 6)   # (sqrt(2) + asinh(1)) / 6 for a unit square
    0.382598
    """
    v = np.asarray(vertices, float)
    if signed_area(v) < 0:
        v = v[::-1]
    a, b = v, np.roll(v, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = 0.5 * float(np.sum(cross))
    if area <= 0:
        raise GeometryError("polygon_mass_properties: polygon has zero area")
    cx = float(np.sum((a[:, 0] + b[:, 0]) * cross)) / (6 * area)
    cy = float(np.sum((a[:, 1] + b[:, 1]) * cross)) / (6 * area)
    c = np.array([cx, cy])
    i2, i1 = _fan_integrals(v - c)
    return area, c, i2, i1 / area


def convex_decomposition(vertices: Sequence[Sequence[float]]) -> list[np.ndarray]:
    """Split a simple polygon into convex pieces by diagonals from reflex vertices.

    Each step cuts at a reflex vertex along the interior diagonal that leaves
    the fewest reflex vertices, so an L comes out as two quadrilaterals.
    Pieces are counter-clockwise.

    Parameters
    ----------
    vertices : sequence of (x, y)
        A simple polygon, either orientation; a convex one is returned whole.

    Examples
    --------
    >>> pieces = convex_decomposition([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    >>> [len(p) for p in pieces], sum(polygon_mass_properties(p)[0] for p in pieces)
    ([4, 4], 3.0)
    """
    from shapely.geometry import LineString, Polygon

    v = np.asarray(vertices, float)
    if signed_area(v) < 0:
        v = v[::-1]
    if is_convex(v):
        return [v]
    n = len(v)
    poly = Polygon(v)

    def reflex(w: np.ndarray) -> list[int]:
        e = np.roll(w, -1, axis=0) - w
        cr = np.roll(e, 1, axis=0)[:, 0] * e[:, 1] - np.roll(e, 1, axis=0)[:, 1] * e[:, 0]
        return [i for i in range(len(w)) if cr[i] <= 0]

    r = reflex(v)[0]
    best = None
    for j in range(n):
        if j in (r, (r + 1) % n, (r - 1) % n):
            continue
        if not LineString([v[r], v[j]]).relate_pattern(poly, "1FF******"):
            continue
        lo, hi = sorted((r, j))
        parts = [v[lo:hi + 1], np.vstack([v[hi:], v[:lo + 1]])]
        score = sum(len(reflex(p)) for p in parts)
        if best is None or score < best[0]:
            best = (score, parts)
    if best is None:
        raise GeometryError("convex_decomposition: no interior diagonal found (polygon not simple?)")
    return [piece for part in best[1] for piece in convex_decomposition(part)]
