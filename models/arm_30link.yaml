# Many small links, as in the paper's Section 6.1 simulation (Figures 16, 17): a longer arm of
# smaller links resolves the object's sides better.
#
# From the paper:   "a simulated robot that consists of greater number of smaller links".
# Assumptions (no figures given):  30 links of 0.04 m (1.2 m in all); 0.05 kg per link with the
#                   centre of mass at mid-link and a uniform-rod inertia (0.05 * 0.04^2 / 12);
#                   a geared motor per joint with reflected rotor inertia (armature) 1e-3 kg.m2
#                   (a 1.1e-8 kg.m2 micro-motor rotor behind a 300:1 gearhead, the ratio a 3 N.m
#                   joint in a 4 cm module needs); light joint friction; motor lag 20 ms; torque limit 3 N.m (the base joint
#                   swings 0.72 kg.m2 of arm: 0.5 N.m could not even start a sweep); joint limits
#                   +-2.6 rad; capsule radius 0.01 m.
# Compact form: n_links copies of one link.
name: arm_30link
description: Thirty small links (the paper's Section 6.1 simulation)
coulomb_velocity: 0.01
n_links: 30
link:
  length: 0.04
  mass: 0.05
  com: 0.02
  inertia: 6.667e-6
  armature: 1.0e-3
  viscous: 0.002
  coulomb: 0.001
  motor_time_constant: 0.02
  torque_limit: 3.0
  q_min: -2.6
  q_max: 2.6
  radius: 0.01
