"""Full-scenario benchmark: `banked-curve` end to end, with and without the rerun recording."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.outputs import run_scenario


def _timed_run(record: bool) -> tuple[float, float]:
    scenario = resolve_scenario("banked-curve")
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        outputs = run_scenario(scenario, Path(folder), record=record)
        wall = time.perf_counter() - started
    return wall, outputs.metrics["simulated_s"]


def bench_scenario() -> dict[str, float]:
    wall_plain, simulated = _timed_run(record=False)
    wall_recorded, _ = _timed_run(record=True)
    return {
        "banked_curve_wall_s_no_rerun": wall_plain,
        "banked_curve_wall_s_rerun": wall_recorded,
        "banked_curve_rtf_no_rerun": simulated / wall_plain,
        "banked_curve_rtf_rerun": simulated / wall_recorded,
        "recording_cost_ratio": wall_recorded / wall_plain,
    }
