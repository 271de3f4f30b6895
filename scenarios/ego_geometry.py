"""The ego's visible geometry, read from the compiled MuJoCo model, for the 3D recording.

`ego_geometry(plant)` lists the geoms MuJoCo's own viewer draws by default (groups 0-2, not
fully transparent) on the bodies the run records poses of (`pose/body`: the free-joint chassis,
`pose/wheels`: the wheel bodies in `bus.WHEEL_ORDER`), each in its body's frame with its
type, size and colour (the material's colour where the geom has a material). The recording
attaches them under one entity per body and moves the bodies with their recorded world poses,
so the drawn car is the simulated one: the body rolls and pitches on its suspension, the wheels
spin and steer. Visible geoms on bodies without a recorded pose (an upright, say) are listed in
`unposed` so that the recording can announce them instead of dropping them silently.

`rest_poses` holds every posed body's pose in the chassis frame with all joints at their
reference (the static ride height of `models/sedan_mjcf.py`); traffic vehicles, which have no
MuJoCo bodies, are drawn with these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

VISIBLE_GROUPS = (0, 1, 2)  # MuJoCo's viewer shows geom groups 0-2 by default
_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
}


@dataclass(frozen=True, slots=True)
class VisualGeom:
    """One visible geom in its body's frame (MuJoCo `geom_size` conventions: half sizes)."""

    name: str
    body: str
    kind: str  # box | cylinder | sphere | ellipsoid | capsule
    size: tuple[float, float, float]
    position_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    rgba: tuple[int, int, int, int]  # 0-255


@dataclass(frozen=True, slots=True)
class EgoGeometry:
    """The ego's posed bodies (chassis first, then the wheels), their visible geoms, and each
    body's rest pose in the chassis frame (position, quaternion w-x-y-z)."""

    bodies: tuple[str, ...]
    geoms: tuple[VisualGeom, ...]
    rest_poses: dict[str, tuple[np.ndarray, np.ndarray]]
    unposed: tuple[str, ...] = ()


def _rgba(model: mujoco.MjModel, geom: int) -> tuple[int, int, int, int]:
    mat = int(model.geom_matid[geom])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom]
    return tuple(int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba)  # type: ignore[return-value]


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int, fallback: str) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"{fallback}_{index}"


def ego_geometry(plant) -> EgoGeometry:
    """The visible geometry of the plant's compiled model (`plant.model`, `plant.index`)."""
    model = plant.model
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    chassis = int(model.jnt_bodyid[free[0]])
    body_ids = [chassis, *(int(b) for b in plant.index.wheel_bodies)]
    names = [_name(model, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in body_ids]
    # Bodies of the car: the chassis' subtree (other vehicles or the road are not the ego).
    in_car = {b for b in range(model.nbody) if _root_of(model, b, chassis)}
    geoms, unposed = [], []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        rgba = _rgba(model, g)
        if body not in in_car or int(model.geom_group[g]) not in VISIBLE_GROUPS or rgba[3] == 0:
            continue
        name = _name(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom")
        kind = _KINDS.get(int(model.geom_type[g]))
        if body not in body_ids or kind is None:
            unposed.append(name)
            continue
        geoms.append(
            VisualGeom(
                name=name,
                body=names[body_ids.index(body)],
                kind=kind,
                size=tuple(float(v) for v in model.geom_size[g]),  # type: ignore[arg-type]
                position_m=tuple(float(v) for v in model.geom_pos[g]),  # type: ignore[arg-type]
                quat_wxyz=tuple(float(v) for v in model.geom_quat[g]),  # type: ignore[arg-type]
                rgba=rgba,
            )
        )
    return EgoGeometry(
        bodies=tuple(names),
        geoms=tuple(geoms),
        rest_poses=_rest_poses(model, body_ids, names),
        unposed=tuple(unposed),
    )


def _root_of(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def _rest_poses(model, body_ids: list[int], names: list[str]) -> dict:
    """Body poses relative to the chassis with every joint at qpos0 (`mj_kinematics`)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    chassis_rot = data.xmat[body_ids[0]].reshape(3, 3)
    chassis_pos = data.xpos[body_ids[0]]
    inverse = np.zeros(4)
    mujoco.mju_negQuat(inverse, data.xquat[body_ids[0]])
    poses = {}
    for b, name in zip(body_ids, names, strict=True):
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, inverse, data.xquat[b])
        poses[name] = (chassis_rot.T @ (data.xpos[b] - chassis_pos), quat)
    return poses


def rotation(quat_wxyz) -> np.ndarray:
    """3x3 rotation matrix of a w-x-y-z quaternion."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    return mat.reshape(3, 3)


def lowest_point_m(geom: VisualGeom, body_position_m, body_quat_wxyz, normal) -> np.ndarray:
    """The geom's point furthest along -`normal` (unit), in world coordinates, with its body at
    the given world pose: for a wheel and the road normal, the point that touches the road."""
    body_rot = rotation(body_quat_wxyz)
    centre = np.asarray(body_position_m) + body_rot @ np.asarray(geom.position_m)
    rot = body_rot @ rotation(geom.quat_wxyz)
    n = np.asarray(normal, dtype=float)
    local = rot.T @ n  # the normal in the geom's frame
    sx, sy, sz = geom.size
    if geom.kind == "box":
        offset = -np.sign(local) * np.array([sx, sy, sz])
    elif geom.kind in ("cylinder", "capsule"):
        radial = np.array([local[0], local[1], 0.0])
        norm = float(np.linalg.norm(radial))
        offset = -sx * radial / norm if norm > 1e-12 else np.zeros(3)
        offset[2] = -math.copysign(sy, local[2]) if abs(local[2]) > 1e-12 else 0.0
        if geom.kind == "capsule":
            offset = np.array([0.0, 0.0, offset[2]]) - sx * local
    else:
        half = np.array([sx, sx, sx]) if geom.kind == "sphere" else np.array([sx, sy, sz])
        scaled = half * local
        offset = -half * scaled / max(float(np.linalg.norm(scaled)), 1e-12)
    return centre + rot @ offset
