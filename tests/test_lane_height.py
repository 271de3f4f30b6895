"""OpenDRIVE lane `height` (1.6 sec. 9.5.7) as surface geometry: hand-computed heights on a
synthetic road, the route path through fabriksgatan's kerbs, the exact normal, and the wheel
contact against a kerb's edge."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from mjdrive.world.opendrive import load_opendrive
from mjdrive.world.opendrive_network import OpenDriveIgnoredWarning
from mjdrive.world.road_contact import foot_points

DATA = Path(__file__).resolve().parents[1] / "data" / "roads"

ROAD = DATA / "kerb_road.xodr"  # written for these tests (data/roads/README.md)


@pytest.fixture
def road():
    return load_opendrive(ROAD)


def test_lane_height_hand_computed(road):
    """Lane -2 spans t = -3.5 .. -5.5: at s = 20, t = -4.5 (u = 0.5) h = 0.10 + 0.5 x 0.10 =
    0.15 m; from sOffset 50 the second record (0.15 flat) holds; the section at s = 80 has no
    height: 0. Lane 1 (width 3 + 0.01 s, 0 -> 0.3 m across) at s = 20, t = 1.6: u = 0.5,
    h = 0.15 m, dh/dt = 0.3 / 3.2, dh/ds = -0.3 x 0.5 x 0.01 / 3.2. The driving lane stays at 0."""
    assert road.point(20.0, -4.5).z_m == pytest.approx(0.15, abs=1e-12)
    assert road.point(20.0, -5.0).z_m == pytest.approx(0.175, abs=1e-12)
    assert road.point(60.0, -4.0).z_m == pytest.approx(0.15, abs=1e-12)
    assert road.point(90.0, -4.5).z_m == pytest.approx(0.0, abs=1e-12)
    assert road.point(20.0, -2.0).z_m == pytest.approx(0.0, abs=1e-12)
    assert road.point(20.0, -7.0).z_m == pytest.approx(0.20, abs=1e-12)  # beyond: outer height
    p = road.point(20.0, 1.6)
    assert p.z_m == pytest.approx(0.15, abs=1e-12)
    h, dh_ds, dh_dt = road.lateral.height(20.0, 1.6)
    assert float(dh_dt) == pytest.approx(0.3 / 3.2, rel=1e-12)
    assert float(dh_ds) == pytest.approx(-0.3 * 0.5 * 0.01 / 3.2, rel=1e-9)
    # the normal is the surface's (finite differences of the position)
    e = 1e-6
    for s, t in ((20.0, 1.6), (30.0, -4.2)):
        ds = (road.frame(s + e, t).position - road.frame(s - e, t).position) / (2 * e)
        dt = (road.frame(s, t + e).position - road.frame(s, t - e).position) / (2 * e)
        n = np.cross(ds, dt)
        n /= np.linalg.norm(n)
        assert np.degrees(np.arccos(min(1.0, float(np.dot(n, road.point(s, t).normal))))) < 1e-4
    assert math.degrees(road.point(20.0, 1.6).bank_rad) == pytest.approx(0.0)  # reference bank
    assert road.lateral.bank_offset(20.0, 1.6) == pytest.approx(math.atan(0.3 / 3.2))


def test_route_through_fabriksgatan_raises_its_sidewalks():
    """The town route (roads 2, 14, 0): the sidewalks (lanes +-3, 0.12 m in the file) are raised
    0.12 m above the road surface, the driving lanes are not."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveIgnoredWarning)
        road = load_opendrive(DATA / "fabriksgatan.xodr", start_road="2", lane=-1, goal_road="0")
    for s in (5.0, 20.0, road.length_m - 5.0):
        b = road.lanes.borders(s)
        base = road.point(s, 0.0).z_m
        for lane in (-3, 3):
            mid = 0.5 * sum(b[lane])
            assert road.point(s, mid).z_m - base == pytest.approx(0.11999999731779099, abs=1e-9)
        assert road.point(s, 0.5 * sum(b[-1])).z_m == pytest.approx(base, abs=1e-9)


def test_wheel_contact_meets_the_kerb_edge(road):
    """A wheel centre 0.2 m inside the kerb of lane -2 (edge at t = -3.5, 0.10 m high), 0.3 m
    above the road: the edge is 0.283 m away, nearer than the ground (0.3 m), so the contact is
    at the edge with the normal from the edge to the centre; far from it, the ground. The same
    at a step along s (the end of the sidewalk's height at a section)."""
    c = np.array([[20.0, -3.3, 0.3], [20.0, -2.0, 0.3], [20.0, -4.5, 0.45]])
    fp = foot_points(road, c, np.array([20.0, 20.0, 20.0]), np.array([-3.3, -2.0, -4.5]))
    np.testing.assert_allclose(fp.position[0], [20.0, -3.5, 0.10], atol=1e-8)
    np.testing.assert_allclose(fp.normal[0], [0.0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-8)
    np.testing.assert_allclose(fp.position[1], [20.0, -2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(fp.normal[1], [0.0, 0.0, 1.0], atol=1e-12)
    # along s: the sidewalk ends at the section s = 80 m (0.15 m -> 0); a centre 0.2 m past it,
    # 0.3 m above the road, is 0.25 m from the step's top edge (80, -4.5, 0.15)
    e = foot_points(road, np.array([[80.2, -4.5, 0.3]]), np.array([80.2]), np.array([-4.5]))
    np.testing.assert_allclose(e.position[0], [80.0, -4.5, 0.15], atol=1e-8)
    np.testing.assert_allclose(e.normal[0], [0.8, 0.0, 0.6], atol=1e-8)
    q = road.point(fp.s_m[2], fp.t_m[2])  # on the sidewalk's 5 % slope: the foot point
    np.testing.assert_allclose(fp.position[2], [q.x_m, q.y_m, q.z_m], atol=1e-12)
    assert abs(np.dot(c[2] - fp.position[2], q.normal)) == pytest.approx(
        np.linalg.norm(c[2] - fp.position[2]), rel=1e-9
    )


@pytest.mark.slow
def test_tires_feel_the_raised_lane_in_mujoco(road):
    """A sedan settled with all four wheels on the 0.15 m sidewalk (s = 65 m, t = -4.5 m) sits
    on planes 0.15 m up; with only its right wheels on it (t = -3.1 m: wheels at about -2.3 and
    -3.9 m, the kerb at -3.5 m) the right planes are 0.15 m up, the left ones at 0, and the
    body rolls by about atan(0.15 / track). The planes are placed by the compiled kernel."""
    from mjdrive.models.params import load_vehicle
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.sensors import SensorConfig

    params = load_vehicle("sedan")

    def settled(t):
        plant = Plant(
            road=road,
            params=params,
            initial=InitialState(station_m=65.0, lateral_offset_m=t, speed_mps=0.0),
            sensors=SensorConfig.default(),
            rng=np.random.default_rng(0),
        )
        plant.contacts.place()
        return plant

    from mjdrive.vehicle.plant_native import load_plant_library_or_none

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        up = settled(-4.5)
    if load_plant_library_or_none() is not None:  # the planes are placed in C
        assert not any("run in Python" in str(w.message) for w in rec)
        assert up.compute_path == "compiled"
    np.testing.assert_allclose(up.contacts.position[:, 2], 0.15, atol=1e-9)
    np.testing.assert_allclose(up.contacts.normal[:, 2], 1.0, atol=1e-12)
    half = settled(-3.1)
    z = half.contacts.position[:, 2]
    right = half.contacts.t_m < -3.5
    assert right.sum() == 2
    np.testing.assert_allclose(z[right], 0.15, atol=1e-9)
    np.testing.assert_allclose(z[~right], 0.0, atol=1e-9)
    track = float(np.ptp(half.contacts.t_m[:2]))
    roll = float(half.truth().roll_rad)
    assert abs(abs(roll) - math.atan(0.15 / track)) < math.radians(1.0), math.degrees(roll)
