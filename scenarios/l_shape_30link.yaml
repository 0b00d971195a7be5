# The method's documented limit (paper Section 7: "concave objects cannot be accurately
# represented with these methods"): the many-link arm of the Section 6.1 simulation
# (models/arm_30link.yaml) explores a concave L (models/l_shape.yaml, 0.1 m outline, arms
# 0.05 m wide).  A link wrapped around the L rests on the notch's two outer corners and bridges
# it, so no contact lies inside the notch and the reconstruction bridges it too.  Bridged by a
# straight line, the notch adds the triangle cut off by its diagonal: an area error of
# 0.00125 / 0.0075 = 16.7 %, however many attempts are made.  (The inverse convex hull itself
# would follow a notch it had points in: it is the contacts that are missing.)
#
# Controller, detection and sequence as scenarios/cuboid_30link.yaml (see its header for why),
# except the pace (tip_speed 0.04 m/s, not 0.02: the notch's error is geometric, and the
# slower pace would only lengthen the run):
# three base positions pi/4 apart (clockwise) about the object's estimate, two attempts each,
# back amount 0.7 rad, momentum-observer detection, and the model built from the end
# configurations and the arm at every detected contact (hull.configurations: contacts).
# Measured: 43.0, 41.4, 41.2, 41.3, 26.9, 27.1 % (end configurations only: 44.6 ... 28.5 %).
# Geometry (an assumption): the L's 0.1 m bottom edge lies along the ray at 0.35 rad from the
# base, from 0.60 m to 0.70 m out, 5 mm beyond the links' 0.01 m capsule radius, on the arm's
# counter-clockwise side; the notch faces away from the base, so the wrapping links meet it.
name: l_shape_30link
description: Concave L explored by the 30-link arm - the inverse convex hull cannot see the notch
arm: ../models/arm_30link.yaml
object: ../models/l_shape.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.5833, 0.2733, 0.35]
simulation:
  mode: gauss-seidel
  fmi_version: 2
  step: 0.001
  max_time: 1200.0
controller:
  tip_stiffness: 2.0
  damping_inertia: free
detection:
  method: momentum_observer
sequence:
  planner: fixed
  ramp_time: 0.3
  positions: 3
  position_angle: -0.7853981633974483
  attempts_per_position: 2
  back_amount: 0.7
  joint_speed: 0.1
  tip_speed: 0.04
  initial_amplitude: 0.1
  seed: 1
  hold_preload: 0.3
  unwind: reverse
  unwind_speed: 0.3
hull:
  method: ich
  a_exp: 0.05
  points_per_link: 100
  configurations: contacts
