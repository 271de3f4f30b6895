"""What one recorded row holds: ground truth, sensors, commands and estimate/truth pairs.

Channel names carry display units (deg, kph) because they feed plots and metrics directly; the
values are converted here, at the edge.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.trace import Trace, pair_channel_names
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
    scalars = trace.scalars  # each group's channels in one call, in the order of _*_NAMES
    scalars(
        _TRUTH_NAMES,
        (
            station,
            offset,
            heading_error * DEG,
            truth.x_m,
            truth.y_m,
            truth.z_m,
            truth.speed_mps * KPH_PER_MPS,
            truth.ax_mps2,
            truth.ay_mps2,
            truth.road_wheel_angle_rad * DEG,
            truth.road_wheel_angle_rad * steering_ratio * DEG,
            truth.engine_speed_radps * 60.0 / (2.0 * math.pi),
            truth.gear,
            truth.fuel_rate_gps,
        ),
    )
    loads = as_floats(truth.wheel_normal_load_n)
    names = (
        _LOAD_NAMES if len(loads) == 4 else [f"truth/normal_load_{i}_n" for i in range(len(loads))]
    )
    scalars(names, loads)
    if sample is not None:
        ax, ay = as_floats(sample.specific_force_mps2)[:2]
        scalars(
            _SENSOR_NAMES,
            (
                ax,
                ay,
                sample.yaw_rate_radps * DEG,
                sample.steering_wheel_angle_rad * DEG,
                sample.engine_torque_nm,
                sample.brake_pressure_bar,
                _nanmean(sample.wheel_speed_mps) * KPH_PER_MPS,
            ),
        )
    if command is not None:
        scalars(
            _COMMAND_NAMES,
            (
                command.road_wheel_angle_rad * steering_ratio * DEG,
                command.throttle,
                command.brake_pressure_bar,
            ),
        )
    trace.scalar("commands/acceleration_mps2", accel_cmd_mps2)
    keys = tuple(lateral_details)
    scalars(_DETAIL_NAMES.get(keys) or _detail_names(keys), lateral_details.values())
    _record_pairs(trace, truth, estimate)
    if pose is not None:
        trace.vector("pose/body", np.concatenate([pose.body_position_m, pose.body_quat_wxyz]))
        trace.vector(
            "pose/wheels",
            np.concatenate([np.ravel(pose.wheel_positions_m), np.ravel(pose.wheel_quats_wxyz)]),
        )


def _record_pairs(trace: Trace, truth, estimate) -> None:
    """Every quantity the stack estimates, beside its truth (always logged, NaN if no estimate)."""
    truth_values = (
        truth.road_grade_rad * DEG,
        truth.road_bank_rad * DEG,
        truth.roll_rad * DEG,
        (truth.road_bank_rad + truth.roll_rad) * DEG,
        truth.vx_mps,
        truth.vy_mps,
        truth.yaw_rate_radps * DEG,
        truth.sideslip_rad * DEG,
    )
    if estimate is None or not hasattr(estimate, "grade_rad"):
        trace.scalars(_TRUTH_PAIR_NAMES, truth_values)
        return
    estimates = (
        estimate.grade_rad * DEG,
        estimate.bank_rad * DEG,
        estimate.roll_rad * DEG,
        (estimate.bank_rad + estimate.roll_rad) * DEG,
        estimate.vx_mps,
        estimate.vy_mps,
        estimate.yaw_rate_radps * DEG,
        estimate.sideslip_rad * DEG,
    )
    # `trace.pair(name, estimate=e, truth=t, std=s)` of each, in order: (e, t, s) per pair
    values = [math.nan] * len(_PAIR_CHANNELS)
    values[0::3], values[1::3], values[2::3] = estimates, truth_values, _estimate_stds(estimate)
    trace.scalars(_PAIR_CHANNELS, values)
    innovation = getattr(estimate, "innovation", {})
    if innovation:
        nan = math.nan
        innovation_std = getattr(estimate, "innovation_std", {})
        keys = tuple(innovation)
        channels = _INNOVATION_ROWS.get(keys) or _innovation_rows(keys)
        values = []
        for (key, scale), value in zip(channels[1], innovation.values(), strict=True):
            std = innovation_std.get(key, nan)
            values += (scale * value, 3.0 * scale * std, -3.0 * scale * std)
        trace.scalars(channels[0], values)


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


_TRUTH_NAMES = tuple(
    f"truth/{name}"
    for name in (
        "station_m", "lateral_offset_m", "heading_error_deg", "x_m", "y_m", "z_m", "speed_kph",
        "ax_mps2", "ay_mps2", "road_wheel_angle_deg", "steering_wheel_deg", "engine_speed_rpm",
        "gear", "fuel_rate_gps",
    )
)  # fmt: skip
_LOAD_NAMES = tuple(f"truth/normal_load_{i}_n" for i in range(4))
_SENSOR_NAMES = tuple(
    f"sensors/{name}"
    for name in (
        "ax_mps2", "ay_mps2", "yaw_rate_degps", "steering_wheel_deg", "engine_torque_nm",
        "brake_pressure_bar", "wheel_speed_mean_kph",
    )
)  # fmt: skip
_COMMAND_NAMES = ("commands/steering_wheel_deg", "commands/throttle", "commands/brake_pressure_bar")
# the estimate/truth pairs: their names, and the flat (estimate, truth, std) channels of each
_PAIR_KEYS = (
    "grade_deg", "bank_deg", "roll_deg", "bank_plus_roll_deg", "vx_mps", "vy_mps",
    "yaw_rate_degps", "sideslip_deg",
)  # fmt: skip
_TRUTH_PAIR_NAMES = tuple(f"truth/{name}" for name in _PAIR_KEYS)
_PAIR_CHANNELS = tuple(channel for name in _PAIR_KEYS for channel in pair_channel_names(name))
_DETAIL_NAMES: dict[tuple[str, ...], tuple[str, ...]] = {}  # controller detail keys -> channels
# innovation keys -> (their value and +-3 sigma channels, flat; (key, display factor) of each)
_INNOVATION_ROWS: dict[tuple[str, ...], tuple[tuple[str, ...], tuple[tuple[str, float], ...]]] = {}
_INNOVATION_NAMES: dict[str, tuple[tuple[str, str, str], float]] = {}


def _detail_names(keys: tuple[str, ...]) -> tuple[str, ...]:
    """The channel names (`control/<key>`) of a controller's detail keys, made once per set."""
    names = _DETAIL_NAMES[keys] = tuple(f"control/{key}" for key in keys)
    return names


def _innovation_rows(
    keys: tuple[str, ...],
) -> tuple[tuple[str, ...], tuple[tuple[str, float], ...]]:
    """The flat channel names and (key, factor) pairs of a set of innovation keys."""
    entries = [_INNOVATION_NAMES.get(key) or _innovation_names(key) for key in keys]
    rows = _INNOVATION_ROWS[keys] = (
        tuple(name for names, _ in entries for name in names),
        tuple((key, scale) for key, (_, scale) in zip(keys, entries, strict=True)),
    )
    return rows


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


def _estimate_stds(estimate) -> tuple[float, ...]:
    """1-sigma of each recorded estimate (in `_PAIR_KEYS` order) from the filter's covariance
    (`estimate.std`, in SI), in the channel's display unit; NaN where the filter gives none.
    Side-slip beta = atan(vy / vx) (eq. 2.37) takes the first-order propagation of the vx and vy
    sigmas (their cross-covariance is not exported)."""
    std = getattr(estimate, "std", {}) or {}
    nan = math.nan
    s_vx, s_vy = std.get("vx_mps", nan), std.get("vy_mps", nan)
    vx, vy = estimate.vx_mps, estimate.vy_mps
    speed2 = vx * vx + vy * vy
    sideslip = DEG * math.hypot(vy * s_vx, vx * s_vy) / speed2 if speed2 > 1e-6 else nan
    return (
        std.get("grade_rad", nan) * DEG,
        std.get("bank_rad", nan) * DEG,
        std.get("roll_rad", nan) * DEG,
        std.get("bankroll_rad", nan) * DEG,
        s_vx,
        s_vy,
        std.get("yaw_rate_radps", nan) * DEG,
        sideslip,
    )
