"""The compiled plant step's wheel centres and road frames (`vehicle.wheel_contact_centres`,
`vehicle.wheel_contact_native`) against their references: `mj_kinematics`'s `xpos` to the last
bit, the plant loop with a full `mj_kinematics` and without the frame caches to the last bit,
and the closed-form line/arc frame against `Road.frame`."""

from __future__ import annotations

import ctypes
import math

import mujoco
import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.plant_native import load_plant_library_or_none
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.wheel_contact import road_args
from mjdrive.vehicle.wheel_contact_centres import path_bodies
from mjdrive.world.road_file import load_road
from mjdrive.world.road_pack import pack_road

PARAMS = load_vehicle("sedan")


def _plant(road: str = "banked-curve", station: float = 10.0) -> Plant:
    plant = Plant(
        road=load_road(road),
        params=PARAMS,
        initial=InitialState(station_m=station, speed_mps=25.0),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(2),
    )
    require_compiled(plant._loop is not None, "plant_kernel")
    return plant


def test_path_bodies_are_the_chains_to_the_wheels_parents_first():
    plant = _plant()
    m, wheels = plant.model, plant.contacts.wheel_bodies
    nodes, frame = path_bodies(m, wheels)
    assert nodes == sorted(nodes) and set(int(w) for w in wheels) <= set(nodes)
    for b in nodes:  # each listed body's parent is listed (or the world)
        assert m.body_parentid[b] == 0 or m.body_parentid[b] in nodes
    parents = {int(m.body_parentid[b]) for b in nodes}
    framed = {b for b, f in zip(nodes, frame, strict=True) if f}
    assert framed <= parents
    # the uprights' offsets and suspension slides read the chassis frame; the knuckles'
    # steering and the wheels' spin turn about their body origins: no other frame is read
    assert framed == {plant.index.chassis_body}


def test_wheel_centres_are_mj_kinematics_xpos_to_the_last_bit():
    """Random configurations (positions far from the origin, unnormalised and near-unit
    quaternions, suspension, steering and spin angles, the zero pose): bitwise equal."""
    plant = _plant()
    centres, m = plant._loop._centres, plant.model
    wheels = plant.contacts.wheel_bodies
    reference = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    for k in range(3000):
        q = plant.data.qpos
        q[0:3] = rng.normal(0.0, 800.0, 3)
        q[3:7] = rng.normal(size=4) * (1.0 + (1e-7 if k % 2 else 0.4) * rng.normal())
        q[7:] = 0.0 if k % 7 == 0 else rng.normal(0.0, 0.4, m.nq - 7)
        got = centres()[wheels]
        reference.qpos[:] = q
        mujoco.mj_kinematics(m, reference)
        np.testing.assert_array_equal(got, reference.xpos[wheels])


def _drive(plant: Plant, ticks: int) -> np.ndarray:
    rows = []
    for k in range(ticks):
        cmd = bus.DriverCommand(
            road_wheel_angle_rad=0.01 * math.sin(0.05 * k),
            throttle=0.4 if k < 150 else 0.0,
            brake_pressure_bar=10.0 if k >= 200 else 0.0,
        )
        plant.step(cmd, n_steps=5)
        rows.append(np.concatenate([plant.data.qpos, plant.data.qvel]))
    return np.array(rows)


@pytest.mark.parametrize("road", ["banked-curve", "public-road"])
def test_the_loop_with_centres_and_caches_steps_as_with_mj_kinematics_and_none(road):
    """The shortcuts of the compiled loop (wheel centres in C instead of `mj_kinematics`;
    each wheel's first road frame taken from its last solve; the repeated grade and bank
    trigonometry) leave the trajectory unchanged to the last bit."""
    fast, plain = _plant(road, 200.0), _plant(road, 200.0)
    plain._loop.args.centres = None  # a full mj_kinematics before each placement
    plain.contacts.args.cache = None
    plain.contacts.args.trig = None
    np.testing.assert_array_equal(_drive(fast, 300), _drive(plain, 300))


def test_compiled_road_frame_matches_road_frame_on_lines_arcs_and_clothoids():
    """`contact_frame` (closed form on lines and arcs, quadrature on clothoids) against the
    Python `Road.frame` (quadrature everywhere) on roads of all three segment kinds."""
    lib = load_plant_library_or_none()
    require_compiled(lib is not None, "plant_kernel")
    rng = np.random.default_rng(11)
    P, Ps, Pt = np.zeros(3), np.zeros(3), np.zeros(3)
    kinds = set()
    for name in ("banked-curve", "lk-curve", "public-road"):
        road = load_road(name)
        pk = pack_road(road)
        args = road_args(pk)
        kinds |= {
            ("line" if k[4] == 0.0 else "arc") if k[5] == 0.0 else "clothoid" for k in pk.knots
        }
        s = rng.uniform(0.0, road.length_m, 300)
        t = rng.uniform(-6.0, 6.0, 300)
        f = road.frame(s, t)
        for i in range(len(s)):
            lib.contact_frame(ctypes.byref(args), s[i], t[i], *(v.ctypes.data for v in (P, Ps, Pt)))
            np.testing.assert_allclose(P, f.position[i], rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(Ps, f.d_ds[i], rtol=0.0, atol=1e-12)
            np.testing.assert_allclose(Pt, f.d_dt[i], rtol=0.0, atol=1e-12)
    assert kinds == {"line", "arc", "clothoid"}
