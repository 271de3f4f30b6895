"""The whole-window fuel bound (`scenarios.fuel_bound`): it never does worse than the reference
it is given, keeps the reference's RMS gap error and end state, finds the early coast before a
lead's deceleration, and refuses malformed input."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig
from mjdrive.control.fuel_model import FuelModel
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle
from mjdrive.scenarios.studies.fuel_bound import fuel_bound

TS = 0.2


@pytest.fixture(scope="module")
def model():
    params = load_vehicle("sedan")
    cfg = AccConfig()
    fuel = FuelModel.from_params(
        params,
        load_engine_map(params.powertrain),
        speed_range_rpm=cfg.fuel_fit_speed_range_rpm,
        torque_range_nm=cfg.fuel_fit_torque_range_nm,
    )
    return fuel, cfg


def _late_follower(cfg, lead):
    """A reference that copies the lead's speed 1.5 s late, starting at the desired gap."""
    lag = int(round(1.5 / TS))
    v = np.concatenate([np.full(lag, lead[0]), lead[:-lag]])
    gap = cfg.gap.desired_gap_m(v[0]) + np.concatenate(
        [[0.0], np.cumsum(0.5 * TS * ((lead - v)[1:] + (lead - v)[:-1]))]
    )
    return v, gap


@pytest.mark.slow
def test_bound_coasts_early_before_the_lead_slows(model):
    fuel, cfg = model
    t = TS * np.arange(151)
    lead = np.where(t < 12.0, 19.5, np.maximum(19.5 - 1.0 * (t - 12.0), 13.0))
    v, gap = _late_follower(cfg, lead)
    b = fuel_bound(
        speed_mps=v, gap_m=gap, lead_speed_mps=lead, gear=np.full(t.size, 6),
        fuel_model=fuel, gap=cfg.gap, limits=cfg.limits, sample_time_s=TS,
    )  # fmt: skip
    assert b.solver_status == "Solve_Succeeded"
    assert b.optimum_fuel_g < b.reference_fuel_g and b.saving_pct > 1.0
    assert b.optimum_gap_rms_m <= b.reference_gap_rms_m * (1 + 1e-6) + 1e-9
    assert b.optimum_speed_mps[-1] >= v[-1] - 1e-6
    # it lifts off before the reference starts to slow (at 13.5 s)
    slowing = np.flatnonzero(b.optimum_accel_mps2 < -0.2)
    assert slowing.size and TS * slowing[0] < 13.5


@pytest.mark.slow
def test_bound_cannot_beat_steady_following_by_much(model):
    fuel, cfg = model
    n = 101
    lead = np.full(n, 20.0)
    wobble = 0.02 * np.sin(np.arange(n))  # a reference that tracks within 2 cm
    gap = cfg.gap.desired_gap_m(20.0) + wobble
    b = fuel_bound(
        speed_mps=np.full(n, 20.0), gap_m=gap, lead_speed_mps=lead, gear=np.full(n, 6),
        fuel_model=fuel, gap=cfg.gap, limits=cfg.limits, sample_time_s=TS,
    )  # fmt: skip
    assert abs(b.saving_pct) < 0.5


@pytest.mark.parametrize(
    ("speed", "gap", "words"),
    [(np.full(5, 20.0), np.full(4, 40.0), "equal length"),
     (np.full(5, 20.0), np.array([40.0, np.nan, 40.0, 40.0, 40.0]), "front vehicle")],
)  # fmt: skip
def test_bad_reference_is_refused(model, speed, gap, words):
    fuel, cfg = model
    with pytest.raises(ValueError, match=words):
        fuel_bound(
            speed_mps=speed, gap_m=gap, lead_speed_mps=np.full(speed.size, 20.0),
            gear=np.full(speed.size, 6), fuel_model=fuel, gap=cfg.gap, limits=cfg.limits,
            sample_time_s=TS,
        )  # fmt: skip
