"""The public Python API: typed frozen scenarios, runs with user components, comparisons, and
the pytest plugin's readable metric assertions."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import mjdrive
from mjdrive.scenarios.stack_io import LateralInputs, LateralOutput
from mjdrive.testing import assert_metrics, below, between


class HoldStraight:
    """A user lateral controller: feed-forward on the preview curvature only."""

    def __init__(self, *, context: mjdrive.ComponentContext, gain: float = 1.0) -> None:
        self.wheelbase_m = context.params.chassis.wheelbase_m
        self.gain = gain

    def step(self, inputs: LateralInputs) -> LateralOutput:
        kappa = float(inputs.preview.curvature_at(0.0))
        return LateralOutput(self.gain * self.wheelbase_m * kappa, {"user_kappa_1pm": kappa})


def test_load_scenario_is_typed_frozen_and_validated() -> None:
    scenario = mjdrive.load_scenario("lk-bank", overrides={"duration_s": 12, "seed": 3})
    assert isinstance(scenario, mjdrive.Scenario)
    assert (scenario.name, scenario.duration_s, scenario.seed) == ("lk-bank", 12.0, 3)
    assert scenario.stack.lateral == "rhsc" and scenario.stack.estimator == "dual-ukf"
    assert scenario.get("initial.speed_kph") == 100.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.seed = 4  # type: ignore[misc]
    with pytest.raises(TypeError):
        scenario.config["seed"] = 4  # type: ignore[index]
    listed = mjdrive.load_scenario("lk-bank", ["duration_s=12", "seed=3"])
    assert listed.to_dict() == scenario.to_dict()
    changed = scenario.with_overrides({"lane_keeper.use_bank_estimate": False})
    assert changed.get("lane_keeper.use_bank_estimate") is False
    assert scenario.get("lane_keeper.use_bank_estimate") is True  # the original is unchanged
    with pytest.raises(mjdrive.ScenarioError, match="unknown key 'duraton_s'.*'duration_s'"):
        mjdrive.load_scenario("lk-bank", overrides={"duraton_s": 1.0})
    with pytest.raises(mjdrive.ScenarioError, match="'seed' must be an integer"):
        scenario.with_overrides({"seed": "x"})


def test_importing_mjdrive_is_cheap() -> None:
    code = "import sys, mjdrive; mjdrive.__dir__(); print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert {"load_scenario", "run", "compare", "LateralController"} <= set(dir(mjdrive))


@pytest.fixture(scope="module")
def user_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "hold"
    return mjdrive.run("lk-bank", lateral=HoldStraight, out=out, duration_s=1.0, record=False)


@pytest.mark.slow
def test_run_with_a_user_class_returns_metrics_trace_and_folder(user_result) -> None:
    result = user_result
    assert result.completed and result.folder.is_dir()
    assert result.metrics["simulated_s"] == pytest.approx(1.0)
    time = result.trace["time_s"]
    offset = result.trace["truth/lateral_offset_m"]
    assert isinstance(offset, np.ndarray) and offset.shape == time.shape and time.size >= 20
    assert not offset.flags.writeable
    assert np.all(np.isfinite(result.trace["control/user_kappa_1pm"]))  # the user's details
    assert result.scenario.stack.lateral == "test_api:HoldStraight"
    recorded = tomllib.loads((result.folder / "run.toml").read_text())["stack"]
    assert recorded["provenance"]["lateral"]["built_by"] == "caller"
    assert recorded["provenance"]["lateral"]["import_path"] == "test_api:HoldStraight"


@pytest.mark.slow
def test_failed_metric_assertion_shows_scenario_seed_and_table(user_result) -> None:
    assert_metrics(user_result, speed_mean_kph=between(90.0, 110.0))
    with pytest.raises(AssertionError) as info:
        assert_metrics(user_result, offset_max_abs_m=below(-1.0), no_such_metric=below(1.0))
    text = str(info.value)
    assert "scenario 'lk-bank' (seed 13, 1.0 s simulated, lateral = test_api:HoldStraight)" in text
    assert "offset_max_abs_m = " in text and "expected < -1" in text
    assert "no metric 'no_such_metric'" in text
    assert "speed_mean_kph" in text and "<-- expected < -1" in text  # the whole table, marked
    assert str(user_result.folder) in text


@pytest.mark.slow
def test_compare_variants_of_one_scenario(tmp_path) -> None:
    comparison = mjdrive.compare(
        "lk-bank",
        {"user": {"lateral": HoldStraight}, "nobank": {"lane_keeper.use_bank_estimate": False}},
        out=tmp_path / "cmp",
        duration_s=0.6,
        record=False,
    )
    assert set(comparison.runs) == {"user", "nobank"}
    assert comparison.runs["user"].scenario.stack.lateral == "test_api:HoldStraight"
    assert comparison.runs["nobank"].scenario.get("lane_keeper.use_bank_estimate") is False
    assert "offset_max_abs_m_user" in comparison.metrics
    assert (tmp_path / "cmp" / "user" / "run.toml").is_file()
    table = comparison.table(["offset_max_abs_m"])
    assert "user" in table.splitlines()[0] and "nobank" in table.splitlines()[0]


def test_compare_refuses_one_object_in_two_variants(tmp_path) -> None:
    class Keeper:
        def step(self, inputs: LateralInputs) -> LateralOutput:
            return LateralOutput(0.0, {})

    shared = Keeper()
    with pytest.raises(mjdrive.ScenarioError, match="share one Keeper object in 'lateral'"):
        mjdrive.compare("lk-bank", {"a": {"lateral": shared}, "b": {"lateral": shared}},
                        out=tmp_path)  # fmt: skip
    assert not any(tmp_path.iterdir())


def test_protocols_are_over_bus_types() -> None:
    import typing

    from mjdrive.scenarios import protocols

    for protocol in protocols.PROTOCOLS.values():
        hints = typing.get_type_hints(protocol.step, vars(protocols) | {
            "LeadEstimate": object, "LeadPrediction": object})  # fmt: skip
        assert typing.Any not in hints.values()
    assert isinstance(HoldStraight.__new__(HoldStraight), mjdrive.LateralController)


class GentleAccel:
    """A user longitudinal controller: a constant small acceleration request."""

    def step(self, inputs: mjdrive.LongitudinalInputs) -> mjdrive.LongitudinalOutput:
        assert isinstance(inputs.estimates, mjdrive.Estimates)
        return mjdrive.LongitudinalOutput(acceleration_mps2=0.1, details={"user_accel": 0.1})


@pytest.mark.slow
def test_run_with_a_user_object_and_a_named_builtin(tmp_path) -> None:
    result = mjdrive.run(
        "banked-curve",
        longitudinal=GentleAccel(),
        estimator="dual-ukf",
        out=tmp_path / "r",
        duration_s=0.5,
        record=False,
    )
    assert result.scenario.stack.estimator == "dual-ukf"
    assert result.scenario.stack.longitudinal == "test_api:GentleAccel"
    np.testing.assert_array_equal(result.trace["commands/acceleration_mps2"][1:], 0.1)
    assert np.isfinite(result.trace["pairs/bank_deg/estimate"][-1])
    provenance = result.scenario.get("stack.provenance.longitudinal")
    assert "arguments not recorded" in provenance["note"]
