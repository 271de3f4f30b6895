"""The plant's fused compiled readers against the Python references, to the last bit:
`plant_truth_road` (`vehicle.plant_truth_native`: `Road.project`, the road angles, the truth)
against `Road.project` and the reader's Python road path, and `plant_sense` (the readout, the
bus row and its corruption in one call) against `SensorSuite.sample(ideal_signals())`."""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.plant_truth_native import pack_projection
from mjdrive.vehicle.readout_native import TRUTH_FIELDS
from mjdrive.vehicle.sensors import SAMPLE_FIELDS, SensorConfig
from mjdrive.vehicle.truth import GroundTruth
from mjdrive.world.opendrive import load_opendrive
from mjdrive.world.opendrive_network import OpenDriveIgnoredWarning
from mjdrive.world.road_file import load_road

PARAMS = load_vehicle("sedan")
DATA = Path(__file__).resolve().parents[1] / "data" / "roads"
ROADS = ("banked-curve", "public-road", "flat-straight", str(DATA / "crest-curve.xodr"))


def _plant(road, *, sensors: SensorConfig | None = None, seed: int = 4) -> Plant:
    lane = road.lane_center_t_m(0)
    plant = Plant(
        road=road,
        params=PARAMS,
        initial=InitialState(station_m=30.0, lateral_offset_m=lane, speed_mps=22.0),
        sensors=sensors or SensorConfig.default(),
        rng=np.random.default_rng(seed),
    )
    require_compiled(plant._loop is not None, "plant_kernel")
    return plant


def _command(k: int) -> bus.DriverCommand:
    return bus.DriverCommand(
        road_wheel_angle_rad=0.015 * math.sin(0.03 * k),
        throttle=0.5 if k < 120 else 0.1,
        brake_pressure_bar=12.0 if 160 <= k < 200 else 0.0,
    )


def _assert_same(got, want) -> None:
    for field in dataclasses.fields(want):
        np.testing.assert_array_equal(getattr(got, field.name), getattr(want, field.name))


@pytest.mark.filterwarnings("ignore::mjdrive.world.opendrive_network.OpenDriveIgnoredWarning")
@pytest.mark.parametrize("name", ROADS)
def test_compiled_projection_and_truth_are_the_python_ones(name):
    """Along a drive (and at points scattered around the car) the C projection is
    `Road.project` bit for bit, and the truth that of the reader's Python road path."""
    road = load_road(name)
    assert pack_projection(road) is not None
    plant = _plant(road)
    reader = plant._loop.reader
    rng = np.random.default_rng(9)
    for k in range(250):
        plant.step(_command(k), n_steps=5)
        if k % 5:
            continue
        guess = plant.truth().station_m + rng.normal(0.0, 2.0)
        got = reader.truth(s_guess=guess)
        proj = reader._proj
        reader._proj = None  # the Python projection and angles
        want = reader.truth(s_guess=guess)
        reader._proj = proj
        _assert_same(got, want)
        x, y = float(plant.data.qpos[0]), float(plant.data.qpos[1])
        fp = road.project(x, y, s_guess=guess)
        assert (got.station_m, got.lateral_offset_m) == (fp.s_m, fp.t_m)


def test_uncovered_roads_keep_the_python_projection():
    """Roads with a lateral surface (crossfall) or curve pieces (paramPoly3) are not packed:
    their truth keeps the Python projection."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveIgnoredWarning)
        crossfall = load_opendrive(DATA / "banked_network.xodr", route=["1", "2", "3"])
        curves = load_opendrive(DATA / "jolengatan.xodr")
    assert crossfall.lateral is not None and curves.plan_view._curve_knots
    assert pack_projection(crossfall) is None and pack_projection(curves) is None


def test_fused_sense_is_the_suite_sample_of_the_ideal_signals():
    """Two plants with the same seed, one sampling through `plant_sense`, the other through
    `SensorSuite.sample(ideal_signals())`: the same bus, through the ring's filling (delays),
    dropouts (the gear too), quantisation and a block refill."""
    road = load_road("banked-curve")
    config = SensorConfig.default().with_overrides(
        {
            "ax.delay_s": 0.04,
            "yaw_rate.dropout_probability": 0.2,
            "wheel_speed.dropout_probability": 0.1,
            "gear.dropout_probability": 0.3,
            "engine_speed.quantum": 0.5,
        }
    )
    fused, reference = _plant(road, sensors=config), _plant(road, sensors=config)
    assert fused.sensor_suite.compiled
    for k in range(300):  # more than a 256-sample block
        cmd = _command(k)
        fused.step(cmd, n_steps=5)
        reference.step(cmd, n_steps=5)
        assert fused.time_s == fused.data.time == reference.time_s
        got = fused.sense()
        want = reference.sensor_suite.sample(reference.ideal_signals())
        _assert_same(got, want)


def test_positional_records_follow_the_dataclass_field_order():
    """`_publish` and `NativeReader.truth` build SensorSample and GroundTruth positionally."""
    assert tuple(f.name for f in dataclasses.fields(bus.SensorSample)) == SAMPLE_FIELDS
    assert tuple(f.name for f in dataclasses.fields(GroundTruth)) == TRUTH_FIELDS
