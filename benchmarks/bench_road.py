"""Road benchmark: surface build time for a 5 km route and bare mj_step cost with/without road.

Run: `.venv/bin/python benchmarks/bench_road.py`. The route is the first 5 km of the built-in
`public-road` (curves, clothoids, bank transitions, grades). The stepped body is a free sphere
(r = 0.3 m) resting on the road at s = 100 m; "no road" is the same sphere on a plane.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np
from dm_control import mjcf

from mjdrive.vehicle.surface_probe import measure_surface_error
from mjdrive.world.road_file import load_road
from mjdrive.world.surface import add_road_surface


def _step_us(model: mujoco.MjModel, pos: np.ndarray, steps: int = 1000, blocks: int = 5) -> float:
    """Best of `blocks` timings of `steps` mj_step calls (the machine is shared)."""
    data = mujoco.MjData(model)
    data.qpos[:3] = pos
    for _ in range(300):
        mujoco.mj_step(model, data)
    best = math.inf
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = min(best, (time.perf_counter() - t0) / steps * 1e6)
    return best


def _sphere(root: mjcf.RootElement) -> None:
    body = root.worldbody.add("body", name="ball")
    body.add("freejoint")
    body.add("geom", type="sphere", size=[0.3], mass=20.0)


def bench_road(length_m: float = 5000.0) -> dict:
    """Flat numeric results (seconds, microseconds, metres, degrees). Wall times on a shared
    machine are noisy; the *_cpu_s keys are this process's CPU time."""
    road = load_road("public-road")
    root = mjcf.RootElement()
    t0, c0 = time.perf_counter(), time.process_time()
    info = add_road_surface(root, road, s_range=(0.0, length_m))
    c1 = time.process_time()
    _sphere(root)
    physics = mjcf.Physics.from_mjcf_model(root)
    build_s, build_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    compile_cpu_s = time.process_time() - c1
    model = physics.model.ptr
    p = road.point(100.0, 0.0)
    with_road = _step_us(model, np.array([p.x_m, p.y_m, p.z_m + 0.3]))
    lo, hi = road.drivable_t_m
    err = measure_surface_error(
        model,
        mujoco.MjData(model),
        road,
        s_m=np.arange(0.37, length_m, 2.1),
        t_m=np.linspace(lo + 0.05, hi - 0.05, 7) + 0.0123,
    )
    flat = mjcf.RootElement()
    flat.worldbody.add("geom", type="plane", size=[0, 0, 1])
    _sphere(flat)
    no_road = _step_us(mjcf.Physics.from_mjcf_model(flat).model.ptr, np.array([0, 0, 0.3]))
    return {
        "road_build_s_5km": build_s,
        "road_build_cpu_s_5km": build_cpu_s,
        "road_compile_cpu_s_5km": compile_cpu_s,
        "road_tessellate_and_mjcf_s_5km": info.build_time_s,
        "road_piece_count_5km": float(info.piece_count),
        "road_build_height_error_m": info.max_height_error_m,
        "road_build_normal_error_deg": math.degrees(info.max_normal_error_rad),
        "road_raycast_height_error_m": err.max_height_error_m,
        "road_raycast_normal_error_deg": math.degrees(err.max_normal_error_rad),
        "road_raycast_missed": float(err.missed_count),
        "mj_step_us_no_road": no_road,
        "mj_step_us_with_road": with_road,
    }


if __name__ == "__main__":
    for key, value in bench_road().items():
        print(f"{key:36s} {value:.6g}")
