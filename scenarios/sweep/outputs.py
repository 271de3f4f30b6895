"""A campaign's folder: the journal, runs.parquet / runs.csv, summary.json and sweep.toml.

Every finished run is appended at once to `runs.jsonl` (one JSON object a line, flushed and
fsynced), so a campaign killed at any point keeps every run it finished; `--resume` reads it
back (a torn last line is ignored). The table (`runs.parquet`, by pyarrow, and the same as
`runs.csv`) is rebuilt from the journal every few runs and at the end, sorted by run id, each
file written to a temporary name and renamed.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from mjdrive.scenarios.config import ScenarioError

JOURNAL = "runs.jsonl"
# Columns that are not metrics (the axes are the spec's keys; see `metric_names`).
BOOKKEEPING = (
    "run_id", "status", "reason", "warnings", "wall_time_s", "loop_time_s", "worker_pid",
    "spec_hash", "scenario_toml", "run_completed", "simulated_s", "real_time_factor",
)  # fmt: skip


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    _atomic(path, lambda p: p.write_text(text))


class Journal:
    """Append-only record of finished runs (the campaign's source of truth)."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / JOURNAL

    def read(self, spec_hash: str) -> list[dict[str, Any]]:
        if not self.path.is_file():
            return []
        text = self.path.read_text()
        if text and not text.endswith("\n"):  # drop a torn last line before appending more
            text = text[: text.rfind("\n") + 1]
            write_text(self.path, text)
        rows = []
        for line in text.splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # the torn last line of a killed campaign
            if row.get("spec_hash") != spec_hash:
                raise ScenarioError(
                    f"{self.path}: holds runs of another spec (hash {row.get('spec_hash')}, "
                    f"this spec {spec_hash}); use another --out"
                )
            rows.append(row)
        return rows

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a") as handle:
            handle.write(json.dumps(row, sort_keys=True, default=_json_default) + "\n")
            handle.flush()
            os.fsync(handle.fileno())


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")


def _column(values: list[Any]) -> pa.Array:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.bool_())
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        if all(isinstance(v, int) for v in present):
            return pa.array(values, type=pa.int64())
        return pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def rows_to_table(rows: list[dict[str, Any]], axis_keys: list[str]) -> pa.Table:
    """One row per run, sorted by run id: bookkeeping, the axes, then every metric (sorted);
    a metric a run lacks is NaN."""
    rows = sorted(rows, key=lambda r: r["run_id"])
    first = ["run_id", "status", "reason", *axis_keys]
    metrics = sorted({k for r in rows for k in r} - set(first) - {"scenario_toml"})
    names = [*first, *metrics, "scenario_toml"]
    return pa.table({n: _column([r.get(n) for r in rows]) for n in names})


def write_table(folder: Path, rows: list[dict[str, Any]], axis_keys: list[str]) -> pa.Table:
    table = rows_to_table(rows, axis_keys)
    _atomic(folder / "runs.parquet", lambda p: pq.write_table(table, p))
    _atomic(folder / "runs.csv", lambda p: pa_csv.write_csv(table, p))
    return table


def metric_names(table: pa.Table, axis_keys: list[str]) -> list[str]:
    """Numeric columns that are metrics (not bookkeeping, not axes)."""
    skip = set(BOOKKEEPING) | set(axis_keys)
    return [
        name
        for name in table.column_names
        if name not in skip and pa.types.is_floating(table.schema.field(name).type)
    ]


def summarise(table: pa.Table, axis_keys: list[str], spec_hash: str) -> dict[str, Any]:
    """Per metric over the completed runs: count, mean, std, p5/p50/p95, min/max with their
    run ids, non-finite count; and the failures (run id, status, reason)."""
    status = table.column("status").to_pylist()
    run_ids = table.column("run_id").to_pylist()
    completed = np.array([s == "completed" for s in status])
    metrics = {}
    for name in metric_names(table, axis_keys):
        values = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)
        ok = completed & np.isfinite(values)
        entry: dict[str, Any] = {
            "count": int(ok.sum()),
            "non_finite": int((completed & ~np.isfinite(values)).sum()),
        }
        if ok.any():
            v, ids = values[ok], np.asarray(run_ids)[ok]
            p5, p50, p95 = np.percentile(v, [5.0, 50.0, 95.0])
            entry.update(
                mean=float(v.mean()), std=float(v.std()), p5=float(p5), p50=float(p50),
                p95=float(p95), min=float(v.min()), min_run=int(ids[np.argmin(v)]),
                max=float(v.max()), max_run=int(ids[np.argmax(v)]),
            )  # fmt: skip
        metrics[name] = entry
    reasons = table.column("reason").to_pylist()
    failures = [
        {"run_id": i, "status": s, "reason": r}
        for i, s, r in zip(run_ids, status, reasons, strict=True)
        if s != "completed"
    ]
    has_warnings = "warnings" in table.column_names
    announced = table.column("warnings").to_pylist() if has_warnings else [None] * len(run_ids)
    warned = [{"run_id": i, "warnings": w} for i, w in zip(run_ids, announced, strict=True) if w]
    return {
        "spec_hash": spec_hash,
        "runs": len(status),
        "completed": int(completed.sum()),
        "ended_early": status.count("ended_early"),
        "failed": status.count("failed"),
        "failures": failures,
        "warned": len(warned),
        "warnings": warned,
        "metrics": metrics,
    }


def write_summary(folder: Path, summary: dict[str, Any]) -> None:
    write_text(folder / "summary.json", json.dumps(summary, indent=2, sort_keys=True) + "\n")
