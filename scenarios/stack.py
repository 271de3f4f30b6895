"""Builds a scenario's estimator and controller stack by name, and defines what each role sees.

Roles and inputs (the truth boundary, docs/architecture.md):
- estimator: the sensor sample only;
- lateral controller: the sensor sample, the latest estimate, the lane preview;
- longitudinal controller: the sensor sample, the latest estimate, the lane preview, the radar.
The driving plan (set speed, scripted braking, lane changes) is the test driver's instruction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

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


def build_lateral(name: str, *, params: VehicleParams, plan: DrivingPlan):
    if name == "path-follower":
        return PathFollowerLateral(params=params, plan=plan)
    raise ValueError(f"unknown lateral controller '{name}'")


def build_longitudinal(name: str, *, params: VehicleParams, plan: DrivingPlan):
    if name == "speed":
        return SpeedLongitudinal(plan=plan)
    raise ValueError(f"unknown longitudinal controller '{name}'")
