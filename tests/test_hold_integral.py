"""The hold's integral gain (issue 18): it singles out the joint motions that follow the held object.

The independent route here is forward kinematics: how each joint moves each contact point along its
normal is taken from the link end points alone (central differences, no Jacobian).
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from octocosim.grasp.grasp_evaluation import evaluate_grasp
from octocosim.grasp.hold_integral import hold_integral_gain, object_motion_projector
from octocosim.physics.arm import arm_parameter, example_arm

ARM = example_arm(6)
R = float(arm_parameter(ARM, "radius").max())
# the links fold into five sides of a regular hexagon, round the hexagon they enclose
Q_WRAP = np.array([0.0, np.pi / 3, np.pi / 3, np.pi / 3, np.pi / 3, 0.0])
HEXAGON = Polygon(ARM.link_points(Q_WRAP)[:6]).buffer(-R, join_style=2)
K = np.array([60.0, 40.0, 25.0, 10.0, 4.0, 1.0])  # stiffer towards the base, as hold_gains makes them
TOL = R + 1e-3


def _sliver():
    """A triangle touching only links 2 and 5, at their middles: its joint motions that move no contact
    mix several joints, so the least-energy following motions differ from the least-norm ones."""
    pts = ARM.link_points(Q_WRAP)
    centre = pts[:6].mean(axis=0)
    corners = []
    for mid in (0.5 * (pts[1] + pts[2]), 0.5 * (pts[4] + pts[5])):
        inward = (centre - mid) / np.linalg.norm(centre - mid)
        corners.append(mid + (R + 5e-4) * inward)
    return Polygon(corners + [centre + np.array([0.0, -0.03])])


WRAPS = {"hexagon": (HEXAGON, 3), "sliver": (_sliver(), 1)}  # shape and the rank its contacts can see


@pytest.fixture(scope="module", params=list(WRAPS))
def wrap(request):
    shape, rank = WRAPS[request.param]
    contacts = evaluate_grasp(ARM, Q_WRAP, shape, tol=TOL).contacts
    return shape, rank, contacts, object_motion_projector(ARM, Q_WRAP, shape, K, tol=TOL)


@pytest.fixture(scope="module")
def contacts():
    return evaluate_grasp(ARM, Q_WRAP, HEXAGON, tol=TOL).contacts


@pytest.fixture(scope="module")
def P():
    return object_motion_projector(ARM, Q_WRAP, HEXAGON, K, tol=TOL)


def _material_points(q, contacts):
    """Each contact point as a point fixed on its link, moved to the configuration `q` (forward kinematics)."""
    pts0, pts = ARM.link_points(Q_WRAP), ARM.link_points(q)
    out = []
    for c in contacts:
        a0, b0, a, b = pts0[c.link - 1], pts0[c.link], pts[c.link - 1], pts[c.link]
        u0, u = (b0 - a0) / np.linalg.norm(b0 - a0), (b - a) / np.linalg.norm(b - a)
        d = np.asarray(c.point) - a0
        s, t = d @ u0, d @ np.array([-u0[1], u0[0]])
        out.append(a + s * u + t * np.array([-u[1], u[0]]))
    return np.array(out)


def _normal_motions(contacts, eps=1e-7):
    """How each joint moves each contact point along its normal (contacts x joints)."""
    cols = []
    for j in range(ARM.n):
        dq = np.zeros(ARM.n)
        dq[j] = eps
        moved = (_material_points(Q_WRAP + dq, contacts) - _material_points(Q_WRAP - dq, contacts)) / (2 * eps)
        cols.append([c.normal @ m for c, m in zip(contacts, moved)])
    return np.array(cols).T


def _following_motion(dX, contacts, shape=HEXAGON):
    """The joint motion of least spring energy whose contacts best follow the object's rigid displacement
    `dX` along their normals."""
    centre = np.asarray(shape.centroid.coords[0])
    target = np.array([c.normal @ (dX[:2] + dX[2] * np.array([-(c.point[1] - centre[1]), c.point[0] - centre[0]]))
                       for c in contacts])
    w = 1.0 / np.sqrt(K)  # e = w y: the least |y|^2 is the least e^T K e
    return w * np.linalg.lstsq(_normal_motions(contacts) * w, target, rcond=1e-9)[0]


def test_the_wrap_touches_more_contacts_than_the_object_has_freedoms(contacts):
    assert len(contacts) >= 6 and {c.link for c in contacts} >= {1, 2, 3, 4, 5}


def test_the_projector_is_stiffness_orthogonal_onto_the_freedoms_its_contacts_see(wrap):
    _, rank, _, P = wrap
    KP = np.diag(K) @ P
    assert np.allclose(P @ P, P, atol=1e-10) and np.allclose(KP, KP.T, atol=1e-9)
    assert np.linalg.matrix_rank(P, tol=1e-8) == rank
    # K P is positive semi-definite: the integral only ever acts as a spring would
    assert np.linalg.eigvalsh(0.5 * (KP + KP.T)).min() > -1e-9


def test_kept_joint_motions_are_those_that_follow_a_rigid_motion_of_the_object(wrap):
    shape, _, contacts, P = wrap
    for dX in np.eye(3) * [1e-3, 1e-3, 1e-2]:
        e = _following_motion(dX, contacts, shape)
        assert np.linalg.norm(P @ e - e) <= 1e-6 * max(np.linalg.norm(e), 1e-12)
    # and the test can tell: a joint motion in general is not one of them
    off = [np.linalg.norm(P @ e - e) / np.linalg.norm(e) for e in np.random.default_rng(5).normal(size=(20, 6))]
    assert np.median(off) > 0.1


def test_joint_motions_that_move_no_contact_are_left_out(wrap):
    _, _, contacts, P = wrap
    _, sv, vt = np.linalg.svd(_normal_motions(contacts))
    null = vt[int(np.sum(sv > 1e-9 * sv[0])):]
    assert len(null) >= 1
    for e in null:
        assert np.linalg.norm(P @ e) < 1e-6


def test_no_contact_leaves_every_joint_integrated():
    far = Polygon([(1.0, 1.0), (1.2, 1.0), (1.2, 1.2)])
    assert np.array_equal(object_motion_projector(ARM, Q_WRAP, far, K, tol=TOL), np.eye(6))


@pytest.mark.parametrize("internal", [0.0, 0.1, 1.0])
def test_the_gain_scales_the_rest_by_the_internal_fraction(P, internal):
    G = hold_integral_gain(P, internal)
    e = np.random.default_rng(1).normal(size=6)
    assert np.allclose(G @ (P @ e), P @ e) and np.allclose(G @ (e - P @ e), internal * (e - P @ e))
