"""Tire model: linear stiffness = parameter set at nominal load, friction limit, transients."""

import math

import numpy as np
import pytest

from mjdrive.models.params import load_vehicle
from mjdrive.models.sedan_mjcf import corner_geometry
from mjdrive.vehicle.tire import LOAD_SENSITIVITY, TireModel


@pytest.fixture(scope="module")
def params():
    return load_vehicle("sedan")


@pytest.fixture()
def tire(params):
    loads = np.array([k.static_load_n for k in corner_geometry(params)])
    return TireModel(params=params, nominal_load_n=loads, dt_s=0.002)


def test_cornering_stiffness_is_the_parameter_at_nominal_load(params, tire):
    alpha = 1e-4
    for wheel, c in (
        (0, params.tire.cornering_stiffness_front_nprad),
        (2, params.tire.cornering_stiffness_rear_nprad),
    ):
        fz = tire.nominal_load_n[wheel]
        _, fy = tire.steady_state(load_n=fz, kappa=0.0, tan_alpha=math.tan(alpha), wheel=wheel)
        assert fy / alpha == pytest.approx(c, rel=1e-4)
    fx, _ = tire.steady_state(load_n=tire.nominal_load_n[0], kappa=1e-4, tan_alpha=0.0)
    assert fx / 1e-4 == pytest.approx(params.tire.longitudinal_stiffness_n, rel=1e-4)


def test_nearly_linear_at_two_metres_per_second_squared(params, tire):
    """At a_y = 2 m/s^2 each tire carries F_y / F_z = 0.2: the curve is within 1 % of linear."""
    fz = tire.nominal_load_n[0]
    c = params.tire.cornering_stiffness_front_nprad
    alpha = 0.2 * fz / c
    _, fy = tire.steady_state(load_n=fz, kappa=0.0, tan_alpha=math.tan(alpha))
    assert 0.99 < fy / (c * math.tan(alpha)) <= 1.0


def test_load_sensitivity_is_degressive(tire):
    nominal = tire.nominal_load_n
    assert np.allclose(tire.stiffness_scale(nominal), 1.0)
    high = tire.stiffness_scale(1.2 * nominal)
    assert np.all(high > 1.0) and np.all(high < 1.2)
    assert np.allclose(high, 1.2 * (1.0 - 0.2 * LOAD_SENSITIVITY))


def test_friction_limit_and_combined_slip(params, tire):
    fz = tire.nominal_load_n[0]
    mu = params.tire.friction_coefficient
    for kappa, tan_alpha in ((0.5, 0.0), (0.0, 0.5), (0.3, 0.3), (-1.0, 0.2)):
        f = tire.steady_state(load_n=fz, kappa=kappa, tan_alpha=tan_alpha)
        assert np.hypot(*f) <= mu * fz * (1 + 1e-9)
    _, pure = tire.steady_state(load_n=fz, kappa=0.0, tan_alpha=0.05)
    _, braking = tire.steady_state(load_n=fz, kappa=-0.05, tan_alpha=0.05)
    assert abs(braking) < abs(pure)  # longitudinal slip uses up lateral grip


def test_relaxation_length_first_order_response(params, tire):
    """A slip-angle step at speed V builds the force with the time constant sigma / V."""
    v, dt, alpha = 20.0, 0.002, 0.01
    tau = params.tire.relaxation_length_m / v
    speed = np.full(4, v)
    slip = np.vstack([np.zeros(4), np.full(4, -v * math.tan(alpha))])
    loads = tire.nominal_load_n
    tire.slow_update(load_n=loads, speed_x_mps=speed)
    steady = tire.steady_state(load_n=loads[0], kappa=0.0, tan_alpha=math.tan(alpha))[1]
    force = None
    for _ in range(round(tau / dt)):
        force = tire.step(load_n=loads, slip_mps=slip)
    assert force[1, 0] / steady == pytest.approx(1.0 - math.exp(-1.0), abs=0.02)
    for _ in range(round(10 * tau / dt)):
        force = tire.step(load_n=loads, slip_mps=slip)
    assert force[1, 0] == pytest.approx(steady, rel=1e-3)
    assert force[1, 0] > 0.0  # rightward sliding patch (v_y < 0) pushes left


def test_standstill_holds_like_a_spring_and_airborne_wheel_is_free(tire):
    dt = 0.002
    zero = np.zeros(4)
    tire.slow_update(load_n=tire.nominal_load_n, speed_x_mps=zero)
    creep = np.vstack([np.full(4, 0.01), np.zeros(4)])  # 1 cm/s sliding forward, at rest
    for _ in range(50):
        force = tire.step(load_n=tire.nominal_load_n, slip_mps=creep)
    deflection = tire.rho[0, 0]
    assert deflection == pytest.approx(-0.01 * 50 * dt, rel=1e-6)  # no decay at standstill
    assert force[0, 0] < 0.0
    force = tire.step(load_n=zero, slip_mps=creep)
    assert np.all(force == 0.0) and np.all(tire.rho == 0.0)


def test_bad_nominal_loads_are_refused(params):
    with pytest.raises(ValueError, match="nominal_load_n"):
        TireModel(params=params, nominal_load_n=np.array([1.0, -1.0, 1.0, 1.0]), dt_s=0.002)
