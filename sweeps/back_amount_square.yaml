# How the back amount changes the square's reconstruction (paper Section 6 varies the number
# of attempts and the back amount).  One base position, in-process simulation for speed; run
#   octocosim sweep sweeps/back_amount_square.yaml --workers 2
name: back_amount_square
description: square_4link, one position, back amount x attempts per position
scenario: ../scenarios/square_4link.yaml
set:
  simulation.mode: direct
  sequence.positions: 1
grid:
  sequence.back_amount: [0.05, 0.1, 0.2, 0.3]
  sequence.attempts_per_position: [2, 4]
