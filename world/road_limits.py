"""Limits of a drivable road, shared by the TOML and OpenDRIVE loaders and by `mjdrive road`.

A road file can describe geometry no car can drive, or so much of it that building the road
never returns (the plan view places a knot every 0.1 rad of heading, the road table a sample
every 2 m). These limits refuse such input with a `RoadFileError` naming the file and the
field, before anything is built:

- curvature: |kappa| <= 0.2 1/m, i.e. a radius of at least 5 m, below the kerb-to-kerb turning
  radius of any passenger car (the sedan's is about 5.5 m);
- lane width: 2.0 m (a car is about 1.8 m wide) to 10 m;
- length: a segment at least 1 mm long, a road at most 1000 km;
- samples: at most `MAX_SAMPLES` stations from one `mjdrive road --step`.
"""

from __future__ import annotations

import math

MAX_CURVATURE_1PM = 0.2
MIN_LANE_WIDTH_M = 2.0
MAX_LANE_WIDTH_M = 10.0
MIN_SEGMENT_LENGTH_M = 1e-3
MAX_ROAD_LENGTH_M = 1.0e6
MAX_SAMPLES = 1_000_000


class RoadLimitError(ValueError):
    """Geometry outside the drivable limits (a RoadFileError subclass is raised by loaders)."""


def curvature_problem(curvature_1pm: float) -> str | None:
    """Why a curvature cannot be driven, or None."""
    if abs(curvature_1pm) > MAX_CURVATURE_1PM:
        return (
            f"a curvature of at most {MAX_CURVATURE_1PM:g} 1/m in magnitude (a radius of at "
            f"least {1.0 / MAX_CURVATURE_1PM:g} m, the tightest turn a car can drive)"
        )
    return None


def lane_width_problem(width_m: float) -> str | None:
    """Why a lane width cannot be driven, or None."""
    if not (math.isfinite(width_m) and MIN_LANE_WIDTH_M <= width_m <= MAX_LANE_WIDTH_M):
        return f"a lane width from {MIN_LANE_WIDTH_M:g} to {MAX_LANE_WIDTH_M:g} m"
    return None


def segment_length_problem(length_m: float) -> str | None:
    """Why a plan-view segment length is refused, or None."""
    if not (math.isfinite(length_m) and MIN_SEGMENT_LENGTH_M <= length_m <= MAX_ROAD_LENGTH_M):
        return f"a segment length from {MIN_SEGMENT_LENGTH_M:g} m to {MAX_ROAD_LENGTH_M:g} m"
    return None


def road_length_problem(length_m: float) -> str | None:
    """Why a road's total length is refused, or None."""
    if not (math.isfinite(length_m) and 0.0 < length_m <= MAX_ROAD_LENGTH_M):
        return f"a road length above 0 and at most {MAX_ROAD_LENGTH_M:g} m (1000 km)"
    return None


def sample_count(length_m: float, step_m: float) -> int:
    """Stations `sample_road` takes on a road of `length_m` every `step_m` (with the end)."""
    return int(math.ceil(length_m / step_m)) + 1


def check_sampling(length_m: float, step_m: float) -> None:
    """Refuse a step that is not a positive number or gives more than `MAX_SAMPLES` samples."""
    if not (math.isfinite(step_m) and step_m > 0.0):
        raise RoadLimitError(f"--step: expected a positive number of metres, got {step_m:g}")
    n = sample_count(length_m, step_m)
    if n > MAX_SAMPLES:
        raise RoadLimitError(
            f"--step {step_m:g} m gives {n:,} samples over {length_m:.1f} m, more than the "
            f"limit of {MAX_SAMPLES:,}: use a step of at least {length_m / MAX_SAMPLES:.3g} m"
        )
