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
from dataclasses import dataclass
from math import isfinite

import numpy as np

from mjdrive.vehicle.bus import WHEEL_ORDER, SensorSample, as_floats

_INERTIAL = {"ax": 0, "ay": 1, "az": 2, "yaw_rate": None, "roll_rate": None}
_FIELD = {"yaw_rate": "yaw_rate_radps", "roll_rate": "roll_rate_radps"}
_NAMES = tuple(_INERTIAL)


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
    set to NaN.

    Per-channel state lives in flat lists indexed like `_INERTIAL` (one loop of plain floats
    per sample: this runs at 100 Hz in every run); the liveness window is a ring of 0/1 with a
    running sum, the same arithmetic as a bounded deque."""

    def __init__(self, config: ScreenConfig | None = None) -> None:
        self.config = cfg = config or ScreenConfig()
        n = len(_INERTIAL)
        self._window = window = max(2, round(cfg.live_window_s * cfg.rate_hz))
        self._ring = [[0] * window for _ in range(n)]  # changed flags, oldest at `_pos`
        self._pos = [0] * n
        self._filled = [0] * n  # entries in the ring (up to `window`)
        self._changed_count = [0] * n  # sum of each ring, kept running
        self._last: list[float | None] = [None] * n
        self._repeats = [0] * n
        self._frozen = [False] * n
        self._frozen_after = max(1, round(cfg.frozen_s * cfg.rate_hz))
        self._live_need = cfg.live_fraction  # times the ring's fill
        self._tolerance_mps = cfg.wheel_tolerance_mps
        self._tolerance_ratio = cfg.wheel_tolerance_ratio
        self.flags: tuple[str, ...] = ()

    def _frozen_check(self, k: int, value: float) -> bool:
        """True when channel `k` (finite `value`) is stuck (see the module docstring)."""
        last = self._last[k]
        self._last[k] = value
        if last is None:
            return False
        changed = value != last
        frozen = self._frozen
        if changed:
            self._repeats[k] = repeats = 0
            frozen[k] = False
        else:
            self._repeats[k] = repeats = self._repeats[k] + 1
        count, filled, window = self._changed_count[k], self._filled[k], self._window
        live = filled == window and count >= self._live_need * filled
        if not frozen[k]:
            ring, pos = self._ring[k], self._pos[k]
            if filled == window:
                count -= ring[pos]
            else:
                self._filled[k] = filled + 1
            ring[pos] = 1 if changed else 0
            self._pos[k] = pos + 1 if pos + 1 < window else 0
            self._changed_count[k] = count + changed
        if repeats >= self._frozen_after and (live or frozen[k]):
            frozen[k] = True
        return frozen[k]

    def _wheel_outliers(self, wheels: list[float], complete: bool) -> list[int]:
        """The one wheel far from the median of the others (`complete`: all four finite)."""
        tolerance_mps, ratio = self._tolerance_mps, self._tolerance_ratio
        if complete:
            # all four finite: the median of the other three is the 3rd smallest of the four
            # for a wheel below it, else the 2nd (equal values where both apply)
            lowest, low, high, highest = sorted(wheels)
            # every wheel and its reference lie in [lowest, highest] and every tolerance is at
            # least the one of the smaller reference: a spread within that clears all four
            # (rounding is monotonic, so the float test implies each wheel's own)
            if highest - lowest <= tolerance_mps + ratio * min(abs(low), abs(high)):
                return []
            bad = []
            for i, w in enumerate(wheels):
                ref = high if w < high else low
                if abs(w - ref) > tolerance_mps + ratio * abs(ref):
                    bad.append(i)
            return bad if len(bad) == 1 else []
        bad = []
        for i in range(4):
            others = [w for j, w in enumerate(wheels) if j != i and isfinite(w)]
            if len(others) < 2 or not isfinite(wheels[i]):
                continue
            ref = statistics.median(others)
            tolerance = tolerance_mps + ratio * abs(ref)
            if abs(wheels[i] - ref) > tolerance:
                bad.append(i)
        return bad if len(bad) == 1 else []  # two or more disagreeing: cannot tell which

    def screen(self, sample: SensorSample) -> SensorSample:
        flags: list[str] = []
        force = sample.specific_force_mps2
        fx, fy, fz = as_floats(force)[:3]
        values = (fx, fy, fz, float(sample.yaw_rate_radps), float(sample.roll_rate_radps))
        changes: dict[str, float] = {}
        lasts, frozen, window = self._last, self._frozen, self._window
        repeats, rings, positions, filled, counts = (
            self._repeats, self._ring, self._pos, self._filled, self._changed_count
        )  # fmt: skip
        for k, value in enumerate(values):
            if not isfinite(value):
                flags.append(f"{_NAMES[k]} missing")
                continue
            last = lasts[k]
            if last is not None and value != last and not frozen[k]:
                # the usual sample, `_frozen_check` inlined: a moving channel, not frozen; its
                # repeat run restarts and the liveness ring takes a 1
                lasts[k] = value
                repeats[k] = 0
                ring, pos, count = rings[k], positions[k], counts[k]
                if filled[k] == window:
                    count -= ring[pos]
                else:
                    filled[k] += 1
                ring[pos] = 1
                positions[k] = pos + 1 if pos + 1 < window else 0
                counts[k] = count + 1
            elif self._frozen_check(k, value):
                name = _NAMES[k]
                flags.append(f"{name} frozen")
                index = _INERTIAL[name]
                if index is not None:
                    force = np.array(force, dtype=float)  # a copy: the sample stays unchanged
                    force[index] = math.nan
                else:
                    changes[_FIELD[name]] = math.nan
        wheels = as_floats(sample.wheel_speed_mps)
        complete = all(map(isfinite, wheels))
        if not complete:
            flags.append("wheel_speed missing")
        outliers = self._wheel_outliers(wheels, complete)
        for i in outliers:
            flags.append(f"wheel_speed {WHEEL_ORDER[i]} implausible")
            wheels[i] = math.nan
        if not flags:
            self.flags = ()
            return sample
        self.flags = tuple(flags)
        return dataclasses.replace(
            sample,
            specific_force_mps2=force,
            wheel_speed_mps=np.array(wheels) if outliers else sample.wheel_speed_mps,
            **changes,
        )
