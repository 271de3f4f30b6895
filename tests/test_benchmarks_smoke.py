"""The benchmarks run end to end on shortened inputs and report their keys (no timing asserts:
timing belongs in `mjdrive bench`)."""

from __future__ import annotations

import math

import pytest

from mjdrive.benchmarks.bench_acc import bench_acc
from mjdrive.benchmarks.bench_robustness import bench_robustness


@pytest.mark.slow
def test_robustness_run_stays_finite():
    out = bench_robustness(duration_s=5.0)
    assert out["robustness_non_finite_ticks"] == 0.0
    assert abs(out["robustness_simulated_s"] - 5.0) < 1e-6 and out["robustness_distance_m"] > 50.0


@pytest.mark.slow
def test_acc_bench_reports_the_contract_keys():
    out = bench_acc(window_s=4.0)
    for key in ("nmpc_solve_ms_p50", "nmpc_solve_ms_p99", "nmpc_solve_ms_max"):
        assert math.isfinite(out[key]) and out[key] > 0.0
    assert out["nmpc_solves"] >= 15 and out["nmpc_fallbacks"] == 0.0
    assert out["nmpc_gear_step_solves"] >= 15
    for prefix in ("economic", "economic_s2", "economic_s2a"):  # 1, 2 SQP iterations; 2 applied
        assert out[f"{prefix}_gear_step_solves"] >= 15
        assert 0.0 < out[f"{prefix}_solve_ms_p99"] <= out[f"{prefix}_gear_step_solve_ms_max"]


@pytest.mark.slow
def test_road_bench_reports_every_length():
    from mjdrive.benchmarks.bench_road import bench_road

    out = bench_road(lengths_km=(1, 10), drive_steps=50)
    for km in (1, 10):
        for key in ("road_build_s", "road_load_peak_mb", "road_plant_build_peak_mb"):
            assert math.isfinite(out[f"{key}_{km}km"]) and out[f"{key}_{km}km"] > 0.0
    assert out["road_model_geoms_1km"] == out["road_model_geoms_10km"]
    assert out["road_contact_height_error_m"] < 1e-4
    assert out["road_tiles_pieces_1km"] > 100
