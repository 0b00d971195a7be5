"""Symbolic rigid-body dynamics of the planar serial arm (CasADi SX).

The arm is a chain of ``n`` rigid links joined by revolute joints about the
world z axis (out of the plane), as in the paper's Figure 1.  Joint angles
are relative: ``q[i]`` is link i's angle from link i-1 (link 1 from the
base heading), counter-clockwise positive.  Chain points are numbered
``0..n``: point 0 is the base (joint 1), point i the far end of link i
(joint i+1), point n the tip.

Everything is symbolic in the parameter vector ``p`` laid out by
:func:`octocosim.armfile.arm_parameter_names`, so one set of functions (and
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

import os
from functools import lru_cache

import casadi as ca
import numpy as np

from .armfile import LINK_FIELDS, PARAMETER_UNITS, ArmSpec, LinkSpec, arm_parameter_names, load_arm_spec
from .model import OdeModel, Variable

__all__ = ["ArmFunctions", "arm_functions", "Arm", "load_arm", "example_arm", "arm_ode_model",
           "LIMIT_DEFLECTION", "ArmSpec", "LinkSpec", "arm_parameter_names", "load_arm_spec"]

#: Joint-limit penalty: the spring beyond a limit has stiffness
#: ``torque_limit / LIMIT_DEFLECTION`` (full motor torque pushes the joint
#: this many radians past the limit) and is critically damped for the
#: joint's articulated-body inertia (the inertia felt at that joint with
#: the joints beyond it free).
LIMIT_DEFLECTION = 0.02


def _unpack(p, n: int) -> dict:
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


def _rnea(q, qd, qdd, par: dict, n: int, fext=None, gravity: bool = True):
    """Recursive Newton-Euler inverse dynamics; returns the joint torques (n x 1)."""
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


def _aba(q, qd, tau, par: dict, n: int, fext=None):
    """Articulated-body forward dynamics, O(n); returns qdd (n x 1).

    Planar spatial vectors (angular z, linear x, y) are all expressed in the
    world frame at the world origin, so no frame transforms are needed.
    `tau` is a vector, or a callable ``tau(i, d_i)`` given joint i's
    articulated inertia ``d_i`` (used for the joint-limit damper).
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

    Attributes (all :class:`casadi.Function`)
    -----------------------------------------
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
        par = _unpack(p, n)
        self.rnea = ca.Function("arm_rnea", [q, qd, qdd, p, fext], [_rnea(q, qd, qdd, par, n, fext)],
                                ["q", "qd", "qdd", "p", "f_ext"], ["tau"])
        mass = ca.jacobian(_rnea(q, ca.SX.zeros(n), qdd, par, n, gravity=False), qdd)
        mass = ca.densify(ca.substitute(mass, qdd, ca.SX.zeros(n)))
        self.mass_matrix = ca.Function("arm_mass_matrix", [q, p], [mass], ["q", "p"], ["M"])
        self.bias = ca.Function("arm_bias", [q, qd, p], [_rnea(q, qd, ca.SX.zeros(n), par, n)],
                                ["q", "qd", "p"], ["h"])
        self.forward_dynamics = ca.Function("arm_forward_dynamics", [q, qd, tau, p, fext],
                                            [_aba(q, qd, tau, par, n, fext)], ["q", "qd", "tau", "p", "f_ext"],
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

        Examples
        --------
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
    """The (cached) :class:`ArmFunctions` for an `n`-link arm."""
    if int(n) != n or n < 1:
        raise ValueError(f"number of links must be a positive integer, got {n!r}")
    return ArmFunctions(int(n))


def arm_ode_model(n: int, spec: ArmSpec | None = None, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> OdeModel:
    """The arm as an :class:`~octocosim.model.OdeModel` for FMU generation.

    States ``q[i]``, ``qd[i]``, ``tau_motor[i]`` (first-order motor lag
    towards the saturated command); inputs ``tau_cmd[i]``, ``f_contact[i].x/y``
    and ``p_contact[i].x/y`` (world force and point of contact on link i);
    parameters as :func:`arm_parameter_names`, start values from `spec`;
    outputs ``angle[i]``, ``rate[i]``, ``torque[i]`` (torque sensor: motor
    torque minus joint friction), ``point[j].x/y`` and ``point_velocity[j].x/y``
    for j = 0..n.  Outputs depend on states and parameters only (no direct
    feedthrough).  Beyond a joint limit a stiff one-sided spring-damper
    acts (see :data:`LIMIT_DEFLECTION`).

    Examples
    --------
    >>> m = arm_ode_model(2, example_arm(2).spec)
    >>> m.check()
    >>> [v.name for v in m.inputs][:4]
    ['tau_cmd[1]', 'tau_cmd[2]', 'f_contact[1].x', 'f_contact[1].y']
    >>> float(m.rhs(m.x0, m.u0, m.p0)[0])
    0.0
    """
    fns = arm_functions(n)
    x = ca.SX.sym("x", 3 * n)
    u = ca.SX.sym("u", 5 * n)
    p = ca.SX.sym("p", len(arm_parameter_names(n)))
    par = _unpack(p, n)
    q, qd, tm = x[:n], x[n:2 * n], x[2 * n:]
    tau_cmd = u[:n]
    fc = ca.reshape(u[n:3 * n], 2, n).T
    pc = ca.reshape(u[3 * n:5 * n], 2, n).T
    fext = ca.horzcat(fc, pc)
    visc, coul = ca.vertcat(*par["viscous"]), ca.vertcat(*par["coulomb"])
    friction = visc * qd + coul * ca.tanh(qd / par["coulomb_velocity"])

    def joint_torque(i, inertia_i):
        # Stiff one-sided spring beyond a limit, critically damped for the joint's articulated inertia.
        stiff = par["torque_limit"][i] / LIMIT_DEFLECTION
        over, under = ca.fmax(q[i] - par["q_max"][i], 0), ca.fmax(par["q_min"][i] - q[i], 0)
        damper = ca.if_else(over + under > 0, 2 * ca.sqrt(stiff * inertia_i) * qd[i], 0)
        return tm[i] - friction[i] - stiff * (over - under) - damper

    qdd = _aba(q, qd, joint_torque, par, n, fext)
    tlim = ca.vertcat(*par["torque_limit"])
    tsat = ca.fmin(ca.fmax(tau_cmd, -tlim), tlim)
    tmdot = (tsat - tm) / ca.vertcat(*par["motor_time_constant"])
    rhs = ca.Function("rhs", [x, u, p], [ca.vertcat(qd, qdd, tmdot)], ["x", "u", "p"], ["xdot"])
    pts = fns.points(q, p)
    vel = fns.point_velocities(q, qd, p)
    y = ca.vertcat(q, qd, tm - friction, ca.reshape(pts.T, -1, 1), ca.reshape(vel.T, -1, 1))
    out = ca.Function("out", [x, u, p], [ca.densify(y)], ["x", "u", "p"], ["y"])

    idx = range(1, n + 1)
    states = ([Variable(f"q[{i}]", 0.0, "rad", f"joint {i} angle relative to link {i - 1}") for i in idx]
              + [Variable(f"qd[{i}]", 0.0, "rad/s", f"joint {i} rate") for i in idx]
              + [Variable(f"tau_motor[{i}]", 0.0, "N.m", f"motor {i} torque (first-order lag)") for i in idx])
    inputs = [Variable(f"tau_cmd[{i}]", 0.0, "N.m", f"commanded motor torque, joint {i}") for i in idx]
    for stem, unit, what in (("f_contact", "N", "world contact force on link"),
                             ("p_contact", "m", "world contact point on link")):
        inputs += [Variable(f"{stem}[{i}].{c}", 0.0, unit, f"{what} {i}, {c}") for i in idx for c in "xy"]
    pvec = (spec.parameter_vector(base_pose, gravity) if spec is not None
            else example_arm(n).spec.parameter_vector(base_pose, gravity))
    params = []
    for name, start in zip(arm_parameter_names(n), pvec):
        unit, desc = PARAMETER_UNITS[name.split("[")[0]]
        params.append(Variable(name, float(start), unit, desc))
    outputs = ([Variable(f"angle[{i}]", 0.0, "rad", f"joint {i} angle (potentiometer)") for i in idx]
               + [Variable(f"rate[{i}]", 0.0, "rad/s", f"joint {i} rate") for i in idx]
               + [Variable(f"torque[{i}]", 0.0, "N.m", f"joint {i} torque sensor") for i in idx])
    for stem, unit, what in (("point", "m", "chain point"), ("point_velocity", "m/s", "chain point velocity")):
        outputs += [Variable(f"{stem}[{j}].{c}", 0.0, unit, f"{what} {j} (0 base, {n} tip), {c}")
                    for j in range(n + 1) for c in "xy"]
    name = spec.name if spec is not None else f"arm_{n}link"
    return OdeModel(name, states, inputs, params, outputs, rhs, out,
                    description=f"planar {n}-link arm with motor lag, joint friction and limits")


class Arm:
    """A loaded arm: its spec, parameter vector and fast numeric dynamics.

    Numeric methods take and return numpy arrays and call generated C
    (compiled on first use, cached on disk).  ``f_ext`` is an ``(n, 4)``
    array of world force (fx, fy) and world point (px, py) per link.

    Examples
    --------
    >>> arm = example_arm(2)
    >>> arm.link_points([0.0, np.pi / 2]).round(3).tolist()
    [[0.0, 0.0], [0.1, 0.0], [0.1, 0.1]]
    >>> tau = arm.inverse_dynamics([0.1, 0.2], [0.0, 0.0], [1.0, -1.0])
    >>> bool(np.allclose(arm.forward_dynamics([0.1, 0.2], [0.0, 0.0], tau), [1.0, -1.0]))
    True
    """

    def __init__(self, spec: ArmSpec, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)):
        self.spec = spec
        self.n = spec.n
        self.base_pose = tuple(float(v) for v in base_pose)
        self.gravity = tuple(float(v) for v in gravity)
        self.p = spec.parameter_vector(self.base_pose, self.gravity)
        self.functions = arm_functions(self.n)
        self._compiled = None
        self._rnea_fast = None
        self._rnea_forces = True
        self._zero_fext = np.zeros((self.n, 4))

    def _c(self):
        if self._compiled is None:
            from .codegen import compile_functions

            opt = "-O2" if self.n <= 12 else "-O1"
            cf = compile_functions(self.functions.all(), f"arm{self.n}", opt=opt)
            for f in cf:
                for k, name in enumerate(f.function.name_in()):
                    if name == "p":
                        f.inputs[k][:] = self.p
            self._compiled = {f.name[len("arm_"):]: f for f in cf}
        return self._compiled

    def compile(self) -> "Arm":
        """Compile (or load from the cache) the fast numeric functions now; returns self."""
        self._c()
        return self

    def inverse_dynamics(self, q, qd, qdd, f_ext=None) -> np.ndarray:
        """Joint torques that produce `qdd` at state (`q`, `qd`) under `f_ext`."""
        fast = self._rnea_fast
        if fast is None:
            f = self._c()["rnea"]
            fast = self._rnea_fast = (*f.inputs[:3], f.inputs[4], f.raw_call, f.outputs[0])
        bq, bqd, bqdd, bf, call, out = fast
        bq[:] = q
        bqd[:] = qd
        bqdd[:] = qdd
        # The force buffer is only cleared when a previous call filled it.
        if f_ext is not None:
            bf[...] = f_ext
            self._rnea_forces = True
        elif self._rnea_forces:
            bf[...] = 0.0
            self._rnea_forces = False
        if call():
            raise RuntimeError("arm_rnea failed")
        return out.copy()

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space mass matrix M(q), n x n."""
        f = self._c()["mass_matrix"]
        f.inputs[0][:] = q
        f()
        return f.outputs[0].reshape(self.n, self.n).copy()

    def bias(self, q, qd) -> np.ndarray:
        """Bias torques h(q, qd): Coriolis, centrifugal and gravity."""
        f = self._c()["bias"]
        f.inputs[0][:] = q
        f.inputs[1][:] = qd
        f()
        return f.outputs[0].copy()

    def forward_dynamics(self, q, qd, tau, f_ext=None) -> np.ndarray:
        """Joint accelerations ``M^-1 (tau - h + sum_k J_k^T F_k)``."""
        f = self._c()["forward_dynamics"]
        i = f.inputs
        i[0][:] = q
        i[1][:] = qd
        i[2][:] = tau
        i[4][...] = self._zero_fext if f_ext is None else f_ext
        f()
        return f.outputs[0].copy()

    def kinetic_energy(self, q, qd) -> float:
        return float(self._c()["kinetic_energy"].evaluate(q, qd)[0][0])

    def potential_energy(self, q) -> float:
        """Gravitational potential energy (zero at the world origin)."""
        return float(self._c()["potential_energy"].evaluate(q)[0][0])

    def generalized_force(self, q, f_ext) -> np.ndarray:
        """Joint torques ``sum_k J_k^T F_k`` equivalent to the external forces."""
        f = self._c()["generalized_force"]
        f.inputs[0][:] = q
        f.inputs[2][...] = f_ext
        f()
        return f.outputs[0].copy()

    def link_points(self, q, base_pose=None) -> np.ndarray:
        """The (n+1, 2) world chain points: base, joints 2..n, tip."""
        if base_pose is None:
            f = self._c()["points"]
            f.inputs[0][:] = q
            f()
            return f.outputs[0].copy()
        p = self.spec.parameter_vector(base_pose, self.gravity)
        return np.array(self.functions.points(q, p))

    def point_velocities(self, q, qd) -> np.ndarray:
        """The (n+1, 2) world velocities of the chain points."""
        return self._c()["point_velocities"].evaluate(q, qd)[0]

    def point_jacobian(self, q, k: int, point) -> np.ndarray:
        """2 x n Jacobian of world `point` attached to link `k` (1-based)."""
        return np.array(self.functions.point_jacobian(k)(q, self.p, point))

    def ode_model(self) -> OdeModel:
        """This arm as an OdeModel (parameter start values from this arm)."""
        return arm_ode_model(self.n, self.spec, self.base_pose, self.gravity)


def load_arm(path: str | os.PathLike, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> Arm:
    """Load and validate an arm file; see :mod:`octocosim.armfile` for its fields.

    Raises
    ------
    octocosim.errors.ModelFileError
        If the file is missing or any field is invalid.
    """
    return Arm(load_arm_spec(path), base_pose, gravity)


def example_arm(n: int = 4, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> Arm:
    """An in-memory arm of `n` identical 0.1 m links (for examples and tests).

    Each link is 0.418 kg (the paper's 1.672 kg over four modules) with its
    mass lumped at mid-length.

    Examples
    --------
    >>> example_arm(3).spec.total_mass
    1.254
    """
    link = LinkSpec(length=0.1, mass=0.418, com=0.05, inertia=0.418 * 0.1 ** 2 / 12, viscous=0.02,
                    coulomb=0.01, motor_time_constant=0.02, torque_limit=2.0, q_min=-2.6, q_max=2.6,
                    radius=0.02)
    return Arm(ArmSpec(name=f"example_{n}link", n_links=n, link=link), base_pose, gravity)
