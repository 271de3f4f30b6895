"""Issue 3's robustness run: 10 minutes of mixed driving at the 2 ms physics step.

An 11 km road (3 km straight, a 3 km arc of R = 800 m, 6 km straight) on a 4 % grade and a
3 deg bank. The truth-fed validation path follower holds the lane while its target speed swings
between 50 and 108 km/h over 90 s. Every 40 s a 4 s, 80 bar brake event takes over, which brings
the car to a stop from the lower speeds. The steering gets a 0.02 rad, 2 rad/s weave plus noise.
Every 10 ms tick checks that qpos, qvel and the sensed specific force are finite. Reported: the
non-finite ticks (must be 0), the distance, the speed range and the wall time.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.validation_cases import make_road
from mjdrive.vehicle.validation_driver import ValidationDriver, straight_offset_path

DURATION_S = 600.0
TICK_S = 0.01


def bench_robustness(*, duration_s: float = DURATION_S) -> dict[str, float]:
    params = load_vehicle("sedan")
    road = make_road(
        name="robustness",
        plan_view=[
            {"type": "line", "length_m": 3000.0},
            {"type": "arc", "length_m": 3000.0, "curvature_1pm": 1.0 / 800.0},
            {"type": "line", "length_m": 6000.0},
        ],
        bank_deg=3.0,
        grade_pct=4.0,
    )
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=20.0, speed_mps=20.0),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(1),
    )
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(), speed_mps=20.0, dt_s=TICK_S
    )
    rng = np.random.default_rng(7)
    n = plant.steps_for_period(TICK_S)
    non_finite, speeds = 0, []
    started = time.perf_counter()
    for k in range(round(duration_s / TICK_S)):
        t = k * TICK_S
        driver.set_speed(22.0 + 8.0 * math.sin(2.0 * math.pi * t / 90.0))
        truth = plant.truth()
        base = driver.command(truth)
        braking = t % 40.0 > 36.0
        steer = base.road_wheel_angle_rad + 0.02 * math.sin(2.0 * t) + 0.003 * rng.standard_normal()
        plant.step(
            bus.DriverCommand(
                road_wheel_angle_rad=steer,
                throttle=0.0 if braking else base.throttle,
                brake_pressure_bar=80.0 if braking else base.brake_pressure_bar,
            ),
            n_steps=n,
        )
        sample = plant.sense()
        finite = np.isfinite(plant.data.qpos).all() and np.isfinite(plant.data.qvel).all()
        non_finite += not (finite and np.isfinite(sample.specific_force_mps2).all())
        speeds.append(truth.speed_mps)
    truth = plant.truth()
    return {
        "robustness_non_finite_ticks": float(non_finite),
        "robustness_simulated_s": plant.time_s,
        "robustness_distance_m": truth.station_m - 20.0,
        "robustness_speed_min_kph": 3.6 * min(speeds),
        "robustness_speed_max_kph": 3.6 * max(speeds),
        "robustness_wall_s": time.perf_counter() - started,
    }
