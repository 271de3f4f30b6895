"""`mjdrive reproduce` rows of issue 8 (thesis ch. 5): the ACC comparison in real traffic.

Cases, each LQ against NMPC against NMPC with gear selection on the same traffic and seed:
- `acc-traffic`: 30 s behind the FHWA platoon leader with the ch. 4 prediction (the issue's
  contract case), and the same window with the front vehicle's V2V broadcast of its plan,
  which is what the thesis fed its NMPC (sec. 5.4.2: "the front vehicle's future motion using
  real traffic data");
- `acc-traffic-platoon`: 30 s behind platoon car 2, whose leader the radar also sees, so the
  ch. 4 car-following prediction has a front-of-front to work from;
- full mode only: the whole FHWA trace (`acc-traffic-full`, 1980 s) and the HWFET drive cycle
  as the lead (`acc-traffic-cycle`, 765 s), each with both predictions.
For both 30 s windows a fuel bound (`scenarios.fuel_bound`) says how much any ACC knowing the
whole window could save at the LQ's RMS gap error, and the LQ run checks both controller fuel
models against the plant's fuel (`scenarios.studies.fuel_fit`). Every comparison also runs the
economic NMPC of issue 19 (`acc-economic`) beside the thesis's formulation (`acc-nmpc`).
"""

from __future__ import annotations

import math

THESIS_FUEL_SAVING_PCT = 3.27  # Table 5.4 recomputed (24.79 g vs 23.98 g); 3.67 % quoted
TARGET_FUEL_SAVING_PCT = 5.0
THESIS_BRAKING_LEAD_S = 1.8
THESIS_GEAR_EXTRA_PCT = 0.4
THESIS_ECONOMIC_PCT = 3.3  # issue 19: Table 5.4's saving, with the ch. 4 prediction
FUEL_FIT_TARGET_PCT = 3.0
PREDICTIONS = {"car_following": "ch. 4 prediction", "broadcast": "V2V plan"}


def _lead_text(lead_s: float) -> str:
    """A braking lead for a row; NaN when no LQ onset had a match (says so)."""
    return f"{lead_s:.2f} s" if math.isfinite(lead_s) else "no matched braking onset"


def _before_after(lead_s: float) -> str:
    """`lead_s` seconds before (> 0) or after (< 0) the reference, in words."""
    if not math.isfinite(lead_s):
        return "(no lift-off matched)"
    return f"{lead_s:.1f} s before" if lead_s >= 0 else f"{-lead_s:.1f} s after"


def acc_rows(case: str, m: dict[str, float]) -> list:
    """Fuel saving, braking lead and gear-selection rows of one comparison's metrics."""
    from mjdrive.scenarios.studies.reproduce import ResultRow

    saving, lead = m.get("fuel_saving_pct", math.nan), m.get("braking_lead_s", math.nan)
    gap_lq, gap_nmpc = m.get("gap_err_rms_m_lq", math.nan), m.get("gap_err_rms_m_nmpc", math.nan)
    gear = m.get("gear_extra_saving_pct", math.nan)
    return [
        ResultRow(
            case=case,
            quantity="fuel saving, NMPC vs LQ (plant engine map)",
            thesis=f"{THESIS_FUEL_SAVING_PCT} % (Table 5.4 recomputed; 3.67 % quoted)",
            ours=f"{saving:.2f} % ({m.get('fuel_g_lq', math.nan):.2f} vs "
            f"{m.get('fuel_g_nmpc', math.nan):.2f} g; RMS gap error {gap_lq:.2f} vs "
            f"{gap_nmpc:.2f} m)",
            target=f">= {TARGET_FUEL_SAVING_PCT:g} % with RMS gap error no worse",
            met=bool(saving >= TARGET_FUEL_SAVING_PCT and gap_nmpc <= gap_lq),
        ),
        ResultRow(
            case=case,
            quantity="braking onset lead, NMPC vs LQ",
            thesis=f"{THESIS_BRAKING_LEAD_S} s",
            ours=_lead_text(lead),
            target=f">= {THESIS_BRAKING_LEAD_S} s",
            met=bool(lead >= THESIS_BRAKING_LEAD_S),
        ),
        ResultRow(
            case=case,
            quantity="extra fuel saving of gear selection vs NMPC",
            thesis=f"{THESIS_GEAR_EXTRA_PCT} %",
            ours=f"{gear:.2f} % ({m.get('fuel_g_nmpc_gear', math.nan):.2f} g)",
            target="reported",
            met=None,
        ),
        *economic_rows(case, m),
    ]


def economic_rows(case: str, m: dict[str, float]) -> list:
    """The economic NMPC (issue 19) against the LQ in the same comparison."""
    from mjdrive.scenarios.studies.reproduce import ResultRow

    if "fuel_saving_economic_pct" not in m:
        return []
    saving = m["fuel_saving_economic_pct"]
    gap_lq, gap_e = m.get("gap_err_rms_m_lq", math.nan), m.get("gap_err_rms_m_economic", math.nan)

    def pair(key: str, fmt: str = ".2f") -> str:
        return f"{m.get(f'{key}_economic', math.nan):{fmt}} vs {m.get(f'{key}_lq', math.nan):{fmt}}"

    return [
        ResultRow(
            case=case,
            quantity="fuel saving, economic NMPC vs LQ (plant engine map); economic vs LQ: RMS "
            "gap error, min time gap, peak jerk",
            thesis=f"{THESIS_ECONOMIC_PCT} % (Table 5.4)",
            ours=f"{saving:.2f} % ({m.get('fuel_g_lq', math.nan):.2f} vs "
            f"{m.get('fuel_g_economic', math.nan):.2f} g); gap RMS {gap_e:.2f} vs {gap_lq:.2f} m; "
            f"min time gap {pair('min_time_gap_s')} s; peak jerk {pair('peak_jerk_mps3')} m/s^3; "
            f"fallbacks {m.get('acc_fallback_steps_economic', math.nan):g}",
            target=f">= {THESIS_ECONOMIC_PCT:g} % (fair test at equal gap error: acc-pareto)",
            met=bool(saving >= THESIS_ECONOMIC_PCT),
        ),
        ResultRow(
            case=case,
            quantity="braking onset lead, economic NMPC vs LQ",
            thesis=f"{THESIS_BRAKING_LEAD_S} s",
            ours=_lead_text(m.get("braking_lead_economic_s", math.nan)),
            target=f">= {THESIS_BRAKING_LEAD_S} s",
            met=bool(m.get("braking_lead_economic_s", math.nan) >= THESIS_BRAKING_LEAD_S),
        ),
    ]


LAG_CANDIDATES_S = (0.05, 0.1, 0.2, 0.4)


def lq_window_rows(name: str, case: str) -> list:
    """From one LQ run of the window: the whole-window fuel bound against it, and the plant's
    closed-loop actuator lag (the NMPC's tau_a) fitted to its commands."""
    from mjdrive.control.fuel_model_plant import PlantFuelModel, fit_plant_fuel
    from mjdrive.scenarios.comparison import variant
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.metrics import compute_metrics
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.scenarios.studies.actuator_lag import lag_fit_residuals
    from mjdrive.scenarios.studies.fuel_bound import trace_fuel_bound
    from mjdrive.scenarios.studies.fuel_fit import trace_fuel_check
    from mjdrive.scenarios.studies.reproduce import ResultRow

    run = ScenarioRun(variant(resolve_scenario(name), "stack.longitudinal", "acc-lq", "lq"))
    result = run.run()
    acc = run.longitudinal.acc  # the run's own ACC: its config and nominal fuel model
    bound = trace_fuel_bound(result.trace, fuel_model=acc.fuel_model, config=acc.config)
    lag = lag_fit_residuals(result.trace, taus_s=LAG_CANDIDATES_S)
    plant_model = PlantFuelModel.from_params(acc.params, acc.nmpc.engine_map)
    check = trace_fuel_check(result.trace, plant_model=plant_model, thesis_model=acc.fuel_model)
    grid = fit_plant_fuel(acc.nmpc.engine_map)
    plant_fuel_g = compute_metrics(
        result.trace,
        result.scenario,
        completed=result.completed,
        wall_time_s=result.wall_time_s,
        simulated_s=result.simulated_s,
    )["fuel_g"]
    return [
        ResultRow(
            case=case,
            quantity="fuel-saving bound: the whole window known, LQ's RMS gap error and end state "
            "(NMPC fuel model, both sides)",
            thesis="-",
            ours=f"{bound.saving_pct:.2f} % ({bound.reference_fuel_g:.2f} vs "
            f"{bound.optimum_fuel_g:.2f} g model fuel; lifts off "
            f"{_before_after(bound.lift_off_lead_s)} the LQ; the LQ run's plant fuel "
            f"{plant_fuel_g:.2f} g; {bound.solver_status})",
            target="reported",
            met=None,
        ),
        ResultRow(
            case=case,
            quantity="fuel model vs the plant's fuel along the LQ run (truth v, a, gear): "
            "plant-consistent model (issue 19); the five-term eq. 5.4 fit",
            thesis="-",
            ours=f"{check.plant_model_error_pct:+.2f} % ({check.plant_model_g:.2f} vs "
            f"{check.plant_g:.2f} g); eq. 5.4 fit {check.thesis_model_error_pct:+.2f} % "
            f"({check.thesis_model_g:.2f} g); on the map grid: mean |error| "
            f"{grid.mean_abs_error_pct:.2f} %, bias {grid.total_error_pct:+.2f} %",
            target=f"within {FUEL_FIT_TARGET_PCT:g} %",
            met=bool(abs(check.plant_model_error_pct) <= FUEL_FIT_TARGET_PCT),
        ),
        ResultRow(
            case=case,
            quantity="closed-loop actuator lag (eq. 5.13): RMS of truth ax minus the LQ command "
            "through a first-order lag tau",
            thesis="not stated",
            ours="; ".join(f"tau {tau:g} s: {rms:.3f} m/s^2" for tau, rms in lag.items())
            + f" (NMPC uses {acc.config.nmpc.actuator_lag_s:g} s)",
            target="reported",
            met=None,
        ),
    ]


def _run(name: str, prediction: str) -> dict[str, float]:
    from mjdrive.scenarios.studies.traffic_rows import reproduce_run

    return reproduce_run(name, [f"acc.prediction={prediction}"], label=prediction)


def reproduction_rows(quick: bool) -> list:
    rows = []
    windows = (("acc-traffic", "30 s behind the FHWA leader"),
               ("acc-traffic-platoon", "30 s behind FHWA car 2"))  # fmt: skip
    for name, where in windows:
        for prediction, how in PREDICTIONS.items():
            rows += acc_rows(f"{name} ({where}, {how})", _run(name, prediction))
        rows += lq_window_rows(name, f"{name} ({where})")
    if not quick:
        for name, where in (("acc-traffic-full", "whole FHWA trace, 1980 s"),
                            ("acc-traffic-cycle", "HWFET cycle as the lead, 765 s")):  # fmt: skip
            for prediction, how in PREDICTIONS.items():
                rows += acc_rows(f"{name} ({where}, {how})", _run(name, prediction))
    return rows
