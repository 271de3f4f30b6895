"""Plant benchmark: real-time factor of the full plant vs bare `mj_step` on the same model.

`bench_plant()` drives the built-in `banked-curve` road (2.6 km, R = 1000 m, bank -6 deg) for
2 km at 100 km/h with the tire model, powertrain and sensors at the runner's rates: the plant
steps and the sensors sample at 100 Hz, and a truth-fed path follower reads the ground truth
at 20 Hz (the runner's camera and recording rate, the fastest it reads truth at). Only the
plant's own calls (`step`, `sense`, `truth`) are timed; `*_us_per_step` keys split them.

Bare `mj_step` is timed on copies of the same model and state, `SAMPLES` times along the drive,
interleaved with it, from the state reached there (restored every 0.5 s so the car stays on the
road: without tire forces it slides straight off the curve). So plant and bare rates see the
same road, contacts, cache state and machine load. `bare_step_rtf_end` is the rate from the
final state alone, in a hot loop (the first method). Rates are simulated seconds per wall
second on one core; `*_cpu` variants use process CPU time, less disturbed by other processes
on a shared machine. The wall windows hold only the plant's calls and `perf_counter` reads;
process CPU time is read around the driver and bare-step calls (every 5 ticks), outside the
wall windows: on this virtual machine `time.process_time` is a system call of 1-5 us, which
the per-tick reads before (one inside each tick's wall window) added to the plant's time.

Issue 3 asks for `plant_rtf >= 0.5 * bare_step_rtf`. Measured on the 2-core shared machine,
quiet (us per 2 ms physics step, wall; breakdown in `vehicle.plant_native`'s docstring):
- before the compiled step loop and readers, with truth read at 100 Hz: plant 76-82 vs bare
  25-28 (ratio 0.32-0.34, bare from the end state);
- compiled loop, truth at 100 Hz: plant 48.8-56.8 (step 33.8-38.5, sense 6.8-8.2, truth
  8.3-10.1) vs interleaved bare 27.9-29.8, ratio 0.52-0.57;
- this benchmark (truth at 20 Hz), three runs: plant 48.5 / 56.2 / 49.9 (sense 8.1-9.5, truth
  2.0-2.5) vs interleaved bare 31.2 / 36.5 / 32.4, ratio 0.643 / 0.650 / 0.649. The end-state
  bare rate swung between 50 and 73 simulated s per s over the same runs (ratio 0.55-0.83):
  one state in a hot loop is the noisier measure on this virtual machine.
"""

from __future__ import annotations

import json
import sys
import time

import mujoco
import numpy as np

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.validation_driver import ValidationDriver, straight_offset_path
from mjdrive.world.road_file import load_road

CONTROL_DT_S = 0.01  # plant step and sensor period (the runner's 100 Hz)
DRIVER_DT_S = 0.05  # truth and steering period (the runner's 20 Hz camera / recording rate)
SAMPLES = 10  # bare-step measurements along the drive
BARE_STEPS_PER_SAMPLE = 500
BARE_CHUNK = 250  # steps between restores of the sampled state


def _time_bare(model, source, scratch, steps: int) -> tuple[float, float]:
    """(wall, cpu) seconds for `steps` bare `mj_step` from `source`, restored every chunk."""
    wall = cpu = 0.0
    for _ in range(steps // BARE_CHUNK):
        mujoco.mj_copyData(scratch, model, source)
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(BARE_CHUNK):
            mujoco.mj_step(model, scratch)
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
    return wall, cpu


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
        params=params, road=road, path=straight_offset_path(lane), speed_mps=v, dt_s=DRIVER_DT_S
    )
    n = plant.steps_for_period(CONTROL_DT_S)
    driver_every = round(DRIVER_DT_S / CONTROL_DT_S)
    wall = cpu = 0.0
    parts = [0.0, 0.0, 0.0]  # wall time in step, sense, truth
    ticks = round(distance_m / v / CONTROL_DT_S)
    sample_every = max(ticks // SAMPLES, 1)
    scratch = mujoco.MjData(plant.model)
    bare_wall = bare_cpu = 0.0
    bare_steps = 0
    truth = plant.truth()
    command = driver.command(truth)
    clock, cpu_clock = time.perf_counter, time.process_time
    c0 = cpu_clock()
    for tick in range(ticks):
        w0 = clock()
        plant.step(command, n_steps=n)
        w1 = clock()
        plant.sense()
        w2 = clock()
        driver_tick = (tick + 1) % driver_every == 0
        if driver_tick:
            truth = plant.truth()
        w3 = clock()
        wall += w3 - w0
        parts[0] += w1 - w0
        parts[1] += w2 - w1
        parts[2] += w3 - w2
        sample = (tick + 1) % sample_every == 0 and bare_steps < SAMPLES * BARE_STEPS_PER_SAMPLE
        pause = driver_tick or sample or tick == ticks - 1  # the driver or bare steps run next
        if pause:  # CPU time over the plant's calls since the last pause
            cpu += cpu_clock() - c0
        if driver_tick:
            command = driver.command(truth)
        if sample:
            bw, bc = _time_bare(plant.model, plant.data, scratch, BARE_STEPS_PER_SAMPLE)
            bare_wall, bare_cpu = bare_wall + bw, bare_cpu + bc
            bare_steps += BARE_STEPS_PER_SAMPLE
        if pause:
            c0 = cpu_clock()
    simulated = plant.time_s
    physics_steps = ticks * n
    end_steps = SAMPLES * BARE_STEPS_PER_SAMPLE
    end_wall, end_cpu = _time_bare(plant.model, plant.data, scratch, end_steps)
    bare_sim = bare_steps * plant.physics_step_s
    plant_rtf, bare_rtf = simulated / wall, bare_sim / bare_wall
    plant_rtf_cpu, bare_rtf_cpu = simulated / cpu, bare_sim / bare_cpu
    return {
        "plant_rtf": plant_rtf,
        "bare_step_rtf": bare_rtf,
        "plant_rtf_cpu": plant_rtf_cpu,
        "bare_step_rtf_cpu": bare_rtf_cpu,
        "plant_to_bare_ratio": plant_rtf / bare_rtf,
        "plant_to_bare_ratio_cpu": plant_rtf_cpu / bare_rtf_cpu,
        "bare_step_rtf_end": end_steps * plant.physics_step_s / end_wall,
        "plant_to_bare_ratio_end": plant_rtf * end_wall / (end_steps * plant.physics_step_s),
        "bare_step_rtf_end_cpu": end_steps * plant.physics_step_s / end_cpu,
        "plant_us_per_step": 1e6 * wall / physics_steps,
        "bare_us_per_step": 1e6 * bare_wall / bare_steps,
        "bare_us_per_step_end": 1e6 * end_wall / end_steps,
        "plant_step_us_per_step": 1e6 * parts[0] / physics_steps,
        "sense_us_per_step": 1e6 * parts[1] / physics_steps,
        "truth_us_per_step": 1e6 * parts[2] / physics_steps,
        "compiled_step_loop": float(plant._loop is not None),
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
