"""The plant on the road pieces: no lateral-acceleration spike at the seams of a banked curve.

Issue 3: skirts cut to 0.1 m (slope 2-4 %) on banked arcs acted as edges; each seam crossing at
100 km/h gave a normal-load spike (3-4 x the static load), a wheel hop and a 1-2 m/s^2 spike of
the lateral acceleration. The car here drives 220 m at 100 km/h on the -6 deg, R = 1000 m arc
of `banked-curve` (some 35 s-seams), and the per-physics-step lateral acceleration may not leave a
0.1 s running median by more than `SPIKE_BOUND_MPS2`. Measured: 0.04 m/s^2 and a peak load
1.10 x median (before the fix: 1.0 m/s^2, 2.65 x, wheels airborne).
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

# Bound: 0.3 m/s^2 is 15 % of the 2 m/s^2 cornering level, well above the facet kinks the
# 0.05 deg normal tolerance allows (0.04 m/s^2 here) and far below the 1-2 m/s^2 seam spikes.
SPIKE_BOUND_MPS2 = 0.3
LOAD_RATIO_BOUND = 1.6  # peak / median normal load per wheel (a seam hit gave 3-4)


@pytest.mark.slow
def test_no_lateral_spike_at_seams_on_banked_curve():
    params = load_vehicle("sedan")
    road = load_road("banked-curve")
    v = 100.0 / 3.6
    lane = road.lane_center_t_m(0)
    start = 580.0
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=start, lateral_offset_m=lane, speed_mps=v),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
        surface_options={"s_range": (start - 30.0, start + 280.0), "markings": False},
    )
    assert plant.surface.piece_count > 20  # there are seams to cross
    driver = ValidationDriver(
        params=params, road=road, path=straight_offset_path(lane), speed_mps=v, dt_s=0.01
    )
    n = plant.steps_for_period(0.01)
    ay, load = [], []
    truth = plant.truth()
    while truth.station_m < start + 220.0:
        command = driver.command(truth)
        for _ in range(n):
            plant.step(command)
            truth = plant.truth()
            ay.append(truth.ay_mps2)
            load.append(truth.wheel_normal_load_n)
    ay = np.array(ay[250:])  # after 0.5 s of settling
    load = np.array(load[250:])
    residual = ay - median_filter(ay, size=51, mode="nearest")
    assert abs(np.median(ay)) > 0.5  # really cornering on the bank
    assert np.max(np.abs(residual)) < SPIKE_BOUND_MPS2
    assert np.max(load / np.median(load, axis=0)) < LOAD_RATIO_BOUND
    assert np.min(load) > 0.0  # no wheel leaves the road


@pytest.mark.slow
def test_native_slow_update_matches_numpy_across_seams():
    """The compiled every-5-steps update (contact normals, TireModel.slow_update) equals the
    numpy code on the same state, including steps where a wheel touches two pieces."""
    params = load_vehicle("sedan")
    road = load_road("banked-curve")
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=540.0, lateral_offset_m=-1.8, speed_mps=27.0),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(1),
        surface_options={"s_range": (520.0, 620.0), "markings": False},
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
    multi = 0
    for k in range(1, 1001):
        plant.step(bus.DriverCommand(road_wheel_angle_rad=0.002, throttle=0.3))
        if k % NORMAL_REFRESH_STEPS:
            continue
        d, ix = plant.data, plant.index
        wheels = np.maximum(*(ix.geom_to_wheel[d.contact.geom[: d.ncon, j]] for j in (0, 1)))
        multi += int(np.any(np.bincount(wheels[wheels >= 0], minlength=4) > 1))
        normals = ix.contact_normals(d)
        touching = normals[:, 2] != 0.0  # a wheel in the air keeps its last normal
        assert np.allclose(plant.normal[touching], normals[touching], rtol=0.0, atol=1e-12)
        # redo this step's slow_update in numpy from the deflections the tire step left
        reference.rho[...] = captured["rho"]
        reference.slow_update(
            load_n=d.sensordata[ix.touch_slice].copy(),
            speed_x_mps=d.sensordata[ix.velocimeter_slice][0::3].copy(),
        )
        for name in ("_decay", "_gain", "_k", "_tau_over_dt", "rho"):
            assert np.allclose(getattr(reference, name), getattr(plant.tires, name), rtol=1e-12)
    assert multi > 0  # seams were crossed
