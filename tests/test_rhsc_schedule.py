"""The RHSC's prediction step scheduled with its prediction model (docs/lane-keeping.md §7.4):
the thesis's 0.2 s x 12 where the steady state runs, 0.1 s x 24 where the dynamic rows run,
switched at the yaw mode's damping threshold with hysteresis, one cached OSQP solver per size."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from lane_inputs import lane_keeper_inputs

from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_models import LateralParams, yaw_mode_damping, yaw_mode_frequency
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_reference import RhscReference
from mjdrive.models.params import load_vehicle
from mjdrive.scenarios.trace import Trace

PARAMS = load_vehicle()
LAT = LateralParams.from_vehicle(PARAMS)
SCHEDULED = RhscConfig(schedule_step=True)  # off by default (docs/lane-keeping.md §7.4)


def _speed_at_damping(zeta: float) -> float:
    """The speed where the yaw mode's damping ratio is zeta (it falls monotonically)."""
    lo, hi = 10.0, 60.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if yaw_mode_damping(LAT, speed_mps=mid) > zeta else (lo, mid)
    return 0.5 * (lo + hi)


def _solve(qp: RhscQp, speed: float, seed: int = 0):
    qp.set_speed(speed)
    n = qp.n_u
    rng = np.random.default_rng(seed)
    prob = qp.problem(
        x0=np.array([0.3, 0.01, 0.002, 0.02, 0.004, 0.1]),
        speed_mps=speed,
        curvature_1pm=np.full(n, 1 / 300.0),
        curvature_end_1pm=np.full(n, 1 / 300.0),
        bank_accel_mps2=rng.normal(0.0, 0.3, n),
        previous_command_rad=0.003,
    )
    return prob, qp.solve(prob)


def test_yaw_mode_frequency_is_that_of_the_dynamic_rows():
    from mjdrive.control.lane_error_model import error_model

    for v in (10.0, 27.8, 46.0):
        a = error_model(LAT, speed_mps=v, dynamic=True).a[2:4, 2:4]
        assert yaw_mode_frequency(LAT, speed_mps=v) == pytest.approx(
            math.sqrt(np.linalg.det(a)), rel=1e-12
        )
    with pytest.raises(ValueError, match="speed_mps"):
        yaw_mode_frequency(LAT, speed_mps=0.0)


def test_horizon_resolves_the_yaw_mode_and_keeps_the_horizon_time():
    cfg = SCHEDULED
    assert cfg.horizon(dynamic=False, yaw_frequency_radps=6.9) == (0.2, 12)
    # 166 km/h: omega_n = 6.9 rad/s, 0.7 / 6.9 = 0.101 s -> one 0.1 s control period
    step, n = cfg.horizon(dynamic=True, yaw_frequency_radps=yaw_mode_frequency(LAT, speed_mps=46.0))
    assert (step, n) == (0.1, 24) and step * yaw_mode_frequency(LAT, speed_mps=46.0) <= 0.7
    # a slower yaw mode allows a longer step: omega_n T <= 0.7, a multiple of 0.1 s, <= 0.2 s
    assert cfg.horizon(dynamic=True, yaw_frequency_radps=4.0) == (0.1, 24)
    assert cfg.horizon(dynamic=True, yaw_frequency_radps=3.4) == (0.2, 12)
    assert cfg.horizon(dynamic=True, yaw_frequency_radps=30.0) == (0.1, 24)  # >= one period
    assert cfg.horizon(dynamic=True, yaw_frequency_radps=0.0) == (0.2, 12)  # no yaw mode
    assert not RhscConfig().schedule_step  # the default: the thesis's step at every speed
    assert RhscConfig().horizon(dynamic=True, yaw_frequency_radps=6.9) == (0.2, 12)
    fine = RhscConfig(schedule_step=True, control_period_s=0.05)
    assert fine.horizon(dynamic=True, yaw_frequency_radps=6.9) == (0.1, 24)
    assert fine.horizon(dynamic=True, yaw_frequency_radps=9.0) == (0.05, 48)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"yaw_mode_step_rad": 0.0}, "yaw_mode_step_rad"),
        ({"yaw_mode_step_rad": "0.7"}, "yaw_mode_step_rad"),
        ({"schedule_hysteresis": -0.01}, "schedule_hysteresis"),
        ({"schedule_step": "yes"}, "schedule_step"),
        ({"horizon_steps": 12.0}, "horizon_steps"),
    ],
)
def test_schedule_configuration_errors_name_the_key(changes, key):
    with pytest.raises(ValueError, match=f"RhscConfig.{key} must"):
        RhscConfig(**changes)


def test_schedule_switches_at_the_damping_threshold_with_hysteresis():
    cfg = SCHEDULED
    v_on = _speed_at_damping(cfg.dynamic_below_yaw_damping)  # ~31.9 m/s
    v_off = _speed_at_damping(cfg.dynamic_below_yaw_damping + cfg.schedule_hysteresis)
    assert 29.0 < v_off < v_on - 1.0 < 31.5
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    steps = []
    for v in (27.8, v_on - 0.3, v_on + 0.3, v_on - 0.3, v_off + 0.3, v_off - 0.3, v_on - 0.3):
        qp.set_speed(v)
        steps.append((qp.dynamic, qp.step_s, qp.n_u))
    thesis, fine = (False, 0.2, 12), (True, 0.1, 24)
    # up at zeta < 0.7; held inside the band on the way down; back at zeta > 0.72 only
    assert steps == [thesis, thesis, fine, fine, fine, thesis, thesis]


def test_solver_objects_are_cached_per_horizon_size():
    qp = RhscQp(LAT, SCHEDULED, max_angle_rad=0.6, max_rate_radps=1.0)
    _, coarse_sol = _solve(qp, 27.8)
    coarse_solver = qp._solver
    prob, sol = _solve(qp, 46.0)
    fine_solver = qp._solver
    assert fine_solver is not coarse_solver and qp.builds == 2
    assert sol.ok and sol.steer_plan_rad.size == 24 and sol.states.shape == (25, 6)
    assert prob.model.dt_s == 0.1
    for _ in range(3):  # back and forth: no rebuild, the same two solver objects
        _, a = _solve(qp, 27.8)
        assert qp._solver is coarse_solver and a.ok and a.steer_plan_rad.size == 12
        pb, b = _solve(qp, 46.0)
        assert qp._solver is fine_solver and b.ok
    assert qp.builds == 2
    # after the switches the cached solver still solves its QP: the IPOPT reference's plan to
    # OSQP's accuracy on this QP (eps 1e-6: ~2.5e-4 rad, as at 0.2 s x 12)
    ref = RhscReference(SCHEDULED, max_angle_rad=0.6, max_rate_radps=1.0, horizon=(0.1, 24))
    r = ref.solve(pb)
    assert r.ok
    np.testing.assert_allclose(b.steer_plan_rad, r.steer_plan_rad, atol=5e-4)


def test_warm_start_is_the_plan_resampled_across_a_switch():
    qp = RhscQp(LAT, SCHEDULED, max_angle_rad=0.6, max_rate_radps=1.0)
    _, coarse = _solve(qp, 27.8)
    qp.set_speed(46.0)
    # each 0.2 s command covers two 0.1 s steps; the slacks start at zero
    np.testing.assert_array_equal(qp._prev_z[:24], np.repeat(coarse.steer_plan_rad, 2))
    np.testing.assert_array_equal(qp._prev_z[24:], 0.0)
    _, fine = _solve(qp, 46.0)
    qp.set_speed(27.8)
    np.testing.assert_array_equal(qp._prev_z[:12], fine.steer_plan_rad[::2])


def test_thesis_speed_plan_is_that_of_the_unscheduled_rhsc():
    """At <= 100 km/h the schedule changes nothing: the same plan to the last bit as with the
    schedule off (the thesis's 0.2 s x 12 and its steady-state model)."""
    a = RhscQp(LAT, SCHEDULED, max_angle_rad=0.6, max_rate_radps=1.0)
    b = RhscQp(LAT, RhscConfig(), max_angle_rad=0.6, max_rate_radps=1.0)
    for seed, speed in enumerate((15.0, 27.8, 27.8, 22.0)):
        pa, sa = _solve(a, speed, seed)
        pb, sb = _solve(b, speed, seed)
        assert (a.step_s, a.n_u, a.dynamic) == (0.2, 12, False)
        np.testing.assert_array_equal(sa.steer_plan_rad, sb.steer_plan_rad)
        np.testing.assert_array_equal(sa.states, sb.states)
    assert a.builds == 1


def test_keeper_horizon_follows_the_schedule():
    cfg = RhscConfig(use_design_table=False, lane_filter=False, schedule_step=True)
    keeper = LaneKeeper(PARAMS, cfg)
    slow = keeper.step(**lane_keeper_inputs(0.0, ey=0.2, speed_mps=27.8, sideslip_rad=0.0))
    assert slow.steer_plan_rad.size == 12 and slow.predicted_x_m.size == 13
    np.testing.assert_allclose(np.diff(slow.predicted_x_m), 27.8 * 0.2)
    inputs = lane_keeper_inputs(0.1, ey=0.2, speed_mps=46.0, sideslip_rad=0.0)
    inputs["sample"] = dataclasses.replace(inputs["sample"], roll_rate_radps=0.3)
    inputs["bank_estimate_rad"] = -0.5
    fast = keeper.step(**inputs)
    assert not fast.fallback and fast.steer_plan_rad.size == 24
    assert fast.predicted_x_m.size == 25 and fast.bank_horizon_rad.size == 24
    np.testing.assert_allclose(np.diff(fast.predicted_x_m), 46.0 * 0.1)
    # the bank-rate hold at the middles of the 0.1 s steps (2.4 s)
    np.testing.assert_allclose(fast.bank_horizon_rad, -0.5 + 0.3 * 0.1 * (np.arange(24) + 0.5))


def test_fallback_plan_is_resampled_onto_the_new_grid():
    cfg = RhscConfig(use_design_table=False, lane_filter=False, schedule_step=True)
    keeper = LaneKeeper(PARAMS, cfg)
    keeper.step(**lane_keeper_inputs(0.0, ey=0.2, speed_mps=27.8, sideslip_rad=0.0))
    coarse = keeper._plan.copy()
    keeper.qp.solve = lambda prob: dataclasses.replace(  # every solve fails from here on
        RhscQp.solve(keeper.qp, prob), ok=False, status="forced failure"
    )
    out = keeper.step(**lane_keeper_inputs(0.1, ey=0.2, speed_mps=46.0, sideslip_rad=0.0))
    assert out.fallback and out.steer_plan_rad.size == 24
    # 0.1 s after the coarse plan: step j is the command planned for 0.1 + 0.1 j s
    expected = coarse[np.minimum((1 + np.arange(24)) // 2, 11)]
    np.testing.assert_allclose(out.steer_plan_rad[1:], expected[1:])
    assert out.predicted_y_m.size == 25 and np.isfinite(out.predicted_y_m).all()


def test_gradual_wheel_deflection_is_a_disturbance_not_a_resync():
    """With `steer_disturbance`, a wheel-angle mismatch that builds up past `steer_resync_rad`
    (the gyroscopic deflection on a bank ramp) stays the disturbance d; a jump resyncs the
    actuator model to the measured wheel. Without it, any mismatch beyond the bound resyncs."""

    def run(cfg, mismatches):
        """(d of the last solve, whether it resynced the model to the measured wheel)."""
        keeper = LaneKeeper(PARAMS, cfg)
        for k, m in enumerate(mismatches):
            kw = lane_keeper_inputs(0.1 * k, ey=0.0, speed_mps=27.8, sideslip_rad=0.0)
            wheel = keeper._delta_hat + m  # the model stays near 0 here: mismatch ~ m
            kw["sample"] = dataclasses.replace(
                kw["sample"], steering_wheel_angle_rad=wheel * PARAMS.steering.ratio
            )
            keeper.step(**kw)
        return keeper.last_problem.steer_disturbance_rad, keeper._delta_hat == wheel

    cfg = RhscConfig(use_design_table=False, lane_filter=False)
    ramp = list(np.linspace(0.0, 0.03, 16))  # 2 mrad per solve, to 1.5 x the resync bound
    d, resynced = run(cfg, ramp)
    assert d > 0.02 and not resynced  # absorbed as d (beyond the 0.002 rad deadband)
    assert run(cfg, [0.0, 0.0, 0.03]) == (0.0, True)  # a jump: resynced, no disturbance
    plain = dataclasses.replace(cfg, steer_disturbance=False)
    assert not run(plain, ramp[:11])[1]  # up to 0.02 rad: no resync
    assert run(plain, ramp) == (0.0, True)  # beyond it: resynced, however it arrived


def test_trace_pads_a_vector_whose_length_changes():
    trace = Trace()
    for i, n in enumerate((3, 3, 5)):
        trace.begin_row(0.1 * i)
        trace.vector("path", np.arange(n, dtype=float))
    trace.finish()
    _, paths = trace.vectors("path")
    np.testing.assert_array_equal(paths[2], np.arange(5.0))
    np.testing.assert_array_equal(paths[0], [0.0, 1.0, 2.0, np.nan, np.nan])


def test_cli_names_a_bad_schedule_key_and_writes_nothing(capsys, tmp_path):
    from mjdrive.scenarios.cli import EXIT_BAD_INPUT, main

    out = tmp_path / "run"
    argv = ["run", "lk-road", "--duration", "1", "--no-rerun", "--out", str(out)]
    assert main([*argv, "--set", "lane_keeper.rhsc.yaw_mode_step_rad=-1"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "'lane_keeper.rhsc': RhscConfig.yaw_mode_step_rad must be > 0" in err
    assert "Traceback" not in err and not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("schedule_step", [False, True])
def test_speedway_lap_keeps_the_lane(schedule_step):
    """Issue 20's last point: one lap of `xodr-speedway` (166 km/h, dual UKF + RHSC; seed 20,
    the contact case's run) within 1.0 m of the lane centre, the lateral filter never
    restarted; by default (0.2 s x 12, the resync rule, the manifold's decay length held above
    115 km/h: 0.83 m) and with the scheduled step (0.1 s x 24)."""
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.outputs import run_metrics
    from mjdrive.scenarios.runner import ScenarioRun

    flag = f"lane_keeper.rhsc.schedule_step={str(schedule_step).lower()}"
    run = ScenarioRun(resolve_scenario("xodr-speedway", [flag]))
    metrics = run_metrics(run.run())
    qp = run.lateral._keeper.qp
    assert (qp.step_s, qp.n_u, qp.dynamic) == ((0.1, 24) if schedule_step else (0.2, 12)) + (True,)
    assert metrics["offset_max_abs_m"] <= 1.0
    assert run.estimator.reinitialisations == 0
