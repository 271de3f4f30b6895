"""ACC NMPC solve-time benchmark (issue 8, `mjdrive bench`).

Runs the NMPC ACC (thesis ch. 5, Ts = 0.2 s, N = 10, IPOPT warm-started) on the point-mass bench
behind the FHWA platoon leader (a 120 s window with stop-free speed cycles, `data/traffic/`), or
behind a synthetic speed cycle if the trace is not installed, and reports the wall-clock time
of every solve, and for the gear-selection mode the time of a whole step (up to three solves);
wall-clock time (the contract keys) and the thread's CPU time, which leaves out preemption on a
loaded machine.
"""

from __future__ import annotations

import numpy as np

from control.acc import Acc
from control.acc_config import AccConfig
from control.acc_evaluation import FHWA_CSV, load_lead_trace
from control.acc_sim import AccScenario, simulate_acc
from models.engine_map import load_engine_map
from models.params import load_vehicle

WINDOW_START_S = 1500.0
WINDOW_S = 120.0


def _scenario(config: AccConfig) -> tuple[AccScenario, str]:
    if FHWA_CSV.is_file():
        t, v = load_lead_trace(FHWA_CSV)
        source = "fhwa"
    else:
        t = np.arange(0.0, WINDOW_START_S + WINDOW_S + 1.0, 0.1)
        v = 16.0 + 3.0 * np.sin(2.0 * np.pi * t / 30.0)
        source = "synthetic"
    v0 = float(np.interp(WINDOW_START_S, t, v))
    scenario = AccScenario(
        lead_time_s=t - WINDOW_START_S,
        lead_speed_mps=v,
        initial_speed_mps=v0,
        initial_gap_m=float(config.gap.desired_gap_m(v0)),
        duration_s=WINDOW_S,
    )
    return scenario, source


def _cpu_s(output) -> float:
    """Thread CPU time of a step's solves (all candidates in the gear-selection mode)."""
    if output.gear_choice is not None:
        return output.gear_choice.solve_cpu_s
    return output.plan.solve_cpu_s if output.plan is not None else 0.0


def bench_acc() -> dict[str, float]:
    """NMPC solve time p50 / p99 / max (ms) over the traffic window; fallbacks counted."""
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    config = AccConfig()
    scenario, source = _scenario(config)
    out: dict[str, float] = {"acc_bench_lead_is_fhwa": float(source == "fhwa")}
    for mode, prefix in (("nmpc", "nmpc"), ("nmpc_gear", "nmpc_gear_step")):
        acc = Acc(params, config, mode, engine_map=engine_map)
        trace = simulate_acc(acc=acc, scenario=scenario, engine_map=engine_map)
        solve_ms = trace.solve_time_s[trace.solve_time_s > 0] * 1e3
        out[f"{prefix}_solve_ms_p50"] = float(np.percentile(solve_ms, 50))
        out[f"{prefix}_solve_ms_p99"] = float(np.percentile(solve_ms, 99))
        out[f"{prefix}_solve_ms_max"] = float(np.max(solve_ms))
        out[f"{prefix}_solves"] = float(solve_ms.size)
        cpu_ms = np.array([_cpu_s(o) for o in trace.outputs if o.solve_time_s > 0]) * 1e3
        out[f"{prefix}_solve_cpu_ms_p50"] = float(np.percentile(cpu_ms, 50))
        out[f"{prefix}_solve_cpu_ms_p99"] = float(np.percentile(cpu_ms, 99))
        out[f"{prefix}_fallbacks"] = float(np.sum(trace.fallback))
    return out


if __name__ == "__main__":
    for key, value in bench_acc().items():
        print(f"{key:<28} {value:10.3f}")
