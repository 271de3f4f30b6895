"""Sensor-fault injection on the bus: what a real car's sensors do when they misbehave.

A scenario lists faults under `sensors.faults` (docs/faults.md); each is a table with a `kind`,
a `channel`, a window `start_s` .. `start_s + duration_s` and the kind's own keys:

- `dropout`: the channel publishes nothing (NaN; gear -1) for the window;
- `stuck`: the channel freezes at `value` (or, without `value`, at its last sample before the
  window);
- `bias`: `value` (SI units of the channel) is added for the window (a bias step);
- `nan_burst`: bursts of NaN: each sample starts a burst with `probability`, lasting 1 ..
  `burst_samples` samples (seeded);
- `wheel_failure`: one wheel-speed sensor (`wheel`, a `WHEEL_ORDER` name) reads `value`
  (default 0 m/s, a broken ABS sensor; `nan` for silence);
- `radar_ghost`: with `probability` per radar sample the front track is replaced by a phantom
  (a new track id, range uniform in 5 .. `value` m, default 40 m, range rate N(0, 2 m/s));
- `radar_lost`: the radar loses its targets (front and front-of-front None) for the window;
- `lane_loss`: the camera loses the lane markings: offset and heading are NaN (the map's
  curvature preview stays).

Bus channels are those of `vehicle.sensor_config.CHANNELS`; `radar_*` faults use channel
`radar`, `lane_loss` channel `camera`. The injector sits between the sensors and the stack (it
lives in `vehicle/` beside them); randomness comes from the generator the scenario seed
spawns, so a seed reproduces a run. The stack never sees the fault list, only its effect.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mjdrive.vehicle.bus import WHEEL_ORDER, LanePreview, RadarSample, RadarTrack, SensorSample
from mjdrive.vehicle.sensor_config import CHANNELS

BUS_KINDS = ("dropout", "stuck", "bias", "nan_burst")
KINDS = (*BUS_KINDS, "wheel_failure", "radar_ghost", "radar_lost", "lane_loss")
_COMMON = ("kind", "channel", "start_s", "duration_s")
_KEYS: dict[str, tuple[str, ...]] = {
    "dropout": (),
    "stuck": ("value",),
    "bias": ("value",),
    "nan_burst": ("probability", "burst_samples"),
    "wheel_failure": ("wheel", "value"),
    "radar_ghost": ("probability", "value"),
    "radar_lost": (),
    "lane_loss": (),
}
_REQUIRED = {"bias": ("value",), "wheel_failure": ("wheel",)}
# channel -> (SensorSample field, vector index or None)
_FIELDS: dict[str, tuple[str, int | None]] = {
    "ax": ("specific_force_mps2", 0),
    "ay": ("specific_force_mps2", 1),
    "az": ("specific_force_mps2", 2),
    "yaw_rate": ("yaw_rate_radps", None),
    "roll_rate": ("roll_rate_radps", None),
    "wheel_speed": ("wheel_speed_mps", None),
    "steering_wheel_angle": ("steering_wheel_angle_rad", None),
    "engine_speed": ("engine_speed_radps", None),
    "turbine_speed": ("turbine_speed_radps", None),
    "engine_torque": ("engine_torque_nm", None),
    "brake_pressure": ("brake_pressure_bar", None),
    "gear": ("gear", None),
}
GHOST_TRACK_BASE = 100_000  # phantom track ids start here


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One fault (module docstring). Times in s, `value` in the channel's SI unit."""

    kind: str
    channel: str
    start_s: float
    duration_s: float
    value: float | None = None
    probability: float = 0.3
    burst_samples: int = 5
    wheel: str = ""

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def active(self, time_s: float) -> bool:
        return self.start_s <= time_s < self.end_s

    @property
    def label(self) -> str:
        return f"{self.kind} on {self.channel}" + (f" ({self.wheel})" if self.wheel else "")


def _number(where: str, key: str, value, *, allow_nan: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"'{where}.{key}' must be a number, got {value!r}")
    if not (math.isfinite(value) or (allow_nan and value != value)):
        raise ValueError(f"'{where}.{key}' must be finite, got {value!r}")
    return float(value)


def parse_fault(entry: Mapping, where: str) -> FaultSpec:
    """One `sensors.faults` table -> FaultSpec; errors name `where.key` and the expected form."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"'{where}' must be a table {{kind = ..., channel = ..., ...}}")
    kind = entry.get("kind")
    if kind not in KINDS:
        raise ValueError(f"'{where}.kind' = {kind!r} is not one of {', '.join(KINDS)}")
    known = (*_COMMON, *_KEYS[kind])
    for key in entry:
        if key not in known:
            hint = difflib.get_close_matches(str(key), known, n=1)
            tip = f"; did you mean '{hint[0]}'?" if hint else ""
            raise ValueError(
                f"'{where}.{key}' is not a key of a '{kind}' fault{tip} (keys: {', '.join(known)})"
            )
    for key in ("channel", "start_s", "duration_s", *_REQUIRED.get(kind, ())):
        if key not in entry:
            raise ValueError(f"'{where}.{key}' is missing (a '{kind}' fault needs it)")
    channel = entry["channel"]
    channels = {"radar_ghost": ("radar",), "radar_lost": ("radar",), "lane_loss": ("camera",)}
    channels["wheel_failure"] = ("wheel_speed",)
    allowed = channels.get(kind, CHANNELS)
    if channel not in allowed:
        raise ValueError(f"'{where}.channel' = {channel!r} is not one of {', '.join(allowed)}")
    start = _number(where, "start_s", entry["start_s"])
    duration = _number(where, "duration_s", entry["duration_s"])
    if start < 0.0 or duration <= 0.0:
        raise ValueError(f"'{where}': start_s must be >= 0 and duration_s > 0")
    value = entry.get("value")
    if value is not None:
        value = _number(where, "value", value, allow_nan=kind in ("stuck", "wheel_failure"))
    if kind == "radar_ghost" and value is not None and value <= 5.0:
        raise ValueError(f"'{where}.value' (the ghost's maximum range) must exceed 5 m")
    probability = _number(where, "probability", entry.get("probability", 0.3))
    if not 0.0 < probability <= 1.0:
        raise ValueError(f"'{where}.probability' must lie in (0, 1], got {probability}")
    burst = entry.get("burst_samples", 5)
    if isinstance(burst, bool) or not isinstance(burst, int) or burst < 1:
        raise ValueError(f"'{where}.burst_samples' must be an integer >= 1, got {burst!r}")
    wheel = entry.get("wheel", "")
    if kind == "wheel_failure" and wheel not in WHEEL_ORDER:
        raise ValueError(f"'{where}.wheel' = {wheel!r} is not one of {', '.join(WHEEL_ORDER)}")
    return FaultSpec(kind, channel, start, duration, value, probability, burst, wheel)


def parse_faults(entries: Sequence, key: str = "sensors.faults") -> tuple[FaultSpec, ...]:
    """The scenario's fault list; a ValueError names the offending `key[i].field`."""
    if not isinstance(entries, list | tuple):
        raise ValueError(f"'{key}' must be a list of tables, got {entries!r}")
    return tuple(parse_fault(entry, f"{key}[{i}]") for i, entry in enumerate(entries))


class FaultInjector:
    """Applies the faults to each bus, radar and camera sample, in the scenario's order."""

    def __init__(self, faults: Sequence[FaultSpec], *, rng: np.random.Generator) -> None:
        self.faults = tuple(faults)
        self._rng = rng
        self._held: dict[int, object] = {}  # stuck faults: the frozen value, per fault index
        self._last: SensorSample | None = None
        self._burst_left = [0] * len(self.faults)
        self._next_ghost = GHOST_TRACK_BASE

    def active(self, time_s: float) -> list[FaultSpec]:
        return [f for f in self.faults if f.active(time_s)]

    def sample(self, sample: SensorSample) -> SensorSample:
        """The bus sample as the faulty sensors publish it."""
        out, t = sample, sample.time_s
        for i, f in enumerate(self.faults):
            if f.kind not in (*BUS_KINDS, "wheel_failure"):
                continue
            if f.kind == "nan_burst":  # the stream advances every sample: seeded and stable
                start_burst = self._rng.random() < f.probability
                length = int(self._rng.integers(1, f.burst_samples + 1))
                if f.active(t) and self._burst_left[i] == 0 and start_burst:
                    self._burst_left[i] = length
            if not f.active(t):
                continue
            out = self._apply(i, f, out)
        self._last = sample
        return out

    def _apply(self, i: int, f: FaultSpec, s: SensorSample) -> SensorSample:
        name, index = _FIELDS[f.channel]
        current = getattr(s, name)
        lost = -1 if f.channel == "gear" else math.nan
        if f.kind == "dropout":
            new = _set(current, index, lost)
        elif f.kind == "nan_burst":
            if self._burst_left[i] == 0:
                return s
            self._burst_left[i] -= 1
            new = _set(current, index, lost)
        elif f.kind == "stuck":
            if i not in self._held:
                before = getattr(self._last, name) if self._last is not None else current
                frozen = before if index is None else np.asarray(before)[index]
                self._held[i] = f.value if f.value is not None else np.copy(frozen)
            new = _set(current, index, self._held[i])
        elif f.kind == "bias":
            new = _shifted(current, index, f.value)
        else:  # wheel_failure
            new = _set(current, WHEEL_ORDER.index(f.wheel), 0.0 if f.value is None else f.value)
        if f.channel == "gear":
            new = int(new) if math.isfinite(float(new)) else -1
        return dataclasses.replace(s, **{name: new})

    def radar(self, radar: RadarSample) -> RadarSample:
        """The radar sample with lost targets and ghosts."""
        for f in self.faults:
            if f.kind == "radar_ghost":
                u, rng_u, rr = self._rng.random(), self._rng.random(), self._rng.standard_normal()
                if f.active(radar.time_s) and u < f.probability:
                    top = 40.0 if f.value is None else f.value
                    ghost = RadarTrack(
                        track_id=self._next_ghost,
                        range_m=5.0 + (top - 5.0) * rng_u,
                        range_rate_mps=2.0 * rr,
                        acceleration_mps2=0.0,
                        azimuth_rad=0.0,
                    )
                    self._next_ghost += 1
                    radar = dataclasses.replace(radar, front=ghost)
            elif f.kind == "radar_lost" and f.active(radar.time_s):
                radar = RadarSample(time_s=radar.time_s)
        return radar

    def preview(self, preview: LanePreview) -> LanePreview:
        """The camera's preview with the lane markings lost (the map's curvature stays)."""
        if any(f.kind == "lane_loss" and f.active(preview.time_s) for f in self.faults):
            return dataclasses.replace(
                preview, lateral_offset_m=math.nan, heading_error_rad=math.nan
            )
        return preview

    def record(self, trace, time_s: float) -> None:
        """`faults/active` (how many faults act now) and one 0/1 channel per fault kind."""
        active = self.active(time_s)
        trace.scalar("faults/active", float(len(active)))
        for kind in dict.fromkeys(f.kind for f in self.faults):
            trace.scalar(f"faults/{kind}", float(any(f.kind == kind for f in active)))


def _shifted(current, index: int | None, offset: float):
    """A copy of a scalar or vector field with `offset` added (to the whole vector for None)."""
    if isinstance(current, np.ndarray):
        out = np.array(current, dtype=float)
        out[slice(None) if index is None else index] += offset
        return out
    return current + offset


def _set(current, index: int | None, value):
    """A copy of a scalar or vector field with `value` put in (the whole vector for None)."""
    if isinstance(current, np.ndarray):
        out = np.array(current, dtype=float)
        if index is None:
            out[:] = value
        else:
            out[index] = value
        return out
    return value
