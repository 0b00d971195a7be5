"""Shared fixtures.  Reference objects, paths and expected answers live in tests/reference.py."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from reference import FMU_VARIANTS, MODELS, ROOT, SCENARIOS, TINY_SQUARE, toy_pendulum_model

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS


@pytest.fixture(scope="session")
def full_run(tmp_path_factory):
    """The whole square_4link scenario on the FMUs, once per session: (exit status, summary, directory)."""
    import json

    from octocosim.cli import main

    out = tmp_path_factory.mktemp("square_4link")
    status = main(["run", str(SCENARIOS / "square_4link.yaml"), "-o", str(out), "-q"])
    return status, json.loads((out / "summary.json").read_text()), out


@pytest.fixture(scope="session")
def arm1():
    """One module of the paper's arm (models/arm_1link.yaml)."""
    from octocosim import load_arm

    return load_arm(MODELS / "arm_1link.yaml")


@pytest.fixture(scope="session")
def arm4():
    """The paper's four-module arm (models/arm_4link.yaml)."""
    from octocosim import load_arm

    return load_arm(MODELS / "arm_4link.yaml")


# ---- FMU fixtures (tests/test_fmu*.py): each FMU is built once per session ----

@pytest.fixture(scope="session")
def fmu_models():
    """The OdeModels packaged in the FMU tests: toy pendulum, 4-link arm, square object for 4 links."""
    from octocosim.files.object_file import load_object
    from octocosim.physics.arm import load_arm
    from octocosim.physics.object_model import object_model

    return {"toy": toy_pendulum_model(), "arm": load_arm(MODELS / "arm_4link.yaml").ode_model(),
            "object": object_model(load_object(MODELS / "square_200g.yaml"), 4)}


@pytest.fixture(scope="session")
def fmus(fmu_models):
    """``{(model key, fmi version, kind): .fmu path}`` for all four variants of each model."""
    from concurrent.futures import ThreadPoolExecutor

    from octocosim.fmu import build_fmu

    jobs = [(key, v, k) for key in fmu_models for v, k in FMU_VARIANTS]
    # compiling runs in subprocesses: two threads keep both cores busy
    with ThreadPoolExecutor(2) as pool:
        paths = list(pool.map(lambda j: build_fmu(fmu_models[j[0]], j[1], j[2]), jobs))
    return dict(zip(jobs, paths))


# ---- a small real run (tests/test_figures.py, test_report.py, test_sweep.py) ----

@pytest.fixture(scope="session")
def tiny_square_results(tmp_path_factory) -> Path:
    """Results directory of square_4link shortened to one attempt at each of two positions, with the
    motion estimate (``hull.motion``: it leaves the model the inverse convex hull)."""
    from octocosim.results.directory import run_scenario

    out = tmp_path_factory.mktemp("tiny_square")
    run_scenario(SCENARIOS / "square_4link.yaml", out, progress=False, overrides={**TINY_SQUARE, "hull.motion": True})
    return out
