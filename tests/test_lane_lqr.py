"""LQR baseline on the RHSC error model: stability, feed-forward, closed loop, bad input."""

import math

import numpy as np
import pytest
from lane_inputs import lane_keeper_inputs

from mjdrive.control.lane_lqr import LaneLqr, LqrConfig
from mjdrive.control.lateral_sim import (
    RoadProfile,
    banked_curve,
    settling_time_s,
    simulate_lane_keeping,
)
from mjdrive.models.params import load_vehicle

PARAMS = load_vehicle()

SPEED = 100.0 / 3.6


@pytest.mark.parametrize("speed", [3.0, 15.0, 30.0, 40.0])
def test_gain_stabilises_the_discrete_error_model(speed):
    k, m = LaneLqr(PARAMS).gain(speed)
    closed = m.a - m.b @ k
    assert np.abs(np.linalg.eigvals(closed)).max() < 1.0


def test_gains_are_cached_per_speed_bin():
    lqr = LaneLqr(PARAMS)
    assert lqr.gain(20.0)[0] is lqr.gain(20.05)[0]


@pytest.mark.slow
def test_offset_settles_and_bank_estimate_helps():
    straight = RoadProfile.piecewise(stations_m=[0, 1e6], curvature_1pm=[0, 0], bank_rad=[0, 0])
    res = simulate_lane_keeping(
        params=PARAMS,
        controller=LaneLqr(PARAMS),
        road=straight,
        speed_mps=SPEED,
        duration_s=8.0,
        initial_offset_m=1.0,
    )
    assert settling_time_s(res, band_m=0.05) < 5.0
    means = {}
    for use in (True, False):
        res = simulate_lane_keeping(
            params=PARAMS,
            controller=LaneLqr(PARAMS, None, use),
            road=banked_curve(),
            speed_mps=SPEED,
            duration_s=30.0,
        )
        means[use] = float(np.mean(res.offset_m[res.station_m > 400.0]))
    assert abs(means[True]) < 0.02
    assert abs(means[False]) > 3 * abs(means[True])


def _inputs(t: float, ey: float) -> dict:
    return lane_keeper_inputs(t, ey=ey, speed_mps=SPEED, sideslip_rad=None)


def test_nan_input_gives_a_finite_command():
    lqr = LaneLqr(PARAMS, LqrConfig(lane_filter=False))
    first = lqr.step(**_inputs(0.0, ey=0.5))
    assert first.road_wheel_angle_rad < 0 and not first.fallback
    out = lqr.step(**_inputs(0.1, ey=math.nan))
    assert out.fallback and math.isfinite(out.road_wheel_angle_rad)
    filtered = LaneLqr(PARAMS)  # the lane filter dead-reckons a short camera dropout
    filtered.step(**_inputs(0.0, ey=0.5))
    bridged = filtered.step(**_inputs(0.1, ey=math.nan))
    assert not bridged.fallback and math.isfinite(bridged.road_wheel_angle_rad)


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="r_steer"):
        LqrConfig(r_steer=0.0)
