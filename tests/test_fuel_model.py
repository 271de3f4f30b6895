"""ACC fuel model (thesis eq. 5.4-5.10) against the engine map it is fitted to."""

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig
from mjdrive.control.fuel_model import (
    Driveline,
    FuelModel,
    fit_fuel_map,
    smooth_floor,
    thesis_adjustment,
)
from mjdrive.models.engine_map import RPM_PER_RADPS, load_engine_map
from mjdrive.models.params import load_vehicle


@pytest.fixture(scope="module")
def setup():
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    cfg = AccConfig()
    model = FuelModel.from_params(
        params,
        engine_map,
        speed_range_rpm=cfg.fuel_fit_speed_range_rpm,
        torque_range_nm=cfg.fuel_fit_torque_range_nm,
    )
    return params, engine_map, model


def test_fit_quality_on_the_acc_range(setup):
    _, engine_map, model = setup
    fit = model.fit
    assert fit.n_points > 500
    assert fit.r_squared > 0.9
    assert fit.rms_gps < 0.5  # g/s, mean rate about 1.9 g/s on the range
    # the Fig. 5.2 range (positive torque only) is fitted better
    narrow = fit_fuel_map(engine_map, torque_range_nm=(0.0, 200.0))
    assert narrow.r_squared > 0.98 and narrow.rms_gps < fit.rms_gps


def test_fit_reproduces_a_cruise_point_within_its_error(setup):
    params, engine_map, model = setup
    w, t = np.array([250.0]), np.array([120.0])
    fitted = float(model.base_rate_gps(w, t)[0])
    mapped = float(np.asarray(engine_map.fuel_rate_gps(w, t))[0])
    assert abs(fitted - mapped) < 3 * model.fit.rms_gps


def test_engine_speed_and_torque_use_standard_ratios(setup):
    params, _, model = setup
    d = model.driveline
    pt = params.powertrain
    v = 20.0
    w = d.engine_speed_radps(v, 4)
    assert w == pytest.approx(v * pt.gear_ratios[3] * pt.final_drive_ratio / params.tire.radius_m)
    # torque times ratio and efficiency is the road load at the wheel
    t = d.engine_torque_nm(v, 0.5, 4)
    wheel_force = t * d.speed_ratio_1pm(4) * pt.efficiency_per_gear[3]
    drag = 0.5 * params.aero.air_density_kgpm3 * params.aero.frontal_area_m2
    drag *= params.aero.drag_coefficient * v**2
    expected = params.chassis.mass_kg * 0.5 + drag + params.tire.rolling_resistance_n
    assert wheel_force == pytest.approx(expected)
    assert 1000.0 < w * RPM_PER_RADPS < 4000.0
    with pytest.raises(ValueError, match="gear"):
        d.engine_speed_radps(v, 7)


def test_linearisation_matches_finite_differences(setup):
    _, _, model = setup
    v0, a0, gear, h = 18.0, 0.3, 4, 1e-4
    lin = model.linearise(speed_mps=v0, accel_mps2=a0, gear=gear)
    f = model.unadjusted_rate_gps
    assert lin.rate_gps == pytest.approx(f(v0, a0, gear))
    assert lin.d_dv == pytest.approx(
        (f(v0 + h, a0, gear) - f(v0 - h, a0, gear)) / (2 * h), rel=1e-5
    )
    assert lin.d_da == pytest.approx(
        (f(v0, a0 + h, gear) - f(v0, a0 - h, gear)) / (2 * h), rel=1e-5
    )
    assert lin.d_da > 0.0  # accelerating costs fuel


def test_smooth_floor_removes_negative_fuel():
    x = np.linspace(-5.0, 5.0, 2001)  # g/s
    y = smooth_floor(x, 0.0, 180.0)
    assert np.all(y >= -1.0 / (np.pi * 180.0) - 1e-12)  # asymptote -1/(pi k)
    assert np.all(np.diff(y[x > 0]) > 0)
    assert y[-1] == pytest.approx(5.0, abs=1.01 / (np.pi * 180.0))  # x - 1/(pi k)
    idle = 1.13 / 3.6
    assert smooth_floor(np.array([-2.0]), idle, 180.0)[0] == pytest.approx(idle, abs=3e-3)


def test_thesis_adjustment_as_printed_matches_the_digest_table():
    kgph = np.array([-20.0, -1.0, 0.0, 1.0, 20.0])
    mf = thesis_adjustment(kgph / 3.6) * 3.6
    np.testing.assert_allclose(mf, [0.99, 0.043, 0.0, 0.993, 19.99], atol=0.01)


def test_driveline_from_params_and_bad_fit_ranges(setup):
    params, engine_map, _ = setup
    d = Driveline.from_params(params)
    assert d.mass_kg == params.chassis.mass_kg
    with pytest.raises(ValueError, match="speed_range_rpm"):
        fit_fuel_map(engine_map, speed_range_rpm=(4000.0, 1000.0))
    with pytest.raises(ValueError, match="torque_range_nm"):
        fit_fuel_map(engine_map, torque_range_nm=(200.0, 0.0))
