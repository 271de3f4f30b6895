"""`report.png` drawn by the report process (issue 15: matplotlib's import beside the run):
the same file as drawn in-process, an announced in-process fallback when the child cannot start
or fails, nothing written by an unused child, and a report after Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjdrive.scenarios import report_process
from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.outputs import run_built, write_outputs
from mjdrive.scenarios.report import render_report
from mjdrive.scenarios.report_data import report_data
from mjdrive.scenarios.report_process import ReportProcess
from mjdrive.scenarios.runner import ScenarioRun

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def short_run():
    run = ScenarioRun(resolve_scenario("lk-offset", ["duration_s=2"]))
    run.run()
    return run.last_result


def test_the_report_process_draws_the_same_file_as_in_process(short_run, tmp_path) -> None:
    data = report_data(short_run.trace)
    metrics = {"offset_mean_m": 0.0123}
    with ReportProcess() as reporter:
        assert reporter.render(tmp_path / "child.png", data=data, title="t", metrics=metrics)
    render_report(tmp_path / "here.png", data=data, title="t", metrics=metrics)
    child, here = (tmp_path / "child.png").read_bytes(), (tmp_path / "here.png").read_bytes()
    assert child.startswith(PNG_MAGIC) and len(child) > 10_000
    assert child == here


@pytest.mark.parametrize(
    "ahead", ["same panels", pytest.param("other panels", marks=pytest.mark.slow)]
)
def test_panels_handed_ahead_give_the_same_file(short_run, tmp_path, ahead) -> None:
    """The child builds and warms the figure on the panels sent ahead; the file is the one
    drawn in-process, and panels that turn out different only cost the warm figure."""
    data = report_data(short_run.trace)
    panels = data.panels if ahead == "same panels" else data.panels[:3]
    with ReportProcess() as reporter:
        reporter.prepare(panels)
        assert reporter.prepared and not reporter.failure
        assert reporter.render(tmp_path / "child.png", data=data, title="t", metrics={})
    render_report(tmp_path / "here.png", data=data, title="t", metrics={})
    assert (tmp_path / "child.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_a_run_hands_its_panels_to_the_report_process(tmp_path, monkeypatch) -> None:
    handed = []

    def prepare(self, panels) -> None:
        self.prepared = True
        handed.append(panels)

    monkeypatch.setattr(ReportProcess, "prepare", prepare)
    run = ScenarioRun(resolve_scenario("lk-offset", ["duration_s=1"]))
    outputs = run_built(run, tmp_path / "run", record=False, background_report=True)
    if not report_process.spare_core():
        pytest.skip("one core: no report process")
    assert handed == [report_data(outputs.trace).panels]
    assert (tmp_path / "run" / "report.png").read_bytes().startswith(PNG_MAGIC)


@pytest.mark.parametrize(
    ("executable", "failure"),
    [("/nonexistent/python", "could not start"), ("/bin/false", "")],
)
def test_a_failed_report_process_falls_back_announced(
    short_run, tmp_path, monkeypatch, capsys, executable, failure
) -> None:
    monkeypatch.setattr(report_process.sys, "executable", executable)
    reporter = ReportProcess()
    time.sleep(0.2)  # /bin/false has exited: the job meets a closed pipe or a non-zero exit
    (tmp_path / "run").mkdir()
    outputs = write_outputs(tmp_path / "run", short_run, record=False, reporter=reporter)
    err = capsys.readouterr().err
    assert "mjdrive: the report process failed (" in err and "drawing report.png here" in err
    assert failure in reporter.failure and reporter.failure
    assert (outputs.folder / "report.png").read_bytes().startswith(PNG_MAGIC)


def test_an_unused_report_process_exits_and_writes_nothing(tmp_path) -> None:
    before = set(os.listdir(tmp_path))
    reporter = ReportProcess()
    child = reporter._child
    reporter.close()
    assert child.returncode == 0 and set(os.listdir(tmp_path)) == before
    assert not reporter.render(tmp_path / "x.png", data=None, title="", metrics={})
    assert reporter.failure == "already used" and not (tmp_path / "x.png").exists()


@pytest.mark.slow
def test_ctrl_c_on_the_terminal_still_gets_the_report(tmp_path: Path) -> None:
    """A terminal's Ctrl-C reaches the whole foreground group; the child, in its own session,
    still draws the interrupted run's report."""
    folder = tmp_path / "int"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mjdrive.scenarios.cli", "run", "lk-offset", "--duration", "100",
         "--no-rerun", "--out", str(folder)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    started, seen = time.monotonic(), ""
    while "s simulated" not in seen and time.monotonic() - started < 300:
        seen += proc.stderr.read(1)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal does
    code = proc.wait(timeout=300)
    err = seen + proc.stderr.read()
    proc.stdout.close()
    proc.stderr.close()
    assert code == 130, err
    assert "report process failed" not in err
    assert (folder / "report.png").read_bytes().startswith(PNG_MAGIC)
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]
