"""Reading validated YAML input files.

Validation uses pydantic models; :func:`load_yaml_model` turns every
validation problem into one line naming the file, the field, the value and
what is allowed, and raises them all at once.  :class:`StrictModel` is the
base of every file schema: unknown keys are refused and loaded values are
frozen.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict

from ..errors import InputFileError

__all__ = ["StrictModel", "load_yaml_model", "format_validation_errors"]

T = TypeVar("T")


class StrictModel(BaseModel):
    """Base of the file schemas: unknown fields are an error, loaded values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def format_validation_errors(path: str | os.PathLike, exc: Any) -> list[str]:
    """One line per problem of a pydantic ``ValidationError``.

    Parameters
    ----------
    path : path-like
        The file the data came from, named in each line.
    exc : pydantic.ValidationError
        The error to format.

    Returns
    -------
    list of str

    Examples
    --------
    >>> import pydantic
    >>> class M(pydantic.BaseModel):
    ...     model_config = pydantic.ConfigDict(extra="forbid")
    ...     mass: pydantic.PositiveFloat
    >>> try:
    ...     M.model_validate({"mass": -1, "colour": "red"})
    ... except pydantic.ValidationError as e:
    ...     for line in format_validation_errors("arm.yaml", e):
    ...         print(line)
    arm.yaml: mass: got -1: Input should be greater than 0
    arm.yaml: colour: got 'red': unknown field (not allowed here)
    """
    lines: list[str] = []
    merged: dict[str, int] = {}
    for err in exc.errors(include_url=False):
        # Members of a union add their tag (e.g. 'constrained-float') to the location: one line per field.
        loc = tuple(p for p in err.get("loc", ()) if isinstance(p, int) or str(p).isidentifier())
        field = _loc(loc)
        kind = err.get("type", "")
        if kind == "missing":
            lines.append(f"{path}: {field}: missing required field")
            continue
        msg = err.get("msg", "invalid")
        if kind == "extra_forbidden":
            msg = "unknown field (not allowed here)"
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        value = err.get("input")
        if field in merged and len(loc) < len(err.get("loc", ())):
            lines[merged[field]] += f", or {msg[0].lower()}{msg[1:]}"
            continue
        merged[field] = len(lines)
        lines.append(f"{path}: {field}: got {value!r}: {msg}")
    return lines


def load_yaml_model(path: str | os.PathLike, model: type[T], error: type[InputFileError] = InputFileError,
                    overrides: dict | None = None) -> T:
    """Load a YAML file and validate it with a pydantic model.

    Parameters
    ----------
    path : path-like
        YAML file to read.
    model : pydantic model class
        Schema to validate against.
    error : subclass of InputFileError
        Exception class raised with the list of problems.
    overrides : dict, optional
        Top-level keys that replace those read from the file.

    Returns
    -------
    instance of `model`

    Raises
    ------
    InputFileError
        (or `error`) listing every problem found, one per line.
    """
    import pydantic

    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise error([f"{path}: file not found"]) from None
    except OSError as e:
        raise error([f"{path}: cannot read: {e.strerror}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise error([f"{path}: not valid YAML{where}: {getattr(e, 'problem', e)}"]) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise error([f"{path}: (top level): got {type(data).__name__}: expected a mapping of fields"])
    if overrides:
        data = {**data, **overrides}
    try:
        return model.model_validate(data, context={"path": str(path)})
    except pydantic.ValidationError as e:
        raise error(format_validation_errors(path, e)) from None
