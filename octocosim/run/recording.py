"""Recording into preallocated chunks: rows appended every period without a Python object per row.

A long run records a few hundred thousand trajectory rows and a million
ground-truth rows.  Appending a small numpy array per row costs about a
hundred bytes of overhead each and a second copy when the rows are joined;
:class:`ChunkedTable` writes each row into a preallocated block instead and
hands the blocks to whoever reads them, one at a time or joined once.  With
``spill=True`` every full block goes to an anonymous temporary file (gone
when the table is, whatever ends the process), so only one block is ever
held in memory.
"""

from __future__ import annotations

import tempfile
from typing import Iterator, Sequence

import numpy as np

__all__ = ["ChunkedTable"]


class ChunkedTable:
    """Rows of named columns, appended into preallocated blocks of `chunk` rows.

    Parameters
    ----------
    columns : sequence of str
        Column names, in row order.
    dtype : numpy dtype
        One dtype for every column.
    chunk : int
        Rows per block.
    spill : bool
        Keep full blocks in an anonymous temporary file instead of in memory.

    Examples
    --------
    >>> tab = ChunkedTable(["t", "x"], chunk=2)
    >>> for k in range(3):
    ...     tab.append([0.1 * k, k])
    >>> len(tab), tab.column("x").tolist()
    (3, [0.0, 1.0, 2.0])
    >>> [b.shape for b in tab.blocks()]
    [(2, 2), (1, 2)]
    >>> spilled = ChunkedTable(["t", "x"], chunk=2, spill=True)
    >>> for k in range(5):
    ...     spilled.append([0.1 * k, k])
    >>> spilled.column("x").tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    True
    >>> spilled.rows(3)[:, 1].tolist()
    [3.0, 4.0]
    """

    def __init__(self, columns: Sequence[str], dtype=float, chunk: int = 16384, spill: bool = False):
        self.columns = list(columns)
        self.width = len(self.columns)
        self.dtype = np.dtype(dtype)
        self.chunk = int(chunk)
        self._full: list[np.ndarray] = []
        self._spilled = 0
        self._file = tempfile.TemporaryFile(prefix="octocosim-table-") if spill else None
        self._block = np.empty((self.chunk, self.width), dtype=self.dtype)
        self._fill = 0

    def __len__(self) -> int:
        return (len(self._full) + self._spilled) * self.chunk + self._fill

    def next_row(self) -> np.ndarray:
        """The next row's storage (a view to write into); counts as appended."""
        if self._fill == self.chunk:
            if self._file is not None:
                self._file.seek(0, 2)
                self._block.tofile(self._file)
                self._spilled += 1
            else:
                self._full.append(self._block)
                self._block = np.empty((self.chunk, self.width), dtype=self.dtype)
            self._fill = 0
        row = self._block[self._fill]
        self._fill += 1
        return row

    def append(self, values) -> None:
        """Append one row.

        Parameters
        ----------
        values : array_like, shape (columns,)
            The row's values, in column order.
        """
        self.next_row()[:] = values

    def open_block(self) -> tuple[np.ndarray, int]:
        """The current block and how many of its rows are filled, with room for at least one more.

        For writers that fill rows themselves (the compiled loop): they write
        rows ``fill, fill + 1, ...`` of the block, then call :meth:`filled`.
        """
        if self._fill == self.chunk:
            self.next_row()
            self._fill = 0
        return self._block, self._fill

    def filled(self, fill: int) -> None:
        """The current block's rows up to `fill` are now written.

        Parameters
        ----------
        fill : int
            Number of the block's rows now filled.
        """
        if not self._fill <= fill <= self.chunk:
            raise ValueError(f"fill {fill} outside {self._fill}..{self.chunk}")
        self._fill = int(fill)

    def blocks(self) -> Iterator[np.ndarray]:
        """The filled rows, block by block (views, no copy, of the blocks held in memory)."""
        size = self.chunk * self.width
        for k in range(self._spilled):
            self._file.seek(k * size * self.dtype.itemsize)
            yield np.fromfile(self._file, dtype=self.dtype, count=size).reshape(self.chunk, self.width)
        yield from self._full
        if self._fill:
            yield self._block[:self._fill]

    def rows(self, start: int) -> np.ndarray:
        """The rows from `start` to the last filled one, as one array (a copy).

        Parameters
        ----------
        start : int
            Index of the first row wanted.
        """
        size, n = self.chunk * self.width, len(self)
        start = max(0, min(int(start), n))
        parts, first = [], start // self.chunk
        in_file = self._spilled
        for k in range(first, (n + self.chunk - 1) // self.chunk):
            if k < in_file:
                self._file.seek(k * size * self.dtype.itemsize)
                b = np.fromfile(self._file, dtype=self.dtype, count=size).reshape(self.chunk, self.width)
            elif k - in_file < len(self._full):
                b = self._full[k - in_file]
            else:
                b = self._block[:self._fill]
            lo = start - k * self.chunk if k == first else 0
            parts.append(b[lo:])
        return np.concatenate(parts) if parts else np.zeros((0, self.width), dtype=self.dtype)

    def close(self) -> None:
        """Release the spill file, if any (the table is empty afterwards)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        self._full, self._spilled, self._fill = [], 0, 0

    def to_array(self) -> np.ndarray:
        """All rows as one ``(rows, columns)`` array (one copy)."""
        blocks = list(self.blocks())
        return np.concatenate(blocks) if blocks else np.zeros((0, self.width), dtype=self.dtype)

    def column(self, name: str) -> np.ndarray:
        """One column over all rows.

        Parameters
        ----------
        name : str
            The column's name.
        """
        k = self.columns.index(name)
        parts = [b[:, k] for b in self.blocks()]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=self.dtype)

    def index(self, name: str) -> int:
        """Position of column `name` in a row.

        Parameters
        ----------
        name : str
            The column's name.
        """
        return self.columns.index(name)
