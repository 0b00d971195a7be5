"""The ``grasp`` section of a scenario file: plan, close, squeeze, push until the object slips.

Its own module beside :mod:`octocosim.files.scenario`, which includes it as
``Scenario.grasp`` (and re-exports :class:`GraspConfig`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import Field, NonNegativeFloat, PositiveFloat

from .validation import StrictModel as _Strict

__all__ = ["GraspConfig"]


_Angle = Annotated[float, Field(ge=-10.0, le=10.0)]


class GraspConfig(_Strict):
    """The grasp after the exploration (``octocosim grasp``): plan, close, squeeze, push until it slips.

    See :mod:`octocosim.run.grasp_run`; the defaults are derived from the
    arm (approach time from ``sequence.torque_budget``, squeeze depth from
    the link radius, disturbance rate from the base motor's torque limit).
    """

    directions: list[_Angle] = Field(
        [0.0, math.pi / 2, math.pi, 3 * math.pi / 2], min_length=1, max_length=64,
        description="directions of the disturbance force on the object's centroid, world frame, rad")
    squeeze: Annotated[float, Field(ge=0.0, le=0.05)] = Field(
        0.0, description="plan the reference wrap on the model shrunk by this depth, so that every planned link "
                         "presses on the object by its spring, m (0: the preload alone squeezes)")
    clearance: Union[Annotated[float, Field(ge=0.0, le=0.2)], Literal["auto"]] = Field(
        "auto", description="the pre-grasp is the wrap planned on the model grown by this clearance, m (0: no "
                            "pre-grasp; auto: one link radius)")
    approach_time: Union[Annotated[float, Field(gt=0.0, le=100.0)], Literal["auto"]] = Field(
        "auto", description="duration of the move to the pre-grasp, s (auto: the shortest within "
                            "sequence.torque_budget with no joint faster than 0.5 rad/s)")
    close_time: Union[Annotated[float, Field(gt=0.0, le=100.0)], Literal["auto"]] = Field(
        "auto", description="duration of the move from the pre-grasp to the grasp, s (auto: the links close "
                            "their clearance and squeeze at 1 cm/s)")
    preload: float = Field(0.3, ge=0.0, le=0.9, description="internal squeeze ramped in while settling, as the "
                           "fraction of the largest one the torque limits allow on the planned contacts")
    preload_friction: float = Field(
        0.5, gt=0.0, le=1.0, description="the preload's internal forces use at most this fraction of each planned "
                                         "contact's friction cone (no preload where none fits): a squeeze at the "
                                         "cone's edge slides the object by itself")
    stop_force: NonNegativeFloat = Field(
        0.0, le=100.0, description="the close stops a joint, those nearer the base and the next one where they are, "
                                   "once its estimated external torque passes this force times the joint's distance "
                                   "to the shape planned on, N (0: it never stops, and the links yield by their "
                                   "springs; off by default: measured, it let most model grasps hold less)")
    settle_time: PositiveFloat = Field(1.0, le=100.0, description="hold of the grasp before the disturbance, s")
    hold_frequency: PositiveFloat = Field(25.0, le=200.0, description="natural frequency of every joint's "
                                          "impedance while grasping, rad/s")
    hold_rate: NonNegativeFloat = Field(30.0, le=1000.0, description="rate of the reference's integral of the "
                                        "joint error while holding, 1/s (0: springs alone)")
    hold_internal: NonNegativeFloat = Field(
        0.1, le=1.0, description="the hold integrates the joint error that a rigid motion of the held object explains at "
                         "hold_rate, the rest at this fraction of it (1: every joint's error alike, which winds up "
                         "through a closed wrap)")
    ramp_time: PositiveFloat = Field(8.0, le=1000.0, description="time the disturbance takes to reach the "
                                     "force the base motor alone could hold at the object, s (slow enough to be "
                                     "quasi-static, as the predicted hold is)")
    slip_distance: PositiveFloat = Field(0.005, le=0.1, description="object motion that ends the test, m")
    slip_turn: PositiveFloat = Field(0.05, le=1.0, description="object rotation that ends the test, rad")
    coupling: Literal["model-exchange", "gauss-seidel", "jacobi"] = Field(
        "model-exchange", description="how the FMUs are coupled during the grasp (model exchange: one solver "
                                      "for both; a fixed-step master chatters on a sustained stiff contact)")
    integrator: Literal["rosenbrock", "dopri5"] = Field(
        "rosenbrock", description="model-exchange solver during the grasp: Rosenbrock-W on the stiff states "
                                  "(a wrapped arm's friction holds Dormand-Prince to steps of tens of microseconds)")
