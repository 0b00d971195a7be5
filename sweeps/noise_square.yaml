# Noisy base positions and object placement (paper Section 2.1: "there may be errors in the
# global movement or measurement of the base"): square_4link with a random error of each
# repositioning and a random initial object pose about the scenario's, 16 runs.
#   octocosim sweep sweeps/noise_square.yaml --workers 2
name: noise_square
description: square_4link with base-position and object-pose noise
scenario: ../scenarios/square_4link.yaml
set:
  simulation.mode: direct
random:
  samples: 16
  seed: 1
  fields:
    sequence.base_position_error: {normal: {mean: [0.0, 0.0, 0.0], std: [0.005, 0.005, 0.02]}}
    object_pose: {normal: {std: [0.003, 0.003, 0.03]}}
