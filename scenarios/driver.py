"""The scenario's driving plan: set speed, speed profile over station, scripted braking events,
and lane changes. It is what a test driver is told to do, not a controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KPH = 1.0 / 3.6


@dataclass(frozen=True, slots=True)
class BrakeEvent:
    start_s: float
    decel_mps2: float
    duration_s: float


@dataclass(frozen=True, slots=True)
class LaneChange:
    start_station_m: float
    target_offset_m: float
    length_m: float


@dataclass(frozen=True, slots=True)
class DrivingPlan:
    set_speed_mps: float
    profile_station_m: np.ndarray
    profile_speed_mps: np.ndarray
    brake_events: tuple[BrakeEvent, ...]
    lane_changes: tuple[LaneChange, ...]
    curve_lateral_accel_mps2: float = 3.0  # the speed controller's curve speed limit

    @classmethod
    def from_scenario(cls, driver: dict) -> DrivingPlan:
        profile = np.asarray(driver["speed_profile"], dtype=float).reshape(-1, 2)
        return cls(
            set_speed_mps=driver["set_speed_kph"] * KPH,
            profile_station_m=profile[:, 0],
            profile_speed_mps=profile[:, 1] * KPH,
            brake_events=tuple(BrakeEvent(*map(float, e)) for e in driver["brake_events"]),
            lane_changes=tuple(LaneChange(*map(float, e)) for e in driver["lane_change"]),
            curve_lateral_accel_mps2=float(driver.get("curve_lateral_accel_mps2", 3.0)),
        )

    def target_speed_mps(self, station_m: float) -> float:
        """Set speed at a station (the profile, if given, overrides the set speed)."""
        if self.profile_station_m.size:
            return float(np.interp(station_m, self.profile_station_m, self.profile_speed_mps))
        return self.set_speed_mps

    def active_brake(self, time_s: float) -> BrakeEvent | None:
        for event in self.brake_events:
            if event.start_s <= time_s < event.start_s + event.duration_s:
                return event
        return None

    def braked_recently(self, time_s: float, recovery_s: float) -> bool:
        return any(
            e.start_s <= time_s < e.start_s + e.duration_s + recovery_s for e in self.brake_events
        )

    def target_offset_m(self, station_m: float) -> float:
        """Lateral target relative to the lane centre: smooth (cosine) lane changes."""
        offset = 0.0
        for change in self.lane_changes:
            progress = (station_m - change.start_station_m) / change.length_m
            blend = 0.5 - 0.5 * np.cos(np.pi * np.clip(progress, 0.0, 1.0))
            offset += (change.target_offset_m - offset) * blend if progress > 0 else 0.0
        return float(offset)
