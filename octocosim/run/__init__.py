"""Stage 7, a run: the control loop and its observers, from a scenario to a :class:`RunResult`.

Modules: :mod:`.scene` (the loaded arm and object, simulations, controller),
:mod:`.loop` (the control period, written once), :mod:`.observers`
(trajectory, ground truth, progress, calibration errors), :mod:`.attempts`,
:mod:`.recording` (preallocated chunks), :mod:`.calibration`,
:mod:`.base_placement`, :mod:`.result`, :mod:`.scenario_run`.
"""
