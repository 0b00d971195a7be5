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
# Status: this scenario validates and runs, but the 30-link arm's controller is not yet fit for
# it.  At the 1 ms control step the default impedance (damping sized for the held-joint inertia)
# is unstable for this long chain of 50 g links (discrete closed-loop poles far outside the unit
# circle, see tests/test_linear.py).  With controller.tip_stiffness: 0.5 and
# controller.damping_inertia: free a straight-arm sweep is stable (0.3 mrad tracking error) and
# the calibration is exact (model error 3e-7 rad), but straightening all 30 joints from the
# random initial curl still goes unstable, and the detector then reports false contacts.
# With ideal (kinematic) contact the same sequence and reconstruction give 9.8, 7.4, 4.9, 5.0 %
# after attempts 1-4 (paper: 19.9 -> 9 -> 4 %).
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
sequence:
  positions: 3
  position_angle: 0.7853981633974483
  attempts_per_position: 2
  back_amount: 0.7
  joint_speed: 0.3
  initial_amplitude: 0.1
  seed: 1
hull:
  a_exp: 0.05
  points_per_link: 100
