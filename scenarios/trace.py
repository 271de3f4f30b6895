"""A column store of everything a run records, shared by metrics, report and recording.

Channels are named by their entity path (`truth/speed_kph`, `commands/steering_wheel_deg`);
`pair()` logs an estimate beside its ground truth in one call, as
`pairs/<name>/estimate` and `pairs/<name>/truth` (and `pairs/<name>/std`, the estimate's 1-sigma
from the filter's covariance, where the estimator gives one), so that the recording and the
report always show them together. `static` holds what a run records once (the ego's geometry
from its compiled model, `scenarios.ego_geometry`). Rows are appended at the record rate; a
channel missing in a row is NaN.

Storage is compact (issue 15: a run's memory must not grow beyond a small cost per simulated
second): values live in growing `array.array('d')`s, 8 bytes a value (a list of Python floats
costs 32), and a row stores only the channels it logs. A row collects its names (one entry per
`scalar`/`scalars`/`pair` call) and values in two lists, without a dict; it is then stored
row-major under its layout (those names, in order: a channel logged twice in a row keeps its
first place and its last value, as a dict would), one `extend` of its values plus its row number
(the usual row has the previous row's layout: no lookup), and `column()` gathers a channel's
values from the layouts that hold it, NaN elsewhere.
"""

from __future__ import annotations

from array import array
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np

_PAIR_NAMES: dict[str, tuple[str, str, str]] = {}


def pair_channel_names(name: str) -> tuple[str, str, str]:
    """The channel names of `Trace.pair(name)`: estimate, truth, std (made once per name)."""
    names = _PAIR_NAMES.get(name)
    if names is None:
        names = _PAIR_NAMES[name] = (
            f"pairs/{name}/estimate",
            f"pairs/{name}/truth",
            f"pairs/{name}/std",
        )
    return names


class _Layout:
    """The rows that logged one tuple of channel names: their row numbers and their values,
    row-major (`values[r * width + j]` is channel j of the layout's r-th row)."""

    __slots__ = ("index", "take", "rows", "values")

    def __init__(self, key: tuple[str | tuple[str, ...], ...]) -> None:
        flat = [n for item in key for n in ((item,) if isinstance(item, str) else item)]
        last: dict[str, int] = {}
        for k, name in enumerate(flat):
            last[name] = k  # a repeated name: its first place, its last value
        self.index = {name: j for j, name in enumerate(last)}
        # the row's values to keep (None: all, no channel repeated)
        self.take = None if len(last) == len(flat) else list(last.values())
        self.rows = array("q")
        self.values = array("d")

    def store(self, row: int, values: list[float]) -> None:
        self.rows.append(row)
        take = self.take
        self.values.extend(values if take is None else [values[k] for k in take])

    def column(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(row numbers, values of channel j) of this layout's rows (copies)."""
        rows = np.frombuffer(self.rows, dtype=np.int64).copy()
        values = np.frombuffer(self.values, dtype=float).reshape(rows.size, len(self.index))
        return rows, values[:, j].copy()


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
        self._names: dict[str, None] = {}  # every scalar channel, in first-logged order
        self._layouts: dict[tuple[str | tuple[str, ...], ...], _Layout] = {}
        self._vectors: dict[str, _VectorChannel] = {}
        # the open row: a name (`scalar`) or a tuple of names (`scalars`, `pair`) per call, and
        # the values, flat
        self._row_names: list[str | tuple[str, ...]] = []
        self._row_values: list[float] = []
        # the last flushed row's names and layout: a row with the same names in the same order
        # (the usual case) is stored without a lookup
        self._row_keys: tuple[str | tuple[str, ...], ...] | None = None
        self._row_layout: _Layout | None = None
        self.events: list[tuple[float, str]] = []
        self.static: dict[str, Any] = {}

    def begin_row(self, time_s: float) -> None:
        self._flush_row()
        self._time.append(float(time_s))

    def scalar(self, name: str, value: float) -> None:
        self._row_names.append(name)
        self._row_values.append(float(value))

    def scalars(self, names: Sequence[str], values: Collection[float]) -> None:
        """`scalar(name, value)` for each pair in order (one call for a row's fixed channels:
        pass the same `names` tuple every row)."""
        if len(names) != len(values):
            raise ValueError(f"Trace.scalars: {len(names)} names for {len(values)} values")
        self._row_names.append(names if type(names) is tuple else tuple(names))
        self._row_values.extend(map(float, values))

    def pair(self, name: str, *, estimate: float, truth: float, std: float | None = None) -> None:
        """Log an estimate beside its ground truth (and its 1-sigma, if the estimator has one)."""
        names = _PAIR_NAMES.get(name) or pair_channel_names(name)
        if std is None:
            self._row_names.append(names[:2])
            self._row_values += (float(estimate), float(truth))
        else:
            self._row_names.append(names)
            self._row_values += (float(estimate), float(truth), float(std))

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
        keys, values = tuple(self._row_names), self._row_values
        self._row_names, self._row_values = [], []
        layout = self._row_layout
        if keys != self._row_keys or layout is None:
            layout = self._layouts.get(keys)
            if layout is None:
                layout = self._layouts[keys] = _Layout(keys)
                self._names.update(dict.fromkeys(layout.index))
            self._row_keys, self._row_layout = keys, layout
        layout.store(len(self._time) - 1, values)

    def finish(self) -> None:
        """Close the current row (call before reading)."""
        self._flush_row()

    @property
    def time_s(self) -> np.ndarray:
        return np.array(self._time)

    def names(self) -> list[str]:
        return sorted(self._names)

    def vector_names(self) -> list[str]:
        return sorted(self._vectors)

    def __contains__(self, name: str) -> bool:
        return name in self._names

    def column(self, name: str) -> np.ndarray:
        """One value per row (the open row's, before `finish`, and rows that skipped the
        channel: NaN)."""
        if name not in self._names:
            raise KeyError(f"trace has no channel '{name}'")
        out = np.full(len(self._time), np.nan)
        for layout in self._layouts.values():
            j = layout.index.get(name)
            if j is not None:
                rows, values = layout.column(j)
                out[rows] = values
        return out

    def vectors(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times, stacked vectors) of the rows in which the vector channel was logged."""
        channel = self._vectors.get(name)
        if channel is None:
            return np.array([]), np.empty((0,))
        return np.array(channel.times), channel.stacked()

    def nbytes(self) -> int:
        """Bytes held by the columns and vectors (what grows with a run's duration)."""
        size = self._time.itemsize * len(self._time)
        for layout in self._layouts.values():
            size += 8 * (len(layout.rows) + len(layout.values))
        for channel in self._vectors.values():
            size += 8 * (len(channel.times) + len(channel.values))
            size += sum(v.nbytes for v in channel.ragged or ())
        return size

    def __len__(self) -> int:
        return len(self._time)
