"""Preallocated per-tick trace: named float columns, one row per tick, written once at the end as CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class Recorder:
    """A (capacity, n_columns) float array filled row by row without allocation.

    Stations ask :meth:`cols` once at start-up for the slice of their named group and write into
    ``rec.row[slice]`` each tick; :meth:`advance` moves to the next row. When full, recording stops
    (counted in ``overflow``) rather than growing in the hot path.
    """

    def __init__(self, columns: list[str], capacity: int) -> None:
        if len(set(columns)) != len(columns):
            raise ValueError("duplicate trace column names")
        self.columns = list(columns)
        self.index = {c: i for i, c in enumerate(columns)}
        self.data = np.full((max(1, capacity), len(columns)), np.nan)
        self.n = 0
        self.overflow = 0
        self.row = self.data[0]

    def cols(self, first: str, count: int = 1) -> slice:
        """The slice of ``count`` consecutive columns starting at ``first``."""
        i = self.index[first]
        return slice(i, i + count)

    def advance(self) -> None:
        """Finish the current row."""
        if self.n + 1 < self.data.shape[0]:
            self.n += 1
            self.row = self.data[self.n]
        else:
            self.overflow += 1
            self.n = self.data.shape[0]

    def rows(self) -> np.ndarray:
        """The recorded rows (a view)."""
        return self.data[: min(self.n, self.data.shape[0])]

    def column(self, name: str) -> np.ndarray:
        return self.rows()[:, self.index[name]]

    def write_csv(self, path: str | Path) -> Path:
        """Write a header line and the rows (``%.9g``), loadable by ``pandas.read_csv``."""
        path = Path(path)
        np.savetxt(path, self.rows(), delimiter=",", header=",".join(self.columns), comments="", fmt="%.9g")
        return path


def vector_columns(prefix: str, names) -> list[str]:
    """``[prefix + n for n in names]``."""
    return [f"{prefix}{n}" for n in names]
