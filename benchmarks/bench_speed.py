"""Speed for campaigns (issue 15): a run's start-up, its loop and its memory, end to end.

Run: `mjdrive bench speed`. Every figure comes from a fresh interpreter where start-up is
what is measured (so imports and caches count as a user pays them), or from one in-process
run where the loop is split per phase:

- `lk_road_wall_s_120s`: `mjdrive run lk-road --duration 120 --no-rerun` as a subprocess,
  wall time from launch to exit (interpreter, imports, build, loop, outputs), after one short
  run has warmed the compiled-kernel cache; `lk_road_loop_rtf` is that run's own real-time
  factor (simulated seconds over loop wall seconds, from its `metrics.json`).
- `setup_s_cached` / `setup_s_cold`: in a fresh interpreter, the wall time from
  `ScenarioRun(resolve_scenario("lk-road"))` being called to its return, i.e. scenario to
  first tick on the 11 km public road (imports the build triggers included; the runner's own
  import is `import_s_runner`); cold with an empty kernel cache (`XDG_CACHE_HOME` pointed at an
  empty folder, so the C kernels compile).
- `runner_overhead_us_per_tick`: an in-process `lk-road` of 120 s; loop wall time minus the
  plant, sensors (with camera, radar and fault screens), actuation, traffic and the stack's
  components, per 10 ms tick; what is left is the runner's own bookkeeping and the trace rows
  (`record_us_per_tick` of it). `*_us_per_tick` keys give every phase.
  `loop_cpu_us_per_tick` is the same loop in process CPU time (what the loop costs however
  loaded the machine is: a preempted process's wall time grows, its CPU time does not).
- Bytecode: the fresh interpreters run with Python's bytecode cache on, in a prefix of the
  bench's own (`PYTHONPYCACHEPREFIX`), warmed by the first run, as a user's Python keeps
  `__pycache__` after its first run; an environment that sets `PYTHONDONTWRITEBYTECODE`
  (some sandboxes and containers) would otherwise recompile the ~220 modules a run imports in
  every process (0.2-0.4 s of CPU). `setup_s_cold` starts with that prefix empty too.
- `trace_mb_per_sim_s`: that run's trace, bytes held per simulated second.
- `peak_rss_mb_est_road`: peak resident memory of `mjdrive run est-road --no-rerun` (400 s,
  the whole run in a subprocess, from `wait4`'s rusage); `rss_mb_per_sim_s_est_road` the growth
  from a 100 s run of the same to the 400 s one, per simulated second.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.run_state import LOOP_PHASES
from mjdrive.scenarios.runner import ScenarioRun

LANE_RUN_S = 120.0
SETUP_CODE = """
import json, time
t0 = time.perf_counter()
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun
t1 = time.perf_counter()
ScenarioRun(resolve_scenario("lk-road", ["duration_s=0.1"]))
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "setup_s": t2 - t1}))
"""


def _bytecode_env(prefix: Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """`base` (default: this environment) with Python's bytecode cache on, under `prefix`."""
    env = {k: v for k, v in (base or os.environ).items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": str(prefix)}


def _cli(args: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall seconds, peak RSS MB) of `mjdrive ARGS` in a fresh interpreter."""
    code = "import sys; from mjdrive.scenarios.cli import main; sys.exit(main(sys.argv[1:]))"
    started = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - started
    child.returncode = os.waitstatus_to_exitcode(status)
    error = child.stderr.read().decode() if child.stderr else ""
    if child.returncode != 0:
        raise RuntimeError(f"bench speed: mjdrive {' '.join(args)} failed: {error[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0  # Linux reports kB


def _setup(env: dict[str, str] | None = None) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", SETUP_CODE], capture_output=True, text=True, env=env, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _lane_wall(folder: Path, env: dict[str, str]) -> dict[str, float]:
    warm = ["run", "lk-road", "--duration", "1", "--no-rerun", "--out", str(folder / "warm")]
    _cli(warm, env)
    out = folder / "lk"
    args = ["run", "lk-road", "--duration", str(LANE_RUN_S), "--no-rerun", "--out", str(out)]
    wall, _ = _cli(args, env)
    metrics = json.loads((out / "metrics.json").read_text())
    return {"lk_road_wall_s_120s": wall, "lk_road_loop_rtf": metrics["real_time_factor"]}


def _loop_phases() -> dict[str, float]:
    run = ScenarioRun(resolve_scenario("lk-road", [f"duration_s={LANE_RUN_S}"]))
    cpu0 = time.process_time()
    result = run.run()
    cpu_s = time.process_time() - cpu0
    ticks = round(result.simulated_s / run.schedule.tick_s)
    stack = {name: sum(calls) for name, calls in result.timings.items()}
    measured = sum(stack.values()) + sum(v for k, v in result.phase_s.items() if k != "record")
    out = {f"{name}_us_per_tick": 1e6 * total / ticks for name, total in stack.items()}
    out.update({f"{k}_us_per_tick": 1e6 * result.phase_s[k] / ticks for k in LOOP_PHASES})
    out["runner_overhead_us_per_tick"] = 1e6 * (result.wall_time_s - measured) / ticks
    out["loop_us_per_tick"] = 1e6 * result.wall_time_s / ticks
    out["loop_cpu_us_per_tick"] = 1e6 * cpu_s / ticks
    out["trace_mb_per_sim_s"] = result.trace.nbytes() / 1e6 / result.simulated_s
    return out


def _memory(folder: Path, env: dict[str, str]) -> dict[str, float]:
    peaks = {}
    for duration in (100.0, 400.0):
        args = ["run", "est-road", "--duration", f"{duration:g}", "--no-rerun"]
        _, peaks[duration] = _cli([*args, "--out", str(folder / f"est{duration:g}")], env)
    return {
        "peak_rss_mb_est_road": peaks[400.0],
        "rss_mb_per_sim_s_est_road": (peaks[400.0] - peaks[100.0]) / 300.0,
    }


def bench_speed() -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="mjdrive-bench-speed-") as tmp:
        folder = Path(tmp)
        env = _bytecode_env(folder / "pycache")
        results = _lane_wall(folder, env)
        cached = _setup(env)
        cold_env = {
            **_bytecode_env(folder / "empty-pycache"),
            "XDG_CACHE_HOME": str(folder / "empty-cache"),
        }
        cold = _setup(cold_env)
        results.update(
            setup_s_cached=cached["setup_s"],
            import_s_runner=cached["import_s"],
            setup_s_cold=cold["setup_s"],
        )
        results.update(_loop_phases())
        results.update(_memory(folder, env))
    return results


if __name__ == "__main__":
    json.dump(bench_speed(), sys.stdout, indent=2)
