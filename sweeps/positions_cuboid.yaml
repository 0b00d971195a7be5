# The paper's conclusion (Section 7): "select as many positions around the object as possible
# but only make two attempts in each position" -- cuboid_30link with 1 to 4 base positions and
# 1 to 3 attempts per position, back amount 0.7 rad.  12 runs.
#   octocosim sweep sweeps/positions_cuboid.yaml --workers 2
name: positions_cuboid
description: cuboid_30link - positions x attempts per position
scenario: ../scenarios/cuboid_30link.yaml
set:
  simulation.mode: direct
grid:
  sequence.positions: [1, 2, 3, 4]
  sequence.attempts_per_position: [1, 2, 3]
