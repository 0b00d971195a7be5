# One module of the paper's experimental arm (models/arm_4link.yaml), alone: the single link of
# the target-impedance experiment (paper Section 5, Figure 11: "end-effector force for a single
# link was measured using a sensor ... spring constant of 20 N/m").
#
# Every field is the 4-link arm's module, unchanged (see that file for which values come from
# the paper and which are assumptions).  Inertia about the joint: 4.0e-4 + 0.418 * 0.04**2
# = 1.0688e-3 kg.m2, so a 20 N/m tip spring (0.2 N.m/rad at 0.1 m) has a natural frequency
# of sqrt(0.2 / 1.0688e-3) = 13.7 rad/s.
name: arm_1link
description: One module of the paper's four-module arm (0.418 kg), for the Figure 11 experiment
coulomb_velocity: 0.01
links:
  - length: 0.1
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
