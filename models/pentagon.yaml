# Regular pentagon inscribed in the same circle as the 0.1 m square (circumradius 0.0707 m).
name: pentagon
description: regular pentagon, circumradius 0.0707 m
mass: 0.2
shape: {kind: pentagon, side: 0.08311}
