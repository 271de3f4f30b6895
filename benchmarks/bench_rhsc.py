"""RHSC solve-time benchmark on the lateral closed-loop simulation (issue 6, `mjdrive bench`).

Runs the lane keeper (bank estimate on) along an S-shaped banked route at 100 +- 5 km/h on the
bicycle plant of `control.lateral_sim` (so the speed-dependent QP matrices are rebuilt and
updated in place every few solves). Times every RHSC solve (horizon build, condensing, OSQP
update and solve) in wall-clock time and in the thread's CPU time, which separates the solver's
cost from preemption on a loaded machine; re-solves a subset with the IPOPT reference.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_sim import RoadProfile, simulate_lane_keeping
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_reference import RhscReference
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle


def _design_bank(curvature_1pm, design_speed_mps: float, e_max: float) -> np.ndarray:
    """The design table if it is installed, else inward bank at 80 % of V^2 / (g R)."""
    try:
        from mjdrive.world.superelevation import design_bank_rad
    except ImportError:
        e = min(e_max, 0.8 * design_speed_mps**2 * abs(curvature_1pm) / GRAVITY_MPS2)
        return -math.copysign(math.atan(e), curvature_1pm) if curvature_1pm else 0.0
    return design_bank_rad(curvature_1pm, design_speed_mps, e_max)


def bench_road() -> RoadProfile:
    """Straight, R = 1000 m left with 6 deg bank, R = 500 m right with 4 deg bank, straight."""
    k1, k2 = 1 / 1000.0, -1 / 500.0
    b1, b2 = -math.radians(6.0), math.radians(4.0)
    return RoadProfile.piecewise(
        stations_m=[0, 100, 200, 700, 800, 1300, 1400, 1e6],
        curvature_1pm=[0, 0, k1, k1, k2, k2, 0, 0],
        bank_rad=[0, 0, b1, b1, b2, b2, 0, 0],
    )


def resolve_with_ipopt(keeper, problems, *, samples: int) -> tuple[list[float], list[float]]:
    """Re-solve an even sample of (problem, OSQP solution) pairs with the CasADi/IPOPT
    reference: its solve times (ms) and the largest steering-plan difference of each pair."""
    ref = RhscReference(
        keeper.config, max_angle_rad=keeper.max_angle, max_rate_radps=keeper.max_rate
    )
    pick = np.linspace(0, len(problems) - 1, min(samples, len(problems))).astype(int)
    ref_times, diffs = [], []
    for i in pick:
        prob, qp_sol = problems[i]
        sol = ref.solve(prob)
        ref_times.append(sol.solve_time_s * 1e3)
        if qp_sol.ok and sol.ok:
            diffs.append(float(np.max(np.abs(sol.steer_plan_rad - qp_sol.steer_plan_rad))))
    return ref_times, diffs


def bench_rhsc(samples: int = 600, ipopt_samples: int = 40) -> dict[str, float]:
    """Solve times (ms) over `samples` RHSC solves (0.1 s each) and IPOPT on a subset."""
    if samples < 1:
        raise ValueError(f"bench_rhsc: samples must be >= 1, got {samples}")
    params = load_vehicle()
    cfg = RhscConfig()
    lk = LaneKeeper(params, cfg, True, design_bank=_design_bank)
    problems, cpu_ms = [], []
    original_problem, original_solve = lk.qp.problem, lk.qp.solve
    cpu_start = [0.0]

    def recording_problem(**kwargs):
        cpu_start[0] = time.thread_time()
        return original_problem(**kwargs)

    def recording_solve(prob):
        sol = original_solve(prob)
        cpu_ms.append((time.thread_time() - cpu_start[0]) * 1e3)
        problems.append((prob, sol))
        return sol

    lk.qp.problem = recording_problem  # type: ignore[method-assign]
    lk.qp.solve = recording_solve  # type: ignore[method-assign]
    res = simulate_lane_keeping(
        params=params,
        controller=lk,
        road=bench_road(),
        speed_mps=100.0 / 3.6,
        duration_s=samples * cfg.control_period_s,
        initial_offset_m=0.5,
        speed_fn=lambda t: (100.0 + 5.0 * math.sin(2.0 * math.pi * t / 20.0)) / 3.6,
    )
    times = np.array([o.solve_time_s for o in res.outputs if not o.fallback]) * 1e3
    cpu = np.array(cpu_ms)
    ref_times, diffs = resolve_with_ipopt(lk, problems, samples=ipopt_samples)
    return {
        "rhsc_solve_ms_p50": float(np.percentile(times, 50)),
        "rhsc_solve_ms_p99": float(np.percentile(times, 99)),
        "rhsc_solve_ms_max": float(np.max(times)),
        "rhsc_solve_cpu_ms_p99": float(np.percentile(cpu, 99)),
        "rhsc_ipopt_solve_ms_p50": float(np.percentile(ref_times, 50)),
        "rhsc_solves": float(len(times)),
        "rhsc_fallbacks": float(sum(o.fallback for o in res.outputs)),
        "rhsc_ipopt_max_plan_diff_rad": float(max(diffs)) if diffs else math.nan,
        "rhsc_max_abs_offset_m": float(np.max(np.abs(res.offset_m))),
    }


if __name__ == "__main__":
    for key, value in bench_rhsc().items():
        print(f"{key}: {value:.4g}")
