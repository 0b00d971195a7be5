"""Shape from touch evidence (carve_model) and joint shape and motion estimation (estimate_motion)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely import box
from shapely.affinity import translate
from synthetic_evidence import SHAPES, accumulating_pushes, free_chain, make_evidence, perfect_evidence, u_shape

from octocosim.grasp.evidence import Evidence
from octocosim.grasp.metrics import area_error
from octocosim.grasp.shape_model import carve_model, estimate_motion

R = 0.01  # link radius of the 30-link arm
NOTCH = box(0.045, 0.04, 0.095, 0.12)  # u_shape()'s notch

evidence_cases = st.tuples(st.sampled_from(sorted(SHAPES)), st.integers(0, 10_000), st.integers(3, 40),
                           st.integers(0, 20))
prop = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _evidence(case):
    name, seed, n_contacts, n_free = case
    shape = SHAPES[name]()
    rng = np.random.default_rng(seed)
    ev, _ = make_evidence(shape, n_contacts, n_free, rng, n_links=4)
    return shape, ev, rng


def _error(model, shape):
    return 100.0 if model.polygon.is_empty else area_error(model.polygon, shape)


# -- the three properties ------------------------------------------------------

@prop
@given(evidence_cases, st.integers(1, 4))
def test_free_configurations_never_increase_the_area_error(case, n_added):
    shape, ev, rng = _evidence(case)
    before = _error(carve_model(ev), shape)
    region = shape.buffer(0.06).difference(shape.buffer(R))
    for i in range(n_added):
        chain = free_chain(shape, rng, R, 0.04, 4, region)
        if chain is not None:
            ev.add_configuration(chain, R, 100.0 + i, force=True)
    after = _error(carve_model(ev), shape)
    assert after <= before + 1e-9


@prop
@given(evidence_cases)
def test_model_never_overlaps_the_swept_free_space(case):
    shape, ev, _ = _evidence(case)
    model = carve_model(ev)
    assert model.polygon.intersection(ev.free_space()).area <= 1e-12
    assert model.area <= shape.convex_hull.buffer(1e-3).area  # bounded by the evidence


@prop
@given(evidence_cases)
def test_every_contact_lies_on_the_boundary_within_its_uncertainty(case):
    """Each contact's own (pressed-in) capsule is free space within `margin` of it, so the
    model's boundary passes within margin + noise = the contact's uncertainty (plus the
    free space's simplification tolerance)."""
    _, ev, _ = _evidence(case)
    model = carve_model(ev)
    d = shapely.distance(model.polygon.boundary, shapely.points(model.contacts))
    assert np.all(d <= model.contact_uncertainty + ev.simplify_tolerance + 1e-9)


# -- accuracy --------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(SHAPES))
def test_shape_error_falls_with_the_number_of_contacts(name):
    shape = SHAPES[name]()
    errors = []
    for n in (10, 40, 160):
        errs = [_error(carve_model(make_evidence(shape, n, n // 2, np.random.default_rng(s))[0]), shape)
                for s in range(2)]
        errors.append(np.mean(errs))
    assert np.all(np.diff(errors) < 0), errors
    # concave shapes keep a floor: the margin-wide strip and r-fillets in their notches
    assert errors[-1] < (2.0 if name in ("l_shape", "u_shape") else 1.0), errors


def _sweep_open_space(ev, shape, rng, n=300):
    """Free chains wherever the arm fits near the object (inside its convex hull too)."""
    region = shape.convex_hull.buffer(0.015).difference(shape.buffer(R))
    for i in range(n):
        chain = free_chain(shape, rng, R, 0.03, 3, region)
        if chain is not None:
            ev.add_configuration(chain, R, 1000.0 + i, force=True)


@pytest.mark.parametrize("name", ["l_shape", "u_shape"])
def test_concave_polygon_with_perfect_evidence_within_1_percent(name):
    """Noise-free contacts every 2.5 mm along the whole boundary, each with its touching capsule chain
    (no detection delay, so a 0.1 mm margin), and the open space swept: what is left are the
    fillets of radius r in the concave corners that no capsule reaches."""
    shape = SHAPES[name]()
    rng = np.random.default_rng(0)
    ev, _ = perfect_evidence(shape, 0.0025, rng, margin=1e-4)
    _sweep_open_space(ev, shape, rng)
    assert area_error(carve_model(ev).polygon, shape) < 1.0


def test_notch_without_contacts_is_not_bridged_when_free_space_shows_it_empty():
    shape = u_shape()
    rng = np.random.default_rng(0)
    ev, contacts = perfect_evidence(shape, 0.005, rng, skip=NOTCH.buffer(1e-4))
    assert not NOTCH.buffer(-1e-4).intersects(shapely.multipoints(contacts))
    bridged = carve_model(ev)
    assert bridged.polygon.intersection(NOTCH).area == pytest.approx(NOTCH.area)  # nothing says it is empty
    lo, hi = 0.045 + R + 2e-4, 0.095 - R - 2e-4  # the arm probes the notch without touching it
    for x in np.linspace(lo, hi, 5):
        ev.add_configuration([[x, 0.17], [x, 0.04 + R + 2e-4]], R, 1.0, force=True)
    for y in np.linspace(0.04 + R + 2e-4, 0.13, 9):
        ev.add_configuration([[lo, y], [hi, y]], R, 2.0, force=True)
    model = carve_model(ev)
    assert model.polygon.intersection(NOTCH).area < 0.06 * NOTCH.area
    assert area_error(model.polygon, shape) < 2.0
    assert area_error(bridged.polygon, shape) > 30.0


def test_sparse_contacts_give_small_bounded_models():
    ev = Evidence(margin=0.0)
    assert carve_model(ev).polygon.is_empty
    ev.add_contact([0.0, 0.0], 1, 0.0, uncertainty=0.002)
    one = carve_model(ev)
    assert one.area == pytest.approx(np.pi * 0.002 ** 2, rel=0.01)
    ev.add_contact([0.05, 0.0], 1, 0.0, uncertainty=0.002)
    two = carve_model(ev)
    assert two.area == pytest.approx(0.05 * 0.004 + np.pi * 0.002 ** 2, rel=0.01)
    ev.add_configuration([[0.025, -0.1], [0.025, 0.1]], 0.01, 1.0)  # free space only removes
    assert carve_model(ev).area == pytest.approx(two.area - 0.02 * 0.004, rel=0.01)
    assert carve_model(ev).polygon.geom_type == "MultiPolygon"


def test_boundary_uncertainty_grows_away_from_contacts():
    ev, _ = make_evidence(SHAPES["square"](), 12, 0, np.random.default_rng(1))
    model = carve_model(ev)
    near = shapely.distance(shapely.multipoints(model.contacts), shapely.points(model.boundary))
    np.testing.assert_array_less(near - 1e-12, model.uncertainty)
    assert model.uncertainty.min() == pytest.approx(model.contact_uncertainty.min(), abs=1e-9)


# -- motion --------------------------------------------------------------------------

def _place(p, pose):
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.array([c * p[0] - s * p[1] + pose[0], s * p[0] + c * p[1] + pose[1]])


def _motion_case(name, seed, n_contacts, attempts=4):
    shape = translate(SHAPES[name](), 0.6, 0.3)  # where the arms' objects are
    rng = np.random.default_rng(seed)
    truth = accumulating_pushes(shape, rng, attempts)
    ev, _ = make_evidence(shape, n_contacts, n_contacts // 2, rng, poses=truth, corner_fraction=0.3,
                          normal_noise=0.03)
    est = estimate_motion(ev)
    centroid = np.array(shape.centroid.coords[0])
    position = [np.hypot(*(_place(centroid, p) - _place(centroid, t))) for p, t in zip(est.poses, truth)]
    return shape, ev, est, np.array(position), np.abs(est.poses[:, 2] - truth[:, 2])


@pytest.mark.parametrize("name", ["square", "triangle", "pentagon", "l_shape", "u_shape"])
def test_motion_within_the_goal(name):
    """4 attempts, 30 contacts each (30 % of them links resting on corners; 0.3 mm noise, up to
    0.5 mm pressed in, normals 0.03 rad off), pushed a few mm and up to 0.1 rad in all."""
    shape, ev, est, position, heading = _motion_case(name, 1, 120)
    assert position.max() < 1e-3 and heading.max() < 0.01
    static = carve_model(ev)  # the same evidence taken as if the object never moved
    assert area_error(est.model.polygon, shape) < min(3.0, area_error(static.polygon, shape) / 3)


@pytest.mark.parametrize("name", ["square"])   # the option is off by default: one shape, to keep the suite short
def test_an_object_that_never_moved_is_left_where_it_was(name):
    """No motion at all, 4 attempts of 30 noisy contacts: the fitted moves are the noise's, and the
    test of each move (significance 0.01) keeps every attempt at the first one's pose, so the shape
    is the static carve's.  Without it (the default) the noise moves the object."""
    shape = translate(SHAPES[name](), 0.6, 0.3)
    rng = np.random.default_rng(11)
    ev, _ = make_evidence(shape, 120, 60, rng, poses=np.zeros((4, 3)), corner_fraction=0.3, normal_noise=0.03)
    est = estimate_motion(ev, significance=0.01)
    assert np.all(est.poses == 0.0)
    assert area_error(est.model.polygon, shape) == pytest.approx(area_error(carve_model(ev).polygon, shape))
    loose = estimate_motion(ev)
    assert np.abs(loose.poses).max() > 1e-5


@pytest.mark.parametrize("name", ["square"])
def test_the_test_of_each_move_keeps_real_pushes(name):
    """Pushes of up to 4 mm and 0.03 rad an attempt, as in the goal test: the tested estimate finds them."""
    shape, ev, est, position, heading = _motion_case(name, 1, 120)
    tested = estimate_motion(ev, significance=0.01)
    np.testing.assert_allclose(tested.poses, est.poses, atol=2e-4)


def test_circle_motion_position_only():
    """A circle's heading is unobservable (the prior holds it); its position is not."""
    shape, _, est, position, _ = _motion_case("circle", 2, 120)
    assert position.max() < 1e-3
    assert area_error(est.model.polygon, shape) < 3.0


def test_motion_shape_error_falls_with_the_number_of_contacts():
    errors = [area_error(_motion_case("pentagon", 3, n)[2].model.polygon, translate(SHAPES["pentagon"](), 0.6, 0.3))
              for n in (40, 120)]
    assert np.all(np.diff(errors) < 0), errors
