"""The evidence model (grasp/touch_model.py): properties on random convex objects (hypothesis), and examples."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box

from octocosim.grasp.evidence import Evidence
from octocosim.grasp.metrics import area_error
from octocosim.grasp.touch_model import touch_model


def _convex(seed: int, size: float = 0.05) -> Polygon:
    """A random convex polygon about the origin: the hull of 6-12 random points in a disk."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(6, 13))
    ang = rng.uniform(0, 2 * np.pi, k)
    rad = size * np.sqrt(rng.uniform(0.3, 1.0, k))
    hull = shapely.convex_hull(shapely.multipoints(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])))
    return hull if hull.geom_type == "Polygon" and hull.area > 1e-4 else box(-size / 2, -size / 2, size / 2, size / 2)


def _outward_normal(poly: Polygon, p: np.ndarray) -> np.ndarray:
    """The outward normal of the edge of `poly` nearest `p`."""
    c = np.asarray(poly.exterior.coords)
    best, n = np.inf, None
    for a, b in zip(c[:-1], c[1:]):
        d = LineString([a, b]).distance(shapely.Point(p))
        if d < best:
            e = (b - a) / np.hypot(*(b - a))
            best, n = d, np.array([e[1], -e[0]])   # exterior is counter-clockwise: right of the edge is out
    if shapely.Point(p + 1e-4 * n).within(poly):
        n = -n
    return n


def _evidence(obj: Polygon, seed: int, n_contacts: int, n_free: int, radius: float = 0.01):
    """Exact contacts on `obj`'s boundary with their normals, and capsules that do not touch it."""
    rng = np.random.default_rng(seed)
    ev = Evidence(margin=0.0)
    ring = obj.exterior
    for u in rng.uniform(0, 1, n_contacts):
        p = np.asarray(ring.interpolate(u, normalized=True).coords[0])
        ev.add_contact(p, link=2, t=0.0, uncertainty=1e-4, normal=_outward_normal(obj, p))
    added = 0
    while added < n_free:
        a = rng.uniform(-0.12, 0.12, 2)
        b = a + rng.uniform(-0.08, 0.08, 2)
        if LineString([a, b]).distance(obj) > radius + 1e-4:
            ev.add_configuration([a, b], radius, t=float(added))
            added += 1
    return ev


def _free_capsule(obj: Polygon, rng, radius: float = 0.01):
    while True:
        a = rng.uniform(-0.12, 0.12, 2)
        b = a + rng.uniform(-0.08, 0.08, 2)
        if LineString([a, b]).distance(obj) > radius + 1e-4:
            return [a, b]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), n_contacts=st.integers(3, 25), n_free=st.integers(0, 12),
       extent=st.sampled_from([0.0, 0.01, 0.03]))
def test_a_configuration_in_free_space_never_increases_the_area_error(seed, n_contacts, n_free, extent):
    obj = _convex(seed)
    ev = _evidence(obj, seed, n_contacts, n_free)
    before = area_error(touch_model(ev, extent=extent).polygon, obj)
    ev.add_configuration(_free_capsule(obj, np.random.default_rng(seed + 1)), 0.01, t=99.0, force=True)
    after = area_error(touch_model(ev, extent=extent).polygon, obj)
    assert after <= before + 1e-6


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), n_contacts=st.integers(1, 25), n_free=st.integers(1, 12),
       convex=st.booleans())
def test_the_model_never_overlaps_the_swept_free_space(seed, n_contacts, n_free, convex):
    obj = _convex(seed)
    ev = _evidence(obj, seed, n_contacts, n_free)
    m = touch_model(ev, extent=0.03, convex=convex)
    assert m.polygon.intersection(ev.free_space()).area <= 1e-10
    assert m.lower.intersection(ev.free_space()).area <= 1e-10     # nor do its lower bound
    assert m.tight.intersection(ev.free_space()).area <= 1e-10     # and its tight form,
    assert m.tight.difference(m.polygon).area <= 1e-10             # which lies inside the model


def _noisy_contacts_lie_on_the_boundary(seed, n_contacts, noise):
    """Contacts moved off the boundary by up to their declared uncertainty still lie on the model's boundary.

    A contact whose half-plane another contact's noise cuts into may be off it by the
    consistency slack (``tolerance``) plus the two uncertainties: the bound asserted.  Slivers
    and sharp tips included: there contacts on opposite faces, each moved by its noise past the
    other's half-plane, or a tip contact given its neighbour face's normal, once left no model
    between them (hypothesis, seed 160: a 5 mm sliver, noise 2 mm, contacts up to 24 mm off).
    """
    obj = _convex(seed)
    u = max(noise, 1e-4)
    rng = np.random.default_rng(seed + 7)
    ev = Evidence(margin=0.0)
    ring = obj.exterior
    for s in rng.uniform(0, 1, n_contacts):
        p = np.asarray(ring.interpolate(s, normalized=True).coords[0])
        shift = rng.normal(size=2)
        p_noisy = p + noise * rng.uniform() * shift / np.hypot(*shift)
        ev.add_contact(p_noisy, link=2, t=0.0, uncertainty=u, normal=_outward_normal(obj, p))
    m = touch_model(ev, extent=0.02, tolerance=2e-3)
    assert len(m.contacts) >= 1
    assert not m.polygon.is_empty
    d = shapely.distance(m.polygon.boundary, shapely.points(m.contacts))
    assert np.all(d <= m.uncertainty + 2e-3 + 2 * u + 1e-9)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), n_contacts=st.integers(3, 25), noise=st.sampled_from([0.0, 5e-4, 2e-3]))
def test_every_kept_contact_lies_on_the_model_boundary_within_its_uncertainty(seed, n_contacts, noise):
    _noisy_contacts_lie_on_the_boundary(seed, n_contacts, noise)


@pytest.mark.parametrize("seed, n_contacts, noise", [
    (160, 25, 2e-3),   # a 4 mm sliver: opposite faces' noisy half-planes cross; the model was 0.2 cm2, contacts 21 mm off
    (60, 8, 0.0),      # exact contacts, one at a sharp tip with the opposite face's normal: the model was empty
    (148, 3, 0.0),     # the same at another tip
])
def test_slivers_and_sharp_tips_keep_a_model_through_their_contacts(seed, n_contacts, noise):
    _noisy_contacts_lie_on_the_boundary(seed, n_contacts, noise)


def test_exact_contacts_on_every_face_recover_a_polygon_and_the_drops_say_why():
    obj = Polygon([(0, 0), (0.1, 0), (0.12, 0.06), (0.05, 0.1), (-0.02, 0.05)])
    ev = Evidence(margin=0.0)
    c = np.asarray(obj.exterior.coords)
    for a, b in zip(c[:-1], c[1:]):
        for t in (0.3, 0.7):
            p = a + t * (b - a)
            ev.add_contact(p, link=3, t=0.0, uncertainty=1e-4, normal=_outward_normal(obj, p))
    m = touch_model(ev, extent=0.05)
    assert area_error(m.polygon, obj) < 0.1     # the tangent lines of the faces meet at its corners
    assert m.dropped == []
    # a contact inside swept free space is dropped, with its reason; the model is unchanged
    ev.add_configuration([[0.3, 0.3], [0.4, 0.3]], 0.02, t=1.0)
    ev.add_contact([0.35, 0.3], link=3, t=1.0, uncertainty=1e-4, normal=[0, 1])
    m2 = touch_model(ev, extent=0.05)
    assert m2.dropped == [(len(ev.contacts) - 1, "inside the swept free space")]
    assert m2.polygon.symmetric_difference(m.polygon).area < 1e-9
    # a contact outside the object whose half-plane cuts off the others is dropped
    ev.add_contact([0.05, 0.05], link=3, t=1.0, uncertainty=1e-4, normal=[1, 0])
    m3 = touch_model(ev, extent=0.05)
    assert (len(ev.contacts) - 1, "its half-plane cuts off other contacts") in m3.dropped
    assert area_error(m3.polygon, obj) < 0.1


def test_uncertain_contacts_give_only_their_half_plane_and_upper_reaches_further():
    ev = Evidence(margin=0.0)
    for p, n in [((0.05, 0.0), (0, -1)), ((0.1, 0.05), (1, 0)), ((0.05, 0.1), (0, 1))]:
        ev.add_contact(p, link=2, t=0.0, uncertainty=1e-4, normal=n)
    # far off along its link, but its side (the tangent line x = 0) is right
    ev.add_contact((0.0, 0.4), link=2, t=0.0, uncertainty=0.05, normal=(-1, 0))
    sure_only = touch_model(ev, extent=0.2, point_uncertainty=0.01)
    everything = touch_model(ev, extent=0.2)
    assert sure_only.polygon.bounds[3] <= 0.1 + 1e-9 and sure_only.polygon.bounds[0] >= -1e-9
    # used as a point it contradicts the top face's contact and is dropped, and its side with it
    assert [i for i, _ in everything.dropped] == [3] and sure_only.dropped == []
    assert everything.polygon.bounds[0] < -0.1
    assert sure_only.polygon.difference(sure_only.upper).area < 1e-12   # upper holds the model
    assert touch_model(ev, extent=0.01, point_uncertainty=0.01).area < sure_only.area


def test_uncertain_contacts_that_agree_are_points_of_the_model():
    """A square's top-right corner touched three times, each localisation 8 mm uncertain along its
    link (two links meet there): one alone gives only its half-plane; three within the point
    uncertainty of each other place the corner, and the model reaches it."""
    obj = shapely.box(0.0, 0.0, 0.1, 0.1)
    ev = Evidence(margin=0.0)
    for p, n in [((0.05, 0.0), (0, -1)), ((0.0, 0.05), (-1, 0)), ((0.0, 0.0), (-1, -1)), ((0.1, 0.0), (1, -1)),
                 ((0.0, 0.1), (-1, 1))]:
        ev.add_contact(p, link=2, t=0.0, uncertainty=1e-4, normal=n)
    corner = [(0.1, 0.1), (0.0985, 0.1), (0.1, 0.0988)]
    ev.add_contact(corner[0], link=5, t=1.0, uncertainty=0.008, normal=(1, 1))
    alone = touch_model(ev, extent=0.005, point_uncertainty=0.005, corroborate=2)
    for p in corner[1:]:
        ev.add_contact(p, link=5, t=1.0, uncertainty=0.008, normal=(1, 1))
    agreed = touch_model(ev, extent=0.005, point_uncertainty=0.005, corroborate=2)
    unheard = touch_model(ev, extent=0.005, point_uncertainty=0.005)
    assert alone.polygon.distance(shapely.Point(0.1, 0.1)) > 0.03       # the corner cut off
    assert unheard.polygon.distance(shapely.Point(0.1, 0.1)) > 0.03
    assert agreed.polygon.distance(shapely.Point(0.1, 0.1)) < 2e-3   # (cut only by their own tangents)
    assert area_error(agreed.polygon, obj) < 0.25 * area_error(unheard.polygon, obj)   # 9.4 against 43.4 %


@pytest.mark.parametrize("convex", [True, False])
def test_no_contacts_no_model(convex):
    ev = Evidence()
    ev.add_configuration([[0, 0], [0.1, 0]], 0.01, 0.0)
    m = touch_model(ev, convex=convex)
    assert m.polygon.is_empty and len(m.boundary) == 0


def test_the_tight_model_stops_at_the_contacts_hull_where_the_model_reaches_beyond():
    """A square touched on three faces: the model reaches `extent` past the untouched top, the tight one not."""
    ev = Evidence(margin=0.0)
    pts = [((-0.02, -0.05), (0, -1)), ((0.02, -0.05), (0, -1)), ((0.05, -0.03), (1, 0)), ((0.05, 0.03), (1, 0)),
           ((-0.05, -0.03), (-1, 0)), ((-0.05, 0.03), (-1, 0))]
    for p, n in pts:
        ev.add_contact(p, link=2, t=0.0, uncertainty=1e-4, normal=n)
    m = touch_model(ev, extent=0.02)
    hull = shapely.convex_hull(shapely.multipoints([p for p, _ in pts]))
    assert m.tight.symmetric_difference(hull).area <= 1e-9
    # the model fills the cut bottom corners (the faces' half-planes bound them) and reaches the
    # extent, 0.02 m, above the top contacts at y = 0.03: the whole 0.1 m square
    assert m.polygon.area == pytest.approx(0.01, rel=1e-6)
    assert m.tight.area == pytest.approx(0.1 * 0.08 - 2 * 0.5 * 0.03 * 0.02, rel=1e-9)


def test_a_point_outside_one_wrong_half_plane_stays_and_the_half_plane_goes():
    # A 0.1 m square: a certain corner contact, and a contact on the top face whose normal is
    # 0.15 rad off (a link that met the face near its end), so its half-plane cuts the corner by
    # 12 mm.  The two are in one conflict each; the cutting one must go, not the corner, or the
    # model loses the corner.
    ev = Evidence(margin=0.0)
    for p, n, u in [((0.05, 0.0), (0, -1), 1e-3), ((0.1, 0.05), (1, 0), 1e-3), ((0.0, 0.05), (-1, 0), 1e-3),
                    ((0.1, 0.1), (np.sqrt(0.5), np.sqrt(0.5)), 3e-3),
                    ((0.02, 0.1), (np.sin(0.15), np.cos(0.15)), 2e-3)]:
        ev.add_contact(p, link=2, t=0.0, uncertainty=u, normal=n)
    m = touch_model(ev, extent=0.01, point_uncertainty=5e-3)
    assert m.dropped == [(4, "its half-plane cuts off other contacts")]
    assert m.polygon.buffer(1e-9).contains(shapely.Point(0.1, 0.1))
