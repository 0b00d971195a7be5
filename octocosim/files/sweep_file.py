"""Sweep files: many scenario runs described by the fields they vary.

A sweep file names a base scenario and the scenario fields to vary, as the
dotted keys ``octocosim run --set`` takes (``sequence.back_amount``,
``hull.a_exp``, ``object_pose``, ...), either as a grid (every combination)
or as a random sample::

    name: back_amount
    scenario: ../scenarios/square_4link.yaml   # relative to the sweep file
    set: {simulation.mode: direct}              # applied to every run
    grid:
      sequence.back_amount: [0.05, 0.1, 0.2]
      sequence.attempts_per_position: [2, 4]

    random:                                     # instead of grid
      samples: 8
      seed: 3
      fields:
        sequence.back_amount: {uniform: [0.0, 0.5]}
        sequence.attempts_per_position: {choice: [2, 3, 4]}
        sequence.base_position_error: {normal: {std: [0.005, 0.005, 0.02]}}

A ``normal`` without ``mean`` is centred on the base scenario's value, so
it adds noise to a pose.  :func:`load_sweep` validates the file and every
run's scenario before anything runs; :mod:`octocosim.studies.sweep` runs
them.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from pydantic import BaseModel, Field, PositiveInt, field_validator, model_validator

from ..errors import ScenarioError
from .validation import StrictModel as _Strict

__all__ = ["SweepFile", "RandomSpec", "load_sweep", "expand_sweep", "run_id", "describe_run"]


class _Uniform(_Strict):
    uniform: tuple[Union[float, list[float]], Union[float, list[float]]] = Field(
        ..., description="low and high (numbers, or lists for pose fields)")


class _NormalParams(_Strict):
    mean: Optional[Union[float, list[float]]] = Field(None, description="default: the base scenario's value")
    std: Union[float, list[float]]


class _Normal(_Strict):
    normal: _NormalParams


class _Choice(_Strict):
    choice: list[Any] = Field(..., min_length=1)


Distribution = Union[_Uniform, _Normal, _Choice]


class RandomSpec(_Strict):
    """A random sample of the scenario fields."""

    samples: PositiveInt = Field(..., le=10000)
    seed: int = 0
    fields: dict[str, Distribution] = Field(..., min_length=1)


class SweepFile(_Strict):
    """A validated sweep file.  Load with :func:`load_sweep`."""

    name: str = Field(..., min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    scenario: Path = Field(..., description="base scenario file, relative to the sweep file")
    set: dict[str, Any] = Field(default_factory=dict, description="dotted scenario fields set in every run")
    grid: Optional[dict[str, list[Any]]] = Field(None, description="dotted field -> values; every combination")
    random: Optional[RandomSpec] = None
    repeats: PositiveInt = Field(1, le=100, description="runs per point, with sequence.seed = 1, 2, ...")

    @field_validator("grid")
    @classmethod
    def _grid_values(cls, v):
        if v is not None:
            if not v:
                raise ValueError("grid needs at least one field")
            empty = [k for k, vals in v.items() if not vals]
            if empty:
                raise ValueError(f"grid field(s) {empty} have no values")
        return v

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.grid is None) == (self.random is None):
            raise ValueError("give exactly one of 'grid' and 'random'")
        return self

    @property
    def fields(self) -> list[str]:
        """The swept fields, in file order."""
        keys = list(self.grid) if self.grid is not None else list(self.random.fields)
        return keys + (["sequence.seed"] if self.repeats > 1 else [])


def _field_problems(keys, where: str) -> list[str]:
    """Dotted keys that name no scenario field."""
    from .scenario import Scenario

    out = []
    for key in keys:
        model = Scenario
        for part in key.split("."):
            fields = getattr(model, "model_fields", None)
            if fields is None or part not in fields:
                known = ", ".join(sorted(fields)) if fields else "(no sub-fields)"
                out.append(f"{where}.{key}: not a scenario field; allowed at {part!r}: {known}")
                break
            ann = fields[part].annotation
            model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return out


def load_sweep(path) -> tuple[SweepFile, list[dict]]:
    """Read and validate a sweep file; returns it and the overrides of every run.

    Every problem is reported at once, one line each: unknown keys, fields
    that are not scenario fields, and values the scenario rejects.

    Parameters
    ----------
    path : str or os.PathLike
        The sweep file (YAML); its ``scenario`` is relative to it.

    Raises
    ------
    ScenarioError

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> _ = (d / "s.yaml").write_text("name: s\\nscenario: nowhere.yaml\\ngrid: {sequence.bak_amount: [1]}\\n")
    >>> try:
    ...     load_sweep(d / "s.yaml")
    ... except ScenarioError as e:
    ...     for line in e.problems:
    ...         print(line.split(": ")[1])
    scenario
    grid.sequence.bak_amount
    """
    from .scenario import load_scenario
    from .validation import load_yaml_model

    path = Path(path)
    sweep = load_yaml_model(path, SweepFile, error=ScenarioError)
    problems = []
    scenario_path = path.parent / sweep.scenario
    if not scenario_path.is_file():
        problems.append(f"{path}: scenario: file {str(sweep.scenario)!r} not found (relative to {path.parent})")
    problems += [f"{path}: {p}" for p in _field_problems(sweep.set, "set")]
    kind = "grid" if sweep.grid is not None else "random.fields"
    problems += [f"{path}: {p}" for p in _field_problems(sweep.grid or sweep.random.fields, kind)]
    if problems:
        raise ScenarioError(problems)
    base = load_scenario(scenario_path)
    runs = expand_sweep(sweep, base)
    for k, overrides in enumerate(runs):
        try:
            base.with_changes(**overrides)
        except ScenarioError as e:
            problems += [f"{path}: run {k + 1} ({describe_run(overrides, sweep.fields)}): {p.split(': ', 1)[-1]}"
                         for p in e.problems]
    if problems:
        raise ScenarioError(problems[:50] + ([f"{path}: ... {len(problems) - 50} more"] if len(problems) > 50 else []))
    return sweep, runs


def _base_value(base, key: str):
    node = base.model_dump(mode="json")
    for part in key.split("."):
        node = node[part]
    return node


def _draw(dist, rng: np.random.Generator, base_value):
    if isinstance(dist, _Choice):
        return dist.choice[int(rng.integers(len(dist.choice)))]
    if isinstance(dist, _Uniform):
        lo, hi = (np.asarray(v, float) for v in dist.uniform)
        value = lo + (hi - lo) * rng.random(np.broadcast(lo, hi).shape)
    else:
        mean = np.asarray(base_value if dist.normal.mean is None else dist.normal.mean, float)
        std = np.asarray(dist.normal.std, float)
        value = mean + std * rng.standard_normal(np.broadcast(mean, std).shape)
    return value.tolist() if value.ndim else float(value)


def expand_sweep(sweep: SweepFile, base) -> list[dict]:
    """The dotted-key overrides of every run, in a fixed order.

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep.
    base : octocosim.files.scenario.Scenario or None
        The base scenario: the mean of a ``normal`` field that gives none.  Only random sweeps
        with such fields read it.

    Examples
    --------
    >>> s = SweepFile(name="g", scenario="x.yaml", set={"simulation.mode": "direct"},
    ...               grid={"sequence.back_amount": [0.1, 0.2], "hull.a_exp": [0.05]})
    >>> [r["sequence.back_amount"] for r in expand_sweep(s, None)]
    [0.1, 0.2]
    """
    import itertools

    points: list[dict] = []
    if sweep.grid is not None:
        keys = list(sweep.grid)
        for combo in itertools.product(*(sweep.grid[k] for k in keys)):
            points.append(dict(zip(keys, combo)))
    else:
        rng = np.random.default_rng(sweep.random.seed)
        for _ in range(sweep.random.samples):
            points.append({k: _draw(d, rng, _base_value(base, k) if isinstance(d, _Normal) and d.normal.mean
                                    is None else None) for k, d in sweep.random.fields.items()})
    runs = []
    for p in points:
        for r in range(sweep.repeats):
            o = {**sweep.set, **p}
            if sweep.repeats > 1:
                o["sequence.seed"] = r + 1
            runs.append(o)
    return runs


def describe_run(overrides: dict, keys) -> str:
    """The swept fields of one run, short: ``"sequence.back_amount=0.1, hull.a_exp=0.05"``.

    Parameters
    ----------
    overrides : dict
        The run's dotted-key overrides.
    keys : list of str
        The swept fields to show, in order.

    Examples
    --------
    >>> describe_run({"a.b": 0.123456, "c": [1.0, 2.0]}, ["a.b", "c"])
    'a.b=0.1235, c=[1,2]'
    """
    return ", ".join(f"{k}={_short(overrides[k])}" for k in keys if k in overrides)


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ",".join(_short(x) for x in v) + "]"
    return str(v)


def run_id(index: int, overrides: dict) -> str:
    """A stable directory name for a run: its index and a hash of its overrides.

    Parameters
    ----------
    index : int
        0-based position of the run in the sweep.
    overrides : dict
        The run's dotted-key overrides.

    Examples
    --------
    >>> run_id(0, {"sequence.seed": 2})[:8]
    'run0001-'
    """
    digest = hashlib.sha1(json.dumps(overrides, sort_keys=True).encode()).hexdigest()[:8]
    return f"run{index + 1:04d}-{digest}"
