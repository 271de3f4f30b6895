"""Economic NMPC of issue 19: the plant-consistent fuel fit, the corridor's safety floor on a
cut-in and a hard brake, a failed solver never giving NaN, and the solver built once."""

import numpy as np
import pytest

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.control.acc_economic import extend_lead_accel
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_scenarios import basic_scenario
from mjdrive.control.acc_sim import AccScenario, LeadEvent, simulate_acc
from mjdrive.control.fuel_model_plant import FIT_TARGET_PCT, PlantFuelModel, fit_plant_fuel
from mjdrive.models.engine_map import RPM_PER_RADPS


def test_fuel_fit_is_within_3_pct_of_the_map_over_the_acc_range(vehicle):
    params, engine_map = vehicle
    fit = fit_plant_fuel(engine_map)
    assert fit.n_points > 2000
    assert fit.mean_abs_error_pct < FIT_TARGET_PCT
    assert abs(fit.total_error_pct) < 1.0
    # light load (the ACC's range): closed throttle to 60 N m at 1200-2500 rpm, bias < 3 %
    model = PlantFuelModel.from_params(params, engine_map)
    w = np.linspace(1200.0, 2500.0, 14) / RPM_PER_RADPS
    w, t = (g.ravel() for g in np.meshgrid(w, np.linspace(-20.0, 60.0, 17)))
    mapped = np.asarray(engine_map.fuel_rate_gps(w, t))
    fitted = np.asarray(model.engine_rate_gps(w, t))
    assert abs(fitted.sum() - mapped.sum()) / mapped.sum() < FIT_TARGET_PCT / 100.0


def test_fuel_model_cuts_fuel_on_overrun_and_keeps_idle_flow(vehicle):
    params, engine_map = vehicle
    model = PlantFuelModel.from_params(params, engine_map)
    assert float(model.rate_gps(np.array([20.0]), np.array([-1.5]), 5)[0]) < 1e-3  # cut-off
    cruise = float(model.rate_gps(np.array([20.0]), np.array([0.0]), 5)[0])
    assert float(model.rate_gps(np.array([20.0]), np.array([0.5]), 5)[0]) > cruise > 0.3
    idle_w = model.driveline.idle_speed_radps
    assert float(model.engine_rate_gps(idle_w, 0.0)) == pytest.approx(1.13 / 3.6, rel=0.05)
    # below lock-up the converter holds the engine at idle or above
    creeping = float(model.rate_gps(np.array([3.0]), np.array([0.0]), 1)[0])
    assert creeping >= 0.9 * 1.13 / 3.6


def _economic(vehicle, **economic):
    params, engine_map = vehicle
    cfg = AccConfig(set_speed_mps=80.0 / 3.6, economic=EconomicConfig(**economic))
    return cfg, Acc(params, cfg, "economic", engine_map=engine_map)


def _check_safe(cfg, trace):
    lead = np.isfinite(trace.gap_m)
    assert np.all(np.isfinite(trace.accel_cmd_mps2))
    assert np.all(trace.gap_m[lead] >= cfg.gap.min_gap_m(trace.speed_mps[lead]))


@pytest.mark.slow
def test_safety_floor_holds_on_a_cut_in_and_a_hard_brake(vehicle):
    _, engine_map = vehicle
    # a slow car cuts in at 30 m (its desired gap 37 m), then brakes at -4 m/s^2 to 40 km/h
    t = np.array([0.0, 8.0, 10.8, 1000.0])
    v = np.array([70.0, 70.0, 40.0, 40.0]) / 3.6
    scenario = AccScenario(
        lead_time_s=t,
        lead_speed_mps=v,
        initial_speed_mps=80.0 / 3.6,
        initial_gap_m=None,
        duration_s=20.0,
        events=(LeadEvent(1.0, 30.0),),
    )
    cfg, acc = _economic(vehicle)
    trace = simulate_acc(acc=acc, scenario=scenario, engine_map=engine_map)
    _check_safe(cfg, trace)
    assert not np.any(trace.fallback)
    assert trace.accel_mps2.min() < -2.5  # it did have to brake hard


@pytest.mark.slow
def test_failed_solver_never_gives_nan_or_a_gap_violation(vehicle):
    _, engine_map = vehicle
    cfg, acc = _economic(vehicle)
    calls = {"n": 0}
    solve = acc.economic._qp.solve

    def failing(**kwargs):  # every third QP raises, every third returns NaN
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            raise RuntimeError("injected failure")
        res = solve(**kwargs)
        if calls["n"] % 3 == 1:
            res.x[:] = np.nan
            return type(res)(res.x, res.lam_a, res.lam_x, res.status, res.iterations, False)
        return res

    acc.economic._qp.solve = failing
    basic = basic_scenario(2, duration_s=25.0)
    trace = simulate_acc(acc=acc, scenario=basic.scenario, engine_map=engine_map)
    _check_safe(cfg, trace)
    fallbacks = [o for o in trace.outputs if o.fallback]
    assert fallbacks and all(o.following in ("shifted", "conservative") for o in fallbacks)


def test_solver_is_built_once_and_warm_started(vehicle, monkeypatch):
    import casadi

    built = []
    conic = casadi.conic
    monkeypatch.setattr(casadi, "conic", lambda *a, **k: built.append(a) or conic(*a, **k))
    _, engine_map = vehicle
    basic = basic_scenario(1, duration_s=4.0)
    cfg, acc = _economic(vehicle)
    assert acc.economic.qp_builds == 1 and len(built) == 1  # built with the controller
    built.clear()
    trace = simulate_acc(acc=acc, scenario=basic.scenario, engine_map=engine_map)
    solved = [o for o in trace.outputs if o.following == "nmpc"]
    assert len(solved) > 5
    assert built == [] and acc.economic.qp_builds == 1  # no solver was set up during the run
    assert all(o.plan.time_s.size == cfg.economic.horizon + 1 for o in solved)


def test_lead_prediction_is_extended_with_a_decay_and_stops_at_standstill():
    cfg = EconomicConfig(horizon=20, lead_accel_decay_s=1.0)
    seq = extend_lead_accel(np.full(20, -1.0), covered=10, lead_speed_mps=1.0, config=cfg)
    assert np.all(seq[:5] == -1.0)  # 1 m/s at -1 m/s^2: stopped after 1 s (5 steps)
    assert np.all(seq[5:] == 0.0)
    seq = extend_lead_accel(np.full(20, 0.5), covered=10, lead_speed_mps=20.0, config=cfg)
    assert np.all(seq[:10] == 0.5) and np.all(np.diff(seq[10:]) < 0) and seq[-1] < 0.1


def test_economic_weights_are_acc_config_keys():
    from mjdrive.scenarios.config import ScenarioError
    from mjdrive.scenarios.stack_acc import ACC_MODES, acc_config

    assert ACC_MODES["acc-economic"] == "economic"
    config = acc_config({"economic": {"weight_jerk": 0.05, "horizon": 40}}, set_speed_mps=20)
    assert config.economic.weight_jerk == 0.05 and config.economic.horizon == 40
    assert config.economic.weight_fuel == EconomicConfig().weight_fuel
    with pytest.raises(ScenarioError, match="acc.config.economic.weigth"):
        acc_config({"economic": {"weigth": 1.0}}, set_speed_mps=20)
    with pytest.raises(ValueError, match="qp_solver"):
        EconomicConfig(qp_solver="ipopt")


def test_condensed_states_match_the_model_rollout(vehicle):
    from mjdrive.control.acc_nmpc import FollowState, simulate_plan

    _, acc = _economic(vehicle)
    econ = acc.economic
    n = econ.config.horizon
    rng = np.random.default_rng(3)
    state = FollowState(21.0, 0.3, 38.0, -0.7)
    inputs, lead = rng.uniform(-2, 1, n), rng.uniform(-1, 1, n)
    for ours, ref in zip(econ._states(state, inputs, lead),
                         simulate_plan(econ.config, state, inputs, lead), strict=True):  # fmt: skip
        np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_prediction_steps_counts_the_covered_grid():
    from mjdrive.control.acc import prediction_steps

    class Prediction:  # the ch. 4 form: absolute times, 2 s at 0.2 s
        time_s = 100.0 + 0.2 * np.arange(11)
        acceleration_mps2 = np.zeros(11)

    assert prediction_steps(Prediction, now_s=100.0, sample_time_s=0.2, default=10) == 11
    assert prediction_steps(None, now_s=100.0, sample_time_s=0.2, default=10) == 10


def test_candidates_solved_together_match_one_by_one(vehicle):
    """Batched gear candidates (one fuel evaluation, shared terms, a solver memory per gear)
    give the plans of separate solves, step after step with their warm starts."""
    from mjdrive.control.acc_nmpc import FollowState

    _, together = _economic(vehicle)
    _, alone = _economic(vehicle)
    n = together.economic.config.horizon
    lead = np.concatenate([np.full(10, -1.0), np.zeros(n - 10)])
    warm_t, warm_a = dict.fromkeys((3, 4, 5)), dict.fromkeys((3, 4, 5))
    for k in range(3):
        state = FollowState(20.0 - 0.2 * k, -0.3, 38.0 - 0.5 * k, -1.0)
        plans = together.economic.solve_candidates(
            state=state, lead_accel_mps2=lead, warm_starts=warm_t
        )
        assert set(plans) == {3, 4, 5}
        for g, plan in plans.items():
            single = alone.economic.solve(
                state=state, lead_accel_mps2=lead, set_speed_mps=25.0, gear=g,
                warm_start=warm_a[g],
            )  # fmt: skip
            assert plan.success and single.success
            np.testing.assert_allclose(plan.inputs_mps2, single.inputs_mps2, atol=1e-9)
            assert plan.cost == pytest.approx(single.cost, rel=1e-9)
            assert plan.solve_cpu_s > 0.0
            warm_t[g], warm_a[g] = plan.warm_start, single.warm_start
    assert together.economic.qp_builds == 1  # one solver, one memory per gear
