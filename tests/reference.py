"""Reference objects and answers used across the tests, in one place.

Expected values here come from outside the code under test: the paper, closed-form
geometry, or independent libraries (Pinocchio, shapely).
"""

from __future__ import annotations

from pathlib import Path

# --- Where things are -------------------------------------------------------------------------------
ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"

# --- FMU variants built once per session (tests/test_fmu*.py) --------------------------------------
FMU_VARIANTS = [(2, "me"), (2, "cs"), (3, "me"), (3, "cs")]

# --- A small real run (tests/test_figures.py, test_report.py, test_sweep.py): two positions, one attempt each
TINY_SQUARE = {"sequence.positions": 2, "sequence.attempts_per_position": 1}


# --- Arm dynamics oracle: the same planar chain built in Pinocchio -------------------------------


def pinocchio_chain(spec, base_pose=(0.0, 0.0, 0.0), gravity=(0.0, 0.0)):
    """A Pinocchio model of the planar arm `spec` (revolute-Z joints, gravity in the plane).

    Joint 1 sits at the base pose; joint i+1 sits ``length[i]`` along link i's x axis.  Each body's
    centre of mass is ``com[i]`` along x with planar (z) inertia ``inertia[i]`` about it; the
    out-of-plane inertias are arbitrary and do not enter planar motion.
    """
    import numpy as np
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    bx, by, bh = base_pose
    c, s = np.cos(bh), np.sin(bh)
    placement = pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([bx, by, 0.0]))
    for i, link in enumerate(spec.links):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        inertia = np.diag([link.inertia, link.inertia, link.inertia])
        model.appendBodyToJoint(jid, pin.Inertia(link.mass, np.array([link.com, 0.0, 0.0]), inertia),
                                pin.SE3.Identity())
        parent = jid
        placement = pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
    # Pinocchio's own armature term: added to the joint's diagonal in rnea, crba and aba.
    model.armature = np.array([link.armature for link in spec.links], dtype=float)
    model.gravity = pin.Motion(np.array([gravity[0], gravity[1], 0.0, 0.0, 0.0, 0.0]))
    return model


def pinocchio_external_forces(model, data, q, f_ext):
    """Pinocchio's per-joint local-frame forces for world point forces ``f_ext`` (n x 4 rows fx, fy, px, py)."""
    import numpy as np
    import pinocchio as pin

    pin.forwardKinematics(model, data, q)
    forces = [pin.Force.Zero() for _ in range(model.njoints)]
    for i, (fx, fy, px, py) in enumerate(np.asarray(f_ext, dtype=float)):
        frame = data.oMi[i + 1]
        f_local = frame.rotation.T @ np.array([fx, fy, 0.0])
        r_local = frame.rotation.T @ (np.array([px, py, 0.0]) - frame.translation)
        forces[i + 1] = pin.Force(f_local, np.cross(r_local, f_local))
    return forces


# --- The paper's experimental arm (Section 4 and Section 5.2) --------------------------------------
PAPER_ARM_LINKS = 4
PAPER_ARM_MASS_KG = 1.672  # "the robot weighs 1.672 Kg"


# --- object and contact (tests/test_contact*.py, tests/test_object*.py) ---------------------------
# Largest force the paper's 4-link arm can press with: four 1.5 N.m motors (the arm file's torque
# limit) acting at the closest lever of one 0.1 m link: 4 * 1.5 / 0.1 = 60 N.
ARM_TORQUE_LIMIT = 1.5
ARM_LINK_LENGTH = 0.1
MAX_ARM_FORCE = 4 * ARM_TORQUE_LIMIT / ARM_LINK_LENGTH
ARM_LINK_RADIUS = 0.025  # models/arm_4link.yaml
ARM_LINK_MASS = 0.418  # models/arm_4link.yaml (4 links = the paper's 1.672 kg)


def regular_polygon_polar_moment(mass: float, circumradius: float, n: int) -> float:
    """Inertia of a uniform regular n-gon about its centre: m R^2 (2 + cos(2 pi / n)) / 6."""
    import math

    return mass * circumradius ** 2 * (2 + math.cos(2 * math.pi / n)) / 6


def square_mean_radius(side: float) -> float:
    """Mean distance from the centre over a square's area: a (sqrt 2 + asinh 1) / 6."""
    import math

    return side * (math.sqrt(2) + math.asinh(1.0)) / 6


# --- A toy model for the FMU tests ----------------------------------------------------------------

def toy_pendulum_model():
    """A damped pendulum with an input, three parameters and outputs with direct feedthrough."""
    import casadi as ca

    from octocosim.physics.ode_model import OdeModel, Variable

    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 3)
    rhs = ca.vertcat(x[1], -p[0] * ca.sin(x[0]) - p[1] * x[1] + p[2] * u[0])
    out = ca.vertcat(x[0], x[1], ca.cos(x[0]), 2 * u[0] + x[0])
    return OdeModel(
        "pendulum",
        [Variable("q[1]", 0.3, "rad", "angle"), Variable("qd[1]", 0.0, "rad/s", "rate")],
        [Variable("tau[1]", 0.0, "N.m", "torque")],
        [Variable("g", 9.81, "m/s2", "gravity over length"), Variable("d", 0.1, "1/s", "damping"),
         Variable("k", 1.0, "", "input gain")],
        [Variable("angle[1]", unit="rad"), Variable("rate[1]", unit="rad/s"), Variable("point[0].x", unit="m"),
         Variable("f_contact[1].x", unit="N")],
        ca.Function("rhs", [x, u, p], [rhs]), ca.Function("out", [x, u, p], [out]),
        "damped pendulum (test model)", {"n_links": 1})
