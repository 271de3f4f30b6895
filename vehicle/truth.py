"""Ground truth: the plant's exact state, for scoring and plots only (never for estimators).

`GroundTruth` and `VehiclePose` live here, outside `vehicle.bus`, so that the truth boundary is a
type boundary: `estimation/` and `control/` may not import this module (tests/test_boundaries.py).
Signs follow docs/conventions.md: ISO axes, body roll relative to the road plane (right side
down positive), public road bank and grade signs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """Exact vehicle state at `time_s`.

    Position is the vehicle reference point (on the road under the static total-vehicle CG).
    vx, vy, ax, ay are kinematic, in the road-plane frame aligned with the vehicle heading
    (the thesis's frame f); yaw rate is about the road normal.
    """

    time_s: float
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    speed_mps: float
    yaw_rate_radps: float
    sideslip_rad: float
    ax_mps2: float
    ay_mps2: float
    roll_rad: float
    roll_rate_radps: float
    road_bank_rad: float
    road_grade_rad: float
    station_m: float
    lateral_offset_m: float
    heading_error_rad: float
    road_wheel_angle_rad: float
    engine_speed_radps: float
    gear: int
    fuel_rate_gps: float
    wheel_normal_load_n: np.ndarray


@dataclass(frozen=True, slots=True)
class VehiclePose:
    """Poses for rendering: body and wheels, world frame, quaternions w-x-y-z."""

    time_s: float
    body_position_m: np.ndarray  # (3,)
    body_quat_wxyz: np.ndarray  # (4,)
    wheel_positions_m: np.ndarray  # (4, 3) in bus.WHEEL_ORDER
    wheel_quats_wxyz: np.ndarray  # (4, 4)


@dataclass(frozen=True, slots=True)
class RoadFrame:
    """The road surface under a point: position, unit axes (tangent, left, normal) and angles."""

    station_m: float
    offset_m: float
    position_m: np.ndarray
    tangent: np.ndarray
    left: np.ndarray
    normal: np.ndarray
    heading_rad: float
    bank_rad: float
    grade_rad: float


def road_rotation(*, heading_rad: float, grade_rad: float, bank_rad: float) -> np.ndarray:
    """3-2-1 rotation (yaw, ISO pitch = -grade, roll = bank) whose columns are the road axes."""
    cy, sy = math.cos(heading_rad), math.sin(heading_rad)
    cp, sp = math.cos(-grade_rad), math.sin(-grade_rad)
    cr, sr = math.cos(bank_rad), math.sin(bank_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def road_frame(road, *, station_m: float, offset_m: float) -> RoadFrame:
    """Evaluate the road (world.road.Road) at (s, t)."""
    p = road.point(station_m, offset_m)
    heading = float(p.heading_rad)
    bank = float(p.bank_rad)
    lateral = getattr(road, "lateral", None)
    if lateral is not None:  # the local bank of the cross-section (crossfall, shape)
        bank += lateral.bank_offset(station_m, offset_m)
    grade = float(p.grade_rad)
    rot = road_rotation(heading_rad=heading, grade_rad=grade, bank_rad=bank)
    return RoadFrame(
        station_m=station_m,
        offset_m=offset_m,
        position_m=np.array([float(p.x_m), float(p.y_m), float(p.z_m)]),
        tangent=rot[:, 0],
        left=rot[:, 1],
        normal=rot[:, 2],
        heading_rad=heading,
        bank_rad=bank,
        grade_rad=grade,
    )


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def road_frame_fast(road, *, station_m: float, offset_m: float) -> RoadFrame:
    """`road_frame` from the road's scalar evaluators (plan-view pose, elevation and
    superelevation value/slope): the same 3-2-1 frame without the vectorised `Road.point`,
    for per-tick truth. Falls back to `road_frame` for roads without them."""
    pv = getattr(road, "plan_view", None)
    if pv is None or not hasattr(pv, "pose") or not hasattr(road, "elevation"):
        return road_frame(road, station_m=station_m, offset_m=offset_m)
    x, y, heading, _ = pv.pose(station_m)
    z, dz = road.elevation.value_and_slope(station_m)
    bank, _ = road.superelevation.value_and_slope(station_m)
    grade = math.atan(dz)
    lever = offset_m
    lateral = getattr(road, "lateral", None)
    if lateral is not None:  # the surface under the car: its position and its local bank
        p = road.point(station_m, offset_m)
        bank += lateral.bank_offset(station_m, offset_m)
        x, y, z, lever = float(p.x_m), float(p.y_m), float(p.z_m), 0.0
    ch, sh = math.cos(heading), math.sin(heading)
    cg, sg = math.cos(grade), math.sin(grade)
    cb, sb = math.cos(bank), math.sin(bank)
    a = -sg * sb
    left = np.array([a * ch - cb * sh, a * sh + cb * ch, cg * sb])
    return RoadFrame(
        station_m=station_m,
        offset_m=offset_m,
        position_m=np.array([x, y, z]) + lever * left,
        tangent=np.array([ch * cg, sh * cg, sg]),
        left=left,
        normal=np.array([sh * sb - sg * cb * ch, -sg * cb * sh - ch * sb, cg * cb]),
        heading_rad=heading,
        bank_rad=bank,
        grade_rad=grade,
    )
