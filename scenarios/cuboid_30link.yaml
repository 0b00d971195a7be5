# The paper's simulation (Section 6.1, Figures 16, 17): many small links -- 30 links of 0.04 m
# (models/arm_30link.yaml, 1.2 m in all) -- explore the cuboid (models/cuboid.yaml, 0.15 m x
# 0.10 m footprint) from three base positions, each rotated by pi/4 about the object's
# estimate from the one before, two attempts per position with a back amount of 0.7 rad
# (6 attempts).  The paper reports the area error falling from 19.9 % (after position 1) to
# 9 % at the third attempt and 4 % at the end.
#
# Geometry (an assumption; the paper gives no coordinates): the base is at the origin pointing
# along +x; the arm sweeps counter-clockwise one joint at a time from the base, so the cuboid
# lies on its counter-clockwise side.  A long (0.15 m) face lies along the ray at 0.35 rad from
# the base, from 0.60 m to 0.75 m out, 5 mm beyond the links' 0.01 m capsule radius: the base
# sweep lays links 16-19 flat on that face (Figure 2b) and the remaining 0.45 m of arm wraps
# the far corner and the other faces (perimeter 0.5 m).  Centre = 0.675 m along the ray and
# 0.065 m to its left: (0.6118, 0.2925), heading 0.35 rad.
# The initial joint angles are drawn in [-0.1, 0] rad: 30 joints at the 4-link arm's 0.3 rad
# would curl the arm into a spiral.
#
# Controller and pace (assumptions, with the evidence in tests/test_linear.py and
# tests/test_control.py): tip stiffness 2 N/m with damping sized for the free joint inertia
# keeps every discrete closed-loop pole inside the unit circle for the geared arm
# (armature 1e-3 kg.m2) straight, curled and wrapped; a 1.2 m arm at the 4-link arm's
# 0.3 rad/s hits the cuboid with three times the momentum, so joints sweep at 0.1 rad/s with
# 0.3 s ramps (no motor saturates), and straighten/unwind moves are timed to need at most half
# of each motor's torque (sequence.torque_budget).
#
# Status: NOT yet reproduced.  The arm is now stable, the calibration is exact (free-motion
# model error 1e-13 rad) and the base sweep finds the long face (contact 2 ms after first
# touch, object moved 12 mm).  But once links 16-19 press on the face, every later joint's
# sweep is stopped within 10-500 ms by a false contact: the reference model's free distal
# joints drift from the real ones by more than 1e-3 rad while nothing touches them, so the
# arm never wraps the far corner and the area error stays above 100 %.  Taking the held
# joints as measured every period, or holding them rigid in the model (hybrid dynamics),
# did not remove it.  With ideal (kinematic) contact the same sequence and reconstruction give
# 9.8, 7.4, 4.9, 5.0 % after attempts 1-4 (paper: 19.9 -> 9 -> 4 %).
name: cuboid_30link
description: Paper Section 6.1 simulation - 30-link arm, cuboid, 3 positions (pi/4 apart) x 2 attempts, back amount 0.7 rad
arm: ../models/arm_30link.yaml
object: ../models/cuboid.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.6118, 0.2925, 0.35]
simulation:
  mode: gauss-seidel
  fmi_version: 2
  step: 0.001
controller:
  tip_stiffness: 2.0
  damping_inertia: free
sequence:
  ramp_time: 0.3
  positions: 3
  position_angle: 0.7853981633974483
  attempts_per_position: 2
  back_amount: 0.7
  joint_speed: 0.1
  initial_amplitude: 0.1
  seed: 1
hull:
  a_exp: 0.05
  points_per_link: 100
