"""`mjdrive reproduce` rows of issue 18: front-vehicle prediction against recorded drivers (the
FHWA platoon; its followers were driven by ACC), from the offline mode of
`cf-predict-recorded` (`scenarios.studies.recorded_offline`, no MuJoCo). One row per pair and
per horizon, and the pool over all pairs; every predictor's speed error (MAE and std) and gap
error (MAE), and the car-following model's reduction against constant acceleration. Quick: the
first 600 s of the trace; full: the whole 33 min trace.
"""

from __future__ import annotations

from mjdrive.estimation.lead_scoring import HORIZONS_S, SHORT, PairScore
from mjdrive.scenarios.studies.recorded_offline import ACC_NOTE, run_study

THESIS_REDUCTION_PCT = 15.0  # I-80: constant acceleration's error 18 % larger (sec. 4.5)
MOONSHOT_PCT = 25.0
WORST_PAIR_PCT = -5.0  # never more than 5 % worse than constant acceleration on any pair
QUICK_WINDOW_S = 600.0


def _ours(score: PairScore, h: float) -> str:
    parts = []
    for m in score.methods():
        sp, gp = score.speed_stats(m, h), score.gap_stats(m, h)
        parts.append(f"{SHORT[m]} {sp.mean_abs:.3f}±{sp.std:.3f} m/s, gap {gp.mean_abs:.2f} m")
    red = score.reduction_pct("car_following", h)
    idm = score.reduction_pct("idm", h)
    return "; ".join(parts) + f"; cfm {red:+.1f} % vs CA (idm {idm:+.1f} %)"


def _rows(study, variant: str, window: str, horizons) -> list:
    from mjdrive.scenarios.studies.reproduce import ResultRow

    rows = []
    for score in (*study.pairs, study.pooled):
        case = (
            f"cf-predict-recorded {score.label}, {variant} lead UKF ({ACC_NOTE}; offline mode, "
            f"{window}; python -m mjdrive.scenarios.studies.recorded_offline)"
        )
        for h in horizons:
            red = score.reduction_pct("car_following", h)
            pooled, at_2s = score is study.pooled, abs(h - 2.0) < 1e-9
            met: bool | None = None
            target = "reported"
            if pooled and at_2s:
                target = f"cfm >= {THESIS_REDUCTION_PCT:g} % below CA (moonshot {MOONSHOT_PCT:g} %)"
                met = bool(red >= THESIS_REDUCTION_PCT)
            elif at_2s:
                target, met = f"cfm >= {WORST_PAIR_PCT:g} % vs CA", bool(red >= WORST_PAIR_PCT)
            rows.append(
                ResultRow(
                    case=case,
                    quantity=f"{h:g} s prediction: speed MAE±std, gap MAE per predictor",
                    thesis="CA's error 18 % larger (about 15 % lower), I-80" if at_2s else "-",
                    ours=_ours(score, h),
                    target=target,
                    met=met,
                )
            )
    return rows


def reproduction_rows(quick: bool) -> list:
    """Every horizon for the adaptive lead UKF (the improved ch. 4 predictor, one parameter set
    for every pair), the 2 s rows for the filter as printed."""
    studies = run_study(duration_s=QUICK_WINDOW_S if quick else None)
    adaptive, printed = studies["adaptive"], studies["as printed"]
    window = f"first {QUICK_WINDOW_S:g} s" if quick else f"whole trace, {adaptive.duration_s:.0f} s"
    return _rows(adaptive, "adaptive", window, HORIZONS_S) + _rows(
        printed, "as printed", window, (2.0,)
    )
