"""NMPC following control (thesis eq. 5.26-5.44): model, constraints, prediction, fallback."""

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig, NmpcConfig
from mjdrive.control.acc_follower import NmpcFollower, conservative_accel
from mjdrive.control.acc_nmpc import AccNmpc, FollowState, simulate_plan
from mjdrive.control.fuel_model import FuelModel
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle

V80 = 80.0 / 3.6


@pytest.fixture(scope="module")
def parts():
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    cfg = AccConfig()
    fuel = FuelModel.from_params(params, engine_map, torque_range_nm=cfg.fuel_fit_torque_range_nm)
    return cfg, fuel, engine_map


def make(parts, **nmpc):
    cfg, fuel, engine_map = parts
    config = NmpcConfig(**nmpc)
    return AccNmpc(
        config=config, gap=cfg.gap, limits=cfg.limits, fuel_model=fuel, engine_map=engine_map
    )


def test_discrete_model_matches_the_continuous_lag_and_kinematics(parts):
    cfg = NmpcConfig()
    state = FollowState(speed_mps=20.0, accel_mps2=0.0, gap_m=40.0, rel_speed_mps=0.0)
    u, af = 1.0, -0.5
    v, a, j, d, vr = simulate_plan(cfg, state, np.full(10, u), np.full(10, af))
    # fine Euler integration of tau a' + a = u, v' = a, v_rel' = a_f - a, d' = v_rel
    dt, x = 1e-4, np.array([20.0, 0.0, 40.0, 0.0])
    for _ in range(int(round(2.0 / dt))):
        x = x + dt * np.array([x[1], (u - x[1]) / cfg.actuator_lag_s, x[3], af - x[1]])
    assert a[-1] == pytest.approx(x[1], abs=1e-3)  # exact ZOH for the lag
    assert v[-1] == pytest.approx(x[0], abs=0.01)
    assert d[-1] == pytest.approx(x[2], abs=0.02)
    assert vr[-1] == pytest.approx(x[3], abs=0.01)
    np.testing.assert_allclose(j[1:], np.diff(a) / cfg.sample_time_s)


def test_steady_following_needs_no_input(parts):
    nmpc = make(parts)
    cfg = parts[0]
    state = FollowState(V80, 0.0, float(cfg.gap.desired_gap_m(V80)), 0.0)
    plan = nmpc.solve(state=state, lead_accel_mps2=np.zeros(10), set_speed_mps=27.8, gear=5)
    assert plan.success
    assert abs(plan.inputs_mps2[0]) < 0.1
    assert np.all(np.abs(plan.gap_m - plan.gap_m[0]) < 0.5)


def test_predicted_lead_braking_makes_the_nmpc_brake_now(parts):
    nmpc = make(parts)
    state = FollowState(V80, 0.0, 42.0, 0.0)
    coast = nmpc.solve(state=state, lead_accel_mps2=np.zeros(10), set_speed_mps=27.8, gear=5)
    brake = np.r_[np.zeros(3), np.full(7, -2.0)]
    warned = nmpc.solve(state=state, lead_accel_mps2=brake, set_speed_mps=27.8, gear=5)
    assert warned.success
    assert warned.inputs_mps2[0] < coast.inputs_mps2[0] - 0.2


def test_hard_bounds_hold_and_the_gap_floor_is_kept(parts):
    nmpc = make(parts)
    lim = parts[0].limits
    state = FollowState(V80, 0.5, 30.0, -3.0)  # closing on a braking front vehicle
    plan = nmpc.solve(state=state, lead_accel_mps2=np.full(10, -3.0), set_speed_mps=27.8, gear=5)
    assert plan.success
    tol = 1e-6
    assert np.all(plan.inputs_mps2 >= lim.accel_min_mps2 - tol)
    assert np.all(plan.inputs_mps2 <= lim.accel_max_mps2 + tol)
    assert np.all(plan.accel_mps2[1:] >= lim.accel_min_mps2 - tol)
    assert np.all(plan.jerk_mps3[1:] >= lim.jerk_min_mps3 - tol)
    assert np.all(plan.jerk_mps3[1:] <= lim.jerk_max_mps3 + tol)
    min_gap = parts[0].gap.min_gap_m(plan.speed_mps)
    assert np.all(plan.gap_m >= min_gap - 0.05)


def test_set_speed_is_respected_without_a_slow_front_vehicle(parts):
    nmpc = make(parts)
    state = FollowState(V80, 0.0, 200.0, 5.0)  # far, faster front vehicle
    plan = nmpc.solve(state=state, lead_accel_mps2=np.zeros(10), set_speed_mps=V80 + 0.5, gear=5)
    assert plan.success
    assert np.all(plan.speed_mps <= V80 + 0.5 + 0.05)


def test_warm_start_does_not_cost_iterations(parts):
    follower = NmpcFollower(make(parts))
    state = FollowState(V80, 0.0, 50.0, -1.0)
    lead = np.full(10, -0.5)
    first = follower.solve_gear(state=state, lead_accel_mps2=lead, set_speed_mps=27.8, gear=5)
    again = follower.solve_gear(state=state, lead_accel_mps2=lead, set_speed_mps=27.8, gear=5)
    assert first.success and again.success
    assert again.iterations <= first.iterations
    np.testing.assert_allclose(again.inputs_mps2[:-1], first.inputs_mps2[:-1], atol=0.05)


def test_failed_solves_fall_back_to_the_shifted_plan_then_the_safe_law(parts):
    good = NmpcFollower(make(parts))
    failing = make(parts, max_iterations=0)
    state = FollowState(V80, 0.0, 42.0, 0.0)
    lead = np.zeros(10)
    plan = good.solve_gear(state=state, lead_accel_mps2=lead, set_speed_mps=27.8, gear=5)
    assert good.decide(state=state, lead_accel_mps2=lead, solve=plan).source == "nmpc"
    sources = []
    for _ in range(12):
        bad = failing.solve(state=state, lead_accel_mps2=lead, set_speed_mps=27.8, gear=5)
        assert not bad.success
        decision = good.decide(state=state, lead_accel_mps2=lead, solve=bad)
        assert np.isfinite(decision.accel_mps2)
        sources.append(decision.source)
    assert sources[0] == "shifted"
    assert sources[-1] == "conservative"
    # a shifted plan that would break the gap floor under a new prediction is refused
    good.reset()
    good.decide(state=state, lead_accel_mps2=lead, solve=plan)
    close = FollowState(V80, 0.0, 25.0, -4.0)
    decision = good.decide(state=close, lead_accel_mps2=np.full(10, -3.0), solve=bad)
    assert decision.source == "conservative"
    assert decision.accel_mps2 < -2.0


def test_conservative_law_alone_keeps_the_gap_floor(parts):
    cfg = parts[0]
    model = NmpcConfig()
    state = FollowState(V80, 0.0, float(cfg.gap.desired_gap_m(V80)), 0.0)
    worst = np.inf
    for _ in range(100):  # 20 s: the front vehicle brakes at -3 m/s^2 to 30 km/h
        v_f = state.speed_mps + state.rel_speed_mps
        a_f = -3.0 if v_f > 30 / 3.6 else 0.0
        u = conservative_accel(state=state, lead_accel_mps2=a_f, gap=cfg.gap, limits=cfg.limits)
        v, a, _, d, vr = simulate_plan(model, state, [u], [a_f])
        state = FollowState(float(v[1]), float(a[1]), float(d[1]), float(vr[1]))
        worst = min(worst, state.gap_m - float(cfg.gap.min_gap_m(state.speed_mps)))
    assert worst > 0.0
    assert abs(state.rel_speed_mps) < 0.5


def test_bad_prediction_is_rejected(parts):
    nmpc = make(parts)
    state = FollowState(V80, 0.0, 42.0, 0.0)
    with pytest.raises(ValueError, match="lead_accel_mps2"):
        nmpc.solve(state=state, lead_accel_mps2=np.zeros(5), set_speed_mps=27.8, gear=5)
