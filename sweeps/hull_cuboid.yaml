# The inverse convex hull's two parameters on the many-link simulation (paper Section 3.2 studies
# them on synthetic links): distance-inversion exponent a_exp and discretisation (points per
# link), cuboid_30link shortened to one position.  12 runs.
#   octocosim sweep sweeps/hull_cuboid.yaml --workers 2
name: hull_cuboid
description: cuboid_30link, one position - a_exp x points_per_link
scenario: ../scenarios/cuboid_30link.yaml
set:
  simulation.mode: direct
  sequence.positions: 1
grid:
  hull.a_exp: [0.02, 0.05, 0.2, 0.5]
  hull.points_per_link: [10, 100, 1000]
