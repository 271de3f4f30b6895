"""Baseline driver: a Stanley-type lane follower and a PI speed controller.

This is the reference the thesis controllers are compared with. It sees only the lane camera
(`LanePreview`) and the sensor bus.

Steering (Hoffmann et al., "Autonomous automobile trajectory tracking for off-road driving",
ACC 2007, the Stanley law, with a curvature feed-forward):

    delta = (L + K_us V^2) kappa(V t_la) - e_psi - atan(k_y e_y / (V + V_soft))
            - k_r (r - V kappa)

where K_us is the understeer gradient of the nominal bicycle model (digest §2.3) and the last
term is yaw-rate damping. Signs per docs/conventions.md (e_y > 0 left of centre => steer right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.params import GRAVITY_MPS2, VehicleParams
from vehicle.bus import LanePreview, SensorSample, finite_or_zero


def understeer_gradient_rad_per_mps2(params: VehicleParams) -> float:
    """K_us = m (l_r C_r - l_f C_f) / (2 C_f C_r L), rad per m/s^2 (digest §2.3, axle = 2C)."""
    c, t = params.chassis, params.tire
    cf, cr = t.cornering_stiffness_front_nprad, t.cornering_stiffness_rear_nprad
    return (
        c.mass_kg
        * (c.cg_to_rear_axle_m * cr - c.cg_to_front_axle_m * cf)
        / (2.0 * cf * cr * c.wheelbase_m)
    )


def speed_from_wheels(sample: SensorSample) -> float:
    """Vehicle speed from the four ABS wheel speeds (mean of the finite ones)."""
    speeds = np.asarray(sample.wheel_speed_mps, dtype=float)
    finite = speeds[np.isfinite(speeds)]
    return float(np.mean(finite)) if finite.size else float("nan")


@dataclass(frozen=True, slots=True)
class PathFollowerConfig:
    offset_gain: float = 1.2  # k_y, 1/s-like gain of the Stanley term
    soft_speed_mps: float = 2.0
    yaw_damping_s: float = 0.15  # k_r
    lookahead_s: float = 0.3  # curvature feed-forward preview time


@dataclass(frozen=True, slots=True)
class SteeringOutput:
    road_wheel_angle_rad: float
    feedforward_rad: float


class PathFollower:
    """Stanley lane follower with curvature feed-forward (baseline lateral controller)."""

    def __init__(self, *, params: VehicleParams, config: PathFollowerConfig | None = None) -> None:
        self._params = params
        self._config = config or PathFollowerConfig()
        self._k_us = understeer_gradient_rad_per_mps2(params)
        self._last_speed = 0.0

    def step(
        self, *, sample: SensorSample, preview: LanePreview, target_offset_m: float = 0.0
    ) -> SteeringOutput:
        cfg = self._config
        speed = speed_from_wheels(sample)
        if not math.isfinite(speed):
            speed = self._last_speed
        self._last_speed = speed
        kappa = float(preview.curvature_at(speed * cfg.lookahead_s))
        wheelbase = self._params.chassis.wheelbase_m
        feedforward = (wheelbase + self._k_us * speed**2) * kappa
        offset_error = preview.lateral_offset_m - target_offset_m
        yaw_rate = sample.yaw_rate_radps if math.isfinite(sample.yaw_rate_radps) else speed * kappa
        delta = (
            feedforward
            - preview.heading_error_rad
            - math.atan(cfg.offset_gain * offset_error / (speed + cfg.soft_speed_mps))
            - cfg.yaw_damping_s * (yaw_rate - speed * kappa)
        )
        limit = self._params.steering.max_road_wheel_angle_rad
        return SteeringOutput(
            road_wheel_angle_rad=finite_or_zero(float(np.clip(delta, -limit, limit))),
            feedforward_rad=feedforward,
        )


@dataclass(frozen=True, slots=True)
class SpeedControllerConfig:
    proportional_gain_per_s: float = 0.6
    integral_gain_per_s2: float = 0.05
    integral_limit_mps2: float = 1.0
    max_accel_mps2: float = 2.0
    max_decel_mps2: float = 6.0
    lateral_accel_limit_mps2: float = 3.0  # curve speed limit from the previewed curvature
    curve_preview_s: float = 4.0


class SpeedController:
    """PI speed tracker giving a desired acceleration, with a curve speed limit."""

    def __init__(self, *, config: SpeedControllerConfig | None = None) -> None:
        self._config = config or SpeedControllerConfig()
        self._integral = 0.0

    def step(
        self,
        *,
        sample: SensorSample,
        set_speed_mps: float,
        dt_s: float,
        preview: LanePreview | None = None,
    ) -> float:
        cfg = self._config
        speed = speed_from_wheels(sample)
        if not math.isfinite(speed):
            return 0.0
        target = set_speed_mps
        if preview is not None:
            ahead = np.linspace(0.0, max(speed * cfg.curve_preview_s, 1.0), 12)
            kappa = float(np.max(np.abs(preview.curvature_at(ahead))))
            if kappa > 1e-6:
                target = min(target, math.sqrt(cfg.lateral_accel_limit_mps2 / kappa))
        error = target - speed
        self._integral = float(
            np.clip(
                self._integral + cfg.integral_gain_per_s2 * error * dt_s,
                -cfg.integral_limit_mps2,
                cfg.integral_limit_mps2,
            )
        )
        accel = cfg.proportional_gain_per_s * error + self._integral
        return finite_or_zero(float(np.clip(accel, -cfg.max_decel_mps2, cfg.max_accel_mps2)))


__all__ = [
    "GRAVITY_MPS2",
    "PathFollower",
    "PathFollowerConfig",
    "SpeedController",
    "SpeedControllerConfig",
    "SteeringOutput",
    "speed_from_wheels",
    "understeer_gradient_rad_per_mps2",
]
