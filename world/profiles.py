"""Piecewise-cubic profiles in station s: OpenDRIVE elevation and superelevation records.

Each record i holds f(s) = a + b ds + c ds^2 + d ds^3 with ds = s - s_i for s_i <= s < s_{i+1}
(ASAM OpenDRIVE 1.6, sections 8.4.1 and 8.4.2). Before the first record its polynomial is
extrapolated. The friendly TOML forms (grade or bank stations, piecewise linear) are converted
here into exact cubic records.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CubicProfile:
    """Records sorted by strictly increasing `s_m`; `coefficients` has rows (a, b, c, d)."""

    s_m: np.ndarray
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "_s_list", [float(v) for v in self.s_m])
        object.__setattr__(self, "_s_tail", np.array(self.s_m[1:], dtype=float))
        object.__setattr__(self, "_rows", [tuple(map(float, r)) for r in self.coefficients])
        object.__setattr__(self, "_is_zero", not np.any(self.coefficients))  # a hot-path test

    @staticmethod
    def zero() -> CubicProfile:
        return CubicProfile(s_m=np.zeros(1), coefficients=np.zeros((1, 4)))

    def evaluate(self, s: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """Value (derivative 0), slope (1) or second derivative (2) at stations s."""
        s = np.asarray(s, dtype=float)
        # the record index, max(searchsorted(s_m, s) - 1, 0), in one call: the count of the
        # record starts after the first at or before s
        i = np.searchsorted(self._s_tail, s, side="right")
        rows = self.coefficients[i]  # one gather of the records' rows, then views of it
        a, b, c, d = rows[..., 0], rows[..., 1], rows[..., 2], rows[..., 3]
        u = s - self.s_m[i]
        if derivative == 0:
            return a + u * (b + u * (c + u * d))
        if derivative == 1:
            return b + u * (2.0 * c + 3.0 * d * u)
        if derivative == 2:
            return 2.0 * c + 6.0 * d * u
        raise ValueError("derivative must be 0, 1 or 2")

    def values_and_slopes(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`evaluate(s)` and `evaluate(s, 1)` of increasing stations `s` (a camera's preview)
        from one record lookup: when the first and the last station fall in the same record
        (the usual case: records are hundreds of metres long), by that record's Python-float
        coefficients, else by `evaluate`'s gather. The same arithmetic either way, so the same
        bits as `evaluate`."""
        s_list = self._s_list
        last = len(s_list) - 1
        i = min(max(bisect.bisect_right(s_list, s[0]) - 1, 0), last)
        if i == last or s[-1] < s_list[i + 1]:
            a, b, c, d = self._rows[i]
            u = s - s_list[i]
            return a + u * (b + u * (c + u * d)), b + u * (2.0 * c + 3.0 * d * u)
        return self.evaluate(s), self.evaluate(s, 1)

    def value_and_slope(self, s: float) -> tuple[float, float]:
        """Scalar fast path: f(s) and f'(s)."""
        i = min(max(bisect.bisect_right(self._s_list, s) - 1, 0), len(self._s_list) - 1)
        a, b, c, d = self._rows[i]
        u = s - self._s_list[i]
        return a + u * (b + u * (c + u * d)), b + u * (2.0 * c + 3.0 * d * u)

    @property
    def is_zero(self) -> bool:
        return self._is_zero


def elevation_from_grades(
    *, stations_m: np.ndarray, grades: np.ndarray, z0_m: float = 0.0
) -> CubicProfile:
    """Elevation whose slope dz/ds is piecewise linear through (station, grade) points.

    Between stations the grade varies linearly, so z is a parabola: the standard highway
    vertical curve. `grades` are slopes dz/ds (m/m), not angles. z(stations_m[0]) = z0_m.
    """
    s = np.asarray(stations_m, dtype=float)
    g = np.asarray(grades, dtype=float)
    rows = []
    z = z0_m
    for i in range(len(s) - 1):
        h = s[i + 1] - s[i]
        c = 0.5 * (g[i + 1] - g[i]) / h
        rows.append((z, g[i], c, 0.0))
        z = z + g[i] * h + c * h * h
    rows.append((z, g[-1], 0.0, 0.0))
    return CubicProfile(s_m=s.copy(), coefficients=np.array(rows))


def piecewise_linear(*, stations_m: np.ndarray, values: np.ndarray) -> CubicProfile:
    """A profile linear between (station, value) points and constant after the last one."""
    s = np.asarray(stations_m, dtype=float)
    v = np.asarray(values, dtype=float)
    rows = [(v[i], (v[i + 1] - v[i]) / (s[i + 1] - s[i]), 0.0, 0.0) for i in range(len(s) - 1)]
    rows.append((v[-1], 0.0, 0.0, 0.0))
    return CubicProfile(s_m=s.copy(), coefficients=np.array(rows))
