"""Ground truth cannot leak into the stack, checked at run time.

1. Perturbing the truth that only scoring may see (road bank and grade, body roll, velocities,
   side-slip) after sensing leaves every estimate and every command bit-identical.
2. The dual UKF's in-loop estimates equal an offline replay of the recorded sensor samples:
   the estimator is a function of the bus alone.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun

PERTURBED = {
    "road_bank_rad": 0.3,
    "road_grade_rad": -0.2,
    "roll_rad": 0.1,
    "vx_mps": 5.0,
    "vy_mps": 1.0,
    "sideslip_rad": 0.2,
    "yaw_rate_radps": 0.5,
}


def _scenario():
    return resolve_scenario("lk-bank", ["duration_s=4", "initial.station_m=500.0", "seed=5"])


def _run(perturb: bool):
    run = ScenarioRun(_scenario())
    samples, estimates = [], []
    estimator_step = run.estimator.step

    def spy(sample):
        samples.append(sample)
        estimate = estimator_step(sample)
        estimates.append(estimate)
        return estimate

    run.estimator.step = spy
    if perturb:
        _perturb_truth(run)
    result = run.run()
    return result, samples, estimates


def _perturb_truth(run: ScenarioRun) -> None:
    """Shift the truth that only scoring may see, after sensing, for the rest of the run."""
    true_truth = run.plant.truth

    def perturbed_truth():
        truth = true_truth()
        changes = {k: getattr(truth, k) + v for k, v in PERTURBED.items()}
        return dataclasses.replace(truth, **changes)

    run.plant.truth = perturbed_truth


@pytest.fixture(scope="module")
def runs():
    return _run(perturb=False), _run(perturb=True)


def test_perturbed_truth_changes_nothing_the_stack_sees(runs) -> None:
    (clean, _, clean_est), (dirty, _, dirty_est) = runs
    assert len(clean_est) == len(dirty_est) > 100
    for a, b in zip(clean_est, dirty_est, strict=True):
        assert a.bank_rad == b.bank_rad and a.grade_rad == b.grade_rad and a.roll_rad == b.roll_rad
    for channel in ("commands/steering_wheel_deg", "commands/throttle", "sensors/ay_mps2"):
        np.testing.assert_array_equal(clean.trace.column(channel), dirty.trace.column(channel))
    # ...while the scored truth did change, so the perturbation was real.
    assert not np.array_equal(
        clean.trace.column("pairs/bank_deg/truth"), dirty.trace.column("pairs/bank_deg/truth")
    )


def test_estimates_are_a_function_of_the_bus_alone(runs) -> None:
    from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
    from mjdrive.models.params import load_vehicle

    (_, samples, estimates), _ = runs
    replay = DualUkf(load_vehicle("sedan"), DualUkfConfig())
    for sample, online in zip(samples, estimates, strict=True):
        offline = replay.step(sample)
        assert offline.bank_rad == online.bank_rad
        assert offline.grade_rad == online.grade_rad
        assert offline.roll_rad == online.roll_rad


EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _user_run(perturb: bool):
    """lk-bank with the user-written bank filter and PID keeper of examples/ in the loop,
    each spied on: what it received and what it returned."""
    sys.path.insert(0, str(EXAMPLES))
    try:
        from bank_filter import BankFilter
        from my_keeper import PidKeeper
    finally:
        sys.path.remove(str(EXAMPLES))
    seen: dict[str, list] = {"estimator": [], "lateral": []}

    class SpyFilter(BankFilter):
        def step(self, sample):
            out = super().step(sample)
            seen["estimator"].append((sample, out))
            return out

    class SpyKeeper(PidKeeper):
        def step(self, inputs):
            out = super().step(inputs)
            seen["lateral"].append((inputs, out))
            return out

    run = ScenarioRun(_scenario(), components={"estimator": SpyFilter, "lateral": SpyKeeper})
    if perturb:
        _perturb_truth(run)
    return run.run(), seen


@pytest.fixture(scope="module")
def user_runs():
    return _user_run(perturb=False), _user_run(perturb=True)


@pytest.mark.slow
def test_user_components_get_only_bus_types_and_no_truth(user_runs) -> None:
    from mjdrive.estimation.road_state import RoadStateEstimate
    from mjdrive.scenarios.stack_io import LateralInputs
    from mjdrive.vehicle.bus import LanePreview, SensorSample

    (clean, seen), (dirty, dirty_seen) = user_runs
    assert len(seen["lateral"]) > 30 and len(seen["estimator"]) > 100
    for sample, _ in seen["estimator"]:
        assert type(sample) is SensorSample
    for inputs, _ in seen["lateral"][1:]:
        assert type(inputs) is LateralInputs
        assert type(inputs.sample) is SensorSample and type(inputs.preview) is LanePreview
        assert type(inputs.estimate) is RoadStateEstimate  # the user estimator's, passed on
    for (_, a), (_, b) in zip(seen["estimator"], dirty_seen["estimator"], strict=True):
        assert a.bank_rad == b.bank_rad and a.roll_rad == b.roll_rad
    for (_, a), (_, b) in zip(seen["lateral"], dirty_seen["lateral"], strict=True):
        assert a.road_wheel_angle_rad == b.road_wheel_angle_rad
    np.testing.assert_array_equal(
        clean.trace.column("commands/steering_wheel_deg"),
        dirty.trace.column("commands/steering_wheel_deg"),
    )
    assert not np.array_equal(
        clean.trace.column("pairs/bank_deg/truth"), dirty.trace.column("pairs/bank_deg/truth")
    )
