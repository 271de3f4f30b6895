"""Forward radar: geometry, field of view, noise, dropouts and target changes (vehicle.radar)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.vehicle.radar import EgoPose, ForwardRadar, RadarConfig, TargetPose
from mjdrive.world.traffic import LaneChange, SpeedTrace, Traffic, TrafficVehicle

EXACT = RadarConfig(
    range_noise_std_m=0.0, range_rate_noise_std_mps=0.0, accel_noise_std_mps2=0.0,
    dropout_probability=0.0,
)  # fmt: skip


def _radar(config: RadarConfig = EXACT, seed: int = 0) -> ForwardRadar:
    return ForwardRadar(rng=np.random.default_rng(seed), config=config)


def test_noise_free_measurement_in_a_rotated_ego_frame() -> None:
    ego = EgoPose(x_m=10.0, y_m=5.0, yaw_rad=math.pi / 2, speed_mps=20.0)  # heading north
    tgt = TargetPose(7, x_m=10.3, y_m=45.0, yaw_rad=math.pi / 2, speed_mps=18.0, accel_mps2=-0.7)
    sample = _radar().measure(time_s=1.0, ego=ego, targets=[tgt])
    f = sample.front
    assert f is not None and sample.front_of_front is None
    assert f.range_m == pytest.approx(40.0 - 2.4)  # to the rear bumper
    assert f.range_rate_mps == pytest.approx(-2.0)
    assert f.acceleration_mps2 == pytest.approx(-0.7)
    assert f.azimuth_rad == pytest.approx(math.atan2(-0.3, 37.6))  # target right of the ego


def test_range_field_of_view_and_lane_gate() -> None:
    ego = EgoPose(x_m=0.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0)
    far = TargetPose(1, x_m=203.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0)
    near_offset = TargetPose(2, x_m=8.0, y_m=1.2, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0)
    next_lane = TargetPose(3, x_m=60.0, y_m=3.5, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0)
    radar = _radar()
    assert radar.measure(time_s=0.0, ego=ego, targets=[far]).front is None  # > 200 m
    # 5.6 m ahead, 1.2 m left: 12 deg, outside the +/-10 deg cone although in the lane
    assert radar.measure(time_s=0.0, ego=ego, targets=[near_offset]).front is None
    moved = TargetPose(2, x_m=30.0, y_m=1.2, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0)
    assert radar.measure(time_s=0.0, ego=ego, targets=[moved]).front is not None
    assert radar.measure(time_s=0.0, ego=ego, targets=[next_lane]).front is None
    # on a left curve the lane gate follows the path: kappa x^2 / 2 = 3.6 m at 60 m
    curve = EgoPose(x_m=0.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0, path_curvature_1pm=0.002)
    assert _radar().measure(time_s=0.0, ego=curve, targets=[next_lane]).front is not None


def test_noise_is_seeded_and_dropouts_blank_without_promoting() -> None:
    cfg = RadarConfig(dropout_probability=0.2)
    ego = EgoPose(x_m=0.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0)
    tgts = [
        TargetPose(1, x_m=30.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0),
        TargetPose(2, x_m=60.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0, accel_mps2=0.0),
    ]
    runs = []
    for _ in range(2):
        radar = _radar(cfg, seed=42)
        runs.append([radar.measure(time_s=0.2 * k, ego=ego, targets=tgts) for k in range(2000)])
    assert runs[0] == runs[1]  # same seed, same samples
    fronts = [s.front for s in runs[0]]
    dropped = sum(f is None for f in fronts) / len(fronts)
    assert dropped == pytest.approx(0.2, abs=0.03)
    present = [f for f in fronts if f is not None]
    assert {f.track_id for f in present} == {1}  # a dropout never promotes the next target
    ranges = np.array([f.range_m for f in present])
    assert np.mean(ranges) == pytest.approx(27.6, abs=0.01)
    assert np.std(ranges) == pytest.approx(cfg.range_noise_std_m, rel=0.1)


def _run_cut(change: LaneChange, cut_id: int, start_offset: float) -> list:
    t = np.arange(0.0, 60.0, 0.1)
    trace = SpeedTrace.from_arrays(time_s=t, speed_mps=np.full(t.shape, 20.0))
    ahead = TrafficVehicle(1, s_m=90.0, trace=trace)
    cutter = TrafficVehicle(cut_id, s_m=50.0, t_m=start_offset, trace=trace, lane_changes=(change,))
    ego = TrafficVehicle(9, s_m=0.0, trace=trace)
    traffic = Traffic([ahead, cutter, ego])
    radar = _radar(RadarConfig(mount_offset_m=2.4))
    out = []
    for _ in range(int(10.0 / 0.2)):
        targets = [
            TargetPose(v.vehicle_id, v.s_m, v.t_m, v.state().heading_rad, v.speed_mps, 0.0)
            for v in (ahead, cutter)
        ]
        pose = EgoPose(x_m=ego.s_m, y_m=ego.t_m, yaw_rad=0.0, speed_mps=ego.speed_mps)
        out.append(radar.measure(time_s=traffic.time_s, ego=pose, targets=targets))
        for _ in range(4):
            traffic.step(0.05)
    return out


def test_cut_in_switches_front_and_pushes_old_front_to_front_of_front() -> None:
    samples = _run_cut(LaneChange(2.0, 3.0, 0.0), cut_id=2, start_offset=3.5)
    before, after = samples[0], samples[-1]
    assert before.front_of_front is None
    assert after.front.track_id != before.front.track_id
    assert after.front_of_front.track_id == before.front.track_id
    assert after.front.range_m == pytest.approx(50.0 - 4.8, abs=0.5)


def test_cut_out_reveals_the_vehicle_ahead() -> None:
    samples = _run_cut(LaneChange(2.0, 3.0, 3.5), cut_id=2, start_offset=0.0)
    before, after = samples[0], samples[-1]
    assert before.front_of_front is not None
    assert after.front.track_id == before.front_of_front.track_id  # same tracked target
    assert after.front_of_front is None
    assert after.front.range_m == pytest.approx(90.0 - 4.8, abs=0.5)


def test_radar_validation() -> None:
    with pytest.raises(ValueError, match="dropout_probability"):
        RadarConfig(dropout_probability=1.0)
    with pytest.raises(TypeError, match="Generator"):
        ForwardRadar(rng=np.random.RandomState(0))  # type: ignore[arg-type]
