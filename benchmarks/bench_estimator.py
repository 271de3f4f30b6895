"""Cost of one 0.02 s dual-UKF step (both filters), issue 5's `dual_ukf_step_ms` (target 0.25 ms).

Feeds 100 Hz synthetic bus samples (a steady-state weaving drive with noise; the cost hardly
depends on the values) and times the samples that run the filters. Run: `.venv/bin/python -m
benchmarks.bench_estimator`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
from mjdrive.models.params import VehicleParams, load_vehicle
from mjdrive.vehicle.bus import SensorSample


def _samples(params: VehicleParams, n: int, rng: np.random.Generator) -> list[SensorSample]:
    c, ti = params.chassis, params.tire
    c_f, c_r = 2.0 * ti.cornering_stiffness_front_nprad, 2.0 * ti.cornering_stiffness_rear_nprad
    understeer = (
        c.mass_kg / c.wheelbase_m * (c.cg_to_rear_axle_m / c_f - c.cg_to_front_axle_m / c_r)
    )
    out = []
    for k in range(n):
        t = 0.01 * k
        delta = 0.01 * math.sin(0.7 * t)
        r = 25.0 * delta / (c.wheelbase_m + understeer * 25.0**2)  # steady-state bicycle
        ay = 25.0 * r
        half_track = 0.5 * np.array(
            [c.track_front_m, c.track_front_m, c.track_rear_m, c.track_rear_m]
        )
        v = 25.0 + r * half_track * np.array([-1.0, 1.0, -1.0, 1.0]) + 0.03 * rng.standard_normal(4)
        out.append(
            SensorSample(
                time_s=t,
                specific_force_mps2=np.array([0.3 * math.sin(0.2 * t), ay, 9.81]),
                yaw_rate_radps=r + 0.005 * rng.standard_normal(),
                roll_rate_radps=0.0,
                wheel_speed_mps=v,
                steering_wheel_angle_rad=params.steering.ratio * delta,
                engine_speed_radps=250.0,
                turbine_speed_radps=250.0,
                engine_torque_nm=80.0 + 10.0 * math.sin(0.3 * t),
                brake_pressure_bar=0.0,
                gear=6,
            )
        )
    return out


def bench_dual_ukf(
    *, steps: int = 2000, config: DualUkfConfig | None = None, repeats: int = 3
) -> dict[str, float]:
    """Best-of-`repeats` mean wall and CPU time of one filter step (two 100 Hz samples), in ms."""
    params = load_vehicle("sedan")
    samples = _samples(params, 2 * steps + 2, np.random.default_rng(0))
    best, best_cpu = math.inf, math.inf
    for _ in range(repeats):
        estimator = DualUkf(params, config or DualUkfConfig())
        estimator.step(samples[0])
        start, start_cpu = time.perf_counter(), time.process_time()
        for sample in samples[1:]:
            estimator.step(sample)
        best = min(best, (time.perf_counter() - start) / steps)
        best_cpu = min(best_cpu, (time.process_time() - start_cpu) / steps)
    lumped = DualUkf(params, DualUkfConfig(lumped_bank_roll=True))
    start = time.perf_counter()
    for sample in samples[: 2 * min(steps, 500)]:
        lumped.step(sample)
    lumped_ms = (time.perf_counter() - start) / min(steps, 500) * 1e3
    return {
        "dual_ukf_step_ms": best * 1e3,
        "dual_ukf_step_cpu_ms": best_cpu * 1e3,  # process CPU time: robust to a busy machine
        "dual_ukf_lumped_step_ms": lumped_ms,
    }


if __name__ == "__main__":
    for key, value in bench_dual_ukf().items():
        print(f"{key}: {value:.4f}")
