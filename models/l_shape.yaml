# A concave L (0.1 m x 0.1 m outline, 0.05 m wide arms) to show the method's limit: the inverse
# convex hull smooths over the concavity. The contact model splits it into two convex pieces.
name: l_shape
description: concave L, 0.1 m outline, arms 0.05 m wide
mass: 0.2
shape:
  kind: polygon
  allow_concave: true
  vertices: [[0.0, 0.0], [0.1, 0.0], [0.1, 0.05], [0.05, 0.05], [0.05, 0.1], [0.0, 0.1]]
