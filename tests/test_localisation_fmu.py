"""Contact localisation on the FMUs: one link pressed on a corner, the point found from the observer's torques.

The arm and object FMUs are co-simulated; the arm presses the left side of
one link on a corner of a heavy square (one contact, no other link
touching).  The generalised-momentum observer's external torques localise
the contact (:func:`octocosim.grasp.localisation.localise_contact`); the
object FMU's own output ``p_contact[k]`` (the force's point of application)
is the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.controller.momentum_observer import MomentumObserver
from octocosim.files.scenario import load_scenario
from octocosim.grasp.localisation import localise_contact
from octocosim.run.scene import Scene

from reference import MODELS

pytestmark = pytest.mark.xdist_group("fmus")

_OBJECT = """name: heavy_square
description: a 5 kg square the arm cannot push
mass: 5.0
shape: {kind: square, side: 0.05}
table: {mu: 0.3, stiction_velocity: 4.0e-4, gravity: 9.81}
contact: {stiffness: 1.0e7, exponent: 1.5, damping: 5.0, mu: 0.3, velocity: 1.0e-3}
"""


def _press(tmp_path, n: int, link: int, s_frac: float, q0, joint: int, seconds: float = 0.6):
    """Press link `link` (1-based) at `s_frac` of its length on a corner by turning `joint` (1-based).

    Returns the localisation, the object FMU's point of application and the links touching.
    """
    (tmp_path / "heavy.yaml").write_text(_OBJECT)
    sc = load_scenario(_scenario(tmp_path, n))
    scene = Scene(sc)
    arm = scene.arm
    lengths, radii = arm.spec.link_array("length"), arm.spec.link_array("radius")
    q0 = np.asarray(q0, float)
    P = arm.link_points(q0)
    e = (P[link] - P[link - 1]) / lengths[link - 1]
    nrm = np.array([-e[1], e[0]])
    s0 = s_frac * lengths[link - 1]
    corner = P[link - 1] + s0 * e + (radii[link - 1] + 0.001) * nrm
    side = 0.05
    centre = corner + nrm * side / np.sqrt(2)
    heading = float(np.arctan2(nrm[1], nrm[0])) + np.pi / 4   # a corner points back along -n
    sim = scene.simulation((0.0, 0.0, 0.0), q0, (centre[0], centre[1], heading))
    try:
        ctrl, _ = scene.controller()
        obs = MomentumObserver(arm, scene.h, 100.0)
        lay, olay = scene.arm_layout, scene.object_layout
        y = sim.arm_outputs
        obs.reset(y[lay.q], y[lay.qd], y[lay.tau])
        q_ref = q0.copy()
        # turn `joint` so that the point at s0 would move 3 mm into the corner (it has a 1 mm gap)
        lever = P[link - 1] + s0 * e - P[joint - 1]
        q_ref[joint - 1] += 0.004 / max(abs(float(np.dot([-lever[1], lever[0]], nrm))), 1e-3)
        zero = np.zeros(n)
        for _ in range(int(round(seconds / scene.h))):
            y = sim.arm_outputs
            q, qd, tau = y[lay.q].copy(), y[lay.qd].copy(), y[lay.tau].copy()
            obs.update(q, qd, tau)
            sim.step(ctrl(q, qd, tau, q_ref, zero, zero))
        y, yo = sim.arm_outputs, sim.object_outputs
        loc = localise_contact(arm, y[lay.q].copy(), obs.r.copy(), noise=1e-4)
        truth = olay.points_of(yo)[link - 1].copy()
        touching = (np.flatnonzero(yo[olay.in_contact] > 0.5) + 1).tolist()
    finally:
        scene.free(sim)
    return loc, truth, touching


def _scenario(tmp_path, n: int):
    path = tmp_path / f"press_{n}.yaml"
    path.write_text(f"name: press_{n}\narm: {(MODELS / f'arm_{n}link.yaml').as_posix()}\n"
                    f"object: {(tmp_path / 'heavy.yaml').as_posix()}\nbase_pose: [0.0, 0.0, 0.0]\n"
                    "object_pose: [0.2, 0.2, 0.0]\n")
    return path


CASES = [  # (links, link pressed, fraction along it, initial joint angles, joint turned)
    (4, 2, 0.5, [0.3, -0.4, 0.2, 0.1], 2),
    (4, 3, 0.3, [0.3, -0.4, 0.5, -0.2], 3),
    (4, 4, 0.7, [0.2, 0.3, -0.4, 0.3], 4),
    # a long compliant chain: turning a distal joint would swing the links before it back, so
    # the base joint turns the whole arm into the corner
    (30, 12, 0.5, 0.04 * np.sin(np.arange(30)), 1),
    (30, 22, 0.6, 0.05 * np.cos(np.arange(30)), 1),
]


@pytest.mark.parametrize("n, link, s_frac, q0, joint", CASES, ids=[f"{c[0]}links-link{c[1]}" for c in CASES])
def test_a_single_contact_is_localised_within_5_mm_of_the_object_fmus_point(tmp_path, n, link, s_frac, q0, joint):
    loc, truth, touching = _press(tmp_path, n, link, s_frac, q0, joint)
    assert touching == [link]            # one contact, on the link pressed
    assert loc is not None and loc.link == link
    assert np.hypot(*(loc.point - truth)) < 5e-3
