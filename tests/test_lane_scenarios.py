"""Thesis ch. 3 on the MuJoCo plant: shortened lk-offset and lk-bank runs, and model-check."""

import json

import numpy as np
import pytest

from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.outputs import run_scenario
from mjdrive.scenarios.studies.lane_rows import overshoot_m, settling_time_s
from mjdrive.scenarios.studies.model_check_run import run_model_check_scenario


def test_settling_time_helper():
    t = np.arange(0.0, 10.0, 0.5)
    offset = np.where(t < 3.0, 1.0 - t / 3.0, 0.02 * np.sin(t))
    assert settling_time_s(t, offset, band_m=0.1) == pytest.approx(3.0)
    assert np.isnan(settling_time_s(t, np.ones_like(t), band_m=0.1))
    assert overshoot_m(np.array([1.0, 0.2, -0.07, 0.0])) == pytest.approx(0.07)


@pytest.mark.slow
def test_lk_offset_settles_from_one_metre(tmp_path):
    scenario = resolve_scenario("lk-offset", ["duration_s=10"])
    out = run_scenario(scenario, tmp_path / "offset", record=False)
    m = out.metrics
    assert out.completed and m["offset_max_abs_m"] == pytest.approx(1.0, abs=0.02)
    late = resolve_scenario("lk-offset", ["duration_s=10", "metrics.settle_s=5.0"])
    late_m = run_scenario(late, tmp_path / "late", record=False).metrics
    # after 5 s the car holds the lane centre within the camera's noise
    assert late_m["offset_max_abs_m"] < 0.12 and abs(late_m["offset_mean_m"]) < 0.06
    assert late_m["steering_wheel_max_deg"] - late_m["steering_wheel_min_deg"] < 6.0
    assert (tmp_path / "offset" / "report.png").is_file()


@pytest.mark.slow
def test_bank_information_removes_the_steady_offset(tmp_path):
    sets = ["duration_s=30"]  # reaches station ~880 m: inside the steady arc (650 m ...)
    with_est = run_scenario(resolve_scenario("lk-bank", sets), tmp_path / "a", record=False)
    without = run_scenario(resolve_scenario("lk-bank-nobank", sets), tmp_path / "b", record=False)
    a, b = with_est.metrics["offset_ss_mean_m"], without.metrics["offset_ss_mean_m"]
    assert abs(a) <= 0.05
    # the left curve's bank lowers its inside (left) edge; unmodelled, gravity pulls the car left
    assert b >= 0.3
    assert with_est.metrics["steer_rate_rms_degps"] < 3.0


@pytest.mark.slow
def test_model_check_shows_the_thesis_pattern(tmp_path):
    out = run_model_check_scenario(resolve_scenario("model-check"), tmp_path / "mc", quick=True)
    m = out.metrics
    assert m["pattern_passed"] == 1.0
    for v in ("20kph", "60kph", "120kph"):
        ss = m[f"yaw_rate_rms_err_degps_steady_state_{v}"]
        assert ss < 0.2 * m[f"yaw_rate_rms_degps_truth_{v}"]
    assert (
        m["yaw_rate_rms_err_degps_kinematic_120kph"]
        > 3 * m["yaw_rate_rms_err_degps_dynamic_120kph"]
    )
    assert m["yaw_rate_rms_err_degps_kinematic_20kph"] < 0.15 * m["yaw_rate_rms_degps_truth_20kph"]
    assert (
        m["yaw_rate_rms_err_degps_dynamic_euler_20kph"] > 10 * m["yaw_rate_rms_degps_truth_20kph"]
    )
    saved = json.loads((tmp_path / "mc" / "metrics.json").read_text())
    assert saved["pattern_passed"] == 1.0
    assert (tmp_path / "mc" / "report.png").stat().st_size > 10_000
    assert "steady_state" in (tmp_path / "mc" / "model_check.md").read_text()
