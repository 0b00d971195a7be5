"""The on-disk build cache: compiled products stored by the hash of their inputs.

Both the fast numeric calls (:mod:`octocosim.native.compiled_function`) and
the FMUs (:mod:`octocosim.fmu`) compile C that CasADi generated.  Compiling
costs seconds, so every product is stored under a directory named by the
hash of everything that went into it (sources, flags, compiler, octocosim
version).
A product appears in the cache atomically: it is built in a temporary
directory and renamed into place, so an interrupted build leaves nothing
half-written behind.  The entry's completion marker, ``.complete``, is its
manifest: the size and SHA-256 of every file in it, recorded at build time.
Every use checks the files against it (hashing costs about 1 ms per MB; the
largest product, a 30-link object FMU, is 0.4 MB), and an entry that does not
match (truncated, emptied or overwritten files, a missing or unreadable
marker, an entry of an older octocosim) is set aside and built again, with a
warning.

The cache lives in ``$OCTOCOSIM_CACHE`` if set, else
``$XDG_CACHE_HOME/octocosim`` (``~/.cache/octocosim``).
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Callable, Iterable

from .._version import __version__
from ..errors import BuildCacheError

__all__ = ["cache_dir", "content_hash", "cached_build", "verify_entry", "MANIFEST"]

#: The completion marker of a cache entry, written last: the manifest of its files.
MANIFEST = ".complete"
_FORMAT = 1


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


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_manifest(entry: Path) -> None:
    files = {p.relative_to(entry).as_posix(): {"size": p.stat().st_size, "sha256": _file_digest(p)}
             for p in sorted(entry.rglob("*")) if p.is_file() and p.name != MANIFEST}
    (entry / MANIFEST).write_text(json.dumps({"format": _FORMAT, "files": files}, indent=1) + "\n")


def verify_entry(entry: str | os.PathLike) -> str | None:
    """Why the cache entry `entry` cannot be used, or None if every file matches its manifest.

    Parameters
    ----------
    entry : path-like
        A directory ``cache/kind/key``.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> _ = (d / "lib.so").write_bytes(b"0123456789")
    >>> _write_manifest(d)
    >>> verify_entry(d) is None
    True
    >>> _ = (d / "lib.so").write_bytes(b"01234")
    >>> verify_entry(d)
    'lib.so has 5 bytes, 10 when it was built'
    """
    entry = Path(entry)
    if not entry.is_dir():
        return "no such entry" if not entry.exists() and not entry.is_symlink() else "not a directory"
    try:
        manifest = json.loads((entry / MANIFEST).read_text())
        files = manifest["files"]
        if manifest.get("format") != _FORMAT or not isinstance(files, dict) or not files:
            raise ValueError
    except FileNotFoundError:
        return f"no completion marker ({MANIFEST}): an interrupted or damaged build"
    except (OSError, ValueError, KeyError, TypeError):
        return f"its completion marker ({MANIFEST}) is unreadable or from an older octocosim"
    for name, want in files.items():
        path = entry / name
        try:
            size = path.stat().st_size
            if size != want["size"]:
                return f"{name} has {size} bytes, {want['size']} when it was built"
            if _file_digest(path) != want["sha256"]:
                return f"{name} differs from the file built (SHA-256 mismatch)"
        except FileNotFoundError:
            return f"{name} is missing"
        except OSError as e:
            return f"{name} cannot be read: {e.strerror or e}"
        except (KeyError, TypeError):
            return f"unreadable completion marker ({MANIFEST})"
    return None


def _set_aside(entry: Path) -> None:
    """Move a damaged entry out of the way (one rename, so no reader sees it half removed), then delete it."""
    aside = entry.parent / f".{entry.name}.damaged.{secrets.token_hex(4)}"
    try:
        os.replace(entry, aside)
    except FileNotFoundError:
        return
    if aside.is_dir() and not aside.is_symlink():
        shutil.rmtree(aside, ignore_errors=True)
    else:
        aside.unlink(missing_ok=True)


def cached_build(kind: str, key: str, build: Callable[[Path], None]) -> Path:
    """Return ``cache/kind/key``, running ``build(tmpdir)`` first if it is absent or damaged.

    `build` writes its products into the empty directory it is given; on
    success the manifest of its files is written and that directory is
    renamed to the cache entry.  If `build` raises, nothing is left in the
    cache.  An existing entry is used only if it matches its manifest
    (:func:`verify_entry`); otherwise it is removed and built again.

    Parameters
    ----------
    kind : str
        Subdirectory of the cache for this sort of product.
    key : str
        Name of the entry, normally a :func:`content_hash` of everything the product is built from.
    build : callable
        ``build(directory)`` writes the products into `directory`.

    Raises
    ------
    BuildCacheError
        The cache directory cannot be created or written.
    """
    final = cache_dir() / kind / key
    problem = verify_entry(final)
    if problem is None:
        return final
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=final.parent))
    except OSError as e:
        raise BuildCacheError(f"cannot write the build cache {cache_dir()} (set OCTOCOSIM_CACHE to a writable "
                              f"directory): {e.strerror or e}") from None
    if problem != "no such entry":
        warnings.warn(f"build cache entry {kind}/{key} cannot be used ({problem}): building it again", RuntimeWarning,
                      stacklevel=2)
    try:
        build(tmp)
        _write_manifest(tmp)
        _install(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def _install(tmp: Path, final: Path) -> None:
    """Rename the finished build `tmp` to `final`, replacing a damaged entry there."""
    for _ in range(3):
        try:
            os.replace(tmp, final)
            return
        except OSError:
            if verify_entry(final) is None:
                # Another process finished the same entry first; theirs is as good as ours.
                shutil.rmtree(tmp, ignore_errors=True)
                return
            _set_aside(final)
    os.replace(tmp, final)
