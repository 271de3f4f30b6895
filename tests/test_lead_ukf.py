"""Nine-state front-vehicle UKF (eq. 4.22-4.48): it recovers the aggressivity factors it was
given on a known case, tracks the states and re-initialises on a new front vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.scenarios.studies.lead_offline import simulate_platoon
from mjdrive.vehicle.bus import RadarSample, RadarTrack
from mjdrive.world.car_following_laws import ConstantTimeGapAcc, ThesisDriverLaw
from mjdrive.world.traffic import SpeedTrace


def _weaving_lead(duration_s: float) -> SpeedTrace:
    t = np.arange(0.0, duration_s + 5.0, 0.1)
    v = 15.0 + 4.0 * np.sin(2 * np.pi * t / 40.0) + 2.0 * np.sin(2 * np.pi * t / 13.0)
    return SpeedTrace.from_arrays(time_s=t, speed_mps=v)


def _run(af_dis: float, af_vel: float, duration_s: float = 400.0, seed: int = 3):
    run = simulate_platoon(
        lead_trace=_weaving_lead(duration_s),
        front_law=ThesisDriverLaw(af_dis=af_dis, af_vel=af_vel),
        ego_law=ConstantTimeGapAcc(),
        duration_s=duration_s,
        rng=np.random.default_rng(seed),
    )
    ukf = LeadUkf()
    estimates = [
        ukf.step(s, ego_speed_mps=float(v))
        for s, v in zip(run.samples, run.ego_speed_measured_mps, strict=True)
    ]
    return run, estimates


@pytest.mark.slow
@pytest.mark.parametrize(("af_dis", "af_vel"), [(1.4, 0.7), (0.7, 1.3)])
def test_recovers_the_true_aggressivity_factors(af_dis: float, af_vel: float) -> None:
    run, estimates = _run(af_dis, af_vel)
    late = [e for e in estimates if e is not None and e.time_s > 200.0]
    assert np.mean([e.af_dis for e in late]) == pytest.approx(af_dis, rel=0.08)
    assert np.mean([e.af_vel for e in late]) == pytest.approx(af_vel, rel=0.08)
    # the measured states are tracked (Fig. 4.9)
    truth_v = np.interp([e.time_s for e in late], run.time_s, run.speed_mps["f"])
    truth_gap = np.interp([e.time_s for e in late], run.time_s, run.gap_f_m)
    assert np.sqrt(np.mean((np.array([e.speed_mps for e in late]) - truth_v) ** 2)) < 0.1
    assert np.sqrt(np.mean((np.array([e.gap_m for e in late]) - truth_gap) ** 2)) < 0.2
    assert np.all(np.linalg.eigvalsh(late[-1].covariance) > 0.0)


def _sample(t: float, front_id: int, ff: bool = True) -> RadarSample:
    front = RadarTrack(front_id, 30.0, -0.5, 0.0, 0.0)
    return RadarSample(
        time_s=t, front=front, front_of_front=RadarTrack(50, 62.0, 0.3, 0.0, 0.0) if ff else None
    )


def test_reinitialises_on_a_new_front_vehicle_and_loses_a_vanished_one() -> None:
    ukf = LeadUkf()
    for k in range(100):
        first = ukf.step(_sample(0.2 * k, front_id=1), ego_speed_mps=20.0)
    assert first.front_track_id == 1 and not first.reinitialised
    assert first.af_dis != pytest.approx(1.0, abs=1e-6)  # it has moved
    cut = ukf.step(_sample(20.0, front_id=2), ego_speed_mps=20.0)
    assert cut.reinitialised and cut.front_track_id == 2
    assert (cut.af_dis, cut.af_vel) == (1.0, 1.0)
    assert cut.speed_mps == pytest.approx(19.5) and cut.gap_m == pytest.approx(32.0 - 4.8)
    gone = [ukf.step(RadarSample(time_s=20.2 + 0.2 * k), ego_speed_mps=20.0) for k in range(8)]
    assert gone[0] is not None and gone[-1] is None  # coasts, then drops the track after 1 s


def test_without_vehicle_ahead_of_front_the_factors_are_frozen() -> None:
    ukf = LeadUkf()
    for k in range(50):
        est = ukf.step(_sample(0.2 * k, front_id=1), ego_speed_mps=20.0)
    for k in range(50, 60):  # the filter coasts the lost vehicle for 1 s, then drops it
        est = ukf.step(_sample(0.2 * k, front_id=1, ff=False), ego_speed_mps=20.0)
    assert not est.has_front_of_front
    frozen = (est.af_dis, est.af_vel)
    for k in range(60, 100):
        est = ukf.step(_sample(0.2 * k, front_id=1, ff=False), ego_speed_mps=20.0)
    assert est.speed_mps == pytest.approx(19.5, abs=0.02)
    assert (est.af_dis, est.af_vel) == pytest.approx(frozen, abs=1e-6)


def test_acts_only_every_dt_and_validates_config() -> None:
    ukf = LeadUkf()
    a = ukf.step(_sample(0.0, 1), ego_speed_mps=20.0)
    assert ukf.step(_sample(0.05, 1), ego_speed_mps=20.0) is a
    with pytest.raises(ValueError, match="process_std"):
        LeadUkfConfig(process_std=(0.1,) * 8)


def test_cut_in_through_the_radar_reinitialises_the_filter() -> None:
    from mjdrive.vehicle.radar import EgoPose, ForwardRadar, RadarConfig, TargetPose
    from mjdrive.world.traffic import LaneChange, Traffic, TrafficVehicle

    lead = _weaving_lead(60.0)
    ff = TrafficVehicle(1, s_m=80.0, trace=lead)
    front = TrafficVehicle(2, s_m=40.0, speed_mps=lead.speed_at(0.0), law=ThesisDriverLaw())
    cutter = TrafficVehicle(  # drives in the next lane, then follows the front car
        3, s_m=20.0, t_m=3.5, speed_mps=lead.speed_at(0.0), law=ThesisDriverLaw(af_dis=1.2),
        lane_changes=(LaneChange(start_time_s=30.0, duration_s=3.0, target_offset_m=0.0),),
    )  # fmt: skip
    next_lane = TrafficVehicle(5, s_m=60.0, t_m=3.5, trace=lead)
    ego = TrafficVehicle(4, s_m=0.0, speed_mps=lead.speed_at(0.0), law=ConstantTimeGapAcc())
    traffic = Traffic([ff, front, cutter, ego, next_lane])
    radar = ForwardRadar(rng=np.random.default_rng(0), config=RadarConfig(mount_offset_m=2.4))
    ukf, estimates, truth = LeadUkf(), [], []
    for k in range(int(50.0 / 0.05)):
        if k % 4 == 0:
            targets = [
                TargetPose(
                    v.vehicle_id, v.s_m, v.t_m, v.state().heading_rad, v.speed_mps, v.accel_mps2
                )  # fmt: skip
                for v in (ff, front, cutter)
            ]
            pose = EgoPose(x_m=ego.s_m, y_m=0.0, yaw_rad=0.0, speed_mps=ego.speed_mps)
            sample = radar.measure(time_s=traffic.time_s, ego=pose, targets=targets)
            estimates.append(ukf.step(sample, ego_speed_mps=ego.speed_mps))
            truth = (cutter.speed_mps, front.s_m - cutter.s_m - 4.8)
        traffic.step(0.05)
    resets = [e.time_s for e in estimates if e is not None and e.reinitialised]
    assert resets[0] == 0.0 and len(resets) == 2 and 30.0 < resets[1] < 33.5
    final = estimates[-1]
    assert final.front_track_id != estimates[0].front_track_id
    # the new front (the cutter) is tracked, and the old front is now its front-of-front
    assert final.speed_mps == pytest.approx(truth[0], abs=0.3)
    assert final.has_front_of_front and final.gap_m == pytest.approx(truth[1], abs=0.5)


def test_new_vehicle_ahead_during_a_front_dropout_waits_for_the_front() -> None:
    """A new front-of-front track while the front track drops out must not crash the filter;
    the ff states start once both are measured."""
    from mjdrive.estimation.lead_ukf import LeadUkf
    from mjdrive.vehicle.bus import RadarSample, RadarTrack

    ukf = LeadUkf()
    front = RadarTrack(
        track_id=1, range_m=40.0, range_rate_mps=0.0, acceleration_mps2=0.0, azimuth_rad=0.0
    )
    ahead = RadarTrack(
        track_id=2, range_m=80.0, range_rate_mps=0.0, acceleration_mps2=0.0, azimuth_rad=0.0
    )
    assert ukf.step(RadarSample(0.0, front, None), ego_speed_mps=20.0) is not None
    dropout = ukf.step(RadarSample(0.2, None, ahead), ego_speed_mps=20.0)
    assert dropout is not None and not dropout.has_front_of_front
    both = ukf.step(RadarSample(0.4, front, ahead), ego_speed_mps=20.0)
    assert both.has_front_of_front
    assert np.isfinite(both.state).all()
