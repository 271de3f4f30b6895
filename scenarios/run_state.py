"""What a run carries: the loop's state from tick to tick (`LoopState`) and the run's result
(`RunResult`: the trace, timings, which code ran, why it ended), with the loop's phases."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mjdrive.scenarios.stack_io import Estimates, LateralOutput, LongitudinalOutput
from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import (
    DriverCommand,
    LanePreview,
    LeadBroadcast,
    RadarSample,
    SensorSample,
    as_floats,
)
from mjdrive.vehicle.camera import LaneGeometry


@dataclass
class RunResult:
    scenario: dict[str, Any]
    trace: Trace
    completed: bool = False
    wall_time_s: float = 0.0
    simulated_s: float = 0.0
    error: str = ""
    estimator_path: str = ""  # the estimator's compute_path (DualUkf: "compiled" or "python")
    road: Any = None
    lane: LaneGeometry | None = None
    timings: dict[str, list[float]] = field(default_factory=dict)  # per call, s
    phase_s: dict[str, float] = field(default_factory=dict)  # wall time per loop phase, summed
    end_reason: str = "duration"  # scenarios.run_end.REASONS
    plant_path: str = ""  # Plant.compute_path: which plant code ran
    lead_path: str = ""  # the lead predictor's compute_path ("" without one)
    lateral_path: str = ""  # the RHSC's vector kernels: "compiled" or "python" ("" without)
    sensor_path: str = ""  # the sensor bus arithmetic: "compiled" or "python"
    camera_path: str = ""  # the lane camera's preview ("" where only numpy applies)
    longitudinal_path: str = ""  # the economic ACC's fuel model ("" for other controllers)


LOOP_PHASES = ("plant", "sensors", "actuation", "traffic", "record")
"""`RunResult.phase_s` keys beside the stack's own `timings`: the plant's steps; sensors, camera,
radar and their fault screens; the low-level actuation; the traffic; the trace rows. Whatever
the loop spends outside these and the stack is the runner's own overhead (`mjdrive bench speed`)."""


def finite_mean(values) -> float:
    """Mean of the finite entries (0 with none): the wheel-speed station hint, per tick."""
    floats = as_floats(values)
    total = 0
    for v in floats:  # in order, as sum() of the numpy values did (no compensated sum)
        total += v
    if math.isfinite(total):  # every entry finite (a NaN or an infinity would show)
        return total / len(floats) if floats else 0.0
    finite = [v for v in floats if math.isfinite(v)]
    total = 0
    for v in finite:
        total += v
    return total / len(finite) if finite else 0.0


@dataclass
class LoopState:
    """What the loop carries from tick to tick: the latest output of every component."""

    station_hint_m: float
    sample: SensorSample | None = None
    preview: LanePreview | None = None
    radar: RadarSample | None = None  # after the stack's track confirmation
    published_radar: RadarSample | None = None  # as the radar published it (recorded)
    broadcast: LeadBroadcast | None = None
    estimates: Estimates = field(default_factory=Estimates)
    steer: float = 0.0
    lateral: LateralOutput = field(default_factory=lambda: LateralOutput(0.0, {}))
    longitudinal: LongitudinalOutput = field(default_factory=lambda: LongitudinalOutput(0.0))
    command: DriverCommand = field(default_factory=DriverCommand)
