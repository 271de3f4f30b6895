"""NaN-aware averaging of the 100 Hz bus samples over one dual-UKF step (docs/dual-ukf.md §5)."""

from __future__ import annotations

from math import isfinite, nan

import numpy as np

from mjdrive.vehicle.bus import SensorSample, as_floats

# channels of the packed vector
FX, FY, YAW, W0, STEER, TORQUE, WE, WT, BRAKE = 0, 1, 2, 3, 7, 8, 9, 10, 11
N_CHANNELS = 12


def channels(s: SensorSample) -> list[float]:
    """The channels the estimator uses, as Python floats (wheel speeds at W0..W0+3)."""
    fx, fy = as_floats(s.specific_force_mps2)[:2]
    fl, fr, rl, rr = as_floats(s.wheel_speed_mps)
    return [
        fx,
        fy,
        float(s.yaw_rate_radps),
        fl,
        fr,
        rl,
        rr,
        float(s.steering_wheel_angle_rad),
        float(s.engine_torque_nm),
        float(s.engine_speed_radps),
        float(s.turbine_speed_radps),
        float(s.brake_pressure_bar),
    ]


def pack(s: SensorSample) -> np.ndarray:
    """`channels` as one vector."""
    return np.array(channels(s))


class SampleAverager:
    """Per-channel mean of the finite values since the last `take`; NaN where none was.

    Plain Python floats: twelve channels cost less this way than as numpy calls."""

    def __init__(self) -> None:
        self._sum = [0.0] * N_CHANNELS
        self._count = [0] * N_CHANNELS
        self._empty = True  # nothing added since the last `take`

    def add(self, sample: SensorSample) -> None:
        self._empty = False
        total, count = self._sum, self._count
        for i, v in enumerate(channels(sample)):
            if isfinite(v):
                total[i] += v
                count[i] += 1

    def take(self) -> list[float]:
        """The means (NaN for a channel without a finite value), and a fresh start."""
        avg = [t / n if n else nan for t, n in zip(self._sum, self._count, strict=True)]
        self._sum = [0.0] * N_CHANNELS
        self._count = [0] * N_CHANNELS
        self._empty = True
        return avg

    def add_and_take(self, sample: SensorSample) -> list[float]:
        """`add(sample)` then `take()`; with nothing added before, the one sample's channels as
        the sum and count of one would give them ((0 + v) / 1 = 0 + v; NaN where not finite)."""
        if not self._empty:
            self.add(sample)
            return self.take()
        return [0.0 + v if isfinite(v) else nan for v in channels(sample)]
