"""Synthetic touch evidence from a known shape (and motion), for the evidence tests.

Capsule chains are grown link by link around a shape: *touching* chains
have one link tangent to the boundary at a chosen point (pressed in by a
small depth, as a late contact detection leaves it) and every other link
clear of it; *free* chains keep clear of the shape everywhere.  Contacts are
reported with bounded noise (uniform in a disk), and the contact's
uncertainty is that bound.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import Point, Polygon, box
from shapely.affinity import affine_transform

from octocosim.grasp.evidence import Evidence


def square(side=0.1):
    return box(-side / 2, -side / 2, side / 2, side / 2)


def regular(n, circumradius):
    ang = np.pi / 2 + 2 * np.pi * np.arange(n) / n
    return Polygon(np.column_stack([circumradius * np.cos(ang), circumradius * np.sin(ang)]))


def l_shape():
    return Polygon([(0, 0), (0.1, 0), (0.1, 0.05), (0.05, 0.05), (0.05, 0.1), (0, 0.1)])


def u_shape(width=0.14, height=0.12, notch_width=0.05, notch_depth=0.08):
    """A U: outer box minus a notch open at the top (notch 0.05 x 0.08 by default)."""
    w, h, nw, nd = width, height, notch_width, notch_depth
    return Polygon([(0, 0), (w, 0), (w, h), ((w + nw) / 2, h), ((w + nw) / 2, h - nd),
                    ((w - nw) / 2, h - nd), ((w - nw) / 2, h), (0, h)])


def circle(r=0.05):
    return Point(0, 0).buffer(r, quad_segs=64)


SHAPES = {"square": square, "triangle": lambda: regular(3, 0.075), "pentagon": lambda: regular(5, 0.065),
          "l_shape": l_shape, "u_shape": u_shape, "circle": circle}


def pose_transform(geom, pose):
    """Place object-frame geometry at world pose (x, y, heading)."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    return affine_transform(geom, [c, -s, s, c, x, y])


def world_to_object(points, pose):
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    d = np.asarray(points, float) - [x, y]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _boundary_sample(shape, rng):
    """A point on the exterior, uniform in arc length, and the outward normal there."""
    ring = np.asarray(shape.exterior.coords)
    if not shape.exterior.is_ccw:
        ring = ring[::-1]
    edges = ring[1:] - ring[:-1]
    lengths = np.hypot(*edges.T)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = rng.uniform(0, cum[-1])
    k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(edges) - 1)
    t = edges[k] / lengths[k]
    return ring[k] + t * (s - cum[k]), np.array([t[1], -t[0]])


def _corner_sample(shape, rng):
    """A convex vertex and a normal drawn from its normal cone (a link resting on the corner)."""
    ring = np.asarray(shape.exterior.coords)[:-1]
    if not shape.exterior.is_ccw:
        ring = ring[::-1]
    m = len(ring)
    for _ in range(50):
        k = int(rng.integers(m))
        e_in, e_out = ring[k] - ring[k - 1], ring[(k + 1) % m] - ring[k]
        if e_in[0] * e_out[1] - e_in[1] * e_out[0] <= 0:
            continue  # reflex (concave) vertex: no capsule rests on it
        a1 = np.arctan2(-e_in[0], e_in[1])  # outward normals (right of ccw edges)
        a2 = np.arctan2(-e_out[0], e_out[1])
        da = (a2 - a1 + np.pi) % (2 * np.pi) - np.pi
        a = a1 + rng.uniform(0.05, 0.95) * da
        return ring[k], np.array([np.cos(a), np.sin(a)])
    return None


def _clear(shape, seg, need, strict):
    """The link `seg` keeps `need` from the shape, or (not `strict`: starting closer, next to the
    contact link) gets no closer."""
    d = shapely.distance(shape, shapely.linestrings(seg))
    if strict:
        return d >= need
    return d >= min(need, shapely.distance(shape, Point(seg[0]))) - 1e-12


def _grow(shape, start_pts, rng, n_more, radius, length, clearance, turn=0.6, strict=False):
    """Extend a chain at its last point by up to n_more links, each clear of the shape."""
    pts = [np.asarray(p, float) for p in start_pts]
    heading = np.arctan2(*(pts[-1] - pts[-2])[::-1])
    for _ in range(n_more):
        for _try in range(20):
            h = heading + rng.uniform(-turn, turn)
            nxt = pts[-1] + length * np.array([np.cos(h), np.sin(h)])
            if _clear(shape, [pts[-1], nxt], radius + clearance, strict):
                pts.append(nxt)
                heading = h
                break
        else:
            break
    return pts


def touching_chain(shape, rng, radius, length, n_links, depth=0.0, clearance=2e-4, boundary_point=None):
    """A chain touching `shape` at one boundary point with one link.

    Returns (chain (m+1, 2), true contact point, 1-based contact link, outward normal) or None if the
    tangent link would overlap the shape elsewhere (near a concave corner).
    """
    if boundary_point is None:
        b, n = _boundary_sample(shape, rng)
    else:
        b, n = boundary_point
    e = np.array([-n[1], n[0]]) * rng.choice([-1.0, 1.0])
    c = b + (radius - depth) * n
    s = rng.uniform(0.1, 0.9) * length
    a0, a1 = c - s * e, c + (length - s) * e
    cap = shapely.buffer(shapely.linestrings([a0, a1]), radius - depth - 1e-9)
    if cap.intersection(shape).area > 1e-12:
        return None
    k_before = int(rng.integers(0, n_links))
    back = _grow(shape, [a1, a0], rng, k_before, radius, length, clearance)[::-1]
    chain = _grow(shape, back, rng, n_links - len(back) + 1, radius, length, clearance)
    link = len(back) - 1  # back ends with a0 (index len-2), a1 (len-1): link number len-1
    return np.array(chain), b, link, n


def tip_chain(shape, rng, radius, length, n_links, boundary_point, depth=0.0, clearance=2e-4, tilt=0.5):
    """A chain whose tip cap touches `shape` at a boundary point (b, outward normal n).

    The last link points at the object, within `tilt` of the normal: how an
    arm's tip probes a notch too narrow for a link to lie in.  Returns
    (chain, contact point, link, normal) or None if it does not fit.
    """
    b, n = boundary_point
    tip = b + (radius - depth) * n
    h = np.arctan2(n[1], n[0]) + rng.uniform(-tilt, tilt)
    back = tip + length * np.array([np.cos(h), np.sin(h)])
    cap = shapely.buffer(shapely.linestrings([back, tip]), radius - depth - 1e-9)
    if cap.intersection(shape).area > 1e-12:
        return None
    chain = _grow(shape, [tip, back], rng, n_links - 1, radius, length, clearance, strict=True)[::-1]
    return np.array(chain), b, len(chain) - 1, n


def free_chain(shape, rng, radius, length, n_links, region, clearance=2e-4):
    """A chain clear of `shape` everywhere, starting at a random point of `region`."""
    minx, miny, maxx, maxy = region.bounds
    for _ in range(200):
        p = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
        if not region.contains(Point(p)):
            continue
        h = rng.uniform(-np.pi, np.pi)
        q = p + length * np.array([np.cos(h), np.sin(h)])
        if _clear(shape, [p, q], radius + clearance, True):
            pts = _grow(shape, [p, q], rng, n_links - 1, radius, length, clearance, turn=0.8, strict=True)
            return np.array(pts)
    return None


def make_evidence(shape, n_contacts, n_free, rng, radius=0.01, length=0.04, n_links=5, noise=3e-4,
                  depth=5e-4, poses=None, evidence=None, free_region=None, margin=5e-4, corner_fraction=0.0,
                  normal_noise=0.0):
    """Evidence of `n_contacts` touching and `n_free` free chains around `shape`.

    With `poses` (A, 3) the evidence is split over A attempts, the shape at
    pose ``poses[a]`` in attempt a.  Each touching capsule is pressed in by
    a depth uniform in [0, `depth`] (``depth <= margin``); its contact is
    reported on the capsule's surface plus noise uniform in a disk of
    radius `noise`, with uncertainty ``noise + margin``.  Returns
    (evidence, (m, 2) true world contact points).  `corner_fraction` of
    the contacts are links resting on a convex vertex (normal anywhere in
    its cone); reported normals are turned by N(0, `normal_noise`) rad.
    """
    ev = Evidence(margin=margin) if evidence is None else evidence
    poses = np.zeros((1, 3)) if poses is None else np.asarray(poses, float)
    truth = []
    for a, pose in enumerate(poses):
        if a:
            ev.begin_attempt()
        world = pose_transform(shape, pose)
        region = (world.buffer(0.06).difference(world.buffer(radius)) if free_region is None
                  else pose_transform(free_region, pose))
        t = 0.0
        got = 0
        while got < n_contacts // len(poses) + (a < n_contacts % len(poses)):
            bp = _corner_sample(world, rng) if rng.uniform() < corner_fraction else None
            res = touching_chain(world, rng, radius, length, n_links, depth=rng.uniform(0, depth), boundary_point=bp)
            if res is None:
                continue
            chain, b, link, nrm = res
            t += 0.01
            ev.add_configuration(chain, radius, t, force=True)
            # Reported where the pressed-in capsule's surface is, plus noise:
            # the true boundary is within margin + noise of it.
            d = radius - np.hypot(*(shapely.get_coordinates(shapely.shortest_line(
                shapely.linestrings(chain[link - 1:link + 1]), Point(b)))[0] - b))
            r, phi = noise * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            c = b - d * nrm + r * np.array([np.cos(phi), np.sin(phi)])
            g = rng.normal(0, normal_noise) if normal_noise else 0.0
            nrm = np.array([np.cos(g) * nrm[0] - np.sin(g) * nrm[1], np.sin(g) * nrm[0] + np.cos(g) * nrm[1]])
            ev.add_contact(c, link, t, max(noise + ev.margin, 1e-5), normal=nrm)
            truth.append(b)
            got += 1
        for _ in range(n_free):
            ch = free_chain(world, rng, radius, length, n_links, region)
            if ch is not None:
                t += 0.01
                ev.add_configuration(ch, radius, t, force=True)
    return ev, np.array(truth).reshape(-1, 2)


def perfect_evidence(shape, spacing, rng, radius=0.01, length=0.04, n_links=4, skip=None, margin=5e-4):
    """Noise-free contacts every `spacing` along the whole boundary, each with a touching chain.

    Where no tangent capsule fits (within r of a concave corner) the
    contact is still recorded, without a chain.  `skip` (a polygon):
    boundary points inside it get neither.  Returns (evidence, contacts).
    """
    from octocosim.studies.shapes import boundary_points

    ev = Evidence(margin=margin)
    ring = shapely.segmentize(shape.exterior, spacing)
    pts = boundary_points(Polygon(ring), 1)
    kept = []
    for i, b in enumerate(pts):
        if skip is not None and skip.covers(Point(b)):
            continue
        nxt = pts[(i + 1) % len(pts)]
        t = (nxt - b) / np.hypot(*(nxt - b))
        if not shape.exterior.is_ccw:
            t = -t
        nrm = np.array([t[1], -t[0]])
        res = None
        for attempt in range(10):  # a link lying on the boundary, else the tip poking at it
            make = touching_chain if attempt < 5 else tip_chain
            res = make(shape, rng, radius, length, n_links, boundary_point=(b, nrm))
            if res is not None:
                break
        if res is not None:
            ev.add_configuration(res[0], radius, float(i), force=True)
        ev.add_contact(b, res[2] if res else 0, float(i), 1e-5, normal=nrm)
        kept.append(b)
    return ev, np.array(kept)


def accumulating_pushes(shape, rng, attempts, step=0.004, rot=0.03):
    """Object frame (= world at the first attempt) to world at each attempt: accumulating pushes,
    shifts up to `step` and turns up to `rot` about the centroid per attempt."""
    c = np.array(shape.centroid.coords[0])
    poses, d, th = [np.zeros(3)], np.zeros(2), 0.0
    for _ in range(1, attempts):
        d, th = d + rng.uniform(-step, step, 2), th + rng.uniform(-rot, rot)
        rc = np.array([np.cos(th) * c[0] - np.sin(th) * c[1], np.sin(th) * c[0] + np.cos(th) * c[1]])
        poses.append(np.array([*(c - rc + d), th]))
    return np.array(poses)
