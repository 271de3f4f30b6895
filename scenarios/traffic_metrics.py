"""Metrics of runs with traffic, from the trace: front-vehicle prediction (thesis sec. 4.5) and
ACC following (sec. 5.4), plus the `mjdrive reproduce` rows of both.

- Prediction (`cf-predict`): the recorded radar samples (at the lead estimator's instants) and
  the measured ego speed are replayed through `estimation.lead_evaluation.score_predictions`
  (the same deterministic UKF, `scenarios.stack.lead_ukf_config`, and predictors the run
  used), scored against the recorded true speed of the front vehicle. Keys:
  `PredictionReport.metrics()` (the issue's contract).
- ACC: gap error against the controller's desired gap (truth gap, rows with a radar front
  track), relative speed, minimum time gap and gap, peak jerk (of the actual acceleration,
  0.25 s moving average), speed fluctuation, braking onsets, gear shifts, radar target changes,
  NMPC solve times. Fuel is `fuel_g` of `scenarios.metrics` (the plant's engine map).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from mjdrive.control.acc_evaluation import braking_onsets, speed_fluctuation_kph
from mjdrive.estimation.lead_evaluation import score_predictions
from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import RadarSample, RadarTrack

THESIS_REDUCTION_PCT = 15.0  # I-80: constant acceleration's error 18 % larger (sec. 4.5)
TARGET_REDUCTION_PCT = 25.0
LOG = logging.getLogger(__name__)


def _col(trace: Trace, name: str) -> np.ndarray:
    return trace.column(name) if name in trace else np.full(len(trace), np.nan)


def _on_grid(time_s: np.ndarray, period_s: float) -> np.ndarray:
    k = np.round(time_s / period_s)
    return np.abs(k * period_s - time_s) < 1e-6


TRACK_FIELDS = ("track_id", "range_m", "range_rate_mps", "acceleration_mps2", "azimuth_rad")


def _tracks(trace: Trace, prefix: str, rows: np.ndarray) -> list[RadarTrack | None]:
    """The recorded radar tracks `radar/<prefix>_*` at `rows` (None where there was none)."""
    cols = {name: _col(trace, f"radar/{prefix}_{name}")[rows] for name in TRACK_FIELDS}
    out: list[RadarTrack | None] = []
    for k in range(rows.size):
        if not np.isfinite(cols["track_id"][k]):
            out.append(None)
            continue
        values = {name: float(cols[name][k]) for name in TRACK_FIELDS[1:]}
        out.append(RadarTrack(track_id=int(cols["track_id"][k]), **values))
    return out


def prediction_metrics(trace: Trace, scenario: dict[str, Any]) -> dict[str, float]:
    """cf-predict contract keys, or {} when the run made no prediction to score."""
    if scenario["stack"]["lead_estimator"] == "none" or "radar/time_s" not in trace:
        return {}
    time = trace.time_s
    radar_time = trace.column("radar/time_s")
    rows = np.flatnonzero(
        _on_grid(time, 1.0 / scenario["rates"]["lead_estimator_hz"]) & (radar_time == time)
    )
    samples = [
        RadarSample(float(time[i]), front, ff)
        for i, front, ff in zip(
            rows, _tracks(trace, "front", rows), _tracks(trace, "ff", rows), strict=True
        )
    ]
    ego_speed = _col(trace, "sensors/wheel_speed_mean_kph")[rows] / 3.6
    truth_v = _col(trace, "traffic/front_speed_mps")
    ok = np.isfinite(truth_v)
    duration = float(time[-1] - time[0]) if time.size else 0.0
    if len(samples) < 20 or np.count_nonzero(ok) < 2:
        return {}
    from mjdrive.scenarios.stack import lead_ukf_config

    name = scenario["stack"]["lead_estimator"]
    try:
        ukf_config = lead_ukf_config(name)
    except ValueError:  # a user's component: its predictions are not replayable here
        LOG.warning(
            "prediction metrics: stack.lead_estimator '%s' is not a built-in filter; the "
            "pred_err_* keys replay the radar through the ch. 4 filter as printed", name
        )  # fmt: skip
        ukf_config = None
    try:
        report = score_predictions(
            samples=samples,
            ego_speed_mps=np.nan_to_num(ego_speed),
            truth_time_s=time[ok],
            truth_front_speed_mps=truth_v[ok],
            af_dis_true=_truth_factor(trace, "af_dis"),
            af_vel_true=_truth_factor(trace, "af_vel"),
            ukf_config=ukf_config,
            warmup_s=min(scenario["metrics"]["settle_s"], 0.3 * duration),
        )
    except ValueError:
        return {}
    return {k: float(v) for k, v in report.metrics().items()}


def _truth_factor(trace: Trace, name: str) -> float:
    values = _col(trace, f"pairs/{name}/truth")
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def _smoothed(values: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or values.size < n:
        return values
    padded = np.pad(values, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(padded, np.ones(n) / n, mode="valid")


JERK_SMOOTHING_S = 0.25  # moving average of the plant's acceleration before differentiating


def jerk_mps3(trace: Trace) -> np.ndarray:
    """The jerk of `peak_jerk_mps3`: the plant's longitudinal acceleration (`truth/ax_mps2`),
    0.25 s moving average, differentiated (central differences) at the trace's rows."""
    time = trace.time_s
    dt = float(np.median(np.diff(time)))
    n = max(1, round(JERK_SMOOTHING_S / dt))
    return np.gradient(_smoothed(np.nan_to_num(trace.column("truth/ax_mps2")), n), time)


def acc_metrics(trace: Trace, scenario: dict[str, Any]) -> dict[str, float]:
    """Following metrics of an ACC run ({} without an ACC in the stack)."""
    if "control/acc_desired_gap_m" not in trace or len(trace) < 3:
        return {}
    time = trace.time_s
    window = time >= time[0] + scenario["metrics"]["settle_s"]
    gap, d_des = _col(trace, "traffic/front_gap_m"), trace.column("control/acc_desired_gap_m")
    following = window & np.isfinite(gap) & np.isfinite(d_des)
    out: dict[str, float] = {}
    d_err = (gap - d_des)[following]
    v_rel = _col(trace, "traffic/relative_speed_mps")[following]
    out["gap_err_rms_m"] = float(np.sqrt(np.mean(d_err**2))) if d_err.size else math.nan
    out["gap_err_mean_m"] = float(np.mean(d_err)) if d_err.size else math.nan
    out["rel_speed_rms_mps"] = float(np.sqrt(np.mean(v_rel**2))) if v_rel.size else math.nan
    out["following_fraction"] = float(np.mean(following[window])) if np.any(window) else 0.0
    present = np.isfinite(gap)
    out["min_gap_m"] = float(np.min(gap[present])) if np.any(present) else math.nan
    ratio = (gap / d_des)[following]
    out["min_gap_ratio"] = float(np.min(ratio)) if ratio.size else math.nan
    time_gap = _col(trace, "traffic/time_gap_s")[following]
    time_gap = time_gap[np.isfinite(time_gap)]
    out["min_time_gap_s"] = float(np.min(time_gap)) if time_gap.size else math.nan
    jerk = jerk_mps3(trace)
    out["peak_jerk_mps3"] = float(np.max(np.abs(jerk[window]))) if np.any(window) else math.nan
    speed = trace.column("truth/speed_kph") / 3.6
    out["speed_fluctuation_kph"] = speed_fluctuation_kph(speed[window])
    onsets = braking_onsets(time, np.nan_to_num(trace.column("commands/acceleration_mps2")))
    out["braking_onsets"] = float(len(onsets))
    gear = trace.column("truth/gear")
    out["gear_shifts"] = float(np.count_nonzero(np.diff(gear[np.isfinite(gear)]) != 0))
    tracks = _col(trace, "radar/front_track_id")
    tracks = tracks[np.isfinite(tracks)]
    out["radar_front_changes"] = float(np.count_nonzero(np.diff(tracks) != 0))
    steps = _on_grid(time, 1.0 / scenario["rates"]["longitudinal_hz"])
    solve = trace.column("control/acc_solve_ms")[steps]
    solve = solve[np.isfinite(solve) & (solve > 0.0)]
    if solve.size:
        p50, p99 = np.percentile(solve, [50, 99])
        out.update(nmpc_solve_ms_p50=p50, nmpc_solve_ms_p99=p99, nmpc_solve_ms_max=solve.max())
    fallback = _col(trace, "control/acc_fallback")[steps]
    out["acc_fallback_steps"] = float(np.nansum(fallback))
    return {k: float(v) for k, v in out.items()}


def brake_onsets_s(trace: Trace) -> tuple[float, ...]:
    """Times the commanded acceleration falls below the braking threshold (sec. 5.4.3)."""
    return braking_onsets(trace.time_s, np.nan_to_num(trace.column("commands/acceleration_mps2")))


def traffic_metrics(trace: Trace, scenario: dict[str, Any]) -> dict[str, float]:
    """All traffic metrics of one run ({} without traffic)."""
    if not scenario["traffic"] or len(trace) == 0:
        return {}
    return {**acc_metrics(trace, scenario), **prediction_metrics(trace, scenario)}
