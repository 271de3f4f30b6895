"""Builds a scenario's estimator and controller stack by name, and defines what each role sees.

Roles and inputs (the truth boundary, docs/architecture.md):
- estimator: the sensor sample only;
- lateral controller: the sensor sample, the latest estimate, the lane preview;
- longitudinal controller: the sensor sample, the latest estimate, the lane preview, the radar.
The driving plan (set speed, scripted braking, lane changes) is the test driver's instruction.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from mjdrive.control.path_follower import (
    PathFollower,
    SpeedController,
    SpeedControllerConfig,
    speed_from_wheels,
)
from mjdrive.models.params import VehicleParams
from mjdrive.scenarios.driver import DrivingPlan
from mjdrive.scenarios.stack_acc import ACC_MODES, AccLongitudinal
from mjdrive.scenarios.stack_config import config_from
from mjdrive.scenarios.stack_io import (
    LateralInputs,
    LateralOutput,
    LongitudinalInputs,
    LongitudinalOutput,
)
from mjdrive.vehicle.bus import RadarSample, SensorSample

if TYPE_CHECKING:
    from mjdrive.estimation.dual_ukf import DualUkf
    from mjdrive.estimation.lead_ukf_config import LeadUkfConfig


class PathFollowerLateral:
    """The baseline Stanley follower, tracking the plan's lane-change offsets."""

    def __init__(self, *, params: VehicleParams, plan: DrivingPlan) -> None:
        self._follower = PathFollower(params=params)
        self._plan = plan

    def step(self, inputs: LateralInputs) -> LateralOutput:
        station = inputs.station_hint_m
        out = self._follower.step(
            sample=inputs.sample,
            preview=inputs.preview,
            target_offset_at=lambda ahead: self._plan.target_offset_m(station + ahead),
        )
        return LateralOutput(
            road_wheel_angle_rad=out.road_wheel_angle_rad,
            details={
                "feedforward_rad": out.feedforward_rad,
                "target_offset_m": self._plan.target_offset_m(station),
            },
        )


class LaneKeepingLateral:
    """The thesis's RHSC lane keeper (or its LQR baseline) with the bank estimate as
    feed-forward (eq. 3.43); side-slip from the estimator when one runs."""

    def __init__(self, keeper) -> None:
        self._keeper = keeper
        self._reused: tuple[object, dict[str, float], np.ndarray] | None = None

    @property
    def compute_path(self) -> str:
        """The RHSC's vector kernels ("compiled" or "python"); "" for the LQR keeper."""
        return str(getattr(getattr(self._keeper, "qp", None), "compute_path", ""))

    def step(self, inputs: LateralInputs) -> LateralOutput:
        estimate = inputs.estimate
        bank = getattr(estimate, "bank_rad", None)
        sideslip = getattr(estimate, "sideslip_rad", None)
        speed = getattr(estimate, "vx_mps", None)
        if speed is None or not math.isfinite(speed):
            speed = speed_from_wheels(inputs.sample)
        # a missing yaw-rate sample (dropout, or removed by the sensor screen): the estimate's
        yaw_rate = inputs.sample.yaw_rate_radps
        yaw_from_estimate = not math.isfinite(yaw_rate) and estimate is not None
        if yaw_from_estimate:
            yaw_rate = estimate.yaw_rate_radps + estimate.yaw_rate_bias_radps
        preview = inputs.preview
        lane_lost = not (
            math.isfinite(preview.lateral_offset_m) and math.isfinite(preview.heading_error_rad)
        )
        out = self._keeper.step(
            sample=inputs.sample,
            preview=preview,
            bank_estimate_rad=bank,
            speed_mps=speed,
            yaw_rate_radps=yaw_rate,
            sideslip_rad=sideslip,
        )
        if self._reused is not None and self._reused[0] is out:  # a held step: the same output
            _, base, path = self._reused
        else:
            base = {
                "target_offset_m": 0.0,
                "control_error_m": out.control_error_m,
                "sliding_first": float(out.sliding[0]) if out.sliding.size else math.nan,
                "bank_feedforward_deg": math.degrees(float(out.bank_horizon_rad[0])),
                "offset_integral_ms": out.offset_integral_ms,
                "solve_ms": 1e3 * out.solve_time_s,
                "fallback": 1.0 if out.fallback else 0.0,
            }
            path = np.empty((out.predicted_x_m.size, 2))  # [x, y] rows, as np.stack(axis=-1)
            path[:, 0], path[:, 1] = out.predicted_x_m, out.predicted_y_m
            path = path.ravel()
            self._reused = (out, base, path)
        details = dict(base)
        details["lane_lost"] = 1.0 if lane_lost else 0.0  # the keeper dead-reckons, then falls back
        details["yaw_rate_from_estimate"] = 1.0 if yaw_from_estimate else 0.0
        return LateralOutput(
            road_wheel_angle_rad=out.road_wheel_angle_rad,
            details=details,
            vectors={"control/predicted_path_lane_frame": path},
        )


class SpeedLongitudinal:
    """Set speed / speed profile with a curve speed limit, and the plan's braking events."""

    def __init__(self, *, plan: DrivingPlan) -> None:
        self._controller = SpeedController(
            config=SpeedControllerConfig(lateral_accel_limit_mps2=plan.curve_lateral_accel_mps2)
        )
        self._plan = plan

    def step(self, inputs: LongitudinalInputs) -> LongitudinalOutput:
        event = self._plan.active_brake(inputs.time_s)
        if event is not None:
            return LongitudinalOutput(acceleration_mps2=-abs(event.decel_mps2))
        accel = self._controller.step(
            sample=inputs.sample,
            set_speed_mps=self._plan.target_speed_mps(inputs.station_hint_m),
            dt_s=inputs.dt_s,
            preview=inputs.preview,
        )
        return LongitudinalOutput(acceleration_mps2=accel)


class LeadPredictor:
    """The ch. 4 front-vehicle estimator and predictor: aggressivity UKF + Steps A-D.

    `config` is the UKF's (`estimation.lead_ukf_config`): the thesis's as printed by default
    (`aggressivity-ukf`), or `adaptive_config()` (`aggressivity-ukf-adaptive`) for front
    drivers the base model does not describe, such as the recorded ACC followers of the FHWA
    platoon: it estimates the front driver's time headway tau_h (eq. 4.18 with d_des,f =
    d0 + x9 v_f) and lets the measured motion carry v_f and a_f (docs/car-following.md §6)."""

    def __init__(self, config: LeadUkfConfig | None = None) -> None:
        from mjdrive.estimation.lead_prediction import PredictionConfig
        from mjdrive.estimation.lead_ukf import LeadUkf
        from mjdrive.estimation.lead_ukf_config import LeadUkfConfig

        self._ukf = LeadUkf(config=config or LeadUkfConfig())
        self._prediction_config = PredictionConfig()

    @property
    def compute_path(self) -> str:
        """Which lead kernels run, "compiled" or "python" (`estimation.lead_native`)."""
        from mjdrive.estimation.lead_native import compute_path

        return compute_path()

    def step(self, *, radar: RadarSample, sample: SensorSample) -> tuple[Any, dict[str, Any]]:
        from mjdrive.estimation.lead_prediction import predict_all

        speed = float(np.nanmean(sample.wheel_speed_mps))
        estimate = self._ukf.step(radar, ego_speed_mps=speed)
        if estimate is None:
            return None, {}
        predictions = predict_all(estimate, params=self._ukf.params, config=self._prediction_config)
        return estimate, predictions


def build_estimator(
    name: str, *, params: VehicleParams, config: dict[str, Any] | None = None
) -> DualUkf | None:
    """The road-state estimator (a `RoadEstimator`, `scenarios/protocols.py`); `config` holds
    `[estimator] config` DualUkfConfig overrides (lists become tuples)."""
    if name == "none":
        return None
    if name == "dual-ukf":
        from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig

        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in (config or {}).items()}
        return DualUkf(params, config_from(DualUkfConfig, overrides, "estimator.config"))
    raise ValueError(f"unknown estimator '{name}'")


def build_lateral(name: str, *, params: VehicleParams, plan: DrivingPlan, lane_keeper: dict):
    if name == "path-follower":
        return PathFollowerLateral(params=params, plan=plan)
    if name == "rhsc":
        from mjdrive.control.lane_keeping import LaneKeeper
        from mjdrive.control.rhsc_config import RhscConfig

        config = config_from(RhscConfig, lane_keeper["rhsc"], "lane_keeper.rhsc")
        return LaneKeepingLateral(
            LaneKeeper(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    if name == "lqr":
        from mjdrive.control.lane_lqr import LaneLqr, LqrConfig

        config = config_from(LqrConfig, lane_keeper["lqr"], "lane_keeper.lqr")
        return LaneKeepingLateral(
            LaneLqr(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    raise ValueError(f"unknown lateral controller '{name}'")


def lead_ukf_config(name: str) -> LeadUkfConfig:
    """The lead UKF's constants of a built-in lead estimator: the ch. 4 filter as printed
    (`aggressivity-ukf`) or `adaptive_config()` (`aggressivity-ukf-adaptive`). The prediction
    metrics replay the run's radar through the same filter (`scenarios.traffic_metrics`)."""
    from mjdrive.estimation.lead_ukf_config import LeadUkfConfig, adaptive_config

    if name == "aggressivity-ukf-adaptive":
        return adaptive_config()
    if name == "aggressivity-ukf":
        return LeadUkfConfig()
    raise ValueError(f"unknown lead estimator '{name}'")


def build_lead_estimator(name: str) -> LeadPredictor | None:
    if name == "none":
        return None
    return LeadPredictor(lead_ukf_config(name))  # lead_ukf_config refuses an unknown name


def build_longitudinal(name: str, *, params: VehicleParams, plan: DrivingPlan, acc: dict):
    if name == "speed":
        return SpeedLongitudinal(plan=plan)
    if name in ACC_MODES:
        return AccLongitudinal(
            params=params, mode=ACC_MODES[name], acc=acc, set_speed_mps=plan.set_speed_mps
        )
    raise ValueError(f"unknown longitudinal controller '{name}'")
