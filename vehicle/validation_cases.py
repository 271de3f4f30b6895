"""Validation manoeuvres: each builds a road with H1's Road API, drives the plant, measures.

Returns measurements only; `vehicle.validation` turns them into rows against the references.
All roads are built programmatically (`world.road_file.parse_road_toml`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.bus import DriverCommand
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.plant_truth import body_rotation
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.truth import road_frame
from mjdrive.vehicle.validation_driver import ReferencePath, ValidationDriver, straight_offset_path
from mjdrive.world.road_file import parse_road_toml

CONTROL_DT_S = 0.01


def make_road(
    *, name: str, plan_view: list[dict], bank_deg: float = 0.0, grade_pct: float = 0.0
) -> object:
    """A three-lane road with constant bank and grade (a plane when the plan view is straight)."""
    length = sum(float(seg["length_m"]) for seg in plan_view)
    data: dict = {
        "name": name,
        "lanes": {"count": 3, "width_m": 3.6, "shoulder_m": 2.0},
        "plan_view": plan_view,
    }
    if bank_deg:
        data["bank_stations"] = {"s_m": [0.0, length], "bank_deg": [bank_deg, bank_deg]}
    if grade_pct:
        data["grade_stations"] = {"s_m": [0.0, length], "grade_pct": [grade_pct, grade_pct]}
    return parse_road_toml(data, file=f"<validation:{name}>")


def _plant(params: VehicleParams, road, initial: InitialState) -> Plant:
    return Plant(
        road=road,
        params=params,
        initial=initial,
        sensors=SensorConfig.noiseless(),
        rng=np.random.default_rng(0),
    )


@dataclass(frozen=True, slots=True)
class CorneringResult:
    speed_mps: float
    road_wheel_angle_rad: float
    yaw_rate_radps: float
    sideslip_rad: float
    ay_mps2: float
    roll_rad: float


def steady_cornering(
    params: VehicleParams, *, speed_kph: float, ay_mps2: float, quick: bool
) -> CorneringResult:
    """Steady state on a circle of radius V^2 / a_y at constant speed.

    The path follower brings the car onto the circle for the first half; then the steering
    command is frozen at the mean road-wheel angle of the last second (a constant-steer test,
    free of follower dynamics) and the last `window` seconds are averaged.
    """
    v = speed_kph / 3.6
    duration = 9.0 if quick else 14.0
    kappa = ay_mps2 / (v * v)
    road = make_road(
        name="circle",
        plan_view=[{"type": "arc", "length_m": v * duration + 60.0, "curvature_1pm": kappa}],
    )
    plant = _plant(params, road, InitialState(station_m=5.0, speed_mps=v))
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(), speed_mps=v, dt_s=CONTROL_DT_S
    )
    n = plant.steps_for_period(CONTROL_DT_S)
    steps = round(duration / CONTROL_DT_S)
    freeze = steps // 2
    window = round((2.0 if quick else 4.0) / CONTROL_DT_S)
    angles, samples = [], []
    held: float | None = None
    for k in range(steps):
        truth = plant.truth()
        if freeze - round(1.0 / CONTROL_DT_S) <= k < freeze:
            angles.append(truth.road_wheel_angle_rad)
        if k == freeze:
            held = float(np.mean(angles))
        if k >= steps - window:
            samples.append(
                (
                    truth.speed_mps,
                    truth.road_wheel_angle_rad,
                    truth.yaw_rate_radps,
                    truth.sideslip_rad,
                    truth.ay_mps2,
                    truth.roll_rad,
                )
            )
        command = driver.command(truth)
        if held is not None:
            command = DriverCommand(road_wheel_angle_rad=held, throttle=command.throttle)
        plant.step(command, n_steps=n)
    mean = np.mean(np.array(samples), axis=0)
    return CorneringResult(*(float(x) for x in mean))


@dataclass(frozen=True, slots=True)
class ParkedResult:
    specific_force_mps2: np.ndarray  # body axes, averaged over the last second
    roll_rad: float  # body relative to road
    pitch_rad: float  # body relative to road, ISO (nose down positive)
    creep_m: float  # horizontal displacement from the start of the hold


def _pitch_relative_to_road(plant: Plant, normal: np.ndarray) -> float:
    rot = body_rotation(plant)
    return math.atan2(-float(rot[:, 0] @ normal), float(rot[:, 2] @ normal))


def parked(
    params: VehicleParams,
    *,
    bank_deg: float,
    grade_pct: float,
    quick: bool,
    brake_bar: float = 30.0,
) -> ParkedResult:
    """Stand on a banked or graded road, brakes on, in neutral; measure IMU, attitude, creep."""
    road = make_road(
        name="parking",
        plan_view=[{"type": "line", "length_m": 60.0}],
        bank_deg=bank_deg,
        grade_pct=grade_pct,
    )
    plant = _plant(params, road, InitialState(station_m=20.0, gear=0))
    n = plant.steps_for_period(CONTROL_DT_S)
    command = DriverCommand(brake_pressure_bar=brake_bar, gear=0)
    start = plant.truth()
    hold = 3.0 if quick else 10.0
    forces = []
    steps = round(hold / CONTROL_DT_S)
    for k in range(steps):
        plant.step(command, n_steps=n)
        if k >= steps - round(1.0 / CONTROL_DT_S):
            forces.append(plant.ideal_signals().specific_force_mps2)
    end = plant.truth()
    frame = road_frame(road, station_m=end.station_m, offset_m=end.lateral_offset_m)
    return ParkedResult(
        specific_force_mps2=np.mean(np.array(forces), axis=0),
        roll_rad=end.roll_rad,
        pitch_rad=_pitch_relative_to_road(plant, frame.normal),
        creep_m=math.hypot(end.x_m - start.x_m, end.y_m - start.y_m),
    )


@dataclass(frozen=True, slots=True)
class DecelerationResult:
    deceleration_mps2: float  # mean over the window, from the speed change
    speeds_mps: np.ndarray  # sampled over the window (for the reference)


def straight_deceleration(
    params: VehicleParams, *, speed_kph: float, brake_bar: float, window_s: tuple[float, float]
) -> DecelerationResult:
    """Coast (or brake at a constant pressure) in neutral on a flat straight, wheel straight."""
    v0 = speed_kph / 3.6
    road = make_road(
        name="straight", plan_view=[{"type": "line", "length_m": v0 * window_s[1] + 80}]
    )
    plant = _plant(params, road, InitialState(station_m=10.0, speed_mps=v0, gear=0))
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(), speed_mps=v0, dt_s=CONTROL_DT_S
    )
    n = plant.steps_for_period(CONTROL_DT_S)
    speeds, times = [], []
    for _ in range(round(window_s[1] / CONTROL_DT_S) + 1):
        truth = plant.truth()
        if truth.time_s >= window_s[0] - 1e-9:
            speeds.append(truth.speed_mps)
            times.append(truth.time_s)
        steer = driver.command(truth).road_wheel_angle_rad
        plant.step(
            DriverCommand(road_wheel_angle_rad=steer, brake_pressure_bar=brake_bar, gear=0),
            n_steps=n,
        )
    speeds_arr = np.array(speeds)
    slope = np.polyfit(np.array(times), speeds_arr, 1)[0]
    return DecelerationResult(deceleration_mps2=float(-slope), speeds_mps=speeds_arr)


@dataclass(frozen=True, slots=True)
class LaneChangeResult:
    min_cone_clearance_m: float  # smallest lateral clearance of the footprint to a gate edge
    peak_ay_mps2: float
    peak_roll_rad: float
    speed_mps: float


# ISO 3888-1 gates: (start, length, width as (a, b) meaning a * vehicle width + b, centre offset)
ISO_3888_1_SECTIONS = (
    (0.0, 15.0, (1.1, 0.25), 0.0),
    (45.0, 25.0, (1.2, 0.25), 3.5),
    (95.0, 15.0, (1.3, 0.25), 0.0),
)


def iso_lane_change_path(start_m: float) -> ReferencePath:
    """Gate centres joined through sections 2 and 4 by cycloid blends
    t = A (u - sin(2 pi u) / (2 pi)), whose slope and curvature vanish at both ends."""

    def phase(s: float) -> tuple[float, float, float]:
        x = s - start_m
        for a, b, sign in ((15.0, 45.0, 1.0), (70.0, 95.0, -1.0)):
            if a <= x <= b:
                span = b - a
                u = (x - a) / span
                base = 0.0 if sign > 0 else 3.5
                w = 2.0 * math.pi
                return (
                    base + sign * 3.5 * (u - math.sin(w * u) / w),
                    sign * 3.5 * (1.0 - math.cos(w * u)) / span,
                    sign * 3.5 * w * math.sin(w * u) / span**2,
                )
        return (3.5 if 45.0 < x < 70.0 else 0.0), 0.0, 0.0

    return ReferencePath(
        offset=lambda s: phase(s)[0], slope=lambda s: phase(s)[1], curvature=lambda s: phase(s)[2]
    )


def double_lane_change(
    params: VehicleParams,
    *,
    speed_kph: float = 60.0,
    vehicle_width_m: float,
    overhang_m: float = 0.95,
) -> LaneChangeResult:
    """ISO 3888-1 at constant speed with the validation path follower; checks the gates."""
    v = speed_kph / 3.6
    start = 60.0
    road = make_road(name="dlc", plan_view=[{"type": "line", "length_m": start + 200.0}])
    plant = _plant(params, road, InitialState(station_m=5.0, speed_mps=v))
    path = iso_lane_change_path(start)
    driver = ValidationDriver(params=params, road=road, path=path, speed_mps=v, dt_s=CONTROL_DT_S)
    n = plant.steps_for_period(CONTROL_DT_S)
    c = params.chassis
    xs = (c.cg_to_front_axle_m + overhang_m, -c.cg_to_rear_axle_m - overhang_m)
    clearance, peak_ay, peak_roll = math.inf, 0.0, 0.0
    while True:
        truth = plant.truth()
        rel = truth.station_m - start
        if rel > 130.0:
            break
        cos_h, sin_h = math.cos(truth.heading_error_rad), math.sin(truth.heading_error_rad)
        for x in xs:
            for y in (0.5 * vehicle_width_m, -0.5 * vehicle_width_m):
                s_c = rel + x * cos_h - y * sin_h
                t_c = truth.lateral_offset_m + x * sin_h + y * cos_h
                for s0, length, (a, b), centre in ISO_3888_1_SECTIONS:
                    if s0 <= s_c <= s0 + length:
                        half = 0.5 * (a * vehicle_width_m + b)
                        clearance = min(clearance, half - abs(t_c - centre))
        if rel > -5.0:
            peak_ay = max(peak_ay, abs(truth.ay_mps2))
            peak_roll = max(peak_roll, abs(truth.roll_rad))
        plant.step(driver.command(truth), n_steps=n)
    return LaneChangeResult(
        min_cone_clearance_m=clearance,
        peak_ay_mps2=peak_ay,
        peak_roll_rad=peak_roll,
        speed_mps=truth.speed_mps,
    )
