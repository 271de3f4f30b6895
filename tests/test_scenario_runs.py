"""End-to-end runs through the scenario layer: outputs, determinism, recordings, interruption."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mjdrive.scenarios.config import resolve_scenario
from mjdrive.scenarios.outputs import run_scenario


def _entity_paths(rrd: Path) -> set[str]:
    from rerun.chunk import RrdReader

    store = RrdReader(rrd).store()
    return {str(path) for path in store.schema().entity_paths()}


@pytest.fixture(scope="module")
def banked_run(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("banked")
    scenario = resolve_scenario("banked-curve", ["duration_s=6"])
    return folder, run_scenario(scenario, folder)


@pytest.mark.slow
def test_run_writes_every_output(banked_run) -> None:
    folder, outputs = banked_run
    for name in ("recording.rrd", "metrics.json", "report.png", "run.toml"):
        assert (folder / name).stat().st_size > 0, name
    metrics = json.loads((folder / "metrics.json").read_text())
    for key in ("offset_mean_m", "offset_std_m", "offset_max_abs_m", "heading_err_std_deg"):
        assert math.isfinite(metrics[key]), key
    names = {"end_reason", "plant_path"}  # the two documented non-numeric entries
    assert all(isinstance(v, float) for k, v in metrics.items() if k not in names)
    assert metrics["end_reason"] == "duration"
    assert metrics["plant_path"] in ("compiled", "compiled-tire", "python")
    assert metrics["run_completed"] == 1.0
    assert metrics["simulated_s"] == pytest.approx(6.0, abs=0.02)
    assert "banked-curve" in outputs.summary and "outputs:" in outputs.summary


@pytest.mark.slow
def test_run_toml_reproduces_the_run(banked_run, tmp_path: Path) -> None:
    folder, outputs = banked_run
    again = run_scenario(resolve_scenario(str(folder / "run.toml")), tmp_path)
    for key in ("offset_mean_m", "offset_std_m", "heading_err_std_deg", "fuel_g"):
        assert again.metrics[key] == outputs.metrics[key], key


@pytest.mark.slow
def test_other_seed_changes_the_noise(banked_run, tmp_path: Path) -> None:
    _, outputs = banked_run
    other = run_scenario(resolve_scenario("banked-curve", ["duration_s=6", "seed=99"]), tmp_path)
    assert other.metrics["offset_std_m"] != outputs.metrics["offset_std_m"]


@pytest.mark.slow
def test_recording_loads_with_rerun_and_holds_the_entities(banked_run) -> None:
    folder, _ = banked_run
    paths = _entity_paths(folder / "recording.rrd")
    expected = {
        "/world/road/surface",
        "/world/road/markings/edges",
        "/world/road/lane_centre",
        "/world/ego/chassis",
        "/world/ego/chassis/body_shell",
        "/world/ego/wheel_fl/tire_visual_fl",
        "/world/ego_trail",
        "/truth/lateral_offset_m",
        "/sensors/ay_mps2",
        "/commands/steering_wheel_deg",
    }
    assert expected <= paths, expected - paths


@pytest.mark.slow
def test_interrupted_run_leaves_valid_outputs(tmp_path: Path) -> None:
    scenario = resolve_scenario("banked-curve", ["duration_s=20"])

    def interrupt(now_s: float, duration_s: float) -> None:
        if now_s > 2.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scenario(scenario, tmp_path, progress=interrupt)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["run_completed"] == 0.0
    assert 2.0 < metrics["simulated_s"] < 20.0
    assert "/truth/lateral_offset_m" in _entity_paths(tmp_path / "recording.rrd")
    assert not list(tmp_path.glob(".*partial*"))


@pytest.mark.slow
def test_shortened_public_road_run(tmp_path: Path) -> None:
    scenario = resolve_scenario("public-road", ["duration_s=25"])
    outputs = run_scenario(scenario, tmp_path, record=False)
    metrics = outputs.metrics
    assert metrics["run_completed"] == 1.0
    assert abs(metrics["offset_mean_m"]) < 0.3
    assert metrics["speed_mean_kph"] == pytest.approx(100.0, abs=5.0)
    assert not (tmp_path / "recording.rrd").exists()
    assert np.isfinite(metrics["fuel_g"]) and metrics["fuel_g"] > 0.0
