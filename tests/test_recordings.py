"""Recordings: the blueprint of each scenario kind, the ego from its compiled model standing on
the road, comparisons opening as named recordings with overlaid quantities, `rrd verify`."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjdrive.scenarios import recording_style as st
from mjdrive.scenarios.recording import pairs_without_truth, recording_series
from mjdrive.scenarios.recording_views import EGO_ENTITY, blueprint, layout_for
from mjdrive.scenarios.trace import Trace

KIND_CHANNELS = {
    "lane": [
        "truth/lateral_offset_m", "control/target_offset_m", "truth/heading_error_deg",
        "commands/steering_wheel_deg", "truth/steering_wheel_deg", "control/solve_ms",
        "control/fallback", "control/bank_feedforward_deg", "control/offset_integral_ms",
        "truth/normal_load_0_n", "truth/station_m", "truth/speed_kph", "sensors/ay_mps2",
    ],
    "estimation": [
        "truth/lateral_offset_m", "truth/speed_kph", "truth/gear", "sensors/yaw_rate_degps",
    ],
    "acc": [
        "traffic/front_gap_m", "control/acc_desired_gap_m", "radar/front_range_m",
        "traffic/time_gap_s", "traffic/relative_speed_mps", "radar/front_range_rate_mps",
        "commands/acceleration_mps2", "truth/ax_mps2", "traffic/front_speed_mps",
        "radar/front_track_id", "control/acc_solve_ms", "truth/fuel_rate_gps",
    ],
}  # fmt: skip
ESTIMATED = ("grade_deg", "bank_deg", "roll_deg", "vx_mps", "yaw_rate_degps")


def _trace(kind: str) -> Trace:
    """A short trace with the channels a run of `kind` records (values are irrelevant here)."""
    trace = Trace()
    rng = np.random.default_rng(0)
    for k in range(40):
        trace.begin_row(0.05 * k)
        for name in KIND_CHANNELS[kind]:
            trace.scalar(name, rng.normal())
        if kind != "acc":
            for name in ESTIMATED:
                trace.pair(name, estimate=rng.normal(), truth=rng.normal(), std=0.1)
            trace.scalar("innovations/ay_mps2/value", rng.normal())
            trace.scalar("innovations/ay_mps2/plus_3sigma", 1.0)
            trace.scalar("innovations/ay_mps2/minus_3sigma", -1.0)
        else:
            trace.pair("lead_speed_mps", estimate=20.0, truth=20.1, std=0.2)
            trace.pair("af_dis", estimate=0.5, truth=math.nan, std=0.1)  # trace-driven lead
            trace.pair("pred_2s_cfm_mps", estimate=20.0, truth=20.3)
            trace.scalar("commands/acceleration_mps2", -2.0 if k == 20 else 0.0)
            trace.vector("lead/prediction/car_following/speed_mps", np.full(11, 0.05 * k))
    trace.finish()
    return trace


def _layout(kind: str):
    series = set(recording_series(_trace(kind)))
    return layout_for(kind, series), series


def _all_plots(layout):
    return [*layout.main, *(p for _, plots in layout.tabs for p in plots)]


@pytest.mark.parametrize(
    ("kind", "first"),
    [
        ("lane", {"truth/lateral_offset_m"}),
        ("estimation", {"errors/grade_deg/error"}),
        ("acc", {"traffic/front_gap_m", "control/acc_desired_gap_m"}),
    ],
)
def test_main_quantity_comes_first(kind: str, first: set[str]) -> None:
    layout, _ = _layout(kind)
    assert first <= set(layout.main[0].entities), layout.main[0]
    if kind == "estimation":
        assert "errors/bank_deg/error" in layout.main[1].entities
    if kind == "lane":
        assert not any(
            e.startswith("control/") and "offset" not in e for e in layout.main[0].entities
        )


@pytest.mark.parametrize("kind", sorted(KIND_CHANNELS))
def test_no_plot_mixes_units_and_every_title_names_its_unit(kind: str) -> None:
    layout, series = _layout(kind)
    plots = _all_plots(layout)
    assert plots
    for plot in plots:
        units = {st.series_unit(e) for e in plot.entities}
        assert units == {plot.unit}, (plot.title, units)
        assert set(plot.entities) <= series, plot
        if plot.unit != "1":
            assert plot.title.endswith(f"[{plot.unit}]"), plot.title
    flags = [e for p in plots for e in p.entities if st.is_flag(e)]
    for plot in plots:  # flags (0/1, ids, gears) never share a plot with a physical quantity
        if any(e in flags for e in plot.entities):
            assert all(e in flags for e in plot.entities), plot


@pytest.mark.parametrize("kind", ["lane", "estimation", "acc"])
def test_every_estimate_has_its_band_and_error_plot(kind: str) -> None:
    layout, series = _layout(kind)
    plots = _all_plots(layout)
    with_std = {e.split("/")[1] for e in series if e.endswith("/two_sigma_high")}
    assert with_std
    for q in {e.split("/")[1] for e in series if e.startswith("estimates/")}:
        band = ("two_sigma_high", "two_sigma_low") if q in with_std else ()
        estimate = {f"estimates/{q}/{p}" for p in ("estimate", "truth", *band)}
        error = {f"errors/{q}/{p}" for p in ("error", *band)}
        if f"estimates/{q}/truth" not in series:  # no truth (announced): no error either
            assert not any(e.startswith(f"errors/{q}/") for e in series), q
            estimate, error = estimate - {f"estimates/{q}/truth"}, set()
        assert any(estimate <= set(p.entities) for p in plots), q
        assert not error or any(error <= set(p.entities) for p in plots), q


def test_band_and_error_values_come_from_the_recorded_std() -> None:
    series = recording_series(_trace("lane"))
    _, est = series["estimates/bank_deg/estimate"]
    _, high = series["estimates/bank_deg/two_sigma_high"]
    _, err_low = series["errors/bank_deg/two_sigma_low"]
    np.testing.assert_allclose(high - est, 0.2)
    np.testing.assert_allclose(err_low, -0.2)


def test_acc_prediction_fan_and_braking_onsets() -> None:
    layout, series = _layout("acc")
    fan = next(
        p for _, plots in layout.tabs for p in plots if "lead/measured_speed_mps" in p.entities
    )
    assert any(e.startswith("lead/fan/car_following/") for e in fan.entities)
    assert "acc/braking_onset_gap_m" in layout.main[0].entities
    assert layout.events or "events" not in series
    assert pairs_without_truth(_trace("acc")) == ["af_dis"]  # announced in the event log


def test_blueprint_builds_with_the_follow_camera_and_tabs() -> None:
    import rerun.blueprint as rrb

    layout, _ = _layout("lane")
    bp = blueprint(layout, duration_s=2.0, trail="world/ego_trail")
    assert isinstance(bp, rrb.Blueprint)
    tabs = bp.root_container
    names = [getattr(c, "name", None) for c in tabs.contents]
    assert names[0] == "overview" and {"estimates", "truth"} <= set(names)
    assert EGO_ENTITY == "world/ego/chassis"


# --------------------------------------------------------------------- runs (slow, headless)
def _rerun() -> str:
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def _verify(*files: Path) -> None:
    out = subprocess.run(
        [_rerun(), "rrd", "verify", *map(str, files)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr


def _entity_paths(rrd: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {str(p).lstrip("/") for p in RrdReader(rrd).store().schema().entity_paths()}


def _recording_name(rrd: Path) -> str:
    from rerun.chunk import RrdReader

    for chunk in RrdReader(rrd).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        if "RecordingInfo:name" in batch.schema.names:
            return batch.to_pydict()["RecordingInfo:name"][0][0]
    return ""


@pytest.fixture(scope="module")
def lane_run(tmp_path_factory: pytest.TempPathFactory):
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.outputs import run_scenario

    folder = tmp_path_factory.mktemp("lk")
    return folder, run_scenario(resolve_scenario("lk-bank", ["duration_s=3"]), folder)


@pytest.mark.slow
def test_recording_holds_every_planned_entity_and_verifies(lane_run) -> None:
    from rerun.chunk import RrdReader

    from mjdrive.scenarios.recording_views import scenario_kind

    folder, outputs = lane_run
    rrd = folder / "recording.rrd"
    _verify(rrd, folder / "overlay.rrd")
    paths = _entity_paths(rrd)
    layout = layout_for(
        scenario_kind({"stack": {"lateral": "rhsc"}}), set(recording_series(outputs.trace))
    )
    planned = {e for p in _all_plots(layout) for e in p.entities}
    assert planned <= paths, planned - paths
    scene = {"world/road/surface", "world/road/markings/edges", "world/road/lane_centre",
             "world/control/target", "world/ego_trail", EGO_ENTITY, "world/ego/follow"}  # fmt: skip
    assert scene <= paths, scene - paths
    reader = RrdReader(rrd)
    assert reader.blueprints() and reader.recordings()[0].application_id == "mjdrive lane"
    assert _recording_name(rrd) == "lk-bank"


@pytest.mark.slow
def test_ego_geometry_is_the_compiled_model_and_stands_on_the_road(lane_run) -> None:
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.ego_geometry import lowest_point_m
    from mjdrive.scenarios.scenario_setup import load_scenario_road
    from mjdrive.vehicle.truth import road_frame_fast

    folder, outputs = lane_run
    trace = outputs.trace
    geometry = trace.static["ego_geometry"]
    names = {g.name for g in geometry.geoms}
    assert {"body_shell", "tire_visual_fl", "tire_visual_rr", "hub_fl"} <= names
    assert not any(n.startswith("tire_fl") for n in names)  # the invisible contact sphere
    paths = _entity_paths(folder / "recording.rrd")
    assert {f"world/ego/{g.body}/{g.name}" for g in geometry.geoms} <= paths
    road = load_scenario_road(resolve_scenario("lk-bank"))
    times, body = trace.vectors("pose/body")
    _, wheels = trace.vectors("pose/wheels")
    assert len(times) >= 3
    poses = {geometry.bodies[0]: (body[:, :3], body[:, 3:7])}
    for i, name in enumerate(geometry.bodies[1:5]):
        poses[name] = (wheels[:, 3 * i : 3 * i + 3], wheels[:, 12 + 4 * i : 16 + 4 * i])
    worst_wheel, shell_clearance = 0.0, math.inf
    for k in range(len(times)):
        for g in geometry.geoms:
            position, quat = poses[g.body][0][k], poses[g.body][1][k]
            frenet = road.project(float(position[0]), float(position[1]))
            frame = road_frame_fast(road, station_m=frenet.s_m, offset_m=frenet.t_m)
            point = lowest_point_m(g, position, quat, frame.normal)
            frenet = road.project(float(point[0]), float(point[1]), frenet.s_m)
            frame = road_frame_fast(road, station_m=frenet.s_m, offset_m=frenet.t_m)
            height = float(np.dot(point - frame.position_m, frame.normal))
            if g.name.startswith("tire_visual"):
                worst_wheel = max(worst_wheel, abs(height))
            if g.name == "body_shell":
                shell_clearance = min(shell_clearance, height)
    assert worst_wheel < 0.05, f"lowest wheel point {worst_wheel:.3f} m off the road"
    assert 0.1 < shell_clearance < 0.6, f"body shell bottom {shell_clearance:.3f} m above the road"


@pytest.mark.slow
def test_comparison_opens_as_named_recordings_with_overlays(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from mjdrive.scenarios.cli import main
    from mjdrive.scenarios.comparison import run_comparison
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.overlay import OVERLAY_APP, OVERLAY_RECORDING_ID, view_files

    scenario = resolve_scenario(
        "acc-traffic", ["duration_s=2", 'compare.values=["acc-lq", "acc-nmpc"]',
                        'compare.labels=["lq", "nmpc"]']
    )  # fmt: skip
    run_comparison(scenario, tmp_path)
    files = view_files([tmp_path], blueprint_dir=tmp_path)
    recordings = [f for f in files if f.name == "recording.rrd"]
    overlays = [f for f in files if f.name == "overlay.rrd"]
    assert [_recording_name(f) for f in recordings] == ["acc-traffic-lq", "acc-traffic-nmpc"]
    assert files[-1].suffix == ".rbl" and files[-1].stat().st_size > 0
    _verify(*recordings, *overlays)
    for f in overlays:
        entry = RrdReader(f).recordings()[0]
        assert (entry.application_id, entry.recording_id) == (OVERLAY_APP, OVERLAY_RECORDING_ID)
    merged = set().union(*(_entity_paths(f) for f in overlays))
    assert {"overlay/gap_m/acc-traffic-lq", "overlay/gap_m/acc-traffic-nmpc"} <= merged
    assert main(["view", "--print-only", str(tmp_path)]) == 0


def test_view_refuses_a_folder_without_runs(tmp_path: Path, capsys) -> None:
    from mjdrive.scenarios.cli import main

    assert main(["view", "--print-only", str(tmp_path)]) == 2
    assert "is not a run folder" in capsys.readouterr().err
