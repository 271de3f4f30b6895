"""Runs a resolved scenario: builds road, plant, sensors and stack, and drives the multi-rate loop.

Order within a tick (fixed, so runs are deterministic): sensors, camera, estimator, lateral
control, longitudinal control, low-level actuation, recording, then the plant advances one tick.
Ground truth is read only for the sensors that physically see it (camera) and for the trace;
the stack receives bus types only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.engine_map import load_engine_map
from models.params import VehicleParams, load_vehicle
from scenarios.config import ScenarioError
from scenarios.driver import KPH, DrivingPlan
from scenarios.schedule import MultiRateSchedule
from scenarios.stack import (
    LateralInputs,
    LongitudinalInputs,
    build_estimator,
    build_lateral,
    build_longitudinal,
)
from scenarios.trace import Trace
from vehicle.bus import MotionCommand, SensorSample, finite_or_zero
from vehicle.camera import CameraConfig, LaneCamera, LaneGeometry, lane_errors
from world.road_file import load_road

ProgressCallback = Callable[[float, float], None]


@dataclass
class RunResult:
    scenario: dict[str, Any]
    trace: Trace
    completed: bool = False
    wall_time_s: float = 0.0
    simulated_s: float = 0.0
    error: str = ""
    road: Any = None
    lane: LaneGeometry | None = None
    timings: dict[str, list[float]] = field(default_factory=dict)


def ego_lane(road, lane: int) -> LaneGeometry:
    """The ego's lane (0 = rightmost, as in right-hand traffic)."""
    if not 0 <= lane < road.lane_count:
        raise ScenarioError(
            f"scenario: 'road.lane' = {lane} does not exist; "
            f"the road has lanes 0..{road.lane_count - 1}"
        )
    return LaneGeometry(centre_offset_m=road.lane_center_t_m(lane), width_m=road.lane_width_m)


def build_params(scenario: dict[str, Any]) -> tuple[VehicleParams, VehicleParams]:
    """(plant parameters, nominal parameters): each an explicit perturbation of the file."""
    base = load_vehicle(scenario["vehicle"]["name"])
    plant = base.with_overrides(scenario["vehicle"]["plant_overrides"])
    nominal = base.with_overrides(scenario["vehicle"]["nominal_overrides"])
    return plant, nominal


def load_scenario_road(scenario: dict[str, Any]):
    spec = scenario["road"]
    return load_road(spec["file"] or spec["name"])


def _sensor_config(scenario: dict[str, Any]):
    from vehicle.sensors import SensorConfig

    config = SensorConfig.default().scaled_noise(scenario["sensors"]["noise_scale"])
    if scenario["sensors"]["overrides"]:
        config = config.with_overrides(scenario["sensors"]["overrides"])
    return config


class ScenarioRun:
    """One run: everything built up front (so bad input fails before anything is written)."""

    def __init__(self, scenario: dict[str, Any]) -> None:
        from vehicle.lowlevel import AccelerationTracker
        from vehicle.plant import InitialState, Plant

        self.scenario = scenario
        seeds = np.random.SeedSequence(scenario["seed"]).spawn(4)
        self.road = load_scenario_road(scenario)
        self.lane = ego_lane(self.road, scenario["road"]["lane"])
        plant_params, nominal = build_params(scenario)
        self.nominal = nominal
        init = scenario["initial"]
        if not 0.0 <= init["station_m"] < self.road.length_m:
            raise ScenarioError(
                f"scenario: 'initial.station_m' = {init['station_m']} is off the road "
                f"(length {self.road.length_m:.1f} m)"
            )
        self.plant = Plant(
            road=self.road,
            params=plant_params,
            initial=InitialState(
                station_m=init["station_m"],
                lateral_offset_m=self.lane.centre_offset_m + init["lateral_offset_m"],
                speed_mps=init["speed_kph"] * KPH,
                heading_error_rad=math.radians(init["heading_error_deg"]),
            ),
            sensors=_sensor_config(scenario),
            rng=np.random.default_rng(seeds[0]),
            physics_step_s=scenario["physics_step_s"],
        )
        self.camera = LaneCamera(
            road=self.road,
            lane=self.lane,
            config=CameraConfig().scaled(scenario["sensors"]["camera_noise_scale"]),
            rng=np.random.default_rng(seeds[1]),
        )
        rates = scenario["rates"]
        self.schedule = MultiRateSchedule.build(
            physics_step_s=self.plant.physics_step_s,
            rates_hz={
                "sensor": rates["sensor_hz"],
                "camera": rates["camera_hz"],
                "estimator": rates["estimator_hz"],
                "lateral": rates["lateral_hz"],
                "longitudinal": rates["longitudinal_hz"],
                "record": rates["record_hz"],
            },
        )
        self.plan = DrivingPlan.from_scenario(scenario["driver"])
        stack = scenario["stack"]
        self.estimator = build_estimator(stack["estimator"], params=nominal)
        self.lateral = build_lateral(
            stack["lateral"], params=nominal, plan=self.plan, lane_keeper=scenario["lane_keeper"]
        )
        self.longitudinal = build_longitudinal(
            stack["longitudinal"], params=nominal, plan=self.plan
        )
        self.last_result: RunResult | None = None
        self.tracker = AccelerationTracker(
            params=nominal, engine_map=load_engine_map(nominal.powertrain)
        )

    def run(self, *, progress: ProgressCallback | None = None) -> RunResult:
        """Drive the loop; on an exception or Ctrl-C the partial trace is still returned (the
        caller writes it) and the exception is re-raised after `result.completed` is set."""
        result = RunResult(scenario=self.scenario, trace=Trace(), road=self.road, lane=self.lane)
        self.last_result = result
        started = time.perf_counter()
        try:
            self._loop(result, progress)
            result.completed = True
        except BaseException as exc:  # noqa: BLE001 - re-raised below, after bookkeeping
            result.error = f"{type(exc).__name__}: {exc}"
            raise
        finally:
            result.trace.finish()
            result.wall_time_s = time.perf_counter() - started
            result.simulated_s = self.plant.time_s
        return result

    def _loop(self, result: RunResult, progress: ProgressCallback | None) -> None:
        sch, plant, trace = self.schedule, self.plant, result.trace
        duration = self.scenario["duration_s"]
        ticks = sch.ticks_for(duration)
        sensor_dt = sch.period_s("sensor")
        lon_dt = sch.period_s("longitudinal")
        station_hint = self.scenario["initial"]["station_m"]
        sample: SensorSample | None = None
        preview = estimate = None
        steer, accel = 0.0, 0.0
        command = None
        lateral_details: dict[str, float] = {}
        lateral_vectors: dict[str, np.ndarray] = {}
        timings = result.timings = {"estimator": [], "lateral": [], "longitudinal": []}
        report_every = max(1, ticks // 20)
        for tick in range(ticks):
            now = plant.time_s
            if sch.due("sensor", tick):
                sample = plant.sense()
                speed = np.nanmean(sample.wheel_speed_mps)
                station_hint += (0.0 if not np.isfinite(speed) else float(speed)) * sensor_dt
            if sch.due("camera", tick):
                pose = plant.truth()
                preview = self.camera.observe(
                    time_s=now,
                    x_m=pose.x_m,
                    y_m=pose.y_m,
                    yaw_rad=pose.yaw_rad,
                    speed_mps=pose.speed_mps,
                )
            if self.estimator is not None and sch.due("estimator", tick):
                t0 = time.perf_counter()
                estimate = self.estimator.step(sample)
                timings["estimator"].append(time.perf_counter() - t0)
            if sch.due("lateral", tick):
                t0 = time.perf_counter()
                out = self.lateral.step(
                    LateralInputs(
                        sample=sample,
                        estimate=estimate,
                        preview=preview,
                        station_hint_m=station_hint,
                    )
                )
                timings["lateral"].append(time.perf_counter() - t0)
                steer = finite_or_zero(out.road_wheel_angle_rad)
                lateral_details = out.details
                lateral_vectors = out.vectors
            if sch.due("longitudinal", tick):
                t0 = time.perf_counter()
                accel = finite_or_zero(
                    self.longitudinal.step(
                        LongitudinalInputs(
                            sample=sample,
                            estimate=estimate,
                            preview=preview,
                            radar=None,
                            time_s=now,
                            station_hint_m=station_hint,
                            dt_s=lon_dt,
                        )
                    )
                )
                timings["longitudinal"].append(time.perf_counter() - t0)
            if sch.due("sensor", tick):
                command = self.tracker.command(
                    motion=MotionCommand(road_wheel_angle_rad=steer, acceleration_mps2=accel),
                    sample=sample,
                    dt_s=sensor_dt,
                )
            if sch.due("record", tick):
                self._record(trace, tick, sample, estimate, command, accel, lateral_details)
                if sch.due("lateral", tick):
                    for name, vector in lateral_vectors.items():
                        trace.vector(name, vector)
            plant.step(command, n_steps=sch.tick_steps)
            if progress is not None and tick % report_every == 0:
                progress(plant.time_s, duration)

    def _record(self, trace, tick, sample, estimate, command, accel_cmd, lateral_details) -> None:
        from scenarios.recorded_channels import record_row

        record_row(
            trace=trace,
            truth=self.plant.truth(),
            sample=sample,
            estimate=estimate,
            command=command,
            accel_cmd_mps2=accel_cmd,
            lateral_details=lateral_details,
            lane_error=lambda t: lane_errors(
                self.road,
                self.lane,
                x_m=t.x_m,
                y_m=t.y_m,
                yaw_rad=t.yaw_rad,
                s_guess=t.station_m,
            ),
            pose=self.plant.body_pose() if self._pose_due(tick) else None,
            steering_ratio=self.nominal.steering.ratio,
        )

    def _pose_due(self, tick: int) -> bool:
        period = self.schedule.period_steps["record"] * self.scenario["recording"]["decimate_3d"]
        return (tick * self.schedule.tick_steps) % period == 0
