# The paper's hardware experiment (Section 6, Figures 12-15): the four-module arm explores the
# free-moving 200 g square from two base positions rotated by pi about the object's estimate,
# four attempts per position with a back amount of 0.1 rad.
#
# Geometry (an assumption; the paper gives no coordinates): the arm's base is at the origin,
# pointing along +x; one face of the square lies along the ray at 0.35 rad from the base,
# 5 mm beyond the links' capsule radius, so the base sweep lays links 2 and 3 along that face
# and the tip link wraps around the far corner, as in the paper's Figure 2(b).
name: square_4link
description: Paper Section 6 experiment - 4-link arm, 200 g square, 2 positions x 4 attempts, back amount 0.1 rad
arm: ../models/arm_4link.yaml
object: ../models/square_200g.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.1323, 0.1333, 0.35]
simulation:
  mode: gauss-seidel
  fmi_version: 2
  step: 0.001
sequence:
  planner: fixed
  ramp_time: 0.05
  positions: 2
  position_angle: 3.141592653589793
  attempts_per_position: 4
  back_amount: 0.1
  joint_speed: 0.3
  initial_amplitude: 0.3
  seed: 1
controller:
  tip_stiffness: 20.0
hull:
  method: ich
  a_exp: 0.05
  points_per_link: 100
