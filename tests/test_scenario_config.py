"""Scenario files: schema validation, overrides with suggestions, round trip through run.toml."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from mjdrive.scenarios.config import (
    ScenarioError,
    builtin_scenario_names,
    parse_override,
    resolve_scenario,
    to_toml,
)


def test_every_builtin_scenario_resolves() -> None:
    names = builtin_scenario_names()
    assert {"banked-curve", "flat-dlc", "public-road", "xodr-curve"} <= set(names)
    for name in names:
        scenario = resolve_scenario(name)
        assert scenario["name"] == name
        assert scenario["description"]


def test_override_types_and_nested_free_tables() -> None:
    scenario = resolve_scenario(
        "banked-curve",
        [
            "duration_s=12",
            "seed=7",
            "vehicle.plant_overrides.chassis.mass_kg=1800.0",
            "sensors.overrides.ax.bias=0.1",
        ],
    )
    assert scenario["duration_s"] == 12.0 and isinstance(scenario["duration_s"], float)
    assert scenario["seed"] == 7
    assert scenario["vehicle"]["plant_overrides"] == {"chassis.mass_kg": 1800.0}
    assert scenario["sensors"]["overrides"] == {"ax.bias": 0.1}


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("duraton_s=3", "did you mean 'duration_s'"),
        ("initial.sped_kph=3", "did you mean 'initial.speed_kph'"),
        ("duration_s=fast", "must be a number"),
        ("seed=1.5", "must be an integer"),
        ("stack.lateral=warp", "is not one of"),
        ("duration_s=-1", "must be > 0"),
        ("novalue", "expected key=value"),
    ],
)
def test_bad_overrides_name_the_key(override: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        resolve_scenario("banked-curve", [override])


def test_unknown_scenario_suggests_a_name() -> None:
    with pytest.raises(ScenarioError, match="did you mean 'flat-dlc'"):
        resolve_scenario("flat-dcl")


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = [")
    with pytest.raises(ScenarioError, match="bad.toml: malformed TOML"):
        resolve_scenario(str(bad))
    typo = tmp_path / "typo.toml"
    typo.write_text("[intial]\nspeed_kph = 10\n")
    with pytest.raises(
        ScenarioError, match="typo.toml: unknown key 'intial'; did you mean 'initial'"
    ):
        resolve_scenario(str(typo))
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[initial]\nspeed_kph = 'fast'\n")
    with pytest.raises(ScenarioError, match="'initial.speed_kph' must be a number"):
        resolve_scenario(str(wrong))


def test_relative_road_file_is_relative_to_the_scenario(tmp_path: Path) -> None:
    user = tmp_path / "mine.toml"
    user.write_text('[road]\nfile = "roads/r.toml"\n')
    scenario = resolve_scenario(str(user))
    assert scenario["road"]["file"] == str((tmp_path / "roads" / "r.toml").resolve())


def test_resolved_scenario_round_trips_through_toml() -> None:
    scenario = resolve_scenario("flat-dlc", ["vehicle.nominal_overrides.chassis.mass_kg=1700.0"])
    assert tomllib.loads(to_toml(scenario)) == scenario


def test_parse_override_literals() -> None:
    assert parse_override("a=1") == ("a", 1)
    assert parse_override("a=1.5") == ("a", 1.5)
    assert parse_override("a=true") == ("a", True)
    assert parse_override("a=[1, 2]") == ("a", [1, 2])
    assert parse_override("road.file=x/y.xodr") == ("road.file", "x/y.xodr")
