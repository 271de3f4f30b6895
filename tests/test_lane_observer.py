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
