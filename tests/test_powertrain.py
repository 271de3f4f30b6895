"""Powertrain: wheel torque vs hand calculation, shift schedule, lock-up, neutral, fuel, brakes,
and numerical stability of the engine/converter coupling at 1, 2 and 5 ms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.models.engine_map import IDLE_FUEL_RATE_GPS, load_engine_map
from mjdrive.models.params import load_vehicle
from mjdrive.vehicle.powertrain import LOCKUP_HYSTERESIS_MPS, Powertrain
from mjdrive.vehicle.torque_converter import (
    COUPLING_SPEED_RATIO,
    OVERRUN_CAPACITY_RATIO,
    STALL_TORQUE_RATIO,
    TorqueConverter,
)
from mjdrive.vehicle.transmission import SHIFT_DWELL_S, Transmission

RPM = math.pi / 30.0
PARAMS = load_vehicle()
PT = PARAMS.powertrain
R = PARAMS.tire.radius_m


@pytest.fixture(scope="module")
def engine_map():
    return load_engine_map(PT)


def _hold(pt, *, speed, throttle, seconds=1.5, dt=0.002, gear=None, brake=0.0):
    """Step at a constant vehicle speed; returns the last output."""
    out = None
    for _ in range(round(seconds / dt)):
        out = pt.step(
            dt_s=dt,
            throttle=throttle,
            brake_pressure_bar=brake,
            gear_request=gear,
            driven_wheel_speed_radps=speed / R,
            vehicle_speed_mps=speed,
        )
    return out


@pytest.mark.parametrize("gear", [2, 3, 4, 5, 6])
def test_locked_wheel_torque_matches_hand_calculation(engine_map, gear):
    n = PT.gear_ratios[gear - 1] * PT.final_drive_ratio
    speed = max(10.5, 2000.0 * RPM * R / n)  # above lock-up, about 2000 rpm or more
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=speed, gear=gear)
    out = _hold(pt, speed=speed, throttle=0.4, gear=gear)
    assert out.gear == gear and out.converter_locked
    w_e = speed / R * n
    assert out.engine_speed_radps == pytest.approx(w_e)
    t_eng = float(engine_map.torque_nm(w_e, 0.4))
    assert out.engine_torque_nm == pytest.approx(t_eng, rel=1e-4)
    eta = PT.efficiency_per_gear[gear - 1]
    assert out.drive_torque_nm == pytest.approx(eta * n * t_eng, rel=1e-4)  # eq. 2.15 x r_w
    assert out.driveline_inertia_kgm2 > PT.engine_inertia_kgm2 * n * n


@pytest.mark.parametrize(
    ("gear", "speed", "throttle"), [(1, 2.5, 1.0), (2, 5.0, 0.8), (1, 4.0, 0.2)]
)
def test_converter_wheel_torque_matches_hand_calculation(engine_map, gear, speed, throttle):
    """Below lock-up the converter slips: stall range, coupling range and overrun."""
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=speed, gear=gear)
    out = _hold(pt, speed=speed, throttle=throttle, gear=gear, seconds=3.0)
    assert not out.converter_locked
    w_e, w_t = out.engine_speed_radps, out.turbine_speed_radps
    n = PT.gear_ratios[gear - 1] * PT.final_drive_ratio
    assert w_t == pytest.approx(speed / R * n)
    sr = w_t / w_e
    k = PT.converter_k_factor
    if sr <= COUPLING_SPEED_RATIO:
        t_pump = (w_e / k) ** 2
        tr = STALL_TORQUE_RATIO - (STALL_TORQUE_RATIO - 1.0) * sr / COUPLING_SPEED_RATIO
    else:
        t_pump = w_e * (w_e - w_t) / (k * k * (1.0 - COUPLING_SPEED_RATIO))
        t_pump *= OVERRUN_CAPACITY_RATIO if sr > 1.0 else 1.0
        tr = 1.0
    # Engine settled: its torque equals the pump torque (zero net on the engine inertia).
    assert out.engine_torque_nm == pytest.approx(t_pump, rel=2e-3)
    eta = PT.efficiency_per_gear[gear - 1]
    expected = eta * n * tr * t_pump if t_pump > 0.0 else n * t_pump / eta
    assert out.drive_torque_nm == pytest.approx(expected, rel=2e-3)


def test_converter_curves_are_continuous_at_the_coupling_point():
    tc = TorqueConverter(k_factor=15.0)
    w = 200.0
    below, _ = tc.pump_torque(w, COUPLING_SPEED_RATIO * w - 1e-9)
    above, _ = tc.pump_torque(w, COUPLING_SPEED_RATIO * w + 1e-9)
    assert below == pytest.approx(above, rel=1e-6)
    assert tc.pump_torque(w, w)[0] == 0.0
    assert tc.pump_torque(w, 1.2 * w)[0] < 0.0  # overrun: the wheels drive the engine
    assert tc.torque_ratio(0.0) == STALL_TORQUE_RATIO and tc.torque_ratio(0.9) == 1.0


def _sweep(box, speeds, demand=0.0):
    gears = []
    for v in speeds:
        for _ in range(round(SHIFT_DWELL_S / 0.01) + 1):  # let the dwell expire each point
            box.select(
                dt_s=0.01,
                gear_request=None,
                speed_mps=v,
                wheel_speed_radps=v / R,
                demand=demand,
            )
        gears.append(box.gear)
    return gears


def test_shift_schedule_has_hysteresis():
    box = Transmission(PT)
    up, down = PT.upshift_speed_mps, PT.downshift_speed_mps
    for g in range(1, 6):
        box.set_gear(g)
        assert _sweep(box, [up[g - 1] - 0.05])[-1] == g
        assert _sweep(box, [up[g - 1] + 0.05])[-1] == g + 1
        # Between the downshift and upshift speeds the gear depends on history.
        middle = 0.5 * (up[g - 1] + down[g - 1])
        assert _sweep(box, [middle])[-1] == g + 1
        box.set_gear(g)
        assert _sweep(box, [middle])[-1] == g
        box.set_gear(g + 1)
        assert _sweep(box, [down[g - 1] + 0.05])[-1] == g + 1
        assert _sweep(box, [down[g - 1] - 0.05])[-1] == g


def test_full_throttle_kicks_down_and_delays_upshifts():
    box = Transmission(PT)
    box.set_gear(5)
    assert _sweep(box, [22.0] * 3, demand=1.0)[-1] < 5
    box.set_gear(1)
    assert _sweep(box, [PT.upshift_speed_mps[0] + 0.5], demand=1.0)[-1] == 1


def test_gear_request_honoured_only_within_rpm_limits():
    box = Transmission(PT)
    box.set_gear(3)
    v = 15.0
    box.select(dt_s=0.01, gear_request=5, speed_mps=v, wheel_speed_radps=v / R)
    assert box.gear == 5
    # 6th at 5 m/s would run the engine below 800 rpm; 1st at 30 m/s above 4000 rpm.
    box.set_gear(3)
    box.select(dt_s=0.01, gear_request=6, speed_mps=5.0, wheel_speed_radps=5.0 / R)
    assert box.gear != 6
    box.set_gear(6)
    box.select(dt_s=0.01, gear_request=1, speed_mps=30.0, wheel_speed_radps=30.0 / R)
    assert box.gear != 1
    with pytest.raises(ValueError, match="gear_request"):
        box.select(dt_s=0.01, gear_request=7, speed_mps=v, wheel_speed_radps=v / R)
    with pytest.raises(ValueError, match="gear_request"):
        box.select(dt_s=0.01, gear_request=2.5, speed_mps=v, wheel_speed_radps=v / R)


def test_lockup_engages_above_speed_and_releases_with_hysteresis(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    on = PT.lockup_speed_mps
    pt.reset(vehicle_speed_mps=on - 0.5, gear=3)
    assert not _hold(pt, speed=on - 0.5, throttle=0.2, gear=3).converter_locked
    locked = _hold(pt, speed=on + 0.5, throttle=0.2, gear=3)
    assert locked.converter_locked
    assert locked.engine_speed_radps == pytest.approx(locked.turbine_speed_radps)
    # Inside the hysteresis band it stays locked; below it the clutch releases.
    assert _hold(pt, speed=on - 0.5 * LOCKUP_HYSTERESIS_MPS, throttle=0.2, gear=3).converter_locked
    released = _hold(pt, speed=on - LOCKUP_HYSTERESIS_MPS - 0.5, throttle=0.2, gear=3)
    assert not released.converter_locked
    assert abs(released.engine_speed_radps - released.turbine_speed_radps) > 0.5  # slipping


def test_neutral_gives_no_drive_and_an_idling_engine(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=27.0, gear=0)
    out = _hold(pt, speed=27.0, throttle=0.0, gear=0, seconds=3.0)
    assert out.gear == 0 and out.drive_torque_nm == 0.0 and out.driveline_inertia_kgm2 == 0.0
    assert out.engine_speed_radps == pytest.approx(PT.idle_speed_rpm * RPM, rel=0.02)
    assert out.fuel_rate_gps == pytest.approx(IDLE_FUEL_RATE_GPS)


def test_idle_governor_holds_idle_against_the_stalled_converter(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=0.0)
    out = _hold(pt, speed=0.0, throttle=0.0, brake=30.0, seconds=3.0)
    assert out.gear == 1
    assert out.engine_speed_radps == pytest.approx(PT.idle_speed_rpm * RPM, rel=0.02)
    assert out.drive_torque_nm > 0.0  # creep torque against the brakes
    assert out.fuel_rate_gps == pytest.approx(IDLE_FUEL_RATE_GPS)


def test_fuel_rate_is_positive_under_load_and_never_below_zero(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=20.0)
    assert _hold(pt, speed=20.0, throttle=0.3).fuel_rate_gps > IDLE_FUEL_RATE_GPS
    coast = _hold(pt, speed=20.0, throttle=0.0)
    assert coast.fuel_rate_gps < 1e-3 * IDLE_FUEL_RATE_GPS  # overrun fuel cut-off in gear
    rng = np.random.default_rng(3)
    for _ in range(200):
        out = pt.step(
            dt_s=0.002,
            throttle=float(rng.uniform()),
            brake_pressure_bar=0.0,
            gear_request=None,
            driven_wheel_speed_radps=20.0 / R,
            vehicle_speed_mps=20.0,
        )
        assert out.fuel_rate_gps >= 0.0


def test_brake_torque_split_and_total_force(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=20.0)
    out = _hold(pt, speed=20.0, throttle=0.0, brake=40.0, seconds=0.01)
    torque = out.brake_torque_nm
    assert torque.shape == (4,)
    assert torque.sum() / R == pytest.approx(PT.brake_gain_n_per_bar * 40.0)  # eq. 2.16
    front, rear = torque[:2].sum(), torque[2:].sum()
    assert front / (front + rear) == pytest.approx(PT.brake_front_share)
    assert torque[0] == torque[1] and torque[2] == torque[3]
    for bad in (0.0, -5.0, math.nan):
        assert not np.any(
            _hold(pt, speed=20.0, throttle=0.0, brake=bad, seconds=0.01).brake_torque_nm
        )


def test_reset_starts_at_road_load_equilibrium(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    speed = 27.0
    pt.reset(vehicle_speed_mps=speed)
    aero = PARAMS.aero
    road = 0.5 * aero.air_density_kgpm3 * aero.drag_coefficient * aero.frontal_area_m2 * speed**2
    road += PARAMS.tire.rolling_resistance_n
    n = PT.gear_ratios[5] * PT.final_drive_ratio
    w_e = speed / R * n
    throttle = float(
        engine_map.throttle_for_torque(w_e, road * R / (n * PT.efficiency_per_gear[5]))
    )
    out = _hold(pt, speed=speed, throttle=throttle, seconds=1.0)
    assert out.converter_locked and out.gear == 6
    assert out.engine_speed_radps == pytest.approx(w_e)
    assert out.drive_torque_nm / R == pytest.approx(road, rel=1e-3)


def _launch(engine_map, dt, seconds=6.0):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=0.0)
    m = PARAMS.chassis.mass_kg
    v, engine_speeds = 0.0, []
    for _ in range(round(seconds / dt)):
        out = pt.step(
            dt_s=dt,
            throttle=1.0,
            brake_pressure_bar=0.0,
            gear_request=None,
            driven_wheel_speed_radps=v / R,
            vehicle_speed_mps=v,
        )
        m_eff = m + out.driveline_inertia_kgm2 / R**2
        v += dt * (out.drive_torque_nm / R - PARAMS.tire.rolling_resistance_n) / m_eff
        engine_speeds.append(out.engine_speed_radps)
    return v, np.array(engine_speeds)


def test_engine_converter_coupling_is_stable_at_1_2_and_5_ms(engine_map):
    results = {dt: _launch(engine_map, dt) for dt in (0.001, 0.002, 0.005)}
    v_ref = results[0.001][0]
    assert v_ref > 15.0
    for dt, (v, w_e) in results.items():
        assert v == pytest.approx(v_ref, rel=0.02), dt
        assert np.all(np.isfinite(w_e)) and np.all(w_e > 0.9 * PT.idle_speed_rpm * RPM)
        # No step-to-step ringing: engine speed changes smoothly (bounded by its dynamics).
        assert np.max(np.abs(np.diff(w_e))) / dt < 600.0, dt


def test_bad_inputs(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=10.0)
    out = _hold(pt, speed=10.0, throttle=math.nan, seconds=0.5)
    assert math.isfinite(out.drive_torque_nm) and math.isfinite(out.engine_speed_radps)
    with pytest.raises(ValueError, match="dt_s"):
        pt.step(
            dt_s=0.0,
            throttle=0.0,
            brake_pressure_bar=0.0,
            gear_request=None,
            driven_wheel_speed_radps=1.0,
            vehicle_speed_mps=1.0,
        )
    with pytest.raises(ValueError, match="gear"):
        pt.reset(vehicle_speed_mps=0.0, gear=9)


def test_hard_braking_releases_lockup_so_a_locking_wheel_does_not_drag_the_engine(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=20.0)
    assert _hold(pt, speed=20.0, throttle=0.1, seconds=0.1).converter_locked
    out = _hold(pt, speed=20.0, throttle=0.0, brake=80.0, seconds=0.5)
    assert not out.converter_locked
    drive = []
    for k in range(250):  # the front wheels lock within 0.1 s while the car still moves
        w = max(20.0 / R * (1.0 - k / 50.0), 0.0)
        out = pt.step(
            dt_s=0.002,
            throttle=0.0,
            brake_pressure_bar=80.0,
            gear_request=None,
            driven_wheel_speed_radps=w,
            vehicle_speed_mps=20.0,
        )
        drive.append(out.drive_torque_nm)
    assert max(drive) < 1000.0  # converter, not a clutch at capacity, couples the engine
    assert out.engine_speed_radps == pytest.approx(PT.idle_speed_rpm * RPM, rel=0.1)


def test_random_inputs_never_give_non_finite_or_negative_outputs(engine_map):
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=15.0)
    rng = np.random.default_rng(11)
    requests = [None, None, None, 0, 1, 2, 3, 4, 5, 6]
    for _ in range(5000):
        v = float(rng.uniform(-2.0, 60.0))
        out = pt.step(
            dt_s=float(rng.choice([0.001, 0.002, 0.005])),
            throttle=float(rng.uniform(-0.5, 1.5)),
            brake_pressure_bar=float(rng.uniform(-10.0, 150.0)),
            gear_request=requests[int(rng.integers(len(requests)))],
            driven_wheel_speed_radps=v / R * float(rng.uniform(0.5, 1.5)),
            vehicle_speed_mps=v,
        )
        values = (out.drive_torque_nm, out.engine_speed_radps, out.engine_torque_nm)
        assert all(math.isfinite(x) for x in values)
        assert out.engine_speed_radps >= 0.0 and out.fuel_rate_gps >= 0.0
        assert 0 <= out.gear <= 6 and np.all(out.brake_torque_nm >= 0.0)
