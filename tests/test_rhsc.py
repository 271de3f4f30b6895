"""RHSC: QP vs IPOPT, constraints, fallbacks, bank feed-forward and closed-loop behaviour."""

import logging
import math
from dataclasses import replace

import numpy as np
import pytest
from lane_inputs import lane_keeper_inputs

from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_models import LateralParams
from mjdrive.control.lateral_sim import (
    RoadProfile,
    banked_curve,
    settling_time_s,
    simulate_lane_keeping,
)
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import predict, sliding_values
from mjdrive.control.rhsc_reference import RhscReference
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

PARAMS = load_vehicle()
LAT = LateralParams.from_vehicle(PARAMS)

SPEED = 100.0 / 3.6
STRAIGHT = RoadProfile.piecewise(stations_m=[0.0, 1e6], curvature_1pm=[0.0, 0.0], bank_rad=[0, 0])


def fake_design_bank(curvature_1pm, design_speed_mps: float, e_max: float) -> np.ndarray:
    """Stand-in for world.superelevation.design_bank_rad: inward bank, 80 % of V^2/(gR)."""
    k = np.asarray(curvature_1pm, dtype=float)
    e = np.minimum(e_max, 0.8 * design_speed_mps**2 * np.abs(k) / GRAVITY_MPS2)
    return -np.sign(k) * np.arctan(e)


def _problem(qp: RhscQp, n: int, *, ey=0.8, kappa=1 / 500.0, bank_accel=-0.5, speed=25.0):
    return qp.problem(
        x0=np.array([ey, 0.01, 0.002, 0.04, 0.005, 0.2]),
        speed_mps=speed,
        curvature_1pm=np.full(n, kappa),
        curvature_end_1pm=np.full(n, kappa),
        bank_accel_mps2=np.full(n, bank_accel),
        previous_command_rad=0.005,
    )


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"max_rate_radps": 0.02, "max_offset_m": 0.5},
        {"terminal_sliding": True},
        {"course_error": False, "w2": 0.0},
    ],
)
@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_qp_and_ipopt_give_the_same_steering(overrides, solver):
    cfg = RhscConfig(**overrides, qp_solver=solver)
    rate = cfg.max_rate_radps or PARAMS.steering.max_rate_radps
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=rate)
    ref = RhscReference(cfg, max_angle_rad=0.6, max_rate_radps=rate)
    prob = _problem(qp, cfg.horizon_steps)
    a, b = qp.solve(prob), ref.solve(prob)
    assert a.ok and b.ok
    np.testing.assert_allclose(a.steer_plan_rad, b.steer_plan_rad, atol=2e-5)
    np.testing.assert_allclose(a.states, b.states, atol=1e-4)


def test_solution_respects_angle_rate_and_offset_limits():
    cfg = RhscConfig(max_rate_radps=0.05, max_road_wheel_angle_rad=0.02, max_offset_m=0.9)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.02, max_rate_radps=0.05)
    prob = _problem(qp, cfg.horizon_steps, ey=0.85, kappa=1 / 150.0)
    sol = qp.solve(prob)
    assert sol.ok
    u = sol.steer_plan_rad
    tol = 1e-5
    assert np.all(np.abs(u) <= 0.02 + tol)
    assert abs(u[0] - prob.previous_command_rad) <= 0.05 * cfg.control_period_s + tol
    assert np.all(np.abs(np.diff(u)) <= 0.05 * cfg.prediction_step_s + tol)
    assert np.any(np.abs(u) >= 0.02 - tol)  # the angle limit is active on this tight curve
    # states are the model recursion of the plan, and s follows eq. 3.35
    np.testing.assert_allclose(sol.states, predict(prob, u), atol=1e-9)
    np.testing.assert_allclose(sol.sliding, sliding_values(prob, sol.states, cfg.rho), atol=1e-12)


def test_soft_offset_limit_pulls_the_plan_inside():
    loose = RhscQp(LAT, RhscConfig(max_offset_m=3.0), max_angle_rad=0.6, max_rate_radps=1.0)
    tight = RhscQp(LAT, RhscConfig(max_offset_m=0.5), max_angle_rad=0.6, max_rate_radps=1.0)
    a = loose.solve(_problem(loose, 12, ey=0.7))
    b = tight.solve(_problem(tight, 12, ey=0.7))
    assert np.abs(b.states[1:, 0]).max() < np.abs(a.states[1:, 0]).max()


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_speed_change_updates_matrices_in_place(solver):
    cfg = RhscConfig(qp_solver=solver)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    solver = qp._solver
    qp.solve(_problem(qp, 12, speed=10.0))
    sol = qp.solve(_problem(qp, 12, speed=30.0))
    assert qp._solver is solver
    fresh = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    np.testing.assert_allclose(
        sol.steer_plan_rad, fresh.solve(_problem(fresh, 12, speed=30.0)).steer_plan_rad, atol=1e-6
    )


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="rho"):
        RhscConfig(rho=1.0)
    with pytest.raises(ValueError, match="max_offset_m"):
        RhscConfig(max_offset_m=0.0)
    with pytest.raises(ValueError, match="qp_solver must be one of daqp, osqp"):
        RhscConfig(qp_solver="qpoases")


def _inputs(t: float, *, ey: float = 0.3, kappa: float = 0.0):
    return lane_keeper_inputs(t, ey=ey, speed_mps=SPEED, kappa=kappa, sideslip_rad=0.0)


def test_holds_the_command_between_control_periods():
    lk = LaneKeeper(PARAMS, RhscConfig(), True, design_bank=fake_design_bank)
    first = lk.step(**_inputs(0.0))
    held = lk.step(**_inputs(0.05))
    nxt = lk.step(**_inputs(0.1))
    assert first.fresh and not held.fresh and nxt.fresh
    assert held.road_wheel_angle_rad == first.road_wheel_angle_rad
    assert first.road_wheel_angle_rad < 0  # offset to the left: steer right
    assert first.predicted_y_m.shape == (13,) and first.sliding.shape == (12,)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_infeasible_solve_falls_back_to_the_shifted_plan(caplog, solver):
    config = RhscConfig(terminal_sliding=True, qp_solver=solver)
    lk = LaneKeeper(PARAMS, config, True, design_bank=fake_design_bank)
    ok = lk.step(**_inputs(0.0, ey=0.2))
    assert not ok.fallback
    # a 6 m offset with the terminal constraint s_N = 0 cannot be met within the rate limit
    lk.qp.max_rate = 1e-4  # the QP only; the fallback's own rate limit stays 1 rad/s
    with caplog.at_level(logging.WARNING, logger="mjdrive.control.lane_keeping"):
        out = lk.step(**_inputs(0.2, ey=6.0))
    assert out.fallback and "shifted previous plan" in caplog.text
    assert math.isfinite(out.road_wheel_angle_rad)
    assert out.road_wheel_angle_rad == pytest.approx(ok.steer_plan_rad[1], abs=1e-12)


def test_late_solve_falls_back_and_nan_input_never_gives_nan():
    lk = LaneKeeper(PARAMS, RhscConfig(time_budget_s=1e-9), True, design_bank=fake_design_bank)
    out = lk.step(**_inputs(0.0))
    assert out.fallback and out.status == "late" and out.road_wheel_angle_rad == 0.0
    lk2 = LaneKeeper(PARAMS, RhscConfig(lane_filter=False), True, design_bank=fake_design_bank)
    lk2.step(**_inputs(0.0))
    bad = _inputs(0.1, ey=math.nan)
    out2 = lk2.step(**bad)
    assert out2.fallback and out2.status == "invalid input"
    assert math.isfinite(out2.road_wheel_angle_rad)


def test_lane_filter_bridges_short_camera_dropouts_then_falls_back():
    config = RhscConfig(lane_filter=True, lane_loss_hold_s=0.5)
    lk = LaneKeeper(PARAMS, config, True, design_bank=fake_design_bank)
    lk.step(**_inputs(0.0))
    outs = [lk.step(**_inputs(0.1 * k, ey=math.nan)) for k in range(1, 10)]
    bridged = [o for o in outs if not o.fallback]
    # dead-reckoned for lane_loss_hold_s = 0.5 s (steps at 0.1 .. 0.5 s), then "invalid input"
    assert len(bridged) == 5 and all(o.status == "solved" for o in bridged)
    assert all(o.fallback and o.status == "invalid input" for o in outs[5:])
    assert all(math.isfinite(o.road_wheel_angle_rad) for o in outs)
    back = lk.step(**_inputs(1.0, ey=0.3))
    assert not back.fallback and back.predicted_y_m[0] == pytest.approx(0.3)


def test_bank_blend_eq_3_43():
    lk = LaneKeeper(PARAMS, RhscConfig(xi_end=0.0), True, design_bank=fake_design_bank)
    out = lk.step(**{**_inputs(0.0, ey=0.0, kappa=1e-3), "bank_estimate_rad": -0.2})
    design = fake_design_bank(1e-3, lk.config.design_speed_mps, lk.config.design_e_max)
    assert out.bank_horizon_rad[0] == pytest.approx(-0.2)
    assert out.bank_horizon_rad[-1] == pytest.approx(design)
    flat = LaneKeeper(PARAMS, RhscConfig(), False)
    assert np.all(flat.step(**_inputs(0.0, kappa=1e-3)).bank_horizon_rad == 0.0)


@pytest.mark.parametrize(("speed", "sideslip_given"), [(SPEED, True), (10.0, False)])
def test_initial_offset_settles_within_5_s(speed, sideslip_given):
    """Fig. 3.11; without a side-slip input the keeper uses its steady-state lag model."""
    lk = LaneKeeper(PARAMS, RhscConfig(), True, design_bank=fake_design_bank)
    res = simulate_lane_keeping(
        params=PARAMS,
        controller=lk,
        road=STRAIGHT,
        speed_mps=speed,
        duration_s=8.0,
        initial_offset_m=1.0,
        provide_sideslip=sideslip_given,
    )
    assert settling_time_s(res, band_m=0.05) < 5.0
    assert -res.offset_m.min() < 0.05  # overshoot
    assert not any(o.fallback for o in res.outputs)


@pytest.mark.slow
def test_bank_information_removes_the_steady_offset():
    """R = 1000 m left curve, 6 deg inward bank, 100 km/h (thesis Fig. 3.15, 3.19); the blend
    of eq. 3.43 uses the real design table (world.superelevation: 2.9 deg here, not 6)."""
    offsets = {}
    for use in (True, False):
        lk = LaneKeeper(PARAMS, RhscConfig(), use)
        res = simulate_lane_keeping(
            params=PARAMS, controller=lk, road=banked_curve(), speed_mps=SPEED, duration_s=30.0
        )
        steady = res.station_m > 400.0
        offsets[use] = float(np.mean(res.offset_m[steady]))
    assert abs(offsets[True]) <= 0.05
    assert abs(offsets[False]) >= 0.3
    assert offsets[False] > 0  # inward bank + flat-road model: the car drifts to the inside


def test_steer_state_from_the_actuator_model_resyncs_on_a_large_mismatch():
    lk = LaneKeeper(PARAMS, RhscConfig(), True, design_bank=fake_design_bank)
    biased = _inputs(0.0, ey=0.0)
    ratio = PARAMS.steering.ratio
    small = dict(biased, sample=replace(biased["sample"], steering_wheel_angle_rad=0.005))
    out = lk.step(**small)  # 0.3 deg at the hand wheel: a sensor bias, ignored
    assert lk.last_problem.x0[4] == pytest.approx(0.0, abs=1e-12)
    big = _inputs(0.1, ey=0.0)
    big = dict(big, sample=replace(big["sample"], steering_wheel_angle_rad=0.05 * ratio))
    lk.step(**big)  # 0.05 rad at the road wheel that the model did not command: resync
    assert lk.last_problem.x0[4] == pytest.approx(0.05)
    assert math.isfinite(out.road_wheel_angle_rad)
