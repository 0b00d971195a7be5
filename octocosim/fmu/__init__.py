"""FMUs (FMI 2.0 and 3.0, model exchange and co-simulation) generated from CasADi models, and loaded.

Building: :func:`~octocosim.fmu.packaging.build_fmu` turns an
:class:`~octocosim.physics.ode_model.OdeModel` into a ``.fmu`` (cached on
disk by content hash).  Every FMU carries C code that CasADi generated from
the model's ``rhs`` and ``out`` functions (:mod:`octocosim.fmu.c_sources`),
octocosim's own FMI wrapper (``c/``, package data: no Python and no fmpy at
run time), the official FMI headers and a ``buildDescription.xml`` in
``sources/``, and a binary for this platform.  Co-simulation FMUs embed an
adaptive Dormand-Prince 5(4) integrator whose tolerances are the FMU
parameters ``solver.rtol`` (default 1e-6), ``solver.atol`` (1e-8) and
``solver.max_step`` (0: no limit); it never steps past the communication
point.  :mod:`octocosim.fmu.ssp` writes the coupled system as an SSP and
:mod:`octocosim.fmu.model_files` does both from model files.

Loading: :class:`~octocosim.fmu.instance.FMUInstance` calls an FMU's own C
functions with preallocated buffers (one call table per FMI version);
:class:`~octocosim.fmu.stepper.FmuStepper` is its single-FMU stepping face.

The names below are importable from ``octocosim.fmu`` directly; each is
loaded on first use.
"""

from __future__ import annotations

from .._lazy import lazy_names

__all__ = ["build_fmu", "platform_dir", "SOLVER_DEFAULTS", "export_fmu", "export_ssp", "export_cli",
           "load_model_file", "arm_link_radii", "FMUInstance", "FmuStepper", "build_ssp", "connections",
           "ssp_parameter_set", "PARAMETER_SET"]

_WHERE = {"build_fmu": "packaging", "platform_dir": "packaging", "SOLVER_DEFAULTS": "c_sources",
          "export_fmu": "model_files", "export_ssp": "model_files", "export_cli": "model_files",
          "load_model_file": "model_files", "arm_link_radii": "model_files", "PARAMETER_SET": "ssp",
          "FMUInstance": "instance", "FmuStepper": "stepper", "build_ssp": "ssp", "connections": "ssp",
          "ssp_parameter_set": "ssp"}


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
