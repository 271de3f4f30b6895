"""mjdrive sweep: spec validation and expansion, the summary, and campaigns on an embedded
Dask cluster (2 workers: table, summary, failed rows, resume; 1 worker: the same table)."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

import mjdrive
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.sweep.outputs import rows_to_table, summarise
from mjdrive.scenarios.sweep.spec import builtin_sweep_names, expand, load_spec, parse_spec
from mjdrive.scenarios.trace import Trace

# The RHSC has a wall-clock budget (a late solve changes the run), so the test stack is LQR.
TIMING = {"wall_time_s", "loop_time_s", "real_time_factor", "worker_pid"}


def _spec(**sweep) -> dict:
    return {
        "sweep": {
            "name": "t",
            "base": "lk-curve",
            "set": ["duration_s=1.5", "metrics.settle_s=0.2", "stack.lateral=lqr"],
            "mode": "product",
            "seed": 7,
            "metrics": ["offset_rms_m"],
            "worst": "offset_rms_m",
            **sweep,
        },
        "axes": {
            "initial.speed_kph": {"grid": [60.0, 80.0], "also": ["driver.set_speed_kph"]},
            "road.name": {"grid": ["lk-curve", "no-such-road"], "labels": ["ok", "bad"]},
            "sensors.noise_scale": {"log_uniform": [0.5, 3.0]},
            "seed": {"integers": [0, 1000]},
        },
    }


def test_builtin_specs_parse_and_expand():
    assert builtin_sweep_names() == [
        "acc-pareto", "robust-acc", "robust-est-road", "robust-lk-bank",
    ]  # fmt: skip
    for name in builtin_sweep_names():
        spec = load_spec(name)
        full, quick = expand(spec), expand(spec.shortened())
        assert len(full) > len(quick) >= 2
        assert len({tuple(p.overrides) for p in full}) == len(full)  # every run differs


def test_expansion_is_deterministic_and_draws_in_range():
    spec = parse_spec(_spec(samples=3), source="t")
    a, b = expand(spec), expand(spec)
    assert [p.overrides for p in a] == [p.overrides for p in b]
    assert len(a) == 2 * 2 * 3  # grids multiply, samples per grid point
    noise = [p.columns["sensors.noise_scale"] for p in a]
    assert all(0.5 <= v <= 3.0 for v in noise) and len(set(noise)) == len(noise)
    assert {p.columns["road.name"] for p in a} == {"ok", "bad"}
    assert "driver.set_speed_kph=60.0" in a[0].overrides
    mc = expand(parse_spec(_spec(mode="monte-carlo", samples=5), source="t"))
    assert len(mc) == 5
    assert parse_spec(_spec(seed=8), source="t").hash != spec.hash


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"sweep": {"base": "lk-curve", "mode": "grid"}}, "'sweep.mode'"),
        ({"sweep": {"base": "lk-curve", "sampels": 3}}, "unknown key 'sweep.sampels'"),
        ({"sweep": {"base": "lk-curve"}, "axes": {"seed": {"uniform": [3]}}}, "axes.seed.uniform"),
        (
            {"sweep": {"base": "lk-curve"}, "axes": {"seed": {"grid": [1], "normal": [0, 1]}}},
            "exactly one of",
        ),  # fmt: skip
        (
            {"sweep": {"base": "lk-curve"}, "axes": {"derive.radius_m": {"grid": [1.0]}}},
            "not an input",
        ),  # fmt: skip
        ({"sweep": {"base": "lk-curve"}, "axes": {"s": {"log_uniform": [0, 1]}}}, "0 < lo"),
    ],
)
def test_bad_specs_name_the_key(change, message):
    with pytest.raises(ScenarioError, match=message):
        parse_spec(change, source="bad.toml")


def test_summary_statistics_and_failures():
    rows = [
        {"run_id": i, "status": "completed", "reason": "", "m": float(i), "k": 1.0}
        for i in range(1, 21)
    ]
    rows.append({"run_id": 0, "status": "failed", "reason": "RoadFileError: x"})
    rows.append({"run_id": 21, "status": "completed", "reason": "", "m": math.nan})
    summary = summarise(rows_to_table(rows, []), [], "h")
    m = summary["metrics"]["m"]
    values = np.arange(1.0, 21.0)
    assert m["count"] == 20 and m["non_finite"] == 1
    assert m["mean"] == pytest.approx(values.mean()) and m["std"] == pytest.approx(values.std())
    assert m["p95"] == pytest.approx(np.percentile(values, 95))
    assert (m["min"], m["min_run"], m["max"], m["max_run"]) == (1.0, 1, 20.0, 20)
    assert summary["failed"] == 1 and summary["failures"][0]["run_id"] == 0


def test_nonfinite_count_starts_at_each_channels_first_estimate():
    from mjdrive.scenarios.sweep.task import nonfinite_count

    trace = Trace()
    for i, est in enumerate([math.nan, 1.0, math.nan, 2.0]):
        trace.begin_row(0.1 * i)
        trace.pair("bank_deg", estimate=est, truth=0.0)
        trace.scalar("commands/throttle", math.inf if i == 3 else 0.1)
        trace.scalar("truth/x_m", math.nan)
    trace.finish()
    assert nonfinite_count(trace) == 2


def _comparable(table) -> list[dict]:
    """The table's rows without timings, NaN as None (so that equal tables compare equal)."""
    keep = [c for c in table.column_names if c not in TIMING]
    return [
        {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}
        for row in table.select(keep).to_pylist()
    ]


def _differences(a, b) -> list[tuple]:
    """(run id, column, a, b) wherever two tables differ (timings aside)."""
    rows_a, rows_b = _comparable(a), _comparable(b)
    assert [r["run_id"] for r in rows_a] == [r["run_id"] for r in rows_b]
    return [
        (ra["run_id"], k, ra.get(k), rb.get(k))
        for ra, rb in zip(rows_a, rows_b, strict=True)
        for k in sorted(set(ra) | set(rb))
        if ra.get(k) != rb.get(k)
    ]


@pytest.fixture(scope="module")
def two_worker_campaign(tmp_path_factory):
    """The small campaign on 2 workers, started from a folder holding a decoy `mjdrive`
    package on sys.path: workers must import the installed one."""
    work = tmp_path_factory.mktemp("cwd")
    (work / "mjdrive").mkdir()
    (work / "mjdrive" / "__init__.py").write_text("raise ImportError('decoy mjdrive in cwd')\n")
    out = work / "campaign"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        mp.syspath_prepend(str(work))
        result = mjdrive.sweep(_spec(samples=1), out=out, workers=2, record="worst:1")
    return result


@pytest.mark.slow
def test_two_workers_table_summary_and_failed_rows(two_worker_campaign):
    result = two_worker_campaign
    table = pq.read_table(result.folder / "runs.parquet")
    assert table.num_rows == 4 and table.column("run_id").to_pylist() == [0, 1, 2, 3]
    rows = table.to_pylist()
    for row in rows:
        if row["road.name"] == "bad":
            assert row["status"] == "failed" and row["reason"].startswith("RoadFileError")
        else:
            assert row["status"] == "completed" and row["reason"] == ""
            assert math.isfinite(row["offset_rms_m"]) and row["nonfinite_count"] == 0
            assert row["simulated_s"] == pytest.approx(1.5, abs=0.02)
    assert len({r["worker_pid"] for r in rows if r["worker_pid"]}) >= 1
    summary = json.loads((result.folder / "summary.json").read_text())
    assert summary["runs"] == 4 and summary["completed"] == 2 and summary["failed"] == 2
    good = [r["offset_rms_m"] for r in rows if r["status"] == "completed"]
    assert summary["metrics"]["offset_rms_m"]["mean"] == pytest.approx(np.mean(good))
    csv = pa_csv.read_csv(result.folder / "runs.csv")
    assert csv.column("run_id").to_pylist() == [0, 1, 2, 3]
    assert csv.column("offset_rms_m").to_pylist()[0] == pytest.approx(rows[0]["offset_rms_m"])
    assert (result.folder / "report.png").stat().st_size > 10_000
    assert "spec hash" in (result.folder / "sweep.toml").read_text()
    worst = max((r for r in rows if r["status"] == "completed"), key=lambda r: r["offset_rms_m"])
    assert [p.name for p in result.recorded] == [f"run-{worst['run_id']:05d}"]
    assert (result.recorded[0] / "recording.rrd").is_file()


@pytest.mark.slow
def test_resume_runs_only_what_is_missing(two_worker_campaign, tmp_path):
    folder = two_worker_campaign.folder
    journal = (folder / "runs.jsonl").read_text().splitlines()
    kept = [line for line in journal if json.loads(line)["run_id"] in (0, 1)]
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    (resumed / "runs.jsonl").write_text("\n".join(kept) + '\n{"run_id": 3, "sta')  # torn line
    with pytest.raises(ScenarioError, match="--resume"):
        mjdrive.sweep(_spec(samples=1), out=resumed, workers=2)
    result = mjdrive.sweep(_spec(samples=1), out=resumed, workers=1, resume=True)
    assert _differences(result.table, two_worker_campaign.table) == []
    lines = (resumed / "runs.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["run_id"] for x in lines if x.endswith("}")) == [0, 1, 2, 3]
    with pytest.raises(ScenarioError, match="another spec"):
        mjdrive.sweep(_spec(samples=1, seed=99), out=resumed, workers=1, resume=True)


@pytest.mark.slow
def test_same_table_with_one_and_two_workers(two_worker_campaign, tmp_path):
    one = mjdrive.sweep(_spec(samples=1), out=tmp_path / "one", workers=1)
    assert _differences(one.table, two_worker_campaign.table) == []


@pytest.mark.slow
def test_sweep_bench_reports_its_keys():
    from mjdrive.benchmarks.bench_sweep import bench_sweep

    out = bench_sweep(runs=3, memory_runs=4, duration_s=1.0, sample_every=2, rounds=2)
    for key in ("sweep_speedup_2_workers", "sweep_overhead_s_per_run", "sweep_worker_rss_mb_last"):
        assert math.isfinite(out[key])
    assert out["sweep_speedup_2_workers_min"] <= out["sweep_speedup_2_workers_max"]
    assert 0.0 < out["sweep_busy_share_2_workers"] <= 1.05  # summed run walls over 2 x wall
    assert out["sweep_runs_failed"] == 0.0 and out["sweep_memory_runs"] == 4.0
    assert out["sweep_worker_rss_mb_first"] > 50.0  # a worker holding MuJoCo and the stack


def test_cli_bad_spec_exits_2_and_writes_nothing(tmp_path, capsys):
    from mjdrive.scenarios.cli import main

    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nbase = "lk-curve"\n\n[axes."sensors.noize_scale"]\ngrid = [1.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "mjdrive: error:" in err and "did you mean 'sensors.noise_scale'" in err
    assert main(["sweep", "robust-acc", "--out", str(out), "--record", "best:3"]) == 2
    assert "worst:K" in capsys.readouterr().err
    assert not out.exists()


def test_a_runs_warnings_are_recorded_in_its_row_and_the_summary(monkeypatch):
    """What a run announces (a fallback, a non-converged solve) is kept with its row, even
    when the same warning was already shown once in that worker."""
    import warnings

    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.scenarios.sweep.task import run_task

    original = ScenarioRun.run

    def announcing_run(self, **kwargs):
        warnings.warn("road contact: 1 solve did not converge", RuntimeWarning, stacklevel=2)
        return original(self, **kwargs)

    monkeypatch.setattr(ScenarioRun, "run", announcing_run)
    scenario = resolve_scenario("est-flat", ["duration_s=0.2"])
    rows = [run_task({"run_id": i, "scenario": scenario, "files": {}}) for i in range(2)]
    for row in rows:
        assert row["status"] == "completed"
        assert row["warnings"] == "RuntimeWarning: road contact: 1 solve did not converge"
    rows.append({**rows[0], "run_id": 2, "warnings": ""})
    summary = summarise(rows_to_table(rows, []), [], "h")
    assert summary["warned"] == 2 and [w["run_id"] for w in summary["warnings"]] == [0, 1]
