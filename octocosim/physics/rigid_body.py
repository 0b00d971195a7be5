"""Symbolic rigid-body dynamics of the planar serial arm (CasADi SX).

The arm is a chain of ``n`` rigid links joined by revolute joints about the
world z axis (out of the plane), as in the paper's Figure 1.  Joint angles
are relative: ``q[i]`` is link i's angle from link i-1 (link 1 from the
base heading), counter-clockwise positive.  Chain points are numbered
``0..n``: point 0 is the base (joint 1), point i the far end of link i
(joint i+1), point n the tip.

Everything is symbolic in the parameter vector ``p`` laid out by
:func:`octocosim.files.arm_file.arm_parameter_names`, so one set of functions (and
one compiled library or FMU) serves every arm with the same link count.

Dynamics: ``M(q) qdd + h(q, qd) = tau + sum_k J_k(q)^T F_k`` where ``F_k``
is a world-frame point force on link k.  Inverse dynamics uses the recursive
Newton-Euler algorithm (an O(n) forward sweep of velocities and
accelerations, then an O(n) backward sweep of forces and moments), written
with gravity as a fictitious base acceleration.  The mass matrix is the
Jacobian of that recursion in ``qdd``.  Forward dynamics uses the O(n)
articulated-body algorithm (an independent route: tests check that forward
then inverse dynamics returns the input torque).

External forces ``f_ext`` are an ``(n, 4)`` matrix, one row per link:
world force ``(fx, fy)`` applied at world point ``(px, py)`` of the link's
rigid-body extension (the point need not lie on the segment); a zero force
row means no contact.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ..files.arm_file import LINK_FIELDS, arm_parameter_names

__all__ = ["ArmFunctions", "arm_functions", "unpack_parameters", "rnea_expression", "aba_expression"]


def unpack_parameters(p, n: int) -> dict:
    """The named entries of the flat parameter vector `p` of an `n`-link arm (symbolic or numeric).

    Parameters
    ----------
    p : casadi.SX, casadi.MX or array_like
        The parameter vector, laid out as :func:`~octocosim.files.arm_file.arm_parameter_names`.
    n : int
        Number of links.

    Returns
    -------
    dict
        Each link field (``'length'``, ``'mass'``, ...) to its list of `n` entries, and
        ``'base_x'``, ``'base_y'``, ``'heading'``, ``'gx'``, ``'gy'``, ``'coulomb_velocity'`` to one.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> par = unpack_parameters(example_arm(2).p, 2)
    >>> [float(v) for v in par["length"]], float(par["coulomb_velocity"])
    ([0.1, 0.1], 0.01)
    """
    d = {f: [p[j * n + i] for i in range(n)] for j, f in enumerate(LINK_FIELDS)}
    off = len(LINK_FIELDS) * n
    for k, name in enumerate(["base_x", "base_y", "heading", "gx", "gy", "coulomb_velocity"]):
        d[name] = p[off + k]
    return d


def _perp(v):
    return ca.vertcat(-v[1], v[0])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _kinematics(q, par: dict, n: int):
    """Link unit vectors and chain points P_0..P_n in the world frame."""
    theta = par["heading"]
    e, pts = [], [ca.vertcat(par["base_x"], par["base_y"])]
    for i in range(n):
        theta = theta + q[i]
        e.append(ca.vertcat(ca.cos(theta), ca.sin(theta)))
        pts.append(pts[-1] + par["length"][i] * e[-1])
    return e, pts


def rnea_expression(q, qd, qdd, par: dict, n: int, fext=None, gravity: bool = True):
    """Recursive Newton-Euler inverse dynamics as an SX expression; returns the joint torques (n x 1).

    Parameters
    ----------
    q, qd, qdd : casadi.SX
        Joint angles, rates and accelerations (n each).
    par : dict
        :func:`unpack_parameters` of the parameter vector.
    n : int
        Number of links.
    fext : casadi.SX, optional
        ``n x 4`` world forces (fx, fy) at world points (px, py), one row per link.
    gravity : bool
        Include gravity (as an upward base acceleration).
    """
    e, pts = _kinematics(q, par, n)
    # Gravity enters as an upward acceleration of the base.
    acc = -ca.vertcat(par["gx"], par["gy"]) if gravity else ca.SX.zeros(2)
    w = alpha = 0
    rl, rc, ac, al = [], [], [], []
    for i in range(n):
        w = w + qd[i]
        alpha = alpha + qdd[i]
        r_l = par["length"][i] * e[i]
        r_c = par["com"][i] * e[i]
        ac.append(acc + alpha * _perp(r_c) - w * w * r_c)
        acc = acc + alpha * _perp(r_l) - w * w * r_l
        rl.append(r_l), rc.append(r_c), al.append(alpha)
    force = ca.SX.zeros(2)  # force of link i on link i+1, at joint i+1
    moment = 0
    tau = [None] * n
    for i in reversed(range(n)):
        m = par["mass"][i]
        # Moments about joint i (a moving point): sum M = I_c alpha + r_c x m a_c.
        moment = (moment + _cross(rl[i], force) + par["inertia"][i] * al[i] + _cross(rc[i], m * ac[i]))
        force = force + m * ac[i]
        if fext is not None:
            f_i = fext[i, 0:2].T
            r_e = fext[i, 2:4].T - pts[i]
            moment = moment - _cross(r_e, f_i)
            force = force - f_i
        tau[i] = moment + par["armature"][i] * qdd[i]
    return ca.vertcat(*tau)


def aba_expression(q, qd, tau, par: dict, n: int, fext=None):
    """Articulated-body forward dynamics as an SX expression, O(n); returns qdd (n x 1).

    Planar spatial vectors (angular z, linear x, y) are all expressed in the
    world frame at the world origin, so no frame transforms are needed.
    `tau` is a vector, or a callable ``tau(i, d_i)`` given joint i's
    articulated inertia ``d_i`` (used for the joint-limit damper).

    Parameters
    ----------
    q, qd : casadi.SX
        Joint angles and rates (n each).
    tau : casadi.SX or callable
        Joint torques (n), or ``tau(i, d_i)`` returning joint i's.
    par : dict
        :func:`unpack_parameters` of the parameter vector.
    n : int
        Number of links.
    fext : casadi.SX, optional
        ``n x 4`` world forces (fx, fy) at world points (px, py), one row per link.
    """
    e, pts = _kinematics(q, par, n)

    def xm(a, b):  # motion x motion
        return ca.vertcat(0, a[0] * _perp(b[1:]) - b[0] * _perp(a[1:]))

    def xf(a, f):  # motion x* force
        return ca.vertcat(_cross(a[1:], f[1:]), a[0] * _perp(f[1:]))

    s, v, c, ia, pa = [], [], [], [], []
    vel = ca.SX.zeros(3)
    for i in range(n):
        s.append(ca.vertcat(1, pts[i][1], -pts[i][0]))
        vel = vel + s[i] * qd[i]
        v.append(vel)
        c.append(xm(vel, s[i] * qd[i]))
        m, cm = par["mass"][i], pts[i] + par["com"][i] * e[i]
        inertia = ca.blockcat([[par["inertia"][i] + m * ca.dot(cm, cm), -m * cm[1], m * cm[0]],
                               [-m * cm[1], m, 0], [m * cm[0], 0, m]])
        ia.append(inertia)
        bias = xf(vel, inertia @ vel)
        if fext is not None:
            f_i = fext[i, 0:2].T
            bias = bias - ca.vertcat(_cross(fext[i, 2:4].T, f_i), f_i)
        pa.append(bias)
    u, d, uu = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        uu[i] = ia[i] @ s[i]
        d[i] = ca.dot(s[i], uu[i]) + par["armature"][i]
        tau_i = tau(i, d[i]) if callable(tau) else tau[i]
        u[i] = tau_i - ca.dot(s[i], pa[i])
        if i > 0:
            ia_a = ia[i] - uu[i] @ uu[i].T / d[i]
            ia[i - 1] = ia[i - 1] + ia_a
            pa[i - 1] = pa[i - 1] + pa[i] + ia_a @ c[i] + uu[i] * (u[i] / d[i])
    acc = ca.vertcat(0, -par["gx"], -par["gy"])
    qdd = []
    for i in range(n):
        acc = acc + c[i]
        qdd.append((u[i] - ca.dot(uu[i], acc)) / d[i])
        acc = acc + s[i] * qdd[i]
    return ca.vertcat(*qdd)


def _velocities(q, qd, par: dict, n: int):
    """World velocities of the chain points and link centres of mass, and link rates."""
    e, _ = _kinematics(q, par, n)
    v, w = ca.SX.zeros(2), 0
    vp, vc, ws = [v], [], []
    for i in range(n):
        w = w + qd[i]
        vc.append(v + w * _perp(par["com"][i] * e[i]))
        v = v + w * _perp(par["length"][i] * e[i])
        vp.append(v), ws.append(w)
    return vp, vc, ws


def _point_jacobian(q, par: dict, n: int, k: int, point):
    """2 x n Jacobian of the world point `point` rigidly attached to link k (0-based)."""
    _, pts = _kinematics(q, par, n)
    cols = [_perp(point - pts[j]) if j <= k else ca.SX.zeros(2) for j in range(n)]
    return ca.horzcat(*cols)


def _generalized_force(q, par: dict, n: int, fext):
    """``sum_k J_k^T F_k`` in O(n): Q_j = sum_{k>=j} (p_k - P_{j-1}) x F_k, by suffix sums."""
    _, pts = _kinematics(q, par, n)
    moment, force = 0, ca.SX.zeros(2)
    out = [None] * n
    for j in reversed(range(n)):
        f_j = fext[j, 0:2].T
        moment = moment + _cross(fext[j, 2:4].T, f_j)
        force = force + f_j
        out[j] = moment - _cross(pts[j], force)
    return ca.vertcat(*out)


class ArmFunctions:
    """The casadi.Functions of an n-link arm, symbolic in the parameter vector ``p``.

    Parameters
    ----------
    n : int
        Number of links.

    Attributes
    ----------
    (all :class:`casadi.Function`)

    rnea(q, qd, qdd, p, f_ext) -> tau
        Inverse dynamics; ``f_ext`` is ``n x 4`` (fx, fy, px, py per link).
    mass_matrix(q, p) -> M (n x n)
    bias(q, qd, p) -> h
        Coriolis, centrifugal and gravity torques (``rnea`` with ``qdd = 0``).
    forward_dynamics(q, qd, tau, p, f_ext) -> qdd
    kinetic_energy(q, qd, p) -> T;  potential_energy(q, p) -> V (gravity)
    points(q, p) -> (n+1) x 2 chain points;  point_velocities(q, qd, p) -> (n+1) x 2
    com_points(q, p) -> n x 2 link centres of mass
    generalized_force(q, p, f_ext) -> sum_k J_k^T F_k

    Examples
    --------
    >>> fns = arm_functions(2)
    >>> fns.rnea.size_in(4), fns.points.size_out(0)
    ((2, 4), (3, 2))
    """

    def __init__(self, n: int):
        self.n = n
        q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
        p = ca.SX.sym("p", len(arm_parameter_names(n)))
        fext = ca.SX.sym("f_ext", n, 4)
        par = unpack_parameters(p, n)
        self.rnea = ca.Function("arm_rnea", [q, qd, qdd, p, fext], [rnea_expression(q, qd, qdd, par, n, fext)],
                                ["q", "qd", "qdd", "p", "f_ext"], ["tau"])
        mass = ca.jacobian(rnea_expression(q, ca.SX.zeros(n), qdd, par, n, gravity=False), qdd)
        mass = ca.densify(ca.substitute(mass, qdd, ca.SX.zeros(n)))
        self.mass_matrix = ca.Function("arm_mass_matrix", [q, p], [mass], ["q", "p"], ["M"])
        self.bias = ca.Function("arm_bias", [q, qd, p], [rnea_expression(q, qd, ca.SX.zeros(n), par, n)],
                                ["q", "qd", "p"], ["h"])
        self.forward_dynamics = ca.Function("arm_forward_dynamics", [q, qd, tau, p, fext],
                                            [aba_expression(q, qd, tau, par, n, fext)], ["q", "qd", "tau", "p", "f_ext"],
                                            ["qdd"])
        vp, vc, ws = _velocities(q, qd, par, n)
        ke = sum(0.5 * par["mass"][i] * ca.dot(vc[i], vc[i]) + 0.5 * par["inertia"][i] * ws[i] ** 2
                 + 0.5 * par["armature"][i] * qd[i] ** 2 for i in range(n))
        self.kinetic_energy = ca.Function("arm_kinetic_energy", [q, qd, p], [ke], ["q", "qd", "p"], ["T"])
        e, pts = _kinematics(q, par, n)
        coms = [pts[i] + par["com"][i] * e[i] for i in range(n)]
        g = ca.vertcat(par["gx"], par["gy"])
        pe = -sum(par["mass"][i] * ca.dot(g, coms[i]) for i in range(n))
        self.potential_energy = ca.Function("arm_potential_energy", [q, p], [pe], ["q", "p"], ["V"])
        self.points = ca.Function("arm_points", [q, p], [ca.horzcat(*pts).T], ["q", "p"], ["points"])
        self.com_points = ca.Function("arm_com_points", [q, p], [ca.horzcat(*coms).T], ["q", "p"], ["coms"])
        self.point_velocities = ca.Function("arm_point_velocities", [q, qd, p], [ca.densify(ca.horzcat(*vp).T)],
                                            ["q", "qd", "p"], ["velocities"])
        gen = _generalized_force(q, par, n, fext)
        self.generalized_force = ca.Function("arm_generalized_force", [q, p, fext], [ca.densify(gen)],
                                             ["q", "p", "f_ext"], ["Q"])
        self._sym = (q, qd, p, par)
        self._jac: dict[int, ca.Function] = {}

    def point_jacobian(self, k: int) -> ca.Function:
        """``J(q, p, point) -> 2 x n``: Jacobian of a world point attached to link `k` (1-based).

        Parameters
        ----------
        k : int
            The link, 1-based (the function is built once per link and kept).

        Examples
        --------
        >>> import numpy as np
        >>> from octocosim.physics.arm import example_arm
        >>> J = arm_functions(2).point_jacobian(1)
        >>> p = example_arm(2).p
        >>> (np.array(J([0, 0], p, [0.1, 0.0])) + 0.0).round(3).tolist()
        [[0.0, 0.0], [0.1, 0.0]]
        """
        if not 1 <= k <= self.n:
            raise ValueError(f"link index k must be in 1..{self.n}, got {k}")
        if k not in self._jac:
            q, _, p, par = self._sym
            pt = ca.SX.sym("point", 2)
            self._jac[k] = ca.Function(f"arm_point_jacobian_{k}", [q, p, pt],
                                       [ca.densify(_point_jacobian(q, par, self.n, k - 1, pt))],
                                       ["q", "p", "point"], ["J"])
        return self._jac[k]

    def all(self) -> list[ca.Function]:
        """The functions compiled for the fast numeric path."""
        return [self.rnea, self.mass_matrix, self.bias, self.forward_dynamics, self.kinetic_energy,
                self.potential_energy, self.points, self.point_velocities, self.generalized_force]


@lru_cache(maxsize=None)
def arm_functions(n: int) -> ArmFunctions:
    """The (cached) :class:`ArmFunctions` for an `n`-link arm.

    Parameters
    ----------
    n : int
        Number of links, a positive integer.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"number of links must be a positive integer, got {n!r}")
    return ArmFunctions(int(n))
