"""Runs a campaign on Dask distributed and writes its folder.

With no scheduler address an embedded `LocalCluster` is started: one worker process per core
(or `workers`), one thread each, listening on 127.0.0.1 only (a Dask scheduler runs whatever
it is sent). With an address (`tcp://host:8786`, `tls://...`) the campaign runs on an existing
cluster; TLS and its certificates come from Dask's configuration (README, "Campaigns").
Every run is resolved (so validated) here before the first task is sent; derived road files
are written to `<out>/roads/` and also shipped with the task, so a remote worker that cannot
see the folder writes its own copy.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mjdrive.scenarios.config import ScenarioError, _literal, resolve_scenario, to_toml
from mjdrive.scenarios.sweep import outputs as out_files
from mjdrive.scenarios.sweep.derive import derive
from mjdrive.scenarios.sweep.spec import RunPlan, SweepSpec, expand
from mjdrive.scenarios.sweep.task import run_task, warm_worker

TABLE_EVERY_RUNS, TABLE_EVERY_S = 20, 30.0


@dataclass
class SweepResult:
    folder: Path
    table: Any  # pyarrow.Table
    summary: dict[str, Any]
    wall_time_s: float
    recorded: list[Path]
    tasks_wall_s: float = 0.0  # from the cluster being up to the last run's result


def resolve_runs(spec: SweepSpec, folder: Path) -> tuple[list[dict[str, Any]], str]:
    """Each run's task payload (resolved scenario, shipped files), and the campaign hash (the
    spec and its resolved base scenario, so an edited base file is a different campaign)."""
    base = to_toml(resolve_scenario(spec.base, list(spec.fixed)))
    campaign = hashlib.sha256((spec.hash + base).encode()).hexdigest()[:16]
    payloads = [_payload(spec, plan, folder / "roads") for plan in expand(spec)]
    return payloads, campaign


def _payload(spec: SweepSpec, plan: RunPlan, roads: Path) -> dict[str, Any]:
    overrides = [*spec.fixed, *plan.overrides]
    scenario = resolve_scenario(spec.base, overrides)
    files: dict[str, str] = {}
    if spec.derive:
        extra, files = derive(spec.derive, scenario, plan.derived)
        for name in files:
            extra = [e.replace(_literal("@" + name), _literal(str(roads / name))) for e in extra]
        scenario = resolve_scenario(spec.base, [*overrides, *extra])
    scenario["name"] = f"{spec.name}-{plan.run_id:05d}"
    scenario["compare"] = {"key": "", "values": [], "labels": []}
    return {"run_id": plan.run_id, "scenario": scenario, "files": files, "columns": plan.columns}


@contextlib.contextmanager
def _without_cwd_on_path():
    """Worker processes start with the parent's sys.path (multiprocessing spawn); without the
    working directory on it they import mjdrive from the installed package, never a checkout
    or a folder that happens to be the current directory."""
    saved = list(sys.path)
    cwd = os.getcwd()
    sys.path[:] = [p for p in sys.path if p not in ("", ".", cwd)]
    try:
        yield
    finally:
        sys.path[:] = saved


@contextlib.contextmanager
def open_client(*, workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if workers is not None and workers < 1:
        raise ScenarioError(f"sweep: --workers must be >= 1, got {workers}")
    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            if workers:
                client.wait_for_workers(workers, timeout="120s")
            yield client
        return
    n = workers or os.cpu_count() or 1
    with (
        _without_cwd_on_path(),
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",  # its HTTP routes: local, on a free port
            scheduler_kwargs={"dashboard": False},
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _prepare(folder: Path, spec: SweepSpec, campaign: str, resume: bool) -> list[dict]:
    from mjdrive.scenarios.outputs import prepare_output_folder

    journal = out_files.Journal(folder)
    if journal.path.is_file() and not resume:
        raise ScenarioError(
            f"sweep: '{folder}' already holds a campaign ({out_files.JOURNAL}); "
            "add --resume to continue it or choose another --out"
        )
    prepare_output_folder(folder)
    done = journal.read(campaign)
    header = f"# campaign hash {campaign} (spec and resolved base scenario)\n"
    out_files.write_text(folder / "sweep.toml", header + spec.to_toml())
    return done


def _write_files(folder: Path, payloads: list[dict[str, Any]]) -> None:
    for payload in payloads:
        for name, text in payload["files"].items():
            path = folder / "roads" / name
            if not path.is_file():
                path.parent.mkdir(exist_ok=True)
                out_files.write_text(path, text)


def _row(payload: dict[str, Any], result: dict[str, Any], campaign: str) -> dict[str, Any]:
    return {
        **result,
        **payload["columns"],
        "spec_hash": campaign,
        "scenario_toml": to_toml(payload["scenario"]),
    }


def run_sweep(
    spec: SweepSpec,
    *,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    record: str | None = None,
    progress: bool = True,
    monitor=None,
) -> SweepResult:
    """Run every run not yet in `out`'s journal; write the table, summary and report.
    `monitor(client, rows_done)`, if given, is called after each finished run (bench)."""
    from dask.distributed import as_completed
    from tqdm import tqdm

    from mjdrive.scenarios.sweep.recording import parse_record, record_worst

    worst = parse_record(record, spec) if record else None
    payloads, campaign = resolve_runs(spec, out)
    rows = _prepare(out, spec, campaign, resume)
    _write_files(out, payloads)
    done_ids = {r["run_id"] for r in rows}
    pending = [p for p in payloads if p["run_id"] not in done_ids]
    journal, axis_keys = out_files.Journal(out), [a.key for a in spec.axes]
    started = time.perf_counter()
    bar = tqdm(total=len(payloads), initial=len(rows), unit="run", disable=not progress,
               desc=spec.name, file=sys.stderr)  # fmt: skip
    bar.set_postfix(failed=sum(r["status"] != "completed" for r in rows))
    last_table, tasks_wall = time.monotonic(), 0.0
    try:
        if pending:
            with open_client(workers=workers, scheduler=scheduler) as client:
                first = {k: pending[0][k] for k in ("run_id", "scenario", "files")}
                client.run(warm_worker, first)  # every worker, in parallel, before timing
                tasks_started = time.perf_counter()
                futures, by_key = [], {}
                for p in pending:
                    task = {k: p[k] for k in ("run_id", "scenario", "files")}
                    futures.append(client.submit(run_task, task, key=f"{campaign}-{p['run_id']}"))
                    by_key[futures[-1].key] = p
                for future in as_completed(futures):
                    row = _row(by_key[future.key], _result(future), campaign)
                    journal.append(row)
                    rows.append(row)
                    bar.update(1)
                    bar.set_postfix(failed=sum(r["status"] != "completed" for r in rows))
                    if monitor is not None:
                        monitor(client, len(rows))
                    if time.monotonic() - last_table > TABLE_EVERY_S or not (
                        len(rows) % TABLE_EVERY_RUNS
                    ):
                        out_files.write_table(out, rows, axis_keys)
                        last_table = time.monotonic()
                tasks_wall = time.perf_counter() - tasks_started
    except BaseException:
        bar.close()
        if rows:  # a killed or interrupted campaign still leaves its table and summary
            _finish(out, spec, rows, axis_keys, campaign)
        raise
    bar.close()
    table, summary = _finish(out, spec, rows, axis_keys, campaign, report=True)
    recorded = record_worst(out, table, payloads, worst) if worst else []
    wall = time.perf_counter() - started
    return SweepResult(out, table, summary, wall, recorded, tasks_wall_s=tasks_wall)


def _result(future) -> dict[str, Any]:
    """The task's row; a task Dask itself lost (its worker died, e.g. KilledWorker after a
    crash or running out of memory) is a failed row too."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - the campaign goes on; the row names the error
        run_id = int(str(future.key).rsplit("-", 1)[1])
        return {
            "run_id": run_id,
            "status": "failed",
            "reason": f"worker: {type(exc).__name__}: {exc}",
        }


def _finish(folder, spec, rows, axis_keys, campaign, *, report: bool = False):
    from mjdrive.scenarios.sweep.report import write_sweep_report

    table = out_files.write_table(folder, rows, axis_keys)
    summary = out_files.summarise(table, axis_keys, campaign)
    summary["name"] = spec.name
    out_files.write_summary(folder, summary)
    if report:
        names = out_files.metric_names(table, axis_keys)
        chosen = [m for m in spec.metrics if m in names] or names[:4]
        path = folder / "report.png"
        tmp = path.with_name(".report.partial.png")
        write_sweep_report(tmp, table, metrics=chosen, axis_keys=axis_keys, title=spec.name)
        os.replace(tmp, path)
    return table, summary
