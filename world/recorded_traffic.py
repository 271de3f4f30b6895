"""A recorded multi-vehicle trace (a platoon): every vehicle's speed and the spacing to the one
ahead, at common time stamps. The FHWA platoon file `data/traffic/fhwa_acc_platoon_10hz.csv`
has this shape (`Time`, `Speed1..5`, `IVS1..4`; its followers were driven by adaptive cruise
control); any CSV with a time column, n speed columns (leader first) and n - 1 spacing columns
(bumper-to-bumper gap between vehicle i and i + 1, m) works.

Stations: the leader's is its integrated recorded speed (trapezoid); every follower's is the
station of the vehicle ahead minus the recorded spacing and half of both lengths, so the
recorded spacings are reproduced exactly ("keep the spacing"). Speeds and accelerations are the
recorded speeds (smoothed as `world.traffic.SpeedTrace` does). Where a pair's spacing and its
integrated speed difference disagree, `spacing_checks` says by how much.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjdrive.world.traffic import RecordedMotion, SpeedTrace, TraceError

FHWA_COLUMNS = (
    "Time",
    ("Speed1", "Speed2", "Speed3", "Speed4", "Speed5"),
    ("IVS1", "IVS2", "IVS3", "IVS4"),
)


@dataclass(frozen=True, slots=True)
class SpacingCheck:
    """Spacing of pair (i, i + 1) against the integral of v_i - v_{i+1}, from the first sample:
    the largest and the final difference (m) and the RMS of the rate difference (m/s)."""

    pair: tuple[int, int]
    max_abs_m: float
    final_m: float
    rate_rms_mps: float

    def describe(self) -> str:
        a, b = self.pair
        return (
            f"recorded pair {a}-{b}: spacing and integrated speeds disagree by up to "
            f"{self.max_abs_m:.2f} m ({self.final_m:+.2f} m at the end, rate RMS "
            f"{self.rate_rms_mps:.3f} m/s); the spacing is kept"
        )


@dataclass(frozen=True, slots=True)
class RecordedPlatoon:
    """Speeds (n vehicles, leader first) and spacings (n - 1) at `time_s`."""

    time_s: np.ndarray
    speeds_mps: np.ndarray  # (n, T), raw recorded
    spacings_m: np.ndarray  # (n - 1, T)
    source: str = "<arrays>"

    def __post_init__(self) -> None:
        n, count = self.speeds_mps.shape
        if n < 2 or self.spacings_m.shape != (n - 1, count) or self.time_s.shape != (count,):
            raise TraceError(f"{self.source}: needs >= 2 speeds and one spacing fewer, same length")
        if not np.all(np.diff(self.time_s) > 0.0):
            raise TraceError(f"{self.source}: time must strictly increase")
        if not (np.all(np.isfinite(self.speeds_mps)) and np.all(self.speeds_mps >= 0.0)):
            raise TraceError(f"{self.source}: speeds must be finite and >= 0 m/s")
        if not (np.all(np.isfinite(self.spacings_m)) and np.all(self.spacings_m > 0.0)):
            raise TraceError(f"{self.source}: spacings must be finite and > 0 m")

    @property
    def count(self) -> int:
        return int(self.speeds_mps.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    def trace(self, index: int, *, smoothing_s: float = 1.0) -> SpeedTrace:
        """Vehicle `index`'s (0 = leader) speed trace, smoothed."""
        return SpeedTrace.from_arrays(
            time_s=self.time_s, speed_mps=self.speeds_mps[index], smoothing_s=smoothing_s,
            source=f"{self.source} vehicle {index + 1}",
        )  # fmt: skip

    def stations_m(self, lengths_m: float | tuple[float, ...] = 4.8) -> np.ndarray:
        """Centre stations (n, T): the leader's integrated speed, followers by spacing."""
        lengths = np.broadcast_to(np.asarray(lengths_m, dtype=float), (self.count,))
        v = self.speeds_mps[0]
        lead = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(self.time_s))])
        out = np.empty_like(self.speeds_mps)
        out[0] = lead
        for i in range(1, self.count):
            out[i] = out[i - 1] - self.spacings_m[i - 1] - 0.5 * (lengths[i - 1] + lengths[i])
        return out

    def motions(
        self, *, lengths_m: float | tuple[float, ...] = 4.8, smoothing_s: float = 1.0
    ) -> tuple[RecordedMotion, ...]:
        """One `RecordedMotion` per vehicle (stations by spacing, smoothed recorded speeds)."""
        stations = self.stations_m(lengths_m)
        out = []
        for i in range(self.count):
            tr = self.trace(i, smoothing_s=smoothing_s)
            out.append(RecordedMotion(self.time_s, stations[i], tr.speed_mps, tr.accel_mps2))
        return tuple(out)

    def spacing_checks(self) -> tuple[SpacingCheck, ...]:
        out = []
        dt = np.diff(self.time_s)
        for i in range(self.count - 1):
            vr = self.speeds_mps[i] - self.speeds_mps[i + 1]
            integ = np.concatenate([[0.0], np.cumsum(0.5 * (vr[1:] + vr[:-1]) * dt)])
            diff = self.spacings_m[i] - self.spacings_m[i, 0] - integ
            rate = np.gradient(self.spacings_m[i], self.time_s) - vr
            out.append(
                SpacingCheck(
                    pair=(i + 1, i + 2),
                    max_abs_m=float(np.max(np.abs(diff))),
                    final_m=float(diff[-1]),
                    rate_rms_mps=float(np.sqrt(np.mean(rate**2))),
                )
            )
        return tuple(out)


def _index(header: list[str], name: str, path: Path, kind: str) -> int:
    lower = [h.strip().lower() for h in header]
    if name.strip().lower() not in lower:
        raise TraceError(f"{path}: no {kind} column {name!r}; columns are {header}")
    return lower.index(name.strip().lower())


def load_recorded_platoon(
    path: str | Path,
    *,
    time_column: str = FHWA_COLUMNS[0],
    speed_columns: tuple[str, ...] = FHWA_COLUMNS[1],
    spacing_columns: tuple[str, ...] = FHWA_COLUMNS[2],
) -> RecordedPlatoon:
    """Read a platoon CSV with a header (defaults: the FHWA file's column names)."""
    path = Path(path)
    if not path.is_file():
        raise TraceError(f"{path}: recorded-traffic file not found")
    if len(speed_columns) < 2 or len(spacing_columns) != len(speed_columns) - 1:
        raise TraceError(
            f"{path}: give >= 2 speed columns and one spacing column fewer, got "
            f"{len(speed_columns)} speeds and {len(spacing_columns)} spacings"
        )
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r]
    if len(rows) < 3:
        raise TraceError(f"{path}: needs a header row and at least two data rows")
    header = rows[0]
    names = (time_column, *speed_columns, *spacing_columns)
    kinds = ("time", *["speed"] * len(speed_columns), *["spacing"] * len(spacing_columns))
    idx = [_index(header, n, path, k) for n, k in zip(names, kinds, strict=True)]
    data = np.empty((len(rows) - 1, len(idx)))
    for line, row in enumerate(rows[1:], start=2):
        for j, col in enumerate(idx):
            try:
                data[line - 2, j] = float(row[col])
            except (ValueError, IndexError):
                got = row[col] if col < len(row) else "<missing>"
                raise TraceError(
                    f"{path}:{line}: column {header[col]!r} must be a number, got {got!r}"
                ) from None
    n = len(speed_columns)
    return RecordedPlatoon(
        time_s=data[:, 0],
        speeds_mps=data[:, 1 : 1 + n].T.copy(),
        spacings_m=data[:, 1 + n :].T.copy(),
        source=str(path),
    )
