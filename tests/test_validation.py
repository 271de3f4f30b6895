"""`mjdrive validate` rows (quick, shortened manoeuvres): every row passes; JSON contract."""

import json
import math

import pytest

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle.validation import (
    bicycle_steady_state,
    equivalent_mass_kg,
    roll_gain_rad_per_mps2,
    run_validation,
    to_json_dict,
)

pytestmark = pytest.mark.slow  # every test shares the validation run


@pytest.fixture(scope="module")
def rows():
    return run_validation(quick=True)


def test_every_row_passes(rows):
    failed = [
        f"{r.name}: plant {r.plant:.4g} vs {r.reference:.4g} {r.unit}" for r in rows if not r.passed
    ]
    assert not failed, failed


def test_rows_cover_the_issue(rows):
    names = " | ".join(r.name for r in rows)
    for needle in (
        "cornering 20 km/h: yaw rate",
        "cornering 60 km/h: side-slip",
        "cornering 120 km/h",
        "6 deg bank: ay",
        "bank: body roll",
        "bank: creep",
        "10 % grade: ax",
        "grade: creep",
        "coast-down",
        "40 bar",
        "roll gradient",
        "eq. 2.23",
        "ISO 3888-1",
        "peak ay",
        "peak roll",
    ):
        assert needle in names, needle


def test_json_contract(rows):
    data = json.loads(json.dumps(to_json_dict(rows), allow_nan=False))
    assert set(data) == {"rows"} and len(data["rows"]) == len(rows)
    for row in data["rows"]:
        assert set(row) == {"name", "plant", "reference", "error", "tolerance", "unit", "passed"}
        assert isinstance(row["passed"], bool)


def test_references_are_the_closed_forms():
    p = load_vehicle("sedan")
    r, beta = bicycle_steady_state(p, speed_mps=0.5, delta_rad=0.01)
    assert r / 0.5 == pytest.approx(0.01 / p.chassis.wheelbase_m, rel=1e-3)  # kinematic limit
    assert beta == pytest.approx(
        p.chassis.cg_to_rear_axle_m / p.chassis.wheelbase_m * 0.01, rel=1e-3
    )
    gradient = math.degrees(roll_gain_rad_per_mps2(p)) * 9.80665
    assert 3.0 < gradient < 6.0
    assert equivalent_mass_kg(p) > p.chassis.mass_kg
