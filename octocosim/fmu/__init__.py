"""FMUs (FMI 2.0 and 3.0, model exchange and co-simulation) generated from CasADi models."""

from __future__ import annotations

from .build import build_fmu

__all__ = ["build_fmu"]
