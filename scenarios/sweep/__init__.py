"""Campaigns: `mjdrive sweep SPEC.toml` and `mjdrive.sweep(...)` run a scenario over axes of
its keys on Dask distributed and report the statistics of every metric.

spec.py (the spec and its expansion into runs), derive.py (keys computed from others),
task.py (one run in a worker), engine.py (the cluster, progress, resume), outputs.py (journal,
table, summary), report.py (report.png), recording.py (`--record worst:K`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mjdrive.scenarios.sweep.spec import SweepSpec, load_spec, parse_spec

__all__ = ["SweepSpec", "load_spec", "parse_spec", "sweep"]


def sweep(
    spec: str | Path | SweepSpec | dict[str, Any],
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    record: str | None = None,
    quick: bool = False,
    progress: bool = False,
):
    """Run a campaign; returns a `SweepResult` (folder, pyarrow table, summary dict).

    `spec` is a built-in name (`robust-est-road`), a spec file, a parsed `SweepSpec` or the
    spec as a dict (the TOML's tables); `quick` applies its `quick_set`/`quick_samples`;
    `out` defaults to `runs/sweeps/NAME`.
    """
    from mjdrive.scenarios.sweep.engine import run_sweep

    if isinstance(spec, dict):
        spec = parse_spec(spec, source="mjdrive.sweep(spec=...)")
    elif not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    if quick:
        spec = spec.shortened()
    folder = Path(out) if out is not None else Path("runs") / "sweeps" / spec.name
    return run_sweep(
        spec,
        out=folder,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        record=record,
        progress=progress,
    )
