"""How much of a notch the Octograsp's sweeps can reach (octocosim.studies.notch_reach)."""

import numpy as np
import pytest
from shapely import Polygon, box

from octocosim.grasp.planner import KinematicArm
from octocosim.studies.notch_reach import notch_reach

ARM = KinematicArm(np.full(4, 0.1), np.full(4, 0.025), np.full(4, 2.6))


def test_a_convex_shape_has_no_notch():
    r = notch_reach(ARM, box(0.1, 0.05, 0.2, 0.15), headings=4, along=(0.5,))
    assert r["notch_fraction"] == 0.0 and r["attempts"] == 0 and r["best_base"] is None


def test_an_open_l_notch_is_reached_by_some_attempt():
    # the L's notch is a square corner as wide as two capsule diameters: a last link swept about a
    # joint past its lip lies in it
    l_shape = Polygon([(0.15, 0.05), (0.25, 0.05), (0.25, 0.1), (0.2, 0.1), (0.2, 0.15), (0.15, 0.15)])
    r = notch_reach(ARM, l_shape, headings=8)
    assert r["notch_fraction"] == pytest.approx(1 / 6)
    assert r["best"] > 0.3
    assert r["best"] <= r["together"] <= 1.0


@pytest.mark.parametrize("width, most", [(0.03, 0.05), (0.08, 0.2)])
def test_a_slot_is_barely_reached(width, most):
    # a slot narrower than a capsule's diameter (0.05 m) cannot be entered; a wider one that is
    # deeper than it is wide is entered only near its mouth, since a sweep stops at the first contact
    u_shape = box(0.1, 0.05, 0.25, 0.2).difference(box(0.175 - width / 2, 0.1, 0.175 + width / 2, 0.21))
    r = notch_reach(ARM, u_shape, headings=8)
    assert r["attempts"] > 100
    assert r["together"] < most
