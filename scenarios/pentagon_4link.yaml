# The paper's hardware experiment (Section 6) with the square replaced by a regular pentagon
# inscribed in the same circle (models/pentagon.yaml, circumradius 0.0707 m, 200 g).
# Everything else is scenarios/square_4link.yaml: two base positions rotated by pi about the
# object's estimate, four attempts each, back amount 0.1 rad.
#
# Geometry (an assumption): one face lies along the ray at 0.35 rad from the base, starting
# 0.12 m out, 5 mm beyond the links' 0.025 m capsule radius, on the arm's counter-clockwise side.
name: pentagon_4link
description: Four-link arm, 200 g pentagon, 2 positions x 4 attempts, back amount 0.1 rad
arm: ../models/arm_4link.yaml
object: ../models/pentagon.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.1219, 0.1373, 2.8633]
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
