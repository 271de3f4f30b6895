"""The dual UKF's bank-rotation terms and roll-rate gyro (docs/dual-ukf.md §12)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from bus_samples import sensor_sample
from native_support import require_compiled
from synthetic_drive import simulate

from mjdrive.estimation import road_models as rm
from mjdrive.estimation import ukf_native
from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
from mjdrive.estimation.roll_gyro import roll_rate_update
from mjdrive.estimation.ukf import VectorisedUkf
from mjdrive.models.params import load_vehicle

PARAMS = load_vehicle("sedan")
PLAIN = rm.ModelConstants.from_params(PARAMS)
ROT = rm.ModelConstants.from_params(PARAMS, bank_rotation=True)
INPUTS = rm.LateralInputs(road_wheel_angle_rad=0.01, vx_mps=46.0)


def test_constants_off_by_default_and_from_the_cg_height():
    assert PLAIN.bank_height_m == 0.0
    assert ROT.bank_height_m == PARAMS.chassis.cg_height_m


def test_rotation_terms_in_the_lateral_derivatives():
    """The tyres slip on vy + h p (state vy = v_rel - h p); the kinematics are unchanged."""
    rng = np.random.default_rng(5)
    x = rng.normal(0.0, [0.3, 0.2, 0.5, 0.6, 0.02, 0.05], size=(8, 6))
    d_plain = rm.lateral_derivatives(x, inputs=INPUTS, c=PLAIN)[0]
    d_rot = rm.lateral_derivatives(x, inputs=INPUTS, c=ROT)[0]
    shifted = x.copy()
    shifted[:, 0] += ROT.bank_height_m * x[:, 3]  # v_rel
    d_shift = rm.lateral_derivatives(shifted, inputs=INPUTS, c=PLAIN)[0]
    # tyre forces of v_rel; the kinematic part -r vx is the same
    np.testing.assert_allclose(d_rot[:, 0], d_shift[:, 0], rtol=1e-12)
    np.testing.assert_allclose(d_rot[:, 1], d_shift[:, 1], rtol=1e-12)
    assert not np.allclose(d_rot[:, 0], d_plain[:, 0])
    # the accelerometer sees the tyre forces of v_rel (at zero roll: the normal acceleration,
    # (omega x v)_z with the absolute lateral velocity vy, drops out)
    x[:, 4] = shifted[:, 4] = 0.0
    z_rot = rm.lateral_measurement(x, inputs=INPUTS, c=ROT)
    z_shift = rm.lateral_measurement(shifted, inputs=INPUTS, c=PLAIN)
    np.testing.assert_allclose(z_rot, z_shift, rtol=1e-12)


@pytest.fixture(scope="module")
def lib():
    kernel = ukf_native.load_kernel()
    require_compiled(kernel is not None, ukf_native.STEM)
    return kernel


def test_compiled_lateral_step_with_bank_rotation_matches_python(lib):
    cfg = DualUkfConfig()
    kwargs = dict(
        fx=lambda x, *, dt, inputs: rm.lateral_process(x, dt=dt, inputs=inputs, c=ROT),
        hx=lambda x, *, inputs: rm.lateral_measurement(x, inputs=inputs, c=ROT),
        x0=np.zeros(6),
        P0=np.eye(6),
        Q=np.diag(np.square(np.linspace(1e-3, 2e-2, 6))),
        R=np.diag(np.square([0.08, 0.005])),
        alpha=cfg.alpha,
        beta=cfg.beta,
        kappa=cfg.kappa,
        measurement_names=rm.LAT_MEASUREMENTS,
    )
    f = ukf_native.NativeUkf(model="lat", constants=ROT, lib=lib, **kwargs)
    rng = np.random.default_rng(11)
    for _ in range(100):
        x = rng.normal(0.0, [0.3, 0.2, 0.5, 0.6, 0.02, 0.05])
        a = rng.standard_normal((6, 6))
        P = 1e-3 * (a @ a.T / 6 + np.eye(6))
        inputs = rm.LateralInputs(
            road_wheel_angle_rad=0.03 * rng.standard_normal(), vx_mps=rng.uniform(5.0, 50.0)
        )
        z = rm.lateral_measurement(x[None], inputs=inputs, c=ROT)[0] + 0.05 * rng.normal(size=2)
        out = []
        for step in (VectorisedUkf.step, ukf_native.NativeUkf.step):
            f.x, f.P = x.copy(), P.copy()
            step(f, dt=0.02, inputs=inputs, z=z.copy())
            out.append((f.x.copy(), f.P.copy()))
        np.testing.assert_allclose(out[1][0], out[0][0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(out[1][1], out[0][1], rtol=1e-10, atol=1e-14)


def test_roll_rate_update_is_the_kalman_update():
    rng = np.random.default_rng(2)
    a = rng.standard_normal((6, 6))
    P = 1e-2 * (a @ a.T + np.eye(6))
    x = rng.normal(size=6)
    h = np.array([0, 0, 0, 1.0, 0, 1.0])
    z, r = 0.3, 0.01
    up = roll_rate_update(x, P, z=z, r_std=r, gate_sigma=0.0)
    s = h @ P @ h + r * r
    k = P @ h / s
    np.testing.assert_allclose(up.x, x + k * (z - h @ x), rtol=1e-12)
    np.testing.assert_allclose(up.P, P - np.outer(k, k) * s, rtol=1e-9, atol=1e-15)
    assert up.innovation_std == pytest.approx(math.sqrt(s))
    assert not up.gated
    same = roll_rate_update(x, P, z=math.nan, r_std=r, gate_sigma=5.0)
    assert same.x is x and same.P is P and not same.gated
    far = roll_rate_update(x, P, z=h @ x + 100.0, r_std=r, gate_sigma=5.0)
    assert far.gated and far.x is x


def _sample(t, roll_rate, ay):
    return sensor_sample(
        time_s=t,
        specific_force_mps2=np.array([0.0, ay, 9.81]),
        roll_rate_radps=roll_rate,
        wheel_speed_mps=np.full(4, 30.0),
    )


def test_dual_ukf_follows_a_bank_ramp_with_the_roll_gyro():
    """A road that banks at 0.2 rad/s for 1 s (a speedway's ramp is 0.7 rad/s): with the
    roll-rate gyro the bank estimate follows the ramp; the ay model alone lags it."""
    errors = {}
    for gyro in (False, True):
        ukf = DualUkf(PARAMS, DualUkfConfig(roll_rate_gyro=gyro))
        bank = 0.0
        for k in range(300):
            t = 0.01 * k
            rate = 0.2 if 1.0 <= t < 2.0 else 0.0
            bank += 0.01 * rate
            est = ukf.step(_sample(t, rate, 9.81 * math.sin(bank)))
        errors[gyro] = abs(est.bank_rad - bank)
        mid = est
    assert math.isfinite(mid.bank_rad)
    assert errors[True] < errors[False]


@pytest.mark.slow
def test_roll_rate_gyro_bias_is_observed_and_kept_out_of_the_bank():
    """A 0.3 deg/s roll-rate gyro bias (the default sensors') on the synthetic public road:
    unestimated it integrates into the bank (0.47 deg of mean error); the running mean of gyro
    minus the estimate's d(bank + roll)/dt recovers it and the bank error stays at the
    bias-free level."""
    drive = simulate(PARAMS, duration_s=70.0, rng=np.random.default_rng(7))
    bias = math.radians(-0.3)
    samples = [
        dataclasses.replace(s, roll_rate_radps=s.roll_rate_radps + bias) for s in drive.samples
    ]
    keep = drive.column("time_s") >= 30.0
    mean_error = {}
    for estimate_bias in (False, True):
        ukf = DualUkf(PARAMS, DualUkfConfig(estimate_roll_rate_bias=estimate_bias))
        bank = np.array([ukf.step(s).bank_rad for s in samples])
        mean_error[estimate_bias] = abs(np.degrees(bank - drive.column("bank_rad"))[keep].mean())
    assert ukf.roll_rate_bias_radps == pytest.approx(bias, abs=math.radians(0.06))
    assert mean_error[False] > 0.3
    assert mean_error[True] < 0.1
