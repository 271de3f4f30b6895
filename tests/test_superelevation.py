"""AASHTO method-5 design superelevation (Green Book 2018, metric, e_max 8 %)."""

import math

import numpy as np
import pytest

from mjdrive.world.superelevation import (
    design_bank_rad,
    design_superelevation_rate,
    minimum_radius_m,
)

KPH = 1 / 3.6


@pytest.mark.parametrize(
    ("speed_kph", "r_min_m"),
    # Green Book Table 3-7 (metric), e_max = 8 %: calculated minimum radii
    [(80, 229.1), (90, 303.7), (100, 393.7), (110, 501.5), (120, 667.0)],
)
def test_minimum_radius_matches_green_book(speed_kph, r_min_m):
    assert minimum_radius_m(speed_kph * KPH, 0.08) == pytest.approx(r_min_m, abs=0.1)
    # method 5 reaches e_max exactly at R_min, and stays below it on flatter curves
    assert design_superelevation_rate(r_min_m, speed_kph * KPH) == pytest.approx(0.08, abs=1e-3)
    assert design_superelevation_rate(1.2 * r_min_m, speed_kph * KPH) < 0.08


@pytest.mark.parametrize(("e_max", "r_min_m"), [(0.06, 437.4), (0.08, 393.7), (0.10, 357.9)])
def test_minimum_radius_at_100kph_for_each_e_max(e_max, r_min_m):
    """Green Book Table 3-7 (metric), 100 km/h: 437, 394, 358 m for e_max 6, 8, 10 %."""
    assert minimum_radius_m(100 * KPH, e_max) == pytest.approx(r_min_m, abs=0.1)
    assert design_superelevation_rate(r_min_m, 100 * KPH, e_max) == pytest.approx(e_max, abs=1e-3)


def test_method5_shape():
    v = 110 * KPH
    radii = np.array([600.0, 800.0, 1000.0, 2000.0, 5000.0, 20000.0])
    e = np.array([design_superelevation_rate(r, v) for r in radii])
    assert np.all(np.diff(e) < 0)  # flatter curve -> less superelevation
    # e exceeds the share a proportional distribution (method 1) gives on flat curves
    r_min = minimum_radius_m(v)
    assert np.all(e[1:] >= 0.08 * r_min / radii[1:])
    # friction demand at design speed stays within f_max
    f = (110.0**2 / (127.0 * radii)) - e
    assert np.all(f <= 0.11 + 1e-12) and np.all(f >= 0)


def test_design_bank_sign():
    b = design_bank_rad(np.array([1 / 1000, 0.0, -1 / 1000]), 110 * KPH)
    assert b[0] < 0 and b[1] == 0 and b[2] == -b[0]
    assert b[2] == pytest.approx(math.atan(design_superelevation_rate(1000.0, 110 * KPH)))


def test_bad_inputs():
    with pytest.raises(ValueError, match="radius_m"):
        design_superelevation_rate(-5.0, 30.0)
    with pytest.raises(ValueError, match="design speed"):
        design_superelevation_rate(500.0, 300.0)
