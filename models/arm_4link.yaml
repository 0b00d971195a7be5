# The paper's experimental arm (Section 4, Figure 9): four identical modules, each a motor,
# gearbox, potentiometer and torque sensor; the whole robot weighs 1.672 kg.
#
# From the paper:   4 links; identical modules; 1.672 kg in all -> mass 0.418 kg per link;
#                   torque commands of 1 N.m magnitude are tracked (Figure 10), so the torque
#                   limit is above 1 N.m.
# Assumptions (the paper gives no figure):  link length 0.1 m; centre of mass 0.04 m from the
#                   joint (the motor sits near the proximal joint); planar inertia about the
#                   centre of mass 4.0e-4 kg.m2 (between a uniform rod, 3.5e-4, and a box of
#                   the module's width); joint friction (the paper notes "friction effects" in
#                   torque tracking); motor lag 20 ms; torque limit 1.5 N.m; joint limits
#                   +-2.6 rad; capsule radius 0.025 m (module half-width).
# Explicit form: one entry per link (all identical here, as in the paper's hardware).
name: arm_4link
description: The paper's four-module experimental arm (1.672 kg)
coulomb_velocity: 0.01
links:
  - &module
    length: 0.1
    mass: 0.418
    com: 0.04
    inertia: 4.0e-4
    viscous: 0.02
    coulomb: 0.02
    motor_time_constant: 0.02
    torque_limit: 1.5
    q_min: -2.6
    q_max: 2.6
    radius: 0.025
  - *module
  - *module
  - *module
