"""Wheel contact on the analytic road (issue 20): error bounds at the contact points, the
compiled placement against the Python reference, the foot-point solver, cost independent of
the road, and the speedway."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.validation_driver import ValidationDriver, straight_offset_path
from mjdrive.vehicle.wheel_contact import contact_errors
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.profiles import CubicProfile, elevation_from_grades
from mjdrive.world.road import Road
from mjdrive.world.road_contact import foot_points
from mjdrive.world.road_file import load_road

ROADS = Path(__file__).resolve().parents[1] / "data" / "roads"
HEIGHT_BOUND_M = 1e-4  # issue 20: height within 0.1 mm at the contact point
NORMAL_BOUND_RAD = math.radians(0.005)  # and normal within 0.005 deg


def _plant(road, station, speed, lane=0, seed=0):
    return Plant(
        road=road,
        params=load_vehicle("sedan"),
        initial=InitialState(
            station_m=station, lateral_offset_m=road.lane_center_t_m(lane), speed_mps=speed
        ),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(seed),
    )


def _drive(plant, seconds, speed):
    """Follow the lane centre at `speed`; contact errors and per-wheel contact counts per step."""
    road = plant.road
    lane = road.lane_center_t_m(0)
    driver = ValidationDriver(
        params=plant.params, road=road, path=straight_offset_path(lane), speed_mps=speed, dt_s=0.01
    )
    n = plant.steps_for_period(0.01)
    errors, counts = [], []
    for _ in range(round(seconds / 0.01)):
        command = driver.command(plant.truth())
        for _ in range(n):
            plant.step(command)
            e = contact_errors(plant.model, plant.data, road, plant.index)
            errors.append(e)
            counts.append(np.bincount(e[:, 0].astype(int), minlength=4))
    return np.concatenate(errors), np.array(counts)


def _graded_curve() -> Road:
    """A 600 m left curve (clothoid, R = 300 m arc) on a 6 % grade with a crest curve."""
    return Road(
        name="graded-curve",
        plan_view=PlanView(
            [Segment("spiral", 100.0, 0.0, 1 / 300), Segment("arc", 500.0, 1 / 300, 1 / 300)]
        ),
        elevation=elevation_from_grades(
            stations_m=np.array([0.0, 200.0, 400.0]), grades=np.array([0.06, 0.06, -0.02])
        ),
        superelevation=CubicProfile.zero(),
        lane_count=2,
        lane_width_m=3.6,
        right_edge_t_m=-3.6,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    ("road", "station", "speed"),
    [
        ("banked-curve", 280.0, 27.8),  # bank ramp on the clothoid into the -6 deg arc
        ("graded", 150.0, 25.0),  # curve on a grade through a vertical curve
        ("speedway", 480.0, 46.1),  # the 60 deg bank ramp (0.0147 rad/m) into R = 125 m
        ("esmini", 20.0, 15.0),  # straight_500_superelevation_elevation_curve.xodr
    ],
)
def test_contact_height_and_normal_within_bounds(road, station, speed):
    loaded = {
        "graded": _graded_curve,
        "speedway": lambda: load_road(ROADS / "speedway.xodr"),
        "esmini": lambda: load_road(ROADS / "straight_500_superelevation_elevation_curve.xodr"),
    }.get(road, lambda: load_road(road))()
    plant = _plant(loaded, station, speed)
    errors, counts = _drive(plant, 3.0, speed)
    assert np.all(counts == 1)  # every wheel touches exactly its own plane at every step
    assert errors[:, 1].max() < HEIGHT_BOUND_M
    assert errors[:, 2].max() < NORMAL_BOUND_RAD
    assert plant.contacts.failures == 0


def test_foot_point_is_the_closest_surface_point():
    """On a banked, graded, curving road the foot point's normal passes through the centre,
    and no nearby surface point is closer."""
    road = load_road(ROADS / "straight_500_superelevation_elevation_curve.xodr")
    s, t = np.array([60.0, 130.0, 260.0]), np.array([-1.0, 2.0, -3.0])
    p = road.point(s, t)
    centres = np.stack([p.x_m, p.y_m, p.z_m], -1) + 0.3 * p.normal
    fp = foot_points(road, centres, s + 0.4, t - 0.3)  # a start off the answer
    assert fp.converged.all()
    np.testing.assert_allclose(fp.s_m, s, atol=1e-8)
    np.testing.assert_allclose(fp.t_m, t, atol=1e-8)
    np.testing.assert_allclose(fp.position + 0.3 * fp.normal, centres, atol=1e-9)
    ds, dt = np.meshgrid([-0.05, 0.0, 0.05], [-0.05, 0.0, 0.05])
    for k in range(3):
        q = road.point(s[k] + ds.ravel(), t[k] + dt.ravel())
        dist = np.linalg.norm(np.stack([q.x_m, q.y_m, q.z_m], -1) - centres[k], axis=-1)
        assert dist.min() >= 0.3 - 1e-12


def test_compiled_placement_agrees_with_python():
    plant = _plant(load_road(ROADS / "speedway.xodr"), 500.0, 40.0)
    if not plant.contacts.native:
        pytest.skip("no C compiler here: the Python placement is the only one")
    c = plant.contacts
    for _ in range(40):
        plant.step(bus.DriverCommand(road_wheel_angle_rad=0.01, throttle=0.2), 5)
        mujoco.mj_kinematics(plant.model, plant.data)
        s0, t0 = c.s_m.copy(), c.t_m.copy()
        c.place(kinematics=False)  # C
        pos, quat = plant.data.mocap_pos.copy(), plant.data.mocap_quat.copy()
        s1 = c.s_m.copy()
        c.s_m[:], c.t_m[:] = s0, t0
        c.place_python()
        np.testing.assert_allclose(c.s_m, s1, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(plant.data.mocap_pos, pos, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(plant.data.mocap_quat, quat, rtol=0.0, atol=1e-12)


@pytest.mark.slow
def test_physics_does_not_depend_on_road_length():
    """A 1 km and a 100 km road give the same compiled model (the same geoms and bodies):
    the road is not tessellated for physics."""
    sizes = []
    for length in (1000.0, 100_000.0):
        road = Road(
            name=f"straight-{length:.0f}",
            plan_view=PlanView([Segment("line", length, 0.0, 0.0)]),
            elevation=CubicProfile.zero(),
            superelevation=CubicProfile.zero(),
            lane_count=2,
            lane_width_m=3.6,
            right_edge_t_m=-3.6,
        )
        plant = _plant(road, 100.0, 20.0)
        m = plant.model
        sizes.append((m.ngeom, m.nbody, m.nmesh, m.nmeshvert))
        assert plant.surface.piece_count == 0
    assert sizes[0] == sizes[1]


@pytest.mark.slow
def test_speedway_turn_at_neutral_speed():
    """The speedway's 60 deg arc at 166 km/h: the wheels stay on their planes within the
    bounds, the normal load is 1 / cos 60 deg = 2 x static (no side friction needed), the
    car stays on the road."""
    road = load_road(ROADS / "speedway.xodr")
    plant = _plant(road, 640.0, 46.1)  # on the R = 125 m arc (s = 607-893 m)
    loads = []
    errors, counts = [], []
    for _ in range(6):
        e, c = _drive(plant, 0.5, 46.1)
        errors.append(e)
        counts.append(c)
        loads.append(plant.truth().wheel_normal_load_n.sum())
    errors, counts = np.concatenate(errors), np.concatenate(counts)
    # the car was settled at rest (normal load cos 60 deg = 0.5 x static, suspension at full
    # droop) and then given the speed: the load doubles and it bounces for a moment
    assert np.all(counts[250:] == 1) and np.all(counts <= 1)
    assert errors[:, 1].max() < HEIGHT_BOUND_M and errors[:, 2].max() < NORMAL_BOUND_RAD
    ratio = np.array(loads[-3:]) / plant.static_load_n.sum()
    assert np.all((ratio > 1.8) & (ratio < 2.2))
    low, high = road.drivable_t_m
    assert low < plant.truth().lateral_offset_m < high
    assert plant.contacts.failures == 0


def test_speedway_file_is_the_generated_track():
    """data/roads/speedway.xodr is what world/roads/make_speedway.py writes: a closed 2 km lap,
    60 deg banks on R = 125 m, neutral speed sqrt(g R tan 60 deg) = 166 km/h."""
    from mjdrive.world.roads.make_speedway import xodr_text

    path = ROADS / "speedway.xodr"
    assert path.read_text() == xodr_text()
    road = load_road(path)
    assert abs(road.length_m - 2000.0) < 1e-9
    x, y, h = road.plan_view.end_pose
    assert math.hypot(x, y) < 1e-6 and abs(h - 2 * math.pi) < 1e-9
    s = np.linspace(0.0, 2000.0, 4001)
    p = road.point(s, 0.0)
    assert abs(np.max(np.abs(p.bank_rad)) - math.radians(60.0)) < 1e-12
    k = np.max(p.curvature_1pm)
    assert abs(1.0 / k - 125.0) < 1e-9
    neutral_kph = math.sqrt(9.81 * 125.0 * math.tan(math.radians(60.0))) * 3.6
    assert abs(neutral_kph - 166.0) < 0.5


@pytest.mark.slow
def test_speedway_scenario_runs_a_short_stretch():
    """`xodr-speedway` (dual UKF + RHSC at 166 km/h) builds and drives 12 s from s = 100 m,
    through the first clothoid (500-607 m) into the 60 deg arc."""
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.runner import ScenarioRun

    scenario = resolve_scenario("xodr-speedway", ["duration_s=12", "initial.station_m=100"])
    run = ScenarioRun(scenario)
    assert run.plant.contacts is not None and run.plant.surface.piece_count == 0
    result = run.run()
    assert result.completed
    offset = result.trace.column("truth/lateral_offset_m")
    station = result.trace.column("truth/station_m")
    assert station[-1] > 600.0  # into the 60 deg arc
    assert np.all(np.isfinite(offset)) and np.max(np.abs(offset)) < 3.0
    assert run.plant.contacts.failures == 0


def test_visual_road_mesh_is_visual_only():
    """`visual=True` adds the road surface and markings for MuJoCo's viewer; they collide with
    nothing, so the physics is the same with and without them."""
    road = load_road("lk-curve")
    plant = Plant(
        road=road,
        params=load_vehicle("sedan"),
        initial=InitialState(station_m=100.0, lateral_offset_m=road.lane_center_t_m(0)),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
        surface_options={"visual": True, "s_range": (0.0, 600.0)},
    )
    m = plant.model
    visual = [i for i in range(m.ngeom) if m.geom(i).name.startswith("road_visual")]
    assert len(visual) == plant.surface.marking_geom_count == 3  # 250 m chunks
    assert all(m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0 for i in visual)
    assert all(m.geom_group[i] == 2 for i in visual)


def test_plain_roads_are_packed_for_the_compiled_placement() -> None:
    """A TOML road, or an OpenDRIVE road of lines, arcs and spirals without crossfall, runs
    the compiled placement; only surfaces the C evaluator cannot reproduce fall back."""
    from mjdrive.world.road_file import load_road
    from mjdrive.world.road_pack import pack_road

    for name in ("banked-curve", "public-road"):
        assert pack_road(load_road(name)) is not None, name
    xodr = Path(__file__).resolve().parents[1] / "data" / "roads" / "crest-curve.xodr"
    assert pack_road(load_road(str(xodr))) is not None
