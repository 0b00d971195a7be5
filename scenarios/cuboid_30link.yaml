# The paper's simulation (Section 6.1, Figures 16, 17): many small links -- 30 links of 0.04 m
# (models/arm_30link.yaml, 1.2 m in all) -- explore the cuboid (models/cuboid.yaml, 0.15 m x
# 0.10 m footprint) from three base positions, each rotated by pi/4 about the object's
# estimate from the one before, two attempts per position with a back amount of 0.7 rad
# (6 attempts).  The paper reports the area error falling from 19.9 % (after position 1) to
# 9 % at the third attempt and 4 % at the end.
#
# Geometry (an assumption; the paper gives no coordinates): the base is at the origin pointing
# along +x; the arm sweeps counter-clockwise one joint at a time from the base, so the cuboid
# lies on its counter-clockwise side.  A long (0.15 m) face lies along the ray at 0.35 rad from
# the base, from 0.60 m to 0.75 m out, 5 mm beyond the links' 0.01 m capsule radius: the base
# sweep lays links 16-19 flat on that face (Figure 2b) and the remaining 0.45 m of arm wraps
# the far corner and the other faces (perimeter 0.5 m).  Centre = 0.675 m along the ray and
# 0.065 m to its left: (0.6118, 0.2925), heading 0.35 rad.
# The initial joint angles are drawn in [-0.1, 0] rad: 30 joints at the 4-link arm's 0.3 rad
# would curl the arm into a spiral.
#
# Controller and pace (assumptions, with the evidence in tests/test_linear.py and
# tests/test_control.py): tip stiffness 2 N/m with damping sized for the free joint inertia
# keeps every discrete closed-loop pole inside the unit circle for the geared arm
# (armature 1e-3 kg.m2) straight, curled and wrapped.  Sweeps run at 0.1 rad/s with 0.3 s
# ramps, and slower where the straight arm's tip would pass 0.02 m/s (tip_speed: the base
# joint sweeps at 0.017 rad/s, joint 16 at 0.033 rad/s): a 1.2 m arm stopping on contact at
# 0.1 rad/s at the base carries enough momentum through its 86 N.m/rad base spring to push the
# 0.3 kg cuboid past its 0.88 N of table friction (2.4 mm per attempt measured).  The paper
# limits the object's displacement the same way ("reducing the manipulator's speed of
# operation"): at 0.04 m/s the cuboid turns by 0.038 rad over the run and the final error is
# 2.8 %, at 0.03 m/s 2.6 %, at 0.02 m/s 0.027 rad and 1.8 %.  Straighten/unwind moves need at
# most half of each motor's torque (sequence.torque_budget).
#
# Detection (detection.method: momentum_observer, octocosim/observer.py): the paper's model
# reference runs a free copy of the arm from each sweep's start; on this long chain the copy
# drifts once links 16-19 press on the face (the held joints' preloaded springs shake the
# free model's distal joints), and every later sweep stopped on a false contact.  The
# generalised-momentum observer estimates the external joint torques from the measured state
# and torque sensors; a contact on link k loads joints 1..k only, so the joints beyond every
# contact read zero.  After each contact stop and settle the held joints are re-referenced
# nearer where they settled, keeping 30 % of their spring deflection (sequence.hold_preload:
# 0.3).  Kept whole (the paper's stop, 1.0) the springs go on pressing the free cuboid, which
# creeps under any steady push on regularised friction (9.4 mm); dropped (0.0) the unloaded
# joints yield to the next sweep and the links lift 2-4 mm off the face.  Measured final
# errors (tip_speed 0.04, end configurations only): 0.0: 5.5 %, 0.2: 4.8 %, 0.3: 4.3 %,
# 0.5: 4.5 %, 0.7: 5.2 %, 1.0: 10.5 %; with the contact configurations added (recomputed from
# those runs' files; see below) 0.0, 0.2 and 0.3 all give 2.8 %, 0.5: 4.0 %, 0.7: 4.4 %.
# After an attempt the arm unwinds joint by joint from the tip (sequence.unwind: reverse)
# instead of all at once, which hooked the wrapped tip behind the cuboid and turned it by up
# to 0.37 rad.
#
# Base positions: the paper says "rotated by pi/4 from each other" without a sense.  They are
# rotated clockwise (position_angle: -pi/4), against the counter-clockwise wrapping, so the
# face the tip reached last (the worst covered: the last links stand off it) is the one the
# next base sweep lays links flat on.  Counter-clockwise leaves that face last every time
# (measured with hold_preload 0: 10.5 % at the end against 5.5 % clockwise).
#
# Model (hull.configurations: contacts): the inverse convex hull takes, besides each
# attempt's end configuration, the arm as it stood at each of its detected contacts (177 in
# all) -- the contact information the Octograsp's stops give, which the paper passes to the
# hull.  A false detection does no harm: the arm still stood in free space.  The end
# configurations alone lose some of the information: each later sweep's start jolts the
# compliant held chain, so links 15-18, flat on the first face when their contacts were
# detected (gaps under 0.5 mm), stand 1-3 mm off it at the end, and that face alone then
# over-covers about 3 % of the area.  Only the end configurations choose the hull's origin.
#
# Status (FMI 2 co-simulation, 1068 s simulated after a 600 s free-motion calibration, in
# about 76 s on this 2-core machine; 85 s the same day before an object at rest cost one model
# evaluation a period, 145 s on a slower day): area error after attempts 1-6
# 9.9, 8.3, 6.3, 6.4, 1.9, 1.8 % (paper: 19.9 % after position 1, 9 % at the third attempt,
# 4 % at the end), object displaced at most 0.8 mm and turned by 0.027 rad; 177 contacts
# detected, 176 of them true.  What is left is about even between over- and under-coverage
# (1.0 and 0.9 % of the area), most of it the object turning while it is explored: the faces
# are measured at different headings.  Seed 2 (other initial joint angles) gives 1.8 %.  The
# figure depends on where the cuboid lies: turned by +0.05 rad (heading 0.40) it ends at
# 2.1 %, by -0.05 rad (heading 0.30) at 5.1 %, because the first face then slants away from
# the straight arm and its near end, which only a clockwise bend could reach, is never
# touched from the first position (it over-covers by up to 6 mm).  At tip_speed 0.04 (780 s
# simulated): 10.4, 9.0, 7.2, 6.4, 2.8, 2.8 %, and with the end configurations only 12.3,
# 10.8, 9.0, 8.7, 4.2, 4.3 %; seeds 2 and 3 give 2.9 and 2.8 %, headings 0.40 and 0.30 3.2
# and 5.1 %.
name: cuboid_30link
description: Paper Section 6.1 simulation - 30-link arm, cuboid, 3 positions (pi/4 apart) x 2 attempts, back amount 0.7 rad
arm: ../models/arm_30link.yaml
object: ../models/cuboid.yaml
base_pose: [0.0, 0.0, 0.0]
object_pose: [0.6118, 0.2925, 0.35]
simulation:
  mode: gauss-seidel
  fmi_version: 2
  step: 0.001
  max_time: 1500.0
controller:
  tip_stiffness: 2.0
  damping_inertia: free
detection:
  method: momentum_observer
sequence:
  planner: fixed
  ramp_time: 0.3
  positions: 3
  position_angle: -0.7853981633974483
  attempts_per_position: 2
  back_amount: 0.7
  joint_speed: 0.1
  tip_speed: 0.02
  initial_amplitude: 0.1
  seed: 1
  hold_preload: 0.3
  unwind: reverse
  unwind_speed: 0.3
hull:
  method: ich
  a_exp: 0.05
  points_per_link: 100
  configurations: contacts
