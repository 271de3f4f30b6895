"""`mjdrive bench`: runs every benchmark and merges their flat results into one object.

Each benchmark is a function returning a flat dict of numbers with units in the keys. Timing
lives here, never in tests. Around them, a fixed reference workload says how fast the machine
was (`machine_ref_ms_start` / `_end`, `benchmarks/machine_reference.py`).
"""

from __future__ import annotations

import importlib
import time

BENCHMARKS: dict[str, str] = {
    "road": "mjdrive.benchmarks.bench_road:bench_road",
    "plant": "mjdrive.benchmarks.bench_plant:bench_plant",
    "robustness": "mjdrive.benchmarks.bench_robustness:bench_robustness",
    "scenario": "mjdrive.benchmarks.bench_scenario:bench_scenario",
    "dual_ukf": "mjdrive.benchmarks.bench_estimator:bench_dual_ukf",
    "lane": "mjdrive.benchmarks.bench_lane:bench_lane",
    "lead": "mjdrive.benchmarks.bench_lead:bench_lead",
    "acc": "mjdrive.benchmarks.bench_acc:bench_acc",
    "sweep": "mjdrive.benchmarks.bench_sweep:bench_sweep",
    "speed": "mjdrive.benchmarks.bench_speed:bench_speed",
}


def _load(target: str):
    module, _, function = target.partition(":")
    return getattr(importlib.import_module(module), function)


def run_benchmarks(only: list[str] | None = None) -> dict[str, float]:
    names = only or list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        from mjdrive.scenarios.config import ScenarioError

        raise ScenarioError(
            f"unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(BENCHMARKS)}"
        )
    from mjdrive.benchmarks.machine_reference import machine_reference_ms

    results: dict[str, float] = {"machine_ref_ms_start": machine_reference_ms()}
    for name in names:
        started = time.perf_counter()
        values = _load(BENCHMARKS[name])()
        results.update({k: float(v) for k, v in values.items()})
        results[f"bench_{name}_wall_s"] = time.perf_counter() - started
    results["machine_ref_ms_end"] = machine_reference_ms()  # `benchmarks/machine_reference.py`
    return results


def format_bench_table(results: dict[str, float]) -> str:
    width = max((len(k) for k in results), default=10)
    return "\n".join(f"{key:<{width}}  {value:12.4g}" for key, value in sorted(results.items()))
