# The paper's hardware experiment (Section 6) with the square replaced by a disc of 0.1 m
# diameter (models/circle.yaml, 200 g): no flat face for the links to lie on, so each link
# touches at one point and the reconstruction is a polygon around the contacts.
# Everything else is scenarios/square_4link.yaml: two base positions rotated by pi about the
# object's estimate, four attempts each, back amount 0.1 rad.
#
# Geometry (an assumption): the disc is tangent to the line parallel to the ray at 0.35 rad
# from the base, 5 mm beyond the links' 0.025 m capsule radius, its touching point 0.17 m out
# (where the square's face centre is in square_4link).
name: circle_4link
description: Four-link arm, 0.1 m disc, 2 positions x 4 attempts, back amount 0.1 rad
arm: ../models/arm_4link.yaml
object: ../models/circle.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.1323, 0.1334, 0.35]
simulation: {mode: gauss-seidel, fmi_version: 2, step: 0.001}
sequence:
  planner: fixed
  ramp_time: 0.05
  positions: 2
  position_angle: 3.141592653589793
  attempts_per_position: 4
  back_amount: 0.1
  seed: 1
hull: {method: ich, a_exp: 0.05, points_per_link: 100}
