"""A fast lateral closed-loop simulation for controller tests and the RHSC benchmark.

Plant: the dynamic bicycle (eq. 3.3-3.4, bank included) in exact Frenet coordinates relative to
the lane, a first-order rate-limited steering actuator (tau_s, eq. 3.32), constant speed, RK4.
This is a nominal-model plant for controller development, not the MuJoCo ground truth; it only
publishes bus types (`SensorSample`, `LanePreview`) to the controller under test.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mjdrive.control.lateral_models import LateralParams, dynamic_rates
from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.vehicle.bus import LanePreview, SensorSample

ProfileFn = Callable[[np.ndarray | float], np.ndarray | float]


class SteeringController(Protocol):
    def step(
        self,
        *,
        sample: SensorSample,
        preview: LanePreview,
        bank_estimate_rad: float | None,
        speed_mps: float,
        yaw_rate_radps: float,
        sideslip_rad: float | None,
    ): ...


@dataclass(frozen=True, slots=True)
class RoadProfile:
    """Lane curvature (1/m) and bank (rad, conventions.md sign) as functions of station (m)."""

    curvature_1pm: ProfileFn
    bank_rad: ProfileFn

    @classmethod
    def piecewise(
        cls, *, stations_m: list[float], curvature_1pm: list[float], bank_rad: list[float]
    ) -> RoadProfile:
        """Linear interpolation between knots (clothoid-like transitions), held beyond."""
        s = np.asarray(stations_m, dtype=float)
        k, b = np.asarray(curvature_1pm, dtype=float), np.asarray(bank_rad, dtype=float)
        return cls(
            curvature_1pm=lambda x: np.interp(x, s, k), bank_rad=lambda x: np.interp(x, s, b)
        )


@dataclass(frozen=True, slots=True)
class LateralSimResult:
    """Time series at the plant rate; `outputs` holds every fresh controller output."""

    time_s: np.ndarray
    station_m: np.ndarray
    offset_m: np.ndarray
    heading_error_rad: np.ndarray
    road_wheel_angle_rad: np.ndarray
    command_rad: np.ndarray
    bank_rad: np.ndarray
    outputs: list


def _rates(
    lat: LateralParams, x: np.ndarray, u: float, v: float, road: RoadProfile, max_rate: float
) -> np.ndarray:
    s, ey, epsi, beta, r, delta = x
    kappa, bank = float(road.curvature_1pm(s)), float(road.bank_rad(s))
    d = dynamic_rates(
        lat,
        speed_mps=v,
        sideslip_rad=beta,
        yaw_rate_radps=r,
        road_wheel_angle_rad=delta,
        bank_rad=bank,
    )
    vy = v * math.tan(beta)
    s_dot = (v * math.cos(epsi) - vy * math.sin(epsi)) / (1.0 - kappa * ey)
    ddelta = float(np.clip((u - delta) / lat.actuator_lag_s, -max_rate, max_rate))
    return np.array(
        [
            s_dot,
            v * math.sin(epsi) + vy * math.cos(epsi),
            r - kappa * s_dot,
            d.sideslip_rate_radps,
            d.yaw_accel_radps2,
            ddelta,
        ]
    )


def simulate_lane_keeping(
    *,
    params: VehicleParams,
    controller: SteeringController,
    road: RoadProfile,
    speed_mps: float,
    duration_s: float,
    initial_offset_m: float = 0.0,
    dt_s: float = 0.01,
    bank_estimate_bias_rad: float = 0.0,
    provide_sideslip: bool = True,
    preview_m: float = 150.0,
    plant_overrides: dict[str, float] | None = None,
    speed_fn: Callable[[float], float] | None = None,
) -> LateralSimResult:
    """Run `controller` on the bicycle plant; the bank estimate is the true bank plus a bias.

    `speed_fn(t)` optionally replaces the constant `speed_mps` (slow variations only: the
    bicycle model holds V constant within a step).
    """
    plant = params.with_overrides(plant_overrides) if plant_overrides else params
    lat, ratio = LateralParams.from_vehicle(plant), params.steering.ratio
    max_rate = plant.steering.max_rate_radps
    n = int(round(duration_s / dt_s))
    x = np.array([0.0, initial_offset_m, 0.0, 0.0, 0.0, 0.0])
    dist = np.linspace(0.0, preview_m, 61)
    log = np.zeros((n, 8))
    outputs = []
    for k in range(n):
        t = k * dt_s
        if speed_fn is not None:
            speed_mps = float(speed_fn(t))
        s, ey, epsi, beta, r, delta = x
        bank = float(road.bank_rad(s))
        sample = SensorSample(
            time_s=t,
            specific_force_mps2=np.array(
                [0.0, speed_mps * r + GRAVITY_MPS2 * math.sin(bank), GRAVITY_MPS2 * math.cos(bank)]
            ),
            yaw_rate_radps=r,
            roll_rate_radps=0.0,
            wheel_speed_mps=np.full(4, speed_mps),
            steering_wheel_angle_rad=delta * ratio,
            engine_speed_radps=200.0,
            turbine_speed_radps=200.0,
            engine_torque_nm=100.0,
            brake_pressure_bar=0.0,
            gear=5,
        )
        preview = LanePreview(
            time_s=t,
            lateral_offset_m=ey,
            heading_error_rad=epsi,
            preview_distance_m=dist,
            curvature_1pm=np.asarray(road.curvature_1pm(s + dist), dtype=float),
            lane_width_m=3.6,
        )
        out = controller.step(
            sample=sample,
            preview=preview,
            bank_estimate_rad=bank + bank_estimate_bias_rad,
            speed_mps=speed_mps,
            yaw_rate_radps=r,
            sideslip_rad=beta if provide_sideslip else None,
        )
        if getattr(out, "fresh", True):
            outputs.append(out)
        u = float(out.road_wheel_angle_rad)
        log[k] = (t, s, ey, epsi, delta, u, bank, 0.0)
        args = (u, speed_mps, road, max_rate)
        k1 = _rates(lat, x, *args)
        k2 = _rates(lat, x + 0.5 * dt_s * k1, *args)
        k3 = _rates(lat, x + 0.5 * dt_s * k2, *args)
        k4 = _rates(lat, x + dt_s * k3, *args)
        x = x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return LateralSimResult(
        time_s=log[:, 0],
        station_m=log[:, 1],
        offset_m=log[:, 2],
        heading_error_rad=log[:, 3],
        road_wheel_angle_rad=log[:, 4],
        command_rad=log[:, 5],
        bank_rad=log[:, 6],
        outputs=outputs,
    )


def banked_curve(
    *,
    radius_m: float = 1000.0,
    bank_deg: float = 6.0,
    straight_m: float = 100.0,
    transition_m: float = 100.0,
    left: bool = True,
) -> RoadProfile:
    """Straight, transition, a constant curve with normal superelevation (inward bank)."""
    kappa = (1.0 if left else -1.0) / radius_m
    bank = -math.copysign(math.radians(bank_deg), kappa)
    s1 = straight_m + transition_m
    return RoadProfile.piecewise(
        stations_m=[0.0, straight_m, s1, 1e6],
        curvature_1pm=[0.0, 0.0, kappa, kappa],
        bank_rad=[0.0, 0.0, bank, bank],
    )


def settling_time_s(result: LateralSimResult, *, band_m: float) -> float:
    """First time after which |e_y| stays within `band_m` (inf if never)."""
    outside = np.nonzero(np.abs(result.offset_m) > band_m)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    return math.inf if last + 1 >= result.time_s.size else float(result.time_s[last + 1])
