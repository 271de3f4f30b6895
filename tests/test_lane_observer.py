"""The lane-error Kalman filter: gyro-bias estimation and heading-noise reduction."""

import math

import numpy as np
import pytest

from mjdrive.control.lane_observer import LaneFilterConfig, LaneObserver

V = 27.8


def _drive(noise_rad: float, bias_radps: float, *, seconds: float = 60.0, seed: int = 0):
    """A car held on a straight lane (true errors zero) with a biased gyro and a noisy camera
    whose heading error is a Gauss-Markov process (0.5 s), sampled at 10 Hz."""
    rng = np.random.default_rng(seed)
    obs, dt, n = LaneObserver(), 0.1, 0.0
    raw, filtered = [], []
    for k in range(int(seconds / dt)):
        decay = math.exp(-dt / 0.5)
        n = decay * n + noise_rad * math.sqrt(1 - decay**2) * rng.standard_normal()
        est = obs.step(
            dt_s=dt,
            speed_mps=V,
            sideslip_rad=0.0,
            yaw_rate_radps=bias_radps + 0.0017 * rng.standard_normal(),
            curvature_1pm=0.0,
            camera_time_s=k * dt,
            offset_m=0.02 * rng.standard_normal(),
            heading_rad=n,
        )
        raw.append(n)
        filtered.append(est.heading_error_rad)
    return obs, np.array(raw[100:]), np.array(filtered[100:])


def test_gyro_bias_is_estimated_and_heading_noise_reduced():
    obs, raw, filtered = _drive(0.002, math.radians(0.2))
    assert obs.state.gyro_bias_radps == pytest.approx(math.radians(0.2), abs=math.radians(0.05))
    assert np.std(filtered) < 0.6 * np.std(raw)
    assert abs(np.mean(filtered)) < 0.001


def test_config_rejects_non_positive_noise():
    with pytest.raises(ValueError, match="heading_meas_std_rad"):
        LaneFilterConfig(heading_meas_std_rad=0.0)


def _matrix_form_step(x, p, cfg, *, dt, v, beta, r, kappa, meas):
    """The filter in its matrix form (eq. 3.17-3.18 discretised; the Kalman update with a
    linear solve), the reference the scalar implementation is checked against."""
    f = np.array([[1.0, v * dt, -0.5 * v * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
    hr = r - v * kappa
    drive = np.array([v * dt * beta + 0.5 * v * dt * dt * hr, dt * hr, 0.0])
    q = np.diag([cfg.offset_process_std_mps**2, cfg.heading_process_std_radps**2,
                 cfg.bias_process_std_radps2**2]) * dt  # fmt: skip
    x, p = f @ x + drive, f @ p @ f.T + q
    if meas is not None:
        h = np.eye(3)[:2]
        s = h @ p @ h.T + np.diag([cfg.offset_meas_std_m**2, cfg.heading_meas_std_rad**2])
        k = np.linalg.solve(s, h @ p).T
        x = x + k @ (np.asarray(meas) - h @ x)
        p = (np.eye(3) - k @ h) @ p
        p = 0.5 * (p + p.T)
    return x, p


def test_scalar_filter_equals_the_matrix_form():
    """Random speeds, steps, inputs and camera samples, some missing: the scalar filter's
    state and covariance follow the matrix form to rounding."""
    rng = np.random.default_rng(7)
    cfg = LaneFilterConfig()
    obs = LaneObserver(cfg)
    obs.step(dt_s=0.01, speed_mps=20.0, sideslip_rad=0.0, yaw_rate_radps=0.0,
             curvature_1pm=0.0, camera_time_s=0.0, offset_m=0.1, heading_rad=0.01)  # fmt: skip
    x = np.array([0.1, 0.01, 0.0])
    p = np.diag([cfg.offset_meas_std_m**2, cfg.heading_meas_std_rad**2,
                 cfg.initial_bias_std_radps**2])  # fmt: skip
    for k in range(1, 2000):
        dt, v = rng.uniform(0.005, 0.05), rng.uniform(2.0, 40.0)
        beta, r, kappa = rng.normal(0, 0.01), rng.normal(0, 0.05), rng.normal(0, 2e-3)
        meas = None if rng.random() < 0.5 else (rng.normal(0, 0.3), rng.normal(0, 0.02))
        est = obs.step(
            dt_s=dt, speed_mps=v, sideslip_rad=beta, yaw_rate_radps=r, curvature_1pm=kappa,
            camera_time_s=float(k) if meas is not None else 0.0,
            offset_m=meas[0] if meas is not None else 0.0,
            heading_rad=meas[1] if meas is not None else 0.0,
        )  # fmt: skip
        if meas is None:  # an old camera time: no correction (no reset within the gap)
            obs._since_camera_s = 0.0
        x, p = _matrix_form_step(x, p, cfg, dt=dt, v=v, beta=beta, r=r, kappa=kappa, meas=meas)
        got = np.array([est.lateral_offset_m, est.heading_error_rad, est.gyro_bias_radps])
        np.testing.assert_allclose(got, x, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(obs.covariance, p, rtol=1e-9, atol=1e-15)
