"""The on-disk build cache: compiled products stored by the hash of their inputs.

Both the fast numeric calls (:mod:`octocosim.native.compiled_function`) and
the FMUs (:mod:`octocosim.fmu`) compile C that CasADi generated.  Compiling
costs seconds, so every product is stored under a directory named by the
hash of everything that went into it (sources, flags, compiler, octocosim
version).
A product appears in the cache atomically: it is built in a temporary
directory and renamed into place, so an interrupted build leaves nothing
half-written behind.

The cache lives in ``$OCTOCOSIM_CACHE`` if set, else
``$XDG_CACHE_HOME/octocosim`` (``~/.cache/octocosim``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterable

from .._version import __version__

__all__ = ["cache_dir", "content_hash", "cached_build"]


def cache_dir() -> Path:
    """Root of octocosim's on-disk build cache.

    Examples
    --------
    >>> cache_dir().name in ("octocosim",) or "OCTOCOSIM_CACHE" in os.environ
    True
    """
    env = os.environ.get("OCTOCOSIM_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "octocosim"


def content_hash(*parts: bytes | str | Iterable[str]) -> str:
    """Short SHA-256 hex digest over the given parts, in order.

    Examples
    --------
    >>> content_hash("a", "b") == content_hash("a", "b") != content_hash("ab")
    True
    """
    h = hashlib.sha256(__version__.encode())
    for p in parts:
        if isinstance(p, (list, tuple)):
            for q in p:
                h.update(b"\x1e" + str(q).encode())
        elif isinstance(p, bytes):
            h.update(b"\x1f" + p)
        else:
            h.update(b"\x1f" + str(p).encode())
    return h.hexdigest()[:20]


def cached_build(kind: str, key: str, build: Callable[[Path], None]) -> Path:
    """Return ``cache/kind/key``, running ``build(tmpdir)`` first if it is absent.

    `build` writes its products into the empty directory it is given; on
    success that directory is renamed to the cache entry.  If `build` raises,
    nothing is left in the cache.

    Parameters
    ----------
    kind : str
        Subdirectory of the cache for this sort of product.
    key : str
        Name of the entry, normally a :func:`content_hash` of everything the product is built from.
    build : callable
        ``build(directory)`` writes the products into `directory`.
    """
    final = cache_dir() / kind / key
    if final.is_dir() and (final / ".complete").exists():
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=final.parent))
    try:
        build(tmp)
        (tmp / ".complete").write_text("ok\n")
        try:
            os.replace(tmp, final)
        except OSError:
            # Another process finished the same entry first; theirs is as good as ours.
            if not (final / ".complete").exists():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final
