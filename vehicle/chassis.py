"""Chassis bookkeeping on the compiled MuJoCo model: ids, corner kinematics, tire-force application.

All per-step work is vectorised over the four wheels (contact arrays, `efc_force`, `cvel`,
`xfrc_applied`); nothing here loops over wheels in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mjdrive.models.params import VehicleParams
from mjdrive.models.sedan_mjcf import CORNER_PREFIX
from mjdrive.vehicle.bus import WHEEL_ORDER


@dataclass(frozen=True, slots=True)
class CornerKinematics:
    """Per-wheel tire-model inputs and road-plane force directions."""

    axes: np.ndarray  # (4, 3, 2) wheel heading (col 0) and left (col 1) on the road plane, world
    speed_x_mps: np.ndarray  # (4,) patch-point (carrier) speed along the wheel heading
    slip_mps: np.ndarray  # (2, 4) patch material-point velocity: V_x - omega r, V_y

    @property
    def e_x(self) -> np.ndarray:
        return self.axes[:, :, 0]

    @property
    def e_y(self) -> np.ndarray:
        return self.axes[:, :, 1]


class ChassisIndex:
    """Ids and addresses of the car's bodies, joints and geoms in a compiled model."""

    def __init__(self, model: mujoco.MjModel, params: VehicleParams) -> None:
        def body(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

        def joint(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        prefixes = [CORNER_PREFIX[w] for w in WHEEL_ORDER]
        self.chassis_body = body("chassis")
        self.root_qpos = int(model.jnt_qposadr[joint("root")])
        self.root_dof = int(model.jnt_dofadr[joint("root")])
        self.wheel_bodies = np.array([body(f"wheel_{p}") for p in prefixes])
        self.spin_dofs = np.array([model.jnt_dofadr[joint(f"spin_{p}")] for p in prefixes])
        self.spin_qpos = np.array([model.jnt_qposadr[joint(f"spin_{p}")] for p in prefixes])
        self.susp_dofs = np.array([model.jnt_dofadr[joint(f"susp_{p}")] for p in prefixes])
        self.susp_qpos = np.array([model.jnt_qposadr[joint(f"susp_{p}")] for p in prefixes])
        self.steer_qpos = np.array([model.jnt_qposadr[joint(f"steer_{p}")] for p in prefixes[:2]])
        self.steer_actuators = np.array(
            [
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"steer_{p}")
                for p in prefixes[:2]
            ]
        )
        tire_geoms = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tire_{p}") for p in prefixes
        ]
        if min(tire_geoms) < 0 or self.chassis_body < 0:
            raise ValueError(
                "model lacks the sedan's named bodies/geoms (build it with models.sedan_mjcf)"
            )
        self.tire_geoms = np.array(tire_geoms)
        self.geom_to_wheel = np.full(model.ngeom + 1, -1, dtype=int)
        self.geom_to_wheel[tire_geoms] = np.arange(4)
        self.radius_m = params.tire.radius_m
        self.patch_sites = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"patch_{p}") for p in prefixes]
        )
        first = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"patch_vel_{prefixes[0]}")
        adr = int(model.sensor_adr[first])
        self.velocimeter_slice = slice(adr, adr + 12)
        self._wrench = np.zeros((4, 6))
        self._slip = np.zeros((2, 4))
        self._torque_sign = np.array([1.0, -1.0]) * params.tire.radius_m
        adrs = [int(model.sensor_adr[first + k]) for k in range(4)]
        if adrs != [adr + 3 * k for k in range(4)]:
            raise ValueError("the four patch velocimeters must be consecutive sensors")
        touch = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"load_{prefixes[0]}")
        tadr = int(model.sensor_adr[touch])
        if [int(model.sensor_adr[touch + k]) for k in range(4)] != [tadr + k for k in range(4)]:
            raise ValueError("the four touch (load) sensors must be consecutive sensors")
        self.touch_slice = slice(tadr, tadr + 4)

    def contact_normals(self, data: mujoco.MjData) -> np.ndarray:
        """Load-weighted unit road normal (4, 3) per wheel from the contacts (zero if airborne).

        Call after the constraint solve. The frame normal points from geom1 to geom2; it is
        flipped to point away from the road when the tire is geom1.
        """
        n = data.ncon
        normal = np.zeros((4, 3))
        if n == 0:
            return normal
        con = data.contact
        geom = con.geom[:n]
        w1 = self.geom_to_wheel[geom[:, 0]]
        wheel = np.maximum(w1, self.geom_to_wheel[geom[:, 1]])
        adr = con.efc_address[:n]
        keep = (wheel >= 0) & (adr >= 0)
        force = data.efc_force[adr[keep]]
        nvec = con.frame[:n, :3][keep] * np.where(w1[keep] >= 0, -force, force)[:, None]
        np.add.at(normal, wheel[keep], nvec)
        norm = np.sqrt((normal * normal).sum(axis=1))
        normal /= np.maximum(norm, 1e-9)[:, None]
        return normal

    def loads(self, data: mujoco.MjData) -> np.ndarray:
        """Normal load per wheel (4,) from the touch sensors (valid after `mj_step2`)."""
        return data.sensordata[self.touch_slice].copy()

    def corner_kinematics(self, data: mujoco.MjData, normal: np.ndarray) -> CornerKinematics:
        """Tire inputs and force directions; call after `mj_step1` (sensors are current).

        The patch velocity comes from a velocimeter at the patch point of the non-spinning wheel
        carrier; the wheel's spin adds -omega r along the carrier's x axis. Force directions are
        the carrier's x and y axes projected on the road plane (`normal`, from the contacts).
        """
        vel = data.sensordata[self.velocimeter_slice]
        local = data.site_xmat[self.patch_sites].reshape(4, 3, 3)[:, :, :2]
        n = normal[:, :, None]
        axes = local - n * (local * n).sum(axis=1)[:, None, :]
        slip = self._slip
        slip[0] = vel[0::3]
        slip[0] -= data.qvel[self.spin_dofs] * self.radius_m
        slip[1] = vel[1::3]
        return CornerKinematics(axes=axes, speed_x_mps=vel[0::3].copy(), slip_mps=slip.copy())

    def apply_tire_forces(
        self, data: mujoco.MjData, kin: CornerKinematics, force: np.ndarray
    ) -> None:
        """Write the patch forces (2, 4) and their moments about the wheel centre to `xfrc_applied`.

        The patch lies at -r n from the centre, so the moment is -r n x F = r (fy e_x - fx e_y).
        """
        f = force.T[:, None, :]
        out = self._wrench
        out[:, :3] = (kin.axes * f).sum(axis=2)
        out[:, 3:] = (kin.axes * (f[:, :, ::-1] * self._torque_sign)).sum(axis=2)
        data.xfrc_applied[self.wheel_bodies] = out


def ackermann_angles_rad(
    *, mean_rad: float, wheelbase_m: float, track_m: float
) -> tuple[float, float]:
    """Left and right road-wheel angles for a mean angle (ideal Ackermann geometry).

    The turn centre lies on the rear-axle line at R = L / tan(mean); the inner wheel steers more.
    """
    tan_mean = math.tan(mean_rad)
    half = 0.5 * track_m
    left = math.atan2(wheelbase_m * tan_mean, wheelbase_m - half * tan_mean)
    right = math.atan2(wheelbase_m * tan_mean, wheelbase_m + half * tan_mean)
    return left, right
