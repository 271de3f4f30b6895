"""Reading the plant: ground truth, ideal sensor signals and render poses (vectorised, no loops).

The IMU sits at the sprung-mass CG. Its specific force is the kinematic acceleration of that point
minus gravity, in body axes: a_imu = a_o + alpha x r + omega x (omega x r), from the free joint's
`qacc` (the acceleration of the last physics step).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjdrive.models.params import GRAVITY_MPS2
from mjdrive.vehicle.sensors import IdealSignals
from mjdrive.vehicle.truth import GroundTruth, VehiclePose, road_frame_fast, wrap_angle


def body_rotation(plant) -> np.ndarray:
    """Body-to-world rotation from the current free-joint quaternion."""
    q0 = plant.index.root_qpos
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, plant.data.qpos[q0 + 3 : q0 + 7])
    return mat.reshape(3, 3)


def _powertrain_values(plant) -> tuple[float, float, float, int, float]:
    out = plant.last_output
    if out is None:
        return 0.0, 0.0, 0.0, -1, 0.0
    return (
        float(out.engine_speed_radps),
        float(out.turbine_speed_radps),
        float(out.engine_torque_nm),
        int(out.gear),
        float(out.fuel_rate_gps),
    )


def road_wheel_angle_rad(plant) -> float:
    """Mean of the two front steering joint angles."""
    q = plant.data.qpos
    a, b = plant.index.steer_qpos
    return 0.5 * (float(q[a]) + float(q[b]))


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def vehicle_truth(plant, *, s_guess: float | None) -> GroundTruth:
    """Exact state in the road frame under the car (see `GroundTruth`); scalar arithmetic,
    it runs at the 100 Hz bus rate."""
    d, ix = plant.data, plant.index
    q0, v0 = ix.root_qpos, ix.root_dof
    r = body_rotation(plant).tolist()
    bx = (r[0][0], r[1][0], r[2][0])
    by = (r[0][1], r[1][1], r[2][1])
    bz = (r[0][2], r[1][2], r[2][2])
    x, y, z = d.qpos[q0 : q0 + 3].tolist()
    proj = plant.road.project(x, y, s_guess=s_guess)
    frame = road_frame_fast(plant.road, station_m=float(proj.s_m), offset_m=float(proj.t_m))
    n = frame.normal.tolist()
    c = _dot(bx, n)
    ex = [bx[i] - c * n[i] for i in range(3)]
    norm = math.sqrt(_dot(ex, ex))
    ex = [e / norm for e in ex]
    ey = (n[1] * ex[2] - n[2] * ex[1], n[2] * ex[0] - n[0] * ex[2], n[0] * ex[1] - n[1] * ex[0])
    qv = d.qvel[v0 : v0 + 6].tolist()
    vel, w = qv[:3], qv[3:]
    omega = [r[i][0] * w[0] + r[i][1] * w[1] + r[i][2] * w[2] for i in range(3)]
    acc = d.qacc[v0 : v0 + 3].tolist()
    vx, vy = _dot(vel, ex), _dot(vel, ey)
    yaw = math.atan2(bx[1], bx[0])
    engine_speed, _, _, gear, fuel = _powertrain_values(plant)
    return GroundTruth(
        time_s=float(d.time),
        x_m=x,
        y_m=y,
        z_m=z,
        yaw_rad=yaw,
        vx_mps=vx,
        vy_mps=vy,
        speed_mps=math.sqrt(_dot(vel, vel)),
        yaw_rate_radps=_dot(omega, n),
        sideslip_rad=math.atan2(vy, vx) if abs(vx) > 0.1 else 0.0,
        ax_mps2=_dot(acc, ex),
        ay_mps2=_dot(acc, ey),
        roll_rad=math.atan2(_dot(by, n), _dot(bz, n)),
        roll_rate_radps=_dot(omega, ex),
        road_bank_rad=frame.bank_rad,
        road_grade_rad=frame.grade_rad,
        station_m=frame.station_m,
        lateral_offset_m=frame.offset_m,
        heading_error_rad=wrap_angle(yaw - frame.heading_rad),
        road_wheel_angle_rad=road_wheel_angle_rad(plant),
        engine_speed_radps=engine_speed,
        gear=gear,
        fuel_rate_gps=fuel,
        wheel_normal_load_n=d.sensordata[ix.touch_slice].copy(),
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def imu_specific_force(plant) -> np.ndarray:
    """Accelerometer output at the sprung CG, body axes (reads (0, 0, +g) at rest).

    In body axes: f = a_o + alpha x r + omega x (omega x r) - g, with a_o the origin's
    acceleration rotated into the body, omega and alpha the free joint's body-frame rates."""
    d, ix = plant.data, plant.index
    v0 = ix.root_dof
    rot = body_rotation(plant)
    r = plant.imu_offset_m
    omega = d.qvel[v0 + 3 : v0 + 6]
    alpha = d.qacc[v0 + 3 : v0 + 6]
    acc = d.qacc[v0 : v0 + 3].copy()
    acc[2] += GRAVITY_MPS2
    return rot.T @ acc + _cross(alpha, r) + _cross(omega, _cross(omega, r))


def ideal_signals(plant) -> IdealSignals:
    """Noise-free values of every bus channel."""
    d, ix = plant.data, plant.index
    v0 = ix.root_dof
    engine_speed, turbine_speed, engine_torque, gear, _ = _powertrain_values(plant)
    return IdealSignals(
        time_s=float(d.time),
        specific_force_mps2=imu_specific_force(plant),
        yaw_rate_radps=float(d.qvel[v0 + 5]),
        roll_rate_radps=float(d.qvel[v0 + 3]),
        wheel_speed_mps=d.qvel[ix.spin_dofs] * ix.radius_m,
        steering_wheel_angle_rad=road_wheel_angle_rad(plant) * plant.params.steering.ratio,
        engine_speed_radps=engine_speed,
        turbine_speed_radps=turbine_speed,
        engine_torque_nm=engine_torque,
        brake_pressure_bar=float(plant.command.brake_pressure_bar),
        gear=gear,
    )


def vehicle_pose(plant) -> VehiclePose:
    """Body pose from qpos; wheel poses from the last kinematics pass."""
    d, ix = plant.data, plant.index
    q0 = ix.root_qpos
    return VehiclePose(
        time_s=float(d.time),
        body_position_m=d.qpos[q0 : q0 + 3].copy(),
        body_quat_wxyz=d.qpos[q0 + 3 : q0 + 7].copy(),
        wheel_positions_m=d.xpos[ix.wheel_bodies].copy(),
        wheel_quats_wxyz=d.xquat[ix.wheel_bodies].copy(),
    )
