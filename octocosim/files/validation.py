"""Reading validated YAML input files.

Validation uses pydantic models; :func:`load_yaml_model` turns every
validation problem into one line naming the file, the field, the value and
what is allowed, and raises them all at once.  :class:`StrictModel` is the
base of every file schema: unknown keys are refused and loaded values are
frozen.
"""

from __future__ import annotations

import os
import reprlib
import typing
from pathlib import Path
from typing import Any, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationInfo, field_validator

from ..errors import InputFileError

__all__ = ["StrictModel", "load_yaml_model", "format_validation_errors", "bounded_number"]

T = TypeVar("T")


class StrictModel(BaseModel):
    """Base of the file schemas: unknown fields are an error, loaded values are frozen.

    Numbers must be finite (``.inf`` and ``.nan`` are refused), and ``true``
    or ``false`` is not accepted where a number is expected (pydantic would
    read ``positions: true`` as 1).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        if _holds_bool(value) and not _allows_bool(cls.model_fields[info.field_name].annotation):
            raise ValueError("expected a number, got a boolean (true/false)")
        return value


def bounded_number(low: float, high: float, unit: str, low_open: bool = False, *extra: Any) -> Any:
    """The type of a finite number in a sane physical range, whose error message gives the whole range.

    Not a bool and not a string: a strict float (an int is accepted).

    Parameters
    ----------
    low, high : float
        The range; `high` is included, `low` too unless `low_open`.
    unit : str
        SI unit, named in the message.
    low_open : bool
        Exclude `low` (for quantities that must be positive).
    *extra
        Further pydantic metadata (e.g. a ``BeforeValidator``).

    Examples
    --------
    >>> import pydantic
    >>> class M(pydantic.BaseModel):
    ...     mass: bounded_number(0.0, 1e3, "kg", True)
    >>> try:
    ...     M(mass=-1)
    ... except pydantic.ValidationError as e:
    ...     print(e.errors()[0]["msg"])
    Value error, must be > 0 and <= 1000 kg
    """
    def check(v: float) -> float:
        if not ((v > low if low_open else v >= low) and v <= high):
            raise ValueError(f"must be {'>' if low_open else '>='} {low:g} and <= {high:g} {unit}".rstrip())
        return v

    return typing.Annotated[(float, Strict(), Field(allow_inf_nan=False)) + extra + (AfterValidator(check),)]


def _holds_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(isinstance(v, bool) for v in value)


def _allows_bool(annotation: Any) -> bool:
    """Whether `annotation` accepts a bool anywhere (bool itself, Any, or a union or container holding one)."""
    if annotation is bool or annotation is Any or annotation is object:
        return True
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    if origin is typing.Annotated:
        return _allows_bool(typing.get_args(annotation)[0])
    return any(_allows_bool(a) for a in typing.get_args(annotation))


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
        # A whole section (a mapping) is not repeated in the message: the field names it.
        got = "" if isinstance(value, dict) else f"got {_short_repr(value)}: "
        lines.append(f"{path}: {field}: {got}{' '.join(msg.split())}")
    if len(lines) > MAX_PROBLEMS:
        lines = lines[:MAX_PROBLEMS] + [f"{path}: ... and {len(lines) - MAX_PROBLEMS} more problems"]
    return lines


#: Most problem lines one file reports (the rest are counted).
MAX_PROBLEMS = 30

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = 8
_REPR.maxlevel = 3


def _short_repr(value: Any) -> str:
    """``repr(value)``, cut short for long strings and large or nested lists (never the whole of a big input)."""
    text = _REPR.repr(value)
    return text if len(text) <= 100 else text[:97] + "..."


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

    from .safe_yaml import YAMLProblem, parse_yaml, read_yaml_text

    path = Path(path)
    try:
        data = parse_yaml(read_yaml_text(path))
    except FileNotFoundError:
        raise error([f"{path}: file not found"]) from None
    except IsADirectoryError:
        raise error([f"{path}: is a directory, not a file"]) from None
    except OSError as e:
        raise error([f"{path}: cannot read: {e.strerror or e}"]) from None
    except YAMLProblem as e:
        raise error([f"{path}: {e}"]) from None
    except ValueError as e:  # a path the system refuses, e.g. with a NUL byte in it
        raise error([f"{str(path)[:200]!r}: cannot read: {e}"]) from None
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
