"""Writing result files atomically: a reader never sees half a file.

Each writer fills a temporary file beside its target and renames it into
place only when it is complete, so a run interrupted while writing leaves
either the old file or the new one, never a torn one.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable, Iterator

__all__ = ["atomic_write", "write_json_atomic", "write_csv_atomic", "save_figure"]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file beside `path` and move it into place on success.

    Nothing is left at `path` if the block raises (or is interrupted).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "a.txt") as f:
    ...     _ = f.write("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write `data` as indented JSON, atomically; returns the path."""
    with atomic_write(path) as f:
        json.dump(data, f, indent=2, default=_json_default)
        f.write("\n")
    return Path(path)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_csv_atomic(path: str | os.PathLike, header: list[str], rows: Iterable) -> Path:
    """Write a CSV file atomically: `header`, then one line per row (floats to 9 significant digits).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = write_csv_atomic(pathlib.Path(tempfile.mkdtemp()) / "t.csv", ["a", "b"], [[1, 0.5], ["x", 1 / 3]])
    >>> p.read_text().splitlines()
    ['a,b', '1,0.5', 'x,0.333333333']
    >>> p.read_bytes()[:5]   # the csv module's own line ends
    b'a,b\\r\\n'
    """
    with atomic_write(path) as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in r])
    return Path(path)


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG, atomically, and close it; returns the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed afterwards).
    path : path-like
        Where the PNG goes.
    dpi : int
        Resolution.

    Examples
    --------
    >>> import tempfile, pathlib, matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots()
    >>> save_figure(fig, pathlib.Path(tempfile.mkdtemp()) / "f.png").read_bytes()[:4]
    b'\x89PNG'
    """
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    with atomic_write(path, "wb") as f:
        f.write(buf.getvalue())
    plt.close(fig)
    return Path(path)
