"""The scenario scripts of examples/ run as documented (`python examples/NAME.py`), shortened,
and `pytest examples/` runs the plugin demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def _script(name: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def _row(stdout: str, metric: str) -> list[float]:
    line = next(line for line in stdout.splitlines() if line.startswith(metric + " "))
    return [float(x) for x in line.split()[1:]]


@pytest.mark.slow
def test_lane_keeper_example(tmp_path) -> None:
    out = _script("lane_keeper_bank.py", "--duration", "3", "--out", str(tmp_path))
    header = out.splitlines()[0].split()
    assert header == ["metric", "pid", "rhsc-bank", "rhsc-nobank"]
    assert len(_row(out, "offset_max_abs_m")) == 3
    run_toml = (tmp_path / "pid" / "run.toml").read_text()
    assert 'lateral = "my_keeper:PidKeeper"' in run_toml
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["simulated_s_pid"] == pytest.approx(3.0)


@pytest.mark.slow
def test_bank_estimator_example(tmp_path) -> None:
    out = _script("bank_estimator.py", "--duration", "8", "--out", str(tmp_path))
    assert out.splitlines()[0].split() == ["metric", "dual-ukf", "bank-filter"]
    ukf, user = _row(out, "bank_err_rms_deg")
    assert 0.0 < ukf < 5.0 and 0.0 < user < 5.0  # both scored on the same drive
    run_toml = (tmp_path / "bank-filter" / "run.toml").read_text()
    assert 'estimator = "bank_filter:BankFilter"' in run_toml


@pytest.mark.slow
def test_mass_speed_study_example(tmp_path) -> None:
    out = _script(
        "mass_speed_study.py", "--duration", "2", "--masses", "1500", "1900",
        "--speeds", "90", "--out", str(tmp_path),
    )  # fmt: skip
    assert (tmp_path / "study.png").stat().st_size > 5000
    rows = [line.split() for line in out.splitlines() if line.strip()[:4].isdigit()]
    assert [(r[0], r[1]) for r in rows] == [("1500", "90"), ("1900", "90")]
    plant = (tmp_path / "m1900_v90" / "run.toml").read_text()
    assert '"chassis.mass_kg" = 1900.0' in plant


@pytest.mark.slow
def test_pytest_examples_runs_the_plugin_demo() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "examples/", "-p", "no:cacheprovider",
         "--mjdrive-duration", "3"],
        capture_output=True, text=True, cwd=ROOT, timeout=900,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "1 passed" in done.stdout
