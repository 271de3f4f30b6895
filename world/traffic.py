"""Kinematic traffic along a road's station: each vehicle has a station s (its centre), a lane
offset t (positive left, ISO 8855), speed and acceleration. A vehicle is driven by a speed trace
(a CSV of time and speed) or by a car-following law (`world.car_following_laws`) reacting to the
nearest vehicle ahead in its lane. Cut-in and cut-out events move a vehicle laterally with a
smooth (quintic, zero lateral speed and acceleration at both ends) profile.

The runner maps (s, t) to world poses through the road geometry; this module knows no geometry.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjdrive.world.car_following_laws import FollowingLaw, Stimulus

TIME_COLUMNS = ("time_s", "time", "t", "cycsecs")
SPEED_COLUMNS = ("speed_mps", "speed", "v", "cycmps", "speed1")


MAX_TRACE_SPEED_MPS = 100.0  # 360 km/h: above any road vehicle's speed (a unit mistake)


class TraceError(ValueError):
    """A speed-trace file is invalid; the message names the file and the column."""


@dataclass(frozen=True, slots=True)
class SpeedTrace:
    """A speed-vs-time trace. Speed and acceleration are taken from the speed smoothed with a
    centred moving average of `smoothing_s` (measured traces are noisy); beyond the ends the
    end speeds are held with zero acceleration."""

    time_s: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    source: str = "<arrays>"

    @classmethod
    def from_arrays(
        cls, *, time_s, speed_mps, smoothing_s: float = 1.0, source: str = "<arrays>"
    ) -> SpeedTrace:
        t = np.asarray(time_s, dtype=float)
        v = np.asarray(speed_mps, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size < 2:
            raise TraceError(f"{source}: time and speed must be 1-D, equal length, >= 2 samples")
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)):
            raise TraceError(f"{source}: time column must be finite and strictly increasing")
        if not np.all(np.isfinite(v)) or np.any(v < 0.0) or np.any(v > MAX_TRACE_SPEED_MPS):
            raise TraceError(
                f"{source}: speed column must be finite and >= 0 m/s, at most "
                f"{MAX_TRACE_SPEED_MPS:g} m/s"
            )
        window = max(1, int(round(smoothing_s / float(np.median(np.diff(t))))))
        if window > 1:
            padded = np.pad(v, (window // 2, window - 1 - window // 2), mode="edge")
            v = np.convolve(padded, np.ones(window) / window, mode="valid")
        a = np.gradient(v, t)
        return cls(time_s=t, speed_mps=v, accel_mps2=a, source=source)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    def speed_at(self, time_s: float) -> float:
        return float(np.interp(time_s, self.time_s, self.speed_mps))

    def accel_at(self, time_s: float) -> float:
        return float(self.accels_at(time_s))

    def accels_at(self, time_s) -> np.ndarray:
        """Acceleration at each of `time_s`: zero beyond the ends, where the speed is held."""
        t = np.asarray(time_s, dtype=float)
        inside = (t >= self.time_s[0]) & (t <= self.time_s[-1])
        return np.where(inside, np.interp(t, self.time_s, self.accel_mps2), 0.0)


def _pick(header: list[str], wanted: str | None, options: tuple[str, ...], path, kind: str) -> int:
    lower = [h.strip().lower() for h in header]
    if wanted is not None:
        if wanted.strip().lower() not in lower:
            raise TraceError(f"{path}: no {kind} column {wanted!r}; columns are {header}")
        return lower.index(wanted.strip().lower())
    for name in options:
        if name in lower:
            return lower.index(name)
    raise TraceError(f"{path}: no {kind} column; expected one of {list(options)}, got {header}")


def load_speed_trace(
    path: str | Path,
    *,
    time_column: str | None = None,
    speed_column: str | None = None,
    smoothing_s: float = 1.0,
) -> SpeedTrace:
    """Read a CSV trace with a header: time in s, speed in m/s. Column names are matched
    case-insensitively; by default `time_s`/`time`/`t`/`cycSecs` and
    `speed_mps`/`speed`/`v`/`cycMps`/`Speed1` (the FHWA platoon leader)."""
    path = Path(path)
    if not path.is_file():
        raise TraceError(f"{path}: speed-trace file not found")
    with path.open(newline="", encoding="utf-8-sig") as fh:  # a BOM is not part of a name
        rows = list(csv.reader(fh))
    if len(rows) < 3:
        raise TraceError(f"{path}: needs a header row and at least two data rows")
    header = rows[0]
    it = _pick(header, time_column, TIME_COLUMNS, path, "time")
    iv = _pick(header, speed_column, SPEED_COLUMNS, path, "speed")
    times, speeds = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        for idx, out in ((it, times), (iv, speeds)):
            try:
                out.append(float(row[idx]))
            except (ValueError, IndexError):
                raise TraceError(
                    f"{path}:{line}: column {header[idx]!r} must be a number, got "
                    f"{row[idx] if idx < len(row) else '<missing>'!r}"
                ) from None
    t, v = np.array(times), np.array(speeds)
    if not np.all(np.diff(t) > 0.0):
        raise TraceError(f"{path}: column {header[it]!r} (time, s) must strictly increase")
    if not np.all(np.isfinite(v)) or np.any(v < 0.0) or np.any(v > MAX_TRACE_SPEED_MPS):
        raise TraceError(
            f"{path}: column {header[iv]!r} (speed, m/s) must be finite and >= 0, at most "
            f"{MAX_TRACE_SPEED_MPS:g} m/s"
        )
    return SpeedTrace.from_arrays(time_s=t, speed_mps=v, smoothing_s=smoothing_s, source=str(path))


@dataclass(frozen=True, slots=True)
class RecordedMotion:
    """A recorded station-vs-time motion (`world.recorded_traffic`): station of the vehicle's
    centre, speed and acceleration at `time_s`. The station comes from recorded spacings, the
    speed from the recorded speeds, so the two need not integrate into each other exactly."""

    time_s: np.ndarray
    station_m: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray

    def at(self, time_s: float) -> tuple[float, float, float]:
        """Station, speed and acceleration at `time_s` (ends held, zero acceleration beyond)."""
        t = self.time_s
        i = min(max(int(np.searchsorted(t, time_s)), 1), t.size - 1)
        w = min(max((time_s - t[i - 1]) / (t[i] - t[i - 1]), 0.0), 1.0)

        def lerp(y: np.ndarray) -> float:
            return float(y[i - 1] + w * (y[i] - y[i - 1]))

        a = lerp(self.accel_mps2) if t[0] <= time_s <= t[-1] else 0.0
        return lerp(self.station_m), lerp(self.speed_mps), a


@dataclass(frozen=True, slots=True)
class LaneChange:
    """Move to lane offset `target_offset_m` starting at `start_time_s` over `duration_s`
    (a cut-in into the ego lane has target 0; a cut-out has target +/- lane width)."""

    start_time_s: float
    duration_s: float
    target_offset_m: float

    def __post_init__(self) -> None:
        if not self.duration_s > 0.0:
            raise ValueError(f"LaneChange.duration_s must be > 0, got {self.duration_s}")


def _smoothstep(u: float) -> tuple[float, float]:
    """Quintic 0->1 profile and its derivative in u."""
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Snapshot of one traffic vehicle; `heading_rad` is relative to the lane direction."""

    vehicle_id: int
    s_m: float
    t_m: float
    speed_mps: float
    accel_mps2: float
    lateral_speed_mps: float
    heading_rad: float
    length_m: float


@dataclass
class TrafficVehicle:
    """One kinematic vehicle. Give exactly one of `trace`, `law` or `motion` (a recorded
    station; `s_m` is then an offset added to it, so the ego can sit anywhere on the road)."""

    vehicle_id: int
    s_m: float
    t_m: float = 0.0
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    length_m: float = 4.8
    trace: SpeedTrace | None = None
    trace_time_offset_s: float = 0.0
    law: FollowingLaw | None = None
    motion: RecordedMotion | None = None
    lane_changes: tuple[LaneChange, ...] = ()
    lateral_speed_mps: float = field(default=0.0, init=False)
    _lane_from: float = field(default=0.0, init=False, repr=False)
    _active: LaneChange | None = field(default=None, init=False, repr=False)
    _origin_m: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self) -> None:
        if sum(x is not None for x in (self.trace, self.law, self.motion)) != 1:
            raise ValueError(
                f"TrafficVehicle {self.vehicle_id}: give exactly one of trace, law, motion"
            )
        self._origin_m = self.s_m
        if self.motion is not None:
            ds, self.speed_mps, self.accel_mps2 = self.motion.at(self.trace_time_offset_s)
            self.s_m = self._origin_m + ds
        if self.trace is not None:
            self.speed_mps = self.trace.speed_at(self.trace_time_offset_s)
            self.accel_mps2 = self.trace.accel_at(self.trace_time_offset_s)

    def state(self) -> VehicleState:
        heading = math.atan2(self.lateral_speed_mps, max(self.speed_mps, 0.1))
        return VehicleState(
            self.vehicle_id, self.s_m, self.t_m, self.speed_mps, self.accel_mps2,
            self.lateral_speed_mps, heading, self.length_m,
        )  # fmt: skip

    def _lateral(self, time_s: float) -> None:
        for change in self.lane_changes:
            if self._active is None and change.start_time_s <= time_s < (
                change.start_time_s + change.duration_s
            ):
                self._active, self._lane_from = change, self.t_m
        c = self._active
        if c is None:
            self.lateral_speed_mps = 0.0
            return
        shape, rate = _smoothstep((time_s - c.start_time_s) / c.duration_s)
        self.t_m = self._lane_from + (c.target_offset_m - self._lane_from) * shape
        self.lateral_speed_mps = (c.target_offset_m - self._lane_from) * rate / c.duration_s
        if time_s >= c.start_time_s + c.duration_s:
            self.t_m, self.lateral_speed_mps, self._active = c.target_offset_m, 0.0, None


@dataclass
class Traffic:
    """All traffic vehicles; `step(dt_s)` advances them together from the states at the step
    start. A vehicle's leader is the nearest vehicle ahead whose lane offset is within
    `lane_half_width_m` of its own."""

    vehicles: list[TrafficVehicle]
    lane_half_width_m: float = 1.75
    time_s: float = 0.0

    def __post_init__(self) -> None:
        ids = [v.vehicle_id for v in self.vehicles]
        if len(set(ids)) != len(ids):
            raise ValueError(f"Traffic: vehicle ids must be unique, got {ids}")

    def states(self) -> list[VehicleState]:
        return [v.state() for v in self.vehicles]

    def leader_of(self, vehicle: TrafficVehicle) -> TrafficVehicle | None:
        ahead = [
            o for o in self.vehicles
            if o is not vehicle and o.s_m > vehicle.s_m
            and abs(o.t_m - vehicle.t_m) < self.lane_half_width_m
        ]  # fmt: skip
        return min(ahead, key=lambda o: o.s_m) if ahead else None

    def step(self, dt_s: float) -> None:
        accels = []
        for v in self.vehicles:
            if v.law is None:  # trace or recorded motion
                accels.append(None)
                continue
            lead = self.leader_of(v)
            stim = Stimulus(time_s=self.time_s, speed_mps=v.speed_mps, accel_mps2=v.accel_mps2)
            if lead is not None:
                stim = Stimulus(
                    time_s=self.time_s,
                    speed_mps=v.speed_mps,
                    accel_mps2=v.accel_mps2,
                    gap_m=lead.s_m - v.s_m - 0.5 * (lead.length_m + v.length_m),
                    lead_speed_mps=lead.speed_mps,
                    lead_accel_mps2=lead.accel_mps2,
                )
            accels.append(v.law.acceleration(stim, dt_s=dt_s))
        t_next = self.time_s + dt_s
        for v, a in zip(self.vehicles, accels, strict=True):
            if v.motion is not None:  # recorded: station from the recorded spacings
                ds, v.speed_mps, v.accel_mps2 = v.motion.at(t_next + v.trace_time_offset_s)
                v.s_m = v._origin_m + ds
            elif a is None:  # trace-driven: trapezoidal station update
                v_next = v.trace.speed_at(t_next + v.trace_time_offset_s)
                v.s_m += 0.5 * (v.speed_mps + v_next) * dt_s
                v.speed_mps = v_next
                v.accel_mps2 = v.trace.accel_at(t_next + v.trace_time_offset_s)
            else:
                v_next = max(v.speed_mps + 0.5 * (v.accel_mps2 + a) * dt_s, 0.0)
                v.s_m += 0.5 * (v.speed_mps + v_next) * dt_s
                realised = a if v_next > 0.0 else (v_next - v.speed_mps) / dt_s
                v.speed_mps, v.accel_mps2 = v_next, realised
            v._lateral(t_next)
        self.time_s = t_next
