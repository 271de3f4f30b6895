"""The RHSC's speedway additions (docs/lane-keeping.md §7.2): the dynamic-bicycle prediction
(eq. 3.3-3.4) scheduled on the yaw damping, the lane's geodesic curvature on the twist (the
camera), the bank-rate hold."""

import dataclasses
import math

import numpy as np
import pytest
from lane_inputs import lane_keeper_inputs

from mjdrive.control.lane_error_model import discretise_zoh, error_model
from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_models import (
    LateralParams,
    dynamic_rates,
    sideslip_lag,
    steady_state_gains,
    yaw_mode_damping,
)
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

PARAMS = load_vehicle()
LAT = LateralParams.from_vehicle(PARAMS)


@pytest.mark.parametrize("speed", [12.0, 27.8, 46.0])
def test_dynamic_rows_are_eq_3_3_and_3_4(speed):
    m = error_model(LAT, speed_mps=speed, dynamic=True)
    rng = np.random.default_rng(3)
    for _ in range(20):
        beta, r, delta, bank = rng.normal(0.0, [0.02, 0.2, 0.05, 0.5])
        x = np.array([0.0, 0.0, beta, r, delta, 0.0])
        w = np.array([0.0, GRAVITY_MPS2 * math.sin(bank)])
        xdot = m.a @ x + m.e @ w
        ref = dynamic_rates(
            LAT,
            speed_mps=speed,
            sideslip_rad=beta,
            yaw_rate_radps=r,
            road_wheel_angle_rad=delta,
            bank_rad=bank,
        )
        assert xdot[2] == pytest.approx(ref.sideslip_rate_radps, rel=1e-12, abs=1e-14)
        assert xdot[3] == pytest.approx(ref.yaw_accel_radps2, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("speed", [12.0, 27.8, 46.0])
def test_dynamic_and_steady_state_models_share_the_steady_state(speed):
    """At rest the two beta/r blocks give eq. 3.7-3.8 (the steady state solves eq. 3.3-3.4)."""
    k = steady_state_gains(LAT, speed_mps=speed)
    for dynamic in (False, True):
        m = error_model(LAT, speed_mps=speed, dynamic=dynamic)
        block = m.a[2:4, 2:4]
        for col, (slip, yaw) in (
            (m.a[2:4, 4], (k.slip_per_steer, k.yaw_per_steer)),
            (m.e[2:4, 1], (k.slip_per_bank_accel, k.yaw_per_bank_accel)),
        ):
            ss = np.linalg.solve(block, -col)
            np.testing.assert_allclose(ss, [slip, yaw], rtol=1e-10)


def test_dynamic_model_overshoots_where_the_lag_does_not():
    """A steering step at 46 m/s: the lag model rises monotonically to r_ss, the dynamic
    bicycle has the yaw mode's transient (what §7.1 measured on the speedway)."""
    dt, n = 1e-3, 3000
    peaks = {}
    for dynamic in (False, True):
        m = error_model(LAT, speed_mps=46.0, dynamic=dynamic)
        x = np.zeros(6)
        x[4] = 0.01  # the wheel held at 0.01 rad
        a = m.a.copy()
        a[4] = 0.0
        r = []
        for _ in range(n):
            x = x + dt * (a @ x)
            r.append(x[3])
        peaks[dynamic] = (max(r), r[-1])
    lag_peak, lag_end = peaks[False]
    dyn_peak, dyn_end = peaks[True]
    assert lag_peak == pytest.approx(lag_end, rel=1e-3)
    assert dyn_end == pytest.approx(lag_end, rel=1e-3)
    assert dyn_peak > 1.02 * dyn_end


def test_schedule_and_validation():
    cfg = RhscConfig()  # scheduled on the yaw mode's damping ratio, 0.7
    assert cfg.dynamic_model(0.55) and not cfg.dynamic_model(0.75)
    assert yaw_mode_damping(LAT, speed_mps=27.8) > 0.7  # the thesis's 100 km/h: steady state
    assert yaw_mode_damping(LAT, speed_mps=46.0) < 0.7  # the speedway's 166 km/h: dynamic
    speeds = np.linspace(5.0, 60.0, 56)
    assert np.all(np.diff([yaw_mode_damping(LAT, speed_mps=v) for v in speeds]) < 0.0)
    assert RhscConfig(prediction_model="dynamic").dynamic_model(0.99)
    assert not RhscConfig(prediction_model="steady-state").dynamic_model(0.1)
    with pytest.raises(ValueError, match="prediction_model"):
        RhscConfig(prediction_model="kinematic")
    with pytest.raises(ValueError, match="dynamic_below_yaw_damping"):
        RhscConfig(dynamic_below_yaw_damping=-0.1)
    with pytest.raises(ValueError, match="speed_mps"):
        error_model(LAT, speed_mps=0.0, dynamic=True)


def test_yaw_mode_damping_is_that_of_the_dynamic_rows():
    for v in (10.0, 27.8, 46.0):
        a = error_model(LAT, speed_mps=v, dynamic=True).a[2:4, 2:4]
        zeta = -np.trace(a) / (2.0 * math.sqrt(np.linalg.det(a)))
        assert yaw_mode_damping(LAT, speed_mps=v) == pytest.approx(zeta, rel=1e-12)


def test_keeper_uses_the_scheduled_model():
    """The model and its step together: the steady state at 0.2 s x 12 at the thesis's speed,
    the dynamic rows at 0.1 s x 24 at the speedway's (0.2 s x 12 without `schedule_step`)."""
    cases = (
        (True, 27.8, False, 0.2, 12),
        (True, 46.0, True, 0.1, 24),
        (False, 46.0, True, 0.2, 12),
    )
    for schedule_step, speed, dynamic, step, n in cases:
        keeper = LaneKeeper(PARAMS, RhscConfig(use_design_table=False, schedule_step=schedule_step))
        keeper.qp.set_speed(speed)
        keeper.qp.problem(
            x0=np.zeros(6),
            speed_mps=speed,
            curvature_1pm=np.zeros(n),
            curvature_end_1pm=np.zeros(n),
            bank_accel_mps2=np.zeros(n),
            previous_command_rad=0.0,
        )
        assert keeper.qp.dynamic is dynamic
        assert (keeper.qp.step_s, keeper.qp.n_u) == (step, n)
        expected = discretise_zoh(error_model(LAT, speed_mps=speed, dynamic=dynamic), dt_s=step)
        np.testing.assert_allclose(keeper.qp._model.a, expected.a, rtol=1e-12, atol=1e-15)


def test_sideslip_lag_zeroes_eq_3_3():
    target, tau = sideslip_lag(
        LAT, speed_mps=30.0, yaw_rate_radps=0.1, road_wheel_angle_rad=0.02, bank_rad=-0.1
    )
    rates = dynamic_rates(
        LAT,
        speed_mps=30.0,
        sideslip_rad=target,
        yaw_rate_radps=0.1,
        road_wheel_angle_rad=0.02,
        bank_rad=-0.1,
    )
    assert rates.sideslip_rate_radps == pytest.approx(0.0, abs=1e-12)
    assert tau == pytest.approx(LAT.mass_kg * 30.0 / (2.0 * (LAT.cf_nprad + LAT.cr_nprad)))


def _inputs_with_roll_rate(p: float, *, bank: float = -0.5, speed: float = 46.0) -> dict:
    kw = lane_keeper_inputs(0.0, ey=0.0, speed_mps=speed, kappa=0.004, sideslip_rad=0.0)
    kw["sample"] = dataclasses.replace(kw["sample"], roll_rate_radps=p)
    kw["bank_estimate_rad"] = bank
    return kw


def _geodesic_curvature(road, s: float, t: float, ds: float = 0.05) -> float:
    """(c' x c'') . n / |c'|^3 of the surface curve c(s) = road.point(s, t), central
    differences: the curvature of the lane in the road surface."""

    def c(x):
        p = road.point(x, t)
        return np.array([p.x_m, p.y_m, p.z_m], dtype=float)

    d1 = (c(s + ds) - c(s - ds)) / (2.0 * ds)
    d2 = (c(s + ds) - 2.0 * c(s) + c(s - ds)) / ds**2
    n = np.asarray(road.point(s, t).normal, dtype=float)
    return float(np.cross(d1, d2) @ n / np.linalg.norm(d1) ** 3)


def test_camera_reports_the_lanes_geodesic_curvature_on_the_twisted_speedway():
    """The lane 2 m right of the axis the 60 deg bank turns about: kappa cos(phi) - t phi_s^2
    (docs/lane-keeping.md §7.2 (d)), checked against the surface curve itself mid-clothoid,
    where the twist term is 10 % of it."""
    from pathlib import Path
    from types import SimpleNamespace

    from mjdrive.scenarios.scenario_setup import ego_lane
    from mjdrive.vehicle.camera import CameraConfig, LaneCamera
    from mjdrive.world.opendrive import load_opendrive

    road = load_opendrive(Path(__file__).resolve().parents[1] / "data/roads/speedway.xodr")
    lane = ego_lane(road, 0, 50.0)
    cam = LaneCamera(
        road=road, lane=lane, config=CameraConfig().scaled(0.0), rng=np.random.default_rng(0)
    )
    for s in (950.0, 1580.0):  # mid exit 1, mid entry 2
        t = lane.centre_at(s)
        truth = SimpleNamespace(
            lateral_offset_m=t, station_m=s, speed_mps=46.0, heading_error_rad=0.0
        )
        k = float(cam.observe(time_s=0.0, truth=truth).curvature_1pm[0])
        phi = float(road.superelevation.evaluate(s))
        plain = float(road.plan_view.curvature(np.array([s]))[0]) * math.cos(phi)
        assert abs(k - plain) > 0.05 * abs(plain)  # the twist matters here
        assert k == pytest.approx(_geodesic_curvature(road, s, t), rel=0.02)


def test_bank_rate_hold_extrapolates_the_estimate_at_the_gyro_rate():
    cfg = RhscConfig(use_design_table=False, lane_filter=False)
    held = LaneKeeper(PARAMS, dataclasses.replace(cfg, bank_rate_hold=False)).step(
        **_inputs_with_roll_rate(0.3)
    )
    ramp = LaneKeeper(PARAMS, dataclasses.replace(cfg, bank_rate_hold=True))
    out = ramp.step(**_inputs_with_roll_rate(0.3))
    t_mid = cfg.prediction_step_s * (np.arange(cfg.horizon_steps) + 0.5)
    np.testing.assert_allclose(held.bank_horizon_rad, -0.5)
    np.testing.assert_allclose(out.bank_horizon_rad, np.clip(-0.5 + 0.3 * t_mid, -1.5708, 1.5708))
    fast = ramp.step(**{**_inputs_with_roll_rate(3.0), "sample": dataclasses.replace(
        _inputs_with_roll_rate(3.0)["sample"], time_s=0.1)})  # fmt: skip
    assert fast.bank_horizon_rad.max() == pytest.approx(0.5 * math.pi)  # bounded
    no_gyro = LaneKeeper(PARAMS, dataclasses.replace(cfg, bank_rate_hold=True)).step(
        **_inputs_with_roll_rate(math.nan)
    )
    np.testing.assert_allclose(no_gyro.bank_horizon_rad, -0.5)
