"""The planar arm: its ODE model for the FMUs and its fast numeric dynamics.

:func:`arm_ode_model` wraps the symbolic dynamics of
:mod:`octocosim.physics.rigid_body` with the motor lag, joint friction,
joint limits and torque sensors into an :class:`~octocosim.physics.ode_model.OdeModel`;
:class:`Arm` is a loaded arm file whose numpy methods call the dynamics as
generated C.  Conventions: ``q[i]`` is link i's angle from link i-1
(counter-clockwise positive); chain points ``0..n`` run from the base to the
tip; ``f_ext`` rows are a world force (fx, fy) at a world point (px, py).
"""

from __future__ import annotations

import os

import casadi as ca
import numpy as np

from ..files.arm_file import PARAMETER_UNITS, ArmSpec, LinkSpec, arm_parameter_names, load_arm_spec
from .ode_model import OdeModel, Variable
from .rigid_body import aba_expression, arm_functions, unpack_parameters

__all__ = ["Arm", "load_arm", "example_arm", "arm_ode_model", "arm_parameter", "LIMIT_DEFLECTION"]

#: Joint-limit penalty: the spring beyond a limit has stiffness
#: ``torque_limit / LIMIT_DEFLECTION`` (full motor torque pushes the joint
#: this many radians past the limit) and is critically damped for the
#: joint's articulated-body inertia (the inertia felt at that joint with
#: the joints beyond it free).
LIMIT_DEFLECTION = 0.02



def arm_ode_model(n: int, spec: ArmSpec | None = None, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> OdeModel:
    """The arm as an :class:`~octocosim.physics.ode_model.OdeModel` for FMU generation.

    States ``q[i]``, ``qd[i]``, ``tau_motor[i]`` (first-order motor lag
    towards the saturated command); inputs ``tau_cmd[i]``, ``f_contact[i].x/y``
    and ``p_contact[i].x/y`` (world force and point of contact on link i);
    parameters as :func:`arm_parameter_names`, start values from `spec`;
    outputs ``angle[i]``, ``rate[i]``, ``torque[i]`` (torque sensor: motor
    torque minus joint friction), ``point[j].x/y`` and ``point_velocity[j].x/y``
    for j = 0..n.  Outputs depend on states and parameters only (no direct
    feedthrough).  Beyond a joint limit a stiff one-sided spring-damper
    acts (see :data:`LIMIT_DEFLECTION`).

    Parameters
    ----------
    n : int
        Number of links.
    spec : ArmSpec, optional
        The arm file giving the parameters' start values (and the model's name); default
        :func:`example_arm`'s links.
    base_pose : (x, y, heading)
        Start values of the base pose, m and rad.
    gravity : (gx, gy)
        Start values of the world gravity in the arm's plane, m/s2.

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
    par = unpack_parameters(p, n)
    q, qd, tm = x[:n], x[n:2 * n], x[2 * n:]
    tau_cmd = u[:n]
    fc = ca.reshape(u[n:3 * n], 2, n).T
    pc = ca.reshape(u[3 * n:5 * n], 2, n).T
    fext = ca.horzcat(fc, pc)
    visc, coul = ca.vertcat(*par["viscous"]), ca.vertcat(*par["coulomb"])
    friction = visc * qd + coul * ca.tanh(qd / par["coulomb_velocity"])

    articulated = [None] * n

    def joint_torque(i, inertia_i):
        articulated[i] = inertia_i
        # Stiff one-sided spring beyond a limit, critically damped for the joint's articulated inertia.
        stiff = par["torque_limit"][i] / LIMIT_DEFLECTION
        over, under = ca.fmax(q[i] - par["q_max"][i], 0), ca.fmax(par["q_min"][i] - q[i], 0)
        damper = ca.if_else(over + under > 0, 2 * ca.sqrt(stiff * inertia_i) * qd[i], 0)
        return tm[i] - friction[i] - stiff * (over - under) - damper

    qdd = aba_expression(q, qd, joint_torque, par, n, fext)
    tlim = ca.vertcat(*par["torque_limit"])
    tsat = ca.fmin(ca.fmax(tau_cmd, -tlim), tlim)
    tmdot = (tsat - tm) / ca.vertcat(*par["motor_time_constant"])
    rhs = ca.Function("rhs", [x, u, p], [ca.vertcat(qd, qdd, tmdot)], ["x", "u", "p"], ["xdot"])
    # The stiffness is the regularised Coulomb friction's slope at low joint speed, felt through each
    # joint's articulated inertia: a diagonal approximation of d(qdd)/d(qd) for the Rosenbrock-W
    # integrator (a W-method: it keeps its order with any approximation), beside the exact d(q')/d(qd).
    slope = visc + coul / par["coulomb_velocity"] * (1 - ca.tanh(qd / par["coulomb_velocity"]) ** 2)
    jac = ca.vertcat(ca.SX.eye(n), ca.diag(-slope / ca.vertcat(*articulated)), ca.SX.zeros(n, n))
    stiff_jacobian = ca.Function("arm_friction_jacobian", [x, u, p], [ca.densify(jac)], ["x", "u", "p"], ["J"])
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
                    description=f"planar {n}-link arm with motor lag, joint friction and limits",
                    stiff_states=tuple(f"qd[{i}]" for i in idx), stiff_jacobian=stiff_jacobian)


class Arm:
    """A loaded arm: its spec, parameter vector and fast numeric dynamics.

    Numeric methods take and return numpy arrays and call generated C
    (compiled on first use, cached on disk).  ``f_ext`` is an ``(n, 4)``
    array of world force (fx, fy) and world point (px, py) per link.

    Parameters
    ----------
    spec : ArmSpec
        The validated arm file.
    base_pose : (x, y, heading)
        World position of the base (m) and heading of link 1 at ``q[1] = 0`` (rad).
    gravity : (gx, gy)
        World gravity in the arm's plane, m/s2 (zero for an arm on a table).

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
            from ..native.compiled_function import compile_functions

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
        """Joint torques that produce `qdd` at state (`q`, `qd`) under `f_ext`.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,)
            Joint angles (rad), rates (rad/s) and accelerations (rad/s2).
        f_ext : array_like, shape (n, 4), optional
            World force (N) and its world point (m) on each link; default none.
        """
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
        """Joint-space mass matrix M(q), n x n.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles, rad.
        """
        f = self._c()["mass_matrix"]
        f.inputs[0][:] = q
        f()
        return f.outputs[0].reshape(self.n, self.n).copy()

    def bias(self, q, qd) -> np.ndarray:
        """Bias torques h(q, qd): Coriolis, centrifugal and gravity.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        """
        f = self._c()["bias"]
        f.inputs[0][:] = q
        f.inputs[1][:] = qd
        f()
        return f.outputs[0].copy()

    def forward_dynamics(self, q, qd, tau, f_ext=None) -> np.ndarray:
        """Joint accelerations ``M^-1 (tau - h + sum_k J_k^T F_k)``.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        tau : array_like, shape (n,)
            Joint torques, N.m.
        f_ext : array_like, shape (n, 4), optional
            World force (N) and its world point (m) on each link; default none.
        """
        f = self._c()["forward_dynamics"]
        i = f.inputs
        i[0][:] = q
        i[1][:] = qd
        i[2][:] = tau
        i[4][...] = self._zero_fext if f_ext is None else f_ext
        f()
        return f.outputs[0].copy()

    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy of the arm, J.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        """
        return float(self._c()["kinetic_energy"].evaluate(q, qd)[0][0])

    def potential_energy(self, q) -> float:
        """Gravitational potential energy (zero at the world origin).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles, rad.
        """
        return float(self._c()["potential_energy"].evaluate(q)[0][0])

    def generalized_force(self, q, f_ext) -> np.ndarray:
        """Joint torques ``sum_k J_k^T F_k`` equivalent to the external forces.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles, rad.
        f_ext : array_like, shape (n, 4)
            World force (N) and its world point (m) on each link.
        """
        f = self._c()["generalized_force"]
        f.inputs[0][:] = q
        f.inputs[2][...] = f_ext
        f()
        return f.outputs[0].copy()

    def link_points(self, q, base_pose=None) -> np.ndarray:
        """The (n+1, 2) world chain points: base, joints 2..n, tip.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles, rad.
        base_pose : (x, y, heading), optional
            A base pose other than the arm's (evaluated through CasADi, more slowly).
        """
        if base_pose is None:
            f = self._c()["points"]
            f.inputs[0][:] = q
            f()
            return f.outputs[0].copy()
        p = self.spec.parameter_vector(base_pose, self.gravity)
        return np.array(self.functions.points(q, p))

    def point_velocities(self, q, qd) -> np.ndarray:
        """The (n+1, 2) world velocities of the chain points.

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and rates (rad/s).
        """
        return self._c()["point_velocities"].evaluate(q, qd)[0]

    def point_jacobian(self, q, k: int, point) -> np.ndarray:
        """2 x n Jacobian of world `point` attached to link `k` (1-based).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles, rad.
        k : int
            The link the point moves with, 1-based.
        point : array_like, shape (2,)
            The point's world position at `q`, m.
        """
        return np.array(self.functions.point_jacobian(k)(q, self.p, point))

    def ode_model(self) -> OdeModel:
        """This arm as an OdeModel (parameter start values from this arm)."""
        return arm_ode_model(self.n, self.spec, self.base_pose, self.gravity)


def load_arm(path: str | os.PathLike, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)) -> Arm:
    """Load and validate an arm file; see :mod:`octocosim.files.arm_file` for its fields.

    Parameters
    ----------
    path : str or os.PathLike
        The arm file (YAML).
    base_pose : (x, y, heading)
        World pose of the base, m and rad (a scenario setting, not in the file).
    gravity : (gx, gy)
        World gravity in the arm's plane, m/s2.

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

    Parameters
    ----------
    n : int
        Number of links.
    base_pose : (x, y, heading)
        World pose of the base, m and rad.
    gravity : (gx, gy)
        World gravity in the arm's plane, m/s2.

    Examples
    --------
    >>> example_arm(3).spec.total_mass
    1.254
    """
    link = LinkSpec(length=0.1, mass=0.418, com=0.05, inertia=0.418 * 0.1 ** 2 / 12, viscous=0.02,
                    coulomb=0.01, motor_time_constant=0.02, torque_limit=2.0, q_min=-2.6, q_max=2.6,
                    radius=0.02)
    return Arm(ArmSpec(name=f"example_{n}link", n_links=n, link=link), base_pose, gravity)


def arm_parameter(arm: Arm, name: str) -> np.ndarray:
    """The per-link values of parameter `name` of `arm` (one of the arm file's link fields).

    Parameters
    ----------
    arm : Arm
        A loaded arm.
    name : str
        A per-link field, e.g. ``"length"``, ``"radius"``, ``"torque_limit"``.

    Examples
    --------
    >>> arm_parameter(example_arm(3), "length").tolist()
    [0.1, 0.1, 0.1]
    """
    names = arm_parameter_names(arm.n)
    return np.array([arm.p[names.index(f"{name}[{i + 1}]")] for i in range(arm.n)], dtype=float)
