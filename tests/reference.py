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


#: Contacts recorded on the FMUs (30-link arm, the momentum observer's torques at the detection), where
#: the sweep of `joint` met the object on `true_link` at `true_point` (the object FMU's force
#: application point, in the arm's frame) while links nearer the base still felt earlier contacts.
STALE_TORQUE_CONTACTS = [
    {'run': 'l_shape_30link', 'joint': 21, 'true_link': 22, 'true_point': [0.567426, 0.331025],
     'q': [-0.344253, 0.740229, -0.001665902, -0.001510893, 0.003738268, -0.00170096, -0.00112106, 0.0005194078, -0.0007008466, -0.0004283458, -0.0002464505, 0.004057737, 0.0003671587, 0.0005635767, 0.01423697, 0.001457062, 0.001689037, 0.04279941, 1.277133, 0.5494113, 0.5608016, -8.41468e-06, -7.48633e-06, -1.126661e-05, -1.371147e-05, -1.508188e-05, -1.558307e-05, -1.517198e-05, -1.291733e-05, -3.494717e-06],
     'tau_ext': [0.022686, 0.0292212, 0.0283341, 0.0274648, 0.0266117, 0.0257187, 0.0248439, 0.023981, 0.0231125, 0.0222515, 0.0213951, 0.0205412, 0.0196439, 0.0187427, 0.0178353, 0.0167761, 0.0157012, 0.0146081, 0.0137067, 0.00394199, -0.0024066, -0.000933077, -2.2834e-06, -2.66324e-07, 8.16874e-08, 1.72805e-07, 1.90686e-07, 1.50763e-07, 7.17873e-08, 2.10288e-08]},
    {'run': 'cuboid_30link', 'joint': 21, 'true_link': 22, 'true_point': [0.664786, 0.365471],
     'q': [0.3555531, -0.001154933, -0.001080037, 0.001332212, -0.00115791, -0.000914559, 0.0002212194, -0.0007516093, -0.0005608024, 0.0009625006, -0.0003769089, -0.0002255795, 0.002733286, 8.794763e-05, 0.0002092589, 0.007909904, 0.0008002076, 0.0008342531, 0.02476659, 1.509255, 0.03727032, 0.0001338771, 0.0001418679, 0.0001456142, 0.0001486484, 0.0001491319, 0.0001435239, 0.0001235282, 6.321153e-05, -0.0001159267],
     'tau_ext': [0.0130255, 0.0122506, 0.0114781, 0.010708, 0.00993455, 0.00916359, 0.00839457, 0.00762479, 0.00685657, 0.00608944, 0.00531981, 0.00455084, 0.00378218, 0.00300685, 0.00223109, 0.00145464, 0.000659365, -0.000137981, -0.000937458, -0.00162156, -0.00151124, -0.000645988, -1.09903e-06, -1.58815e-07, 7.18204e-08, 1.14224e-07, 9.9865e-08, 6.8589e-08, 3.72479e-08, 9.84472e-09]},
]
