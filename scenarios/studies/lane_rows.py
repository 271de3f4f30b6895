"""Thesis ch. 3 rows for `mjdrive reproduce`: lk-bank, lk-road, lk-offset and model-check.

Every "ours" is computed here by running the named built-in scenario on the MuJoCo plant; the
thesis's figures are quoted from the digest (§6: Fig. 3.15/3.19, 3.17-3.18) and the targets
from issue 6. `quick` shortens the runs (lk-bank to 45 s, still inside the steady arc; lk-road
to its first 120 s; model-check to 1 slow and 2 fast cycles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.scenarios.studies.reproduce import ResultRow

SETTLE_BAND_M = 0.1  # 10 % of lk-offset's 1 m initial offset
SETTLE_TARGET_S = 5.0


@dataclass(frozen=True)
class LaneRun:
    metrics: dict[str, float]
    time_s: np.ndarray
    offset_m: np.ndarray
    station_m: np.ndarray | None = None
    road: object | None = None


def run_lane_scenario(name: str, overrides: list[str] | None = None) -> LaneRun:
    """Run a built-in scenario in memory; its metrics and the true lane offset over time."""
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.metrics import compute_metrics
    from mjdrive.scenarios.runner import ScenarioRun

    scenario = resolve_scenario(name, overrides or [])
    result = ScenarioRun(scenario).run()
    metrics = compute_metrics(
        result.trace,
        scenario,
        completed=result.completed,
        wall_time_s=result.wall_time_s,
        simulated_s=result.simulated_s,
    )
    return LaneRun(
        metrics=metrics,
        time_s=result.trace.time_s,
        offset_m=result.trace.column("truth/lateral_offset_m"),
        station_m=result.trace.column("truth/station_m"),
        road=result.road,
    )


def settling_time_s(time_s: np.ndarray, offset_m: np.ndarray, *, band_m: float) -> float:
    """Time after which |offset| stays within `band_m` to the end of the run (NaN if it never
    settles; the last sample must be inside)."""
    outside = np.flatnonzero(~(np.abs(offset_m) <= band_m))
    if outside.size == 0:
        return float(time_s[0])
    last = outside[-1]
    if last + 1 >= time_s.size:
        return math.nan
    return float(time_s[last + 1] - time_s[0])


def overshoot_m(offset_m: np.ndarray) -> float:
    """Largest excursion past the centre on the far side of a positive initial offset."""
    return float(max(0.0, -np.nanmin(offset_m))) if offset_m[0] > 0 else float(np.nanmax(offset_m))


def _bank_rows(quick: bool) -> list[ResultRow]:
    sets = ["duration_s=45"] if quick else []
    case = "lk-bank (R = 1000 m, 6 deg bank, 100 km/h)"
    with_est = run_lane_scenario("lk-bank", sets).metrics
    without = run_lane_scenario("lk-bank-nobank", sets).metrics
    a, b = with_est["offset_ss_mean_m"], without["offset_ss_mean_m"]
    return [
        ResultRow(
            case=case,
            quantity="steady mean offset, bank estimate on (lk-bank)",
            thesis="< 0.1 m (Fig. 3.15, 3.19)",
            ours=f"{a:.3f} m (std {with_est['offset_ss_std_m']:.3f} m)",
            target="|offset| <= 0.05 m",
            met=bool(abs(a) <= 0.05),
        ),
        ResultRow(
            case=case,
            quantity="steady mean offset, no bank information (lk-bank-nobank)",
            thesis="~0.5 m (Fig. 3.15, 3.19)",
            ours=f"{b:.3f} m (std {without['offset_ss_std_m']:.3f} m)",
            target="|offset| >= 0.3 m",
            met=bool(abs(b) >= 0.3),
        ),
    ]


def _road_rows(quick: bool) -> list[ResultRow]:
    m = run_lane_scenario("lk-road", ["duration_s=120"] if quick else []).metrics
    case = "lk-road (public-road route, dual UKF, RHSC)"
    mean, std, hstd = m["offset_mean_m"], m["offset_std_m"], m["heading_err_std_deg"]
    return [
        ResultRow(
            case,
            "offset mean",
            "0.079 m (I-580)",
            f"{mean:.3f} m",
            "|mean| <= 0.05 m",
            bool(abs(mean) <= 0.05),
        ),
        ResultRow(case, "offset std", "0.237 m", f"{std:.3f} m", "<= 0.10 m", bool(std <= 0.10)),
        ResultRow(
            case,
            "heading error mean / std",
            "-0.032 / 0.281 deg",
            f"{m['heading_err_mean_deg']:.3f} / {hstd:.3f} deg",
            "std <= 0.2 deg",
            bool(hstd <= 0.2),
        ),
        ResultRow(
            case,
            "steering-wheel range",
            "-",
            f"{m['steering_wheel_min_deg']:.1f} .. {m['steering_wheel_max_deg']:.1f} deg",
            "-",
            None,
        ),
    ]


def _offset_rows(quick: bool) -> list[ResultRow]:
    run = run_lane_scenario("lk-offset")
    settle = settling_time_s(run.time_s, run.offset_m, band_m=SETTLE_BAND_M)
    case = "lk-offset (1 m initial offset, straight, 100 km/h)"
    return [
        ResultRow(
            case,
            f"settling time into +-{SETTLE_BAND_M:g} m (stays to the end)",
            "Fig. 3.11 (no number)",
            f"{settle:.2f} s" if math.isfinite(settle) else "never settles",
            f"< {SETTLE_TARGET_S:g} s",
            bool(math.isfinite(settle) and settle < SETTLE_TARGET_S),
        ),
        ResultRow(
            case,
            "largest excursion past the centre (overshoot and camera-noise wander)",
            "-",
            f"{overshoot_m(run.offset_m):.3f} m",
            "-",
            None,
        ),
    ]


BASELINES = (("lqr", "LQR on the same error model"), ("path-follower", "baseline path follower"))


def _baseline_rows(quick: bool) -> list[ResultRow]:
    """The same lk-bank and lk-offset runs with the baselines in place of RHSC (reported)."""
    sets = ["duration_s=45"] if quick else []
    rows = []
    for lateral, label in BASELINES:
        choice = f"stack.lateral={lateral}"
        with_est = run_lane_scenario("lk-bank", [*sets, choice]).metrics["offset_ss_mean_m"]
        without = run_lane_scenario("lk-bank-nobank", [*sets, choice]).metrics["offset_ss_mean_m"]
        offset = run_lane_scenario("lk-offset", [choice])
        settle = settling_time_s(offset.time_s, offset.offset_m, band_m=SETTLE_BAND_M)
        rows.append(
            ResultRow(
                case=f"baseline: {label} (stack.lateral={lateral})",
                quantity="lk-bank steady offset with / without bank estimate; lk-offset settling",
                thesis="-",
                ours=f"{with_est:.3f} / {without:.3f} m; "
                + (f"{settle:.2f} s" if math.isfinite(settle) else "never settles"),
                target="reported beside RHSC",
                met=None,
            )
        )
    return rows


def _model_check_rows(quick: bool) -> list[ResultRow]:
    from mjdrive.scenarios.studies.model_check import run_model_check

    report = run_model_check(quick)
    p, m = report.pattern(), report.metrics()
    case = "model-check (open-loop plant, 20/60/120 km/h)"
    hi, lo = f"{report.speeds()[-1]:.0f}kph", f"{report.speeds()[0]:.0f}kph"
    return [
        ResultRow(
            case,
            "kinematic yaw-rate RMS error at top speed",
            "fails at 120 km/h (Fig. 3.4)",
            f"{m[f'yaw_rate_rms_err_degps_kinematic_{hi}']:.2f} deg/s "
            f"(steady state {m[f'yaw_rate_rms_err_degps_steady_state_{hi}']:.2f})",
            "> 25 % of RMS and > 3x steady state",
            p.kinematic_fails_at_speed,
        ),
        ResultRow(
            case,
            "discrete dynamic model at low speed (Euler, 0.1 s)",
            "chatters at 20 km/h (Fig. 3.2)",
            f"{m[f'yaw_rate_rms_err_degps_dynamic_euler_{lo}']:.3g} deg/s "
            f"(continuous dynamic {m[f'yaw_rate_rms_err_degps_dynamic_{lo}']:.2f})",
            "> 3x steady state at low speed, <= 25 % at top",
            p.dynamic_worse_at_low_speed,
        ),
        ResultRow(
            case,
            "steady-state model, every speed",
            "good everywhere (Fig. 3.5-3.7)",
            "; ".join(p.notes),
            "yaw error <= 20 % of RMS",
            p.steady_state_good_everywhere,
        ),
    ]


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """All ch. 3 rows (runs lk-bank, lk-bank-nobank, lk-road, lk-offset and model-check)."""
    return [
        *_bank_rows(quick),
        *_road_rows(quick),
        *_offset_rows(quick),
        *_baseline_rows(quick),
        *_model_check_rows(quick),
    ]
