"""Low-level acceleration tracker against a point-mass longitudinal car driven by the real
powertrain and read through the real (noisy) sensor bus."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from bus_samples import sensor_sample

from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle
from mjdrive.vehicle.bus import MotionCommand
from mjdrive.vehicle.engine import ScalarEngine
from mjdrive.vehicle.lowlevel import (
    HOLD_BRAKE_BAR,
    HOLD_RAMP_BAR_PER_S,
    STANDSTILL_MPS,
    STOP_DECEL_MPS2,
    STOPPED_MPS,
    AccelerationTracker,
)
from mjdrive.vehicle.powertrain import Powertrain
from mjdrive.vehicle.sensors import IdealSignals, SensorConfig, SensorSuite

PARAMS = load_vehicle()
R = PARAMS.tire.radius_m
M = PARAMS.chassis.mass_kg
DT = 0.002
CONTROL_STEPS = 5  # 100 Hz controller and bus over a 500 Hz plant


@pytest.fixture(scope="module")
def engine_map():
    return load_engine_map(PARAMS.powertrain)


@dataclass
class Run:
    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    gear: np.ndarray


def simulate(engine_map, demand, *, seconds, v0, grade=0.0, seed=0) -> Run:
    """Point mass (eq. 2.14-2.18, grade positive uphill) plus the powertrain's reflected
    inertia; brakes hold the car at standstill. `demand(t)` is the desired acceleration."""
    pt = Powertrain(params=PARAMS, engine_map=engine_map)
    pt.reset(vehicle_speed_mps=v0)
    tracker = AccelerationTracker(params=PARAMS, engine_map=engine_map)
    bus = SensorSuite(config=SensorConfig.default(), rng=np.random.default_rng(seed))
    aero = PARAMS.aero
    k_aero = 0.5 * aero.air_density_kgpm3 * aero.drag_coefficient * aero.frontal_area_m2
    v, a, t = v0, 0.0, 0.0
    out = pt.step(
        dt_s=1e-4,
        throttle=0.0,
        brake_pressure_bar=0.0,
        gear_request=None,
        driven_wheel_speed_radps=v / R,
        vehicle_speed_mps=v,
    )
    cmd = None
    log = []
    for k in range(round(seconds / DT)):
        if k % CONTROL_STEPS == 0:
            ideal = IdealSignals(
                time_s=t,
                specific_force_mps2=np.array([a + GRAVITY_MPS2 * math.sin(grade), 0.0, 9.81]),
                yaw_rate_radps=0.0,
                roll_rate_radps=0.0,
                wheel_speed_mps=np.full(4, v),
                steering_wheel_angle_rad=0.0,
                engine_speed_radps=out.engine_speed_radps,
                turbine_speed_radps=out.turbine_speed_radps,
                engine_torque_nm=out.engine_torque_nm,
                brake_pressure_bar=cmd.brake_pressure_bar if cmd else 0.0,
                gear=out.gear,
            )
            cmd = tracker.command(
                motion=MotionCommand(acceleration_mps2=demand(t)),
                sample=bus.sample(ideal),
                dt_s=CONTROL_STEPS * DT,
            )
        out = pt.step(
            dt_s=DT,
            throttle=cmd.throttle,
            brake_pressure_bar=cmd.brake_pressure_bar,
            gear_request=cmd.gear,
            driven_wheel_speed_radps=v / R,
            vehicle_speed_mps=v,
        )
        drive = out.drive_torque_nm / R - k_aero * v * v - M * GRAVITY_MPS2 * math.sin(grade)
        brake = float(out.brake_torque_nm.sum()) / R
        if v > 1e-3:
            net = drive - brake - PARAMS.tire.rolling_resistance_n
        else:  # static: brakes and rolling resistance hold up to their capacity
            hold = brake + PARAMS.tire.rolling_resistance_n
            net = drive - hold if drive > hold else min(drive + hold, 0.0) if drive < -hold else 0.0
        a = net / (M + out.driveline_inertia_kgm2 / R**2)
        v = max(v + DT * a, 0.0)
        t += DT
        log.append((t, v, a, cmd.throttle, cmd.brake_pressure_bar, out.gear))
    data = np.array(log)
    return Run(*(data[:, i] for i in range(6)))


def _window(run: Run, start: float, end: float) -> np.ndarray:
    return run.a[(run.t >= start) & (run.t < end)]


def _assert_exclusive(run: Run) -> None:
    assert not np.any((run.throttle > 0.0) & (run.brake > 0.0)), "throttle and brake overlap"


@pytest.mark.parametrize(
    ("step", "tau_max_s", "kickdown"),
    # At 72 km/h the economy schedule holds 6th; +1 m/s^2 needs about full load there, so the
    # box kicks down two gears first (two 0.4 s inertia phases, 0.8 s apart), which the lag shows.
    [(0.5, 0.5, False), (1.0, 0.8, True)],
)
def test_step_response_time_constant_and_steady_error_on_flat_ground(
    engine_map, step, tau_max_s, kickdown
):
    run = simulate(engine_map, lambda t: 0.0 if t < 2.0 else step, seconds=8.0, v0=20.0)
    _assert_exclusive(run)
    after = run.t >= 2.0
    reached = run.t[after & (run.a >= 0.632 * step)]
    tau = reached[0] - 2.0
    assert 0.01 < tau < tau_max_s  # the real lag the thesis's eq. 5.13 models as tau_a
    if kickdown:
        assert run.gear[after].min() <= run.gear[0] - 2
    assert abs(_window(run, 5.0, 8.0).mean() - step) < 0.05
    assert abs(_window(run, 0.5, 2.0).mean()) < 0.05  # cruise before the step


def test_braking_step_tracks_without_throttle_overlap(engine_map):
    run = simulate(engine_map, lambda t: -1.5, seconds=5.0, v0=25.0)
    _assert_exclusive(run)
    assert abs(_window(run, 1.5, 5.0).mean() + 1.5) < 0.05
    assert run.brake.max() > 0.0


@pytest.mark.parametrize("demand", [0.0, 0.5, -1.0])
def test_tracks_on_a_4_percent_grade_without_grade_knowledge(engine_map, demand):
    run = simulate(engine_map, lambda t: demand, seconds=7.0, v0=20.0, grade=math.atan(0.04))
    _assert_exclusive(run)
    assert abs(_window(run, 3.0, 7.0).mean() - demand) < 0.05


def test_anti_windup_recovers_after_an_unreachable_demand(engine_map):
    run = simulate(engine_map, lambda t: 8.0 if t < 4.0 else 0.0, seconds=7.0, v0=15.0)
    _assert_exclusive(run)
    assert run.throttle[(run.t > 1.0) & (run.t < 4.0)].min() == 1.0  # saturated
    settled = _window(run, 5.5, 7.0)
    assert abs(settled.mean()) < 0.05
    assert _window(run, 4.0, 7.0).min() > -1.0  # no braking lurch from a wound-up integrator


def test_standstill_hold_and_launch(engine_map):
    run = simulate(engine_map, lambda t: 0.0 if t < 1.0 else 1.0, seconds=5.0, v0=0.0)
    _assert_exclusive(run)
    assert np.all(run.v[run.t < 1.0] < 1e-3)
    assert np.all(run.brake[run.t < 1.0] == HOLD_BRAKE_BAR)
    assert run.v[-1] > 2.5
    assert abs(_window(run, 3.0, 5.0).mean() - 1.0) < 0.15


@pytest.mark.parametrize("demand", [-0.6, -0.1, 0.0])
def test_a_stop_is_braked_at_the_demand_and_held_only_once_stopped(engine_map, demand):
    """Below STANDSTILL_MPS a non-positive demand stops the car at the demand (at least
    STOP_DECEL_MPS2, so a zero demand still stops it), and the hold comes at standstill, ramped
    from the stop's pressure: put on as a step while the car rolls (at 0.3 m/s; still at the last
    0.03 m/s) its 25 bar stopped it harder than asked, a jerk at every ACC stop."""
    switch = 2.6  # braking at -0.5 m/s^2 from 1 m/s until about 0.15 m/s, then `demand`
    run = simulate(engine_map, lambda t: -0.5 if t < switch else demand, seconds=5.0, v0=1.0)
    _assert_exclusive(run)
    assert STOPPED_MPS < run.v[run.t >= switch][0] < STANDSTILL_MPS  # a stop begun
    rolling = run.v > STOPPED_MPS + 0.02
    assert np.any(rolling & (run.t > switch))
    assert np.all(run.brake[rolling] < HOLD_BRAKE_BAR)
    asked = np.where(run.t < switch, -0.5, min(demand, -STOP_DECEL_MPS2))
    moving = run.v > 1e-3  # to the last mm/s: without the ramp -1.5 .. -1.8 m/s^2 below asked
    assert np.all(run.a[moving] > asked[moving] - 0.25)  # no harder than asked
    stopped = np.flatnonzero(run.v < 1e-3)  # the point mass's static friction
    assert stopped.size and run.t[stopped[0]] < switch + 2.0
    assert np.all(run.v[stopped[0] :] < 1e-3)  # held: no creep
    brake = run.brake[::CONTROL_STEPS]  # one command per control step
    rise = np.diff(brake[round(stopped[0] / CONTROL_STEPS) :]) / (CONTROL_STEPS * DT)
    assert rise.max() <= HOLD_RAMP_BAR_PER_S + 1e-9
    assert np.all(
        run.brake[run.t > run.t[stopped[0]] + HOLD_BRAKE_BAR / HOLD_RAMP_BAR_PER_S]
        == HOLD_BRAKE_BAR
    )


def _sample(**changes):
    return sensor_sample(**changes)


def test_non_finite_inputs_give_zero_outputs_and_steering_passes_through(engine_map):
    tracker = AccelerationTracker(params=PARAMS, engine_map=engine_map)
    out = tracker.command(
        motion=MotionCommand(road_wheel_angle_rad=0.05, acceleration_mps2=math.nan, gear=3),
        sample=_sample(),
        dt_s=0.01,
    )
    assert (out.throttle, out.brake_pressure_bar) == (0.0, 0.0)
    assert out.road_wheel_angle_rad == 0.05 and out.gear == 3
    out = tracker.command(
        motion=MotionCommand(road_wheel_angle_rad=math.inf, acceleration_mps2=0.5),
        sample=_sample(wheel_speed_mps=np.full(4, math.nan), engine_speed_radps=math.nan),
        dt_s=0.01,
    )
    assert out.road_wheel_angle_rad == 0.0 and out.gear is None
    assert math.isfinite(out.throttle) and math.isfinite(out.brake_pressure_bar)
    assert out.throttle > 0.0 and out.brake_pressure_bar == 0.0
    with pytest.raises(ValueError, match="dt_s"):
        tracker.command(motion=MotionCommand(), sample=_sample(), dt_s=0.0)


def test_feed_forward_matches_the_nominal_model_in_steady_cruise(engine_map):
    """With no acceleration error, the throttle is the map inverse of the road-load torque."""
    tracker = AccelerationTracker(params=PARAMS, engine_map=engine_map)
    v = 20.0
    n = PARAMS.powertrain.gear_ratios[3] * PARAMS.powertrain.final_drive_ratio
    w = v / R * n
    sample = _sample(wheel_speed_mps=np.full(4, v), engine_speed_radps=w, turbine_speed_radps=w)
    for _ in range(50):
        out = tracker.command(motion=MotionCommand(acceleration_mps2=0.0), sample=sample, dt_s=0.01)
    aero = PARAMS.aero
    road = 0.5 * aero.air_density_kgpm3 * aero.drag_coefficient * aero.frontal_area_m2 * v * v
    road += PARAMS.tire.rolling_resistance_n
    torque = road * R / (n * PARAMS.powertrain.efficiency_per_gear[3])
    assert out.throttle == pytest.approx(float(engine_map.throttle_for_torque(w, torque)), abs=1e-6)
    assert tracker.acceleration_estimate_mps2 == pytest.approx(0.0, abs=1e-9)


# the turbine speed at 7.4 m/s in 3rd, where the lock-up clutch releases while braking
TURBINE_3RD_RADPS = 7.4 / R * PARAMS.powertrain.gear_ratios[2] * PARAMS.powertrain.final_drive_ratio


def _braking_pressures(engine_map, slips: list[float]) -> list[float]:
    """Brake pressures for -1 m/s^2 at 7.4 m/s in 3rd, closed throttle, one 0.1 s sample per
    engine slip below the turbine, the bus's engine torque the motoring torque throughout."""
    tracker = AccelerationTracker(params=PARAMS, engine_map=engine_map)
    motoring = ScalarEngine(engine_map).motoring_torque_nm
    out = []
    for slip in slips:
        w_e = TURBINE_3RD_RADPS * (1.0 - slip)
        sample = _sample(wheel_speed_mps=np.full(4, 7.4), engine_speed_radps=w_e,
                         turbine_speed_radps=TURBINE_3RD_RADPS,
                         engine_torque_nm=motoring(w_e), gear=3)  # fmt: skip
        command = tracker.command(motion=MotionCommand(acceleration_mps2=-1.0), sample=sample,
                                  dt_s=0.1)  # fmt: skip
        assert command.throttle == 0.0
        out.append(command.brake_pressure_bar)
    return out


def test_the_brake_does_not_step_when_the_lock_up_clutch_starts_to_slip(engine_map):
    """Platoon window 1921: as the bus's slip passed LOCKED_SLIP while braking, the engine-braking
    estimate fell from the motoring torque to the open converter's overrun torque, while the
    releasing clutch kept dragging; the brake stepped 1.5 -> 10 bar and overshot by 1060 N.
    Long after the release the fluid torque alone is the engine braking again (else the idle
    governor's torque, crossing zero in 1st gear at a crawl, flipped the estimate)."""
    locked, released, *later = _braking_pressures(engine_map, [0.02, 0.05] + [0.05] * 6)
    assert locked > 0.0
    assert abs(released - locked) < 0.5  # bar; the fluid torque alone: about 6 bar more
    assert later[-1] > locked + 3.0  # 0.7 s after the last locked sample


def test_braking_through_the_lock_up_release_does_not_overshoot(engine_map):
    """Closed loop at -1 m/s^2 from 15 m/s: the clutch releases near 7.4 m/s in 3rd. With the
    open converter's fluid torque as the whole engine braking the car reached -1.58 m/s^2."""
    run = simulate(engine_map, lambda t: -1.0, seconds=9.0, v0=15.0)
    _assert_exclusive(run)
    braking = (run.t > 1.5) & (run.v > 3.0)
    release = braking & (run.v < 8.0)  # in 3rd, after the 4-3 downshift: locked, then open
    assert np.any(release & (run.v < 7.0))
    assert run.a[release].min() > -1.2
    assert abs(run.a[braking].mean() + 1.0) < 0.03
