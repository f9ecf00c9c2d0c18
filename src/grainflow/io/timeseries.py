"""Scalar time series (energies, contact counts, ...) as CSV.

The file is plain comma-separated text with one header line of column
names. Each :meth:`TimeSeriesWriter.append` writes and flushes one complete
line, so the file can be followed while the run goes on and a crash loses at
most the line being written (a partial last line is removed when a writer
next opens the file).

Floats are written with ``%.10g`` (ten significant digits), integers
exactly; missing values as ``nan``.

The reduced series kept in ``validation/`` (e.g. ``sscp1_series``, the sediment
channel's ``les_rerun``) are the same format compressed with gzip (``*.csv.gz``);
:func:`read_timeseries` reads both.
"""

from __future__ import annotations

import gzip
import math
import numbers
import os
import pathlib

import numpy as np

from .rundir import atomic_write_text

__all__ = ["TimeSeriesWriter", "read_timeseries"]


def _format(value) -> str:
    """One CSV cell: integers exactly, everything else via ``%.10g``."""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, numbers.Integral):
        return str(int(value))
    return "%.10g" % float(value)


def _split(line: str) -> list[str]:
    return [cell.strip() for cell in line.rstrip("\r\n").split(",")]


class TimeSeriesWriter:
    """Append rows of named scalar values to a CSV file.

    Parameters
    ----------
    path : str or os.PathLike
        CSV file. Created with a header line if it does not exist or is
        empty; otherwise its header must name exactly ``columns`` (a
        restarted run appends to the file of the original run), or a subset
        of them (a file of a version with fewer columns: rewritten with the
        full header, the new columns ``nan`` in its rows).
    columns : sequence of str
        Column names, in file order. Names must be non-empty and contain no
        comma, quote or newline.

    Raises
    ------
    ValueError
        If ``columns`` is empty, contains duplicates or invalid names, or
        the header of an existing file names a column not in ``columns``.

    Examples
    --------
    >>> ts = TimeSeriesWriter(run_dir / "timeseries.csv", ["time", "kinetic_energy"])
    >>> ts.append({"time": 0.0, "kinetic_energy": 1.5e-3})
    """

    def __init__(self, path, columns):
        self._handle = None
        self.path = pathlib.Path(path)
        self.columns = [str(c) for c in columns]
        if not self.columns:
            raise ValueError("at least one column is required")
        if len(set(self.columns)) != len(self.columns):
            raise ValueError(f"duplicate column names in {self.columns}")
        for name in self.columns:
            if not name or any(ch in name for ch in ',"\r\n'):
                raise ValueError(f"invalid column name {name!r}")
        header = ",".join(self.columns) + "\n"
        if not self.path.exists() or self.path.stat().st_size == 0:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path, header)
        else:
            with open(self.path, encoding="utf-8", newline="") as handle:
                text = handle.read()
            existing = _split(text.split("\n", 1)[0])
            if existing != self.columns and set(existing) < set(self.columns):
                text = self._add_columns(text, existing)  # a file of an older version
            elif existing != self.columns:
                raise ValueError(f"{self.path} has columns {existing}, expected {self.columns}")
            if not text.endswith("\n"):
                # A crash interrupted the last line: drop it.
                cut = text.rfind("\n")
                atomic_write_text(self.path, text[: cut + 1] if cut >= 0 else header)

    def _add_columns(self, text, existing):
        """Rewrite (atomically) a file whose columns are a subset of ``self.columns`` (written
        by a version with fewer diagnostics) with the full header, its rows' missing cells
        ``nan``; a partial last line is dropped. Returns the new text."""
        lines = text.split("\n")[1:]
        complete = lines[:-1]  # the text after the last newline is empty or a partial line
        where = {name: i for i, name in enumerate(existing)}
        rows = []
        for line in complete:
            cells = _split(line)
            rows.append(",".join(cells[where[c]] if c in where else "nan"
                                 for c in self.columns))
        new = "\n".join([",".join(self.columns)] + rows) + "\n"
        atomic_write_text(self.path, new)
        return new

    def append(self, row: dict) -> None:
        """Write one row and flush it to the file.

        Parameters
        ----------
        row : dict
            Column name to value (numbers, NumPy scalars or booleans).
            Columns absent from ``row`` are written as ``nan``.

        Raises
        ------
        KeyError
            If ``row`` has a key that is not a column.
        """
        unknown = set(row) - set(self.columns)
        if unknown:
            raise KeyError(f"unknown columns {sorted(unknown)}; columns are {self.columns}")
        line = ",".join(_format(row[c]) if c in row else "nan" for c in self.columns) + "\n"
        if self._handle is None:
            self._handle = open(self.path, "a", encoding="utf-8", newline="")
        self._handle.write(line)
        self._handle.flush()

    def truncate_after(self, column: str, value: float) -> int:
        """Remove the rows whose ``column`` is greater than ``value``.

        Used when a run restarts from a checkpoint, e.g.
        ``truncate_after("time", t_checkpoint)``. The file is rewritten
        atomically; rows whose cell is ``nan`` or unreadable are kept.

        Parameters
        ----------
        column : str
            Column to compare.
        value : float
            Rows with ``row[column] > value`` are removed.

        Returns
        -------
        int
            Number of rows removed.
        """
        if column not in self.columns:
            raise KeyError(f"unknown column {column!r}; columns are {self.columns}")
        self.close()
        position = self.columns.index(column)
        with open(self.path, encoding="utf-8", newline="") as handle:
            lines = handle.read().splitlines(keepends=True)
        header, rows = lines[0], lines[1:]
        kept = []
        for line in rows:
            cells = _split(line)
            try:
                remove = len(cells) == len(self.columns) and float(cells[position]) > value
            except ValueError:
                remove = False
            if not remove:
                kept.append(line if line.endswith("\n") else line + "\n")
        if len(kept) != len(rows):
            atomic_write_text(self.path, header + "".join(kept))
        return len(rows) - len(kept)

    def close(self) -> None:
        """Close the file handle (reopened by the next :meth:`append`)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> "TimeSeriesWriter":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


def read_timeseries(path) -> dict[str, np.ndarray]:
    """Read a CSV written by :class:`TimeSeriesWriter`, or the same format
    compressed with gzip.

    Parameters
    ----------
    path : str or os.PathLike
        CSV file with a header line; a name ending in ``.gz`` is read
        through gzip.

    Returns
    -------
    dict of str to numpy.ndarray
        One float64 array per column, in header order (integers are exact
        up to 2**53). A last line without a newline (still being written,
        or cut off by a crash) and lines with the wrong number of cells are
        skipped; cells that are not numbers read as ``nan``.
    """
    opener = gzip.open if os.fspath(path).endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8", newline="") as handle:
        text = handle.read()
    lines = text.splitlines()
    if len(lines) > 1 and not text.endswith("\n"):
        lines.pop()  # being written right now, or cut off by a crash
    lines = [line for line in lines if line.strip()]
    if not lines:
        raise ValueError(f"{os.fspath(path)} is empty (no header line)")
    columns = _split(lines[0])
    values = []
    for line in lines[1:]:
        cells = _split(line)
        if len(cells) != len(columns):
            continue
        row = []
        for cell in cells:
            try:
                row.append(float(cell))
            except ValueError:
                row.append(math.nan)
        values.append(row)
    table = np.array(values, dtype=np.float64).reshape(len(values), len(columns))
    return {name: table[:, i].copy() for i, name in enumerate(columns)}
