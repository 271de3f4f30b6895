"""The multi-rate schedule: whole multiples only, deterministic call counts and order."""

from __future__ import annotations

import pytest

from mjdrive.scenarios.schedule import MultiRateSchedule, ScheduleError

RATES = {
    "sensor": 100.0,
    "camera": 20.0,
    "estimator": 50.0,
    "lateral": 10.0,
    "longitudinal": 5.0,
    "record": 20.0,
}


def test_tick_is_the_greatest_common_period() -> None:
    schedule = MultiRateSchedule.build(physics_step_s=0.002, rates_hz=RATES)
    assert schedule.tick_steps == 5
    assert schedule.period_steps == {
        "sensor": 5,
        "camera": 25,
        "estimator": 10,
        "lateral": 50,
        "longitudinal": 100,
        "record": 25,
    }


def test_call_counts_over_ten_seconds() -> None:
    schedule = MultiRateSchedule.build(physics_step_s=0.002, rates_hz=RATES)
    ticks = schedule.ticks_for(10.0)
    counts = {name: sum(schedule.due(name, k) for k in range(ticks)) for name in RATES}
    assert counts == {name: int(rate * 10) for name, rate in RATES.items()}


def test_refuses_a_period_that_is_not_a_whole_multiple() -> None:
    with pytest.raises(ScheduleError, match="not a whole multiple of the physics step 0.003"):
        MultiRateSchedule.build(physics_step_s=0.003, rates_hz={"sensor": 100.0})
    with pytest.raises(ScheduleError, match="must be > 0"):
        MultiRateSchedule.build(physics_step_s=0.002, rates_hz={"sensor": 0.0})


def test_everything_runs_at_tick_zero() -> None:
    schedule = MultiRateSchedule.build(physics_step_s=0.001, rates_hz=RATES)
    assert all(schedule.due(name, 0) for name in RATES)
