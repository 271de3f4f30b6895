"""Front-vehicle prediction Steps A-D (eq. 4.49), the baselines, and the offline evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.estimation.car_following import CarFollowingParams, desired_acceleration_scalar
from mjdrive.estimation.lead_prediction import (
    PredictionConfig,
    predict_all,
    predict_car_following,
    predict_constant_acceleration,
    predict_constant_speed,
)
from mjdrive.estimation.lead_ukf_config import LeadEstimate
from mjdrive.scenarios.studies.lead_offline import evaluate_prediction
from mjdrive.world.car_following_laws import ConstantTimeGapAcc, IdmLaw, ThesisDriverLaw
from mjdrive.world.traffic import SpeedTrace, Traffic, TrafficVehicle

P = CarFollowingParams()
CFG = PredictionConfig()


def _estimate(*, v, a, gap, v_rel, a_ff, af=(1.0, 1.0), pending=None, ff=True) -> LeadEstimate:
    x = np.array([v, a, gap, v_rel, a_ff, 0.0, 0.0, af[0], af[1]])
    if pending is None:
        cmd = desired_acceleration_scalar(
            P, speed_mps=v, gap_m=gap, relative_speed_mps=v_rel, lead_accel_mps2=a_ff,
            af_dis=af[0], af_vel=af[1],
        )  # fmt: skip
        pending = np.full(3, cmd)
    return LeadEstimate(
        time_s=5.0, front_track_id=1, has_front_of_front=ff, state=x,
        covariance=np.eye(9), pending_commands_mps2=np.asarray(pending), reinitialised=False,
    )  # fmt: skip


def test_baselines_follow_eq_4_1_and_4_2_and_never_reverse() -> None:
    est = _estimate(v=3.0, a=-2.0, gap=20.0, v_rel=1.0, a_ff=0.0)
    cs = predict_constant_speed(est, config=CFG)
    ca = predict_constant_acceleration(est, config=CFG)
    assert cs.time_s[0] == 5.0 and len(cs.time_s) == 11 and np.all(cs.speed_mps == 3.0)
    assert ca.speed_at(1.0) == pytest.approx(1.0)
    assert ca.speed_at(2.0) == 0.0 and ca.accel_mps2[-1] == 0.0  # stopped at 1.5 s, holds
    assert ca.gap_m[-1] == pytest.approx(20.0 + 4.0 * 2.0 - 2.25)


def test_car_following_keeps_an_equilibrium() -> None:
    v = 20.0
    est = _estimate(v=v, a=0.0, gap=P.standstill_gap_m + P.time_headway_s * v, v_rel=0.0, a_ff=0.0)
    pred = predict_car_following(est, params=P, config=CFG)
    np.testing.assert_allclose(pred.speed_mps, v, atol=1e-9)
    np.testing.assert_allclose(pred.gap_m, pred.gap_m[0], atol=1e-9)


def test_without_vehicle_ahead_of_front_it_is_constant_acceleration() -> None:
    est = _estimate(v=15.0, a=0.5, gap=0.0, v_rel=0.0, a_ff=0.0, ff=False)
    cfm = predict_car_following(est, params=P, config=CFG)
    ca = predict_constant_acceleration(est, config=CFG)
    np.testing.assert_allclose(cfm.speed_mps, ca.speed_mps)
    assert cfm.method == "car_following" and np.all(np.isnan(cfm.gap_m))


def test_braking_leader_delay_and_jerk_limit() -> None:
    v = 20.0
    gap = P.standstill_gap_m + P.time_headway_s * v
    est = _estimate(v=v, a=0.0, gap=gap, v_rel=0.0, a_ff=-3.0, pending=np.zeros(3))
    pred = predict_car_following(est, params=P, config=CFG)
    assert np.all(pred.accel_mps2[:3] == pytest.approx(0.0, abs=1e-12))  # 0.4 s delay
    assert pred.accel_mps2[-1] < -0.5  # then it reacts to the closing leader
    jerk = np.diff(pred.accel_mps2) / CFG.dt_s
    assert np.min(jerk) >= -CFG.jerk_max_mps3 - 1e-9
    ca = predict_constant_acceleration(est, config=CFG)
    assert pred.speed_at(2.0) < ca.speed_at(2.0)  # CA misses the coming deceleration


def test_prediction_matches_the_true_driver_when_its_model_is_right() -> None:
    """Step A is exact for a leader at constant deceleration; with the true factors and the
    driver's committed commands, the prediction reproduces the simulated front vehicle."""
    dt, afs = 0.05, (1.3, 0.8)
    t = np.arange(0.0, 40.0, 0.1)
    v_ff = np.where(t < 20.0, 20.0, np.maximum(20.0 - 1.0 * (t - 20.0), 0.0))
    lead = TrafficVehicle(1, s_m=35.0, trace=SpeedTrace.from_arrays(time_s=t, speed_mps=v_ff))
    front = TrafficVehicle(
        2, s_m=0.0, speed_mps=20.0, law=ThesisDriverLaw(af_dis=afs[0], af_vel=afs[1])
    )
    traffic = Traffic([lead, front])
    log = []
    for _ in range(int(30.0 / dt)):
        log.append((traffic.time_s, front.speed_mps, front.accel_mps2, lead.s_m - front.s_m - 4.8,
                    lead.speed_mps, lead.accel_mps2))  # fmt: skip
        traffic.step(dt)
    log = np.array(log)

    def at(time: float) -> np.ndarray:
        return log[int(round(time / dt))]

    t0 = 22.0  # mid-deceleration of the leader
    _, v, a, gap, vff, aff = at(t0)
    pending = [
        desired_acceleration_scalar(
            P, speed_mps=s[1], gap_m=s[3], relative_speed_mps=s[4] - s[1], lead_accel_mps2=s[5],
            af_dis=afs[0], af_vel=afs[1],
        )
        for s in (at(t0 - 0.4), at(t0 - 0.2), at(t0))
    ]  # fmt: skip
    est = _estimate(v=v, a=a, gap=gap, v_rel=vff - v, a_ff=aff, af=afs, pending=pending)
    pred = predict_car_following(est, params=P, config=CFG)
    truth = np.array([at(t0 + h)[1] for h in CFG.dt_s * np.arange(11)])
    assert np.max(np.abs(pred.speed_mps - truth)) < 0.03
    ca = predict_constant_acceleration(est, config=CFG)
    assert np.max(np.abs(ca.speed_mps - truth)) > 5.0 * np.max(np.abs(pred.speed_mps - truth))
    assert set(predict_all(est, params=P, config=CFG)) == {
        "car_following", "constant_acceleration", "constant_speed",
    }  # fmt: skip


def _weaving(duration: float) -> SpeedTrace:
    t = np.arange(0.0, duration + 5.0, 0.1)
    v = 12.0 + 4.0 * np.sin(2 * np.pi * t / 30.0) + 1.5 * np.sin(2 * np.pi * t / 11.0)
    return SpeedTrace.from_arrays(time_s=t, speed_mps=v)


@pytest.mark.slow
def test_offline_evaluation_scores_every_method_and_horizon() -> None:
    law = ThesisDriverLaw(af_dis=1.2, af_vel=0.8)
    report = evaluate_prediction(
        lead_trace=_weaving(150.0), front_law=law, ego_law=ConstantTimeGapAcc(),
        duration_s=150.0, seed=5,
    )  # fmt: skip
    m = report.metrics()
    for key in ("pred_err_2s_cfm_mps", "pred_err_2s_const_accel_mps", "pred_err_2s_reduction_pct",
                "af_dis_est", "af_dis_true", "af_vel_est", "af_vel_true"):  # fmt: skip
        assert np.isfinite(m[key]), key
    assert m["af_dis_true"] == 1.2 and m["af_vel_true"] == 0.8
    assert len(report.errors) == 12 and all(e.count > 600 for e in report.errors)
    # errors grow with the horizon, and the right model beats constant acceleration at 2 s
    cfm = [report.error("car_following", h).mean_abs_mps for h in (0.5, 1.0, 1.5, 2.0)]
    assert cfm[-1] > cfm[0]
    assert m["pred_err_2s_cfm_mps"] < m["pred_err_2s_const_accel_mps"]
    idm = evaluate_prediction(
        lead_trace=_weaving(60.0), front_law=IdmLaw(), ego_law=ConstantTimeGapAcc(),
        duration_s=60.0, seed=5,
    )  # fmt: skip
    assert np.isnan(idm.af_dis_true) and np.isfinite(idm.metrics()["pred_err_2s_cfm_mps"])
