"""``octocosim bench placements``: the placement study (:mod:`octocosim.studies.placements`).

Not a timing: it runs the paper's objects at random placements beside
both arms and prints the area error, IoU, displacement and detection
scores per object and method.  ``--quick`` runs two placements of three
objects on the 4-link arm.
"""

from __future__ import annotations

__all__ = ["run"]


def run(quick: bool = False, count=None, seed=None, workers=None, arms=None, objects=None, output=None) -> int:
    """Run the placement study; returns 0 if every run completed.

    Parameters
    ----------
    quick : bool
        Two placements of the square, triangle and pentagon, 4-link arm only.
    count : int, optional
        Placements per arm and object (default 8, quick 2).
    seed : int, optional
        Random seed of the placements (default 2026).
    workers : int, optional
        Dask workers (default 2).
    arms : sequence of int, optional
        Arms by link count (default 4 and 30).
    objects : sequence of str, optional
        Objects (default all five of the paper's).
    output : path-like, optional
        Results directory (default ``results/placements``).
    """
    from ..studies.placements import OBJECTS, placements_cli

    arms = arms or ((4,) if quick else (4, 30))
    objects = objects or (("square", "triangle", "pentagon") if quick else tuple(OBJECTS))
    return placements_cli(arms=tuple(int(a) for a in arms), objects=tuple(objects),
                          count=count or (2 if quick else 8), seed=2026 if seed is None else seed,
                          out_dir=output, workers=2 if workers is None else workers)
