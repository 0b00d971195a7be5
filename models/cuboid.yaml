# The cuboid of the simulation (paper, Section 6.1, Figure 16). Its size and mass are not given:
# a 0.15 m x 0.10 m footprint (0.08 m high, informative only) and 0.3 kg are assumptions.
name: cuboid
description: cuboid of the many-link simulation (footprint and mass assumed)
mass: 0.3
shape: {kind: rectangle, width: 0.15, depth: 0.10, height: 0.08}
