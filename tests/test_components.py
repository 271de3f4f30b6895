"""User components in the loop: named by import path or entry point, or given from Python;
checked against the slot's protocol with one error naming the key; recorded in run.toml."""

from __future__ import annotations

import sys
import textwrap
import tomllib
from pathlib import Path
from re import escape as re_escape

import numpy as np
import pytest

from mjdrive.scenarios.cli import main
from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun

KEEPER = """
from mjdrive.scenarios.stack import PathFollowerLateral
from mjdrive.scenarios.stack_io import LateralOutput

class Keeper:
    '''The built-in path follower, as a user component (so its commands must match).'''

    def __init__(self, *, context, scale=1.0):
        self.inner = PathFollowerLateral(params=context.params, plan=context.plan)
        self.scale = scale

    def step(self, inputs):
        out = self.inner.step(inputs)
        return LateralOutput(self.scale * out.road_wheel_angle_rad, out.details)

class NoStep:
    def __init__(self):
        pass

class WrongStep:
    def step(self):
        return None

class WrongOutput:
    def step(self, inputs):
        return 0.01
"""

SCENARIO = """
description = "a user keeper named by import path"
duration_s = {duration}
seed = 4

[road]
name = "banked-curve"

[stack]
lateral = "{lateral}"
{options}
"""


def _write(tmp_path: Path, lateral: str, options: str = "", duration: float = 0.4) -> Path:
    module = tmp_path / "user_keepers.py"
    module.write_text(textwrap.dedent(KEEPER))
    path = tmp_path / "user.toml"
    path.write_text(SCENARIO.format(lateral=lateral, options=options, duration=duration))
    return path


@pytest.fixture(autouse=True)
def _forget_user_modules():
    yield
    for name in [n for n in sys.modules if n.startswith(("user_keepers", "fakepkg_keeper"))]:
        del sys.modules[name]


@pytest.mark.slow
def test_named_component_runs_like_the_builtin_and_is_recorded(tmp_path, capsys) -> None:
    path = _write(tmp_path, "user_keepers:Keeper", "[stack.lateral_options]\nscale = 1.0")
    assert main(["run", str(path), "--no-rerun", "--out", str(tmp_path / "user")]) == 0
    err = capsys.readouterr().err
    assert "stack.lateral imports user_keepers:Keeper" in err
    recorded = tomllib.loads((tmp_path / "user" / "run.toml").read_text())["stack"]
    assert recorded["lateral"] == "user_keepers:Keeper"
    assert recorded["import_dir"] == str(tmp_path.resolve())
    provenance = recorded["provenance"]["lateral"]
    assert provenance["import_path"] == "user_keepers:Keeper"
    assert provenance["file"].endswith("user_keepers.py") and len(provenance["sha256"]) == 64
    builtin = resolve_scenario(str(path))
    builtin["stack"].update(lateral="path-follower", lateral_options={})
    builtin = ScenarioRun(builtin).run()
    user = ScenarioRun(resolve_scenario(str(tmp_path / "user" / "run.toml"))).run()
    np.testing.assert_array_equal(  # the same inputs, so the same commands
        builtin.trace.column("commands/steering_wheel_deg"),
        user.trace.column("commands/steering_wheel_deg"),
    )


@pytest.mark.parametrize(
    ("lateral", "options", "expected"),
    [
        ("no_such_module:Keeper", "", "no module named 'no_such_module'"),
        ("user_keepers:Missing", "", "module 'user_keepers' has no attribute 'Missing'"),
        ("user_keepers:NoStep", "", "has no step() method; the LateralController protocol"),
        ("user_keepers:WrongStep", "", "does not fit the LateralController protocol"),
        ("user_keepers:Keeper", "[stack.lateral_options]\nscael = 2.0", "unexpected keyword"),
        ("user_keepers:Keeper:x", "", "is not an import path"),
    ],
)
def test_bad_component_is_one_error_naming_the_key(
    tmp_path, capsys, lateral, options, expected
) -> None:
    path = _write(tmp_path, lateral, options)
    out = tmp_path / "out"
    assert main(["run", str(path), "--no-rerun", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("mjdrive: error: scenario: 'stack.lateral")
    assert expected in err
    assert not out.exists()  # nothing written


@pytest.mark.slow
def test_wrong_output_type_stops_the_run_naming_the_key(tmp_path, capsys) -> None:
    path = _write(tmp_path, "user_keepers:WrongOutput")
    assert main(["run", str(path), "--no-rerun", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'stack.lateral' = 'user_keepers:WrongOutput': step() returned float" in err
    assert "returns a LateralOutput" in err


def _fake_distribution(root: Path) -> None:
    """An installed package `fakepkg 1.2.3` registering `lateral.fake-keeper`."""
    (root / "fakepkg_keeper.py").write_text(textwrap.dedent(KEEPER) + "\nIMPORTED = True\n")
    info = root / "fakepkg-1.2.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fakepkg\nVersion: 1.2.3\n")
    (info / "entry_points.txt").write_text(
        "[mjdrive.components]\nlateral.fake-keeper = fakepkg_keeper:Keeper\n"
    )
    (info / "top_level.txt").write_text("fakepkg_keeper\n")
    (info / "RECORD").write_text("fakepkg_keeper.py,,\n")


def test_registered_component_is_listed_without_being_imported(
    tmp_path, monkeypatch, capsys
) -> None:
    _fake_distribution(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    assert "fake-keeper = fakepkg_keeper:Keeper (fakepkg 1.2.3)" in listing
    resolve_scenario("lk-bank")
    assert "fakepkg_keeper" not in sys.modules  # nothing a scenario does not name
    run = ScenarioRun(resolve_scenario("lk-bank", ["stack.lateral=fake-keeper",
                                                   "duration_s=0.2"]))  # fmt: skip
    assert "fakepkg_keeper" in sys.modules
    provenance = run.scenario["stack"]["provenance"]["lateral"]
    assert provenance["package"] == "fakepkg" and provenance["version"] == "1.2.3"
    assert provenance["registered_as"] == "fake-keeper"
    assert "stack.lateral imports fakepkg_keeper:Keeper (fakepkg 1.2.3)" in capsys.readouterr().err


def test_unknown_name_lists_builtins_and_registered(tmp_path, monkeypatch) -> None:
    _fake_distribution(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(
        ScenarioError,
        match=r"'stack.lateral' = 'fake-keep' is not one of "
        r"path-follower, rhsc, lqr, fake-keeper; did you mean 'fake-keeper'",
    ):
        resolve_scenario("lk-bank", ["stack.lateral=fake-keep"])


def test_options_for_a_builtin_are_refused(tmp_path) -> None:
    scenario = resolve_scenario("lk-bank", ["stack.lateral_options.gain=2.0"])
    with pytest.raises(ScenarioError, match="'stack.lateral_options' is for components named"):
        ScenarioRun(scenario)


class _Lead:
    def step(self, sample):  # the lead protocol calls step(radar=..., sample=...)
        return None, {}


class _Longitudinal:
    def step(self, inputs, dt_s):  # one argument too many
        return None


class _DictEstimator:
    def step(self, sample):
        return {"bank_rad": 0.0}


@pytest.mark.parametrize(
    ("slot", "component", "expected"),
    [
        ("lead_estimator", _Lead(), "does not fit the LeadEstimator protocol"),
        ("longitudinal", _Longitudinal(), "does not fit the LongitudinalController protocol"),
        ("estimator", 3.0, "has no step() method; the RoadEstimator protocol"),
        ("wheel", _Lead(), "unknown slot(s) wheel"),
    ],
)
def test_caller_component_breaking_its_protocol_is_refused(slot, component, expected) -> None:
    scenario = resolve_scenario("lk-bank", ["duration_s=0.2"])
    with pytest.raises(ScenarioError, match=re_escape(expected)):
        ScenarioRun(scenario, components={slot: component})


def test_estimator_returning_the_wrong_type_stops_at_its_first_call() -> None:
    run = ScenarioRun(
        resolve_scenario("lk-bank", ["duration_s=0.1"]), components={"estimator": _DictEstimator()}
    )
    with pytest.raises(ScenarioError, match="'stack.estimator' = 'test_components:_DictEstimator'"
                       ": step\\(\\) returned dict; the RoadEstimator protocol returns a "
                       "RoadStateEstimate or None"):  # fmt: skip
        run.run()
