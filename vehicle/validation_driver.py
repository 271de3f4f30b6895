"""A minimal truth-fed driver for plant validation: path follower and speed holder.

Validation exercises the plant, not the estimators, so this driver reads `GroundTruth`
directly. Steering is a Stanley law with curvature feed-forward (as `control/path_follower.py`)
about a reference path t_ref(s) on the road, followed by an inversion of the nominal steering
actuator lag (delta_cmd = delta + tau_s d delta / dt, thesis §3.3.2.1 tau_s = 0.85 s), without
which no path follower can thread ISO 3888-1 gates at 60 km/h. Speed is a PI on throttle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.vehicle.bus import DriverCommand
from mjdrive.vehicle.truth import GroundTruth


def understeer_gradient(params: VehicleParams) -> float:
    """K_us = m (l_r C_r - l_f C_f) / (2 C_f C_r L) in rad/(m/s^2) (digest §2.3, axle = 2 C)."""
    c, t = params.chassis, params.tire
    cf, cr = t.cornering_stiffness_front_nprad, t.cornering_stiffness_rear_nprad
    return (
        c.mass_kg
        * (c.cg_to_rear_axle_m * cr - c.cg_to_front_axle_m * cf)
        / (2.0 * cf * cr * c.wheelbase_m)
    )


@dataclass(frozen=True, slots=True)
class ReferencePath:
    """Lateral offset t_ref(s) on a road, its slope dt/ds and its curvature (plus the road's)."""

    offset: Callable[[float], float]
    slope: Callable[[float], float]
    curvature: Callable[[float], float]


def straight_offset_path(offset_m: float = 0.0) -> ReferencePath:
    """Follow the road at a constant offset."""
    return ReferencePath(offset=lambda s: offset_m, slope=lambda s: 0.0, curvature=lambda s: 0.0)


class ValidationDriver:
    """Steering + throttle for a target speed along a reference path (reads ground truth)."""

    def __init__(
        self,
        *,
        params: VehicleParams,
        road,
        path: ReferencePath,
        speed_mps: float,
        dt_s: float,
        offset_gain: float = 1.5,
        yaw_damping_s: float = 0.1,
        lookahead_s: float = 0.25,
    ) -> None:
        self._p = params
        self._road = road
        self._path = path
        self._speed = speed_mps
        self._dt = dt_s
        self._k_us = understeer_gradient(params)
        self._k_y = offset_gain
        self._k_r = yaw_damping_s
        self._lookahead = lookahead_s
        self._prev_delta: float | None = None
        self._integral = 0.0

    def set_speed(self, speed_mps: float) -> None:
        """A new target speed for the speed loop."""
        self._speed = float(speed_mps)

    def _road_curvature(self, s: float) -> float:
        """Curvature of the road in its own plane: the plan curvature times cos(bank) (the
        geodesic curvature; on a 60 deg bank the car turns at half the plan curvature)."""
        pv = getattr(self._road, "plan_view", None)
        if pv is not None and hasattr(pv, "pose"):
            kappa = float(pv.pose(s)[3])
        else:
            kappa = float(self._road.point(s, 0.0).curvature_1pm)
        return kappa * math.cos(self._bank(s))

    def _bank(self, s: float) -> float:
        profile = getattr(self._road, "superelevation", None)
        return 0.0 if profile is None else float(profile.value_and_slope(s)[0])

    def command(self, truth: GroundTruth, *, gear: int | None = None) -> DriverCommand:
        """Steering from the path error; throttle from the speed error."""
        v = max(truth.speed_mps, 1.0)
        s = truth.station_m
        ahead = s + v * self._lookahead
        kappa = self._road_curvature(ahead) + self._path.curvature(ahead)
        e_y = truth.lateral_offset_m - self._path.offset(s)
        e_psi = truth.heading_error_rad - math.atan(self._path.slope(s))
        kappa_now = self._road_curvature(s) + self._path.curvature(s)
        # understeer on the tires' lateral demand: v^2 kappa plus the bank's gravity pull
        demand = v * v * kappa + GRAVITY_MPS2 * math.sin(self._bank(ahead))
        delta = (
            self._p.chassis.wheelbase_m * kappa
            + self._k_us * demand
            - e_psi
            - math.atan(self._k_y * e_y / (v + 2.0))
            - self._k_r * (truth.yaw_rate_radps - v * kappa_now)
        )
        prev = delta if self._prev_delta is None else self._prev_delta
        self._prev_delta = delta
        delta_cmd = delta + self._p.steering.actuator_lag_s * (delta - prev) / self._dt
        error = self._speed - truth.speed_mps
        self._integral = min(max(self._integral + error * self._dt, -5.0), 5.0)
        throttle = min(max(0.15 + 0.4 * error + 0.3 * self._integral, 0.0), 1.0)
        return DriverCommand(road_wheel_angle_rad=delta_cmd, throttle=throttle, gear=gear)
