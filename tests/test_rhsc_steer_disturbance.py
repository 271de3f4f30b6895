"""RHSC steering disturbance: a measured road-wheel offset from the actuator model (eq. 3.32)
as an input disturbance held over the horizon (docs/lane-keeping.md §7)."""

from dataclasses import replace

import numpy as np
import pytest
from lane_inputs import lane_keeper_inputs

from mjdrive.control.lane_keeping import LaneKeeper
from mjdrive.control.lateral_models import LateralParams
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import predict
from mjdrive.control.rhsc_reference import RhscReference
from mjdrive.models.params import load_vehicle

PARAMS = load_vehicle()
LAT = LateralParams.from_vehicle(PARAMS)


def _problem(qp: RhscQp, disturbance: float):
    qp.set_speed(40.0)  # the dynamic rows (0.1 s x 24 with `schedule_step`)
    n = qp.n_u
    return qp.problem(
        x0=np.array([0.5, 0.01, 0.002, 0.04, 0.005, 0.2]),
        speed_mps=40.0,
        curvature_1pm=np.full(n, 1 / 250.0),
        curvature_end_1pm=np.full(n, 1 / 250.0),
        bank_accel_mps2=np.full(n, -6.0),
        previous_command_rad=0.005,
        steer_disturbance_rad=disturbance,
    )


@pytest.mark.parametrize(("schedule_step", "horizon"), [(False, (0.2, 12)), (True, (0.1, 24))])
def test_qp_with_a_disturbance_matches_ipopt_and_the_recursion(schedule_step, horizon):
    cfg = RhscConfig(schedule_step=schedule_step)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    prob = _problem(qp, -0.02)
    assert (qp.step_s, qp.n_u) == horizon
    ref = RhscReference(cfg, max_angle_rad=0.6, max_rate_radps=1.0, horizon=(qp.step_s, qp.n_u))
    a, b = qp.solve(prob), ref.solve(prob)
    assert a.ok and b.ok
    np.testing.assert_allclose(a.steer_plan_rad, b.steer_plan_rad, atol=2e-5)
    np.testing.assert_allclose(a.states, b.states, atol=1e-4)
    np.testing.assert_allclose(a.states, predict(prob, a.steer_plan_rad), atol=1e-9)
    # a wheel that sits 0.02 rad right of the actuator is met by steering further left
    plain = qp.solve(_problem(qp, 0.0))
    assert a.steer_plan_rad[0] > plain.steer_plan_rad[0] + 0.005


def _keeper_inputs(mismatch_rad: float):
    inputs = lane_keeper_inputs(0.0, ey=0.0, speed_mps=100.0 / 3.6, sideslip_rad=0.0)
    sample = replace(
        inputs["sample"], steering_wheel_angle_rad=mismatch_rad * PARAMS.steering.ratio
    )
    return dict(inputs, sample=sample)


@pytest.mark.parametrize(
    ("enabled", "mismatch", "expected"),
    [
        # the sensor's 0.3 deg hand-wheel bias: ignored
        (True, np.radians(0.3) / PARAMS.steering.ratio, 0.0),
        (True, 0.01, 0.008),  # beyond the 0.002 rad deadband
        (True, -0.01, -0.008),
        (False, 0.01, 0.0),  # off: the actuator model alone (the default)
    ],
)
def test_keeper_uses_the_mismatch_beyond_the_deadband(enabled, mismatch, expected):
    lk = LaneKeeper(PARAMS, RhscConfig(steer_disturbance=enabled, use_design_table=False), True)
    lk.step(**_keeper_inputs(mismatch))
    prob = lk.last_problem
    assert prob.steer_disturbance_rad == pytest.approx(expected, abs=1e-12)
    assert prob.x0[4] == pytest.approx(expected, abs=1e-12)  # the actuator model starts at 0
