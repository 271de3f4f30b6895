"""Rates and component periods agree: a period is a whole multiple of its call period."""

from __future__ import annotations

import pytest

from mjdrive.scenarios.config import ScenarioError, builtin_scenario_names, resolve_scenario
from mjdrive.scenarios.rates import check_rate_periods


@pytest.mark.parametrize("name", builtin_scenario_names())
def test_builtin_scenarios_agree(name: str) -> None:
    check_rate_periods(resolve_scenario(name))


def test_a_period_that_is_no_multiple_of_its_rate_names_both_keys() -> None:
    scenario = resolve_scenario("lk-bank", ["lane_keeper.rhsc.control_period_s=0.15"])
    with pytest.raises(ScenarioError, match=r"lane_keeper\.rhsc\.control_period_s.*lateral_hz"):
        check_rate_periods(scenario)


def test_a_rate_that_breaks_a_default_period_is_refused() -> None:
    scenario = resolve_scenario("est-road", ["rates.estimator_hz=30"])
    with pytest.raises(ScenarioError, match=r"estimator\.config\.step_s.*its default"):
        check_rate_periods(scenario)


def test_a_period_of_several_call_periods_is_accepted() -> None:
    check_rate_periods(resolve_scenario("lk-bank", ["rates.lateral_hz=20"]))  # solves every 2nd


def test_the_runner_refuses_before_building(tmp_path) -> None:
    from mjdrive.scenarios.runner import ScenarioRun

    with pytest.raises(ScenarioError, match="control_period_s"):
        ScenarioRun(resolve_scenario("lk-bank", ["lane_keeper.rhsc.control_period_s=0.25"]))
