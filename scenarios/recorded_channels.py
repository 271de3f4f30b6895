"""What one recorded row holds: ground truth, sensors, commands and estimate/truth pairs.

Channel names carry display units (deg, kph) because they feed plots and metrics directly; the
values are converted here, at the edge.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import as_floats

DEG = 180.0 / math.pi
KPH_PER_MPS = 3.6


def record_row(
    *,
    trace: Trace,
    truth,
    sample,
    estimate,
    command,
    accel_cmd_mps2: float,
    lateral_details: dict[str, float],
    lane,
    pose,
    steering_ratio: float,
) -> None:
    trace.begin_row(truth.time_s)
    station = truth.station_m
    heading_error = truth.heading_error_rad - lane.heading_at(station)  # to the lane's centre
    offset = truth.lateral_offset_m - lane.centre_at(station)
    s = trace.scalar
    s("truth/station_m", station)
    s("truth/lateral_offset_m", offset)
    s("truth/heading_error_deg", heading_error * DEG)
    s("truth/x_m", truth.x_m)
    s("truth/y_m", truth.y_m)
    s("truth/z_m", truth.z_m)
    s("truth/speed_kph", truth.speed_mps * KPH_PER_MPS)
    s("truth/ax_mps2", truth.ax_mps2)
    s("truth/ay_mps2", truth.ay_mps2)
    s("truth/road_wheel_angle_deg", truth.road_wheel_angle_rad * DEG)
    s("truth/steering_wheel_deg", truth.road_wheel_angle_rad * steering_ratio * DEG)
    s("truth/engine_speed_rpm", truth.engine_speed_radps * 60.0 / (2.0 * math.pi))
    s("truth/gear", truth.gear)
    s("truth/fuel_rate_gps", truth.fuel_rate_gps)
    loads = as_floats(truth.wheel_normal_load_n)
    names = (
        _LOAD_NAMES if len(loads) == 4 else [f"truth/normal_load_{i}_n" for i in range(len(loads))]
    )
    for name, load in zip(names, loads, strict=True):
        s(name, load)
    if sample is not None:
        ax, ay = as_floats(sample.specific_force_mps2)[:2]
        s("sensors/ax_mps2", ax)
        s("sensors/ay_mps2", ay)
        s("sensors/yaw_rate_degps", sample.yaw_rate_radps * DEG)
        s("sensors/steering_wheel_deg", sample.steering_wheel_angle_rad * DEG)
        s("sensors/engine_torque_nm", sample.engine_torque_nm)
        s("sensors/brake_pressure_bar", sample.brake_pressure_bar)
        s("sensors/wheel_speed_mean_kph", _nanmean(sample.wheel_speed_mps) * KPH_PER_MPS)
    if command is not None:
        s("commands/steering_wheel_deg", command.road_wheel_angle_rad * steering_ratio * DEG)
        s("commands/throttle", command.throttle)
        s("commands/brake_pressure_bar", command.brake_pressure_bar)
    s("commands/acceleration_mps2", accel_cmd_mps2)
    for key, value in lateral_details.items():
        s(_CONTROL_NAMES.get(key) or _control_name(key), value)
    _record_pairs(trace, truth, estimate)
    if pose is not None:
        trace.vector("pose/body", np.concatenate([pose.body_position_m, pose.body_quat_wxyz]))
        trace.vector(
            "pose/wheels",
            np.concatenate([np.ravel(pose.wheel_positions_m), np.ravel(pose.wheel_quats_wxyz)]),
        )


def _record_pairs(trace: Trace, truth, estimate) -> None:
    """Every quantity the stack estimates, beside its truth (always logged, NaN if no estimate)."""
    truth_values = {
        "grade_deg": truth.road_grade_rad * DEG,
        "bank_deg": truth.road_bank_rad * DEG,
        "roll_deg": truth.roll_rad * DEG,
        "bank_plus_roll_deg": (truth.road_bank_rad + truth.roll_rad) * DEG,
        "vx_mps": truth.vx_mps,
        "vy_mps": truth.vy_mps,
        "yaw_rate_degps": truth.yaw_rate_radps * DEG,
        "sideslip_deg": truth.sideslip_rad * DEG,
    }
    if estimate is None or not hasattr(estimate, "grade_rad"):
        for name, value in truth_values.items():
            trace.scalar(f"truth/{name}", value)
        return
    estimates = {
        "grade_deg": estimate.grade_rad * DEG,
        "bank_deg": estimate.bank_rad * DEG,
        "roll_deg": estimate.roll_rad * DEG,
        "bank_plus_roll_deg": (estimate.bank_rad + estimate.roll_rad) * DEG,
        "vx_mps": estimate.vx_mps,
        "vy_mps": estimate.vy_mps,
        "yaw_rate_degps": estimate.yaw_rate_radps * DEG,
        "sideslip_deg": estimate.sideslip_rad * DEG,
    }
    stds = _estimate_stds(estimate)
    for name, value in truth_values.items():
        trace.pair(name, estimate=estimates[name], truth=value, std=stds.get(name, np.nan))
    innovation_std = getattr(estimate, "innovation_std", {})
    for key, value in getattr(estimate, "innovation", {}).items():
        names, scale = _INNOVATION_NAMES.get(key) or _innovation_names(key)
        std = innovation_std.get(key, np.nan)
        trace.scalar(names[0], scale * value)
        trace.scalar(names[1], 3.0 * scale * std)
        trace.scalar(names[2], -3.0 * scale * std)


# Innovation keys of estimation.estimate_builder.MEASUREMENT_KEYS -> channel name with its unit,
# and the factor from the filter's SI value (yaw rates are shown in deg/s).
INNOVATION_CHANNELS = {
    "vx_wheel": ("vx_wheel_mps", 1.0),
    "ax": ("ax_mps2", 1.0),
    "force_model": ("force_model_mps2", 1.0),
    "ay": ("ay_mps2", 1.0),
    "yaw_rate": ("yaw_rate_degps", DEG),
    "yaw_rate_wheels": ("yaw_rate_wheels_degps", DEG),
}


_LOAD_NAMES = tuple(f"truth/normal_load_{i}_n" for i in range(4))
_CONTROL_NAMES: dict[str, str] = {}  # controller detail key -> channel name, made once
_INNOVATION_NAMES: dict[str, tuple[tuple[str, str, str], float]] = {}


def _control_name(key: str) -> str:
    name = _CONTROL_NAMES[key] = f"control/{key}"
    return name


def _innovation_names(key: str) -> tuple[tuple[str, str, str], float]:
    """The value and +-3 sigma channel names of an innovation key, and its display factor."""
    name, scale = INNOVATION_CHANNELS.get(key, (key, 1.0))
    entry = _INNOVATION_NAMES[key] = (
        (f"innovations/{name}/value", f"innovations/{name}/plus_3sigma",
         f"innovations/{name}/minus_3sigma"),
        scale,
    )  # fmt: skip
    return entry


def _nanmean(values) -> float:
    """`np.nanmean` of a few values (the four wheel speeds) in plain floats: the same sum in
    the same order, NaN (without numpy's warning) when all are NaN."""
    total, count = 0.0, 0
    for v in as_floats(values):
        if v == v:
            total += v
            count += 1
    return total / count if count else math.nan


def _estimate_stds(estimate) -> dict[str, float]:
    """1-sigma of each recorded estimate from the filter's covariance (`estimate.std`, in SI),
    in the channel's display unit. Side-slip beta = atan(vy / vx) (eq. 2.37) takes the
    first-order propagation of the vx and vy sigmas (their cross-covariance is not exported)."""
    std = getattr(estimate, "std", {}) or {}
    nan = math.nan
    out = {
        "grade_deg": std.get("grade_rad", nan) * DEG,
        "bank_deg": std.get("bank_rad", nan) * DEG,
        "roll_deg": std.get("roll_rad", nan) * DEG,
        "bank_plus_roll_deg": std.get("bankroll_rad", nan) * DEG,
        "vx_mps": std.get("vx_mps", nan),
        "vy_mps": std.get("vy_mps", nan),
        "yaw_rate_degps": std.get("yaw_rate_radps", nan) * DEG,
    }
    vx, vy = estimate.vx_mps, estimate.vy_mps
    speed2 = vx * vx + vy * vy
    if speed2 > 1e-6:
        s_vx, s_vy = std.get("vx_mps", nan), std.get("vy_mps", nan)
        out["sideslip_deg"] = DEG * math.hypot(vy * s_vx, vx * s_vy) / speed2
    return out
