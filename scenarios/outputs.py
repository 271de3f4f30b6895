"""Runs a scenario and writes its output folder: `run.toml`, `recording.rrd`, `metrics.json`,
`report.png`, `overlay.rrd` (its main quantities, for overlaying runs: `scenarios.overlay`),
and returns a one-screen summary.

Everything that can fail on bad input (scenario, road, vehicle, output folder) is checked
before the run starts, so a bad command writes nothing. Each file is written to a temporary
name and renamed, so a reader never sees half a file. An interrupted or failed run still
writes a valid recording and a partial `metrics.json` (with `run_completed` = 0).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mjdrive.scenarios.config import ScenarioError, to_toml
from mjdrive.scenarios.metrics import compute_metrics
from mjdrive.scenarios.overlay import write_overlay
from mjdrive.scenarios.recording import write_recording
from mjdrive.scenarios.report import write_report
from mjdrive.scenarios.runner import RunResult, ScenarioRun
from mjdrive.scenarios.trace import Trace


@dataclass(frozen=True)
class RunOutputs:
    folder: Path
    metrics: dict[str, float]
    completed: bool
    summary: str
    trace: Trace | None = None


def prepare_output_folder(folder: Path) -> Path:
    """Create the folder and prove it is writable, or raise ScenarioError."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
    except OSError as exc:
        raise ScenarioError(f"output folder '{folder}' is not writable: {exc.strerror}") from exc
    return folder


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def _traffic_metrics(result: RunResult) -> dict[str, float]:
    """Prediction and ACC metrics of a run with traffic (empty for an interrupted run whose
    partial trace lacks their channels)."""
    from mjdrive.scenarios.traffic_metrics import traffic_metrics

    try:
        return traffic_metrics(result.trace, result.scenario)
    except (ValueError, KeyError):
        if result.completed:
            raise
        return {}


def run_metrics(result: RunResult) -> dict[str, float]:
    """The metrics of a run (with its traffic metrics when it has traffic), as written to
    `metrics.json`; also what `mjdrive sweep` tabulates per run."""
    metrics = compute_metrics(
        result.trace,
        result.scenario,
        completed=result.completed,
        wall_time_s=result.wall_time_s,
        simulated_s=result.simulated_s,
    )
    if result.scenario["traffic"]:
        metrics = {**_traffic_metrics(result), **metrics}
    return metrics


def write_outputs(folder: Path, result: RunResult, *, record: bool = True) -> RunOutputs:
    scenario = result.scenario
    metrics = run_metrics(result)
    _atomic_write(folder / "run.toml", lambda p: p.write_text(to_toml(scenario)))
    _atomic_write(
        folder / "metrics.json",
        lambda p: p.write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n"),
    )
    if record:
        _atomic_write(
            folder / "recording.rrd",
            lambda p: write_recording(
                p,
                trace=result.trace,
                road=result.road,
                lane=result.lane,
                name=scenario["name"],
                scenario=scenario,
            ),
        )
        _atomic_write(
            folder / "overlay.rrd",
            lambda p: write_overlay(p, trace=result.trace, scenario=scenario),
        )
    if len(result.trace) > 1:
        _atomic_write(
            folder / "report.png",
            lambda p: write_report(p, trace=result.trace, title=scenario["name"], metrics=metrics),
        )
    return RunOutputs(
        folder=folder,
        metrics=metrics,
        completed=result.completed,
        summary=format_summary(scenario, metrics, folder, result),
        trace=result.trace,
    )


def run_scenario(
    scenario: dict[str, Any], folder: Path, *, progress=None, record: bool = True
) -> RunOutputs:
    """Build (validating everything), run, and write outputs even if the run is interrupted."""
    return run_built(ScenarioRun(scenario), folder, progress=progress, record=record)


def run_built(run: ScenarioRun, folder: Path, *, progress=None, record: bool = True) -> RunOutputs:
    """Run an already built (so validated) run and write its outputs, interrupted or not."""
    prepare_output_folder(folder)
    try:
        run.run(progress=progress)
    finally:
        outputs = write_outputs(folder, run.last_result, record=record)
    return outputs


def format_summary(
    scenario: dict[str, Any], metrics: dict[str, float], folder: Path, result: RunResult
) -> str:
    lines = [
        f"mjdrive run {scenario['name']}: "
        f"{'completed' if result.completed else 'INTERRUPTED: ' + result.error}",
        f"  {metrics['simulated_s']:.1f} s simulated in {metrics['wall_time_s']:.1f} s "
        f"(real-time factor {metrics['real_time_factor']:.1f})",
    ]
    keys = [
        k
        for k in metrics
        if k not in ("run_completed", "simulated_s", "wall_time_s", "real_time_factor")
    ]
    for key in sorted(keys)[:40]:
        lines.append(f"  {key:<32} {metrics[key]: .4g}")
    if len(keys) > 40:
        lines.append(f"  ... {len(keys) - 40} more in metrics.json")
    lines.append(f"  outputs: {folder}/ (recording.rrd, metrics.json, report.png, run.toml)")
    return "\n".join(lines)
