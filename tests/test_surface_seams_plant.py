"""The plant on the analytic road: there are no seams (issue 20, replacing issue 3's seam test).

Issue 3: the tiled surface's skirts acted as edges on banked arcs; each seam crossing at
100 km/h gave a normal-load spike (3-4 x static) and a 1-2 m/s^2 lateral-acceleration spike,
and the fix left kinks of up to 0.04 m/s^2. With the wheel contact planes
(`vehicle.wheel_contact`) each wheel touches one plane, its own, at every step, tangent to
the analytic road under it: no seams, no edges, no kinks. The car drives 220 m at 100 km/h
through the clothoid's bank ramp into the -6 deg, R = 1000 m arc of `banked-curve`; the
per-step lateral and vertical accelerations may not leave a 0.1 s running median by more than
the bounds below.
"""

import numpy as np
import pytest
from scipy.ndimage import median_filter

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import NORMAL_REFRESH_STEPS, InitialState, Plant
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.tire import TireModel
from mjdrive.vehicle.validation_driver import ValidationDriver, straight_offset_path
from mjdrive.world.road_file import load_road

# 0.05 m/s^2: the residual of smooth cornering on a median filter (measured 0.003-0.01);
# the tiling's seams gave 1-2 m/s^2 before issue 3's fix and 0.04 after it.
SPIKE_BOUND_MPS2 = 0.05
LOAD_RATIO_BOUND = 1.3  # peak / median normal load per wheel (a seam hit gave 3-4)


def _contacts_per_wheel(plant) -> np.ndarray:
    d, ix = plant.data, plant.index
    wheels = np.maximum(*(ix.geom_to_wheel[d.contact.geom[: d.ncon, j]] for j in (0, 1)))
    return np.bincount(wheels[wheels >= 0], minlength=4)


def _own_plane(plant) -> bool:
    """Every tire contact is with the plane of that tire's corner."""
    d, m, ix = plant.data, plant.model, plant.index
    for i in range(d.ncon):
        g = d.contact.geom[i]
        wheel = max(ix.geom_to_wheel[g[0]], ix.geom_to_wheel[g[1]])
        other = g[1] if ix.geom_to_wheel[g[0]] >= 0 else g[0]
        if m.geom_bodyid[other] != m.body(f"road_contact_{('fl', 'fr', 'rl', 'rr')[wheel]}").id:
            return False
    return True


@pytest.mark.slow
def test_there_are_no_seams_on_the_banked_curve():
    params = load_vehicle("sedan")
    road = load_road("banked-curve")
    v = 100.0 / 3.6
    lane = road.lane_center_t_m(0)
    start = 480.0  # clothoid (300-550 m, bank ramp) into the arc
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=start, lateral_offset_m=lane, speed_mps=v),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
    )
    assert plant.surface.piece_count == 0  # nothing is tiled
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(lane), speed_mps=v, dt_s=0.01
    )
    n = plant.steps_for_period(0.01)
    ay, az, load, counts = [], [], [], []
    truth = plant.truth()
    while truth.station_m < start + 220.0:
        command = driver.command(truth)
        for _ in range(n):
            plant.step(command)
            truth = plant.truth()
            ay.append(truth.ay_mps2)
            az.append(plant.data.qacc[plant.index.root_dof + 2])
            load.append(truth.wheel_normal_load_n)
            counts.append(_contacts_per_wheel(plant))
            assert _own_plane(plant)
    ay, az = np.array(ay[250:]), np.array(az[250:])  # after 0.5 s of settling
    load = np.array(load[250:])
    assert np.all(np.array(counts) == 1)  # one contact per wheel at every step: no seams
    assert abs(np.median(ay)) > 0.5  # really cornering on the bank
    for signal in (ay, az):
        residual = signal - median_filter(signal, size=51, mode="nearest")
        assert np.max(np.abs(residual)) < SPIKE_BOUND_MPS2
    assert np.max(load / np.median(load, axis=0)) < LOAD_RATIO_BOUND
    assert np.min(load) > 0.0  # no wheel leaves the road
    assert plant.contacts.failures == 0


def test_native_slow_update_matches_numpy_on_the_planes():
    """The compiled every-5-steps update (contact normals, TireModel.slow_update) equals the
    numpy code on the same state, on a bank ramp where the planes turn every step."""
    params = load_vehicle("sedan")
    road = load_road("banked-curve")
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=540.0, lateral_offset_m=-1.8, speed_mps=27.0),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(1),
    )
    if not plant.native_tire_kernel:
        return  # no C compiler here: the numpy path is the only one (test_plant_basic)
    reference = TireModel(
        params=params, nominal_load_n=plant.static_load_n, dt_s=plant.physics_step_s
    )
    captured = {}
    native_slow = plant._native_slow

    def spy() -> None:
        captured["rho"] = plant.tires.rho.copy()  # as the tire step left them
        native_slow()

    plant._native_slow = spy
    for k in range(1, 1001):
        plant.step(bus.DriverCommand(road_wheel_angle_rad=0.002, throttle=0.3))
        if k % NORMAL_REFRESH_STEPS:
            continue
        d, ix = plant.data, plant.index
        assert np.all(_contacts_per_wheel(plant) == 1)
        normals = ix.contact_normals(d)
        assert np.allclose(plant.normal, normals, rtol=0.0, atol=1e-12)
        # the contact normal is the analytic road normal at the wheel's foot point
        assert np.allclose(normals, plant.contacts.normal, rtol=0.0, atol=1e-9)
        # redo this step's slow_update in numpy from the deflections the tire step left
        reference.rho[...] = captured["rho"]
        reference.slow_update(
            load_n=d.sensordata[ix.touch_slice].copy(),
            speed_x_mps=d.sensordata[ix.velocimeter_slice][0::3].copy(),
        )
        for name in ("_decay", "_gain", "_k", "_tau_over_dt", "rho"):
            assert np.allclose(getattr(reference, name), getattr(plant.tires, name), rtol=1e-12)
