"""Builds a scenario's estimator and controller stack by name, and defines what each role sees.

Roles and inputs (the truth boundary, docs/architecture.md):
- estimator: the sensor sample only;
- lateral controller: the sensor sample, the latest estimate, the lane preview;
- longitudinal controller: the sensor sample, the latest estimate, the lane preview, the radar.
The driving plan (set speed, scripted braking, lane changes) is the test driver's instruction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from mjdrive.control.path_follower import (
    PathFollower,
    SpeedController,
    SpeedControllerConfig,
    speed_from_wheels,
)
from mjdrive.estimation.road_state import RoadStateEstimate
from mjdrive.models.params import VehicleParams
from mjdrive.scenarios.driver import DrivingPlan
from mjdrive.scenarios.scenario_error import ScenarioError
from mjdrive.vehicle.bus import LanePreview, LeadBroadcast, RadarSample, SensorSample

if TYPE_CHECKING:
    from mjdrive.estimation.dual_ukf import DualUkf
    from mjdrive.estimation.lead_prediction import LeadPrediction
    from mjdrive.estimation.lead_ukf import LeadEstimate


@dataclass(frozen=True, slots=True)
class Estimates:
    """The latest output of each estimator (None until it has run)."""

    road: RoadStateEstimate | None = None  # the road-state estimator's (dual UKF)
    lead: LeadEstimate | None = None  # the lead estimator's (aggressivity UKF)
    lead_predictions: dict[str, LeadPrediction] | None = None  # method name -> prediction


@dataclass(frozen=True, slots=True)
class LateralInputs:
    sample: SensorSample
    estimate: RoadStateEstimate | None  # the road-state estimator's latest, None without one
    preview: LanePreview
    station_hint_m: float  # odometry station for the driving plan (from wheel speeds)


@dataclass(frozen=True, slots=True)
class LateralOutput:
    road_wheel_angle_rad: float
    details: dict[str, float]
    vectors: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class LongitudinalOutput:
    acceleration_mps2: float
    gear: int | None = None
    details: dict[str, float] = field(default_factory=dict)
    vectors: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class LongitudinalInputs:
    sample: SensorSample
    estimates: Estimates
    preview: LanePreview
    radar: RadarSample | None
    time_s: float
    station_hint_m: float
    dt_s: float
    broadcast: LeadBroadcast | None = None  # the front vehicle's V2V plan, if it sends one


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


def _config_from(cls, overrides: dict[str, Any], where: str):
    known = {f.name for f in fields(cls)}
    for key in overrides:
        if key not in known:
            raise ScenarioError(
                f"scenario: unknown '{where}.{key}'; known: {', '.join(sorted(known))}"
            )
    try:
        return cls(**overrides)
    except (TypeError, ValueError) as exc:  # the config's own check names the field
        raise ScenarioError(f"scenario: '{where}': {exc}") from exc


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
    """The ch. 4 front-vehicle estimator and predictor: aggressivity UKF + Steps A-D."""

    def __init__(self) -> None:
        from mjdrive.estimation.lead_prediction import PredictionConfig
        from mjdrive.estimation.lead_ukf import LeadUkf

        self._ukf = LeadUkf()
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


def _acc_config(overrides: dict[str, Any], *, set_speed_mps: float):
    """AccConfig from `[acc] config`: top-level fields, and the nested gap / limits / nmpc /
    lq / gear tables as sub-tables (`config = {nmpc = {weight_fuel = 2.0}}`). The set speed is
    the driver's (`driver.set_speed_kph`) unless `config.set_speed_mps` is given."""
    from dataclasses import replace as dc_replace

    from mjdrive.control.acc_config import AccConfig

    flat = {k: v for k, v in overrides.items() if not isinstance(v, dict)}
    flat = {k: tuple(v) if isinstance(v, list) else v for k, v in flat.items()}
    flat.setdefault("set_speed_mps", set_speed_mps)
    config = _config_from(AccConfig, flat, "acc.config")
    nested = {}
    for key, table in overrides.items():
        if isinstance(table, dict):
            current = getattr(config, key, None)
            if current is None or not hasattr(current, "__dataclass_fields__"):
                return _config_from(AccConfig, {key: table}, "acc.config")  # raises: not a table
            nested[key] = _config_from(
                type(current), {**_fields_of(current), **table}, f"acc.config.{key}"
            )
    return dc_replace(config, **nested) if nested else config


def _fields_of(obj) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


@dataclass(frozen=True, slots=True)
class BroadcastPrediction:
    """A V2V broadcast in the form the ACC takes a prediction (`control.acc.LeadPredictionLike`)."""

    time_s: np.ndarray
    speed_mps: np.ndarray
    acceleration_mps2: np.ndarray


class AccLongitudinal:
    """The ch. 5 ACC (NMPC, NMPC with gear selection, or LQ) fed by the ch. 4 prediction."""

    COAST_S = 0.5

    def __init__(
        self, *, params: VehicleParams, mode: str, acc: dict[str, Any], set_speed_mps: float
    ) -> None:
        from mjdrive.control.acc import Acc

        self._prediction_name = acc["prediction"]
        config = _acc_config(acc["config"], set_speed_mps=set_speed_mps)
        self._acc = Acc(params, config, mode=mode)
        self._last_front = None
        self.coasting = False  # the last step coasted a missing front track

    def _coasted(self, inputs: LongitudinalInputs) -> RadarSample:
        """The radar sample with a dropped front track coasted for up to `COAST_S` (range
        extrapolated with the last range rate), so one missed sample does not switch the
        ACC to free cruise."""
        from dataclasses import replace as dc_replace

        radar = inputs.radar if inputs.radar is not None else RadarSample(time_s=inputs.time_s)
        self.coasting = False
        if radar.front is not None:
            self._last_front = (radar.time_s, radar.front)
            return radar
        if self._last_front is None or radar.time_s - self._last_front[0] > self.COAST_S:
            return radar
        self.coasting = True
        seen_s, track = self._last_front
        dt = radar.time_s - seen_s
        coasted = dc_replace(track, range_m=track.range_m + track.range_rate_mps * dt)
        return dc_replace(radar, front=coasted)

    @property
    def acc(self):
        """The `control.acc.Acc` this wrapper drives (its config and nominal fuel model)."""
        return self._acc

    @property
    def compute_path(self) -> str:
        """The economic NMPC's fuel model ("compiled" or "python"); "" for the other modes."""
        economic = self._acc.economic
        return "" if economic is None else economic.fuel_model_path

    def _prediction(self, inputs: LongitudinalInputs):
        """The configured front-vehicle prediction; None lets the ACC extrapolate the radar's
        acceleration (no estimate yet, or no broadcast from the front vehicle)."""
        if self._prediction_name != "broadcast":
            return (inputs.estimates.lead_predictions or {}).get(self._prediction_name)
        message = inputs.broadcast
        if message is None:
            return None
        return BroadcastPrediction(
            time_s=message.time_s + message.horizon_s,
            speed_mps=message.speed_mps,
            acceleration_mps2=message.acceleration_mps2,
        )

    def step(self, inputs: LongitudinalInputs) -> LongitudinalOutput:
        radar = self._coasted(inputs)
        out = self._acc.step(
            sample=inputs.sample,
            radar=radar,
            prediction=self._prediction(inputs),
            preview=inputs.preview,
        )
        details = {
            "acc_desired_gap_m": out.desired_gap_m,
            "acc_solve_ms": 1e3 * out.solve_time_s,
            "acc_fallback": 1.0 if out.fallback else 0.0,
            "acc_gear_request": float(out.gear) if out.gear is not None else math.nan,
            "acc_active_foc": 1.0 if out.active == "foc" else 0.0,
            "acc_coasting": 1.0 if self.coasting else 0.0,
        }
        vectors = {}
        if out.plan is not None:
            vectors = {
                "control/acc_predicted_gap_m": np.asarray(out.plan.gap_m, float),
                "control/acc_predicted_speed_mps": np.asarray(out.plan.speed_mps, float),
            }
        return LongitudinalOutput(
            acceleration_mps2=out.acceleration_mps2, gear=out.gear, details=details, vectors=vectors
        )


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
        return DualUkf(params, _config_from(DualUkfConfig, overrides, "estimator.config"))
    raise ValueError(f"unknown estimator '{name}'")


def build_lateral(name: str, *, params: VehicleParams, plan: DrivingPlan, lane_keeper: dict):
    if name == "path-follower":
        return PathFollowerLateral(params=params, plan=plan)
    if name == "rhsc":
        from mjdrive.control.lane_keeping import LaneKeeper
        from mjdrive.control.rhsc_config import RhscConfig

        config = _config_from(RhscConfig, lane_keeper["rhsc"], "lane_keeper.rhsc")
        return LaneKeepingLateral(
            LaneKeeper(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    if name == "lqr":
        from mjdrive.control.lane_lqr import LaneLqr, LqrConfig

        config = _config_from(LqrConfig, lane_keeper["lqr"], "lane_keeper.lqr")
        return LaneKeepingLateral(
            LaneLqr(params, config, use_bank_estimate=lane_keeper["use_bank_estimate"])
        )
    raise ValueError(f"unknown lateral controller '{name}'")


def build_lead_estimator(name: str) -> LeadPredictor | None:
    if name == "none":
        return None
    if name == "aggressivity-ukf":
        return LeadPredictor()
    raise ValueError(f"unknown lead estimator '{name}'")


ACC_MODES = {"acc-lq": "lq", "acc-nmpc": "nmpc", "acc-nmpc-gear": "nmpc_gear",
             "acc-economic": "economic"}  # fmt: skip


def build_longitudinal(name: str, *, params: VehicleParams, plan: DrivingPlan, acc: dict):
    if name == "speed":
        return SpeedLongitudinal(plan=plan)
    if name in ACC_MODES:
        return AccLongitudinal(
            params=params, mode=ACC_MODES[name], acc=acc, set_speed_mps=plan.set_speed_mps
        )
    raise ValueError(f"unknown longitudinal controller '{name}'")
