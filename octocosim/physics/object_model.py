"""The free-moving object on the table, in contact with the arm's links, as an ODE model.

The object is a planar rigid lamina on a table (:mod:`octocosim.files.object_file`
describes its shape).  The force on it is exactly minus the sum of the
links' contact forces (:mod:`octocosim.physics.contact`), applied at the
same points.  Table friction is regularised Coulomb friction on an
ellipsoidal limit surface: with generalised velocity ``w = (vx, vy, rho
omega)`` (``rho`` the area's mean distance from the centroid,
:attr:`ObjectSpec.friction_radius`) the friction is ``-mu m g w /
sqrt(|w|**2 + v_s**2)``, exact for pure translation and for pure rotation
under uniform pressure, an approximation when both combine.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..files.object_file import ObjectSpec, load_object
from .contact import CONTACT_PARAMETERS, link_contact_functions
from .ode_model import OdeModel, Variable

__all__ = [
    "load_object",
    "ObjectSpec",
    "OBJECT_PARAMETERS",
    "DISTURBANCE_INPUTS",
    "table_friction_function",
    "object_dynamics_function",
    "object_model",
    "object_state",
]

OBJECT_PARAMETERS = ("mass", "inertia", "table_mu", "stiction_velocity", "gravity", "friction_radius")
"""Order of the parameters of :func:`object_dynamics_function`."""

_TINY2 = 1e-36  # floor under squared distances: keeps sqrt and its derivative finite


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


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

    Parameters
    ----------
    pose : (x, y, heading)
        World pose of the centroid, m and rad.
    twist : (vx, vy, omega)
        World velocity of the centroid (m/s) and angular velocity (rad/s).
    n_links : int
        Number of links the model serves (0: the rigid-body states only).

    Examples
    --------
    >>> object_state((0.3, 0.0, 0.1)).tolist()
    [0.3, 0.0, 0.1, 0.0, 0.0, 0.0]
    >>> object_state(n_links=2).shape
    (16,)
    """
    return np.array([*pose, *twist, *([0.0] * (5 * n_links))], dtype=float)


#: The object's external-wrench inputs (name, unit, description), fed by no arm output: zero
#: unless a master sets them, as the grasp's disturbance test does.
DISTURBANCE_INPUTS = (("disturbance.fx", "N", "external force on the object at its centroid, world x"),
                      ("disturbance.fy", "N", "external force on the object at its centroid, world y"),
                      ("disturbance.tz", "N.m", "external torque on the object about its centroid"))

_BROAD_MARGIN = 0.01  # m of slack in the broad phase: the narrow phase runs before any touch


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

    Parameters
    ----------
    spec : ObjectSpec
        The object file: the start values, and the pieces' vertex counts that fix the structure.
    n_links : int
        Number of arm links in contact with it (>= 1).
    link_radius : float or sequence of float
        Capsule radius of every link, or of each, m (start values of ``link_radius[i]``).

    Examples
    --------
    >>> spec = ObjectSpec.from_dict({"name": "sq", "mass": 0.2, "shape": {"kind": "square", "side": 0.1}})
    >>> m = object_model(spec, 4)
    >>> m.check()
    >>> m.name, len(m.states), len(m.inputs), len(m.outputs)
    ('object_k4_l4', 26, 23, 27)
    """
    sizes = spec.piece_sizes
    n = int(n_links)
    if n < 1:
        raise ValueError(f"object_model: n_links={n_links}; needs >= 1")
    items = spec.parameter_items(n, link_radius)
    pidx = {name: i for i, (name, _) in enumerate(items)}
    near, far = link_contact_functions(sizes)
    # Broad phase: a link farther from the centroid than the object's circumradius plus its own
    # radius cannot touch, and the generated C then skips the narrow phase altogether (a lazy
    # switch), which is most of the model's cost, since most links touch nothing most of the time.
    lazy = ca.Function.conditional("link_contact_lazy", [far], near)
    X = ca.MX.sym("x", 6 + 5 * n)
    U = ca.MX.sym("u", 4 * (n + 1) + 3)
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
    # An external wrench at the centroid (world frame): the grasp's disturbance test pushes with it.
    wrench = wrench + U[4 * (n + 1):4 * (n + 1) + 3]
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
    inputs += [Variable(name, 0.0, unit, text) for name, unit, text in DISTURBANCE_INPUTS]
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
                     expand=False, stiff_states=("vx", "vy", "omega"),
                     stiff_jacobian=_table_friction_jacobian(len(states), len(inputs), items, pidx),
                     nominal=_nominal(len(states), items, pidx))
    return model


def _nominal(nx: int, items, pidx) -> ca.Function:
    """The states' nominal values: 1 (m, m/s, N.s), but ``1 / r_g`` for the heading and the rate of turn.

    A turn by ``e / r_g`` rad (``r_g = sqrt(inertia / mass)``, the radius of gyration) moves the
    object's mass as far, in the mean, as a shift by ``e`` m; so the embedded integrators allow
    the heading and omega the same error, in those terms, as x, y, vx and vy.  With a nominal of
    1, omega's bound alone set the object's step in the 30-link runs (the README gives the counts).
    """
    p = ca.SX.sym("p", len(items))
    r_g = ca.sqrt(p[pidx["inertia"]] / p[pidx["mass"]])
    nominal = ca.vertcat(1, 1, 1 / r_g, 1, 1, 1 / r_g, ca.SX.ones(nx - 6, 1))
    return ca.Function("object_nominal", [p], [nominal], ["p"], ["nominal"])


def _table_friction_jacobian(nx: int, nu: int, items, pidx) -> ca.Function:
    """d(xdot)/d(twist) of the table friction alone: the stiffness the Rosenbrock-W integrator needs.

    Regularised Coulomb friction is stiff at low speed (slope ``mu g / v_s``, about 7000 1/s at the
    default 0.4 mm/s); the contact forces are not, at a 1 ms step.  The W-method keeps its order
    with this approximation of the Jacobian and its stability against the friction.
    """
    x, u, p = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", len(items))
    prm = [p[pidx[name]] for name in OBJECT_PARAMETERS]
    m, inertia, mu, vs, g, rho = prm
    twist = x[3:6]
    fr = _table_friction(twist, m, mu, vs, g, rho)
    acc = ca.vertcat(fr[0] / m, fr[1] / m, fr[2] / inertia)
    rows = ca.vertcat(ca.SX.zeros(3, 3), ca.jacobian(acc, twist), ca.SX.zeros(nx - 6, 3))
    return ca.Function("table_friction_jacobian", [x, u, p], [ca.densify(rows)], ["x", "u", "p"], ["J"])
