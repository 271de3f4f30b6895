"""The ch. 5 ACC in the stack's longitudinal slot: its `[acc]` config, the V2V broadcast as a
prediction, and the wrapper that feeds the ACC the radar (a dropped track coasted) and the
configured front-vehicle prediction."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjdrive.models.params import VehicleParams
from mjdrive.scenarios.stack_config import config_from, fields_of
from mjdrive.scenarios.stack_io import LongitudinalInputs, LongitudinalOutput
from mjdrive.vehicle.bus import RadarSample

ACC_MODES = {"acc-lq": "lq", "acc-nmpc": "nmpc", "acc-nmpc-gear": "nmpc_gear",
             "acc-economic": "economic"}  # fmt: skip


def acc_config(overrides: dict[str, Any], *, set_speed_mps: float):
    """AccConfig from `[acc] config`: top-level fields, and the nested gap / limits / nmpc /
    lq / gear tables as sub-tables (`config = {nmpc = {weight_fuel = 2.0}}`). The set speed is
    the driver's (`driver.set_speed_kph`) unless `config.set_speed_mps` is given."""
    from dataclasses import replace as dc_replace

    from mjdrive.control.acc_config import AccConfig

    flat = {k: v for k, v in overrides.items() if not isinstance(v, dict)}
    flat = {k: tuple(v) if isinstance(v, list) else v for k, v in flat.items()}
    flat.setdefault("set_speed_mps", set_speed_mps)
    config = config_from(AccConfig, flat, "acc.config")
    nested = {}
    for key, table in overrides.items():
        if isinstance(table, dict):
            current = getattr(config, key, None)
            if current is None or not hasattr(current, "__dataclass_fields__"):
                return config_from(AccConfig, {key: table}, "acc.config")  # raises: not a table
            nested[key] = config_from(
                type(current), {**fields_of(current), **table}, f"acc.config.{key}"
            )
    return dc_replace(config, **nested) if nested else config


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
        config = acc_config(acc["config"], set_speed_mps=set_speed_mps)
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
            "acc_standstill": 1.0 if out.active == "standstill" else 0.0,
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
