"""Scalar metrics of a run, from the trace: a flat dict of numbers with the unit in each key.

Metrics are computed from ground truth (lane errors) and from estimate/truth pairs; they never
feed back into the run. The window excludes the first `metrics.settle_s` seconds and, when
`metrics.steady_start_station_m`/`steady_end_station_m` are set, is limited to those stations
for the `_ss` (steady-state) metrics.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.fault_metrics import fault_metrics
from mjdrive.scenarios.trace import Trace

DEG = 180.0 / math.pi


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def compute_metrics(
    trace: Trace, scenario: dict, *, completed: bool, wall_time_s: float, simulated_s: float
) -> dict[str, float]:
    out: dict[str, float] = {
        "run_completed": 1.0 if completed else 0.0,
        "simulated_s": float(simulated_s),
        "wall_time_s": float(wall_time_s),
        "real_time_factor": float(simulated_s / wall_time_s) if wall_time_s > 0 else 0.0,
    }
    if len(trace) == 0:
        return out
    time = trace.time_s
    window = time >= time[0] + scenario["metrics"]["settle_s"]
    if not np.any(window):
        window = np.ones_like(time, dtype=bool)
    offset = trace.column("truth/lateral_offset_m")
    heading = trace.column("truth/heading_error_deg")
    target = trace.column("control/target_offset_m") if "control/target_offset_m" in trace else 0.0
    tracking = offset - np.nan_to_num(target)
    out["offset_mean_m"] = float(np.nanmean(tracking[window]))
    out["offset_std_m"] = float(np.nanstd(tracking[window]))
    out["offset_max_abs_m"] = float(np.nanmax(np.abs(tracking[window])))
    out["offset_rms_m"] = float(np.sqrt(np.nanmean(tracking[window] ** 2)))
    out["heading_err_mean_deg"] = float(np.nanmean(heading[window]))
    out["heading_err_std_deg"] = float(np.nanstd(heading[window]))
    steady = _steady_window(trace, scenario, window)
    if steady is not None:
        out["offset_ss_mean_m"] = float(np.nanmean(tracking[steady]))
        out["offset_ss_std_m"] = float(np.nanstd(tracking[steady]))
    steering = trace.column("truth/steering_wheel_deg")
    out["steering_wheel_min_deg"] = float(np.nanmin(steering[window]))
    out["steering_wheel_max_deg"] = float(np.nanmax(steering[window]))
    steer_rate = np.gradient(steering, time) if time.size > 2 else np.zeros_like(steering)
    out["steer_rate_rms_degps"] = float(np.sqrt(np.nanmean(steer_rate[window] ** 2)))
    speed = trace.column("truth/speed_kph")
    out["speed_mean_kph"] = float(np.nanmean(speed[window]))
    out["peak_ay_mps2"] = float(np.nanmax(np.abs(trace.column("truth/ay_mps2")[window])))
    out["fuel_g"] = float(np.trapezoid(np.nan_to_num(trace.column("truth/fuel_rate_gps")), time))
    _pair_metrics(trace, window, out)
    out.update(fault_metrics(trace, scenario))  # empty without sensor faults
    return out


def _steady_window(trace: Trace, scenario: dict, window: np.ndarray) -> np.ndarray | None:
    start = scenario["metrics"]["steady_start_station_m"]
    end = scenario["metrics"]["steady_end_station_m"]
    if start < 0.0 or end <= start:
        return None
    station = trace.column("truth/station_m")
    steady = window & (station >= start) & (station <= end)
    return steady if np.any(steady) else None


_PAIR_KEYS = {
    "grade_deg": "grade_err",
    "bank_deg": "bank_err",
    "roll_deg": "roll_err",
    "bank_plus_roll_deg": "bankroll_err",
    "vx_mps": "vx_err",
    "vy_mps": "vy_err",
    "yaw_rate_degps": "yaw_rate_err",
    "sideslip_deg": "sideslip_err",
}


def _pair_metrics(trace: Trace, window: np.ndarray, out: dict[str, float]) -> None:
    for name, key in _PAIR_KEYS.items():
        est_name = f"pairs/{name}/estimate"
        if est_name not in trace:
            continue
        error = trace.column(est_name) - trace.column(f"pairs/{name}/truth")
        unit = name.rsplit("_", 1)[1]
        values = _finite(error[window])
        if values.size == 0:
            continue
        out[f"{key}_mean_{unit}"] = float(np.mean(values))
        out[f"{key}_std_{unit}"] = float(np.std(values))
        out[f"{key}_rms_{unit}"] = float(np.sqrt(np.mean(values**2)))
