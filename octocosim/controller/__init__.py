"""Stage 5, the arm's controller and its checks (paper Sections 2 and 5).

Modules: :mod:`.impedance` (feed-forward RNE, joint impedance, torque PID),
:mod:`.profiles` (reference moves and sweeps), :mod:`.reference_model` and
:mod:`.momentum_observer` (what the contact detectors compare with),
:mod:`.linear_models` (python-control models), :mod:`.rig`,
:mod:`.torque_chirp`, :mod:`.tip_stiffness` and :mod:`.checks`
(``octocosim check``).
"""
