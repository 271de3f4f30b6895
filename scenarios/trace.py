"""A column store of everything a run records, shared by metrics, report and recording.

Channels are named by their entity path (`truth/speed_kph`, `commands/steering_wheel_deg`);
`pair()` logs an estimate beside its ground truth in one call, as
`pairs/<name>/estimate` and `pairs/<name>/truth` (and `pairs/<name>/std`, the estimate's 1-sigma
from the filter's covariance, where the estimator gives one), so that the recording and the
report always show them together. `static` holds what a run records once (the ego's geometry
from its compiled model, `scenarios.ego_geometry`). Rows are appended at the record rate; a
channel missing in a row is NaN.

Storage is compact (issue 15: a run's memory must not grow beyond a small cost per simulated
second): every scalar column and every vector channel is a growing `array.array('d')`, 8 bytes
a value (a list of Python floats costs 32), and a row touches only the channels it logs.
"""

from __future__ import annotations

import math
from array import array
from typing import Any

import numpy as np

_NAN_BLOCK = array("d", [math.nan]) * 1024


_PAIR_NAMES: dict[str, tuple[str, str, str]] = {}


def _pair_names(name: str) -> tuple[str, str, str]:
    """The channel names of `Trace.pair(name)` (made once per name)."""
    names = _PAIR_NAMES[name] = (
        f"pairs/{name}/estimate",
        f"pairs/{name}/truth",
        f"pairs/{name}/std",
    )
    return names


def _pad(column: array, length: int) -> None:
    """Extend `column` with NaN up to `length` values."""
    while len(column) < length:
        column.extend(_NAN_BLOCK[: length - len(column)])


class _VectorChannel:
    """One vector channel: its row times and its values, flattened, of one fixed shape (a
    channel whose shape changes keeps a list of its vectors instead: `Trace.vectors` then
    stacks them, a 1-D vector whose length changes NaN-padded to the longest: the RHSC's
    predicted path, whose N follows the speed)."""

    __slots__ = ("times", "values", "shape", "ragged")

    def __init__(self) -> None:
        self.times = array("d")
        self.values = array("d")
        self.shape: tuple[int, ...] | None = None
        self.ragged: list[np.ndarray] | None = None

    def append(self, time_s: float, value: np.ndarray) -> None:
        if self.ragged is None and self.shape in (None, value.shape):
            self.times.append(time_s)
            self.shape = value.shape
            self.values.frombytes(np.ascontiguousarray(value).tobytes())
            return
        if self.ragged is None:
            self.ragged = list(self.stacked())  # the rows so far, before this one's time
        self.times.append(time_s)
        self.ragged.append(value)

    def stacked(self) -> np.ndarray:
        if self.ragged is not None:
            if all(v.ndim == 1 for v in self.ragged):
                out = np.full((len(self.ragged), max(v.size for v in self.ragged)), np.nan)
                for row, v in zip(out, self.ragged, strict=True):
                    row[: v.size] = v
                return out
            return np.stack(self.ragged)
        flat = np.frombuffer(self.values, dtype=float).copy()
        return flat.reshape((len(self.times), *(self.shape or (0,))))


class Trace:
    def __init__(self) -> None:
        self._time = array("d")
        self._columns: dict[str, array] = {}
        self._vectors: dict[str, _VectorChannel] = {}
        self._row: dict[str, float] = {}
        # the last flushed row's channel names and columns: a row with the same names in the
        # same order (the usual case) appends without a lookup or a length check
        self._row_keys: tuple[str, ...] = ()
        self._row_columns: list[array] = []
        self.events: list[tuple[float, str]] = []
        self.static: dict[str, Any] = {}

    def begin_row(self, time_s: float) -> None:
        self._flush_row()
        self._time.append(float(time_s))

    def scalar(self, name: str, value: float) -> None:
        self._row[name] = float(value)

    def pair(self, name: str, *, estimate: float, truth: float, std: float | None = None) -> None:
        """Log an estimate beside its ground truth (and its 1-sigma, if the estimator has one)."""
        names = _PAIR_NAMES.get(name) or _pair_names(name)
        row = self._row
        row[names[0]] = float(estimate)
        row[names[1]] = float(truth)
        if std is not None:
            row[names[2]] = float(std)

    def vector(self, name: str, value: np.ndarray) -> None:
        """A fixed-size vector channel (poses, predicted paths), stamped with the row's time."""
        channel = self._vectors.get(name)
        if channel is None:
            channel = self._vectors[name] = _VectorChannel()
        channel.append(self._time[-1], np.asarray(value, dtype=float))

    def event(self, time_s: float, text: str) -> None:
        self.events.append((float(time_s), text))

    def _flush_row(self) -> None:
        if not self._time:
            return
        row = self._row
        self._row = {}
        keys = tuple(row)
        if keys == self._row_keys:  # every column was appended by the previous row: length n
            for column, value in zip(self._row_columns, row.values(), strict=True):
                column.append(value)
            return
        n = len(self._time) - 1  # the row being closed; columns it skips are padded lazily
        columns = self._columns
        for name, value in row.items():
            column = columns.get(name)
            if column is None:
                column = columns[name] = array("d")
            if len(column) < n:
                _pad(column, n)
            column.append(value)
        self._row_keys, self._row_columns = keys, [columns[name] for name in keys]

    def finish(self) -> None:
        """Close the current row (call before reading)."""
        self._flush_row()
        n = len(self._time)
        for column in self._columns.values():
            _pad(column, n)

    @property
    def time_s(self) -> np.ndarray:
        return np.array(self._time)

    def names(self) -> list[str]:
        return sorted(self._columns)

    def vector_names(self) -> list[str]:
        return sorted(self._vectors)

    def __contains__(self, name: str) -> bool:
        return name in self._columns

    def column(self, name: str) -> np.ndarray:
        if name not in self._columns:
            raise KeyError(f"trace has no channel '{name}'")
        values = np.array(self._columns[name], dtype=float)
        n = len(self._time)
        if values.size < n:
            values = np.concatenate([values, np.full(n - values.size, np.nan)])
        return values

    def vectors(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times, stacked vectors) of the rows in which the vector channel was logged."""
        channel = self._vectors.get(name)
        if channel is None:
            return np.array([]), np.empty((0,))
        return np.array(channel.times), channel.stacked()

    def nbytes(self) -> int:
        """Bytes held by the columns and vectors (what grows with a run's duration)."""
        size = self._time.itemsize * len(self._time)
        size += sum(c.itemsize * len(c) for c in self._columns.values())
        for channel in self._vectors.values():
            size += 8 * (len(channel.times) + len(channel.values))
            size += sum(v.nbytes for v in channel.ragged or ())
        return size

    def __len__(self) -> int:
        return len(self._time)
