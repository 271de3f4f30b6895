"""NaN-aware averaging of the 100 Hz bus samples over one dual-UKF step (docs/dual-ukf.md §5)."""

from __future__ import annotations

import numpy as np

from mjdrive.vehicle.bus import SensorSample

# channels of the packed vector
FX, FY, YAW, W0, STEER, TORQUE, WE, WT, BRAKE = 0, 1, 2, 3, 7, 8, 9, 10, 11
N_CHANNELS = 12


def pack(s: SensorSample) -> np.ndarray:
    """The channels the estimator uses, as one vector (wheel speeds at W0..W0+3)."""
    v = np.empty(N_CHANNELS)
    v[0:2] = s.specific_force_mps2[0:2]
    v[2] = s.yaw_rate_radps
    v[3:7] = s.wheel_speed_mps
    v[7:12] = (
        s.steering_wheel_angle_rad,
        s.engine_torque_nm,
        s.engine_speed_radps,
        s.turbine_speed_radps,
        s.brake_pressure_bar,
    )
    return v


class SampleAverager:
    """Per-channel mean of the finite values since the last `take`; NaN where none was."""

    def __init__(self) -> None:
        self._sum = np.zeros(N_CHANNELS)
        self._count = np.zeros(N_CHANNELS)

    def add(self, sample: SensorSample) -> None:
        packed = pack(sample)
        finite = np.isfinite(packed)
        self._sum[finite] += packed[finite]
        self._count += finite

    def take(self) -> np.ndarray:
        avg = self._sum / np.maximum(self._count, 1.0)
        avg[self._count == 0.0] = np.nan
        self._sum[:] = 0.0
        self._count[:] = 0.0
        return avg
