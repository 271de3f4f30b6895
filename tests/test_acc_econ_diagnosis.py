"""The per-window diagnosis against the ceiling (scenarios/studies/acc_econ_diagnosis.py) on
hand-made paths: what it counts is what the docs say it counts."""

import numpy as np
import pytest

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle
from mjdrive.scenarios.studies.acc_econ_diagnosis import DATA_DIR, localised, path_stats


@pytest.fixture(scope="module")
def acc():
    params = load_vehicle("sedan")
    return Acc(params, AccConfig(), "lq", engine_map=load_engine_map(params.powertrain))


def _path(accel, gears, v0=18.0, ts=0.2):
    accel = np.asarray(accel, float)
    speed = v0 + ts * np.concatenate([[0.0], np.cumsum(accel)])
    return {"speed": speed, "accel": accel, "gears": np.asarray(gears), "ts": ts,
            "gap_err": np.full(speed.size, 0.5)}  # fmt: skip


def test_a_steady_path_in_top_gear_costs_no_gear_and_gains_no_speed(acc):
    p = _path(np.zeros(50), np.full(50, 6))
    s = path_stats("x", "1", acc=acc, **p)
    assert s.shifts == 0 and s.seconds_in_gear == {"6": pytest.approx(10.0)}
    assert s.gear_loss_g == pytest.approx(0.0, abs=1e-9) and s.seconds_in_cheapest == 10.0
    assert s.climb_mps == 0.0 and s.accel_fuel_g == 0.0 and s.cut_s == 0.0
    assert s.gap_rms_m == pytest.approx(0.5) and s.model_fuel_g > 0.0


def test_wander_and_a_low_gear_are_counted(acc):
    # +-0.25 m/s^2 for 1 s each, five times, in 4th at 18 m/s, then -1 m/s^2 in 6th (overrun)
    wave = np.tile(np.r_[np.full(5, 0.25), np.full(5, -0.25)], 5)
    p = _path(np.r_[wave, np.full(10, -1.0)], np.r_[np.full(50, 4), np.full(10, 6)])
    s = path_stats("x", "1", acc=acc, **p)
    assert s.shifts == 1
    assert s.seconds_in_gear == {"4": pytest.approx(10.0), "6": pytest.approx(2.0)}
    assert s.gear_loss_g > 0.5  # 4th at 18 m/s burns more than the cheapest gear
    assert s.climb_mps == pytest.approx(25 * 0.2 * 0.25)  # the speed bought back
    assert 0.0 < s.accel_fuel_g < s.model_fuel_g and s.cut_s == pytest.approx(2.0)  # cut off
    assert s.accel_rms_mps2 == pytest.approx(np.sqrt(np.mean(p["accel"] ** 2)))


def test_campaign_rows_read_their_data_from_this_checkout():
    text = 'traffic = {"lead_trace" = "/elsewhere/wt/x/data/traffic/fhwa.csv", "start_s" = 31.0}'
    assert f'"{DATA_DIR / "traffic/fhwa.csv"}"' in localised(text)


def test_holding_mild_acceleration_and_pulses_are_timed_apart(acc):
    # 2 s holding, 1 s at 0.3 m/s^2, 1 s at 1.0 m/s^2 (a pulse), 1 s braking (none of them)
    accel = np.r_[np.zeros(10), np.full(5, 0.3), np.full(5, 1.0), np.full(5, -0.5)]
    s = path_stats("x", "1", acc=acc, **_path(accel, np.full(25, 5)))
    assert s.hold_s == pytest.approx(2.0)
    assert s.mild_accel_s == pytest.approx(1.0) and s.pulse_accel_s == pytest.approx(1.0)
    assert np.isnan(s.peak_jerk_mps3) and np.isnan(s.plant_gap_rms_m)  # a path, not a run


def test_a_runs_own_metrics_are_carried_beside(acc):
    metrics = {"gap_err_rms_m": 0.7, "peak_jerk_mps3": 3.5, "acc_fallback_steps": 1.0,
               "nmpc_solve_ms_p99": 2.5, "fuel_g": 30.0}  # fmt: skip
    s = path_stats("x", "1", acc=acc, metrics=metrics, **_path(np.zeros(10), np.full(10, 6)))
    assert (s.plant_gap_rms_m, s.peak_jerk_mps3, s.fallback_steps, s.solve_ms_p99) == (
        0.7, 3.5, 1.0, 2.5)


def test_the_maps_price_of_speed_is_flat_in_the_acceleration(acc):
    # docs/acc.md: a pulse buys a m/s at about the price of a spread acceleration (18 m/s)
    from mjdrive.scenarios.studies.acc_econ_diagnosis import speed_price

    price, gear = speed_price(acc, 18.0, [0.3, 0.6, 1.0])
    assert np.all(price > 0.0) and np.all(gear >= 1)
    assert np.max(price) / np.min(price) < 1.1
