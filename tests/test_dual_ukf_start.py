"""The dual UKF's filters start from the measurements (estimation/dual_ukf_start.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjdrive.estimation import road_models as rm
from mjdrive.estimation.dual_ukf_config import DualUkfConfig
from mjdrive.estimation.dual_ukf_start import lateral_start, longitudinal_start
from mjdrive.models.params import load_vehicle

G = 9.81


def test_at_rest_the_accelerometer_reading_is_the_grade() -> None:
    start = longitudinal_start([0.0, G * math.sin(0.05)], config=DualUkfConfig(), gravity_mps2=G)
    assert start.x0[:4] == [0.0, 0.0, math.asin(math.sin(0.05)), 0.0]
    moving = longitudinal_start([20.0, 0.4], config=DualUkfConfig(), gravity_mps2=G)
    assert moving.x0[:4] == [20.0, 0.4, 0.0, 0.0]  # moving: the reading is the acceleration


def test_missing_samples_start_at_zero_and_the_sizes_follow_the_config() -> None:
    cfg = dataclasses.replace(DualUkfConfig(), estimate_ax_bias=True)
    start = longitudinal_start([math.nan, math.nan], config=cfg, gravity_mps2=G)
    assert start.x0 == [0.0, 0.0, 0.0, 0.0, 0.0]
    assert start.P0.shape == start.Q.shape == (5, 5) and start.R.shape == (3, 3)
    assert start.measurement_names == tuple(rm.LONG_MEASUREMENTS)
    np.testing.assert_array_equal(np.diag(start.P0)[:4], np.square(cfg.p0_long_std))


def test_bank_and_roll_split_the_steady_lateral_force() -> None:
    constants = rm.ModelConstants.from_params(load_vehicle("sedan"))
    fy = constants.gravity_mps2 * math.sin(0.04)  # standing on a 0.04 rad bank
    full = lateral_start([fy, 0.0], config=DualUkfConfig(), constants=constants, vx_mps=0.0)
    vy, r, bank, _, roll, _ = full.x0
    assert (vy, r) == (0.0, 0.0) and roll > 0.0
    assert math.isclose(bank + roll, 0.04, rel_tol=1e-12)
    lumped_cfg = dataclasses.replace(DualUkfConfig(), lumped_bank_roll=True)
    lumped = lateral_start([fy, 0.0], config=lumped_cfg, constants=constants, vx_mps=0.0)
    assert len(lumped.x0) == 4 and math.isclose(lumped.x0[2], 0.04, rel_tol=1e-12)
    assert lumped.P0.shape == (4, 4)
