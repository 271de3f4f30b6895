"""Recorded multi-vehicle traffic for a scenario's `[traffic]` table (`scenarios.traffic_spec`):

    [traffic]
    recorded = "data/traffic/fhwa_acc_platoon_10hz.csv"   # or --set traffic.recorded=PATH
    recorded_columns = {time = "Time", speeds = ["Speed1", ...], spacings = ["IVS1", ...]}
    recorded_behind = 0      # the ego follows vehicle k (1 = leader); 0 = the last vehicle
    recorded_gap_m = 0.0     # initial ego gap; 0 = the recorded spacing of k to k + 1
    start_s = 1.0            # trace time at the run start

Every recorded vehicle ahead of the ego moves along the ego lane from its recorded speeds and
spacings (`world.recorded_traffic`; the spacing is kept where it disagrees with the integrated
speeds, and the disagreement is announced in the run's events). Vehicles behind k are left out:
the ego takes the place of vehicle k + 1. Ids are the vehicles' numbers in the file (1 = leader).
"""

from __future__ import annotations

from typing import Any

from mjdrive.scenarios.config import ScenarioError
from mjdrive.world.recorded_traffic import FHWA_COLUMNS, load_recorded_platoon
from mjdrive.world.traffic import TraceError, TrafficVehicle

RECORDED_KEYS = ("recorded", "recorded_columns", "recorded_behind", "recorded_gap_m")
COLUMN_KEYS = ("time", "speeds", "spacings")


def _err(key: str, expected: str, got: Any) -> ScenarioError:
    return ScenarioError(f"scenario: 'traffic.{key}' must be {expected}, got {got!r}")


def _columns(table: Any) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    if not isinstance(table, dict):
        raise _err("recorded_columns", "a table {time, speeds, spacings}", table)
    for key in table:
        if key not in COLUMN_KEYS:
            raise ScenarioError(
                f"scenario: unknown key 'traffic.recorded_columns.{key}'; known: "
                + ", ".join(COLUMN_KEYS)
            )
    time = table.get("time", FHWA_COLUMNS[0])
    speeds = table.get("speeds", list(FHWA_COLUMNS[1]))
    spacings = table.get("spacings", list(FHWA_COLUMNS[2]))
    if not isinstance(time, str):
        raise _err("recorded_columns.time", "a column name", time)
    for key, value in (("speeds", speeds), ("spacings", spacings)):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise _err(f"recorded_columns.{key}", "a list of column names", value)
    return time, tuple(speeds), tuple(spacings)


def recorded_vehicles(
    table: dict[str, Any],
    *,
    path,
    start_s: float | None,
    smoothing_s: float,
    ego_front_station_m: float,
    lane_centre_m: float,
) -> tuple[tuple[TrafficVehicle, ...], tuple[str, ...]]:
    """The recorded vehicles ahead of the ego, and the spacing-disagreement notes."""
    time, speeds, spacings = _columns(table.get("recorded_columns", {}))
    try:
        platoon = load_recorded_platoon(
            path, time_column=time, speed_columns=speeds, spacing_columns=spacings
        )
    except TraceError as exc:
        raise ScenarioError(f"scenario: 'traffic.recorded': {exc}") from exc
    behind = table.get("recorded_behind", 0)
    if isinstance(behind, bool) or not isinstance(behind, int) or not 0 <= behind <= platoon.count:
        raise _err("recorded_behind", f"an integer 0..{platoon.count} (0 = the last)", behind)
    k = behind or platoon.count
    t0, t1 = float(platoon.time_s[0]), float(platoon.time_s[-1])
    start_s = t0 if start_s is None else start_s
    if not t0 <= start_s < t1:
        raise ScenarioError(
            f"scenario: 'traffic.start_s' = {start_s:g} is outside the recorded traffic "
            f"{path} ({t0:g} to {t1:g} s); set it with --set traffic.start_s=T"
        )
    gap = table.get("recorded_gap_m", 0.0)
    if isinstance(gap, bool) or not isinstance(gap, int | float) or gap < 0.0:
        raise _err("recorded_gap_m", "a number >= 0 (0 = the recorded spacing)", gap)
    if gap == 0.0:
        gap = (
            float(platoon.spacings_m[k - 1][platoon.time_s.searchsorted(start_s)])
            if k < platoon.count
            else 5.0
        )
    length = 4.8
    motions = platoon.motions(lengths_m=length, smoothing_s=smoothing_s)
    # station offset: vehicle k's rear bumper `gap` ahead of the ego's front bumper at start
    s_k, _, _ = motions[k - 1].at(start_s)
    origin = ego_front_station_m + gap + 0.5 * length - s_k
    vehicles = tuple(
        TrafficVehicle(
            i + 1,
            s_m=origin,
            t_m=lane_centre_m,
            length_m=length,
            motion=motions[i],
            trace_time_offset_s=start_s,
        )  # fmt: skip
        for i in range(k)
    )
    notes = tuple(c.describe() for c in platoon.spacing_checks()[: k - 1])
    return vehicles, notes
