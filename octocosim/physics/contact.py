"""Contact between the arm's capsule links and the object's convex pieces, in CasADi SX.

Each arm link is a capsule: the segment between two chain points,
thickened by the link radius.  The object is a convex polygon (or several
convex pieces) thickened by a rounding radius; a circle is one vertex with
the circle's radius as rounding.

Contact law, per (link, convex piece) pair:

* signed distance between the link's core segment and the polygon from
  their closest features; if the segment enters the polygon, minus the
  separating-axis penetration instead (continuous at zero);
* depth ``d = link_radius + rounding_radius - signed distance``;
* normal force ``k d**p (1 + c d')`` (Hunt-Crossley) clipped at zero, with
  ``d'`` the approach speed at the contact point; tangential regularised
  Coulomb friction ``-mu f_n v_t / sqrt(v_t**2 + v_c**2)``;
* the point of application is the depth-weighted centre of the closest
  features (so a link lying flat on a face pushes at the middle of the
  overlap, and the point moves continuously as the link tilts), placed
  halfway through the overlap along the normal.

:func:`link_contact_functions` sums one link's contact over all pieces; the
object model (:mod:`octocosim.physics.object_model`) applies minus the
links' forces to the object.
"""

from __future__ import annotations

import functools

import casadi as ca

__all__ = ["CONTACT_PARAMETERS", "contact_function", "link_contact_functions"]

CONTACT_PARAMETERS = ("contact_stiffness", "contact_exponent", "contact_damping", "contact_mu", "contact_velocity")
"""Order of the contact parameters in :func:`contact_function`'s ``contact`` argument."""

_TINY2 = 1e-36  # floor under squared distances: keeps sqrt and its derivative finite


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _perp(a):
    return ca.vertcat(-a[1], a[0])


def _on_segment(p, a, b):
    """Closest point of segment a-b to p and its parameter in [0, 1]."""
    ab = b - a
    t = ca.fmin(ca.fmax(_dot(p - a, ab) / ca.fmax(_dot(ab, ab), _TINY2), 0), 1)
    return a + t * ab, t


def _select(cond, x, y):
    return [ca.if_else(cond, xi, yi) for xi, yi in zip(x, y)]


def _geometry(a, b, verts, ro, rl):
    """Signed distance, unit normal (object -> link) and contact point data of a capsule and a piece."""
    K = len(verts)
    # Candidates: (squared distance, point on link, its parameter, point on polygon).
    cands = []
    for v in verts:
        q, t = _on_segment(v, a, b)
        cands.append((_dot(q - v, q - v), q, t, v))
    if K > 1:
        for k in range(K):
            v0, v1 = verts[k], verts[(k + 1) % K]
            for e, te in ((a, 0.0), (b, 1.0)):
                q, _ = _on_segment(e, v0, v1)
                cands.append((_dot(e - q, e - q), e, ca.SX(te), q))
    best = list(cands[0])
    for c in cands[1:]:
        sel = c[0] < best[0]
        best = [ca.if_else(sel, c[0], best[0]), ca.if_else(sel, c[1], best[1]),
                ca.if_else(sel, c[2], best[2]), ca.if_else(sel, c[3], best[3])]
    d2, pa, ta, pb = best
    dist = ca.sqrt(ca.fmax(d2, _TINY2))
    seg = b - a
    seg_n = _perp(seg) / ca.sqrt(ca.fmax(_dot(seg, seg), _TINY2))
    n_cf = ca.if_else(dist > 1e-12, (pa - pb) / dist, seg_n)

    # Depth-weighted centre of the candidate points on the link: the centre of pressure.
    wsum, pw, tw = 0, ca.SX.zeros(2), 0
    for c2, q, t, _ in cands:
        w = ca.fmax(0, rl + ro - ca.sqrt(ca.fmax(c2, _TINY2)))
        wsum, pw, tw = wsum + w, pw + w * q, tw + w * t
    touching = wsum > 0
    pa_w = ca.if_else(touching, pw / ca.fmax(wsum, _TINY2), pa)
    ta_w = ca.if_else(touching, tw / ca.fmax(wsum, _TINY2), ta)
    if K < 3:
        return dist, n_cf, pa_w, ta_w

    # Separating axes: the edge normals and the segment's normal; both senses of each are tried.
    axes = [_perp(verts[(k + 1) % K] - verts[k]) for k in range(K)] + [seg_n]
    pen, n_sat = None, None
    for ax in axes:
        ax = ax / ca.sqrt(ca.fmax(_dot(ax, ax), _TINY2))
        proj = [_dot(v, ax) for v in verts]
        pmin, pmax = proj[0], proj[0]
        for s in proj[1:]:
            pmin, pmax = ca.fmin(pmin, s), ca.fmax(pmax, s)
        sa, sb = _dot(a, ax), _dot(b, ax)
        o_plus = pmax - ca.fmin(sa, sb)    # push the segment out along +ax
        o_minus = ca.fmax(sa, sb) - pmin   # ... or along -ax
        o = ca.fmin(o_plus, o_minus)
        d = ca.if_else(o_plus <= o_minus, ax, -ax)
        if pen is None:
            pen, n_sat = o, d
        else:
            sel = o < pen
            pen, n_sat = ca.if_else(sel, o, pen), ca.if_else(sel, d, n_sat)
    deep_a = _dot(a, n_sat) <= _dot(b, n_sat)
    p_sat = ca.if_else(deep_a, a, b)
    t_sat = ca.if_else(deep_a, 0.0, 1.0)
    inside = pen > 0
    sd = ca.if_else(inside, -pen, dist)
    return sd, ca.if_else(inside, n_sat, n_cf), ca.if_else(inside, p_sat, pa_w), ca.if_else(inside, t_sat, ta_w)


def _contact(a, b, va, vb, pose, twist, verts_body, ro, rl, cp):
    """Symbolic contact of one capsule with one convex piece; see :func:`contact_function`."""
    k, p, c, mu, vc = (cp[i] for i in range(5))
    ch, sh = ca.cos(pose[2]), ca.sin(pose[2])
    centre = pose[0:2]
    verts = [centre + ca.vertcat(ch * v[0] - sh * v[1], sh * v[0] + ch * v[1]) for v in verts_body]
    sd, n, pa, _ = _geometry(a, b, verts, ro, rl)
    depth = ca.fmax(0, rl + ro - sd)
    point = pa - n * (rl - depth / 2)
    # Velocity of the link's material point at `point` (exact for a rigid link, affine otherwise).
    seg, dv = b - a, vb - va
    L2 = ca.fmax(_dot(seg, seg), _TINY2)
    u = seg / ca.sqrt(L2)
    w_link = _cross(seg, dv) / L2
    r = point - a
    v_link = va + (_dot(r, u) / ca.sqrt(L2)) * dv - _cross(u, r) * w_link * u
    v_obj = twist[0:2] + twist[2] * _perp(point - centre)
    vrel = v_link - v_obj
    approach = -_dot(vrel, n)
    tdir = _perp(n)
    vt = _dot(vrel, tdir)
    # if_else evaluates as "cond ? x : 0", so pow(d<=0, p) and its derivative never leak NaN.
    fn = ca.if_else(depth > 0, ca.fmax(0, k * depth ** p * (1 + c * approach)), 0)
    ft = -mu * fn * vt / ca.sqrt(vt * vt + vc * vc)
    force = fn * n + ft * tdir
    flag = ca.if_else(depth > 0, 1.0, 0.0)
    return depth, n, force, point, flag, sd


def contact_function(K: int) -> ca.Function:
    """Contact of one capsule (a link) with one convex K-vertex piece of the object.

    Parameters
    ----------
    K : int
        Number of vertices; 1 means a disc (one vertex, radius = rounding radius).

    Returns
    -------
    casadi.Function
        Inputs ``a, b, va, vb`` (segment end points and their velocities, world,
        2 each), ``pose`` (x, y, heading), ``twist`` (vx, vy, omega),
        ``vertices`` (2K, body frame, x1 y1 x2 y2 ...), ``rounding_radius``,
        ``link_radius``, ``contact`` (:data:`CONTACT_PARAMETERS`).  Outputs
        ``depth``, ``normal`` (unit, from object to link), ``force`` (on the
        link, world), ``point`` (of application, world), ``in_contact``
        (0/1), ``signed_distance`` (between the cores).

    Examples
    --------
    >>> f = contact_function(4)
    >>> sq = [-0.05, -0.05, 0.05, -0.05, 0.05, 0.05, -0.05, 0.05]
    >>> out = f(a=[-0.1, 0.0595], b=[0.1, 0.0595], va=[0, 0], vb=[0, 0], pose=[0, 0, 0], twist=[0, 0, 0],
    ...         vertices=sq, rounding_radius=0, link_radius=0.01, contact=[1e7, 1.5, 5, 0.3, 1e-3])
    >>> round(float(out["depth"]), 12), [round(float(x), 6) for x in out["force"].full().ravel()]
    (0.0005, [0.0, 111.803399])
    """
    if K < 1 or K == 2:
        raise ValueError(f"contact_function: K={K}; use 1 (disc) or >= 3 (polygon)")
    sym = ca.SX.sym
    a, b, va, vb = sym("a", 2), sym("b", 2), sym("va", 2), sym("vb", 2)
    pose, twist, verts = sym("pose", 3), sym("twist", 3), sym("vertices", 2 * K)
    ro, rl, cp = sym("rounding_radius"), sym("link_radius"), sym("contact", 5)
    vlist = [verts[2 * i:2 * i + 2] for i in range(K)]
    outs = _contact(a, b, va, vb, pose, twist, vlist, ro, rl, cp)
    names_out = ["depth", "normal", "force", "point", "in_contact", "signed_distance"]
    return ca.Function(f"capsule_contact_{K}", [a, b, va, vb, pose, twist, verts, ro, rl, cp], list(outs),
                       ["a", "b", "va", "vb", "pose", "twist", "vertices", "rounding_radius", "link_radius",
                        "contact"], names_out)


@functools.lru_cache(maxsize=None)
def link_contact_functions(sizes: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
    """Narrow and broad-phase-miss contact of one link with all convex pieces of the object.

    Both take ``a, b, va, vb, pose, twist, vertices (all pieces), rounding_radius,
    link_radius, contact`` and give ``force`` (on the link), ``point``,
    ``depth``, ``in_contact``.  For several pieces the force is the sum and the
    point the depth-weighted mean of the pieces' points (the deepest piece's
    when none touches).  The miss gives zero force at the link surface point
    nearest the object's centroid, a finite, sensible point of application.

    Parameters
    ----------
    sizes : tuple of int
        Vertex count of each convex piece of the object, in the order of ``vertices``.
    """
    sym = ca.SX.sym
    n_v = sum(sizes)
    a, b, va, vb = sym("a", 2), sym("b", 2), sym("va", 2), sym("vb", 2)
    pose, twist, verts = sym("pose", 3), sym("twist", 3), sym("vertices", 2 * n_v)
    ro, rl, cp = sym("rounding_radius"), sym("link_radius"), sym("contact", 5)
    funcs = {K: contact_function(K) for K in set(sizes)}
    first, total, wsum, pw, depth, best_sd, p_best = 0, ca.SX.zeros(2), 0, ca.SX.zeros(2), 0, None, None
    for K in sizes:
        d, _, f, pt, _, sd = funcs[K](a, b, va, vb, pose, twist, verts[2 * first:2 * (first + K)], ro, rl, cp)
        first += K
        total, wsum, pw, depth = total + f, wsum + d, pw + d * pt, ca.fmax(depth, d)
        if best_sd is None:
            best_sd, p_best = sd, pt
        else:
            p_best = ca.if_else(sd < best_sd, pt, p_best)
            best_sd = ca.fmin(sd, best_sd)
    point = p_best if len(sizes) == 1 else ca.if_else(wsum > 0, pw / ca.fmax(wsum, _TINY2), p_best)
    ins = [a, b, va, vb, pose, twist, verts, ro, rl, cp]
    names = ["a", "b", "va", "vb", "pose", "twist", "vertices", "rounding_radius", "link_radius", "contact"]
    near = ca.Function("link_contact", ins, [total, point, depth, ca.if_else(depth > 0, 1.0, 0.0)], names,
                       ["force", "point", "depth", "in_contact"])
    ab = b - a
    t = ca.fmin(ca.fmax(_dot(pose[0:2] - a, ab) / ca.fmax(_dot(ab, ab), _TINY2), 0.0), 1.0)
    c = a + t * ab
    towards = pose[0:2] - c
    surface = c + rl * towards / ca.sqrt(_dot(towards, towards) + _TINY2)
    far = ca.Function("link_contact_miss", ins, [ca.SX.zeros(2), surface, ca.SX(0), ca.SX(0)], names,
                      ["force", "point", "depth", "in_contact"])
    return near, far
