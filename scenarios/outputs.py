"""Runs a scenario and writes its output folder: `run.toml`, `recording.rrd`, `metrics.json`,
`report.png`, `overlay.rrd` (its main quantities, for overlaying runs: `scenarios.overlay`),
and returns a one-screen summary.

Everything that can fail on bad input (scenario, road, vehicle, output folder) is checked
before the run starts, so a bad command writes nothing. The folder is locked for the run and
each file is written to a temporary name unique to the run and renamed, so a reader never sees
half a file and two runs never mix their files (`scenarios.run_folder`); files an earlier run
left that this run does not write are removed. An interrupted or failed run still writes a
valid recording and a partial `metrics.json` (with `run_completed` = 0). `metrics.json` also
says why the run ended (`end_reason`, `scenarios.run_end`) and which plant code ran
(`plant_path`, `vehicle.plant.Plant.compute_path`) and, with a lead predictor, which lead
kernels (`lead_kernels_compiled`, 1.0 or 0.0: `estimation.lead_native.compute_path`); the
other compiled parts likewise, 1.0 compiled and 0.0 the announced fallback, each only where it
applies: `estimator_compiled`, `rhsc_kernels_compiled`, `sensor_bus_compiled`,
`camera_preview_compiled`, `acc_fuel_model_compiled`.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mjdrive.scenarios.config import to_toml
from mjdrive.scenarios.metrics import compute_metrics
from mjdrive.scenarios.report_data import report_data, report_panels
from mjdrive.scenarios.report_process import ReportProcess, spare_core
from mjdrive.scenarios.run_end import describe
from mjdrive.scenarios.run_folder import (
    atomic_write,
    claim_folder,
    prepare_output_folder,
    remove_stale,
    write_json,
)
from mjdrive.scenarios.run_state import RunResult
from mjdrive.scenarios.runner import ScenarioRun
from mjdrive.scenarios.trace import Trace


@dataclass(frozen=True)
class RunOutputs:
    folder: Path
    metrics: dict[str, float | str]  # numbers, and the end_reason and plant_path names
    completed: bool
    summary: str
    trace: Trace | None = None


__all__ = [
    "RunOutputs",
    "format_summary",
    "prepare_output_folder",
    "run_built",
    "run_scenario",
    "write_outputs",
]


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


def _draw_report(
    path: Path, trace: Trace, title: str, metrics: dict[str, Any], reporter: ReportProcess | None
) -> None:
    """`report.png` by the report process if there is one, else (or if it fails: announced)
    in this process."""
    data = report_data(trace)
    if reporter is not None:
        if reporter.render(path, data=data, title=title, metrics=metrics):
            return
        print(
            f"mjdrive: the report process failed ({reporter.failure}); drawing report.png here",
            file=sys.stderr,
        )
    from mjdrive.scenarios.report import render_report  # matplotlib: imported only here

    render_report(path, data=data, title=title, metrics=metrics)


# metrics.json key <- the RunResult field naming which code ran ("compiled" or "python"): the
# dual-UKF step, the lead kernels, the RHSC's vector kernels, the sensor bus arithmetic, the
# camera's preview, the economic ACC's fuel model
COMPILED_PARTS = (
    ("estimator_compiled", "estimator_path"),
    ("lead_kernels_compiled", "lead_path"),
    ("rhsc_kernels_compiled", "lateral_path"),
    ("sensor_bus_compiled", "sensor_path"),
    ("camera_preview_compiled", "camera_path"),
    ("acc_fuel_model_compiled", "longitudinal_path"),
)


def write_outputs(
    folder: Path, result: RunResult, *, record: bool = True, reporter: ReportProcess | None = None
) -> RunOutputs:
    """Write a run's files (atomically each); `reporter`, if given, draws `report.png`."""
    scenario = result.scenario
    metrics = run_metrics(result)
    metrics["end_reason"] = result.end_reason
    metrics["plant_path"] = result.plant_path
    for key, attribute in COMPILED_PARTS:  # 1.0: compiled, 0.0: the announced fallback
        path = getattr(result, attribute)
        if path:  # "": the part does not apply to this run
            metrics[key] = float(path == "compiled")
    atomic_write(folder / "run.toml", lambda p: p.write_text(to_toml(scenario)))
    write_json(folder / "metrics.json", metrics)
    written = ["run.toml", "metrics.json"]
    if record:
        from mjdrive.scenarios.overlay import write_overlay  # rerun: imported only to record
        from mjdrive.scenarios.recording import write_recording

        written.append("recording.rrd")
        atomic_write(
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
        written.append("overlay.rrd")
        atomic_write(
            folder / "overlay.rrd",
            lambda p: write_overlay(p, trace=result.trace, scenario=scenario),
        )
    if len(result.trace) > 1:
        written.append("report.png")
        atomic_write(
            folder / "report.png",
            lambda p: _draw_report(p, result.trace, scenario["name"], metrics, reporter),
        )
    remove_stale(folder, written)
    return RunOutputs(
        folder=folder,
        metrics=metrics,
        completed=result.completed,
        summary=format_summary(scenario, metrics, folder, result, written),
        trace=result.trace,
    )


def run_scenario(
    scenario: dict[str, Any], folder: Path, *, progress=None, record: bool = True
) -> RunOutputs:
    """Build (validating everything), run, and write outputs even if the run is interrupted."""
    return run_built(ScenarioRun(scenario), folder, progress=progress, record=record)


def run_built(
    run: ScenarioRun,
    folder: Path,
    *,
    progress=None,
    record: bool = True,
    background_report: bool = False,
) -> RunOutputs:
    """Run an already built (so validated) run and write its outputs, interrupted or not.
    `background_report`: start the report process (`scenarios.report_process`) before the run,
    so that its matplotlib import overlaps the simulation (if a second core is there)."""
    with claim_folder(folder), contextlib.ExitStack() as stack:
        reporter = None
        if background_report and spare_core():
            reporter = stack.enter_context(ReportProcess())
            progress = _handing_panels(run, reporter, progress)
        try:
            run.run(progress=progress)
        except BaseException:
            write_outputs(folder, run.last_result, record=record, reporter=reporter)
            raise
        return write_outputs(folder, run.last_result, record=record, reporter=reporter)


def _handing_panels(run: ScenarioRun, reporter: ReportProcess, progress):
    """`progress`, which also hands the report process the report's panels at the first call
    that finds a closed row in the trace, so the child draws the figure once ahead."""

    def hook(now_s: float, duration_s: float) -> None:
        if not reporter.prepared and run.last_result is not None:
            trace = run.last_result.trace
            if len(trace) > 1:  # the first row is closed: its channels are the columns
                reporter.prepare(report_panels(trace))
        if progress is not None:
            progress(now_s, duration_s)

    return hook


def format_summary(
    scenario: dict[str, Any],
    metrics: dict[str, Any],
    folder: Path,
    result: RunResult,
    written: list[str],
) -> str:
    status = "completed" if result.completed else "INTERRUPTED: " + result.error
    if result.completed and result.end_reason != "duration":
        status = describe(
            result.end_reason, simulated_s=result.simulated_s, duration_s=scenario["duration_s"]
        )
    lines = [
        f"mjdrive run {scenario['name']}: {status}",
        f"  {metrics['simulated_s']:.1f} s simulated in {metrics['wall_time_s']:.1f} s "
        f"(real-time factor {metrics['real_time_factor']:.1f}; plant: {result.plant_path})",
    ]
    keys = [
        k
        for k in metrics
        if k not in ("run_completed", "simulated_s", "wall_time_s", "real_time_factor")
        and isinstance(metrics[k], float)
    ]
    for key in sorted(keys)[:40]:
        lines.append(f"  {key:<32} {metrics[key]: .4g}")
    if len(keys) > 40:
        lines.append(f"  ... {len(keys) - 40} more in metrics.json")
    lines.append(f"  outputs: {folder}/ ({', '.join(written)})")
    return "\n".join(lines)
