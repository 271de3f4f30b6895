"""The RHSC's dynamic-bicycle prediction model (eq. 3.3-3.4, docs/lane-keeping.md §7.2)."""

import math

import numpy as np
import pytest

from mjdrive.control.lane_error_model import discretise_zoh, error_model
from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_models import (
    LateralParams,
    dynamic_rates,
    sideslip_lag,
    steady_state_gains,
    yaw_mode_damping,
)
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

PARAMS = load_vehicle()
LAT = LateralParams.from_vehicle(PARAMS)


@pytest.mark.parametrize("speed", [12.0, 27.8, 46.0])
def test_dynamic_rows_are_eq_3_3_and_3_4(speed):
    m = error_model(LAT, speed_mps=speed, dynamic=True)
    rng = np.random.default_rng(3)
    for _ in range(20):
        beta, r, delta, bank = rng.normal(0.0, [0.02, 0.2, 0.05, 0.5])
        x = np.array([0.0, 0.0, beta, r, delta, 0.0])
        w = np.array([0.0, GRAVITY_MPS2 * math.sin(bank)])
        xdot = m.a @ x + m.e @ w
        ref = dynamic_rates(
            LAT,
            speed_mps=speed,
            sideslip_rad=beta,
            yaw_rate_radps=r,
            road_wheel_angle_rad=delta,
            bank_rad=bank,
        )
        assert xdot[2] == pytest.approx(ref.sideslip_rate_radps, rel=1e-12, abs=1e-14)
        assert xdot[3] == pytest.approx(ref.yaw_accel_radps2, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("speed", [12.0, 27.8, 46.0])
def test_dynamic_and_steady_state_models_share_the_steady_state(speed):
    """At rest the two beta/r blocks give eq. 3.7-3.8 (the steady state solves eq. 3.3-3.4)."""
    k = steady_state_gains(LAT, speed_mps=speed)
    for dynamic in (False, True):
        m = error_model(LAT, speed_mps=speed, dynamic=dynamic)
        block = m.a[2:4, 2:4]
        for col, (slip, yaw) in (
            (m.a[2:4, 4], (k.slip_per_steer, k.yaw_per_steer)),
            (m.e[2:4, 1], (k.slip_per_bank_accel, k.yaw_per_bank_accel)),
        ):
            ss = np.linalg.solve(block, -col)
            np.testing.assert_allclose(ss, [slip, yaw], rtol=1e-10)


def test_dynamic_model_overshoots_where_the_lag_does_not():
    """A steering step at 46 m/s: the lag model rises monotonically to r_ss, the dynamic
    bicycle has the yaw mode's transient (what §7.1 measured on the speedway)."""
    dt, n = 1e-3, 3000
    peaks = {}
    for dynamic in (False, True):
        m = error_model(LAT, speed_mps=46.0, dynamic=dynamic)
        x = np.zeros(6)
        x[4] = 0.01  # the wheel held at 0.01 rad
        a = m.a.copy()
        a[4] = 0.0
        r = []
        for _ in range(n):
            x = x + dt * (a @ x)
            r.append(x[3])
        peaks[dynamic] = (max(r), r[-1])
    lag_peak, lag_end = peaks[False]
    dyn_peak, dyn_end = peaks[True]
    assert lag_peak == pytest.approx(lag_end, rel=1e-3)
    assert dyn_end == pytest.approx(lag_end, rel=1e-3)
    assert dyn_peak > 1.02 * dyn_end


def test_schedule_and_validation():
    cfg = RhscConfig()  # scheduled on the yaw mode's damping ratio, 0.7
    assert cfg.dynamic_model(0.55) and not cfg.dynamic_model(0.75)
    assert yaw_mode_damping(LAT, speed_mps=27.8) > 0.7  # the thesis's 100 km/h: steady state
    assert yaw_mode_damping(LAT, speed_mps=46.0) < 0.7  # the speedway's 166 km/h: dynamic
    speeds = np.linspace(5.0, 60.0, 56)
    assert np.all(np.diff([yaw_mode_damping(LAT, speed_mps=v) for v in speeds]) < 0.0)
    assert RhscConfig(prediction_model="dynamic").dynamic_model(0.99)
    assert not RhscConfig(prediction_model="steady-state").dynamic_model(0.1)
    with pytest.raises(ValueError, match="prediction_model"):
        RhscConfig(prediction_model="kinematic")
    with pytest.raises(ValueError, match="dynamic_below_yaw_damping"):
        RhscConfig(dynamic_below_yaw_damping=-0.1)
    with pytest.raises(ValueError, match="speed_mps"):
        error_model(LAT, speed_mps=0.0, dynamic=True)


def test_yaw_mode_damping_is_that_of_the_dynamic_rows():
    for v in (10.0, 27.8, 46.0):
        a = error_model(LAT, speed_mps=v, dynamic=True).a[2:4, 2:4]
        zeta = -np.trace(a) / (2.0 * math.sqrt(np.linalg.det(a)))
        assert yaw_mode_damping(LAT, speed_mps=v) == pytest.approx(zeta, rel=1e-12)


def test_keeper_uses_the_scheduled_model():
    keeper = LaneKeeper(PARAMS, RhscConfig(use_design_table=False))
    for speed, dynamic in ((27.8, False), (46.0, True)):
        keeper.qp.problem(
            x0=np.zeros(6),
            speed_mps=speed,
            curvature_1pm=np.zeros(12),
            curvature_end_1pm=np.zeros(12),
            bank_accel_mps2=np.zeros(12),
            previous_command_rad=0.0,
        )
        assert keeper.qp.dynamic is dynamic
        expected = discretise_zoh(error_model(LAT, speed_mps=speed, dynamic=dynamic), dt_s=0.2)
        np.testing.assert_allclose(keeper.qp._model.a, expected.a, rtol=1e-12, atol=1e-15)


def test_sideslip_lag_zeroes_eq_3_3():
    target, tau = sideslip_lag(
        LAT, speed_mps=30.0, yaw_rate_radps=0.1, road_wheel_angle_rad=0.02, bank_rad=-0.1
    )
    rates = dynamic_rates(
        LAT,
        speed_mps=30.0,
        sideslip_rad=target,
        yaw_rate_radps=0.1,
        road_wheel_angle_rad=0.02,
        bank_rad=-0.1,
    )
    assert rates.sideslip_rate_radps == pytest.approx(0.0, abs=1e-12)
    assert tau == pytest.approx(LAT.mass_kg * 30.0 / (2.0 * (LAT.cf_nprad + LAT.cr_nprad)))
