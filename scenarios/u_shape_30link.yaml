# The second concave object (issue 17): the 30-link arm (models/arm_30link.yaml) explores a U
# (models/u_shape.yaml, 0.14 m x 0.12 m, a notch 0.05 m wide and 0.08 m deep open away from the
# base), placed as l_shape_30link places its L: the U's 0.14 m bottom edge along the ray at
# 0.35 rad from the base, from 0.60 m out, 5 mm beyond the links' 0.01 m capsule radius, on the
# arm's counter-clockwise side. Controller, detection and sequence as l_shape_30link.
# The notch is 0.004 m2 of the U's 0.0128 m2: bridged, it is a 31.3 % area error.
# Measured (inverse convex hull, as pinned): 46.5, 44.0, 44.2, 40.6, 39.7, 40.1 %, IoU 0.71, object
# moved 1.8 mm. The links wrap over the top of the U and bridge the notch at every position, so no
# contact or free space lies in it; with hull.method: evidence and hull.convex: false the run ends
# at 40.9 % (46.8 % before contacts were also placed from the swept joints and corroborated). Issue
# 17's goal (12 %) needs exploration aimed into the notch, and the Octograsp's sweeps cannot give
# it: played against the true U from all 858 candidate base poses, one attempt's links cover at
# most 12 % of the slot, all of them 13 % (octocosim.studies.notch_reach, README).
name: u_shape_30link
description: Concave U explored by the 30-link arm - a notch wider than a link
arm: ../models/arm_30link.yaml
object: ../models/u_shape.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.6058, 0.2944, 0.35]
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
