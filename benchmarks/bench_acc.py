"""ACC NMPC solve-time benchmark (issue 8, `mjdrive bench acc`).

Runs the `acc-traffic` scenario on the MuJoCo plant (thesis ch. 5: Ts = 0.2 s, N = 10, IPOPT
warm-started, the ch. 4 prediction) behind the FHWA platoon leader, lengthened from its 30 s
to `WINDOW_S` from the same trace time so the percentiles rest on 600 solves. It reports the
wall-clock time of every NMPC solve (the contract keys `nmpc_solve_ms_*`) and, for the
gear-selection mode, of a whole step (up to three solves: `nmpc_gear_step_*`), plus the
thread's CPU time, which leaves out preemption on a loaded machine, and the fallbacks. The
economic NMPC of issue 19 (`acc-economic`) adds `economic_gear_step_*` (its whole step, up to
three QPs) and `economic_solve_*` (the applied candidate's single QP). The economic NMPC solves
a step's candidates in one call (`EconomicNmpc.solve_candidates`): a candidate's time is its
own QP work plus an equal share of the work common to all (the free response, one fuel-model
evaluation for every gear, the plans' costs), so the step's key is the whole call.
"""

from __future__ import annotations

import numpy as np

from mjdrive.scenarios.comparison import variant
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun

WINDOW_S = 120.0
# the economic NMPC of issue 19 (6 s horizon, one QP per gear candidate, gear enumeration):
# `economic_gear_step_*` is a whole step with all its candidates, `economic_solve_ms_*` one QP
MODES = (
    ("acc-nmpc", "nmpc"),
    ("acc-nmpc-gear", "nmpc_gear_step"),
    ("acc-economic", "economic_gear_step"),
)
# the economic NMPC as its `,s2` front settings run it (docs/acc-pareto.md, "two SQP
# iterations"): two QPs per gear candidate and the front car's wander as noise, at the default
# weights; `economic_s2_gear_step_*` and `economic_s2_solve_ms_*`
S2_OVERRIDES = ("acc.config={economic={sqp_iterations=2, lead_wander_mps=1.0}}",)
# the same with the second iteration for the applied gear candidate only (`,s2a` settings,
# `sqp_iterations_applied = 2`: one QP per candidate, one more for the chosen gear);
# `economic_s2a_gear_step_*` and `economic_s2a_solve_ms_*` (reported, no target of their own)
S2A_OVERRIDES = ("acc.config={economic={sqp_iterations_applied=2, lead_wander_mps=1.0}}",)


def _cpu_s(output) -> float:
    """Thread CPU time of a step's solves (all candidates in the gear-selection mode)."""
    if output.gear_choice is not None:
        return output.gear_choice.solve_cpu_s
    return output.plan.solve_cpu_s if output.plan is not None else 0.0


def _record_outputs(run: ScenarioRun) -> list:
    """Every `Acc.step` output of the run, in order (the stack's ACC is wrapped, not changed)."""
    acc = run.longitudinal.acc
    outputs, step = [], acc.step

    def recording_step(**kwargs):
        out = step(**kwargs)
        outputs.append(out)
        return out

    acc.step = recording_step
    return outputs


def bench_acc(*, window_s: float = WINDOW_S) -> dict[str, float]:
    """NMPC solve time p50 / p99 / max (ms) over the acc-traffic window; fallbacks counted."""
    base = resolve_scenario("acc-traffic", [f"duration_s={window_s}"])
    s2 = resolve_scenario("acc-traffic", [f"duration_s={window_s}", *S2_OVERRIDES])
    s2a = resolve_scenario("acc-traffic", [f"duration_s={window_s}", *S2A_OVERRIDES])
    out: dict[str, float] = {"acc_bench_simulated_s": window_s}
    modes = [(base, value, prefix) for value, prefix in MODES]
    modes.append((s2, "acc-economic", "economic_s2_gear_step"))
    modes.append((s2a, "acc-economic", "economic_s2a_gear_step"))
    for scenario, value, prefix in modes:
        run = ScenarioRun(variant(scenario, "stack.longitudinal", value, prefix))
        outputs = _record_outputs(run)
        run.run()
        solved = [o for o in outputs if o.solve_time_s > 0]
        solve_ms = np.array([o.solve_time_s for o in solved]) * 1e3
        cpu_ms = np.array([_cpu_s(o) for o in solved]) * 1e3
        out[f"{prefix}_solve_ms_p50"] = float(np.percentile(solve_ms, 50))
        out[f"{prefix}_solve_ms_p99"] = float(np.percentile(solve_ms, 99))
        out[f"{prefix}_solve_ms_max"] = float(np.max(solve_ms))
        out[f"{prefix}_solves"] = float(solve_ms.size)
        out[f"{prefix}_solve_cpu_ms_p50"] = float(np.percentile(cpu_ms, 50))
        out[f"{prefix}_solve_cpu_ms_p99"] = float(np.percentile(cpu_ms, 99))
        out[f"{prefix}_fallbacks"] = float(sum(o.fallback for o in outputs))
        if value == "acc-economic":  # the applied candidate's own QPs (and its refinement)
            single = np.array([o.plan.solve_time_s for o in solved if o.following == "nmpc"])
            single_cpu = np.array([o.plan.solve_cpu_s for o in solved if o.following == "nmpc"])
            key = prefix.removesuffix("_gear_step")
            out[f"{key}_solve_ms_p50"] = float(np.percentile(single * 1e3, 50))
            out[f"{key}_solve_ms_p99"] = float(np.percentile(single * 1e3, 99))
            out[f"{key}_solve_cpu_ms_p99"] = float(np.percentile(single_cpu * 1e3, 99))
    return out


if __name__ == "__main__":
    for key, value in bench_acc().items():
        print(f"{key:<28} {value:10.3f}")
