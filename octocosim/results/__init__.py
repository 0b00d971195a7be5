"""Stage 8, results directories: writing them, reading them back, summaries and figures.

Modules: :mod:`.directory` (``octocosim run``: a scenario file to a results
directory), :mod:`.writer`, :mod:`.reader`, :mod:`.summary`
(``octocosim report``/``compare``), :mod:`.figures`.
"""
