"""The compiled lead kernels (`estimation.lead_native`) against their Python/numpy reference
paths on random inputs: the same numbers to the last bit (same operations, same order, IEEE
flags), and the reference path when the library is unavailable."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.estimation import lead_native
from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.estimation.lead_prediction import (
    PredictionConfig,
    predict_all,
    predict_car_following,
    predict_car_following_reference,
    predict_constant_acceleration,
    predict_constant_speed,
)
from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadEstimate, LeadUkfConfig, adaptive_config


@pytest.fixture(scope="module")
def lib():
    lib = lead_native.library()
    require_compiled(lib is not None, lead_native.STEM)
    return lib


def _sigma_rows(ukf: LeadUkf, rng: np.random.Generator, rows: int = 41) -> np.ndarray:
    """Random augmented states around a car-following operating point, with stops (v near
    0), closing and opening gaps, negative distance errors and AFs across their band."""
    X = np.empty((rows, ukf.n))
    X[:, 0] = rng.uniform(-0.5, 35.0, rows)  # v_f (some below 0: the floor)
    X[:, 1] = rng.uniform(-6.0, 3.0, rows)
    X[:, 2] = rng.uniform(-2.0, 80.0, rows)
    X[:, 3] = rng.uniform(-6.0, 6.0, rows)
    X[:, 4] = rng.uniform(-5.0, 2.5, rows)
    X[:, 5] = rng.normal(0.0, 1.0, rows)
    X[:, 6] = rng.normal(0.0, 1.0, rows)
    X[:, 7:9] = rng.uniform(0.05, 5.0, (rows, 2))
    if ukf.nc > 9:
        X[:, 9] = rng.uniform(0.3, 3.0, rows)
    for j in range((ukf.n - ukf.nc) // 4):
        base = ukf.nc + 4 * j
        X[:, base] = X[:, 0] + rng.normal(0.0, 1.0, rows)
        X[:, base + 1] = X[:, 2] + rng.normal(0.0, 3.0, rows)
        X[:, base + 2] = X[:, 3] + rng.normal(0.0, 1.0, rows)
        X[:, base + 3] = X[:, 4] + rng.normal(0.0, 0.5, rows)
    X[:3, 0] = [0.0, 1e-3, -0.0]  # at and near standstill
    return X


CONFIGS = {
    "default": LeadUkfConfig(),
    "no-delay": LeadUkfConfig(reaction_delay_s=0.0),
    "one-step-delay": LeadUkfConfig(reaction_delay_s=0.2),
    "three-step-delay": LeadUkfConfig(reaction_delay_s=0.6),
    "adaptive": adaptive_config(),
    "adaptive-no-delay": dataclasses.replace(adaptive_config(), reaction_delay_s=0.0),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("with_ff", [True, False])
def test_propagate_matches_the_numpy_reference(lib, name: str, with_ff: bool) -> None:
    params = CarFollowingParams(time_headway_s=1.2, distance_negative_weight=1.7)
    ukf = LeadUkf(params=params, config=CONFIGS[name])
    assert ukf._propagator is not None
    rng = np.random.default_rng(zlib.crc32(f"{name}-{with_ff}".encode()))
    for _ in range(20):
        X = _sigma_rows(ukf, rng)
        np.testing.assert_array_equal(
            ukf.propagate(X, with_ff=with_ff), ukf.propagate_reference(X, with_ff=with_ff)
        )


def _random_estimate(rng: np.random.Generator, n_pending: int, tau_h: float) -> LeadEstimate:
    x = np.zeros(9)
    x[0] = rng.choice([rng.uniform(0.0, 35.0), rng.uniform(0.0, 0.5)])
    x[1] = rng.uniform(-6.0, 3.0)
    x[2] = rng.uniform(0.5, 80.0)
    x[3] = rng.uniform(-8.0, 6.0)
    x[4] = rng.uniform(-6.0, 2.5)
    x[7:9] = rng.uniform(0.2, 3.0, 2)
    return LeadEstimate(
        time_s=float(rng.uniform(0.0, 100.0)), front_track_id=1, has_front_of_front=True,
        state=x, covariance=np.eye(9), pending_commands_mps2=rng.uniform(-7.0, 3.0, n_pending),
        reinitialised=False, time_headway_s=tau_h,
    )  # fmt: skip


@pytest.mark.parametrize(
    "config",
    [
        PredictionConfig(),
        PredictionConfig(substeps=7, horizon_s=3.0, reaction_delay_s=0.25),
        PredictionConfig(substeps=1, reaction_delay_s=0.0, jerk_max_mps3=10.0),
        PredictionConfig(command_period_s=0.1, reaction_delay_s=1.0, response_lag_s=0.8),
    ],
)
def test_car_following_prediction_matches_the_python_loop(lib, config) -> None:
    rng = np.random.default_rng(config.substeps)
    params = CarFollowingParams()
    for k in range(200):
        est = _random_estimate(
            rng, n_pending=1 + k % 6, tau_h=float("nan") if k % 3 else rng.uniform(0.5, 2.5)
        )
        fast = predict_car_following(est, params=params, config=config)
        ref = predict_car_following_reference(est, params=params, config=config)
        for field in ("time_s", "speed_mps", "accel_mps2", "gap_m"):
            np.testing.assert_array_equal(getattr(fast, field), getattr(ref, field), err_msg=field)


@pytest.mark.parametrize("has_ff", [True, False])
def test_predict_all_matches_the_three_reference_predictors(lib, has_ff: bool) -> None:
    rng = np.random.default_rng(11 + has_ff)
    params = CarFollowingParams()
    for k in range(300):
        est = _random_estimate(rng, n_pending=3, tau_h=float("nan") if k % 2 else 1.1)
        est = dataclasses.replace(est, has_front_of_front=has_ff)
        if k % 5 == 0:  # braking to a stop inside the horizon, the leader too
            est.state[0], est.state[1], est.state[4] = 1.0, -3.0, -4.0
        got = predict_all(est, params=params, config=CFG)
        expected = {
            "car_following": predict_car_following_reference(est, params=params, config=CFG),
            "constant_acceleration": predict_constant_acceleration(est, config=CFG),
            "constant_speed": predict_constant_speed(est, config=CFG),
        }
        assert list(got) == list(expected)
        for name, ref in expected.items():
            assert got[name].method == ref.method
            for field in ("time_s", "speed_mps", "accel_mps2", "gap_m"):
                np.testing.assert_array_equal(
                    getattr(got[name], field), getattr(ref, field), err_msg=f"{name} {field}"
                )


def test_the_reference_paths_run_without_the_library(monkeypatch) -> None:
    """No library (MJDRIVE_NO_NATIVE=1 and the like): the same results from the references."""
    rng = np.random.default_rng(5)
    est = _random_estimate(rng, n_pending=3, tau_h=float("nan"))
    expected = predict_car_following_reference(est, params=CarFollowingParams(), config=CFG)
    monkeypatch.setattr(lead_native.KERNELS, "_lib", None)
    monkeypatch.setattr(lead_native.KERNELS, "_tried", True)
    monkeypatch.setattr(lead_native, "_kernel", None)
    assert lead_native.compute_path() == "python"
    ukf = LeadUkf()
    assert ukf._propagator is None
    X = _sigma_rows(ukf, rng)
    np.testing.assert_array_equal(
        ukf.propagate(X, with_ff=True), ukf.propagate_reference(X, with_ff=True)
    )
    got = predict_car_following(est, params=CarFollowingParams(), config=CFG)
    np.testing.assert_array_equal(got.speed_mps, expected.speed_mps)


CFG = PredictionConfig()
