"""Campaign benchmarks (issue 14), on the embedded Dask cluster:

- `sweep_speedup_2_workers`: a 20-run sweep on 1 worker over the same on 2 workers, in one
  bench run, timed from the cluster being up to the last result (target >= 1.8 on 2 cores).
  This VM's speed drifts by 10-35 % within a minute (docs/speed.md), so the pair is measured
  `rounds` times, interleaved 1-2, 2-1, 1-2 so a steady drift cancels, and the key is the
  median of the per-round ratios; `_min`/`_max` give the spread. `sweep_busy_share_2_workers`
  (the runs' summed wall time over twice the sweep's wall, median over rounds) is free of the
  drift: it is what the two workers lose to the tail and the scheduler;
- `sweep_overhead_s_per_run`: on the first round's 1-worker sweep, wall time per warm run (after the
  first, which pays the imports, the road and the kernels) minus the run's own loop time
  (target <= 0.5 s);
- `sweep_worker_rss_mb_*`: each worker's resident memory over a 200-run sweep, sampled
  every 25 runs; `sweep_worker_rss_growth_mb` is the largest growth of a worker from the
  first sample to the last (flat: close to 0), `sweep_worker_rss_growth_mb_warm` the same from
  the second sample on (after the first runs have filled the per-worker caches).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np


def _spec(runs: int, duration_s: float) -> dict:
    return {
        "sweep": {
            "name": "bench-sweep",
            "base": "est-flat",
            "set": [f"duration_s={duration_s}"],
            "mode": "monte-carlo",
            "samples": runs,
            "seed": 5,
        },
        "axes": {
            "sensors.noise_scale": {"log_uniform": [0.5, 3.0]},
            "seed": {"integers": [0, 999999]},
        },
    }


def _rss_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 1e6


def _timed(spec: dict, workers: int, folder: Path, monitor=None):
    from mjdrive.scenarios.sweep import parse_spec
    from mjdrive.scenarios.sweep.engine import run_sweep

    return run_sweep(
        parse_spec(spec, source="bench_sweep"),
        out=folder,
        workers=workers,
        progress=False,
        monitor=monitor,
    )


def _task_wall(result) -> float:
    return float(sum(result.table.column("wall_time_s").to_pylist()))


def _speedup_rounds(runs: int, duration_s: float, rounds: int, folder: Path, monitor):
    """Per round: (1-worker wall, 2-worker wall, {workers: result}); `monitor` watches the
    first round's 1-worker sweep (the first sweep of all), which the overhead key reads."""
    measured = []
    for i in range(rounds):
        order = (1, 2) if i % 2 == 0 else (2, 1)
        walls, results = {}, {}
        for workers in order:
            watch = monitor if (i, workers) == (0, 1) else None
            result = _timed(
                _spec(runs, duration_s), workers, folder / f"r{i}-w{workers}", monitor=watch
            )
            walls[workers], results[workers] = result.tasks_wall_s, result
        measured.append((walls[1], walls[2], results))
    return measured


def bench_sweep(
    *,
    runs: int = 20,
    memory_runs: int = 200,
    duration_s: float = 5.0,
    sample_every: int = 25,
    rounds: int = 4,
) -> dict[str, float]:
    arrivals: list[float] = []
    rss: dict[str, list[float]] = {}

    def arrived(client, done: int) -> None:
        arrivals.append(time.perf_counter())

    def sampled(client, done: int) -> None:
        if done % sample_every == 0 or done == memory_runs:
            for worker, value in client.run(_rss_mb).items():
                rss.setdefault(worker, []).append(value)

    with tempfile.TemporaryDirectory(prefix="mjdrive-bench-sweep-") as folder:
        pairs = _speedup_rounds(runs, duration_s, rounds, Path(folder), arrived)
        one = pairs[0][2][1]
        memory = _timed(_spec(memory_runs, 1.0), 2, Path(folder) / "memory", monitor=sampled)
    loops = {r["run_id"]: r["loop_time_s"] for r in one.table.to_pylist()}
    order = sorted(loops)  # 1 worker runs them in submission order
    warm_wall = (arrivals[-1] - arrivals[0]) / max(1, len(arrivals) - 1)
    warm_loop = float(np.mean([loops[i] for i in order[1:]])) if len(order) > 1 else 0.0
    first = [v[0] for v in rss.values()]
    last = [v[-1] for v in rss.values()]
    ratios = [w1 / w2 for w1, w2, _ in pairs]
    busy = [_task_wall(both[2]) / (2.0 * w2) for _, w2, both in pairs]
    failed = sum(
        r.summary["runs"] - r.summary["completed"] for *_, both in pairs for r in both.values()
    )
    return {
        "sweep_speedup_2_workers": float(np.median(ratios)),
        "sweep_speedup_2_workers_min": min(ratios),
        "sweep_speedup_2_workers_max": max(ratios),
        "sweep_busy_share_2_workers": float(np.median(busy)),
        "sweep_wall_s_1_worker": float(np.median([w1 for w1, _, _ in pairs])),
        "sweep_wall_s_2_workers": float(np.median([w2 for _, w2, _ in pairs])),
        "sweep_overhead_s_per_run": warm_wall - warm_loop,
        "sweep_runs_failed": float(failed),
        "sweep_worker_rss_mb_first": float(np.mean(first)),
        "sweep_worker_rss_mb_last": float(np.mean(last)),
        "sweep_worker_rss_growth_mb": float(max(b - a for a, b in zip(first, last, strict=True))),
        "sweep_worker_rss_growth_mb_warm": float(
            max(v[-1] - v[min(1, len(v) - 1)] for v in rss.values())
        ),
        "sweep_memory_runs": float(memory.summary["runs"]),
    }
