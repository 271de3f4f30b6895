"""What each role of the stack sees and returns (the truth boundary, docs/architecture.md):
bus types only, bundled per call. A user's component takes and returns these too
(`scenarios/protocols.py`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mjdrive.estimation.road_state import RoadStateEstimate
from mjdrive.vehicle.bus import LanePreview, LeadBroadcast, RadarSample, SensorSample

if TYPE_CHECKING:
    from mjdrive.estimation.lead_prediction import LeadPrediction
    from mjdrive.estimation.lead_ukf_config import LeadEstimate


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
