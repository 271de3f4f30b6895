"""Optimal gear selection (thesis section 5.3.3): limits, threshold, choice."""

import dataclasses

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig, GearConfig
from mjdrive.control.acc_follower import NmpcFollower
from mjdrive.control.acc_nmpc import AccNmpc, FollowState
from mjdrive.control.fuel_model import Driveline, FuelModel
from mjdrive.control.gear_selection import feasible_gears, select_gear
from mjdrive.models.engine_map import RPM_PER_RADPS, load_engine_map
from mjdrive.models.params import load_vehicle


@pytest.fixture(scope="module")
def follower():
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    cfg = AccConfig()
    fuel = FuelModel.from_params(params, engine_map, torque_range_nm=cfg.fuel_fit_torque_range_nm)
    nmpc = AccNmpc(
        config=cfg.nmpc, gap=cfg.gap, limits=cfg.limits, fuel_model=fuel, engine_map=engine_map
    )
    return NmpcFollower(nmpc)


def test_limits_are_checked_at_the_post_shift_engine_speed():
    d = Driveline.from_params(load_vehicle("sedan"))
    cfg = GearConfig()
    # at 30 m/s gear 3 runs near 4200 rpm: a downshift from 4 to 3 is refused
    assert d.engine_speed_radps(30.0, 3) * RPM_PER_RADPS > 4000.0
    assert 3 not in feasible_gears(speed_mps=30.0, gear=4, driveline=d, config=cfg)
    # at 4 m/s gear 3 would run below 800 rpm: an upshift from 2 is refused
    assert d.engine_speed_radps(4.0, 3) * RPM_PER_RADPS < 800.0
    assert feasible_gears(speed_mps=4.0, gear=2, driveline=d, config=cfg) == (1, 2)
    assert feasible_gears(speed_mps=20.0, gear=6, driveline=d, config=cfg) == (5, 6)
    assert feasible_gears(speed_mps=20.0, gear=1, driveline=d, config=cfg) == (1, 2)


def test_cruise_in_a_low_gear_shifts_up(follower):
    state = FollowState(22.0, 0.0, 41.6, 0.0)
    choice = select_gear(
        follower=follower,
        state=state,
        lead_accel_mps2=np.zeros(10),
        set_speed_mps=27.8,
        gear=3,
        config=GearConfig(),
    )
    assert choice.gear == 4 and choice.shifted
    assert choice.delta_up < -GearConfig().cost_threshold
    assert np.isnan(choice.delta_down)  # gear 2 would run at about 5700 rpm
    assert choice.plan.success


def test_a_large_threshold_keeps_the_gear(follower):
    state = FollowState(22.0, 0.0, 41.6, 0.0)
    cfg = dataclasses.replace(GearConfig(), cost_threshold=1e6)
    choice = select_gear(
        follower=follower,
        state=state,
        lead_accel_mps2=np.zeros(10),
        set_speed_mps=27.8,
        gear=3,
        config=cfg,
    )
    assert choice.gear == 3 and not choice.shifted


def test_top_gear_has_no_upshift_candidate(follower):
    state = FollowState(30.0, 0.0, 55.0, 0.0)
    choice = select_gear(
        follower=follower,
        state=state,
        lead_accel_mps2=np.zeros(10),
        set_speed_mps=33.0,
        gear=6,
        config=GearConfig(),
    )
    assert np.isnan(choice.delta_up)
    assert choice.gear in (5, 6)
