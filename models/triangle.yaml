# Equilateral triangle inscribed in the same circle as the 0.1 m square (circumradius 0.0707 m),
# as the paper's shape study inscribes its triangle, square and pentagon in one circle (Section 3.2).
name: triangle
description: equilateral triangle, circumradius 0.0707 m
mass: 0.2
shape: {kind: triangle, side: 0.12247}
