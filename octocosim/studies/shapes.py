"""Test shapes for the inverse convex hull studies (paper Section 3.2).

The paper's three shapes are regular polygons inscribed in a circle of
diameter 2: an equilateral triangle (side 1.7321), a square (1.4142) and a
regular pentagon (1.1756).  "Perfect information" is their own boundary
discretised at N points per side (:func:`boundary_points`).
:func:`random_links` places straight links against a polygon's boundary,
like the paper's Figure 3 (coarse, link-like contact information).
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError

__all__ = ["regular_polygon", "paper_shapes", "boundary_points", "polygon_from_wkt", "random_links"]


def regular_polygon(sides: int, circumradius: float = 1.0, rotation: float = np.pi / 2,
                    centre=(0.0, 0.0)):
    """A regular polygon, counter-clockwise, first vertex at angle `rotation`.

    Parameters
    ----------
    sides : int
        Number of sides, at least 3.
    circumradius : float
        Distance from the centre to each vertex.
    rotation : float
        Angle of the first vertex from the x axis, rad.
    centre : (x, y)
        The centre.

    Examples
    --------
    >>> p = regular_polygon(4)
    >>> round(p.length / 4, 4)
    1.4142
    """
    from shapely import Polygon

    if int(sides) != sides or sides < 3:
        raise GeometryError(f"sides: got {sides!r}: must be an integer >= 3")
    ang = rotation + 2 * np.pi * np.arange(int(sides)) / sides
    return Polygon(np.column_stack([centre[0] + circumradius * np.cos(ang),
                                    centre[1] + circumradius * np.sin(ang)]))


def paper_shapes() -> dict:
    """The paper's triangle, square and pentagon, inscribed in a circle of diameter 2.

    Returns
    -------
    dict of str to shapely.Polygon
        Keys ``"triangle"``, ``"square"``, ``"pentagon"``, centred on the origin.

    Examples
    --------
    >>> {k: round(p.length / len(p.exterior.coords[:-1]), 4) for k, p in paper_shapes().items()}
    {'triangle': 1.7321, 'square': 1.4142, 'pentagon': 1.1756}
    """
    return {name: regular_polygon(n) for name, n in (("triangle", 3), ("square", 4), ("pentagon", 5))}


def boundary_points(polygon, n_per_side: int) -> np.ndarray:
    """`n_per_side` evenly spaced points on each side of `polygon`'s exterior.

    Each side contributes its first vertex and ``n_per_side - 1`` points
    along it (its last vertex is the next side's first), so there are
    ``n_per_side * sides`` points and none repeated.

    Parameters
    ----------
    polygon : shapely.Polygon
        The shape; its exterior's vertex order is kept.
    n_per_side : int
        Points per side, at least 1.

    Examples
    --------
    >>> from shapely import box
    >>> boundary_points(box(0, 0, 2, 2), 2)
    array([[2., 0.],
           [2., 1.],
           [2., 2.],
           [1., 2.],
           [0., 2.],
           [0., 1.],
           [0., 0.],
           [1., 0.]])
    """
    if int(n_per_side) != n_per_side or n_per_side < 1:
        raise GeometryError(f"n_per_side: got {n_per_side!r}: must be an integer >= 1")
    ring = np.asarray(polygon.exterior.coords, dtype=float)
    start, end = ring[:-1], ring[1:]
    t = (np.arange(int(n_per_side)) / n_per_side)[None, :, None]
    return (start[:, None, :] * (1 - t) + end[:, None, :] * t).reshape(-1, 2)


def polygon_from_wkt(text: str):
    """Parse a WKT polygon, refusing anything that is not one valid polygon.

    Parameters
    ----------
    text : str
        The WKT, e.g. ``"POLYGON ((0 0, 1 0, 1 1, 0 0))"``.

    Raises
    ------
    GeometryError
        If `text` is not WKT, not a polygon, or not a valid polygon of positive area.

    Examples
    --------
    >>> polygon_from_wkt("POLYGON ((0 0, 2 0, 2 1, 0 1, 0 0))").area
    2.0
    """
    import shapely
    from shapely import Polygon

    try:
        geom = shapely.from_wkt(text)
    except Exception as e:  # shapely raises its own GEOSException type
        raise GeometryError(f"shape: got {text!r}: not valid WKT ({e})") from None
    if not isinstance(geom, Polygon) or geom.is_empty:
        raise GeometryError(f"shape: got {text!r}: expected a WKT POLYGON, got {geom.geom_type}")
    if not geom.is_valid or geom.area <= 0:
        raise GeometryError(f"shape: got {text!r}: the polygon is invalid (self-intersecting or zero area): "
                            f"{shapely.is_valid_reason(geom)}")
    return geom


def random_links(polygon, n_links: int, length: float, max_angle: float = 0.6, seed=None) -> np.ndarray:
    """Links touching `polygon`'s boundary from outside, at random places.

    Each link has one end on the boundary, at a point uniformly distributed
    along the perimeter, and runs along the boundary's tangent (either way)
    turned outwards by a random angle in ``[0, max_angle]``, so it touches
    the object without passing through it (for convex polygons).

    Parameters
    ----------
    polygon : shapely.Polygon
    n_links : int
    length : float
        Link length.
    max_angle : float
        Largest outward tilt from the tangent, radians.
    seed : int or numpy.random.Generator, optional

    Returns
    -------
    ndarray, shape (n_links, 2, 2)
        End points, for :func:`octocosim.grasp.inverse_hull.discretise_links`.

    Examples
    --------
    >>> links = random_links(paper_shapes()["square"], 5, 0.5, seed=0)
    >>> links.shape
    (5, 2, 2)
    """
    rng = np.random.default_rng(seed)
    ring = np.asarray(polygon.exterior.coords, dtype=float)
    if not polygon.exterior.is_ccw:
        ring = ring[::-1]
    edges = ring[1:] - ring[:-1]
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = rng.uniform(0, cum[-1], int(n_links))
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(edges) - 1)
    tangent = edges[k] / lengths[k, None]
    contact = ring[k] + tangent * (s - cum[k])[:, None]
    outward = np.column_stack([tangent[:, 1], -tangent[:, 0]])  # right of a ccw edge
    sign = rng.choice([-1.0, 1.0], int(n_links))[:, None]
    tilt = rng.uniform(0, max_angle, int(n_links))[:, None]
    direction = sign * tangent * np.cos(tilt) + outward * np.sin(tilt)
    links = np.stack([contact, contact + length * direction], axis=1)
    return links
