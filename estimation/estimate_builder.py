"""Assemble a `RoadStateEstimate` from the two filters' states and covariances (dual UKF)."""

from __future__ import annotations

import math

import numpy as np

from mjdrive.estimation import road_models as rm
from mjdrive.estimation.road_state import RoadStateEstimate, sideslip_rad
from mjdrive.estimation.ukf import UpdateResult

STD_KEYS = rm.LONG_STATES + (
    "vy_mps",
    "yaw_rate_radps",
    "bank_rad",
    "roll_rad",
    "roll_rate_radps",
    "yaw_rate_bias_radps",
)
MEASUREMENT_KEYS = rm.LONG_MEASUREMENTS + rm.LAT_MEASUREMENTS
_NAN2 = [math.nan, math.nan]
_NAN3 = [math.nan, math.nan, math.nan]


def build_estimate(
    *,
    time_s: float,
    long_x: np.ndarray,
    long_P: np.ndarray,
    lat_x: np.ndarray,
    lat_P: np.ndarray,
    lumped: bool,
    gyro_bias: tuple[float, float],
    up_long: UpdateResult | None,
    up_lat: UpdateResult | None,
    skipped: tuple[str, ...],
    valid: bool,
    reinitialised: bool,
    gated: tuple[str, ...] = (),
    bank_height_m: float = 0.0,
) -> RoadStateEstimate:
    """Public-sign estimate; the longitudinal state may lack the ax-bias entry, the lateral one
    the roll pair (lumped ablation: roll 0, bank = bank + roll). `gyro_bias` is (value, std).
    With `bank_height_m` h the lateral state's vy is v_rel - h p (docs/dual-ukf.md §12) and the
    estimate's vy is v_rel = vy + h p, its variance (T P T^T)_00 for T = I + h e_vy e_p^T:
    P_00 + h P_30 + (P_03 + h P_33) h, the only entries T changes that are reported."""
    xl, xa = long_x.tolist(), lat_x.tolist()
    dl, da = long_P.diagonal().tolist(), lat_P.diagonal().tolist()
    if bank_height_m:
        h = bank_height_m
        xa[0] = xa[0] + h * xa[3]
        da[0] = (da[0] + h * lat_P.item(3, 0)) + (lat_P.item(0, 3) + h * da[3]) * h
    sqrt, nan = math.sqrt, math.nan  # np.sqrt of each, without a numpy call: NaN below zero
    sl = [sqrt(v) if v >= 0.0 else nan for v in dl]
    sa = [sqrt(v) if v >= 0.0 else nan for v in da]
    if len(xl) == 4:
        xl.append(0.0)
        sl.append(0.0)
    if lumped:
        xa, sa = xa + [0.0, 0.0], sa + [0.0, 0.0]
        bankroll_var = da[2]
    else:
        bankroll_var = da[2] + da[4] + 2.0 * lat_P.item(2, 4)
    std = dict(zip(STD_KEYS, sl + [sa[0], sa[1], sa[2], sa[4], sa[5], gyro_bias[1]], strict=True))
    std["bankroll_rad"] = math.sqrt(max(bankroll_var, 0.0))
    nu = (up_long.innovation.tolist() + _NAN2 if up_long else _NAN3)[:3] + (
        up_lat.innovation.tolist() if up_lat else _NAN2
    )
    nu_std = (up_long.innovation_std.tolist() + _NAN2 if up_long else _NAN3)[:3] + (
        up_lat.innovation_std.tolist() if up_lat else _NAN2
    )
    vx, vy = xl[0], xa[0]
    return RoadStateEstimate(
        time_s=time_s,
        vx_mps=vx,
        vx_rate_mps2=xl[1],
        vy_mps=vy,
        yaw_rate_radps=xa[1],
        sideslip_rad=sideslip_rad(vx_mps=vx, vy_mps=vy),
        grade_rad=xl[2],
        grade_rate_radps=xl[3],
        bank_rad=xa[2],
        roll_rad=xa[4],
        roll_rate_radps=xa[5],
        ax_bias_mps2=xl[4],
        yaw_rate_bias_radps=gyro_bias[0],
        std=std,
        valid=valid,
        reinitialised=reinitialised,
        skipped=tuple(dict.fromkeys(skipped)) if skipped else (),
        innovation=dict(zip(MEASUREMENT_KEYS, nu, strict=True)),
        innovation_std=dict(zip(MEASUREMENT_KEYS, nu_std, strict=True)),
        gated=gated,
    )
