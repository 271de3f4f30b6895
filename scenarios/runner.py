"""Runs a resolved scenario: builds road, plant, sensors and stack, and drives the multi-rate loop.

Order within a tick (fixed, so runs are deterministic): sensors, camera and radar, estimators
(road, then lead vehicle), lateral control, longitudinal control, low-level actuation,
recording; then the plant and the traffic advance one tick.
Ground truth is read only for the sensors that physically see it (camera) and for the trace;
the stack receives bus types only.
Sensor faults (`sensors.faults`) act on what the sensors publish; the stack's own screens
follow (`scenarios/fault_runtime.py`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from mjdrive.models.engine_map import load_engine_map
from mjdrive.scenarios.components import StackBuilder
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.driver import KPH, DrivingPlan
from mjdrive.scenarios.ego_geometry import ego_geometry
from mjdrive.scenarios.fault_runtime import FaultRuntime, lane_margin_m
from mjdrive.scenarios.protocols import ComponentContext
from mjdrive.scenarios.rates import check_rate_periods
from mjdrive.scenarios.recorded_channels import record_row
from mjdrive.scenarios.run_end import RunEnd
from mjdrive.scenarios.run_state import LOOP_PHASES, LoopState, RunResult, finite_mean
from mjdrive.scenarios.scenario_setup import (
    build_params,
    ego_lane,
    load_scenario_road,
    road_speed_profile,
    sensor_config,
    surface_options,
)
from mjdrive.scenarios.schedule import MultiRateSchedule
from mjdrive.scenarios.stack import (
    build_estimator,
    build_lateral,
    build_lead_estimator,
    build_longitudinal,
)
from mjdrive.scenarios.stack_io import (
    LateralInputs,
    LongitudinalInputs,
)
from mjdrive.scenarios.trace import Trace
from mjdrive.scenarios.traffic_runtime import build_traffic
from mjdrive.vehicle.bus import (
    MotionCommand,
    finite_or_zero,
)
from mjdrive.vehicle.camera import CameraConfig, LaneCamera

ProgressCallback = Callable[[float, float], None]


class ScenarioRun:
    """One run: everything built up front (so bad input fails before anything is written)."""

    def __init__(
        self, scenario: dict[str, Any], *, components: Mapping[str, object] | None = None
    ) -> None:
        """`components` fills stack slots with the caller's objects (`scenarios/protocols.py`);
        the others are built from `scenario["stack"]` (`scenarios/components.py`)."""
        from mjdrive.vehicle.lowlevel import AccelerationTracker
        from mjdrive.vehicle.plant import InitialState, Plant

        self.scenario = scenario
        check_rate_periods(scenario)  # before anything is built
        seeds = np.random.SeedSequence(scenario["seed"]).spawn(5)
        self.road = load_scenario_road(scenario)
        self.lane = ego_lane(self.road, scenario["road"]["lane"], scenario["initial"]["station_m"])
        if scenario["driver"]["set_speed_from_road"]:
            if self.road.lanes is None or not self.road.lanes.speed_records():
                raise ScenarioError(
                    "scenario: 'driver.set_speed_from_road' needs an OpenDRIVE road with road "
                    "type <speed> records along the route"
                )
            scenario["driver"]["speed_profile"] = road_speed_profile(self.road)
        plant_params, nominal = build_params(scenario)
        self.nominal = nominal
        init = scenario["initial"]
        if not 0.0 <= init["station_m"] < self.road.length_m:
            raise ScenarioError(
                f"scenario: 'initial.station_m' = {init['station_m']} is off the road "
                f"(length {self.road.length_m:.1f} m)"
            )
        low_t, high_t = self.road.drivable_t_m
        start_t = self.lane.centre_offset_m + init["lateral_offset_m"]
        if not low_t <= start_t <= high_t:
            raise ScenarioError(
                f"scenario: 'initial.lateral_offset_m' = {init['lateral_offset_m']:g} puts the car "
                f"off the road (expected {low_t - self.lane.centre_offset_m:.2f} to "
                f"{high_t - self.lane.centre_offset_m:.2f} m from the lane centre)"
            )
        surface = surface_options(scenario, self.road)
        # the stations the wheels can drive on: the tiles built, or the whole road (planes)
        s_range = surface.get("s_range", (0.0, self.road.length_m))
        self.plant = Plant(
            road=self.road,
            params=plant_params,
            initial=InitialState(
                station_m=init["station_m"],
                lateral_offset_m=self.lane.centre_offset_m + init["lateral_offset_m"],
                speed_mps=init["speed_kph"] * KPH,
                heading_error_rad=math.radians(init["heading_error_deg"]),
            ),
            sensors=sensor_config(scenario),
            rng=np.random.default_rng(seeds[0]),
            physics_step_s=scenario["physics_step_s"],
            surface_options=surface,
        )
        self.camera = LaneCamera(
            road=self.road,
            lane=self.lane,
            config=CameraConfig().scaled(scenario["sensors"]["camera_noise_scale"]),
            rng=np.random.default_rng(seeds[1]),
        )
        # sensor faults (seeds[4]: the first four streams stay those of a run without faults)
        self.faults = FaultRuntime(
            scenario,
            rng=np.random.default_rng(seeds[4]),
            lane_margin_m=lane_margin_m(lane_width_m=self.lane.width_m, params=plant_params),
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
        slots = StackBuilder(
            scenario,
            context=lambda slot: ComponentContext(
                slot=slot,
                params=nominal,
                plan=self.plan,
                period_s=self.schedule.period_s(slot),
                seed=scenario["seed"],
            ),
            given=components,
        )
        self.estimator = slots.build(
            "estimator",
            lambda: build_estimator(
                stack["estimator"], params=nominal, config=scenario["estimator"]["config"]
            ),
        )
        self.lead_estimator = slots.build(
            "lead_estimator", lambda: build_lead_estimator(stack["lead_estimator"])
        )
        self.traffic = build_traffic(
            scenario,
            road=self.road,
            lane=self.lane,
            plant=self.plant,
            rng=np.random.default_rng(seeds[2]),
        )
        self.lateral = slots.build(
            "lateral",
            lambda: build_lateral(
                stack["lateral"],
                params=nominal,
                plan=self.plan,
                lane_keeper=scenario["lane_keeper"],
            ),
        )
        self.ending = RunEnd.for_run(
            road=self.road, s_range=s_range, params=plant_params, traffic=self.traffic
        )
        self._v2v = self.traffic is not None and scenario["acc"]["prediction"] == "broadcast"
        self.longitudinal = slots.build(
            "longitudinal",
            lambda: build_longitudinal(
                stack["longitudinal"], params=nominal, plan=self.plan, acc=scenario["acc"]
            ),
        )
        self.scenario = slots.recorded_scenario()  # what run.toml records
        self.last_result: RunResult | None = None
        self.tracker = AccelerationTracker(
            params=nominal, engine_map=load_engine_map(nominal.powertrain)
        )

    def run(self, *, progress: ProgressCallback | None = None) -> RunResult:
        """Drive the loop; on an exception or Ctrl-C the partial trace is still returned (the
        caller writes it) and the exception is re-raised after `result.completed` is set."""
        result = RunResult(scenario=self.scenario, trace=Trace(), road=self.road, lane=self.lane)
        result.estimator_path = str(getattr(self.estimator, "compute_path", ""))
        result.trace.static["ego_geometry"] = ego_geometry(self.plant)  # for the 3D recording
        result.plant_path = self.plant.compute_path
        result.lead_path = str(getattr(self.lead_estimator, "compute_path", ""))
        result.lateral_path = str(getattr(self.lateral, "compute_path", ""))
        result.sensor_path = "compiled" if self.plant.sensor_suite.compiled else "python"
        result.camera_path = self.camera.compute_path
        result.longitudinal_path = str(getattr(self.longitudinal, "compute_path", ""))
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
        result.phase_s = phase = dict.fromkeys(LOOP_PHASES, 0.0)
        report_every = max(1, ticks // 20)
        clock = time.perf_counter
        for tick in range(ticks):
            due = self._tick(tick, state, result)
            if due["record"] or due["camera"]:
                # the truth at this time was read for the row or the camera (cached): the end?
                end = self.ending.reason(time_s=plant.time_s, station_m=plant.truth().station_m)
                if end is not None:
                    result.end_reason = end
                    return
            t0 = clock()
            plant.step(state.command, n_steps=sch.tick_steps)
            t1 = clock()
            phase["plant"] += t1 - t0
            if self.traffic is not None:
                self.traffic.step(dt_s=sch.tick_s)
                phase["traffic"] += clock() - t1
            if progress is not None and tick % report_every == 0:
                progress(plant.time_s, duration)

    def _tick(self, tick: int, state: LoopState, result: RunResult) -> dict[str, bool]:
        """Run every component due at this tick, in the fixed order of the module docstring;
        which were due."""
        sch, plant, timings, phase = self.schedule, self.plant, result.timings, result.phase_s
        clock = time.perf_counter
        t_sensors = clock()
        now = plant.time_s
        due = sch.due_at(tick)
        if due["sensor"]:
            state.sample = self.faults.sample(plant.sense())
            state.station_hint_m += finite_mean(state.sample.wheel_speed_mps) * sch.period_s(
                "sensor"
            )
        if due["camera"] or due["radar"]:
            truth = plant.truth()
            if due["camera"]:
                state.preview = self.faults.preview(self.camera.observe(time_s=now, truth=truth))
            if due["radar"] and self.traffic is not None:
                state.published_radar, state.radar = self.faults.radar(
                    self.traffic.radar(time_s=now, ego=truth)
                )
                if self._v2v:
                    state.broadcast = self.traffic.broadcast(time_s=now, ego=truth)
        phase["sensors"] += clock() - t_sensors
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
            t0 = clock()
            state.command = self.tracker.command(
                motion=MotionCommand(
                    road_wheel_angle_rad=state.steer,
                    acceleration_mps2=finite_or_zero(state.longitudinal.acceleration_mps2),
                    gear=state.longitudinal.gear,
                ),
                sample=state.sample,
                dt_s=sch.period_s("sensor"),
            )
            phase["actuation"] += clock() - t0
        if due["record"]:
            t0 = clock()
            self._record(result.trace, tick, state, fresh_lateral=due["lateral"])
            phase["record"] += clock() - t0
        return due

    def _record(self, trace: Trace, tick: int, state: LoopState, *, fresh_lateral: bool) -> None:
        truth = self.plant.truth()
        details = {**state.lateral.details, **state.longitudinal.details}
        record_row(
            trace=trace,
            truth=truth,
            sample=state.sample,
            estimate=state.estimates.road,
            command=state.command,
            accel_cmd_mps2=state.longitudinal.acceleration_mps2,
            lateral_details=details,
            lane=self.lane,
            pose=self.plant.body_pose() if self._pose_due(tick) else None,
            steering_ratio=self.nominal.steering.ratio,
        )
        self.faults.record(trace, truth.time_s, estimate=state.estimates.road, details=details)
        if fresh_lateral:
            for name, vector in state.lateral.vectors.items():
                trace.vector(name, vector)
        for name, vector in state.longitudinal.vectors.items():
            trace.vector(name, vector)
        if self.traffic is not None:
            self.traffic.record(
                trace=trace,
                ego=truth,
                radar=state.published_radar,
                estimates=state.estimates,
                pose_due=self._pose_due(tick),
            )

    def _pose_due(self, tick: int) -> bool:
        period = self.schedule.period_steps["record"] * self.scenario["recording"]["decimate_3d"]
        return (tick * self.schedule.tick_steps) % period == 0
