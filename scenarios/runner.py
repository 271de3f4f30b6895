"""Runs a resolved scenario: builds road, plant, sensors and stack, and drives the multi-rate loop.

Order within a tick (fixed, so runs are deterministic): sensors, camera and radar, estimators
(road, then lead vehicle), lateral control, longitudinal control, low-level actuation,
recording; then the plant and the traffic advance one tick.
Ground truth is read only for the sensors that physically see it (camera) and for the trace;
the stack receives bus types only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import VehicleParams, load_vehicle
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.driver import KPH, DrivingPlan
from mjdrive.scenarios.recorded_channels import record_row
from mjdrive.scenarios.run_end import RunEnd
from mjdrive.scenarios.schedule import MultiRateSchedule
from mjdrive.scenarios.stack import (
    Estimates,
    LateralInputs,
    LateralOutput,
    LongitudinalInputs,
    LongitudinalOutput,
    build_estimator,
    build_lateral,
    build_lead_estimator,
    build_longitudinal,
)
from mjdrive.scenarios.trace import Trace
from mjdrive.scenarios.traffic_runtime import build_traffic
from mjdrive.vehicle.bus import (
    DriverCommand,
    LanePreview,
    LeadBroadcast,
    MotionCommand,
    RadarSample,
    SensorSample,
    finite_or_zero,
)
from mjdrive.vehicle.camera import CameraConfig, LaneCamera, LaneGeometry
from mjdrive.world.road_file import load_road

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
    end_reason: str = "duration"  # scenarios.run_end.REASONS
    plant_path: str = ""  # Plant.compute_path: which plant code ran


def ego_lane(road, lane: int) -> LaneGeometry:
    """The ego's lane (0 = rightmost, as in right-hand traffic)."""
    if not 0 <= lane < road.lane_count:
        raise ScenarioError(
            f"scenario: 'road.lane' = {lane} does not exist; "
            f"the road has lanes 0..{road.lane_count - 1}"
        )
    return LaneGeometry(centre_offset_m=road.lane_center_t_m(lane), width_m=road.lane_width_m)


def reachable_stations(scenario: dict[str, Any], road) -> tuple[float, float]:
    """The stations a run can reach: its start to start + duration x a speed bound (the larger
    of the initial, set and profile speeds, plus 30 %), with margins; only these are built as
    MuJoCo surface, which keeps long roads cheap for short runs."""
    driver = scenario["driver"]
    profile = [row[1] for row in driver["speed_profile"]]
    speed = max([scenario["initial"]["speed_kph"], driver["set_speed_kph"], *profile]) * KPH
    start = scenario["initial"]["station_m"]
    end = start + 1.3 * speed * scenario["duration_s"] + 100.0
    return max(0.0, start - 30.0), min(road.length_m, end)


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
    from mjdrive.vehicle.sensors import SensorConfig

    config = SensorConfig.default().scaled_noise(scenario["sensors"]["noise_scale"])
    if scenario["sensors"]["overrides"]:
        try:
            config = config.with_overrides(scenario["sensors"]["overrides"])
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"scenario: 'sensors.overrides': {exc}") from exc
    return config


class ScenarioRun:
    """One run: everything built up front (so bad input fails before anything is written)."""

    def __init__(self, scenario: dict[str, Any]) -> None:
        from mjdrive.vehicle.lowlevel import AccelerationTracker
        from mjdrive.vehicle.plant import InitialState, Plant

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
        s_range = reachable_stations(scenario, self.road)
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
            surface_options={
                "s_range": s_range,
                "max_height_error_m": scenario["road"]["surface_height_error_m"],
                "max_normal_error_rad": math.radians(scenario["road"]["surface_normal_error_deg"]),
            },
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
                "radar": rates["radar_hz"],
                "lead_estimator": rates["lead_estimator_hz"],
                "record": rates["record_hz"],
            },
        )
        self.plan = DrivingPlan.from_scenario(scenario["driver"])
        stack = scenario["stack"]
        self.estimator = build_estimator(
            stack["estimator"], params=nominal, config=scenario["estimator"]["config"]
        )
        self.lead_estimator = build_lead_estimator(stack["lead_estimator"])
        self.traffic = build_traffic(
            scenario,
            road=self.road,
            lane=self.lane,
            plant=self.plant,
            rng=np.random.default_rng(seeds[2]),
        )
        self.lateral = build_lateral(
            stack["lateral"], params=nominal, plan=self.plan, lane_keeper=scenario["lane_keeper"]
        )
        self.ending = RunEnd.for_run(
            road=self.road, s_range=s_range, params=plant_params, traffic=self.traffic
        )
        self._v2v = self.traffic is not None and scenario["acc"]["prediction"] == "broadcast"
        self.longitudinal = build_longitudinal(
            stack["longitudinal"], params=nominal, plan=self.plan, acc=scenario["acc"]
        )
        self.last_result: RunResult | None = None
        self.tracker = AccelerationTracker(
            params=nominal, engine_map=load_engine_map(nominal.powertrain)
        )

    def run(self, *, progress: ProgressCallback | None = None) -> RunResult:
        """Drive the loop; on an exception or Ctrl-C the partial trace is still returned (the
        caller writes it) and the exception is re-raised after `result.completed` is set."""
        result = RunResult(scenario=self.scenario, trace=Trace(), road=self.road, lane=self.lane)
        result.plant_path = self.plant.compute_path
        self.last_result = result
        started = time.perf_counter()
        try:
            self._loop(result, progress)
            result.completed = True
        except BaseException as exc:  # noqa: BLE001 - re-raised below, after bookkeeping
            result.error = f"{type(exc).__name__}: {exc}"
            result.end_reason = "interrupted"
            raise
        finally:
            result.trace.finish()
            result.wall_time_s = time.perf_counter() - started
            result.simulated_s = self.plant.time_s
        return result

    def _loop(self, result: RunResult, progress: ProgressCallback | None) -> None:
        sch, plant = self.schedule, self.plant
        duration = self.scenario["duration_s"]
        ticks = sch.ticks_for(duration)
        state = LoopState(station_hint_m=self.scenario["initial"]["station_m"])
        result.timings = {"estimator": [], "lead_estimator": [], "lateral": [], "longitudinal": []}
        report_every = max(1, ticks // 20)
        for tick in range(ticks):
            self._tick(tick, state, result)
            if sch.due("record", tick) or sch.due("camera", tick):
                # the truth at this time was read for the row or the camera (cached): the end?
                end = self.ending.reason(time_s=plant.time_s, station_m=plant.truth().station_m)
                if end is not None:
                    result.end_reason = end
                    return
            plant.step(state.command, n_steps=sch.tick_steps)
            if self.traffic is not None:
                self.traffic.step(dt_s=sch.tick_s)
            if progress is not None and tick % report_every == 0:
                progress(plant.time_s, duration)

    def _tick(self, tick: int, state: LoopState, result: RunResult) -> None:
        """Run every component due at this tick, in the fixed order of the module docstring."""
        sch, plant, timings = self.schedule, self.plant, result.timings
        now = plant.time_s
        due = {name: sch.due(name, tick) for name in sch.period_steps}
        if due["sensor"]:
            state.sample = plant.sense()
            speed = np.nanmean(state.sample.wheel_speed_mps)
            state.station_hint_m += (float(speed) if np.isfinite(speed) else 0.0) * sch.period_s(
                "sensor"
            )
        if due["camera"] or due["radar"]:
            truth = plant.truth()
            if due["camera"]:
                state.preview = self.camera.observe(time_s=now, truth=truth)
            if due["radar"] and self.traffic is not None:
                state.radar = self.traffic.radar(time_s=now, ego=truth)
                if self._v2v:
                    state.broadcast = self.traffic.broadcast(time_s=now, ego=truth)
        if self.estimator is not None and due["estimator"]:
            t0 = time.perf_counter()
            state.estimates = replace(state.estimates, road=self.estimator.step(state.sample))
            timings["estimator"].append(time.perf_counter() - t0)
        if self.lead_estimator is not None and due["lead_estimator"] and state.radar is not None:
            t0 = time.perf_counter()
            lead, predictions = self.lead_estimator.step(radar=state.radar, sample=state.sample)
            state.estimates = replace(state.estimates, lead=lead, lead_predictions=predictions)
            timings["lead_estimator"].append(time.perf_counter() - t0)
        if due["lateral"]:
            t0 = time.perf_counter()
            out = self.lateral.step(
                LateralInputs(
                    sample=state.sample,
                    estimate=state.estimates.road,
                    preview=state.preview,
                    station_hint_m=state.station_hint_m,
                )
            )
            timings["lateral"].append(time.perf_counter() - t0)
            state.steer = finite_or_zero(out.road_wheel_angle_rad)
            state.lateral = out
        if due["longitudinal"]:
            t0 = time.perf_counter()
            state.longitudinal = self.longitudinal.step(
                LongitudinalInputs(
                    sample=state.sample,
                    estimates=state.estimates,
                    preview=state.preview,
                    radar=state.radar,
                    broadcast=state.broadcast,
                    time_s=now,
                    station_hint_m=state.station_hint_m,
                    dt_s=sch.period_s("longitudinal"),
                )
            )
            timings["longitudinal"].append(time.perf_counter() - t0)
        if due["sensor"]:
            state.command = self.tracker.command(
                motion=MotionCommand(
                    road_wheel_angle_rad=state.steer,
                    acceleration_mps2=finite_or_zero(state.longitudinal.acceleration_mps2),
                    gear=state.longitudinal.gear,
                ),
                sample=state.sample,
                dt_s=sch.period_s("sensor"),
            )
        if due["record"]:
            self._record(result.trace, tick, state, fresh_lateral=due["lateral"])

    def _record(self, trace: Trace, tick: int, state: LoopState, *, fresh_lateral: bool) -> None:
        truth = self.plant.truth()
        record_row(
            trace=trace,
            truth=truth,
            sample=state.sample,
            estimate=state.estimates.road,
            command=state.command,
            accel_cmd_mps2=state.longitudinal.acceleration_mps2,
            lateral_details={**state.lateral.details, **state.longitudinal.details},
            lane=self.lane,
            pose=self.plant.body_pose() if self._pose_due(tick) else None,
            steering_ratio=self.nominal.steering.ratio,
        )
        if fresh_lateral:
            for name, vector in state.lateral.vectors.items():
                trace.vector(name, vector)
        for name, vector in state.longitudinal.vectors.items():
            trace.vector(name, vector)
        if self.traffic is not None:
            self.traffic.record(
                trace=trace,
                ego=truth,
                radar=state.radar,
                estimates=state.estimates,
                pose_due=self._pose_due(tick),
            )

    def _pose_due(self, tick: int) -> bool:
        period = self.schedule.period_steps["record"] * self.scenario["recording"]["decimate_3d"]
        return (tick * self.schedule.tick_steps) % period == 0


@dataclass
class LoopState:
    """What the loop carries from tick to tick: the latest output of every component."""

    station_hint_m: float
    sample: SensorSample | None = None
    preview: LanePreview | None = None
    radar: RadarSample | None = None
    broadcast: LeadBroadcast | None = None
    estimates: Estimates = field(default_factory=Estimates)
    steer: float = 0.0
    lateral: LateralOutput = field(default_factory=lambda: LateralOutput(0.0, {}))
    longitudinal: LongitudinalOutput = field(default_factory=lambda: LongitudinalOutput(0.0))
    command: DriverCommand = field(default_factory=DriverCommand)
