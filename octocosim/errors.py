"""Exceptions raised by octocosim.

Every error a user can cause derives from a builtin (``ValueError``,
``RuntimeError``), so callers can catch either the builtin or ours.
Errors about input files carry a list of one-line ``problems``, each naming
the file, the field, the value and what is allowed; all problems are
collected before raising.
"""

from __future__ import annotations

__all__ = [
    "OctocosimError",
    "InputFileError",
    "ModelFileError",
    "ScenarioError",
    "CompilerError",
    "FMUError",
    "GeometryError",
]


class OctocosimError(Exception):
    """Base class of all octocosim errors."""


class InputFileError(OctocosimError, ValueError):
    """A YAML input file is invalid.

    Parameters
    ----------
    problems : list of str
        One line per problem, each naming file, field, value and what is allowed.

    Examples
    --------
    >>> err = InputFileError(["a.yaml: mass: -1: must be > 0"])
    >>> str(err)
    'a.yaml: mass: -1: must be > 0'
    >>> err.problems
    ['a.yaml: mass: -1: must be > 0']
    """

    def __init__(self, problems: list[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class ModelFileError(InputFileError):
    """An arm or object model file in ``models/`` is invalid."""


class ScenarioError(InputFileError):
    """A scenario or sweep file is invalid."""


class CompilerError(OctocosimError, RuntimeError):
    """No working C compiler, or compiling generated code failed."""


class FMUError(OctocosimError, RuntimeError):
    """An FMU returned an error status or produced a non-finite value."""


class GeometryError(OctocosimError, ValueError):
    """Input points or shapes cannot be processed (degenerate, non-finite, ...)."""
