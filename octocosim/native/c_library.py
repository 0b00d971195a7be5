"""octocosim's own C (``native/c/``): compiled into shared libraries on first use, cached by content.

The compiled segment loop and the compiled model-exchange integrator are C
that calls FMUs and CasADi functions directly.  They must compute exactly
what the Python code they replace computes, so they are built without
floating-point contraction (no fused multiply-add) and without the
compiler's own ``pow`` (Python and numpy call libm's).
"""

from __future__ import annotations

import ctypes
from importlib import resources

__all__ = ["packaged_library", "EXACT_FLAGS"]

#: Compiler flags that keep C arithmetic identical to Python's and numpy's.
EXACT_FLAGS = ("-ffp-contract=off", "-fno-builtin-pow")

_LIBS: dict[str, ctypes.CDLL] = {}


def packaged_library(name: str) -> ctypes.CDLL:
    """The shared library built from ``native/c/<name>.c`` (and the headers beside it).

    Parameters
    ----------
    name : str
        The source's stem, e.g. ``"segment_loop"``.

    Examples
    --------
    >>> lib = packaged_library("segment_loop")
    >>> hasattr(lib, "seg_run")
    True
    """
    from .build_cache import cached_build, content_hash
    from .compiler import compile_shared_library, find_c_compiler

    folder = resources.files("octocosim.native").joinpath("c")
    sources = {p.name: p.read_text() for p in folder.iterdir() if p.name.endswith((".c", ".h"))}
    if f"{name}.c" not in sources:
        raise ValueError(f"no C source {name}.c in octocosim/native/c")
    opt = "-O2"
    key = content_hash(name, [f"{k}\n{v}" for k, v in sorted(sources.items())], opt, *EXACT_FLAGS,
                       find_c_compiler())
    lib = _LIBS.get(key)
    if lib is None:
        def build(tmp):
            for file, text in sources.items():
                (tmp / file).write_text(text)
            compile_shared_library([tmp / f"{name}.c"], tmp / f"{name}.so", include_dirs=[tmp], opt=opt,
                                   extra_flags=EXACT_FLAGS)

        lib = _LIBS[key] = ctypes.CDLL(str(cached_build(f"c_{name}", key, build) / f"{name}.so"))
    return lib
