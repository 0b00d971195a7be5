"""The torque-limited grasp quality (octocosim/grasp_quality.py) on hand-made cases.

Analytic answers (derived here, not read back from the code):

* ``k`` frictionless contacts spaced evenly round a disc of radius ``R``, each
  normal force at most ``f``: the wrenches are pure forces (every normal
  passes through the centre), so no torque is resisted and the ball measure
  is 0.  The force set is the zonogon ``sum_i [0, f n_i]``; its inradius (the
  largest force resisted in the weakest in-plane direction, a facet normal,
  perpendicular to a contact normal) is ``f * sum_{m} sin(2 pi m / k)`` over
  the contacts on one side of that facet: ``f cot(pi / k)`` for even ``k``,
  ``(f / 2) cot(pi / 2k)`` for odd ``k``; for even ``k`` the zonogon is a
  regular ``k``-gon with circumradius ``f / sin(pi / k)``.
* With friction ``mu``: the largest torque is ``k mu f R`` (every contact at
  full normal force and full friction, equal forces all round, the normals
  cancelling by symmetry); four contacts resist ``f (1 + 2 mu)`` along a
  contact normal (the contact behind pushes ``f``, the two beside it rub
  ``mu f`` each while squeezing each other, their torques cancelling).
* Contacts on one half only (normals all with a positive component along
  some direction ``v``) cannot push along ``-v``: zero, no force closure.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from octocosim.grasp.wrench_quality import Contact, GraspWrenchSet
from octocosim.physics.arm import example_arm

R = 0.05


def ring(k, mu=0.0, angles=None, radius=R):
    a = 2 * np.pi * np.arange(k) / k if angles is None else np.asarray(angles)
    return [Contact(1, (radius * np.cos(t), radius * np.sin(t)), (-np.cos(t), -np.sin(t)), mu) for t in a]


def zonogon_inradius(k, f):
    return f / np.tan(np.pi / k) if k % 2 == 0 else 0.5 * f / np.tan(np.pi / (2 * k))


@pytest.mark.parametrize("k", [3, 4, 5, 6, 7, 8, 12])
def test_frictionless_ring_analytic(k):
    f = 2.5
    W = GraspWrenchSet.force_limited(ring(k), f)
    # Contact normals point at angles theta_i + pi; a facet normal is perpendicular to one of them.
    facet = np.pi + np.pi / 2
    s = W.max_disturbance((-np.cos(facet), -np.sin(facet), 0.0)).scale
    assert s == pytest.approx(zonogon_inradius(k, f), rel=1e-9)
    # ... and it is the weakest in-plane direction.
    phis = np.linspace(0, 2 * np.pi, 73)   # 5 degree steps: they include the facet normal at 90 degrees
    weakest = min(W.max_disturbance((np.cos(p), np.sin(p), 0.0)).scale for p in phis)
    assert weakest == pytest.approx(zonogon_inradius(k, f), rel=1e-9)
    if k % 2 == 0:  # towards a vertex of the regular k-gon: the circumradius
        vertex = facet + np.pi / k
        s = W.max_disturbance((-np.cos(vertex), -np.sin(vertex), 0.0)).scale
        assert s == pytest.approx(f / np.sin(np.pi / k), rel=1e-9)
    # Normals through the centre: no torque at all, so no ball in wrench space.
    assert W.max_disturbance((0.0, 0.0, 1.0)).scale == 0.0
    assert W.epsilon().epsilon == 0.0


@pytest.mark.parametrize("k", [3, 4, 6, 9])
def test_friction_ring_torque_equal_forces(k):
    f, mu = 1.5, 0.4
    W = GraspWrenchSet.force_limited(ring(k, mu), f)
    res = W.max_disturbance((0.0, 0.0, 1.0))
    assert res.scale == pytest.approx(k * mu * f * R, rel=1e-9)
    # The optimum loads every contact equally: full normal force, full friction.
    normals = np.array([c.normal @ fc for c, fc in zip(W.contacts, res.forces)])
    assert np.allclose(normals, f, rtol=1e-7)
    assert np.allclose(np.linalg.norm(res.forces, axis=1), f * np.hypot(1, mu), rtol=1e-7)
    assert W.epsilon().epsilon > 0


def test_four_contacts_with_friction_along_a_normal():
    f, mu = 1.0, 0.3
    W = GraspWrenchSet.force_limited(ring(4, mu), f)
    for axis in [(1.0, 0.0, 0.0), (0.0, -1.0, 0.0)]:
        assert W.max_disturbance(axis).scale == pytest.approx(f * (1 + 2 * mu), rel=1e-9)


@pytest.mark.parametrize("mu", [0.0, 0.5])
@pytest.mark.parametrize("k", [4, 6, 8])
def test_one_side_removed_no_force_closure(k, mu):
    full = GraspWrenchSet.force_limited(ring(k, mu), 1.0, length=R)
    # Keep the contacts in the upper half (angles in (0, pi)): their normals all point down.
    angles = 2 * np.pi * np.arange(k) / k
    upper = [c for c, a in zip(ring(k, mu), angles) if 0 < a < np.pi]
    half = GraspWrenchSet.force_limited(upper, 1.0, reference=(0.0, 0.0), length=R)
    if mu > 0:
        assert full.epsilon().epsilon > 0.1
    assert half.epsilon().epsilon == 0.0
    # The object pushed down needs upward contact forces: none left.
    assert half.max_disturbance((0.0, -1.0, 0.0)).scale == 0.0
    assert half.max_disturbance((0.0, 1.0, 0.0)).scale > 0


def closed_form_epsilon(W, f):
    """The exact answer by another route: with each contact's force limited to f, ``W`` is the Minkowski
    sum over the contacts of ``f conv{0, w_c1, w_c2}`` (support h(u) = sum_c f max(0, u . w_c1, u . w_c2)),
    so its vertices are among the 3^k sums of one of 0, f w_c1, f w_c2 per contact: the hull of all of
    them, with no LP and no lazy refinement, and its nearest facet.  (An earlier reference sampled h over
    the sphere and polished the best samples with Nelder-Mead; on the kinks of h it stopped up to 2.2 %
    above the minimum, two contacts at one point, angles 3.97, 3.97, 2.15, 3.42 and mu 0.80.)"""
    import itertools

    from scipy.spatial import ConvexHull, QhullError

    per = [[np.zeros(3)] + [f * W.G[:, j] for j in np.flatnonzero(W.owner == c)] for c in range(len(W.contacts))]
    sums = np.array([np.sum(choice, axis=0) for choice in itertools.product(*per)])
    try:
        hull = ConvexHull(sums)
    except QhullError:
        return 0.0          # flat: no interior
    return max(float(np.min(-hull.equations[:, 3])), 0.0)


@settings(max_examples=6, deadline=None)
@given(st.lists(st.floats(0, 2 * np.pi), min_size=3, max_size=6), st.floats(0.1, 0.8))
@example(angles=[0.0, 3.0, 3.0, 1e-05], mu=0.75)
@example(angles=[3.971822082429291, 3.971822082429291, 2.147559587532021, 3.415974892809603], mu=0.7972988330830396)
@example(angles=[0.0, 3.0, 1.192092896e-07], mu=0.5)
def test_epsilon_matches_closed_form_support(angles, mu):
    f = 1.0
    W = GraspWrenchSet.force_limited(ring(len(angles), mu, angles), f, length=R)
    eps = W.epsilon()
    assert eps.converged
    # the first example: two contacts at one point give two facets 1e-6 apart in normal, which the
    # refinement once took for one and stopped 2.1e-6 (1.6e-6 relative) short.  The LPs' own
    # feasibility tolerance (1e-7) bounds the agreement: with two contacts 1e-7 rad apart (the third
    # example) the support values, and so epsilon, are 7e-8 off the exact hull's either way (up to
    # 2e-7 relative over 300 random cases with such near-duplicate pairs)
    assert eps.epsilon == pytest.approx(closed_form_epsilon(W, f), rel=1e-6, abs=1e-9)


@settings(max_examples=6, deadline=None)
@given(st.lists(st.floats(0, 2 * np.pi), min_size=2, max_size=7), st.floats(0.0, 0.8), st.floats(0.2, 5.0),
       st.floats(0, 2 * np.pi))
def test_epsilon_properties(angles, mu, scale, turn):
    cs = ring(len(angles), mu, angles)
    W = GraspWrenchSet.force_limited(cs, 1.0, length=R)
    eps = W.epsilon().epsilon
    # Positive homogeneity in the limits.
    assert GraspWrenchSet.force_limited(cs, scale, length=R).epsilon().epsilon == pytest.approx(scale * eps,
                                                                                               abs=1e-7)
    # Rotating every contact about the reference changes nothing.
    assert GraspWrenchSet.force_limited(ring(len(angles), mu, np.asarray(angles) + turn), 1.0,
                                        length=R).epsilon().epsilon == pytest.approx(eps, abs=1e-7)
    # A further contact can only help.
    more = GraspWrenchSet.force_limited(cs + ring(1, mu, [angles[0] + 1.0]), 1.0, length=R)
    assert more.epsilon().epsilon >= eps - 1e-7
    # Every direction resists at least the ball radius.
    for u in np.random.default_rng(0).normal(size=(5, 3)):
        u /= np.linalg.norm(u)
        assert W.max_disturbance((u[0], u[1], u[2] * R)).scale >= eps - 1e-7


def test_squeeze():
    # Equal frictionless contacts round a disc all balance at full load.
    assert GraspWrenchSet.force_limited(ring(5), 2.0).max_squeeze().scale == pytest.approx(2.0)
    # One side only: nothing to squeeze against.
    assert GraspWrenchSet.force_limited(ring(6)[:2], 2.0).max_squeeze().scale == 0.0


@pytest.mark.parametrize("tilt, friction, fits", [(0.1, 1.0, True), (0.1, 0.5, True), (0.2, 1.0, True),
                                                  (0.2, 0.5, False), (0.35, 1.0, False)])
def test_squeeze_within_a_fraction_of_the_friction_cone(tilt, friction, fits):
    """Two contacts across a body, one normal tilted by `tilt` (tangent over normal) from opposite: the
    squeeze needs that much friction at the tilted contact, and none at the other (mu = 0.3)."""
    cs = [Contact(1, (-R, 0.0), (1.0, 0.0), 0.3), Contact(1, (R, 0.0), (-1.0, tilt), 0.3)]
    sq = GraspWrenchSet.force_limited(cs, 2.0).max_squeeze(friction=friction)
    assert (sq.scale > 1e-6) == fits
    if not fits:
        assert not np.any(sq.forces) and not np.any(sq.torques)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.floats(0, 2 * np.pi), min_size=3, max_size=6), st.lists(st.floats(-0.3, 0.3), min_size=6,
       max_size=6), st.floats(0.1, 0.8), st.floats(0.05, 1.0))
def test_squeeze_forces_balance_and_stay_inside_the_narrowed_cones(angles, tilts, mu, friction):
    cs = [Contact(1, c.point, c.normal + t * np.array([-c.normal[1], c.normal[0]]), mu)
          for c, t in zip(ring(len(angles), mu, angles), tilts)]
    W = GraspWrenchSet.force_limited(cs, 1.0, length=R)
    sq = W.max_squeeze(friction=friction)
    assert sq.scale <= W.max_squeeze().scale + 1e-9   # a narrower cone can only squeeze less
    assert np.allclose(W.wrench(sq.forces), 0.0, atol=1e-8)
    for c, f in zip(cs, sq.forces):
        fn, ft = f @ c.normal, f @ np.array([-c.normal[1], c.normal[0]])
        assert fn >= sq.scale - 1e-8 and abs(ft) <= friction * mu * fn + 1e-8


# ---- the arm's torque limits ----

def test_arm_analytic_tip_force():
    arm = example_arm(2)       # two 0.1 m links along x, 2 N.m motors
    c = Contact(2, (0.2, 0.0), (0.0, 1.0))
    W = GraspWrenchSet.from_arm(arm, [0.0, 0.0], [c], reference=(0.2, 0.0))
    # Pushing up at the tip: base 0.2 F <= 2, elbow 0.1 F <= 2.
    assert W.max_disturbance((0.0, -1.0, 0.0)).scale == pytest.approx(10.0)
    W = GraspWrenchSet.from_arm(arm, [0.0, 0.0], [c], reference=(0.2, 0.0), torque_limit=[5.0, 0.5])
    assert W.max_disturbance((0.0, -1.0, 0.0)).scale == pytest.approx(5.0)


@pytest.fixture(scope="module")
def arm_case():
    """A curled 4-link arm with contacts of random normals (roughly inwards) on links 2-4."""
    arm = example_arm(4)
    q = np.array([0.3, 0.9, 1.0, 1.1])
    pts = arm.link_points(q)
    rng = np.random.default_rng(3)
    centre = pts[2:].mean(axis=0)
    contacts = []
    for k in (2, 3, 3, 4, 4):
        p = pts[k - 1] + rng.uniform(0.1, 0.9) * (pts[k] - pts[k - 1])
        n = centre - p + rng.normal(scale=0.01, size=2)
        contacts.append(Contact(k, p, n, mu=0.4))
    return arm, q, contacts, centre


def test_arm_torques_match_generalized_force(arm_case):
    arm, q, contacts, centre = arm_case
    W = GraspWrenchSet.from_arm(arm, q, contacts, reference=centre)
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1, W.G.shape[1])
    forces = (W.edge_forces @ a).reshape(-1, 2)
    # The link feels -f_c; the motors balance it: tau = -sum J^T(-f_c), one contact at a time.
    tau = np.zeros(arm.n)
    for c, fc in zip(contacts, forces):
        fext = np.zeros((arm.n, 4))
        fext[c.link - 1] = [*(-fc), *c.point]
        tau -= arm.generalized_force(q, fext)
    assert np.allclose(W.T @ a, tau, atol=1e-12)


def test_arm_lp_solution_is_feasible_and_beats_sampling(arm_case):
    arm, q, contacts, centre = arm_case
    W = GraspWrenchSet.from_arm(arm, q, contacts, reference=centre)
    lim = W.limits
    eps = W.epsilon()
    assert eps.converged and eps.epsilon > 0
    rng = np.random.default_rng(2)
    # Brute force: random cone forces scaled onto the torque limits are all inside W.
    a = rng.exponential(size=(4000, W.G.shape[1])) * (rng.uniform(size=(4000, W.G.shape[1])) < 0.6)
    tau = a @ W.T.T
    a *= np.min(lim / np.maximum(np.abs(tau), 1e-300), axis=1)[:, None]
    samples = a @ W.G.T
    for u in rng.normal(size=(20, 3)):
        u /= np.linalg.norm(u)
        h, _ = W.support(u)
        assert np.max(samples @ u) <= h + 1e-9
        assert h >= eps.epsilon - 1e-9
        d = W.max_disturbance((u[0], u[1], u[2] * W.length))
        assert d.scale >= eps.epsilon - 1e-7
        # The LP's forces: in their cones, within the torque limits, and they balance s * d.
        for c, fc in zip(contacts, d.forces):
            fn, ft = c.normal @ fc, c.normal[0] * fc[1] - c.normal[1] * fc[0]
            assert fn >= -1e-9 and abs(ft) <= c.mu * fn + 1e-9
        tau = sum(np.asarray(arm.point_jacobian(q, c.link, c.point)).T @ fc for c, fc in zip(contacts, d.forces))
        assert np.all(np.abs(tau) <= lim + 1e-7)
        assert np.allclose(W.wrench(d.forces), -d.scale * np.array([u[0], u[1], u[2] * W.length]), atol=1e-7)
    # The ball measure is the support in its own facet normal.
    assert W.support(eps.direction)[0] == pytest.approx(eps.epsilon, rel=1e-6)


def test_arm_epsilon_against_full_hull(arm_case):
    """Independent: the hull of support points in 200 directions, nearest facet distance."""
    from scipy.spatial import ConvexHull

    arm, q, contacts, centre = arm_case
    W = GraspWrenchSet.from_arm(arm, q, contacts, reference=centre)
    m = 200
    i = np.arange(m) + 0.5
    phi, z = np.pi * (1 + 5 ** 0.5) * i, 1 - 2 * i / m
    dirs = np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])
    pts = np.array([W.support(u)[1] for u in dirs])
    hull = ConvexHull(pts)
    inner = float(np.min(-hull.equations[:, 3]))  # equations are unit normals
    upper = min(W.support(u)[0] for u in dirs)
    eps = W.epsilon().epsilon
    assert inner - 1e-9 <= eps <= upper + 1e-9
    assert eps == pytest.approx(inner, rel=2e-2)
