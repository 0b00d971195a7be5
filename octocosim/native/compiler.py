"""The C compiler: finding it and building shared libraries with it.

octocosim compiles C that CasADi generates (fast numeric calls, FMU
binaries), so it needs a C compiler at run time; a missing or failing one is
a :class:`~octocosim.errors.CompilerError` with a one-line reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from functools import lru_cache
from pathlib import Path
from typing import Iterable

from ..errors import CompilerError

__all__ = ["find_c_compiler", "compile_shared_library", "compile_object"]


@lru_cache(maxsize=None)
def find_c_compiler() -> str:
    """Path of the C compiler to use (``$CC``, else ``cc``, ``gcc``, ``clang``).

    Raises
    ------
    CompilerError
        If none is found on ``PATH``.
    """
    candidates = [os.environ["CC"]] if os.environ.get("CC") else []
    candidates += ["cc", "gcc", "clang"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerError(
        "no C compiler found: octocosim compiles generated C code; install gcc or clang "
        "(e.g. 'apt-get install gcc') or set CC to a compiler's path"
    )


def compile_shared_library(sources: list[Path], output: Path, include_dirs: Iterable[Path] = (),
                           defines: Iterable[str] = (), opt: str = "-O2", extra_flags: Iterable[str] = ()) -> Path:
    """Compile C `sources` into the shared library `output`.

    Parameters
    ----------
    sources : list of Path
        The C files.
    output : Path
        The library to write.
    include_dirs : iterable of Path
        Header directories (``-I``).
    defines : iterable of str
        Preprocessor definitions (``-D``), e.g. ``"NAME=1"``.
    opt : str
        Optimisation flag.
    extra_flags : sequence of str
        Further compiler flags (e.g. ``-ffp-contract=off``).

    Raises
    ------
    CompilerError
        If no compiler is found or compilation fails (with the compiler's
        first error lines).
    """
    cc = find_c_compiler()
    ext_flags = ["-shared", "-fPIC"] if sys.platform != "darwin" else ["-dynamiclib"]
    cmd = [cc, opt, *extra_flags, *ext_flags, "-o", str(output)]
    cmd += [f"-I{d}" for d in include_dirs]
    cmd += [f"-D{d}" for d in defines]
    cmd += [str(s) for s in sources]
    cmd += ["-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        head = "\n".join(proc.stderr.strip().splitlines()[:15])
        raise CompilerError(f"compiling {', '.join(s.name for s in sources)} failed:\n{head}")
    return output


def compile_object(source: Path, output: Path, include_dirs: Iterable[Path] = (), defines: Iterable[str] = (),
                   opt: str = "-O2", extra_flags: Iterable[str] = ()) -> Path:
    """Compile one C `source` into the position-independent object file `output` (to link later).

    Parameters
    ----------
    source : Path
        The C file.
    output : Path
        The object file to write.
    include_dirs, defines, opt, extra_flags
        As for :func:`compile_shared_library`.

    Raises
    ------
    CompilerError
        If no compiler is found or compilation fails (with the compiler's first error lines).
    """
    cc = find_c_compiler()
    cmd = [cc, opt, *extra_flags, "-fPIC", "-c", "-o", str(output)]
    cmd += [f"-I{d}" for d in include_dirs]
    cmd += [f"-D{d}" for d in defines]
    cmd += [str(source)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        head = "\n".join(proc.stderr.strip().splitlines()[:15])
        raise CompilerError(f"compiling {source.name} failed:\n{head}")
    return output
