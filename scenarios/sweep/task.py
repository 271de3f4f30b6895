"""One sweep task, run in a Dask worker: one resolved scenario in, one table row out.

The run goes through the same path as `mjdrive run` (`ScenarioRun`, then
`scenarios.outputs.run_metrics`) without writing files or a recording. A run that cannot be
built is `failed` with its error; one that raises after simulating some time is `ended_early`
with the error as the reason and the metrics of its partial trace; a run never raises out of
here, so a campaign never loses a run. Roads and their surfaces are cached per worker process
(world/road_cache.py, world/surface.py), so only the first run on a road pays for them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

STATUSES = ("completed", "ended_early", "failed")
_NONFINITE_PREFIXES = ("pairs/", "commands/")


def nonfinite_count(trace) -> int:
    """Non-finite samples of the estimates (`pairs/*/estimate`) and commands (`commands/*`),
    counted from each channel's first finite sample (before it, there is no estimate yet)."""
    total = 0
    for name in trace.names():
        if not name.startswith(_NONFINITE_PREFIXES) or name.endswith("/truth"):
            continue
        finite = np.isfinite(trace.column(name))
        first = int(np.argmax(finite)) if finite.any() else finite.size
        total += int(np.count_nonzero(~finite[first:]))
    return total


def _localise(scenario: dict[str, Any], files: dict[str, str]) -> dict[str, Any]:
    """A derived road file the worker cannot see (a remote cluster) is written to its temp dir."""
    road_file = scenario["road"]["file"]
    if not files or not road_file or Path(road_file).is_file():
        return scenario
    text = files[Path(road_file).name]
    folder = Path(tempfile.gettempdir()) / f"mjdrive-sweep-{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}-{Path(road_file).name}"
    if not path.is_file():
        tmp = path.with_suffix(f".{os.getpid()}.partial")
        tmp.write_text(text)
        os.replace(tmp, path)
    return {**scenario, "road": {**scenario["road"], "file": str(path)}}


def _acc_events(trace) -> dict[str, str]:
    """An ACC run's braking onsets (sec. 5.4.3) as a JSON list, so a campaign can match them
    between controllers (scenarios/studies/acc_pareto.py); {} without an ACC."""
    if "control/acc_desired_gap_m" not in trace or "commands/acceleration_mps2" not in trace:
        return {}
    from mjdrive.scenarios.traffic_metrics import brake_onsets_s

    return {"brake_onsets_s": json.dumps([round(t, 3) for t in brake_onsets_s(trace)])}


def run_task(payload: dict[str, Any]) -> dict[str, Any]:
    """Run `payload["scenario"]`; the row: status, reason, wall and loop time, metrics."""
    from mjdrive.scenarios.outputs import run_metrics
    from mjdrive.scenarios.runner import ScenarioRun

    started = time.perf_counter()
    row: dict[str, Any] = {"run_id": payload["run_id"], "status": "failed", "reason": ""}
    run = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # every run's own, even one already shown in this worker
        try:
            run = ScenarioRun(_localise(payload["scenario"], payload.get("files", {})))
            run.run()
            row["status"] = "completed"
        except Exception as exc:  # noqa: BLE001 - every failure becomes a row, never a lost run
            row["reason"] = f"{type(exc).__name__}: {exc}"
            partial = run is not None and run.last_result is not None
            if partial and run.last_result.simulated_s > 0.0:
                row["status"] = "ended_early"
    # what the run announced (a fallback, a non-converged solve) is recorded with its row
    announced = (f"{w.category.__name__}: {w.message}" for w in caught)
    row["warnings"] = "; ".join(dict.fromkeys(announced))
    if run is not None and run.last_result is not None and row["status"] != "failed":
        result = run.last_result
        try:
            row.update(run_metrics(result))
            row["nonfinite_count"] = float(nonfinite_count(result.trace))
            row.update(_acc_events(result.trace))
        except Exception as exc:  # noqa: BLE001 - a metric that cannot be computed is a failure
            row["status"], row["reason"] = "failed", f"metrics: {type(exc).__name__}: {exc}"
        row["loop_time_s"] = result.wall_time_s
    row.pop("wall_time_s", None)  # the run's loop time is loop_time_s; wall time is the task's
    row["wall_time_s"] = time.perf_counter() - started
    row["worker_pid"] = os.getpid()
    return row


def warm_worker(payload: dict[str, Any]) -> float:
    """Build (not run) one run of the campaign in this worker, so that the imports, the
    compiled kernels and the road are loaded before the tasks are timed and the first task
    does not pay them; seconds spent. A build error is left for the task to report."""
    from mjdrive.scenarios.runner import ScenarioRun

    started = time.perf_counter()
    # a build error: the same run, as a task, reports it as a row
    with contextlib.suppress(Exception):
        ScenarioRun(_localise(payload["scenario"], payload.get("files", {})))
    return time.perf_counter() - started
