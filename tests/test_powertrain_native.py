"""The compiled powertrain (`vehicle.powertrain_native`, run by `vehicle.plant_native`) and the
Python `Powertrain` agree over mixed driving: launch and upshifts, lock-up engage and release,
hard braking, a requested downshift (inertia phase), neutral and re-engagement; the compiled
plant step loop and readers (`vehicle.readout_native`) match the Python/numpy plant."""

from __future__ import annotations

import ctypes
import dataclasses
import math

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus, plant_truth
from mjdrive.vehicle import powertrain_native as pn
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.plant_native import load_plant_library
from mjdrive.vehicle.powertrain import Powertrain
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.validation_cases import make_road

PARAMS = load_vehicle("sedan")
R = PARAMS.tire.radius_m
DT = 0.002


def _drive_profile(t: float) -> tuple[float, float, int | None]:
    """(throttle, brake bar, gear request) at time t of the mixed-driving script."""
    if t < 14.0:
        return 0.9, 0.0, None  # launch, upshifts, lock-up
    if t < 17.0:
        return 0.2, 0.0, None
    if t < 18.5:
        return 0.0, 50.0, None  # hard braking releases lock-up
    if t < 20.0:
        return 0.5, 0.0, 4  # requested downshift 6 -> 4: inertia phase
    if t < 21.5:
        return 0.3, 0.0, 0  # neutral
    return 0.6, 0.0, None  # schedule re-engages


@pytest.fixture(scope="module")
def lib():
    lib = load_plant_library()
    require_compiled(lib is not None, "plant_kernel")
    return lib


@pytest.mark.slow
def test_compiled_powertrain_matches_python_step_by_step(lib):
    engine_map = load_engine_map(PARAMS.powertrain)
    reference = Powertrain(params=PARAMS, engine_map=engine_map)
    twin = Powertrain(params=PARAMS, engine_map=engine_map)  # parameter source for C
    params, _arrays = pn.build_params(twin)  # _arrays: keep the tables alive
    state, out = pn.PtState(), pn.PtOut()
    reference.reset(vehicle_speed_mps=0.0)
    pn.load_state(state, reference)
    mass, v = PARAMS.chassis.mass_kg, 0.0
    seen = {"gears": set(), "locked": False, "unlocked": False, "phase": False}
    for k in range(round(24.0 / DT)):
        throttle, brake, request = _drive_profile(k * DT)
        wheel = v / R
        ref = reference.step(
            dt_s=DT,
            throttle=throttle,
            brake_pressure_bar=brake,
            gear_request=request,
            driven_wheel_speed_radps=wheel,
            vehicle_speed_mps=v,
        )
        lib.pt_step(
            ctypes.byref(params),
            ctypes.byref(state),
            ctypes.c_double(DT),
            ctypes.c_double(throttle),
            ctypes.c_double(brake),
            ctypes.c_int(-1 if request is None else request),
            ctypes.c_double(wheel),
            ctypes.c_double(v),
            ctypes.byref(out),
        )
        assert out.gear == ref.gear and bool(out.locked) == ref.converter_locked, k
        for got, want in (
            (out.drive, ref.drive_torque_nm),
            (out.w_e, ref.engine_speed_radps),
            (out.w_t, ref.turbine_speed_radps),
            (out.t_eng, ref.engine_torque_nm),
            (out.j_refl, ref.driveline_inertia_kgm2),
            (out.fuel, ref.fuel_rate_gps),
        ):
            assert got == pytest.approx(want, rel=1e-12, abs=1e-9), k
        seen["gears"].add(ref.gear)
        seen["locked" if ref.converter_locked else "unlocked"] = True
        seen["phase"] |= reference._gearbox.ratio_rate() > 0.0
        # longitudinal point mass: drive, brakes (eq. 2.16), drag (eq. 2.17), rolling
        force = ref.drive_torque_nm / R - PARAMS.aero.drag_coefficient * 0.6 * v * v
        force -= (PARAMS.powertrain.brake_gain_n_per_bar * brake + 191.0) if v > 0.0 else 0.0
        v = max(v + DT * force / mass, 0.0)
    assert seen["gears"] >= {0, 1, 2, 3, 4}
    assert seen["locked"] and seen["unlocked"] and seen["phase"]
    check = Powertrain(params=PARAMS, engine_map=engine_map)
    pn.store_state(state, check)  # the state round-trips into a Python powertrain
    for _, owner, attr in pn.STATE_MAP:
        obj, ref_obj = (
            (check._gearbox, reference._gearbox) if owner == "box" else (check, reference)
        )
        assert getattr(obj, attr) == pytest.approx(getattr(ref_obj, attr), rel=1e-12, abs=1e-9)


def _plant(monkeypatch, native: bool):
    if not native:
        monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    road = make_road(name="test", plan_view=[{"type": "line", "length_m": 300.0}], bank_deg=2.0)
    plant = Plant(
        road=road,
        params=PARAMS,
        initial=InitialState(station_m=20.0, speed_mps=4.0),
        sensors=SensorConfig.noiseless(),
        rng=np.random.default_rng(1),
    )
    monkeypatch.delenv("MJDRIVE_NO_NATIVE", raising=False)
    return plant


def _assert_readers_match(plant) -> None:
    """The compiled `ideal_signals`/`truth` (vehicle.readout_native) equal plant_truth's."""
    got, want = plant.ideal_signals(), plant_truth.ideal_signals(plant)
    for field in dataclasses.fields(want):
        np.testing.assert_allclose(
            getattr(got, field.name), getattr(want, field.name), rtol=1e-12, atol=1e-12
        )
    s_guess = plant.truth().station_m
    got = plant._loop.reader.truth(s_guess=s_guess)
    want = plant_truth.vehicle_truth(plant, s_guess=s_guess)
    for field in dataclasses.fields(want):
        np.testing.assert_allclose(
            getattr(got, field.name), getattr(want, field.name), rtol=1e-12, atol=1e-12
        )


@pytest.mark.slow
def test_compiled_plant_steps_match_python_path(lib, monkeypatch):
    """A few seconds of mixed driving through `Plant.step`: same trajectory and outputs."""
    native, python = _plant(monkeypatch, True), _plant(monkeypatch, False)
    assert native._loop is not None and python._loop is None
    gears, locked = set(), set()
    for k in range(500):  # 5 s in 10 ms commands
        t = 0.01 * k
        cmd = bus.DriverCommand(
            road_wheel_angle_rad=0.02 * math.sin(2.0 * t),
            throttle=0.8 if t < 3.0 else 0.0,
            brake_pressure_bar=45.0 if t > 3.8 else 0.0,
            gear=1 if 4.4 < t < 4.6 else None,
        )
        native.step(cmd, n_steps=5)
        python.step(cmd, n_steps=5)
        a, b = native.last_output, python.last_output
        assert a.gear == b.gear and a.converter_locked == b.converter_locked, t
        for field in ("drive_torque_nm", "engine_speed_radps", "engine_torque_nm", "fuel_rate_gps"):
            assert getattr(a, field) == pytest.approx(getattr(b, field), rel=1e-6, abs=1e-6)
        np.testing.assert_array_equal(a.brake_torque_nm, b.brake_torque_nm)
        gears.add(a.gear)
        locked.add(a.converter_locked)
        if k % 25 == 0:
            _assert_readers_match(native)
    assert len(gears) >= 3 and locked == {True, False}
    np.testing.assert_allclose(native.data.qpos, python.data.qpos, rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(native.data.qvel, python.data.qvel, rtol=0.0, atol=1e-6)
    assert native.steer_state_rad == pytest.approx(python.steer_state_rad, abs=1e-12)
    assert native.powertrain.gear == python.powertrain.gear
    assert native.truth().engine_speed_radps == pytest.approx(
        python.truth().engine_speed_radps, rel=1e-9
    )
