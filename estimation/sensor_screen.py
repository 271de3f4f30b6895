"""Plausibility screen of the bus samples before the estimators and controllers use them.

Sees only `vehicle.bus.SensorSample`. Three checks, each a standard ECU signal-monitoring rule:

- missing: a non-finite value (a lost frame) is named;
- frozen: a *live* inertial channel (ax, ay, az, yaw_rate, roll_rate), one whose value changed
  in at least `live_fraction` of the last `live_window_s`, that then repeats the same value for
  `frozen_s` is declared stuck; a noisy, quantised MEMS signal never repeats that long, while a
  signal that was constant before (a noiseless simulation) is never called stuck;
- wheel outlier: a wheel speed further than `wheel_tolerance_mps` + `wheel_tolerance_ratio`
  times the median of the other three from that median (a failed ABS sensor reads 0).

A flagged value is replaced by NaN, so every consumer treats it as a missing sample (the UKF
then runs `update` without it, eq. 2.31 skipped for that component). A frozen channel stays
flagged until it changes again. `flags` names what was removed in the latest sample.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections import deque
from dataclasses import dataclass

import numpy as np

from mjdrive.vehicle.bus import WHEEL_ORDER, SensorSample

_INERTIAL = {"ax": 0, "ay": 1, "az": 2, "yaw_rate": None, "roll_rate": None}
_FIELD = {"yaw_rate": "yaw_rate_radps", "roll_rate": "roll_rate_radps"}


@dataclass(frozen=True, slots=True)
class ScreenConfig:
    frozen_s: float = 0.3
    live_window_s: float = 1.0
    live_fraction: float = 0.5
    wheel_tolerance_mps: float = 2.0
    wheel_tolerance_ratio: float = 0.1
    rate_hz: float = 100.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ScreenConfig.{f.name} must be finite and > 0, got {value}")


class SensorScreen:
    """Call `screen(sample)` with every bus sample; returns the sample with implausible values
    set to NaN."""

    def __init__(self, config: ScreenConfig | None = None) -> None:
        self.config = cfg = config or ScreenConfig()
        window = max(2, round(cfg.live_window_s * cfg.rate_hz))
        self._changes = {name: deque(maxlen=window) for name in _INERTIAL}
        self._changed_count = dict.fromkeys(_INERTIAL, 0)  # sum of each deque, kept running
        self._last: dict[str, float] = {}
        self._repeats = dict.fromkeys(_INERTIAL, 0)
        self._frozen: set[str] = set()
        self._frozen_after = max(1, round(cfg.frozen_s * cfg.rate_hz))
        self.flags: tuple[str, ...] = ()

    @staticmethod
    def _value(sample: SensorSample, name: str) -> float:
        index = _INERTIAL[name]
        if index is not None:
            return float(sample.specific_force_mps2[index])
        return float(getattr(sample, _FIELD[name]))

    def _frozen_check(self, name: str, value: float) -> bool:
        """True when the channel is stuck (see the module docstring)."""
        cfg, changes = self.config, self._changes[name]
        last = self._last.get(name)
        self._last[name] = value
        if last is None or not math.isfinite(value):
            return False
        changed = value != last
        if changed:
            self._repeats[name] = 0
            self._frozen.discard(name)
        else:
            self._repeats[name] += 1
        count = self._changed_count[name]
        live = len(changes) == changes.maxlen and count >= cfg.live_fraction * len(changes)
        if name not in self._frozen:
            if len(changes) == changes.maxlen:
                count -= changes[0]
            changes.append(changed)
            self._changed_count[name] = count + changed
        if self._repeats[name] >= self._frozen_after and (live or name in self._frozen):
            self._frozen.add(name)
        return name in self._frozen

    def _wheel_outliers(self, wheels: list[float]) -> list[int]:
        cfg, bad = self.config, []
        for i in range(4):
            others = [w for j, w in enumerate(wheels) if j != i and math.isfinite(w)]
            if len(others) < 2 or not math.isfinite(wheels[i]):
                continue
            ref = statistics.median(others)
            tolerance = cfg.wheel_tolerance_mps + cfg.wheel_tolerance_ratio * abs(ref)
            if abs(wheels[i] - ref) > tolerance:
                bad.append(i)
        return bad if len(bad) == 1 else []  # two or more disagreeing: cannot tell which

    def screen(self, sample: SensorSample) -> SensorSample:
        flags: list[str] = []
        force = sample.specific_force_mps2
        changes: dict[str, float] = {}
        for name, index in _INERTIAL.items():
            value = self._value(sample, name)
            if not math.isfinite(value):
                flags.append(f"{name} missing")
            elif self._frozen_check(name, value):
                flags.append(f"{name} frozen")
                if index is not None:
                    force = np.array(force, dtype=float)  # a copy: the sample stays unchanged
                    force[index] = math.nan
                else:
                    changes[_FIELD[name]] = math.nan
        wheels = [float(w) for w in sample.wheel_speed_mps]
        if not all(math.isfinite(w) for w in wheels):
            flags.append("wheel_speed missing")
        outliers = self._wheel_outliers(wheels)
        for i in outliers:
            flags.append(f"wheel_speed {WHEEL_ORDER[i]} implausible")
            wheels[i] = math.nan
        self.flags = tuple(flags)
        if not flags:
            return sample
        return dataclasses.replace(
            sample,
            specific_force_mps2=force,
            wheel_speed_mps=np.array(wheels) if outliers else sample.wheel_speed_mps,
            **changes,
        )
