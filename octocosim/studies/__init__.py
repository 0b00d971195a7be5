"""Stage 9, studies over many runs or shapes: the paper's hull studies and parameter sweeps.

Modules: :mod:`.shapes` (test shapes), :mod:`.hull_studies` (``octocosim
study``), :mod:`.sweep` (``octocosim sweep`` on Dask), :mod:`.placements` (the placement study),
:mod:`.notch_reach` (how much of a notch the Octograsp's sweeps can reach).
"""
