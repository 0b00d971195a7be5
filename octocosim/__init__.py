"""octocosim: co-simulating whole-arm grasping.

A snake-like planar arm explores an unknown, free-moving object by touch
alone (the Octograsp algorithm) and the object's perimeter is rebuilt from
the contacts by an inverse convex hull.  The arm and the object are FMUs
generated from CasADi models.

The package is laid out by the stages of the data flow: ``files`` (arm,
object, scenario and sweep files) -> ``physics`` (the CasADi models) ->
``fmu`` (building and loading FMUs) -> ``cosim`` (coupling them) ->
``controller`` -> ``grasp`` (the Octograsp sequence, contact detection, the
inverse convex hull and its scores) -> ``run`` (the control loop and its
observers) -> ``results`` (files and figures) -> ``studies`` and ``bench``
-> ``cli``.  The names below are the entry points users script against;
each is imported on first use, so ``import octocosim`` stays fast.

Examples
--------
>>> import octocosim
>>> from shapely.geometry import box
>>> octocosim.area_error(box(0, 0, 1, 1), box(0, 0, 2, 1))
50.0
"""

from __future__ import annotations

from ._lazy import lazy_names
from ._version import __version__ as __version__

__all__ = [
    "load_scenario",
    "Scenario",
    "run_scenario",
    "simulate",
    "RunResult",
    "load_arm",
    "load_object",
    "build_fmu",
    "export_fmu",
    "export_ssp",
    "reconstruct",
    "inverse_convex_hull",
    "area_error",
    "intersection_over_union",
    "run_sweep",
    "OctocosimError",
]

_WHERE = {
    "load_scenario": "files.scenario",
    "Scenario": "files.scenario",
    "run_scenario": "results.directory",
    "simulate": "run.scenario_run",
    "RunResult": "run.result",
    "load_arm": "physics.arm",
    "load_object": "files.object_file",
    "build_fmu": "fmu.packaging",
    "export_fmu": "fmu.model_files",
    "export_ssp": "fmu.model_files",
    "reconstruct": "grasp.reconstruction",
    "inverse_convex_hull": "grasp.inverse_hull",
    "area_error": "grasp.metrics",
    "intersection_over_union": "grasp.metrics",
    "run_sweep": "studies.sweep",
    "OctocosimError": "errors",
}


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
