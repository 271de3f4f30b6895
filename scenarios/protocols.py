"""What a component in each stack slot must be: one `typing.Protocol` per slot, over bus types.

A user component is handed exactly what the built-in one of its slot gets (the runner builds the
inputs once and passes them to whichever component fills the slot):

| slot | protocol | `step` takes | `step` returns |
|---|---|---|---|
| `estimator` | `RoadEstimator` | `SensorSample` | `RoadStateEstimate` or None |
| `lead_estimator` | `LeadEstimator` | `radar=RadarSample`, `sample=SensorSample` | see below |
| `lateral` | `LateralController` | `LateralInputs` | `LateralOutput` |
| `longitudinal` | `LongitudinalController` | `LongitudinalInputs` | `LongitudinalOutput` |

None of these types hold ground truth (`docs/architecture.md`). A component named in a scenario
file is built by calling its factory (usually the class) with the slot's options table as
keyword arguments; a factory with a parameter named `context` also gets a `ComponentContext`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from mjdrive.estimation.road_state import RoadStateEstimate
from mjdrive.models.params import VehicleParams
from mjdrive.scenarios.driver import DrivingPlan
from mjdrive.scenarios.stack_io import (
    LateralInputs,
    LateralOutput,
    LongitudinalInputs,
    LongitudinalOutput,
)
from mjdrive.vehicle.bus import RadarSample, SensorSample

if TYPE_CHECKING:
    from mjdrive.estimation.lead_prediction import LeadPrediction
    from mjdrive.estimation.lead_ukf_config import LeadEstimate

# (the front-vehicle estimate, {prediction method: prediction}); the ACC reads the prediction
# named by `acc.prediction` (`car_following`, `constant_acceleration`, `constant_speed`).
LeadEstimatorOutput = tuple["LeadEstimate | None", "dict[str, LeadPrediction]"]

SLOTS = ("estimator", "lead_estimator", "lateral", "longitudinal")


@runtime_checkable
class RoadEstimator(Protocol):
    """The `estimator` slot: road grade and bank, body roll and vehicle motion from the bus.

    Called at `rates.estimator_hz` with the latest sensor sample. Fields it does not estimate
    are NaN (`road_estimate()` builds such an estimate); a NaN bank or side-slip makes the lane
    keepers fall back as they do without an estimator."""

    def step(self, sample: SensorSample) -> RoadStateEstimate | None: ...


@runtime_checkable
class LeadEstimator(Protocol):
    """The `lead_estimator` slot: the front vehicle's state and predicted motion (ch. 4),
    called at `rates.lead_estimator_hz` while the radar reports."""

    def step(self, *, radar: RadarSample, sample: SensorSample) -> LeadEstimatorOutput: ...


@runtime_checkable
class LateralController(Protocol):
    """The `lateral` slot: a road-wheel angle from the sensor sample, the latest road-state
    estimate (None without an estimator), the camera's lane preview and the odometry station;
    called at `rates.lateral_hz`. `LateralOutput.details` are recorded as `control/<key>`."""

    def step(self, inputs: LateralInputs) -> LateralOutput: ...


@runtime_checkable
class LongitudinalController(Protocol):
    """The `longitudinal` slot: a desired acceleration (and optionally a gear) from the sample,
    every estimate, the lane preview and the radar; called at `rates.longitudinal_hz`."""

    def step(self, inputs: LongitudinalInputs) -> LongitudinalOutput: ...


PROTOCOLS: dict[str, type] = {
    "estimator": RoadEstimator,
    "lead_estimator": LeadEstimator,
    "lateral": LateralController,
    "longitudinal": LongitudinalController,
}

SIGNATURES = {
    "estimator": "step(self, sample: SensorSample) -> RoadStateEstimate | None",
    "lead_estimator": "step(self, *, radar: RadarSample, sample: SensorSample) -> "
    "tuple[LeadEstimate | None, dict[str, LeadPrediction]]",
    "lateral": "step(self, inputs: LateralInputs) -> LateralOutput",
    "longitudinal": "step(self, inputs: LongitudinalInputs) -> LongitudinalOutput",
}


@dataclass(frozen=True, slots=True)
class ComponentContext:
    """What a component factory may know when it is built: the nominal vehicle model (never the
    plant's perturbed one), the test driver's plan, the slot's call period and the run's seed."""

    slot: str
    params: VehicleParams
    plan: DrivingPlan
    period_s: float
    seed: int


def road_estimate(*, time_s: float, **known: float) -> RoadStateEstimate:
    """A `RoadStateEstimate` with the given fields and NaN for every other quantity (for an
    estimator that estimates only some of them, e.g. the bank)."""
    values = {
        name: math.nan
        for name in (
            "vx_mps", "vx_rate_mps2", "vy_mps", "yaw_rate_radps", "sideslip_rad", "grade_rad",
            "grade_rate_radps", "bank_rad", "roll_rad", "roll_rate_radps",
        )
    }  # fmt: skip
    unknown = set(known) - set(values) - {"valid", "std"}
    if unknown:
        raise TypeError(f"road_estimate: unknown field(s) {', '.join(sorted(unknown))}")
    values.update(known)
    return RoadStateEstimate(time_s=time_s, **values)
