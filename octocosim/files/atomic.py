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
import secrets
from pathlib import Path
from typing import Any, Iterable, Iterator

__all__ = ["new_file_beside", "atomic_write", "write_json_atomic", "write_csv_atomic", "write_table_csv_atomic",
           "save_figure"]


def new_file_beside(path: str | os.PathLike, suffix: str = ".tmp") -> tuple[int, Path]:
    """Create a new, empty, hidden file with a unique name beside `path`: ``(fd open for writing, its path)``.

    Unlike :func:`tempfile.mkstemp` (mode 0600), the file gets the mode any
    tool's output gets, 0666 less the umask (0644 under the usual 022), so the
    file renamed into place is as readable as one written directly.

    Parameters
    ----------
    path : str or os.PathLike
        The file the temporary one stands in for; it is created in the same directory.
    suffix : str
        End of the temporary file's name.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> fd, tmp = new_file_beside(d / "a.txt")
    >>> os.close(fd)
    >>> tmp.parent == d and tmp.name.startswith(".a.txt.") and tmp.name.endswith(".tmp")
    True
    """
    path = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0) | getattr(os, "O_NOFOLLOW", 0)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}{suffix}"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no unused temporary name beside {path}")  # pragma: no cover


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file beside `path` and move it into place on success.

    Nothing is left at `path` if the block raises (or is interrupted).  The
    file's mode follows the umask, as a plain ``open(path, "w")`` would give.

    Parameters
    ----------
    path : str or os.PathLike
        The target; missing parent directories are created.
    mode : str
        Mode of the file object yielded, as for :func:`open` (``"w"`` or ``"wb"``).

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
    fd, tmp = new_file_beside(path)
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
    """Write `data` as indented JSON, atomically; returns the path.

    Parameters
    ----------
    path : str or os.PathLike
        The target.
    data : object
        JSON-serialisable data; numpy arrays and scalars and paths are converted.
    """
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

    Parameters
    ----------
    path : str or os.PathLike
        The target.
    header : list of str
        Column names.
    rows : iterable of sequence
        The rows, each as many values as `header` has names.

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


def write_table_csv_atomic(path: str | os.PathLike, header: list[str], blocks: Iterable) -> Path:
    """Write a numeric table as CSV, atomically: the same text as :func:`write_csv_atomic` of its rows.

    A run's trajectory has 10^5 rows of hundreds of floats: one ``%`` per row, not a format call per
    value.

    Parameters
    ----------
    path : str or os.PathLike
        The target.
    header : list of str
        Column names.
    blocks : iterable of array_like, shape (rows, len(header))
        The table in blocks of rows, floats.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> rows = np.array([[1.0, 1 / 3], [-0.0, float("nan")]])
    >>> a = write_table_csv_atomic(d / "a.csv", ["a", "b"], [rows[:1], rows[1:]])
    >>> a.read_bytes() == write_csv_atomic(d / "b.csv", ["a", "b"], rows.tolist()).read_bytes()
    True
    """
    import numpy as np

    n = len(header)
    line = ",".join(["%.9g"] * n) + "\r\n"
    with atomic_write(path) as f:
        csv.writer(f).writerow(header)
        for b in blocks:
            b = np.asarray(b, dtype=float).reshape(-1, n)
            f.write("".join([line % tuple(r) for r in b.tolist()]))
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
