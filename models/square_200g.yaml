# The free-moving square of the experiment (paper, Section 6: "the object only weighs 200 g").
# The side is NOT given in the paper: 0.1 m is an assumption, plausible against 4 links of 0.1 m.
name: square_200g
description: 200 g square of the hardware experiment (side 0.1 m assumed)
mass: 0.2
shape: {kind: square, side: 0.1}
table: {mu: 0.3, stiction_velocity: 4.0e-4, gravity: 9.81}
contact: {stiffness: 1.0e7, exponent: 1.5, damping: 5.0, mu: 0.3, velocity: 1.0e-3}
