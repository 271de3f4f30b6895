"""A column store of everything a run records, shared by metrics, report and recording.

Channels are named by their entity path (`truth/speed_kph`, `commands/steering_wheel_deg`);
`pair()` logs an estimate beside its ground truth in one call, as
`pairs/<name>/estimate` and `pairs/<name>/truth` (and `pairs/<name>/std`, the estimate's 1-sigma
from the filter's covariance, where the estimator gives one), so that the recording and the
report always show them together. `static` holds what a run records once (the ego's geometry
from its compiled model, `scenarios.ego_geometry`). Rows are appended at the record rate; a
channel missing in a row is NaN.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np


class Trace:
    def __init__(self) -> None:
        self._time: list[float] = []
        self._columns: dict[str, list[float]] = defaultdict(list)
        self._vectors: dict[str, list[tuple[float, np.ndarray]]] = defaultdict(list)
        self._row: dict[str, float] = {}
        self.events: list[tuple[float, str]] = []
        self.static: dict[str, Any] = {}

    def begin_row(self, time_s: float) -> None:
        self._flush_row()
        self._time.append(float(time_s))

    def scalar(self, name: str, value: float) -> None:
        self._row[name] = float(value)

    def pair(self, name: str, *, estimate: float, truth: float, std: float | None = None) -> None:
        """Log an estimate beside its ground truth (and its 1-sigma, if the estimator has one)."""
        self._row[f"pairs/{name}/estimate"] = float(estimate)
        self._row[f"pairs/{name}/truth"] = float(truth)
        if std is not None:
            self._row[f"pairs/{name}/std"] = float(std)

    def vector(self, name: str, value: np.ndarray) -> None:
        """A fixed-size vector channel (poses, predicted paths), stamped with the row's time."""
        self._vectors[name].append((self._time[-1], np.asarray(value, dtype=float)))

    def event(self, time_s: float, text: str) -> None:
        self.events.append((float(time_s), text))

    def _flush_row(self) -> None:
        if not self._time:
            return
        n = len(self._time) - 1
        for name in set(self._columns) | set(self._row):
            column = self._columns[name]
            column.extend([np.nan] * (n - len(column)))
            column.append(self._row.get(name, np.nan))
        self._row = {}

    def finish(self) -> None:
        """Close the current row (call before reading)."""
        self._flush_row()
        n = len(self._time)
        for column in self._columns.values():
            column.extend([np.nan] * (n - len(column)))

    @property
    def time_s(self) -> np.ndarray:
        return np.asarray(self._time)

    def names(self) -> list[str]:
        return sorted(self._columns)

    def vector_names(self) -> list[str]:
        return sorted(self._vectors)

    def __contains__(self, name: str) -> bool:
        return name in self._columns

    def column(self, name: str) -> np.ndarray:
        if name not in self._columns:
            raise KeyError(f"trace has no channel '{name}'")
        values = np.asarray(self._columns[name], dtype=float)
        n = len(self._time)
        if values.size < n:
            values = np.concatenate([values, np.full(n - values.size, np.nan)])
        return values

    def vectors(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times, stacked vectors) of the rows in which the vector channel was logged."""
        rows = self._vectors.get(name, [])
        times = np.array([t for t, _ in rows])
        return times, (np.stack([v for _, v in rows]) if rows else np.empty((0,)))

    def __len__(self) -> int:
        return len(self._time)
