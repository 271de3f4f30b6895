"""Foot points over the surface's creases (docs/roads.md, "Creases"): a wheel centre above a
ridge (public-road's bank station, where the piecewise-linear bank's rate jumps; the
crossfall crown of banked_network.xodr; a sloped lane's border on kerb_road.xodr) has the
crease point as its closest point; both solvers converge there, with the normal
(c - Q) / |c - Q|, and agree."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from mjdrive.scenarios.studies.foot_creases import compiled_foot
from mjdrive.vehicle.plant_native import load_plant_library_or_none
from mjdrive.vehicle.wheel_contact import road_args
from mjdrive.world.opendrive import load_opendrive
from mjdrive.world.road_contact import foot_points, road_creases
from mjdrive.world.road_file import load_road
from mjdrive.world.road_pack import pack_road

ROADS = Path(__file__).resolve().parents[1] / "data" / "roads"
BANK_STATION_M = 400.0  # public-road: the bank starts its ramp to -1.72 deg here
HEIGHT_M = 0.3


def _public_road():
    return load_road("public-road")


def _crowned():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_opendrive(ROADS / "banked_network.xodr", route=["1", "2", "3"])


def _ridge_centres(road, s_b: float, t_b: float, axis: int, half_m: float, count: int = 41):
    """Centres HEIGHT_M along the normal above (s_b, t_b), in a band across the crease."""
    f = road.frame(np.array([s_b]), np.array([t_b]))
    along = (f.d_ds if axis == 0 else f.d_dt)[0]
    normal = np.cross(f.d_ds[0], f.d_dt[0])
    along, normal = along / np.linalg.norm(along), normal / np.linalg.norm(normal)
    u = np.linspace(-half_m, half_m, count)
    return f.position[0] + HEIGHT_M * normal + u[:, None] * along


def _kerb_road():
    """data/roads/kerb_road.xodr: its shoulder rises 0 -> 0.3 m over a lane widening from
    3 m at 0.01 m/m, flat beyond: a lane-height kink at its outer border."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_opendrive(ROADS / "kerb_road.xodr")


def _on_crease_line(road, s, t, axis, x_b):
    """Whether (s, t) is on the crease: s == x_b or t == x_b, or (x_b None) on the kerb
    road's shoulder border (`RouteLaneHeights.borders_at`, the left lane's outer border)."""
    if x_b is not None:
        return (s if axis == 0 else t) == x_b
    return abs(t - road.lateral.lane_heights.borders_at(float(s))[1][0]) < 1e-12


def _cases():
    """(road, centres, s0, t0, crease axis, crease coordinate): starts 3 cm either side."""
    out = []
    for road, s_b, t_b, axis, half in (
        (_public_road(), BANK_STATION_M, 4.4, 0, 3e-4),  # a ridge for the t > 0 wheels
        (_crowned(), 60.0, 0.0, 1, 8e-3),  # the crown, crossfall 2 % both sides
        (_kerb_road(), 20.0, 3.2, 1, 3e-2),  # the shoulder's outer border (0.094 rad kink)
    ):
        c = _ridge_centres(road, s_b, t_b, axis, half)
        for off in (-0.03, 0.03):
            s0 = np.full(len(c), s_b + (off if axis == 0 else 0.0))
            t0 = np.full(len(c), t_b + (off if axis == 1 else 0.0))
            kerb = road.lateral is not None and road.lateral.lane_heights is not None
            x_b = None if kerb else (s_b if axis == 0 else t_b)
            out.append((road, c, s0, t0, axis, x_b))
    return out


def test_the_crease_stations_are_listed():
    s_b, t_b = road_creases(_public_road())
    assert BANK_STATION_M in s_b and len(t_b) == 0  # a TOML road has no lateral surface
    s_b, t_b = road_creases(_crowned())
    assert list(t_b) == [0.0] and 150.0 in s_b


def test_foot_points_over_a_ridge_converge_on_the_crease():
    for road, c, s0, t0, axis, x_b in _cases():
        fp = foot_points(road, c, s0, t0)
        assert fp.converged.all()
        assert fp.on_crease.sum() >= len(c) // 3  # the wedge of centres over the ridge
        for i in np.flatnonzero(fp.on_crease):
            assert _on_crease_line(road, fp.s_m[i], fp.t_m[i], axis, x_b)
        q = road.frame(fp.s_m, fp.t_m).position
        np.testing.assert_allclose(fp.position, q, atol=1e-12)  # on the surface
        d = c - fp.position
        dist = np.linalg.norm(d, axis=-1)
        np.testing.assert_allclose(fp.normal[fp.on_crease], (d / dist[:, None])[fp.on_crease])
        # the closest point: no surface point near it is nearer (a 1 mm grid around it)
        for i in np.flatnonzero(fp.on_crease)[::5]:
            g = np.linspace(-1e-3, 1e-3, 21)
            ss, tt = np.meshgrid(fp.s_m[i] + g, fp.t_m[i] + g)
            p = road.frame(ss.ravel(), tt.ravel()).position
            assert np.min(np.linalg.norm(c[i] - p, axis=-1)) >= dist[i] - 1e-12


def test_compiled_crease_feet_are_pythons():
    lib = load_plant_library_or_none()
    if lib is None:
        pytest.skip("no C compiler here: the Python placement is the only one")
    for road, c, s0, t0, _, _ in _cases():
        fp = foot_points(road, c, s0, t0)
        pk = pack_road(road)
        args = road_args(pk)
        for i in range(len(c)):
            it, p, n = compiled_foot(lib, args, c[i], s0[i], t0[i])
            assert it > 0
            assert it == fp.iterations[i]
            np.testing.assert_allclose(p, fp.position[i], atol=1e-7)
            np.testing.assert_allclose(n, fp.normal[i], atol=1e-7)
        assert args.on_crease == fp.on_crease.sum()


def test_a_valley_is_left_to_its_sides():
    """On the other side of the road the same bank station is a valley: the solves converge
    on a side, off the crease (two local minima; the warm start picks one)."""
    road = _public_road()
    c = _ridge_centres(road, BANK_STATION_M, -4.4, 0, 3e-4)
    fp = foot_points(road, c, np.full(len(c), BANK_STATION_M - 0.03), np.full(len(c), -4.4))
    assert fp.converged.all() and not fp.on_crease.any()


def test_a_plants_planes_over_a_ridge():
    """The plant's `WheelContacts` (C, then the Python reference) with the four wheel centres
    put in the wedge over public-road's bank station at 400 m (t = 4.4 m, a ridge): no failure,
    no warning, each plane at the crease point with the normal (c - Q) / |c - Q|, C == Python."""
    import mujoco

    from mjdrive.models.params import load_vehicle
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.sensors import SensorConfig

    road = _public_road()
    plant = Plant(
        road=road,
        params=load_vehicle("sedan"),
        initial=InitialState(station_m=BANK_STATION_M, lateral_offset_m=3.6),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
    )
    contacts, data = plant.contacts, plant.data
    centres = _ridge_centres(road, BANK_STATION_M, 4.4, 0, 3e-4, count=41)[[4, 8, 12, 16]]
    mujoco.mj_kinematics(plant.model, data)
    placed = []
    for native in (True, False):
        if native and not contacts.native:
            continue
        data.xpos[contacts.wheel_bodies] = centres
        contacts.s_m[:], contacts.t_m[:] = BANK_STATION_M - 0.03, 4.4
        before = contacts.counts
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            contacts.place(kinematics=False) if native else contacts.place_python()
        assert contacts.failures == 0 and contacts.counts[2] - before[2] == 4
        np.testing.assert_array_equal(contacts.s_m, BANK_STATION_M)
        pos = data.mocap_pos[contacts.mocap].copy()
        np.testing.assert_allclose(pos, road.frame(contacts.s_m, contacts.t_m).position, atol=1e-9)
        d = centres - pos
        np.testing.assert_allclose(
            contacts.normal, d / np.linalg.norm(d, axis=-1, keepdims=True), atol=1e-12
        )
        placed.append(pos)
    if len(placed) == 2:
        np.testing.assert_allclose(placed[0], placed[1], atol=1e-9)
