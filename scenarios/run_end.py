"""Why a run stops before its `duration_s`: the end of the road or of a lead trace.

A run that drives past the end of its road (or of the MuJoCo surface built for it, see
`scenario_setup.reachable_stations`) would score the car falling off the edge; a
trace-driven lead whose measured trace has run out would hold its last speed for the rest of
the run, which no driver did. The runner asks `RunEnd.reason` at every recorded row and, given
a reason, ends the run there cleanly: `metrics.json` carries `end_reason` and the console says
so. Reasons:

- `"duration"`: the run reached `duration_s` (the normal end);
- `"road_end"`: the car's front bumper came within `END_MARGIN_M` of the road's end;
- `"surface_end"`: the same at the end of the built surface (the car drove faster than the
  speed bound the surface was sized for);
- `"lead_trace_end"`: a trace-driven vehicle's measured trace ended;
- `"interrupted"`: Ctrl-C, SIGTERM or an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjdrive.scenarios.traffic_runtime import ego_front_offset_m

END_MARGIN_M = 2.0  # beyond the front bumper: the front wheels stay well on the surface

REASONS = ("duration", "road_end", "surface_end", "lead_trace_end", "interrupted")
DESCRIPTIONS = {
    "road_end": "the car reached the end of the road",
    "surface_end": "the car reached the end of the road surface built for this run",
    "lead_trace_end": "the lead vehicle's measured speed trace ended",
}


@dataclass(frozen=True)
class RunEnd:
    """The stations and time at which a run has to stop."""

    road_end_m: float
    surface_end_m: float
    trace_end_s: float = math.inf

    @classmethod
    def for_run(cls, *, road, s_range: tuple[float, float], params, traffic) -> RunEnd:
        reach = ego_front_offset_m(params) + END_MARGIN_M
        trace_end = traffic.plan.trace_end_s if traffic is not None else math.inf
        return cls(
            road_end_m=road.length_m - reach,
            surface_end_m=s_range[1] - reach,
            trace_end_s=trace_end,
        )

    def reason(self, *, time_s: float, station_m: float) -> str | None:
        """The reason to stop now, or None to go on."""
        if station_m >= self.road_end_m:
            return "road_end"
        if station_m >= self.surface_end_m:
            return "surface_end"
        if time_s >= self.trace_end_s - 1e-9:
            return "lead_trace_end"
        return None


def describe(reason: str, *, simulated_s: float, duration_s: float) -> str:
    """One console line for an early end."""
    return (
        f"ended at {simulated_s:.1f} s of {duration_s:g} s: {DESCRIPTIONS[reason]} "
        f"(end_reason = {reason}; metrics cover the driven part only)"
    )
