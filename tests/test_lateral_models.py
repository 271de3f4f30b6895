"""Lateral models of thesis ch. 3: closed-form steady state, limits, lags and discretisation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from mjdrive.control.lane_error_model import (
    discretise_euler,
    discretise_zoh,
    error_model,
    expm_small,
)
from mjdrive.control.lateral_models import (
    DynamicModel,
    LateralParams,
    SteadyStateLagModel,
    dynamic_rates,
    error_rates,
    kinematic,
    lag_step_euler,
    lag_step_exact,
    steady_state,
    steady_state_gains,
    steer_for_yaw_rate,
)
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

LAT = LateralParams.from_vehicle(load_vehicle())


@settings(max_examples=40, deadline=None)
@given(
    speed=st.floats(1.0, 45.0),
    delta=st.floats(-0.1, 0.1),
    bank=st.floats(-0.15, 0.15),
)
def test_closed_form_steady_state_zeroes_the_dynamic_model(speed, delta, bank):
    ss = steady_state(LAT, speed_mps=speed, road_wheel_angle_rad=delta, bank_rad=bank)
    rates = dynamic_rates(
        LAT,
        speed_mps=speed,
        sideslip_rad=ss.sideslip_rad,
        yaw_rate_radps=ss.yaw_rate_radps,
        road_wheel_angle_rad=delta,
        bank_rad=bank,
    )
    assert abs(rates.sideslip_rate_radps) < 1e-9
    assert abs(rates.yaw_accel_radps2) < 1e-7


def test_understeer_gradient_form_matches():
    v, delta, bank = 25.0, 0.02, 0.05
    k_us = LAT.understeer_gradient_radpmps2
    expected = v * (delta - k_us * GRAVITY_MPS2 * math.sin(bank)) / (LAT.wheelbase_m + k_us * v**2)
    ss = steady_state(LAT, speed_mps=v, road_wheel_angle_rad=delta, bank_rad=bank)
    assert ss.yaw_rate_radps == pytest.approx(expected, rel=1e-12)


def test_neutral_steer_limit_eq_3_9_to_3_14():
    lf = LAT.wheelbase_m * LAT.cr_nprad / (LAT.cf_nprad + LAT.cr_nprad)
    neutral = LateralParams(
        **{**{f: getattr(LAT, f) for f in LAT.__slots__}, "lf_m": lf, "lr_m": LAT.wheelbase_m - lf}
    )
    assert neutral.understeer_gradient_radpmps2 == pytest.approx(0.0, abs=1e-15)
    v, delta, bank = 30.0, 0.01, 0.1
    ss = steady_state(neutral, speed_mps=v, road_wheel_angle_rad=delta, bank_rad=bank)
    assert ss.yaw_rate_radps == pytest.approx(v * delta / neutral.wheelbase_m, rel=1e-12)
    slip = (
        neutral.lr_m / neutral.wheelbase_m * delta
        - neutral.mass_kg
        * v**2
        / (2 * (neutral.cf_nprad + neutral.cr_nprad) * neutral.wheelbase_m)
        * delta
        - neutral.mass_kg
        * GRAVITY_MPS2
        * math.sin(bank)
        / (2 * (neutral.cf_nprad + neutral.cr_nprad))
    )
    assert ss.sideslip_rad == pytest.approx(slip, rel=1e-10)


def test_low_speed_limit_is_kinematic_without_singularity():
    delta = 0.2
    ss = steady_state(LAT, speed_mps=0.5, road_wheel_angle_rad=delta)
    kin = kinematic(LAT, speed_mps=0.5, road_wheel_angle_rad=delta)
    assert ss.yaw_rate_radps == pytest.approx(kin.yaw_rate_radps, rel=0.03)
    assert ss.sideslip_rad == pytest.approx(kin.sideslip_rad, rel=0.03)
    at_rest = steady_state_gains(LAT, speed_mps=0.0)
    assert at_rest.yaw_per_steer == 0.0
    assert at_rest.slip_per_steer == pytest.approx(LAT.lr_m / LAT.wheelbase_m)


def test_bank_alone_turns_an_understeering_car_downhill():
    ss = steady_state(LAT, speed_mps=25.0, road_wheel_angle_rad=0.0, bank_rad=math.radians(6))
    assert LAT.understeer_gradient_radpmps2 > 0
    assert ss.yaw_rate_radps < 0 and ss.sideslip_rad < 0


def test_kinematic_model_fails_at_speed():
    v, delta = 33.0, 0.02
    kin = kinematic(LAT, speed_mps=v, road_wheel_angle_rad=delta)
    ss = steady_state(LAT, speed_mps=v, road_wheel_angle_rad=delta)
    assert kin.yaw_rate_radps > 1.3 * ss.yaw_rate_radps  # the understeer it cannot represent
    assert kin.sideslip_rad > 0 > ss.sideslip_rad


def test_oversteer_above_critical_speed_is_rejected():
    over = LateralParams(**{**{f: getattr(LAT, f) for f in LAT.__slots__}, "cr_nprad": 30000.0})
    with pytest.raises(ValueError, match="critical speed"):
        steady_state_gains(over, speed_mps=60.0)


def test_dynamic_rates_reject_zero_speed():
    with pytest.raises(ValueError, match="speed_mps"):
        dynamic_rates(LAT, speed_mps=0.0, sideslip_rad=0, yaw_rate_radps=0, road_wheel_angle_rad=0)


def test_inverse_steady_state():
    delta = steer_for_yaw_rate(LAT, speed_mps=27.0, yaw_rate_radps=0.03, bank_rad=-0.1)
    ss = steady_state(LAT, speed_mps=27.0, road_wheel_angle_rad=delta, bank_rad=-0.1)
    assert ss.yaw_rate_radps == pytest.approx(0.03, rel=1e-12)


def test_dynamic_and_lagged_steady_state_models_converge_to_the_same_state():
    dyn, lag = DynamicModel(LAT), SteadyStateLagModel(LAT)
    for _ in range(300):
        a = dyn.step(dt_s=0.01, speed_mps=20.0, road_wheel_angle_rad=0.02, bank_rad=0.05)
        b = lag.step(dt_s=0.01, speed_mps=20.0, road_wheel_angle_rad=0.02, bank_rad=0.05)
    ss = steady_state(LAT, speed_mps=20.0, road_wheel_angle_rad=0.02, bank_rad=0.05)
    assert a.yaw_rate_radps == pytest.approx(ss.yaw_rate_radps, rel=1e-4)
    assert b.sideslip_rad == pytest.approx(ss.sideslip_rad, rel=1e-6)


def test_forward_euler_lag_at_0p2_s_diverges_and_zoh_does_not():
    tau, dt = LAT.vehicle_lag_s, 0.2
    assert tau == pytest.approx(0.06)
    euler = exact = 0.0
    for _ in range(12):
        euler = lag_step_euler(value=euler, target=1.0, time_constant_s=tau, dt_s=dt)
        exact = lag_step_exact(value=exact, target=1.0, time_constant_s=tau, dt_s=dt)
    assert abs(euler - 1.0) > 1e3  # |1 - 0.2/0.06|^12 = 2.33^12
    assert exact == pytest.approx(1.0, abs=1e-12)
    cont = error_model(LAT, speed_mps=27.0)
    rho_euler = np.abs(np.linalg.eigvals(discretise_euler(cont, dt_s=dt).a)).max()
    rho_zoh = np.abs(np.linalg.eigvals(discretise_zoh(cont, dt_s=dt).a)).max()
    assert rho_euler == pytest.approx(1.0 / 0.06 * 0.2 - 1.0, rel=1e-9)
    assert rho_zoh == pytest.approx(1.0, abs=1e-9)  # the e_y / e_psi / integral chain


def test_zoh_matches_fine_integration_of_the_continuous_model():
    cont = error_model(LAT, speed_mps=20.0)
    disc = discretise_zoh(cont, dt_s=0.2)
    x0 = np.array([0.3, -0.02, 0.01, 0.05, 0.01, 0.1])
    u, w = 0.02, np.array([1 / 300.0, -0.8])
    x = x0.copy()
    h = 1e-4
    for _ in range(2000):
        x = x + h * (cont.a @ x + cont.b[:, 0] * u + cont.e @ w)
    expected = disc.a @ x0 + disc.b[:, 0] * u + disc.e @ w
    np.testing.assert_allclose(x, expected, atol=2e-4)


def test_error_rates_first_order_matches_exact_frenet_for_small_angles():
    kw = dict(
        speed_mps=25.0,
        heading_error_rad=0.01,
        sideslip_rad=0.005,
        yaw_rate_radps=0.03,
        curvature_1pm=1e-3,
        lateral_offset_m=0.2,
    )
    approx = error_rates(**kw)
    exact = error_rates(**kw, exact=True)
    np.testing.assert_allclose(approx, exact, atol=1e-3)
    assert approx[0] == pytest.approx(25.0 * 0.015)


@pytest.mark.parametrize("speed", [0.5, 10.0, 27.0, 45.0])
def test_small_expm_matches_scipy(speed):
    cont = error_model(LAT, speed_mps=speed)
    block = np.zeros((9, 9))
    block[:6, :6], block[:6, 6:7], block[:6, 7:] = cont.a, cont.b, cont.e
    np.testing.assert_allclose(expm_small(block * 0.2), expm(block * 0.2), rtol=1e-12, atol=1e-12)
