"""One `SensorSample` for tests: a car at rest-like defaults on a level road, any field
overridden by keyword (shared test helper)."""

from __future__ import annotations

import numpy as np

from mjdrive.vehicle.bus import SensorSample


def sensor_sample(**changes) -> SensorSample:
    """A level, straight-driving sample (20 m/s wheels, 4th gear); `changes` replace fields."""
    fields = dict(
        time_s=0.0,
        specific_force_mps2=np.array([0.0, 0.0, 9.81]),
        yaw_rate_radps=0.0,
        roll_rate_radps=0.0,
        wheel_speed_mps=np.full(4, 20.0),
        steering_wheel_angle_rad=0.0,
        engine_speed_radps=200.0,
        turbine_speed_radps=200.0,
        engine_torque_nm=50.0,
        brake_pressure_bar=0.0,
        gear=4,
    )
    fields.update(changes)
    return SensorSample(**fields)
