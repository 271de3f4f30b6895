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


@dataclass(kw_only=True)
class GyroBiasObserver:
    """Running mean of (gyro - a bias-free reference rate): a growing-window average (from
    `min_window_s`) that becomes an exponential one with `time_constant_s`, steps beyond
    max(`outlier_radps`, 5 x the running residual RMS) ignored; `fold` once per filter step
    with the difference."""

    time_constant_s: float = 60.0
    difference_std_radps: float = 0.03  # one step's reference-rate noise
    outlier_radps: float = 0.1  # gate floor: |gyro - reference - bias| beyond the gate is a fault
    # the growing window starts this long (0: from one step; the prior bias 0 weighs this much)
    min_window_s: float = 0.0
    bias_radps: float = 0.0
    samples: int = 0
    rejected: int = 0
    _weight: float = 1.0
    _mean_square: float = 0.0

    def __post_init__(self) -> None:
        if not (self.time_constant_s > 0.0 and self.min_window_s >= 0.0):
            raise ValueError(
                f"{type(self).__name__}: time_constant_s must be > 0, min_window_s >= 0"
            )

    def start_at_rest(self, gyro_radps: float) -> None:
        """At a standstill the gyro reads its bias (a stronger prior than one sample)."""
        if math.isfinite(gyro_radps):
            self.bias_radps = gyro_radps
            self.samples = max(self.samples, 1)

    def fold(self, difference: float, dt: float) -> float:
        """Fold in one step's gyro - reference rate; NaN is ignored. Returns the bias."""
        if not math.isfinite(difference):
            return self.bias_radps
        residual = difference - self.bias_radps
        if self.samples > 0:
            # gate at 5 x the running residual RMS (the reference noise is not known a priori)
            gate = max(self.outlier_radps, 5.0 * math.sqrt(self._mean_square))
            if abs(residual) > gate:
                self.rejected += 1
                return self.bias_radps
            self._mean_square += 0.01 * (residual * residual - self._mean_square)
        self.samples += 1
        self._weight = max(
            dt / self.time_constant_s, min(1.0 / self.samples, dt / max(self.min_window_s, dt))
        )
        self.bias_radps += self._weight * (difference - self.bias_radps)
        return self.bias_radps

    def _difference_std(self) -> float:
        return self.difference_std_radps

    @property
    def std_radps(self) -> float:
        """1-sigma of the bias from the per-step difference noise (EMA variance a / (2 - a))."""
        if self.samples == 0:
            return math.inf
        a = self._weight
        return self._difference_std() * math.sqrt(a / (2.0 - a))


@dataclass(kw_only=True)
class YawRateBiasObserver(GyroBiasObserver):
    """Running estimate of the yaw-gyro bias against the rear wheels; `update` once per step."""

    track_rear_m: float
    wheel_yaw_rate_std_radps: float = 0.03  # one step's (v_rr - v_rl) / t_r noise

    def __post_init__(self) -> None:
        if not (self.track_rear_m > 0.0 and self.time_constant_s > 0.0):
            raise ValueError("YawRateBiasObserver: track_rear_m and time_constant_s must be > 0")

    def update(self, *, gyro_radps: float, rear_left_mps: float, rear_right_mps: float, dt: float):
        """Fold in one step; NaN inputs are ignored. Returns the current bias."""
        wheel_rate = (rear_right_mps - rear_left_mps) / self.track_rear_m
        return self.fold(gyro_radps - wheel_rate, dt)

    def _difference_std(self) -> float:
        return self.wheel_yaw_rate_std_radps
