"""Plant: placement, step contract, sensor/truth consistency, bad input, no NaN."""

import math

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.models.params import GRAVITY_MPS2, load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.sensors import SensorConfig


@pytest.fixture(scope="module")
def params():
    return load_vehicle("sedan")


def make_plant(params, *, speed=0.0, bank_deg=0.0, grade_pct=0.0, curvature=0.0, **kw):
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.validation_cases import make_road

    seg = (
        {"type": "arc", "length_m": 800.0, "curvature_1pm": curvature}
        if curvature
        else {"type": "line", "length_m": 800.0}
    )
    road = make_road(name="test", plan_view=[seg], bank_deg=bank_deg, grade_pct=grade_pct)
    initial = InitialState(
        station_m=kw.pop("station_m", 20.0),
        speed_mps=speed,
        lateral_offset_m=kw.pop("offset_m", 0.0),
    )
    return Plant(
        road=road,
        params=params,
        initial=initial,
        sensors=kw.pop("sensors", SensorConfig.noiseless()),
        rng=np.random.default_rng(1),
        **kw,
    )


def test_placement_at_rest(params):
    plant = make_plant(params, station_m=100.0, offset_m=1.5)
    truth = plant.truth()
    assert truth.station_m == pytest.approx(100.0, abs=0.01)
    assert truth.lateral_offset_m == pytest.approx(1.5, abs=0.01)
    assert truth.time_s == 0.0 and plant.time_s == 0.0
    assert truth.wheel_normal_load_n.sum() == pytest.approx(
        params.chassis.mass_kg * GRAVITY_MPS2, rel=1e-3
    )
    ideal = plant.ideal_signals()
    assert ideal.specific_force_mps2 == pytest.approx([0.0, 0.0, GRAVITY_MPS2], abs=2e-3)
    assert abs(truth.roll_rad) < 1e-4


def test_placement_at_speed_on_a_banked_road(params):
    v = 25.0
    plant = make_plant(params, speed=v, bank_deg=-4.0)
    truth = plant.truth()
    assert truth.vx_mps == pytest.approx(v, rel=1e-3)
    assert truth.road_bank_rad == pytest.approx(math.radians(-4.0))
    assert truth.heading_error_rad == pytest.approx(0.0, abs=1e-3)
    assert plant.ideal_signals().wheel_speed_mps == pytest.approx(np.full(4, v), rel=1e-3)
    plant.step(bus.DriverCommand(), n_steps=50)
    assert plant.truth().speed_mps == pytest.approx(v, abs=0.1)


@pytest.mark.slow
def test_step_contract_and_period_check(params):
    plant = make_plant(params)
    assert plant.steps_for_period(0.01) == 5
    for bad in (0.003, 0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="period"):
            plant.steps_for_period(bad)
    with pytest.raises(ValueError, match="n_steps"):
        plant.step(bus.DriverCommand(), n_steps=0)
    plant.step(bus.DriverCommand(), n_steps=5)
    assert plant.time_s == pytest.approx(0.01)
    with pytest.raises(ValueError, match="physics_step_s"):
        make_plant(params, physics_step_s=0.05)


def test_sense_truth_and_pose_types(params):
    plant = make_plant(params, speed=10.0)
    plant.step(bus.DriverCommand(road_wheel_angle_rad=0.05, throttle=0.2), n_steps=100)
    sample = plant.sense()
    assert isinstance(sample, bus.SensorSample)
    assert sample.wheel_speed_mps.shape == (4,) and sample.specific_force_mps2.shape == (3,)
    pose = plant.body_pose()
    assert pose.body_position_m.shape == (3,) and pose.body_quat_wxyz.shape == (4,)
    assert pose.wheel_positions_m.shape == (4, 3) and pose.wheel_quats_wxyz.shape == (4, 4)
    assert np.linalg.norm(pose.body_quat_wxyz) == pytest.approx(1.0)
    truth = plant.truth()
    assert truth.yaw_rate_radps > 0.0 and truth.road_wheel_angle_rad > 0.0  # left turn
    assert sample.steering_wheel_angle_rad == pytest.approx(
        truth.road_wheel_angle_rad * params.steering.ratio, rel=1e-6
    )
    assert sample.yaw_rate_radps == pytest.approx(truth.yaw_rate_radps, rel=0.05)


@pytest.mark.slow
def test_steering_actuator_lag_and_rate_limit(params):
    plant = make_plant(params, speed=10.0)
    tau = params.steering.actuator_lag_s
    target = 0.05
    plant.step(bus.DriverCommand(road_wheel_angle_rad=target), n_steps=plant.steps_for_period(tau))
    assert plant.steer_state_rad == pytest.approx(target * (1 - math.exp(-1.0)), rel=0.01)
    slow = params.with_overrides({"steering.max_rate_radps": 0.2})
    plant = make_plant(slow, speed=10.0)
    plant.step(bus.DriverCommand(road_wheel_angle_rad=0.5), n_steps=50)  # 0.1 s
    assert plant.steer_state_rad == pytest.approx(0.2 * 0.1, rel=0.01)


def test_left_turn_rolls_right_side_down(params):
    plant = make_plant(params, speed=15.0, curvature=1.0 / 100.0)
    plant.step(bus.DriverCommand(road_wheel_angle_rad=0.035, throttle=0.15), n_steps=1500)
    truth = plant.truth()
    assert truth.ay_mps2 > 1.0 and truth.roll_rad > 0.0  # ISO: a_y > 0 -> roll > 0
    loads = truth.wheel_normal_load_n
    assert loads[1] > loads[0] and loads[3] > loads[2]  # outer (right) wheels carry more


def test_non_finite_commands_are_zeroed(params):
    plant = make_plant(params, speed=10.0)
    plant.step(
        bus.DriverCommand(
            road_wheel_angle_rad=float("nan"),
            throttle=float("inf"),
            brake_pressure_bar=float("nan"),
        ),
        n_steps=20,
    )
    truth = plant.truth()
    assert np.isfinite(truth.speed_mps) and abs(truth.road_wheel_angle_rad) < 1e-6


@pytest.mark.slow
def test_no_nan_in_mixed_driving(params):
    """Shortened version of the 10-minute robustness run: throttle, braking, weaving, stops."""
    from mjdrive.vehicle.validation_driver import ValidationDriver, straight_offset_path

    plant = make_plant(params, speed=20.0, bank_deg=3.0)
    driver = ValidationDriver(
        params=params, road=plant.road, path=straight_offset_path(), speed_mps=20.0, dt_s=0.01
    )
    n = plant.steps_for_period(0.01)
    rng = np.random.default_rng(7)
    for k in range(2000):  # 20 s
        phase = (k // 250) % 4
        truth = plant.truth()
        steer = driver.command(truth).road_wheel_angle_rad
        cmd = bus.DriverCommand(
            road_wheel_angle_rad=steer
            + 0.03 * math.sin(2.0 * k * 0.01)
            + 0.005 * rng.standard_normal(),
            throttle=0.6 if phase == 0 else 0.0,
            brake_pressure_bar=60.0 if phase == 2 else 0.0,
        )
        plant.step(cmd, n_steps=n)
        if k % 50 == 0:
            assert np.isfinite(plant.ideal_signals().specific_force_mps2).all()
    truth = plant.truth()
    assert np.all(np.isfinite(plant.data.qpos)) and np.all(np.isfinite(plant.data.qvel))
    assert np.isfinite([truth.speed_mps, truth.roll_rad, truth.yaw_rate_radps]).all()
    assert 0.0 <= truth.speed_mps < 40.0 and abs(truth.roll_rad) < 0.15
    assert truth.wheel_normal_load_n.sum() > 0.5 * params.chassis.mass_kg * 9.8  # on the road


@pytest.mark.slow
def test_compiled_and_numpy_hot_paths_agree(params, monkeypatch):
    """The optional C tire kernel computes exactly what the numpy pipeline computes."""
    native = make_plant(params, speed=15.0, bank_deg=2.0)
    require_compiled(native.native_tire_kernel, "plant_kernel")
    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    numpy_plant = make_plant(params, speed=15.0, bank_deg=2.0)
    assert not numpy_plant.native_tire_kernel
    for k in range(150):
        cmd = bus.DriverCommand(
            road_wheel_angle_rad=0.03 * math.sin(0.05 * k),
            throttle=0.3,
            brake_pressure_bar=20.0 if k > 100 else 0.0,
        )
        native.step(cmd, n_steps=5)
        numpy_plant.step(cmd, n_steps=5)
    assert np.allclose(native.data.qpos, numpy_plant.data.qpos, rtol=0.0, atol=1e-7)
    assert np.allclose(native.tires.rho, numpy_plant.tires.rho, rtol=1e-6, atol=1e-9)
