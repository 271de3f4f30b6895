"""Yaw-gyro bias from the rear wheel-speed difference (not in the thesis; docs/dual-ukf.md §4).

The rear wheels are not steered, so their speeds are the longitudinal velocity at each wheel,
vx -/+ r t_r / 2, whatever their slip angle; braking slip is symmetric. (v_rr - v_rl) / t_r is
then an unbiased (if noisy) road-frame yaw rate. The bias is the running mean of gyro minus that
rate: a growing-window average that becomes an exponential one with `time_constant_s`; steps
further than max(`outlier_radps`, 5 x the running residual RMS) from the estimate (a sensor fault,
a wheel lock) are ignored. It is kept
outside the lateral UKF on purpose: as a UKF state it would also absorb tyre-model and ay errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class YawRateBiasObserver:
    """Running estimate of the yaw-gyro bias; `update` once per filter step."""

    track_rear_m: float
    time_constant_s: float = 60.0
    wheel_yaw_rate_std_radps: float = 0.03  # one step's (v_rr - v_rl) / t_r noise
    outlier_radps: float = 0.1  # gate floor: |gyro - wheel rate - bias| beyond the gate is a fault
    bias_radps: float = 0.0
    samples: int = 0
    rejected: int = 0
    _weight: float = 1.0
    _mean_square: float = 0.0

    def __post_init__(self) -> None:
        if not (self.track_rear_m > 0.0 and self.time_constant_s > 0.0):
            raise ValueError("YawRateBiasObserver: track_rear_m and time_constant_s must be > 0")

    def start_at_rest(self, gyro_radps: float) -> None:
        """At a standstill the gyro reads its bias (a stronger prior than one wheel sample)."""
        if math.isfinite(gyro_radps):
            self.bias_radps = gyro_radps
            self.samples = max(self.samples, 1)

    def update(self, *, gyro_radps: float, rear_left_mps: float, rear_right_mps: float, dt: float):
        """Fold in one step; NaN inputs are ignored. Returns the current bias."""
        wheel_rate = (rear_right_mps - rear_left_mps) / self.track_rear_m
        difference = gyro_radps - wheel_rate
        if not math.isfinite(difference):
            return self.bias_radps
        residual = difference - self.bias_radps
        if self.samples > 0:
            # gate at 5 x the running residual RMS (the wheel noise is not known a priori)
            gate = max(self.outlier_radps, 5.0 * math.sqrt(self._mean_square))
            if abs(residual) > gate:
                self.rejected += 1
                return self.bias_radps
            self._mean_square += 0.01 * (residual * residual - self._mean_square)
        self.samples += 1
        self._weight = max(dt / self.time_constant_s, 1.0 / self.samples)
        self.bias_radps += self._weight * (difference - self.bias_radps)
        return self.bias_radps

    @property
    def std_radps(self) -> float:
        """1-sigma of the bias from the wheel-speed noise (EMA variance a / (2 - a))."""
        if self.samples == 0:
            return math.inf
        a = self._weight
        return self.wheel_yaw_rate_std_radps * math.sqrt(a / (2.0 - a))
