"""Baseline driver: a pure-pursuit lane follower and a PI speed controller.

This is the reference the thesis controllers are compared with. It sees only the lane camera
(`LanePreview`) and the sensor bus.

Steering: pure pursuit (Coulter, "Implementation of the pure pursuit path tracking
algorithm", CMU-RI-TR-92-01, 1992) written in lane coordinates, on top of a curvature
feed-forward through the nominal bicycle model's steady state (digest §2.3):

    kappa_cmd = kappa(V tau_s) + 2 y_la / L_d^2,    y_la = (e_y,target(L_d) - e_y) - e_psi L_d
    delta     = (L + K_us V^2) kappa_cmd

with look-ahead L_d = max(L_min, V T_la). K_us is the understeer gradient. Two terms join the
look-ahead error, both zero on a lane followed exactly:

    y_la += e_I / T_i - T_d (r - V kappa(0)) L_d,    e_I = integral of (e_y,target(0) - e_y) dt

The integral removes the steady offset a bank or a side wind leaves a proportional law (1 m on
the 6 deg, R = 1000 m curve at 100 km/h); the heading-rate term (r - V kappa is the rate of
e_psi, from the gyro instead of the camera) damps the loop, which without it rings at about
0.16 Hz on the lane camera's correlated heading noise (0.2 deg growing to 0.7 deg over 75 s).

With the steering actuator lag tau_s (0.85 s, thesis §3.3.2.1) the lateral loop
tau s^3 + s^2 + (2/T_la) s + 2/T_la^2 is stable only for T_la > tau_s (Routh), so
T_la = T_0 + tau_s (T_0 = 1 s) keeps the same margin for any actuator. The curvature
feed-forward is previewed by tau_s to offset the same lag. Signs per docs/conventions.md
(e_y > 0 left of centre => steer right).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.bus import LanePreview, SensorSample, finite_or_zero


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
    lookahead_margin_s: float = 1.0  # T_0: T_la = T_0 + tau_s (module docstring)
    min_lookahead_m: float = 6.0
    heading_rate_damping_s: float = 0.5  # T_d (module docstring)
    offset_integral_time_s: float = 8.0  # T_i; 0 turns the integral off
    offset_integral_limit_m: float = 1.5  # |integral / T_i| at most this (anti-windup)


@dataclass(frozen=True, slots=True)
class SteeringOutput:
    road_wheel_angle_rad: float
    feedforward_rad: float
    lookahead_m: float


def _no_target(distance_m: float) -> float:
    return 0.0


class PathFollower:
    """Pure-pursuit lane follower with curvature feed-forward (baseline lateral controller)."""

    def __init__(self, *, params: VehicleParams, config: PathFollowerConfig | None = None) -> None:
        self._params = params
        self._config = config or PathFollowerConfig()
        self._k_us = understeer_gradient_rad_per_mps2(params)
        self._last_speed = 0.0
        self._offset_integral_ms = 0.0  # integral of the offset error, m s
        self._last_time_s: float | None = None

    def step(
        self,
        *,
        sample: SensorSample,
        preview: LanePreview,
        target_offset_at: Callable[[float], float] = _no_target,
    ) -> SteeringOutput:
        """`target_offset_at(d)` is the wanted offset from the lane centre d metres ahead (for
        lane changes); 0 follows the centre."""
        cfg = self._config
        speed = speed_from_wheels(sample)
        if not math.isfinite(speed):
            speed = self._last_speed
        self._last_speed = speed
        lag = self._params.steering.actuator_lag_s
        lookahead = max(cfg.min_lookahead_m, speed * (cfg.lookahead_margin_s + lag))
        kappa_road = float(preview.curvature_at(speed * lag))
        offset_error = target_offset_at(0.0) - preview.lateral_offset_m
        integral_term = self._integrate(offset_error, sample.time_s)
        heading_rate = sample.yaw_rate_radps - speed * float(preview.curvature_at(0.0))
        if not math.isfinite(heading_rate):
            heading_rate = 0.0
        lateral_error = (
            target_offset_at(lookahead)
            - preview.lateral_offset_m
            - (preview.heading_error_rad + cfg.heading_rate_damping_s * heading_rate) * lookahead
            + integral_term
        )
        kappa = kappa_road + 2.0 * lateral_error / lookahead**2
        gain = self._params.chassis.wheelbase_m + self._k_us * speed**2
        limit = self._params.steering.max_road_wheel_angle_rad
        delta = float(np.clip(gain * kappa, -limit, limit))
        return SteeringOutput(
            road_wheel_angle_rad=finite_or_zero(delta),
            feedforward_rad=gain * kappa_road,
            lookahead_m=lookahead,
        )

    def _integrate(self, offset_error_m: float, time_s: float) -> float:
        """The integral term e_I / T_i in metres, clamped to the anti-windup limit."""
        cfg = self._config
        dt = 0.0 if self._last_time_s is None else max(0.0, time_s - self._last_time_s)
        self._last_time_s = time_s
        if cfg.offset_integral_time_s <= 0.0 or not math.isfinite(offset_error_m):
            return 0.0
        limit_ms = cfg.offset_integral_limit_m * cfg.offset_integral_time_s
        self._offset_integral_ms = float(
            np.clip(self._offset_integral_ms + offset_error_m * dt, -limit_ms, limit_ms)
        )
        return self._offset_integral_ms / cfg.offset_integral_time_s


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
    "PathFollower",
    "PathFollowerConfig",
    "SpeedController",
    "SpeedControllerConfig",
    "SteeringOutput",
    "speed_from_wheels",
    "understeer_gradient_rad_per_mps2",
]
