"""Issue 13, points 1-7: output folders (one run at a time, whole files, one run's files only),
interrupts and SIGTERM, NaN as null, paths that resolve, runs that end at the road's or the
lead trace's end."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjdrive.scenarios.cli import main
from mjdrive.scenarios.config import ScenarioError, resolve_scenario, to_toml
from mjdrive.scenarios.run_folder import (
    LOCK_NAME,
    atomic_write,
    claim_folder,
    claimed_folder,
    json_text,
    remove_stale,
)

MJDRIVE = [sys.executable, "-m", "mjdrive.scenarios.cli"]


def _strict_json(path: Path) -> dict:
    def refuse(name: str):
        raise AssertionError(f"{path} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def _rrd_entities(path: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {str(p) for p in RrdReader(path).store().schema().entity_paths()}


# -- point 1: one run per folder ----------------------------------------------------------------
def test_a_claimed_folder_refuses_a_second_run(tmp_path: Path) -> None:
    with claim_folder(tmp_path / "x") as folder:
        assert (folder / LOCK_NAME).exists()
        busy = pytest.raises(ScenarioError, match="is in use by another mjdrive run")
        with busy, claim_folder(folder):
            pass
    assert not (tmp_path / "x" / LOCK_NAME).exists()
    with claim_folder(tmp_path / "x"):  # free again
        pass


def test_atomic_writes_use_unique_temporaries(tmp_path: Path) -> None:
    seen: list[Path] = []

    def write(p: Path) -> None:
        seen.append(p)
        p.write_text(str(len(seen)))

    atomic_write(tmp_path / "metrics.json", write)
    atomic_write(tmp_path / "metrics.json", write)
    assert seen[0] != seen[1] and seen[0].parent == tmp_path
    assert (tmp_path / "metrics.json").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_exception_leaving_a_claim_names_the_folder(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt) as caught, claim_folder(tmp_path / "r"):
        raise KeyboardInterrupt
    assert claimed_folder(caught.value) == tmp_path / "r"
    assert claimed_folder(KeyboardInterrupt()) is None


@pytest.mark.slow
def test_a_busy_folder_is_refused_by_the_cli(capsys, tmp_path: Path) -> None:
    folder = tmp_path / "busy"
    with claim_folder(folder):
        (folder / "metrics.json").write_text("{}")
        code = main(["run", "lk-offset", "--duration", "1", "--no-rerun", "--out", str(folder)])
        assert code == 2
        assert "is in use by another mjdrive run" in capsys.readouterr().err
        assert (folder / "metrics.json").read_text() == "{}"  # untouched


@pytest.mark.slow
def test_concurrent_runs_into_one_folder_stay_whole(tmp_path: Path) -> None:
    """The issue's reproduction, three times: two runs started together into one folder. Each
    either completes with whole files or is refused with a clear error; the folder holds the
    files of one run (a valid recording, its own run.toml) and no temporaries."""
    for attempt in range(3):
        folder = tmp_path / f"X{attempt}"
        procs = {
            seed: subprocess.Popen(
                [
                    *MJDRIVE,
                    "run",
                    "lk-offset",
                    "--duration",
                    "1",
                    "--seed",
                    str(seed),
                    "--out",
                    str(folder),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )  # fmt: skip
            for seed in (1, 2)
        }
        results = {seed: (p.wait(timeout=600), p.stderr.read()) for seed, p in procs.items()}
        for p in procs.values():
            p.stdout.close()
            p.stderr.close()
        ok = [seed for seed, (code, _) in results.items() if code == 0]
        for code, err in results.values():
            assert code == 0 or (code == 2 and "is in use by another mjdrive run" in err), err
        assert ok, results
        written = resolve_scenario(str(folder / "run.toml"))
        assert written["seed"] in ok
        assert _strict_json(folder / "metrics.json")["run_completed"] == 1.0
        assert "/truth/lateral_offset_m" in _rrd_entities(folder / "recording.rrd")
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            ["metrics.json", "overlay.rrd", "recording.rrd", "report.png", "run.toml"]
        )


# -- points 2 and 3: SIGTERM and Ctrl-C -----------------------------------------------------------
@pytest.mark.slow
def test_sigterm_is_handled_like_ctrl_c(tmp_path: Path) -> None:
    folder = tmp_path / "term"
    proc = subprocess.Popen(
        [*MJDRIVE, "run", "lk-offset", "--duration", "100", "--out", str(folder)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    started = time.monotonic()
    seen = ""
    while "s simulated" not in seen and time.monotonic() - started < 300:
        seen += proc.stderr.read(1)  # the progress line appears once the loop runs
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(timeout=300)
    err = seen + proc.stderr.read()
    proc.stdout.close()
    proc.stderr.close()
    assert code == 143, err
    assert f"terminated (SIGTERM); partial outputs in {folder}/" in err
    metrics = _strict_json(folder / "metrics.json")
    assert metrics["run_completed"] == 0.0 and metrics["end_reason"] == "interrupted"
    assert 0.0 < metrics["simulated_s"] < 100.0
    assert "/truth/lateral_offset_m" in _rrd_entities(folder / "recording.rrd")


def test_ctrl_c_while_building_says_nothing_was_written(capsys, tmp_path, monkeypatch) -> None:
    from mjdrive.scenarios import comparison

    def interrupted_build(self, scenario) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(comparison.ScenarioRun, "__init__", interrupted_build)
    folder = tmp_path / "never"
    assert main(["run", "lk-offset", "--out", str(folder)]) == 130
    err = capsys.readouterr().err
    assert "interrupted before the run started; nothing was written" in err
    assert "partial outputs" not in err and not folder.exists()


# -- points 4 and 5: one run's files; strict JSON ---------------------------------------------
def test_stale_run_files_are_removed(tmp_path: Path) -> None:
    for name in ("run.toml", "metrics.json", "recording.rrd", "report.png", "notes.txt"):
        (tmp_path / name).write_text("old")
    (tmp_path / "sub").mkdir()
    remove_stale(tmp_path, ["run.toml", "metrics.json"])
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "metrics.json", "notes.txt", "run.toml", "sub",
    ]  # fmt: skip


def test_metrics_json_writes_null_for_nan() -> None:
    text = json_text({"a_m": math.nan, "b_m": math.inf, "c_m": 1.5, "end_reason": "duration"})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {
        "a_m": None, "b_m": None, "c_m": 1.5, "end_reason": "duration",
    }  # fmt: skip


@pytest.mark.slow
def test_no_rerun_run_into_a_used_folder_keeps_only_its_files(capsys, tmp_path: Path) -> None:
    folder = tmp_path / "used"
    assert main(["run", "lk-offset", "--duration", "1", "--out", str(folder)]) == 0
    assert (folder / "recording.rrd").exists()
    capsys.readouterr()
    assert main(["run", "lk-offset", "--duration", "1", "--no-rerun", "--out", str(folder)]) == 0
    out = capsys.readouterr().out
    assert not (folder / "recording.rrd").exists() and not (folder / "overlay.rrd").exists()
    assert f"outputs: {folder}/ (run.toml, metrics.json, report.png)" in out


@pytest.mark.slow
def test_cf_predict_metrics_are_strict_json(tmp_path: Path) -> None:
    """The issue's example: `cf-predict --duration 5` had NaN metrics."""
    assert main(["run", "cf-predict", "--duration", "5", "--no-rerun", "--out", str(tmp_path)]) == 0
    metrics = _strict_json(tmp_path / "metrics.json")
    assert any(v is None for v in metrics.values())


# -- point 6: paths that resolve -----------------------------------------------------------------
def test_relative_road_file_on_set_is_stored_absolute(tmp_path: Path, monkeypatch) -> None:
    work = tmp_path / "work"
    work.mkdir()
    (work / "r.toml").write_text(
        'name = "r"\n[lanes]\ncount = 2\nwidth_m = 3.5\n[[plan_view]]\ntype = "line"\n'
        "length_m = 500.0\n"
    )
    monkeypatch.chdir(work)
    scenario = resolve_scenario("lk-offset", ["road.file=r.toml"])
    assert scenario["road"]["file"] == str(work / "r.toml")
    (tmp_path / "run.toml").write_text(to_toml(scenario))
    monkeypatch.chdir(tmp_path)
    again = resolve_scenario(str(tmp_path / "run.toml"))
    from mjdrive.world.road_file import load_road

    assert load_road(again["road"]["file"]).length_m == 500.0


# -- point 7: runs that end at the road's or the lead trace's end -------------------------------
@pytest.mark.slow
def test_run_ends_at_the_end_of_the_road(capsys, tmp_path: Path) -> None:
    road = tmp_path / "short.toml"
    road.write_text(
        'name = "short"\n[lanes]\ncount = 2\nwidth_m = 3.5\n[[plan_view]]\ntype = "line"\n'
        "length_m = 300.0\n"
    )
    out = tmp_path / "out"
    argv = ["run", "lk-offset", "--duration", "60", "--no-rerun", "--out", str(out)]
    assert main([*argv, "--set", f"road.file={road}"]) == 0
    console = capsys.readouterr().out
    metrics = _strict_json(out / "metrics.json")
    assert metrics["end_reason"] == "road_end" and metrics["run_completed"] == 1.0
    # from station 50 m at 100 km/h to 300 m less the car's front and the margin: about 8 s
    assert 6.0 < metrics["simulated_s"] < 10.0
    assert metrics["offset_max_abs_m"] < 1.5  # the lane keeper's 1 m step, on the road
    assert "the car reached the end of the road" in console and "end_reason = road_end" in console


@pytest.mark.slow
def test_run_ends_at_the_end_of_the_lead_trace(capsys, tmp_path: Path) -> None:
    trace = tmp_path / "short.csv"
    rows = "\n".join(f"{0.1 * k:.1f},{min(10.0, 0.2 * k):.2f}" for k in range(61))
    trace.write_text("Time,Speed1\n" + rows + "\n")
    out = tmp_path / "out"
    argv = ["run", "cf-predict", "--duration", "30", "--no-rerun", "--out", str(out)]
    assert main([*argv, "--set", f"traffic.lead_trace={trace}"]) == 0
    metrics = _strict_json(out / "metrics.json")
    assert metrics["end_reason"] == "lead_trace_end"
    assert metrics["simulated_s"] == pytest.approx(5.0, abs=0.06)  # trace 0..6 s from start 1 s
    assert "lead vehicle's measured speed trace ended" in capsys.readouterr().out
