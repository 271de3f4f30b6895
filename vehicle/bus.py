"""The sensor bus and the command interface: the only plant data estimators and controllers see.

This module is the type boundary between the plant (MuJoCo, ground truth) and the estimation and
control stacks. It imports nothing but numpy, so `estimation/` and `control/` can depend on it
without reaching the plant. Everything here is what a production car's ECUs, a forward radar and a
lane camera publish: noisy, delayed, quantised, possibly missing. A missing sample is NaN.

Units are SI, angles in radians, axes ISO 8855 (x forward, y left, z up) on the sprung body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

WHEEL_ORDER = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass(frozen=True, slots=True)
class SensorSample:
    """One 100 Hz sample of the vehicle network (CAN) and the body IMU.

    `specific_force_mps2` is what an accelerometer measures: kinematic acceleration minus
    gravity, in body axes (a car at rest on a flat road reads (0, 0, +g)).
    `wheel_speed_mps` are the four ABS wheel speeds scaled by the nominal rolling radius, in
    `WHEEL_ORDER`. `steering_wheel_angle_rad` is the hand-wheel angle (road-wheel angle times the
    steering ratio). `gear` is the engaged gear (1..6, 0 for neutral) or -1 when unknown.
    """

    time_s: float
    specific_force_mps2: np.ndarray
    yaw_rate_radps: float
    roll_rate_radps: float
    wheel_speed_mps: np.ndarray
    steering_wheel_angle_rad: float
    engine_speed_radps: float
    turbine_speed_radps: float
    engine_torque_nm: float
    brake_pressure_bar: float
    gear: int

    @property
    def ax_mps2(self) -> float:
        """Longitudinal specific force."""
        return float(self.specific_force_mps2[0])

    @property
    def ay_mps2(self) -> float:
        """Lateral specific force."""
        return float(self.specific_force_mps2[1])


@dataclass(frozen=True, slots=True)
class RadarTrack:
    """One radar target, relative to the ego radar: range along the lane, its rate, and the
    target's own acceleration (as an automotive radar's tracker reports it)."""

    track_id: int
    range_m: float
    range_rate_mps: float
    acceleration_mps2: float
    azimuth_rad: float


@dataclass(frozen=True, slots=True)
class RadarSample:
    """Forward-radar output: the in-lane front vehicle and the vehicle ahead of it, if seen."""

    time_s: float
    front: RadarTrack | None = None
    front_of_front: RadarTrack | None = None


@dataclass(frozen=True, slots=True)
class LeadBroadcast:
    """A V2V message from the front vehicle: its planned motion over the next seconds (the
    path-prediction part of an SAE J2735 basic safety message, as a connected or cooperative
    ACC receives it). `time_s` is the send time; `horizon_s` are times after it, with the
    planned speed and acceleration at each. This is the thesis's sec. 5.4.2 setting: "the
    front vehicle's future motion using real traffic data was fed in the NMPC logic"."""

    time_s: float
    sender_id: int
    horizon_s: np.ndarray
    speed_mps: np.ndarray
    acceleration_mps2: np.ndarray


@dataclass(frozen=True, slots=True)
class LanePreview:
    """What a forward lane camera and a map give a controller: no bank, no grade.

    `lateral_offset_m` is the vehicle reference point's offset from the lane centre (positive
    left), `heading_error_rad` the vehicle heading minus the lane heading (positive
    counter-clockwise). `preview_distance_m` are distances ahead along the lane and
    `curvature_1pm` the lane curvature there (positive for a left curve). `lane_width_m` is the
    current lane width.
    """

    time_s: float
    lateral_offset_m: float
    heading_error_rad: float
    preview_distance_m: np.ndarray
    curvature_1pm: np.ndarray
    lane_width_m: float

    def curvature_at(self, distance_m: np.ndarray | float) -> np.ndarray:
        """Lane curvature at distances ahead, linearly interpolated in the preview."""
        return np.interp(distance_m, self.preview_distance_m, self.curvature_1pm)


@dataclass(frozen=True, slots=True)
class DriverCommand:
    """Actuator-level command into the plant.

    `road_wheel_angle_rad` is the commanded mean front road-wheel angle (the steering actuator
    adds its lag and rate limit). `throttle` is 0..1, `brake_pressure_bar` the master-cylinder
    pressure. `gear` None lets the transmission's shift schedule choose.
    """

    road_wheel_angle_rad: float = 0.0
    throttle: float = 0.0
    brake_pressure_bar: float = 0.0
    gear: int | None = None


@dataclass(frozen=True, slots=True)
class MotionCommand:
    """Controller-level command: a road-wheel angle and a desired longitudinal acceleration,
    which the vehicle's low-level controller turns into throttle or brake (as a production ACC
    interface does). `gear` None lets the shift schedule choose."""

    road_wheel_angle_rad: float = 0.0
    acceleration_mps2: float = 0.0
    gear: int | None = None


def as_floats(values) -> list[float]:
    """A bus vector (`SensorSample.wheel_speed_mps`, `specific_force_mps2`) as Python floats:
    one `tolist` for a 1-D float array (the 100 Hz consumers' cost is numpy calls)."""
    if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype == np.float64:
        return values.tolist()
    return [float(v) for v in values]


def finite_or_zero(value: float) -> float:
    """Zero a non-finite actuator output (openpilot's rule: never send NaN to an actuator)."""
    value = float(value)
    return value if math.isfinite(value) else 0.0


@dataclass(slots=True)
class BusLog:
    """Growing, column-per-channel log of sensor samples (for recordings and offline replays)."""

    samples: list[SensorSample] = field(default_factory=list)

    def append(self, sample: SensorSample) -> None:
        self.samples.append(sample)

    def column(self, name: str) -> np.ndarray:
        """A channel as an array; vector channels give a 2-D array."""
        return np.array([getattr(s, name) for s in self.samples])
