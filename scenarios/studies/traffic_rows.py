"""`mjdrive reproduce` rows of the front-vehicle prediction (thesis sec. 4.5, issue 7):
`cf-predict` and `cf-predict-idm` on the MuJoCo plant."""

from __future__ import annotations

import math
from pathlib import Path

from mjdrive.scenarios.comparison import run_comparison
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.studies.reproduce import ResultRow
from mjdrive.scenarios.traffic_metrics import TARGET_REDUCTION_PCT, THESIS_REDUCTION_PCT


def reproduce_run(name: str, overrides: list[str], label: str = "") -> dict[str, float]:
    scenario = resolve_scenario(name, overrides)
    folder = Path("runs") / "reproduce" / (f"{name}-{label}" if label else name)
    return run_comparison(scenario, folder, record=False).metrics


def _prediction_rows(name: str, case: str, m: dict[str, float], *, target: bool) -> list:
    red = m.get("pred_err_2s_reduction_pct", math.nan)
    rows = [
        ResultRow(
            case=case,
            quantity="2 s speed error, car-following model vs constant acceleration",
            thesis=f"about {THESIS_REDUCTION_PCT:g} % lower (CA's error 18 % larger, I-80)",
            ours=f"{red:.1f} % lower ({m.get('pred_err_2s_cfm_mps', math.nan):.3f} vs "
            f"{m.get('pred_err_2s_const_accel_mps', math.nan):.3f} m/s)",
            target=f">= {TARGET_REDUCTION_PCT:g} % lower" if target else "reported (mismatch)",
            met=bool(red >= TARGET_REDUCTION_PCT) if target else None,
        )
    ]
    if target:
        rows.append(
            ResultRow(
                case=case,
                quantity="AF_dis / AF_vel estimate (truth), mean over the second half",
                thesis="-",
                ours=f"{m.get('af_dis_est', math.nan):.2f} / {m.get('af_vel_est', math.nan):.2f} "
                f"({m.get('af_dis_true', math.nan):g} / {m.get('af_vel_true', math.nan):g})",
                target="reported",
                met=None,
            )
        )
    return rows


def reproduction_rows(quick: bool) -> list:
    """`mjdrive reproduce` rows of issue 7 (MuJoCo runs into runs/reproduce/). Quick: cf-predict
    on a 90 s window of the FHWA trace; full: the whole trace. The ACC rows of issue 8 are
    `scenarios.studies.acc_rows`."""
    window = ["road.name=flat-straight", "traffic.start_s=1500.0", "initial.speed_kph=69.4"]
    cf_over = [*window, "duration_s=90.0"] if quick else []
    rows = []
    for name, target in (("cf-predict", True), ("cf-predict-idm", False)):
        case = f"{name} (mjdrive run {name}{', 90 s window' if quick else ''})"
        rows += _prediction_rows(name, case, reproduce_run(name, cf_over), target=target)
    return rows
