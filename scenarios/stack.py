"""Builds a scenario's estimator and controller stack by name, and defines what each role sees.

Roles and inputs (the truth boundary, docs/architecture.md):
- estimator: the sensor sample only;
- lateral controller: the sensor sample, the latest estimate, the lane preview;
- longitudinal controller: the sensor sample, the latest estimate, the lane preview, the radar.
The driving plan (set speed, scripted braking, lane changes) is the test driver's instruction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from control.path_follower import PathFollower, SpeedController
from models.params import VehicleParams
from scenarios.driver import DrivingPlan
from vehicle.bus import LanePreview, RadarSample, SensorSample


class Estimator(Protocol):
    def step(self, sample: SensorSample) -> Any: ...


@dataclass(frozen=True, slots=True)
class LateralInputs:
    sample: SensorSample
    estimate: Any
    preview: LanePreview
    station_hint_m: float  # odometry station for the driving plan (from wheel speeds)


@dataclass(frozen=True, slots=True)
class LateralOutput:
    road_wheel_angle_rad: float
    details: dict[str, float]
    vectors: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class LongitudinalInputs:
    sample: SensorSample
    estimate: Any
    preview: LanePreview
    radar: RadarSample | None
    time_s: float
    station_hint_m: float
    dt_s: float


class PathFollowerLateral:
    """The baseline Stanley follower, tracking the plan's lane-change offsets."""

    def __init__(self, *, params: VehicleParams, plan: DrivingPlan) -> None:
        self._follower = PathFollower(params=params)
        self._plan = plan

    def step(self, inputs: LateralInputs) -> LateralOutput:
        target = self._plan.target_offset_m(inputs.station_hint_m)
        out = self._follower.step(
            sample=inputs.sample, preview=inputs.preview, target_offset_m=target
        )
        return LateralOutput(
            road_wheel_angle_rad=out.road_wheel_angle_rad,
            details={"feedforward_rad": out.feedforward_rad, "target_offset_m": target},
        )


class LaneKeepingLateral:
    """The thesis's RHSC lane keeper (or its LQR baseline) with the bank estimate as
    feed-forward (eq. 3.43); side-slip from the estimator when one runs."""

    def __init__(self, keeper) -> None:
        self._keeper = keeper

    def step(self, inputs: LateralInputs) -> LateralOutput:
        estimate = inputs.estimate
        bank = getattr(estimate, "bank_rad", None)
        sideslip = getattr(estimate, "sideslip_rad", None)
        speed = getattr(estimate, "vx_mps", None)
        if speed is None or not math.isfinite(speed):
            speed = float(np.nanmean(inputs.sample.wheel_speed_mps))
        out = self._keeper.step(
            sample=inputs.sample,
            preview=inputs.preview,
            bank_estimate_rad=bank,
            speed_mps=speed,
            yaw_rate_radps=inputs.sample.yaw_rate_radps,
            sideslip_rad=sideslip,
        )
        details = {
            "target_offset_m": 0.0,
            "control_error_m": out.control_error_m,
            "sliding_first": float(out.sliding[0]) if out.sliding.size else math.nan,
            "bank_feedforward_deg": math.degrees(float(out.bank_horizon_rad[0])),
            "offset_integral_ms": out.offset_integral_ms,
            "solve_ms": 1e3 * out.solve_time_s,
            "fallback": 1.0 if out.fallback else 0.0,
        }
        path = np.stack([out.predicted_x_m, out.predicted_y_m], axis=-1)
        return LateralOutput(
            road_wheel_angle_rad=out.road_wheel_angle_rad,
            details=details,
            vectors={"control/predicted_path_lane_frame": path.ravel()},
        )


def _config_from(cls, overrides: dict[str, Any], where: str):
    known = {f.name for f in fields(cls)}
    for key in overrides:
        if key not in known:
            from scenarios.config import ScenarioError

            raise ScenarioError(
                f"scenario: unknown '{where}.{key}'; known: {', '.join(sorted(known))}"
            )
    return cls(**overrides)


class SpeedLongitudinal:
    """Set speed / speed profile with a curve speed limit, and the plan's braking events."""

    def __init__(self, *, plan: DrivingPlan) -> None:
        self._controller = SpeedController()
        self._plan = plan

    def step(self, inputs: LongitudinalInputs) -> float:
        event = self._plan.active_brake(inputs.time_s)
        if event is not None:
            return -abs(event.decel_mps2)
        return self._controller.step(
            sample=inputs.sample,
            set_speed_mps=self._plan.target_speed_mps(inputs.station_hint_m),
            dt_s=inputs.dt_s,
            preview=inputs.preview,
        )


def build_estimator(name: str, *, params: VehicleParams) -> Estimator | None:
    if name == "none":
        return None
    if name == "dual-ukf":
        from estimation.dual_ukf import DualUkf, DualUkfConfig

        return DualUkf(params, DualUkfConfig())
    raise ValueError(f"unknown estimator '{name}'")


def build_lateral(name: str, *, params: VehicleParams, plan: DrivingPlan, lane_keeper: dict):
    if name == "path-follower":
        return PathFollowerLateral(params=params, plan=plan)
    if name == "rhsc":
        from control.lane_keeping import LaneKeeper
        from control.rhsc_config import RhscConfig

        config = _config_from(RhscConfig, lane_keeper["rhsc"], "lane_keeper.rhsc")
        return LaneKeepingLateral(
            LaneKeeper(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    if name == "lqr":
        from control.lane_lqr import LaneLqr, LqrConfig

        config = _config_from(LqrConfig, lane_keeper["lqr"], "lane_keeper.lqr")
        return LaneKeepingLateral(
            LaneLqr(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    raise ValueError(f"unknown lateral controller '{name}'")


def build_longitudinal(name: str, *, params: VehicleParams, plan: DrivingPlan):
    if name == "speed":
        return SpeedLongitudinal(plan=plan)
    raise ValueError(f"unknown longitudinal controller '{name}'")
