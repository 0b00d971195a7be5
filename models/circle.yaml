# A disc of 0.1 m diameter (in the contact model: one vertex, rounding radius 0.05 m).
name: circle
description: disc, diameter 0.1 m
mass: 0.2
shape: {kind: circle, radius: 0.05}
