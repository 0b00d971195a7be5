"""The base-pose planner looking into a concavity (issue 17): kinematic, on synthetic evidence."""

from __future__ import annotations

import numpy as np
import shapely
from synthetic_evidence import l_shape, perfect_evidence, pose_transform

from octocosim.grasp.planner import DistanceField, KinematicArm, kinematic_attempt, plan_base_pose
from octocosim.grasp.touch_model import touch_model

#: The 30-link arm of models/arm_30link.yaml: 0.04 m links, 0.01 m capsules, sweeps to 2.6 rad.
ARM30 = KinematicArm(np.full(30, 0.04), np.full(30, 0.01), np.full(30, 2.6))


def _bridged_l():
    """The L of scenarios/l_shape_30link.yaml touched along its whole outline but not inside its notch."""
    truth = pose_transform(l_shape(), (0.54, 0.23, 0.35))
    notch = truth.convex_hull.difference(truth)
    ev, _ = perfect_evidence(truth, 0.01, np.random.default_rng(4), skip=notch.buffer(0.004))
    return truth, notch, touch_model(ev, extent=0.01, convex=False)


def test_the_plan_for_a_bridged_notch_sweeps_into_it_on_the_true_shape():
    """The model bridges the notch; the plan aims the last links at the bridge, and played against
    the true L they sweep into the notch, where the plain plan's links do not."""
    truth, notch, touch = _bridged_l()
    assert touch.polygon.intersection(notch).area > 0.9 * notch.area   # the model bridges it
    field = DistanceField(truth, margin=0.03, resolution=0.001)

    def reaches_in(base):
        """How much of the notch the links' capsules cover at the attempt's stops, at most."""
        q, stops = kinematic_attempt(ARM30, field, base)
        chains = [ARM30.chains(base, qs[None, :])[0] for _, qs in stops] + [ARM30.chains(base, q[None, :])[0]]
        return max(shapely.LineString(c).buffer(0.01).intersection(notch).area for c in chains) / notch.area

    probe = plan_base_pose(touch, ARM30, 1, 0.7, 0.04, known=0.01)
    plain = plan_base_pose(touch, ARM30, 1, 0.7, 0.04)
    assert probe is not None and plain is not None
    print(reaches_in(probe.base), reaches_in(plain.base))
    assert reaches_in(probe.base) > 0.1
    assert reaches_in(plain.base) < 0.02
