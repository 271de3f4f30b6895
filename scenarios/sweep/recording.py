"""`--record worst:K[:METRIC]`: after a campaign, re-run its K worst completed runs with
recordings, through `mjdrive run`'s own path (`scenarios.outputs.run_scenario`), into
`<out>/worst/run-NNNNN/` (recording.rrd, metrics.json, report.png, run.toml).

METRIC defaults to the spec's `worst`; "worst" is the spec's `worst_is` for that metric
(largest, smallest or largest magnitude) and the largest magnitude for any other metric.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.sweep.spec import SweepSpec


@dataclass(frozen=True)
class WorstCases:
    count: int
    metric: str
    worst_is: str


def parse_record(text: str, spec: SweepSpec) -> WorstCases:
    kind, _, rest = text.partition(":")
    count_text, _, metric = rest.partition(":")
    if kind != "worst" or not count_text.isdigit() or int(count_text) < 1:
        raise ScenarioError(f"--record '{text}': expected worst:K or worst:K:METRIC (K >= 1)")
    metric = metric or spec.worst
    if not metric:
        raise ScenarioError(
            f"--record '{text}': the spec names no 'sweep.worst' metric; use worst:K:METRIC"
        )
    worst_is = spec.worst_is if metric == spec.worst else "abs"
    return WorstCases(int(count_text), metric, worst_is)


def worst_run_ids(table, worst: WorstCases) -> list[int]:
    if worst.metric not in table.column_names:
        raise ScenarioError(
            f"--record: no metric '{worst.metric}' in the table (metrics are the columns of "
            "runs.csv)"
        )
    status = np.array(table.column("status").to_pylist())
    values = np.asarray(table.column(worst.metric).to_numpy(zero_copy_only=False), dtype=float)
    ids = np.asarray(table.column("run_id").to_pylist())
    ok = (status == "completed") & np.isfinite(values)
    score = {"max": values, "min": -values, "abs": np.abs(values)}[worst.worst_is]
    order = np.argsort(-score[ok], kind="stable")
    return [int(i) for i in ids[ok][order][: worst.count]]


def record_worst(
    folder: Path, table, payloads: list[dict[str, Any]], worst: WorstCases
) -> list[Path]:
    from mjdrive.scenarios.outputs import run_scenario

    by_id = {p["run_id"]: p["scenario"] for p in payloads}
    folders = []
    for run_id in worst_run_ids(table, worst):
        target = folder / "worst" / f"run-{run_id:05d}"
        run_scenario(by_id[run_id], target, record=True)
        folders.append(target)
    return folders
