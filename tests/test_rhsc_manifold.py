"""The sliding manifold above the thesis's speeds (`RhscConfig.hold_manifold_distance`,
docs/lane-keeping.md §7.5): rho as tuned up to V_s, where the yaw mode's damping falls below
the dynamic rows' threshold; above it rho^(T V / (T_0 V_s)), so that the control error decays
over the same road length, whatever the step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.control.lateral_models import LateralParams, yaw_mode_damping
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import manifold_speed, sliding_values
from mjdrive.models.params import load_vehicle

LAT = LateralParams.from_vehicle(load_vehicle())


def _decay_length_m(qp: RhscQp, speed_mps: float) -> float:
    """Road length over which e falls by 1/e: V tau, tau = -T / ln(rho per step)."""
    qp.set_speed(speed_mps)
    return -qp.step_s * speed_mps / math.log(qp.rho)


def test_manifold_speed_is_where_the_damping_crosses_the_threshold() -> None:
    cfg = RhscConfig()
    v_s = manifold_speed(LAT, cfg)
    assert 30.0 < v_s < 34.0  # 115 km/h on the sedan
    assert yaw_mode_damping(LAT, speed_mps=v_s) < cfg.dynamic_below_yaw_damping
    assert yaw_mode_damping(LAT, speed_mps=v_s - 2e-3) >= cfg.dynamic_below_yaw_damping
    assert manifold_speed(LAT, RhscConfig(dynamic_below_yaw_damping=0.01)) == math.inf


@pytest.mark.parametrize("schedule_step", [False, True])
def test_rho_is_the_thesis_below_and_holds_the_decay_length_above(schedule_step) -> None:
    cfg = RhscConfig(schedule_step=schedule_step)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    v_s = qp.manifold_speed_mps
    for v in (5.0, 20.0, 27.8, v_s):
        qp.set_speed(v)
        assert qp.rho == cfg.rho  # exactly: the thesis's roads unchanged
    at_switch = -cfg.prediction_step_s * v_s / math.log(cfg.rho)  # 22 m on the sedan
    for v in (v_s + 0.5, 40.0, 46.1, 55.6):
        assert _decay_length_m(qp, v) == pytest.approx(at_switch, rel=1e-12)
    # per 0.2 s at 166 km/h 0.66 (tau 0.48 s); per 0.1 s 0.81, the same tau
    assert qp.rho_at(46.1) == pytest.approx(0.8121 if schedule_step else 0.6596, abs=1e-4)
    qp.set_speed(46.1)
    prob = qp.problem(
        x0=np.array([0.3, 0.01, 0.0, 0.0, 0.0, 0.0]),
        speed_mps=46.1,
        curvature_1pm=np.zeros(qp.n_u),
        curvature_end_1pm=np.zeros(qp.n_u),
        bank_accel_mps2=np.zeros(qp.n_u),
        previous_command_rad=0.0,
    )
    assert prob.rho == qp.rho == qp.rho_at(46.1)
    sol = qp.solve(prob)
    assert sol.ok
    np.testing.assert_allclose(sol.sliding, sliding_values(prob, sol.states, prob.rho), atol=1e-9)


def test_off_keeps_rho_at_every_speed() -> None:
    cfg = RhscConfig(hold_manifold_distance=False)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    for v in (20.0, 46.1, 55.6):
        qp.set_speed(v)
        assert qp.rho == cfg.rho


def test_a_non_boolean_flag_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="RhscConfig.hold_manifold_distance must be true or false"):
        RhscConfig(hold_manifold_distance=1)
