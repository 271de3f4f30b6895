"""The estimators' per-step kernels against the forms they replace: the lateral linear system
filled entry by entry, the Python-float sample averaging, the scalar interpolation of the
pending lead commands."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mjdrive.benchmarks.bench_estimator import _samples
from mjdrive.estimation import road_models as rm
from mjdrive.estimation.lead_prediction import interp_scalar
from mjdrive.estimation.sample_average import SampleAverager, pack
from mjdrive.models.params import load_vehicle


@pytest.fixture(scope="module")
def constants():
    return rm.ModelConstants.from_params(load_vehicle("sedan"))


def test_lateral_linear_system_equals_the_matrix_form(constants):
    """W, w equal the nested-array construction from `bicycle_matrix` (the previous code)."""
    for vx, delta in ((25.0, 0.01), (1.0, -0.2), (12.0, 0.0)):
        inputs = rm.LateralInputs(road_wheel_angle_rad=delta, vx_mps=vx, grade_rad=0.03)
        M, b = rm.bicycle_matrix(inputs=inputs, c=constants)
        i_eq = constants.roll_inertia_eq_kgm2
        W_ref = np.array(
            [
                [M[0, 0], M[0, 1], 0, 0, 0, 0, M[0, 0]],
                [M[1, 0] - vx, M[1, 1], 0, 0, 0, 0, M[1, 0]],
                [0, 0, 0, 0, 0, 0, 0],
                [0, 0, 1, 0, 0, 0, 0],
                [0, 0, 0, 0, 0, -constants.roll_stiffness_nmprad / i_eq, 0],
                [0, 0, 0, 0, 1, -constants.roll_damping_nmsprad / i_eq, 0],
            ],
            dtype=float,
        )
        W, w = rm.lateral_linear_system(inputs=inputs, c=constants)
        np.testing.assert_array_equal(W, W_ref)
        np.testing.assert_array_equal(w, [b[0], b[1], 0, 0, 0, 0, b[0]])


def test_a_given_linear_system_changes_nothing(constants):
    x = np.random.default_rng(2).normal(0.0, [0.3, 0.1, 0.05, 0.01, 0.02, 0.05], (13, 6))
    inputs = rm.LateralInputs(road_wheel_angle_rad=0.02, vx_mps=8.0, grade_rate_radps=0.01)
    system = rm.lateral_linear_system(inputs=inputs, c=constants)
    for fn, kw in ((rm.lateral_process, {"dt": 0.02}), (rm.lateral_measurement, {})):
        np.testing.assert_array_equal(
            fn(x, inputs=inputs, c=constants, system=system, **kw),
            fn(x, inputs=inputs, c=constants, **kw),
        )


def test_sample_averager_is_the_nan_aware_mean():
    """Equal to the per-channel mean of the finite values (the former numpy version), NaN for a
    channel without one; inf counts as missing."""
    samples = _samples(load_vehicle("sedan"), 3, np.random.default_rng(1))
    broken = [
        replace(samples[0], engine_torque_nm=math.nan),
        replace(samples[1], engine_torque_nm=math.nan, yaw_rate_radps=math.inf),
        replace(samples[2], engine_torque_nm=math.nan, wheel_speed_mps=np.full(4, np.nan)),
    ]
    packed = np.array([pack(s) for s in broken])
    finite = np.isfinite(packed)
    total = np.where(finite, packed, 0.0).sum(axis=0)
    count = finite.sum(axis=0)
    expected = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    avg = SampleAverager()
    for s in broken:
        avg.add(s)
    got = avg.take()
    assert isinstance(got, list) and len(got) == packed.shape[1]
    np.testing.assert_array_equal(got, expected)
    assert math.isnan(got[8])  # engine torque: no finite sample
    assert got[2] == (packed[0, 2] + packed[2, 2]) / 2.0  # yaw rate: the inf left out
    assert all(math.isnan(v) for v in avg.take())  # taken: a fresh start


def test_interp_scalar_is_numpy_interp_bit_for_bit():
    rng = np.random.default_rng(7)
    xp = [0.2 * k for k in range(4)]
    for _ in range(200):
        fp = rng.normal(0.0, 2.0, 4).tolist()
        for x in [*rng.uniform(-0.1, 0.7, 5).tolist(), 0.0, 0.2, 0.4, 0.6, 0.6 + 1e-10, 0.05 * 4]:
            assert interp_scalar(x, xp, fp) == float(np.interp(x, xp, fp))
    assert math.isnan(interp_scalar(math.nan, xp, [1.0, 2.0, 3.0, 4.0]))


def test_longitudinal_measurement_is_the_imu_model(constants):
    """The inlined accelerometer row equals `imu_longitudinal`; the force-model row shares its
    road-plane specific force."""
    x = np.random.default_rng(6).normal([20.0, 0, 0, 0, 0], [3.0, 0.5, 0.05, 0.01, 0.1], (11, 5))
    inputs = rm.LongitudinalInputs(yaw_rate_times_vy=0.03, rotating_mass_ratio=0.04)
    z = rm.longitudinal_measurement(x, inputs=inputs, c=constants)
    imu = rm.imu_longitudinal(
        x[:, 1], 0.03, 1.0, x[:, 2], constants.pitch_gradient_radpmps2, constants.gravity_mps2
    )
    np.testing.assert_array_equal(z[:, 1], imu + x[:, 4])
    road = x[:, 1] - 0.03 + constants.gravity_mps2 * np.sin(x[:, 2])
    np.testing.assert_array_equal(z[:, 2], road + 0.04 * x[:, 1])
    z4 = rm.longitudinal_measurement(x[:, :4], inputs=inputs, c=constants)
    np.testing.assert_array_equal(z4, np.c_[x[:, 0], imu])
