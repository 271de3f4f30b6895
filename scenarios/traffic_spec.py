"""The `[traffic]` table of a scenario: validation and construction of the kinematic traffic.

Schema (all optional except `vehicles`; speeds in km/h, lanes counted from the ego lane,
+1 = one lane to the left):

    [traffic]
    lead_trace = "data/traffic/fhwa_acc_platoon_10hz.csv"  # CSV time (s), speed (m/s)
    lead_column = "Speed1"     # speed column ("" = auto: speed_mps/speed/v/cycMps/Speed1)
    time_column = ""           # time column ("" = auto)
    start_s = 0.0              # trace time at the run start (a window of the trace)
    smoothing_s = 1.0          # moving-average smoothing of the trace
    radar = {}                 # vehicle.radar.RadarConfig overrides (half_fov_deg allowed)
    broadcast_horizon_s = 4.0  # length of a trace-driven vehicle's V2V plan (acc.prediction)
    vehicles = [               # nearest first
      {driver = "trace", gap_m = 42.0},
      {driver = "thesis", law = {af_dis = 1.4, af_vel = 0.7}, gap_m = 4.0, time_gap_s = 1.4},
    ]

Recorded multi-vehicle traffic instead of `vehicles`: `recorded = PATH` and the keys of
`scenarios.traffic_recorded`.

Per vehicle: `driver` = "trace" (the lead trace, its `column`, or its own `trace`), "profile"
(`speed_profile = [[t_s, speed_kph], ...]`), "thesis" (ThesisDriverLaw, `law` and `params`
= CarFollowingParams overrides), "idm" (IdmLaw, `law`), "acc" (ConstantTimeGapAcc, `law`);
`id`, `lane`, `length_m`, `speed_kph` (law-driven initial speed; default the lead trace's speed
at `start_s`, else the ego's), `gap_m` + `time_gap_s` * v0 = bumper gap to the front bumper of
`ahead_of` (0 = the ego, else a vehicle id listed earlier; default the previous vehicle, the
ego for the first) and `lane_changes = [[start_s, duration_s, target_lane], ...]`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.models.car_following import CarFollowingParams
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.stack_config import config_from
from mjdrive.scenarios.traffic_recorded import RECORDED_KEYS, recorded_vehicles
from mjdrive.vehicle.radar import RadarConfig
from mjdrive.world.car_following_laws import ConstantTimeGapAcc, IdmLaw, ThesisDriverLaw
from mjdrive.world.traffic import (
    LaneChange,
    SpeedTrace,
    TraceError,
    TrafficVehicle,
    load_speed_trace,
)

REPO = Path(__file__).resolve().parent.parent
KPH = 1.0 / 3.6
TOP_KEYS = (
    "lead_trace",
    "lead_column",
    "time_column",
    "start_s",
    "smoothing_s",
    "radar",
    "broadcast_horizon_s",
    "vehicles",
    *RECORDED_KEYS,
)
VEHICLE_KEYS = (
    "id", "driver", "lane", "length_m", "speed_kph", "gap_m", "time_gap_s", "ahead_of",
    "trace", "column", "speed_profile", "law", "params", "lane_changes",
)  # fmt: skip
DRIVERS = ("trace", "profile", "thesis", "idm", "acc")
LAWS = {"thesis": ThesisDriverLaw, "idm": IdmLaw, "acc": ConstantTimeGapAcc}


@dataclass(frozen=True, slots=True)
class TrafficPlan:
    """Validated traffic: vehicles placed for the run start, plus the radar configuration."""

    vehicles: tuple[TrafficVehicle, ...]
    radar: RadarConfig
    lead_trace: SpeedTrace | None
    broadcast_horizon_s: float = 4.0  # length of a trace-driven vehicle's V2V plan
    notes: tuple[str, ...] = ()  # announced in the run's events (recorded-traffic spacing)
    trace_end_s: float = math.inf  # run time at which the first measured trace runs out


def _err(key: str, expected: str, got: Any) -> ScenarioError:
    return ScenarioError(f"scenario: 'traffic.{key}' must be {expected}, got {got!r}")


def _number(table: dict, key: str, where: str, default: float) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _err(f"{where}{key}", "a finite number", value)
    return float(value)


def _check_keys(table: Any, allowed: tuple[str, ...], where: str) -> dict:
    if not isinstance(table, dict):
        raise _err(where.rstrip("."), "a table", table)
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"scenario: unknown key 'traffic.{where}{key}'; known: {', '.join(allowed)}"
            )
    return table


def resolve_path(text: str) -> Path:
    """A data path: absolute, or relative to the working directory, or to the repository."""
    path = Path(text)
    if path.is_absolute() or path.exists():
        return path
    in_repo = REPO / path
    return in_repo if in_repo.exists() else path  # a missing file is reported as typed


def _load_trace(path: str, *, column: str, time_column: str, smoothing: float, key: str):
    try:
        return load_speed_trace(
            resolve_path(path),
            speed_column=column or None,
            time_column=time_column or None,
            smoothing_s=smoothing,
        )
    except TraceError as exc:
        raise ScenarioError(f"scenario: 'traffic.{key}': {exc}") from exc


def _profile(entries: Any, where: str) -> SpeedTrace:
    """A [[t_s, kph], ...] profile, resampled at 0.1 s (accelerations constant between knots)."""
    pts = np.asarray(entries, dtype=float) if isinstance(entries, list) else np.empty(0)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1 or not np.all(np.isfinite(pts)):
        raise _err(f"{where}speed_profile", "a list of [time_s, speed_kph] pairs", entries)
    if len(pts) == 1:
        pts = np.array([pts[0], [pts[0, 0] + 1.0, pts[0, 1]]])
    if np.any(np.diff(pts[:, 0]) <= 0.0) or np.any(pts[:, 1] < 0.0):
        raise _err(f"{where}speed_profile", "increasing times and speeds >= 0", entries)
    t = np.arange(pts[0, 0], pts[-1, 0] + 1e-9, 0.1)
    v = np.interp(t, pts[:, 0], pts[:, 1] * KPH)
    return SpeedTrace.from_arrays(time_s=t, speed_mps=v, smoothing_s=0.5, source=where)


def _with_overrides(cls, overrides: Any, where: str):
    if not isinstance(overrides, dict):
        raise _err(where, "a table of key = value", overrides)
    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
    return config_from(cls, overrides, f"traffic.{where}")


def radar_config(overrides: Any, *, mount_offset_m: float) -> RadarConfig:
    table = dict(overrides) if isinstance(overrides, dict) else overrides
    if isinstance(table, dict) and "half_fov_deg" in table:
        table["half_fov_rad"] = math.radians(_number(table, "half_fov_deg", "radar.", 10.0))
        del table["half_fov_deg"]
    if isinstance(table, dict):
        table.setdefault("mount_offset_m", mount_offset_m)
    return _with_overrides(RadarConfig, table, "radar")


def _law(spec: dict, driver: str, where: str):
    law = spec.get("law", {})
    if not isinstance(law, dict):
        raise _err(f"{where}law", "a table of key = value", law)
    if driver == "thesis":
        params = _with_overrides(CarFollowingParams, spec.get("params", {}), f"{where}params")
        if isinstance(law, dict) and "params" in law:
            raise ScenarioError(f"scenario: give 'traffic.{where}params' beside 'law', not in it")
        return _with_overrides(ThesisDriverLaw, {**law, "params": params}, f"{where}law")
    if "params" in spec:
        raise ScenarioError(f"scenario: 'traffic.{where}params' applies to driver = 'thesis' only")
    return _with_overrides(LAWS[driver], law, f"{where}law")


def _lane_changes(entries: Any, where: str, lane_width: float) -> tuple[LaneChange, ...]:
    if not isinstance(entries, list):
        raise _err(f"{where}lane_changes", "a list of [start_s, duration_s, target_lane]", entries)
    out = []
    for entry in entries:
        ok = isinstance(entry, list) and len(entry) == 3
        if not ok or not all(isinstance(x, int | float) for x in entry) or entry[1] <= 0:
            raise _err(f"{where}lane_changes", "[start_s, duration_s > 0, target_lane]", entry)
        out.append(LaneChange(float(entry[0]), float(entry[1]), float(entry[2]) * lane_width))
    return tuple(out)


def build_plan(
    table: dict[str, Any],
    *,
    ego_station_m: float,
    ego_speed_mps: float,
    ego_front_m: float,
    lane_centre_m: float,
    lane_width_m: float,
) -> TrafficPlan:
    """Validate `[traffic]` and place its vehicles (station s of each centre, offset t)."""
    table = _check_keys(table, TOP_KEYS, "")
    start = _number(table, "start_s", "", 0.0)
    smoothing = _number(table, "smoothing_s", "", 1.0)
    horizon = _number(table, "broadcast_horizon_s", "", 4.0)
    if not 0.1 <= horizon <= 60.0:
        raise _err("broadcast_horizon_s", "in 0.1..60 s", horizon)
    if table.get("recorded", ""):
        return _recorded_plan(table, horizon, ego_station_m + ego_front_m, ego_front_m,
                              lane_centre_m, smoothing)  # fmt: skip
    lead = None
    if table.get("lead_trace", ""):
        if not isinstance(table["lead_trace"], str):
            raise _err("lead_trace", "a CSV path", table["lead_trace"])
        lead = _load_trace(
            table["lead_trace"],
            column=str(table.get("lead_column", "")),
            time_column=str(table.get("time_column", "")),
            smoothing=smoothing,
            key="lead_trace",
        )
        t0, t1 = float(lead.time_s[0]), float(lead.time_s[-1])
        if not t0 - 1.0 <= start < t1:
            raise ScenarioError(
                f"scenario: 'traffic.start_s' = {start:g} is outside the lead trace "
                f"{table['lead_trace']} ({t0:g} to {t1:g} s); set it with --set traffic.start_s=T"
            )
    specs = table.get("vehicles")
    if not isinstance(specs, list) or not specs:
        raise _err("vehicles", "a non-empty list of vehicle tables", specs)
    fronts = {0: ego_station_m + ego_front_m}  # id -> front bumper station
    vehicles, previous, trace_end = [], 0, math.inf
    for i, spec in enumerate(specs):
        where = f"vehicles[{i}]."
        spec = _check_keys(spec, VEHICLE_KEYS, where)
        vid = spec.get("id", i + 1)
        if not isinstance(vid, int) or vid <= 0 or vid in fronts:
            raise _err(f"{where}id", "a unique integer > 0", vid)
        driver = spec.get("driver", "")
        if driver not in DRIVERS:
            raise _err(f"{where}driver", f"one of {', '.join(DRIVERS)}", driver)
        length = _number(spec, "length_m", where, 4.8)
        kwargs: dict[str, Any] = {}
        if driver == "trace":
            trace = lead
            if "trace" in spec:
                trace = _load_trace(
                    spec["trace"], column=str(spec.get("column", "")), time_column="",
                    smoothing=smoothing, key=f"{where}trace",
                )  # fmt: skip
            elif "column" in spec and lead is not None:  # another column of the lead trace
                trace = _load_trace(
                    table["lead_trace"], column=str(spec["column"]),
                    time_column=str(table.get("time_column", "")), smoothing=smoothing,
                    key=f"{where}column",
                )  # fmt: skip
            if trace is None:
                raise ScenarioError(
                    f"scenario: 'traffic.{where}driver' = 'trace' needs 'traffic.lead_trace' "
                    "or its own 'trace' (a CSV path)"
                )
            kwargs, v0 = {"trace": trace, "trace_time_offset_s": start}, trace.speed_at(start)
            trace_end = min(trace_end, float(trace.time_s[-1]) - start)
        elif driver == "profile":
            trace = _profile(spec.get("speed_profile"), where)
            kwargs, v0 = {"trace": trace}, trace.speed_at(0.0)
        else:
            default_kph = (lead.speed_at(start) if lead is not None else ego_speed_mps) / KPH
            v0 = _number(spec, "speed_kph", where, default_kph) * KPH
            kwargs = {"law": _law(spec, driver, where), "speed_mps": v0}
        ahead_of = spec.get("ahead_of", previous)
        if ahead_of not in fronts:
            raise _err(
                f"{where}ahead_of", f"0 (the ego) or an earlier id {list(fronts)[1:]}", ahead_of
            )
        gap = _number(spec, "gap_m", where, 5.0) + _number(spec, "time_gap_s", where, 0.0) * v0
        rear = fronts[ahead_of] + gap
        lane = _number(spec, "lane", where, 0.0)
        vehicles.append(
            TrafficVehicle(
                vid,
                s_m=rear + 0.5 * length,
                t_m=lane_centre_m + lane * lane_width_m,
                length_m=length,
                lane_changes=tuple(
                    dataclasses.replace(c, target_offset_m=lane_centre_m + c.target_offset_m)
                    for c in _lane_changes(spec.get("lane_changes", []), where, lane_width_m)
                ),
                **kwargs,
            )
        )
        fronts[vid], previous = rear + length, vid
    return TrafficPlan(
        vehicles=tuple(vehicles),
        radar=radar_config(table.get("radar", {}), mount_offset_m=ego_front_m),
        lead_trace=lead,
        broadcast_horizon_s=horizon,
        trace_end_s=trace_end,
    )


def _recorded_plan(table, horizon, ego_front_station_m, ego_front_m, lane_centre_m, smoothing):
    """The plan of `traffic.recorded` (a platoon CSV): `scenarios.traffic_recorded`."""
    if not isinstance(table["recorded"], str):
        raise _err("recorded", "a CSV path", table["recorded"])
    for key in ("vehicles", "lead_trace"):
        if key in table:
            raise ScenarioError(f"scenario: give 'traffic.recorded' or 'traffic.{key}', not both")
    vehicles, notes = recorded_vehicles(
        table,
        path=resolve_path(table["recorded"]),
        start_s=_number(table, "start_s", "", 0.0) if "start_s" in table else None,
        smoothing_s=smoothing,
        ego_front_station_m=ego_front_station_m,
        lane_centre_m=lane_centre_m,
    )
    return TrafficPlan(
        vehicles=vehicles,
        radar=radar_config(table.get("radar", {}), mount_offset_m=ego_front_m),
        lead_trace=None,
        broadcast_horizon_s=horizon,
        notes=notes,
    )
