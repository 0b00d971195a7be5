"""Stage 1, input files: arm, object, scenario and sweep files, validated, and atomic output files.

Modules: :mod:`.safe_yaml` (YAML read within limits of size, nesting and
aliases, UTF-8 only), :mod:`.validation` (loading, one-line problems), :mod:`.arm_file`,
:mod:`.object_file`, :mod:`.scenario`, :mod:`.sweep_file`, :mod:`.atomic`
(result files written atomically).
"""
