"""RHSC solve time over an `lk-road` run on the MuJoCo plant (issue 6, `mjdrive bench`).

Runs the `lk-road` scenario (public-road route, dual UKF, RHSC with the bank estimate),
shortened to `duration_s`, and records every RHSC solve the lane keeper makes: the wall time
from the horizon build to the OSQP result (`LaneKeepingOutput.solve_time_s`, the number the
runner records as `control/solve_ms`) and the same span in thread CPU time (immune to
preemption by other processes on a loaded machine). A sample of the same problems is re-solved
with the CasADi/IPOPT reference (`control.rhsc_reference`), whose plans are compared with
OSQP's.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.benchmarks.bench_rhsc import resolve_with_ipopt
from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun


def _keeper(run: ScenarioRun) -> LaneKeeper:
    keeper = getattr(run.lateral, "_keeper", None)
    if not isinstance(keeper, LaneKeeper):
        raise TypeError("bench_lane: the scenario's lateral controller is not the RHSC LaneKeeper")
    return keeper


def bench_lane(duration_s: float = 120.0, ipopt_samples: int = 40) -> dict[str, float]:
    """Solve-time percentiles (ms) over the `lk-road` run and IPOPT's on a sample."""
    if duration_s <= 0.0:
        raise ValueError(f"bench_lane: duration_s must be > 0, got {duration_s}")
    run = ScenarioRun(resolve_scenario("lk-road", [f"duration_s={duration_s}"]))
    keeper = _keeper(run)
    problems, wall_ms, cpu_ms, fallbacks = [], [], [], [0]
    original_problem, original_solve = keeper.qp.problem, keeper.qp.solve
    original_step = keeper.step
    marks = {"wall": 0.0, "cpu": 0.0}

    def recording_problem(**kwargs):
        marks["wall"], marks["cpu"] = time.perf_counter(), time.thread_time()
        return original_problem(**kwargs)

    def recording_solve(prob):
        sol = original_solve(prob)
        cpu_ms.append((time.thread_time() - marks["cpu"]) * 1e3)
        problems.append((prob, sol))
        return sol

    def recording_step(**kwargs):
        out = original_step(**kwargs)
        if out.fresh and out.solve_time_s > 0.0:
            wall_ms.append(out.solve_time_s * 1e3)
            fallbacks[0] += int(out.fallback)
        return out

    keeper.qp.problem = recording_problem  # type: ignore[method-assign]
    keeper.qp.solve = recording_solve  # type: ignore[method-assign]
    keeper.step = recording_step  # type: ignore[method-assign]
    run.run()
    if not wall_ms:
        raise RuntimeError("bench_lane: the lane keeper made no solve")
    times, cpu = np.array(wall_ms), np.array(cpu_ms)
    ref_times, diffs = resolve_with_ipopt(keeper, problems, samples=ipopt_samples)
    return {
        "rhsc_solve_ms_p50": float(np.percentile(times, 50)),
        "rhsc_solve_ms_p99": float(np.percentile(times, 99)),
        "rhsc_solve_ms_max": float(np.max(times)),
        "rhsc_solve_cpu_ms_p50": float(np.percentile(cpu, 50)),
        "rhsc_solve_cpu_ms_p99": float(np.percentile(cpu, 99)),
        "rhsc_ipopt_solve_ms_p50": float(np.percentile(ref_times, 50)),
        "rhsc_solves": float(times.size),
        "rhsc_fallbacks": float(fallbacks[0]),
        "rhsc_ipopt_max_plan_diff_rad": float(max(diffs)) if diffs else math.nan,
        "lk_road_bench_simulated_s": float(duration_s),
    }


if __name__ == "__main__":
    for key, value in bench_lane().items():
        print(f"{key}: {value:.4g}")
