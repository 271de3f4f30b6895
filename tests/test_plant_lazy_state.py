"""The compiled plant keeps the powertrain state in C and hands it back when it is read:
`Plant.powertrain` and `Plant.last_output` show the state of the last physics step, a reset
through `Plant.powertrain` reaches the compiled loop, and a held command (the same object)
drives exactly like fresh copies of it."""

from __future__ import annotations

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle import powertrain_native as pn
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.plant_native import load_plant_library
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.validation_cases import make_road

PARAMS = load_vehicle("sedan")


def _plant() -> Plant:
    road = make_road(name="test", plan_view=[{"type": "line", "length_m": 300.0}], bank_deg=2.0)
    return Plant(
        road=road,
        params=PARAMS,
        initial=InitialState(station_m=20.0, speed_mps=4.0),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(3),
    )


def _python_state(plant: Plant) -> list:
    pt = plant.powertrain
    return [getattr(pt._gearbox if o == "box" else pt, a) for _, o, a in pn.STATE_MAP]


@pytest.mark.slow
def test_powertrain_state_and_outputs_are_handed_back_when_read() -> None:
    require_compiled(load_plant_library() is not None, "plant_kernel")
    plant = _plant()
    assert plant._loop is not None and plant.last_output is None  # nothing stepped yet
    cmd = bus.DriverCommand(throttle=0.6)
    for _ in range(30):
        plant.step(cmd, n_steps=5)
    state = plant._loop.state
    c_state = [getattr(state, f) for f, _, _ in pn.STATE_MAP]
    flags = [f in pn._BOOL_FIELDS for f, _, _ in pn.STATE_MAP]
    expected = [bool(v) if b else v for v, b in zip(c_state, flags, strict=True)]
    assert _python_state(plant) == expected
    out = plant.last_output
    assert out.engine_speed_radps == state.w_e and out.gear == state.gear
    assert plant.ideal_signals().engine_speed_radps == out.engine_speed_radps
    plant.powertrain.reset(vehicle_speed_mps=4.0, gear=None)  # a reset reaches the C state
    plant.step(cmd, n_steps=1)
    assert plant._loop._revision == plant.powertrain.revision


@pytest.mark.slow
def test_a_held_command_drives_like_fresh_copies() -> None:
    require_compiled(load_plant_library() is not None, "plant_kernel")
    held, fresh = _plant(), _plant()
    cmd = bus.DriverCommand(road_wheel_angle_rad=0.01, throttle=0.4, brake_pressure_bar=2.0)
    for _ in range(40):
        held.step(cmd, n_steps=5)
        fresh.step(bus.DriverCommand(road_wheel_angle_rad=0.01, throttle=0.4,
                                     brake_pressure_bar=2.0), n_steps=5)  # fmt: skip
        a, b = held.sense(), fresh.sense()
        np.testing.assert_array_equal(a.wheel_speed_mps, b.wheel_speed_mps)
        np.testing.assert_array_equal(a.engine_speed_radps, b.engine_speed_radps)  # NaN: lost
    np.testing.assert_array_equal(held.data.qpos, fresh.data.qpos)
    np.testing.assert_array_equal(held.data.qvel, fresh.data.qvel)
    assert _python_state(held) == _python_state(fresh)
