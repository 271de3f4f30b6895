"""The thesis's gain-scheduled car-following model (eq. 4.9-4.14) and its front-vehicle form with
driver aggressivity factors (eq. 4.15-4.21).

    a_des = k_d(v, d_e) AF_dis d_e + k_v(v, v_rel) AF_vel v_rel + k_a a_lead       (4.21)
    d_e = gap - (d0 + tau_h v),  v_rel = v_lead - v                                (4.16-4.18)
    k_d = w_d(d_e) [a_d1 atan(b_d1 (v - b_d2)) + a_d2 atan(b_d3 v) + k_d0]         (4.13)
    k_v = w_v(v_rel) [a_v1 atan(b_v1 (v - b_v2)) + k_v0]                           (4.14)

Corrections and choices (see docs/car-following.md): k_d0 is an additive offset (the extraction
puts it inside the second arctan; (4.14) and Fig. 4.4 make the offset reading the consistent
one); the "negative weightings" w are > 1 when d_e < 0 or v_rel < 0 (urgent deceleration). The
schedule constants are not printed in the thesis; the defaults here are chosen so k_d spans
0.19-0.335 1/s^2 and k_v 0.29-0.32 1/s over 0-200 km/h, the axis ranges of Fig. 4.4. All speeds in
m/s. Every function is vectorised over numpy arrays (the UKF evaluates it on sigma points).

It lives in `models/` because both sides use it: the true front driver in
`world.car_following_laws` and the estimator/predictor in `estimation/` (re-exported there as
`estimation.car_following`), just as the vehicle parameters serve the plant and the estimators.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ArrayLike = float | np.ndarray


@dataclass(frozen=True, slots=True)
class CarFollowingParams:
    """Base-driver ("average driver", AF = 1) parameters of eq. 4.9-4.14, SI units."""

    standstill_gap_m: float = 4.0  # d0
    time_headway_s: float = 1.4  # tau_h (thesis drivers: 1.09 s, 1.83 s, sec. 6.2)
    accel_gain: float = 0.2  # k_a, constant and "non-dominant"
    # k_d schedule, eq. 4.13 (1/s^2; beta_d1, beta_d3 in s/m; beta_d2 in m/s)
    alpha_d1: float = -0.08
    beta_d1: float = 0.2
    beta_d2: float = 12.0
    alpha_d2: float = 0.14
    beta_d3: float = 0.4
    k_d0: float = 0.10
    # k_v schedule, eq. 4.14 (1/s; beta_v1 in s/m; beta_v2 in m/s)
    alpha_v1: float = 0.01
    beta_v1: float = 0.2
    beta_v2: float = 15.0
    k_v0: float = 0.305
    # negative weightings (urgent deceleration), eq. 4.13-4.14
    distance_negative_weight: float = 1.5
    velocity_negative_weight: float = 1.5
    # free road (no vehicle ahead): speed tracking a = k_v * (v_set - v)
    set_speed_mps: float = 33.0

    def __post_init__(self) -> None:
        for name in ("time_headway_s", "distance_negative_weight", "velocity_negative_weight"):
            if not getattr(self, name) > 0.0:
                raise ValueError(
                    f"CarFollowingParams.{name} must be > 0, got {getattr(self, name)}"
                )
        if self.standstill_gap_m < 0.0:
            raise ValueError(
                f"CarFollowingParams.standstill_gap_m must be >= 0, got {self.standstill_gap_m}"
            )


def distance_gain_base(params: CarFollowingParams, speed_mps: ArrayLike) -> np.ndarray:
    """Unweighted speed schedule of k_d, eq. 4.13 (1/s^2)."""
    p = params
    v = np.asarray(speed_mps, dtype=float)
    return (
        p.alpha_d1 * np.arctan(p.beta_d1 * (v - p.beta_d2))
        + p.alpha_d2 * np.arctan(p.beta_d3 * v)
        + p.k_d0
    )


def velocity_gain_base(params: CarFollowingParams, speed_mps: ArrayLike) -> np.ndarray:
    """Unweighted speed schedule of k_v, eq. 4.14 (1/s)."""
    p = params
    v = np.asarray(speed_mps, dtype=float)
    return p.alpha_v1 * np.arctan(p.beta_v1 * (v - p.beta_v2)) + p.k_v0


def distance_gain(
    params: CarFollowingParams, *, speed_mps: ArrayLike, distance_error_m: ArrayLike
) -> np.ndarray:
    """k_d of eq. 4.13/4.19 including the negative weighting for d_e < 0."""
    w = np.where(np.asarray(distance_error_m) < 0.0, params.distance_negative_weight, 1.0)
    return w * distance_gain_base(params, speed_mps)


def velocity_gain(
    params: CarFollowingParams, *, speed_mps: ArrayLike, relative_speed_mps: ArrayLike
) -> np.ndarray:
    """k_v of eq. 4.14/4.20 including the negative weighting for v_rel < 0."""
    w = np.where(np.asarray(relative_speed_mps) < 0.0, params.velocity_negative_weight, 1.0)
    return w * velocity_gain_base(params, speed_mps)


def distance_error(params: CarFollowingParams, *, gap_m: ArrayLike, speed_mps: ArrayLike):
    """d_e = d_rel - (d0 + tau_h v), eq. 4.16 and 4.18."""
    return np.asarray(gap_m) - (
        params.standstill_gap_m + params.time_headway_s * np.asarray(speed_mps)
    )


def desired_acceleration(
    params: CarFollowingParams,
    *,
    speed_mps: ArrayLike,
    gap_m: ArrayLike,
    relative_speed_mps: ArrayLike,
    lead_accel_mps2: ArrayLike,
    af_dis: ArrayLike = 1.0,
    af_vel: ArrayLike = 1.0,
) -> np.ndarray:
    """Desired acceleration of the follower, eq. 4.21 (eq. 4.9 with AF = 1).

    `speed_mps` is the follower's speed, `gap_m` the bumper-to-bumper gap to its leader,
    `relative_speed_mps` = leader speed - follower speed (eq. 4.17).
    """
    d_e = distance_error(params, gap_m=gap_m, speed_mps=speed_mps)
    v_rel = np.asarray(relative_speed_mps, dtype=float)
    k_d = distance_gain(params, speed_mps=speed_mps, distance_error_m=d_e)
    k_v = velocity_gain(params, speed_mps=speed_mps, relative_speed_mps=v_rel)
    return (
        k_d * af_dis * d_e + k_v * af_vel * v_rel + params.accel_gain * np.asarray(lead_accel_mps2)
    )


def free_road_acceleration(params: CarFollowingParams, *, speed_mps: ArrayLike) -> np.ndarray:
    """No vehicle ahead: track the set speed with the velocity gain (cruise mode)."""
    v = np.asarray(speed_mps, dtype=float)
    return velocity_gain_base(params, v) * (params.set_speed_mps - v)


def desired_acceleration_scalar(
    params: CarFollowingParams,
    *,
    speed_mps: float,
    gap_m: float,
    relative_speed_mps: float,
    lead_accel_mps2: float,
    af_dis: float = 1.0,
    af_vel: float = 1.0,
) -> float:
    """`desired_acceleration` for plain floats (math, no numpy overhead) for per-step loops."""
    p, v = params, speed_mps
    d_e = gap_m - (p.standstill_gap_m + p.time_headway_s * v)
    k_d = (
        p.alpha_d1 * math.atan(p.beta_d1 * (v - p.beta_d2))
        + p.alpha_d2 * math.atan(p.beta_d3 * v)
        + p.k_d0
    )
    k_v = p.alpha_v1 * math.atan(p.beta_v1 * (v - p.beta_v2)) + p.k_v0
    if d_e < 0.0:
        k_d *= p.distance_negative_weight
    if relative_speed_mps < 0.0:
        k_v *= p.velocity_negative_weight
    return k_d * af_dis * d_e + k_v * af_vel * relative_speed_mps + p.accel_gain * lead_accel_mps2


def idm_acceleration(
    *,
    speed_mps: ArrayLike,
    gap_m: ArrayLike,
    relative_speed_mps: ArrayLike,
    accel_max_mps2: ArrayLike,
    comfortable_decel_mps2: ArrayLike,
    desired_speed_mps: ArrayLike,
    min_gap_m: ArrayLike,
    time_headway_s: ArrayLike,
    exponent: float = 4.0,
) -> np.ndarray:
    """Intelligent Driver Model, eq. 4.7-4.8 with the sign corrected (docs/car-following.md):
    d_des = d_min + max(0, tau_h v - v v_rel / (2 sqrt(a b))), v_rel = v_lead - v, and
    a = a_max [1 - (v / v_max)^delta - (d_des / d)^2]. Vectorised over every argument; the
    gap is floored at 0.1 m."""
    v = np.maximum(np.asarray(speed_mps, dtype=float), 0.0)
    a_max = np.asarray(accel_max_mps2, dtype=float)
    root = 2.0 * np.sqrt(a_max * np.asarray(comfortable_decel_mps2, dtype=float))
    dyn = np.asarray(time_headway_s) * v - v * np.asarray(relative_speed_mps) / root
    d_des = np.asarray(min_gap_m) + np.maximum(dyn, 0.0)
    gap = np.maximum(np.asarray(gap_m, dtype=float), 0.1)
    free = 1.0 - (v / np.asarray(desired_speed_mps, dtype=float)) ** exponent
    return a_max * (free - (d_des / gap) ** 2)


def idm_acceleration_scalar(
    *,
    speed_mps: float,
    gap_m: float,
    relative_speed_mps: float,
    accel_max_mps2: float,
    comfortable_decel_mps2: float,
    desired_speed_mps: float,
    min_gap_m: float,
    time_headway_s: float,
    exponent: float = 4.0,
) -> float:
    """`idm_acceleration` for plain floats (math, no numpy overhead) for per-step loops."""
    v = max(speed_mps, 0.0)
    root = 2.0 * math.sqrt(accel_max_mps2 * comfortable_decel_mps2)
    d_des = min_gap_m + max(time_headway_s * v - v * relative_speed_mps / root, 0.0)
    free = 1.0 - (v / desired_speed_mps) ** exponent
    return accel_max_mps2 * (free - (d_des / max(gap_m, 0.1)) ** 2)
