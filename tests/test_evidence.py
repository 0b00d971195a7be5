"""Evidence container (swept free space, contacts) and contact localisation from joint torques."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from synthetic_evidence import SHAPES, make_evidence

from octocosim.grasp.evidence import Evidence
from octocosim.grasp.localisation import localise_contact
from octocosim.physics.arm import load_arm
from reference import STALE_TORQUE_CONTACTS


@pytest.fixture(scope="module")
def arms(models_dir):
    return {n: load_arm(models_dir / f"arm_{n}link.yaml").compile() for n in (4, 30)}


# -- free space ---------------------------------------------------------------

def test_free_space_is_the_union_of_shrunk_capsules():
    ev = Evidence(margin=0.001, simplify_tolerance=0.0)
    ev.add_configuration([[0, 0], [0.1, 0], [0.1, 0.1]], 0.01, t=0.0)
    r = 0.009  # radius less margin
    fine = shapely.union_all([shapely.LineString([[0, 0], [0.1, 0]]).buffer(r, quad_segs=64),
                              shapely.LineString([[0.1, 0], [0.1, 0.1]]).buffer(r, quad_segs=64)]).area
    got = ev.free_space().area
    assert got == pytest.approx(fine, rel=2e-3)  # the inscribed 8-segment arcs lose under 0.2 %
    assert got <= fine


def test_configurations_that_barely_move_are_skipped_and_attempts_kept_apart():
    ev = Evidence()
    chain = np.array([[0, 0], [0.04, 0], [0.08, 0]])
    assert ev.add_configuration(chain, 0.01, 0.0)
    assert not ev.add_configuration(chain + [0, 0.002], 0.01, 0.001)  # 2 mm < 0.25 r
    assert ev.add_configuration(chain + [0, 0.003], 0.01, 0.002)
    assert ev.add_configuration(chain + [0, 0.0001], 0.01, 0.003, force=True)
    assert (ev.n_offered, ev.n_kept) == (4, 3)
    assert ev.begin_attempt() == 1
    ev.add_configuration(chain + [0, 0.5], 0.01, 1.0)
    ev.add_contact([0.0, 0.52], link=1, t=1.0, uncertainty=1e-3)
    assert ev.attempts == [0, 1]
    assert ev.free_space(0).bounds[3] < 0.1 < ev.free_space(1).bounds[1]
    assert ev.free_space().area == pytest.approx(ev.free_space(0).area + ev.free_space(1).area)
    assert len(ev.contact_points(0)) == 0 and len(ev.contact_points(1)) == 1


def test_contact_normal_from_its_configuration():
    ev = Evidence()
    c = ev.add_contact([0.05, -0.01], link=1, t=0.0, uncertainty=1e-3, configuration=[[0, 0], [0.1, 0]])
    np.testing.assert_allclose(c.normal, [0, 1])  # from the object (below) towards the link


def test_per_link_radii_and_bad_input():
    ev = Evidence(margin=0.0)
    ev.add_configuration([[0, 0], [0.1, 0], [0.2, 0]], [0.02, 0.01], 0.0)
    f = ev.free_space()
    assert f.contains(shapely.Point(0.05, 0.019)) and not f.contains(shapely.Point(0.15, 0.015))
    with pytest.raises(ValueError):
        ev.add_configuration([[0, 0]], 0.01, 0.0)
    with pytest.raises(ValueError):
        Evidence(margin=0.02).add_configuration([[0, 0], [1, 0]], 0.01, 0.0)
    with pytest.raises(ValueError):
        ev.add_contact([0, 0], 1, 0.0, uncertainty=0.0)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_synthetic_free_space_never_overlaps_the_object(name):
    shape = SHAPES[name]()
    ev, truth = make_evidence(shape, 30, 30, np.random.default_rng(3))
    assert ev.free_space().intersection(shape).area == 0.0
    assert len(truth) == 30


def test_free_space_of_many_30_link_configurations(arms):
    """1000 configurations of the 30-link arm sweeping: a bounded, growing union."""
    arm = arms[30]
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.2, 0.2, 30)
    ev = Evidence()
    areas = []
    for i in range(1000):
        q = q + rng.normal(0, 0.002, 30)
        ev.add_configuration(arm.link_points(q), 0.01, i * 1e-3)
        if i % 250 == 249:
            areas.append(ev.free_space().area)
    assert np.all(np.diff(areas) >= 0)
    assert 0 < ev.n_kept <= 1000 and areas[-1] < 1.2 * 1.2 * 2 + 1


# -- contact localisation -------------------------------------------------------

def _contact(arm, q, k, s, side, fn, ft):
    """A single contact on link k at s, on the `side` (+1 left) surface, force fn (into the arm) and ft."""
    pts = arm.link_points(q)
    length = arm.spec.link_array("length")[k - 1]
    e = (pts[k] - pts[k - 1]) / length
    n = np.array([-e[1], e[0]])
    p = pts[k - 1] + s * e + side * arm.spec.link_array("radius")[k - 1] * n
    f = -side * fn * n + ft * e
    f_ext = np.zeros((arm.n, 4))
    f_ext[k - 1] = [*f, *p]
    return arm.generalized_force(q, f_ext), p


def _arc(arm, k, s):
    return float(np.concatenate([[0], np.cumsum(arm.spec.link_array("length"))])[k - 1] + s)


@pytest.mark.parametrize("n", [4, 30])
@pytest.mark.parametrize("friction", [0.0, 0.1])
def test_localise_contact_within_5_mm(arms, n, friction):
    """Torques of a known single contact plus 1e-3 N m noise: the point along the arm within 5 mm.

    Links from 3 on (from 2 without friction, which the friction prior then
    resolves exactly); forces 1-5 N; tangential force up to `friction` of
    the normal force.
    """
    arm = arms[n]
    rng = np.random.default_rng(10 * n + int(10 * friction))
    lengths = arm.spec.link_array("length")
    errors = []
    for _ in range(60):
        q = (rng.choice([-1, 1], n) * rng.uniform(0.2, 0.8, n)) if n < 10 else rng.uniform(-0.3, 0.3, n)
        k = int(rng.integers(3 if friction else 2, n + 1))
        s = rng.uniform(0.05, 0.95) * lengths[k - 1]
        fn = rng.uniform(1, 5)
        tau, _ = _contact(arm, q, k, s, rng.choice([-1, 1]), fn, rng.uniform(-friction, friction) * fn)
        loc = localise_contact(arm, q, tau + rng.normal(0, 1e-3, n), noise=1e-3)
        errors.append(abs(_arc(arm, loc.link, loc.s) - _arc(arm, k, s)))
        assert loc.determined
        link, s_est, point, force, residual = loc  # unpacks as documented
        assert (link, s_est, residual) == (loc.link, loc.s, loc.residual) and residual >= 0
        assert point.shape == force.shape == (2,)
    errors = np.array(errors)
    assert np.quantile(errors, 0.95) < 5e-3
    assert errors.max() < 8e-3


def test_localise_contact_link_one_is_unobservable_and_flagged(arms):
    arm = arms[4]
    q = np.array([0.4, 0.3, -0.2, 0.5])
    tau, _ = _contact(arm, q, 1, 0.07, 1, 2.0, 0.0)
    loc = localise_contact(arm, q, tau)
    assert loc.link == 1 and not loc.determined
    assert loc.s == pytest.approx(0.05) and loc.s_std == pytest.approx(0.1 / np.sqrt(12))
    assert localise_contact(arm, q, tau, s_prior=0.07).point == pytest.approx(_contact(arm, q, 1, 0.07, 1, 2, 0)[1])


def test_localise_contact_no_torque_and_hint(arms):
    arm = arms[4]
    q = np.array([0.4, 0.3, -0.2, 0.5])
    assert localise_contact(arm, q, np.full(4, 1e-4), noise=1e-3) is None
    tau, p = _contact(arm, q, 3, 0.03, -1, 2.0, 0.0)
    loc = localise_contact(arm, q, tau, link_hint=3)
    assert loc.link == 3 and np.hypot(*(loc.point - p)) < 1e-6
    assert loc.force @ (arm.link_points(q)[3] - arm.link_points(q)[2]) == pytest.approx(0, abs=1e-6)


def test_localised_contacts_feed_the_evidence(arms):
    """A known contact localised from torques lands within its uncertainty of where it was."""
    arm = arms[30]
    rng = np.random.default_rng(5)
    ev = Evidence()
    q = np.zeros(30)
    tau, p = _contact(arm, q, 15, 0.02, 1, 2.0, 0.1)  # on the upper side of the straight arm
    loc = localise_contact(arm, q, tau + rng.normal(0, 1e-3, 30))
    ev.add_configuration(arm.link_points(q), 0.01, 0.0)
    c = ev.add_contact(loc.point, loc.link, 0.0, uncertainty=ev.margin + 3 * loc.s_std + 1e-4,
                       configuration=arm.link_points(q))
    assert np.hypot(*(c.point - p)) <= c.uncertainty
    np.testing.assert_allclose(c.normal, [0, -1], atol=1e-9)  # the object's outward normal points at the arm



@pytest.mark.parametrize("case", STALE_TORQUE_CONTACTS, ids=lambda c: c["run"])
def test_joints_from_the_sweeping_one_on_place_a_contact_the_whole_arm_misplaces(arms, case):
    """Recorded on the FMUs: fitted to every joint, the contact lands on the link before the true one,
    4-7 cm away; fitted from the sweeping joint on (`first_joint`), within 5 mm of the truth."""
    arm = arms[30]
    q, tau, truth = np.array(case["q"]), np.array(case["tau_ext"]), np.array(case["true_point"])
    whole = localise_contact(arm, q, tau, noise=1e-4, sweep=(case["joint"], 1.0))
    swept = localise_contact(arm, q, tau, noise=1e-4, sweep=(case["joint"], 1.0), first_joint=case["joint"])
    assert whole.link != case["true_link"] and np.hypot(*(whole.point - truth)) > 0.04
    assert swept.link == case["true_link"] and np.hypot(*(swept.point - truth)) < 5e-3
    assert swept.first_joint >= case["joint"]
    # nothing over the noise from the last joint on: nothing to place on the links it moves
    quiet = tau.copy()
    quiet[-1] = 0.0
    assert localise_contact(arm, q, quiet, noise=1e-4, sweep=(30, 1.0), first_joint=30) is None


@pytest.mark.parametrize("n, expected", [(4, "all"), (30, "swept")])
def test_which_joints_place_a_contact_is_derived_from_the_chain(models_dir, n, expected):
    """hull.localise_from: auto is `swept` beyond six links, where a wrap holds earlier contacts."""
    from octocosim.files.scenario import Scenario
    from octocosim.run.defaults import resolve_defaults

    arm = load_arm(models_dir / f"arm_{n}link.yaml")
    sc = Scenario(name="derived", arm=str(models_dir / f"arm_{n}link.yaml"),
                  object=str(models_dir / "square_200g.yaml"), base_pose=[0, 0, 0], object_pose=[0.2, 0.1, 0])
    resolved, derived = resolve_defaults(sc, arm)
    assert resolved.hull.localise_from == derived["hull.localise_from"] == expected
    pinned, derived = resolve_defaults(sc.with_changes(**{"hull.localise_from": "all"}), arm)
    assert pinned.hull.localise_from == "all" and "hull.localise_from" not in derived


@pytest.mark.parametrize("n, pinned, share, per_sweep", [
    (4, {}, 0.5, 10.0),                                  # the paper's pace: 10 s a sweep
    (30, {}, 0.25, 20.0),                                # a long chain sweeps at half that pace
    (30, {"sequence.tip_speed": "none"}, None, 10.0),    # no pace limit: no slower sweeps
])
def test_the_derived_pace_and_the_time_limit_that_follows_it(models_dir, n, pinned, share, per_sweep):
    """sequence.tip_speed auto is a quarter of a link radius per base-joint time constant beyond six
    links (half up to six), and simulation.max_time auto allows 10 s a sweep at half a radius, more
    at a slower pace, so that a long chain's default run is not cut short."""
    from octocosim.controller.impedance import impedance_gains
    from octocosim.files.scenario import Scenario
    from octocosim.run.defaults import resolve_defaults

    arm = load_arm(models_dir / f"arm_{n}link.yaml")
    sc = Scenario(name="derived", arm=str(models_dir / f"arm_{n}link.yaml"),
                  object=str(models_dir / "square_200g.yaml"), base_pose=[0, 0, 0], object_pose=[0.2, 0.1, 0])
    resolved, derived = resolve_defaults(sc.with_changes(**pinned) if pinned else sc, arm)
    gains = impedance_gains(arm, derived["controller.tip_stiffness"],
                            damping_inertia=derived["controller.damping_inertia"])
    w1 = np.sqrt(gains.stiffness[0] / arm.mass_matrix(np.zeros(n))[0, 0])
    r = float(np.max(arm.spec.link_array("radius")))
    if share is not None:
        assert derived["sequence.tip_speed"] == pytest.approx(share * r * w1, rel=1e-3)
    sweeps = resolved.sequence.positions * resolved.sequence.attempts_per_position * n
    assert resolved.simulation.max_time == pytest.approx(300.0 + per_sweep * sweeps, rel=1e-3)
