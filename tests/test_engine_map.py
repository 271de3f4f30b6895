"""Engine maps: scaling to the sedan's peak torque, the throttle map and its inverse, fuel."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from mjdrive.models.engine_map import (
    DATA_DIR,
    IDLE_FUEL_RATE_GPS,
    EngineMapError,
    load_engine_map,
)
from mjdrive.models.params import load_vehicle
from mjdrive.vehicle.engine import ScalarEngine

RPM = np.pi / 30.0


@pytest.fixture(scope="module")
def engine():
    return load_engine_map(load_vehicle().powertrain)


def test_full_load_curve_is_scaled_to_the_peak_torque(engine):
    params = load_vehicle().powertrain
    assert np.max(engine.full_load_torque_nm) == pytest.approx(params.peak_torque_nm)
    # ADVISOR FC_SI102: 216.9 N m peak, so the scale is 343 / 216.9.
    assert engine.torque_scale == pytest.approx(343.0 / 216.9)
    assert engine.torque_grid_nm[-1] == pytest.approx(216.9 * engine.torque_scale)


def test_motoring_torque_is_negative_and_grows_with_speed(engine):
    speeds = np.linspace(80.0, 600.0, 30)
    friction = engine.motoring_torque_nm(speeds)
    assert np.all(friction < 0.0)
    assert np.all(np.diff(friction) < 0.0)


def test_throttle_map_spans_closed_to_full_load_and_inverts(engine):
    w = np.linspace(80.0, 600.0, 25)
    assert np.allclose(engine.torque_nm(w, 0.0), engine.motoring_torque_nm(w))
    assert np.allclose(engine.torque_nm(w, 1.0), engine.max_torque_nm(w))
    u = np.linspace(0.0, 1.0, 25)
    torque = engine.torque_nm(w, u)
    assert np.allclose(engine.throttle_for_torque(w, torque), u, atol=1e-9)
    assert engine.throttle_for_torque(300.0, 1e4) == 1.0
    assert engine.throttle_for_torque(300.0, -1e4) == 0.0


def test_fuel_rate_positive_in_load_cut_on_overrun_and_floored_at_idle(engine):
    w = 2000.0 * RPM
    assert engine.fuel_rate_gps(w, 150.0) > engine.fuel_rate_gps(w, 50.0) > 0.0
    # Overrun at closed throttle above idle: fuel cut-off.
    assert engine.fuel_rate_gps(w, float(engine.motoring_torque_nm(w))) == 0.0
    # At idle the flow never drops below 1.13 kg/h (thesis §5.2.1).
    idle = engine.idle_speed_radps
    assert engine.fuel_rate_gps(idle, 0.0) == pytest.approx(IDLE_FUEL_RATE_GPS)
    assert pytest.approx(1130.0 / 3600.0) == IDLE_FUEL_RATE_GPS


def test_fuel_rate_matches_bsfc_times_power_inside_the_grid(engine):
    i, j = 4, 6
    w, t = engine.speed_grid_radps[i], engine.torque_grid_nm[j]
    expected = engine.bsfc_gpkwh[i, j] * t * w / 3.6e6
    assert engine.fuel_rate_gps(w, t) == pytest.approx(expected, rel=1e-9)


def test_scalar_inputs_give_floats_and_arrays_keep_their_shape(engine):
    assert isinstance(engine.fuel_rate_gps(250.0, 100.0), float)
    assert engine.fuel_rate_gps(np.array([250.0, 300.0]), 100.0).shape == (2,)
    assert engine.fuel_rate_gps(np.full((2, 3), 250.0), 100.0).shape == (2, 3)


def test_scalar_engine_reproduces_the_vectorised_map(engine):
    fast = ScalarEngine(engine)
    rng = np.random.default_rng(7)
    for _ in range(500):
        w, t, u = rng.uniform(0.0, 700.0), rng.uniform(-400.0, 450.0), rng.uniform(-0.2, 1.2)
        assert fast.fuel_rate_gps(w, t) == pytest.approx(engine.fuel_rate_gps(w, t), abs=1e-12)
        assert fast.torque_nm(w, u) == pytest.approx(float(engine.torque_nm(w, u)), abs=1e-9)
        assert fast.throttle_for_torque(w, t) == pytest.approx(
            float(engine.throttle_for_torque(w, t)), abs=1e-12
        )
        assert fast.max_torque_nm(w) == pytest.approx(float(engine.max_torque_nm(w)))
    h = 1e-4
    w = 300.0
    slope = (fast.motoring_torque_nm(w + h) - fast.motoring_torque_nm(w - h)) / (2 * h)
    assert fast.motoring_slope(w) == pytest.approx(slope, rel=1e-6)


def test_missing_map_file_is_named(tmp_path):
    folder = tmp_path / "engine"
    shutil.copytree(DATA_DIR / "engine", folder)
    (folder / "max_torque_nm.csv").unlink()
    params = dataclasses.replace(load_vehicle().powertrain, engine_map="engine")
    with pytest.raises(EngineMapError, match="max_torque_nm.csv"):
        load_engine_map(params, data_dir=tmp_path)
