"""Stage 6, the Octograsp: the sequence, contact detection, the inverse convex hull and its scores.

Modules: :mod:`.sequence` (the typed state machine), :mod:`.detection`
(detector signals and the threshold test), :mod:`.inverse_hull` (paper
Section 3), :mod:`.reconstruction` (arm configurations to a model),
:mod:`.metrics` (area error, IoU, detection scores).
"""
