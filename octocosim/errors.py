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
    "BuildCacheError",
    "OutputError",
    "Terminated",
    "RECEIVED_SIGNALS",
    "raise_if_signalled",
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


class BuildCacheError(OctocosimError, OSError):
    """The build cache (``$OCTOCOSIM_CACHE``) cannot be created or written."""


class OutputError(OctocosimError, OSError):
    """An output file or directory cannot be written (checked before a run starts)."""


class Terminated(KeyboardInterrupt):
    """The process was asked to stop by a signal (SIGTERM); handled like Ctrl-C, so cleanup and writing run.

    Parameters
    ----------
    signum : int
        The signal received.
    """

    def __init__(self, signum: int = 15):
        self.signum = signum
        super().__init__(f"terminated by signal {signum}")


#: The signals (SIGINT, SIGTERM) the command line's handlers received during this command, in order.
#: A handler raises at once, but C extensions that call back into Python may swallow the exception
#: (CasADi does, while it builds models); :func:`raise_if_signalled` raises it again.
RECEIVED_SIGNALS: list[int] = []


def raise_if_signalled() -> None:
    """Raise ``KeyboardInterrupt`` (SIGINT) or :class:`Terminated` if a signal was received in this command.

    Called at the checkpoints of a run (after the models are built, after
    calibration, at every base position), so an interrupt lost inside a
    C extension still stops the run there.

    Examples
    --------
    >>> raise_if_signalled()   # nothing received
    """
    if RECEIVED_SIGNALS:
        signum = RECEIVED_SIGNALS[-1]
        raise KeyboardInterrupt() if signum == 2 else Terminated(signum)
