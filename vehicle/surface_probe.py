"""Ray-casts a compiled MuJoCo model's road surface against the analytic road it was built from.

A check of the physics model (it needs MuJoCo), so it lives in `vehicle/`, not in `world/`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mjdrive.world.road import Road
from mjdrive.world.surface import SURFACE_GROUP


@dataclass(frozen=True)
class SurfaceError:
    """Ray-cast comparison of the compiled collision surface with the analytic road."""

    sample_count: int
    missed_count: int
    max_height_error_m: float
    max_normal_error_rad: float


def measure_surface_error(
    model: mujoco.MjModel, data: mujoco.MjData, road: Road, *, s_m: np.ndarray, t_m: np.ndarray
) -> SurfaceError:
    """Ray-cast the collision geoms (group 0) down at analytic points P(s, t) for every pair of
    stations `s_m` x offsets `t_m`; report the worst height and normal deviations."""
    mujoco.mj_forward(model, data)
    S, T = np.meshgrid(np.asarray(s_m, float), np.asarray(t_m, float), indexing="ij")
    p = road.point(S.ravel(), T.ravel())
    groups = np.zeros(6, dtype=np.uint8)
    groups[SURFACE_GROUP] = 1
    down = np.array([0.0, 0.0, -1.0])
    gid = np.zeros(1, dtype=np.int32)
    nrm = np.zeros(3)
    dz_max, ang_max, missed = 0.0, 0.0, 0
    for x, y, z, n in zip(p.x_m, p.y_m, p.z_m, p.normal, strict=True):
        start = np.array([x, y, z + 0.5])
        dist = mujoco.mj_ray(model, data, start, down, groups, 1, -1, gid, nrm)
        if dist < 0:
            missed += 1
            continue
        dz_max = max(dz_max, abs(start[2] - dist - z))
        ang_max = max(ang_max, math.acos(min(1.0, abs(float(nrm @ n)))))
    return SurfaceError(
        sample_count=len(p.x_m),
        missed_count=missed,
        max_height_error_m=dz_max,
        max_normal_error_rad=ang_max,
    )
