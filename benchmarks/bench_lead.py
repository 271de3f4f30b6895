"""Cost of one 0.2 s front-vehicle estimator-and-prediction step (issue 7's `lead_step_ms`):
one 9-state UKF step (`estimation.lead_ukf`) plus the car-following, constant-acceleration and
constant-speed predictions over 2 s (`estimation.lead_prediction`).

Feeds synthetic 5 Hz radar samples of a weaving front pair (the cost does not depend on the
values). Run: `.venv/bin/python -m benchmarks.bench_lead`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.estimation.lead_prediction import PredictionConfig, predict_all
from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.vehicle.bus import RadarSample, RadarTrack


def _samples(n: int, rng: np.random.Generator) -> list[RadarSample]:
    out = []
    for k in range(n):
        t = 0.2 * k
        rr_f = 0.8 * math.sin(0.3 * t) + 0.1 * rng.standard_normal()
        rr_ff = 1.2 * math.sin(0.25 * t) + 0.1 * rng.standard_normal()
        out.append(
            RadarSample(
                time_s=t,
                front=RadarTrack(
                    1, 30.0 + 2.0 * math.sin(0.3 * t), rr_f, 0.3 * math.cos(0.3 * t), 0.0
                ),
                front_of_front=RadarTrack(
                    2, 62.0 + 3.0 * math.sin(0.25 * t), rr_ff, 0.3 * math.cos(0.25 * t), 0.0
                ),
            )
        )
    return out


def bench_lead(*, steps: int = 500, repeats: int = 3) -> dict[str, float]:
    """Best-of-`repeats` mean wall and CPU time of one estimator + 3-predictor step, in ms."""
    samples = _samples(steps + 1, np.random.default_rng(0))
    params, pconf = CarFollowingParams(), PredictionConfig()
    best, best_cpu = math.inf, math.inf
    for _ in range(repeats):
        ukf = LeadUkf(params=params, config=LeadUkfConfig())
        ukf.step(samples[0], ego_speed_mps=20.0)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for sample in samples[1:]:
            est = ukf.step(sample, ego_speed_mps=20.0)
            predict_all(est, params=params, config=pconf)
        best = min(best, (time.perf_counter() - wall0) / steps)
        best_cpu = min(best_cpu, (time.process_time() - cpu0) / steps)
    return {"lead_step_ms": 1e3 * best, "lead_step_cpu_ms": 1e3 * best_cpu}


if __name__ == "__main__":
    print(bench_lead())
