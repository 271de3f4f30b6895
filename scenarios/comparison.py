"""Runs one scenario once per value of a compared key (`[compare]`), on the same road, traffic
and seed, into sub-folders, and merges the metrics with a suffix per label:

    [compare]
    key = "stack.longitudinal"
    values = ["acc-lq", "acc-nmpc", "acc-nmpc-gear"]
    labels = ["lq", "nmpc", "nmpc_gear"]

writes `<folder>/<label>/` (each a complete run folder) and `<folder>/metrics.json` with every
metric as `<metric>_<label>` plus, when the labels include them, the issue-8 contract keys
`fuel_saving_pct` (nmpc against lq), `gear_extra_saving_pct` (nmpc_gear against nmpc) and
`braking_lead_s` (median of t_lq - t_nmpc over matched braking onsets, sec. 5.4.3).
Without `[compare]` it is one run. Every run gets the traffic metrics of
`scenarios.traffic_metrics`. All runs are built (and so validated) before the first starts.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

from mjdrive.scenarios.config import ScenarioError, to_toml
from mjdrive.scenarios.outputs import (
    RunOutputs,
    prepare_output_folder,
    run_built,
    write_outputs,
)
from mjdrive.scenarios.run_end import DESCRIPTIONS
from mjdrive.scenarios.run_folder import atomic_write, claim_folder, remove_stale, write_json
from mjdrive.scenarios.runner import ScenarioRun
from mjdrive.scenarios.traffic_metrics import brake_onsets_s

CONTRACT_KEYS = (
    "fuel_g", "gap_err_rms_m", "rel_speed_rms_mps", "min_time_gap_s", "min_gap_m",
    "peak_jerk_mps3", "speed_fluctuation_kph", "nmpc_solve_ms_p99",
)  # fmt: skip


def variant(scenario: dict[str, Any], key: str, value: Any, label: str) -> dict[str, Any]:
    """A copy of `scenario` with the dotted `key` set to `value` (the key must exist and keep
    its type), named `<name>-<label>`, without its `[compare]` table."""
    out = copy.deepcopy(scenario)
    node, parts = out, key.split(".")
    for part in parts[:-1]:
        if not isinstance(node.get(part), dict):
            raise ScenarioError(f"scenario: 'compare.key' = '{key}' is not a scenario key")
        node = node[part]
    if parts[-1] not in node or isinstance(node[parts[-1]], dict):
        raise ScenarioError(f"scenario: 'compare.key' = '{key}' is not a scenario key")
    current = node[parts[-1]]
    numeric = isinstance(current, float) and isinstance(value, int | float)
    if not (numeric or isinstance(value, type(current))) or isinstance(value, bool) != isinstance(
        current, bool
    ):
        raise ScenarioError(
            f"scenario: 'compare.values' entry {value!r} must have the type of '{key}' "
            f"({type(current).__name__})"
        )
    node[parts[-1]] = float(value) if numeric else value
    out["name"] = f"{scenario['name']}-{label}"
    out["compare"] = {"key": "", "values": [], "labels": []}
    return out


def _plan(scenario: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    compare = scenario.get("compare") or {}
    key = compare.get("key", "")
    if not key:
        return [("", scenario)]
    values, labels = compare.get("values", []), compare.get("labels", []) or []
    if not values:
        raise ScenarioError("scenario: 'compare.values' must list at least one value")
    if labels and len(labels) != len(values):
        raise ScenarioError(
            f"scenario: 'compare.labels' needs one label per value ({len(values)}), "
            f"got {len(labels)}"
        )
    labels = labels or [str(v) for v in values]
    if len(set(labels)) != len(labels) or not all(
        isinstance(lb, str) and lb and "/" not in lb for lb in labels
    ):
        raise ScenarioError(f"scenario: 'compare.labels' must be distinct names, got {labels}")
    return [(lb, variant(scenario, key, v, lb)) for lb, v in zip(labels, values, strict=True)]


def _finish(run: ScenarioRun, folder: Path, *, record: bool):
    """Write the run's outputs (with its traffic metrics); returns (outputs, trace)."""
    outputs = write_outputs(folder, run.last_result, record=record)
    return outputs, outputs.trace


def _saving_pct(base: float, new: float) -> float:
    return 100.0 * (base - new) / base if base > 0.0 else math.nan


def merge_metrics(runs: dict[str, dict[str, float]], onsets: dict[str, tuple]) -> dict[str, float]:
    """`<metric>_<label>` for every run, plus the cross-run contract keys."""
    from mjdrive.control.acc_evaluation import braking_lead_s  # the ACC stack: only when compared

    out: dict[str, float] = {
        "run_completed": min(m["run_completed"] for m in runs.values()),
        "simulated_s": sum(m["simulated_s"] for m in runs.values()),
        "wall_time_s": sum(m["wall_time_s"] for m in runs.values()),
    }
    out["real_time_factor"] = out["simulated_s"] / out["wall_time_s"] if out["wall_time_s"] else 0
    for label, metrics in runs.items():
        for key, value in metrics.items():
            out[f"{key}_{label}"] = value
    fuel = {label: m.get("fuel_g", math.nan) for label, m in runs.items()}
    if "lq" in runs and "nmpc" in runs:
        out["fuel_saving_pct"] = _saving_pct(fuel["lq"], fuel["nmpc"])
        out["braking_lead_s"] = braking_lead_s(onsets["lq"], onsets["nmpc"])
    if "nmpc" in runs and "nmpc_gear" in runs:
        out["gear_extra_saving_pct"] = _saving_pct(fuel["nmpc"], fuel["nmpc_gear"])
    if "lq" in runs and "nmpc_gear" in runs:
        out["fuel_saving_gear_pct"] = _saving_pct(fuel["lq"], fuel["nmpc_gear"])
        out["braking_lead_gear_s"] = braking_lead_s(onsets["lq"], onsets["nmpc_gear"])
    if "lq" in runs and "economic" in runs:  # issue 19: the economic NMPC against the LQ
        out["fuel_saving_economic_pct"] = _saving_pct(fuel["lq"], fuel["economic"])
        out["braking_lead_economic_s"] = braking_lead_s(onsets["lq"], onsets["economic"])
    return out


def _summary(scenario: dict[str, Any], metrics: dict[str, float], folder: Path, labels) -> str:
    lines = [
        f"mjdrive run {scenario['name']}: {len(labels)} runs ({', '.join(labels)}), "
        f"{'completed' if metrics['run_completed'] else 'INTERRUPTED'}",
        f"  {metrics['simulated_s']:.1f} s simulated in {metrics['wall_time_s']:.1f} s",
    ]
    for label in labels:
        reason = metrics.get(f"end_reason_{label}", "duration")
        if reason in DESCRIPTIONS:
            lines.append(f"  {label}: ended early: {DESCRIPTIONS[reason]} (end_reason = {reason})")
    for key in ("fuel_saving_pct", "gear_extra_saving_pct", "braking_lead_s",
                "fuel_saving_economic_pct"):  # fmt: skip
        if key in metrics:
            lines.append(f"  {key:<32} {metrics[key]: .4g}")
    for key in CONTRACT_KEYS:
        for label in labels:
            name = f"{key}_{label}"
            if name in metrics:
                lines.append(f"  {name:<32} {metrics[name]: .4g}")
    lines.append(f"  outputs: {folder}/ (metrics.json; one run folder per label)")
    lines.append(f"  view them together: mjdrive view {folder}")
    return "\n".join(lines)


def run_comparison(
    scenario: dict[str, Any],
    folder: Path,
    *,
    progress=None,
    record: bool = True,
    background_report: bool = False,
) -> RunOutputs:
    """Run the scenario once per `[compare]` value (or once without `[compare]`);
    `background_report` as in `run_built` (a single run only)."""
    folder = Path(folder)
    plan = _plan(scenario)
    runs = [(label, ScenarioRun(sub)) for label, sub in plan]  # validates everything first
    if plan[0][0] == "":
        return run_built(
            runs[0][1],
            folder,
            progress=progress,
            record=record,
            background_report=background_report,
        )
    return run_labelled(scenario, runs, folder, progress=progress, record=record)


def run_labelled(
    scenario: dict[str, Any],
    runs: list,
    folder: Path,
    *,
    progress=None,
    record: bool = True,
    keep: dict[str, RunOutputs] | None = None,
) -> RunOutputs:
    """Run built `(label, ScenarioRun)` pairs into `<folder>/<label>/` and merge their metrics
    (the folder claimed for the whole comparison); `keep`, when given, collects each label's
    outputs (with its trace)."""
    folder = Path(folder)
    with claim_folder(folder):
        return _run_all(scenario, folder, runs, progress=progress, record=record, keep=keep)


def _run_all(
    scenario, folder: Path, runs, *, progress, record: bool, keep: dict | None
) -> RunOutputs:
    """The comparison's runs one after the other into `<folder>/<label>/` (folder claimed)."""
    atomic_write(folder / "run.toml", lambda p: p.write_text(to_toml(scenario)))
    remove_stale(folder, ["run.toml", "metrics.json"])
    metrics: dict[str, dict[str, float]] = {}
    onsets: dict[str, tuple] = {}
    total = scenario["duration_s"] * len(runs)
    for i, (label, run) in enumerate(runs):
        sub = prepare_output_folder(folder / label)

        def report(t: float, _d: float, offset: float = i * scenario["duration_s"]) -> None:
            if progress is not None:
                progress(offset + t, total)

        try:
            run.run(progress=report)
        except BaseException:
            outputs, trace = _finish(run, sub, record=record)
            metrics[label], onsets[label] = outputs.metrics, brake_onsets_s(trace)
            write_json(folder / "metrics.json", merge_metrics(metrics, onsets))
            raise
        outputs, trace = _finish(run, sub, record=record)
        metrics[label], onsets[label] = outputs.metrics, brake_onsets_s(trace)
        if keep is not None:
            keep[label] = outputs
        runs[i] = (label, None)  # release the finished run's model and trace
    merged = merge_metrics(metrics, onsets)
    write_json(folder / "metrics.json", merged)
    return RunOutputs(
        folder=folder,
        metrics=merged,
        completed=bool(merged["run_completed"]),
        summary=_summary(scenario, merged, folder, list(metrics)),
    )
