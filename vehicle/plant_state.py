"""Placing and settling the plant on the road, and the physics-step period check."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjdrive.vehicle.truth import road_frame

SETTLE_S = 0.3
LOCK_TORQUE_NM = 1.0e4
STATIC_PENETRATION_M = 2.0e-4  # contact penetration at the static load (CONTACT_SOLREF)


def steps_for_period(*, period_s: float, physics_step_s: float) -> int:
    """Whole number of physics steps in `period_s`; a ValueError if it is not a multiple."""
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period must be a positive number of seconds, got {period_s!r}")
    n = round(period_s / physics_step_s)
    if n < 1 or abs(n * physics_step_s - period_s) > 1e-9 * max(1.0, period_s):
        raise ValueError(
            f"period {period_s} s is not a whole multiple of the physics step {physics_step_s} s"
        )
    return int(n)


def _yaw_about_normal(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def settle_and_place(plant, initial) -> None:
    """Put the car at (station, offset) aligned with the road, settle it, then give it speed.

    The car is placed at its static ride height (the suspension's q = 0 is the static
    equilibrium by construction), aligned with the road tangent and surface normal and turned by
    the heading error; it settles for `SETTLE_S` with its wheels locked; then the body gets the
    initial speed along its heading and the wheels spin at speed / radius.
    """
    m, d, ix = plant.model, plant.data, plant.index
    frame = road_frame(plant.road, station_m=initial.station_m, offset_m=initial.lateral_offset_m)
    rot = np.column_stack([frame.tangent, frame.left, frame.normal]) @ _yaw_about_normal(
        initial.heading_error_rad
    )
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    mujoco.mj_resetData(m, d)
    q0 = ix.root_qpos
    d.qpos[q0 : q0 + 3] = frame.position_m - STATIC_PENETRATION_M * frame.normal
    d.qpos[q0 + 3 : q0 + 7] = quat
    saved_loss = m.dof_frictionloss[ix.spin_dofs].copy()
    m.dof_frictionloss[ix.spin_dofs] = LOCK_TORQUE_NM
    h = plant.physics_step_s
    contacts = plant.contacts
    if contacts is not None:
        contacts.reset(initial.station_m)
    mujoco.mj_forward(m, d)
    plant.normal[:] = frame.normal
    plant.refresh_normals()
    plant.load_n = ix.loads(d)
    plant.tires.slow_update(load_n=plant.load_n, speed_x_mps=np.zeros(4))
    for _ in range(round(SETTLE_S / h)):
        if contacts is not None:
            contacts.place()
        mujoco.mj_step1(m, d)
        kin = ix.corner_kinematics(d, plant.normal)
        force = plant.tires.step(load_n=plant.load_n, slip_mps=kin.slip_mps)
        ix.apply_tire_forces(d, kin, force)
        mujoco.mj_step2(m, d)
        plant.load_n = ix.loads(d)
    plant.refresh_normals()
    m.dof_frictionloss[ix.spin_dofs] = saved_loss
    if initial.speed_mps != 0.0:
        heading = rot[:, 0]
        d.qvel[ix.root_dof : ix.root_dof + 3] = initial.speed_mps * heading
        d.qvel[ix.root_dof + 3 : ix.root_dof + 6] = 0.0
        d.qvel[ix.spin_dofs] = initial.speed_mps / ix.radius_m
        plant.tires.reset()
        plant.tires.slow_update(load_n=plant.load_n, speed_x_mps=np.full(4, initial.speed_mps))
    plant.powertrain.reset(vehicle_speed_mps=max(initial.speed_mps, 0.0), gear=initial.gear)
    if contacts is not None:
        contacts.place()
    mujoco.mj_forward(m, d)
    d.xfrc_applied[:] = 0.0
