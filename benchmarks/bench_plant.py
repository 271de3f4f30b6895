"""Plant benchmark: real-time factor of the full plant vs bare `mj_step` on the same model.

`bench_plant()` drives the built-in `banked-curve` road (2.6 km, R = 1000 m, bank -6 deg) for
2 km at 100 km/h with the tire model, powertrain and sensors (the runner's 100 Hz control and
sensor rate, a truth-fed path follower), timing only the plant's own calls (`step`, `sense`,
`truth`). Then it times bare `mj_step` on a copy of the same model and state. Both rates are
simulated seconds per wall second on one core; `*_cpu` variants use process CPU time, which is
less disturbed by other processes on a shared machine.
"""

from __future__ import annotations

import json
import sys
import time

import mujoco
import numpy as np

from models.params import load_vehicle
from vehicle.plant import InitialState, Plant
from vehicle.sensors import SensorConfig
from vehicle.validation_driver import ValidationDriver, straight_offset_path
from world.road_file import load_road

CONTROL_DT_S = 0.01


def bench_plant(
    *, distance_m: float = 2000.0, speed_kph: float = 100.0, physics_step_s: float = 0.002
) -> dict:
    """Run the benchmark; returns a flat dict with at least `plant_rtf` and `bare_step_rtf`."""
    params = load_vehicle("sedan")
    road = load_road("banked-curve")
    v = speed_kph / 3.6
    lane = road.lane_center_t_m(0) if hasattr(road, "lane_center_t_m") else 0.0
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=10.0, lateral_offset_m=lane, speed_mps=v),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
        physics_step_s=physics_step_s,
    )
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(lane), speed_mps=v, dt_s=CONTROL_DT_S
    )
    n = plant.steps_for_period(CONTROL_DT_S)
    wall = cpu = 0.0
    ticks = round(distance_m / v / CONTROL_DT_S)
    truth = plant.truth()
    for _ in range(ticks):
        command = driver.command(truth)
        w0, c0 = time.perf_counter(), time.process_time()
        plant.step(command, n_steps=n)
        plant.sense()
        truth = plant.truth()
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
    simulated = plant.time_s
    # Bare mj_step from the final state; restored every 0.5 s so the car stays on the road
    # (without tire forces it slides straight off the curve).
    data = mujoco.MjData(plant.model)
    bare_steps, chunk = 5000, 250
    bare_wall = bare_cpu = 0.0
    for _ in range(bare_steps // chunk):
        mujoco.mj_copyData(data, plant.model, plant.data)
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(chunk):
            mujoco.mj_step(plant.model, data)
        bare_wall += time.perf_counter() - w0
        bare_cpu += time.process_time() - c0
    bare_sim = bare_steps * plant.physics_step_s
    return {
        "plant_rtf": simulated / wall,
        "bare_step_rtf": bare_sim / bare_wall,
        "plant_rtf_cpu": simulated / cpu,
        "bare_step_rtf_cpu": bare_sim / bare_cpu,
        "plant_us_per_step": 1e6 * wall / (simulated / plant.physics_step_s),
        "bare_us_per_step": 1e6 * bare_wall / bare_steps,
        "physics_step_s": plant.physics_step_s,
        "simulated_s": simulated,
        "distance_m": truth.station_m - 10.0,
        "final_speed_kph": truth.speed_mps * 3.6,
        "road_pieces": plant.surface.piece_count if plant.surface is not None else 0,
    }


if __name__ == "__main__":
    result = bench_plant()
    print(json.dumps(result, indent=1))
    if len(sys.argv) > 2 and sys.argv[1] == "--json":
        with open(sys.argv[2], "w") as handle:
            json.dump(result, handle, indent=1)
