# A concave U (0.14 m x 0.12 m outline, a notch 0.05 m wide and 0.08 m deep, open at the top),
# the second concave object of issue 17: its notch is wider than the 30-link arm's links
# (0.02 m across), so a distal link can reach in, where the L's notch is bridged.
name: u_shape
description: concave U, 0.14 m x 0.12 m, notch 0.05 m wide and 0.08 m deep
mass: 0.3
shape:
  kind: polygon
  allow_concave: true
  vertices: [[0.0, 0.0], [0.14, 0.0], [0.14, 0.12], [0.095, 0.12], [0.095, 0.04], [0.045, 0.04],
             [0.045, 0.12], [0.0, 0.12]]
