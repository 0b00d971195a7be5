"""Stage 1, input files: arm, object, scenario and sweep files, validated, and atomic output files.

Modules: :mod:`.validation` (YAML loading, one-line problems), :mod:`.arm_file`,
:mod:`.object_file`, :mod:`.scenario`, :mod:`.sweep_file`, :mod:`.atomic`
(result files written atomically).
"""
