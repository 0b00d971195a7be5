"""The free-moving object and its contact with the arm's links, in CasADi SX.

The object is a planar rigid lamina on a table (:mod:`octocosim.objectfile`
describes its shape).  Each arm link is a capsule: the segment between two
chain points, thickened by the link radius.  The object is a convex polygon
(or several convex pieces) thickened by a rounding radius; a circle is one
vertex with the circle's radius as rounding.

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

The force on the object is exactly minus the sum of the forces on the links,
applied at the same points.  Table friction is regularised Coulomb friction
on an ellipsoidal limit surface: with generalised velocity
``w = (vx, vy, rho omega)`` (``rho`` the area's mean distance from the
centroid, :attr:`ObjectSpec.friction_radius`) the friction is
``-mu m g w / sqrt(|w|**2 + v_s**2)``, exact for pure translation and for
pure rotation under uniform pressure, an approximation when both combine.
"""

from __future__ import annotations

import functools
from typing import Sequence

import casadi as ca
import numpy as np

from .model import OdeModel, Variable
from .objectfile import ObjectSpec, load_object

__all__ = [
    "load_object",
    "ObjectSpec",
    "CONTACT_PARAMETERS",
    "OBJECT_PARAMETERS",
    "contact_function",
    "table_friction_function",
    "object_dynamics_function",
    "object_model",
    "object_state",
]

CONTACT_PARAMETERS = ("contact_stiffness", "contact_exponent", "contact_damping", "contact_mu", "contact_velocity")
"""Order of the contact parameters in :func:`contact_function`'s ``contact`` argument."""

OBJECT_PARAMETERS = ("mass", "inertia", "table_mu", "stiction_velocity", "gravity", "friction_radius")
"""Order of the parameters of :func:`object_dynamics_function`."""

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


def _table_friction(twist, mass, mu, vs, g, rho):
    w = ca.vertcat(twist[0], twist[1], rho * twist[2])
    scale = -mu * mass * g / ca.sqrt(_dot(w, w) + w[2] * w[2] + vs * vs)
    return ca.vertcat(scale * w[0], scale * w[1], scale * rho * w[2])


def table_friction_function() -> ca.Function:
    """Table friction wrench (fx, fy, torque) on the object from its twist.

    Inputs ``twist`` (vx, vy, omega) and ``mass, table_mu, stiction_velocity,
    gravity, friction_radius``.

    Examples
    --------
    >>> f = table_friction_function()
    >>> [round(float(x), 4) + 0.0 for x in f([1.0, 0, 0], 0.2, 0.3, 2e-4, 9.81, 0.04).full().ravel()]
    [-0.5886, 0.0, 0.0]
    """
    t = ca.SX.sym("twist", 3)
    m, mu, vs, g, rho = (ca.SX.sym(n) for n in ("mass", "table_mu", "stiction_velocity", "gravity",
                                                 "friction_radius"))
    return ca.Function("table_friction", [t, m, mu, vs, g, rho], [_table_friction(t, m, mu, vs, g, rho)],
                       ["twist", "mass", "table_mu", "stiction_velocity", "gravity", "friction_radius"], ["wrench"])


def _object_dynamics(state, wrench, prm):
    m, inertia, mu, vs, g, rho = (prm[i] for i in range(6))
    fr = _table_friction(state[3:6], m, mu, vs, g, rho)
    return ca.vertcat(state[3], state[4], state[5], (wrench[0] + fr[0]) / m, (wrench[1] + fr[1]) / m,
                      (wrench[2] + fr[2]) / inertia)


def object_dynamics_function() -> ca.Function:
    """``xdot`` of the object from its state, an applied wrench and its parameters.

    Inputs ``state`` (x, y, heading, vx, vy, omega), ``wrench`` (fx, fy in
    the world frame, torque about the centroid) and ``params``
    (:data:`OBJECT_PARAMETERS`).  Table friction is included.

    Examples
    --------
    >>> f = object_dynamics_function()
    >>> xdot = f([0, 0, 0, 0, 0, 0], [1.0, 0, 0], [0.2, 3e-4, 0.0, 2e-4, 9.81, 0.04])
    >>> float(xdot[3])       # no table friction: a = F / m
    5.0
    """
    s, w, p = ca.SX.sym("state", 6), ca.SX.sym("wrench", 3), ca.SX.sym("params", 6)
    return ca.Function("object_dynamics", [s, w, p], [_object_dynamics(s, w, p)],
                       ["state", "wrench", "params"], ["xdot"])


def object_state(pose: Sequence[float] = (0.0, 0.0, 0.0), twist: Sequence[float] = (0.0, 0.0, 0.0),
                 n_links: int = 0) -> np.ndarray:
    """State vector of the object model: (x, y, heading, vx, vy, omega), then ``5 n_links`` zero impulse states.

    Examples
    --------
    >>> object_state((0.3, 0.0, 0.1)).tolist()
    [0.3, 0.0, 0.1, 0.0, 0.0, 0.0]
    >>> object_state(n_links=2).shape
    (16,)
    """
    return np.array([*pose, *twist, *([0.0] * (5 * n_links))], dtype=float)


_BROAD_MARGIN = 0.01  # m of slack in the broad phase: the narrow phase runs before any touch


@functools.lru_cache(maxsize=None)
def _link_contact_functions(sizes: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
    """Narrow and broad-phase-miss contact of one link with all convex pieces of the object.

    Both take ``a, b, va, vb, pose, twist, vertices (all pieces), rounding_radius,
    link_radius, contact`` and give ``force`` (on the link), ``point``,
    ``depth``, ``in_contact``.  For several pieces the force is the sum and the
    point the depth-weighted mean of the pieces' points (the deepest piece's
    when none touches).  The miss gives zero force at the link surface point
    nearest the object's centroid, a finite, sensible point of application.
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


def object_model(spec: ObjectSpec, n_links: int, link_radius: float | Sequence[float] = 0.01) -> OdeModel:
    """The object with ``n_links`` capsule links in contact, as an :class:`OdeModel`.

    The structure depends only on the pieces' vertex counts and on
    ``n_links``: shape, mass, friction and contact law are parameters
    (start values from `spec`), so one generated FMU serves every object of
    the same vertex count.  For a concave object the pieces' vertices are
    listed one piece after another in ``vertex[k]``; a link's force is the
    sum over pieces and its point the depth-weighted mean of the pieces'
    points.  Parameters besides those named in the interface:
    ``friction_radius`` (m), the lever arm of the table friction torque.

    Examples
    --------
    >>> spec = ObjectSpec.from_dict({"name": "sq", "mass": 0.2, "shape": {"kind": "square", "side": 0.1}})
    >>> m = object_model(spec, 4)
    >>> m.check()
    >>> m.name, len(m.states), len(m.inputs), len(m.outputs)
    ('object_k4_l4', 26, 20, 27)
    """
    sizes = spec.piece_sizes
    n = int(n_links)
    if n < 1:
        raise ValueError(f"object_model: n_links={n_links}; needs >= 1")
    items = spec.parameter_items(n, link_radius)
    pidx = {name: i for i, (name, _) in enumerate(items)}
    near, far = _link_contact_functions(sizes)
    # Broad phase: a link farther from the centroid than the object's circumradius plus its own
    # radius cannot touch, and the generated C then skips the narrow phase altogether (a lazy
    # switch), which is most of the model's cost, since most links touch nothing most of the time.
    lazy = ca.Function.conditional("link_contact_lazy", [far], near)
    X = ca.MX.sym("x", 6 + 5 * n)
    U = ca.MX.sym("u", 4 * (n + 1))
    P = ca.MX.sym("p", len(items))
    prm = lambda name: P[pidx[name]]  # noqa: E731
    pts = [U[2 * j:2 * j + 2] for j in range(n + 1)]
    vel = [U[2 * (n + 1) + 2 * j:2 * (n + 1) + 2 * j + 2] for j in range(n + 1)]
    pose, twist = X[0:3], X[3:6]
    cp = ca.vertcat(*(prm(name) for name in CONTACT_PARAMETERS))
    n_v = sum(sizes)
    verts = ca.vertcat(*(prm(f"vertex[{k}].{ax}") for k in range(1, n_v + 1) for ax in "xy"))
    vxy = ca.reshape(verts, 2, n_v)
    reach = ca.sqrt(ca.mmax(ca.sum1(vxy * vxy))) + prm("rounding_radius")
    forces, points, depths, flags = [], [], [], []
    wrench = ca.MX.zeros(3)
    for i in range(1, n + 1):
        a, b = pts[i - 1], pts[i]
        lr = prm(f"link_radius[{i}]")
        ab = b - a
        t = ca.fmin(ca.fmax(ca.dot(pose[0:2] - a, ab) / ca.fmax(ca.dot(ab, ab), _TINY2), 0.0), 1.0)
        gap = ca.norm_2(a + t * ab - pose[0:2]) - (reach + lr + _BROAD_MARGIN)
        branch = ca.if_else(gap > 0, 0, 1)
        f, point, depth, flag = lazy(branch, a, b, vel[i - 1], vel[i], pose, twist, verts, prm("rounding_radius"),
                                     lr, cp)
        forces.append(f)
        points.append(point)
        depths.append(depth)
        flags.append(flag)
        # Newton's third law, with the torque taken at the same point as the link's force.
        wrench = wrench + ca.vertcat(-f[0], -f[1], _cross(point - pose[0:2], -f))
    oprm = ca.vertcat(*(prm(name) for name in OBJECT_PARAMETERS))
    # Impulse states: each link's force integrated over time, and its force-weighted point, so that
    # a co-simulation master can hand the arm the force averaged over a communication step, which
    # passes on every bit of momentum the object received, however briefly a stiff contact lasted.
    mags = [ca.sqrt(ca.dot(f, f) + 1e-18) - 1e-9 for f in forces]
    xdot = ca.vertcat(object_dynamics_function()(X[:6], wrench, oprm), *forces,
                      *[m * pt for m, pt in zip(mags, points)], *mags)
    y = ca.vertcat(X[0], X[1], X[2], *forces, *points, *depths, *flags)

    states = [Variable("x", 0.0, "m", "centroid x (world)"), Variable("y", 0.0, "m", "centroid y (world)"),
              Variable("heading", 0.0, "rad", "body x axis angle"), Variable("vx", 0.0, "m/s", "centroid velocity x"),
              Variable("vy", 0.0, "m/s", "centroid velocity y"), Variable("omega", 0.0, "rad/s", "angular velocity")]
    states += [Variable(f"impulse[{i}].{ax}", 0.0, "N.s", f"time integral of the contact force on link {i}")
               for i in range(1, n + 1) for ax in "xy"]
    states += [Variable(f"impulse_point[{i}].{ax}", 0.0, "N.m.s",
                        f"time integral of |force| times point of application, link {i}")
               for i in range(1, n + 1) for ax in "xy"]
    states += [Variable(f"impulse_weight[{i}]", 0.0, "N.s", f"time integral of |force| on link {i}")
               for i in range(1, n + 1)]
    inputs = [Variable(f"point[{j}].{ax}", 0.0, "m", f"arm chain point {j} (0 = base, {n} = tip), world")
              for j in range(n + 1) for ax in "xy"]
    inputs += [Variable(f"point_velocity[{j}].{ax}", 0.0, "m/s", f"velocity of arm chain point {j}, world")
               for j in range(n + 1) for ax in "xy"]
    units = {"mass": "kg", "inertia": "kg.m2", "rounding_radius": "m", "stiction_velocity": "m/s",
             "gravity": "m/s2", "friction_radius": "m", "contact_damping": "s/m", "contact_velocity": "m/s"}
    descr = {"mass": "object mass", "inertia": "planar inertia about the centroid",
             "rounding_radius": "object rounding radius (circle radius for a disc)",
             "table_mu": "table friction coefficient", "stiction_velocity": "table friction regularisation speed",
             "gravity": "gravitational acceleration", "friction_radius": "lever arm of the table friction torque",
             "contact_stiffness": "Hunt-Crossley stiffness k in k d^p (N/m^p)",
             "contact_exponent": "Hunt-Crossley exponent p", "contact_damping": "Hunt-Crossley damping c",
             "contact_mu": "link-object friction coefficient", "contact_velocity": "link-object friction "
             "regularisation speed"}
    params = []
    for name, val in items:
        unit = "m" if name.startswith(("vertex", "link_radius")) else units.get(name, "")
        d = descr.get(name, "body-frame vertex" if name.startswith("vertex") else "capsule radius of link")
        params.append(Variable(name, float(val), unit, d))
    outputs = [Variable(f"pose.{ax}", 0.0, u, f"object pose {ax}") for ax, u in (("x", "m"), ("y", "m"),
                                                                                  ("heading", "rad"))]
    outputs += [Variable(f"f_contact[{i}].{ax}", 0.0, "N", f"contact force on link {i}, world")
                for i in range(1, n + 1) for ax in "xy"]
    outputs += [Variable(f"p_contact[{i}].{ax}", 0.0, "m", f"point of application on link {i}, world")
                for i in range(1, n + 1) for ax in "xy"]
    outputs += [Variable(f"depth[{i}]", 0.0, "m", f"penetration depth of link {i}") for i in range(1, n + 1)]
    outputs += [Variable(f"in_contact[{i}]", 0.0, "", f"1 if link {i} touches (ground truth only)")
                for i in range(1, n + 1)]
    tag = "x".join(str(s) for s in sizes)
    model = OdeModel(f"object_k{tag}_l{n}", states, inputs, params, outputs,
                     ca.Function("rhs", [X, U, P], [xdot]), ca.Function("out", [X, U, P], [y]),
                     description=f"free planar object ({tag} vertices) on a table, in contact with {n} capsule links",
                     expand=False)
    return model
