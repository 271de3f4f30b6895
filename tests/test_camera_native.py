"""The compiled lane-camera preview (`vehicle.camera_native`) gives the numpy path's previews to
the last bit: banked and flat roads, lane centres off the reference line, the road's ends."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from native_support import require_compiled
from road_builders import two_lane_road

from mjdrive.vehicle.camera import CameraConfig, LaneCamera, LaneGeometry
from mjdrive.vehicle.camera_native import STEM, compiled_preview, library
from mjdrive.world.planview import Segment
from mjdrive.world.profiles import CubicProfile, piecewise_linear
from mjdrive.world.road import Road


def _road(*, banked: bool) -> Road:
    segments = [
        Segment("line", 150.0, 0.0, 0.0),
        Segment("spiral", 90.0, 0.0, 0.004),
        Segment("arc", 420.0, 0.004, 0.004),
        Segment("spiral", 90.0, 0.004, -0.01),
        Segment("arc", 200.0, -0.01, -0.01),
        Segment("spiral", 50.0, -0.01, 0.0),
    ]
    bank = (
        piecewise_linear(
            stations_m=np.array([0.0, 150.0, 240.0, 660.0, 750.0, 950.0]),
            values=np.array([0.0, 0.0, 0.06, 0.06, -0.09, -0.09]),
        )
        if banked
        else CubicProfile.zero()
    )
    return two_lane_road(segments, elevation=CubicProfile.zero(), superelevation=bank)


def _cameras(road: Road, centre_m: float, seed: int) -> tuple[LaneCamera, LaneCamera]:
    lane = LaneGeometry(centre_offset_m=centre_m, width_m=3.6)
    config = CameraConfig()
    compiled, numpy_path = (
        LaneCamera(road=road, lane=lane, config=config, rng=np.random.default_rng(seed))
        for _ in range(2)
    )
    numpy_path._compiled = None  # the numpy path, looked up no further
    return compiled, numpy_path


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("banked", [True, False])
@pytest.mark.parametrize("centre_m", [0.0, -3.6, 1.75, 400.0])
def test_compiled_preview_is_the_numpy_preview(banked, centre_m) -> None:
    require_compiled(library() is not None, STEM)
    road = _road(banked=banked)
    compiled, numpy_path = _cameras(road, centre_m, seed=int(banked) + abs(int(centre_m)))
    rng = np.random.default_rng(9)
    stations = [-20.0, 0.0, 1e-9, road.length_m - 35.0, road.length_m, road.length_m + 10.0]
    stations += [*road.plan_view._ks, *rng.uniform(0.0, road.length_m, 300)]
    for k, station in enumerate(stations):
        truth = SimpleNamespace(
            station_m=float(station),
            speed_mps=float(rng.uniform(0.0, 60.0)),
            lateral_offset_m=float(rng.normal()),
            heading_error_rad=float(rng.normal(scale=0.01)),
        )
        a = compiled.observe(time_s=0.05 * k, truth=truth)
        b = numpy_path.observe(time_s=0.05 * k, truth=truth)
        for field in ("lateral_offset_m", "heading_error_rad", "lane_width_m"):
            assert _same_bits(getattr(a, field), getattr(b, field)), field
        assert _same_bits(a.preview_distance_m, b.preview_distance_m), station
        assert _same_bits(a.curvature_1pm, b.curvature_1pm), station
    assert compiled._compiled is not None


def test_compiled_preview_leaves_the_numpy_path_its_own_cases() -> None:
    """A NaN station gives numpy's NaNs; a step that is not positive and finite (one preview
    point, an infinite speed) is left to `np.linspace`."""
    require_compiled(library() is not None, STEM)
    road = _road(banked=True)
    lane = LaneGeometry(centre_offset_m=-3.6, width_m=3.6)
    preview = compiled_preview(road=road, lane=lane, points=16)
    assert preview is not None
    distances, curvature = preview(math.nan, 30.0)
    assert np.isnan(curvature).all() and distances[-1] == 30.0
    assert preview(100.0, math.inf) is None
    assert compiled_preview(road=road, lane=lane, points=1)(100.0, 30.0) is None
    lanes = LaneGeometry(centre_offset_m=0.0, width_m=3.6, lanes=object())
    assert compiled_preview(road=road, lane=lanes, points=16) is None


def test_without_the_library_the_numpy_path_runs_and_says_so(monkeypatch, capsys) -> None:
    from mjdrive.vehicle import camera_native, native_build

    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    monkeypatch.setattr(camera_native.KERNELS, "_tried", False)
    monkeypatch.setattr(camera_native.KERNELS, "_lib", None)
    monkeypatch.setattr(native_build, "_announced", set())
    road = _road(banked=True)
    lane = LaneGeometry(centre_offset_m=-3.6, width_m=3.6)
    camera = LaneCamera(road=road, lane=lane, config=CameraConfig(), rng=np.random.default_rng(1))
    truth = SimpleNamespace(
        station_m=300.0, speed_mps=25.0, lateral_offset_m=0.1, heading_error_rad=0.0
    )
    assert camera._compiled is None
    assert camera.compute_path == "python"  # what the run records (camera_preview_compiled 0)
    assert camera.observe(time_s=0.0, truth=truth).curvature_1pm.shape == (16,)
    err = capsys.readouterr().err
    assert err.count("the lane camera's preview runs its Python path (MJDRIVE_NO_NATIVE=1)") == 1
