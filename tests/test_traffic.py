"""Kinematic traffic: speed traces, car-following vehicles, lane changes (world.traffic)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.world.car_following_laws import IdmLaw, ThesisDriverLaw
from mjdrive.world.traffic import (
    LaneChange,
    SpeedTrace,
    TraceError,
    Traffic,
    TrafficVehicle,
    load_speed_trace,
)

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.mark.slow
def test_loads_the_measured_platoon_and_a_drive_cycle() -> None:
    fhwa = load_speed_trace(DATA / "traffic" / "fhwa_acc_platoon_10hz.csv")
    assert fhwa.time_s[0] == pytest.approx(1.0) and fhwa.duration_s > 1900.0
    assert fhwa.speed_mps.min() >= 0.0 and fhwa.speed_mps.max() < 40.0
    udds = load_speed_trace(DATA / "cycles" / "udds.csv")
    assert udds.duration_s == pytest.approx(1369.0, abs=1.0)
    # integrated distance of UDDS (12.0 km, README), smoothing keeps the mean speed
    assert np.trapezoid(udds.speed_mps, udds.time_s) == pytest.approx(11990.0, rel=0.01)
    last = load_speed_trace(
        DATA / "traffic" / "fhwa_acc_platoon_10hz.csv", speed_column="Speed5", smoothing_s=0.0
    )
    assert last.speed_mps.shape == fhwa.speed_mps.shape


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,foo\n0,1\n1,2\n", "no speed column"),
        ("time,speed\n0,1\n1,abc\n", r"column 'speed' must be a number"),
        ("time,speed\n0,1\n0,2\n", r"column 'time' \(time, s\) must strictly increase"),
        ("time,speed\n0,1\n1,-2\n", r"column 'speed' \(speed, m/s\) must be finite and >= 0"),
        ("time,speed\n0,1\n", "at least two data rows"),
    ],
)
def test_trace_errors_name_file_and_column(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "lead.csv"
    path.write_text(text)
    with pytest.raises(TraceError, match=match) as info:
        load_speed_trace(path)
    assert str(path) in str(info.value)


def test_missing_trace_file_and_unknown_requested_column(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match="not found"):
        load_speed_trace(tmp_path / "nope.csv")
    path = tmp_path / "ok.csv"
    path.write_text("t,v\n0,1\n1,1\n2,1\n")
    with pytest.raises(TraceError, match="no speed column 'speed_kph'"):
        load_speed_trace(path, speed_column="speed_kph")


def _constant(speed: float, duration: float = 200.0) -> SpeedTrace:
    t = np.arange(0.0, duration, 0.1)
    return SpeedTrace.from_arrays(time_s=t, speed_mps=np.full(t.shape, speed))


def test_trace_vehicle_travels_the_integral_of_its_speed() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    trace = SpeedTrace.from_arrays(time_s=t, speed_mps=10.0 + 0.2 * t, smoothing_s=0.0)
    car = TrafficVehicle(1, s_m=0.0, trace=trace)
    traffic = Traffic([car])
    for _ in range(200):
        traffic.step(0.05)
    assert car.s_m == pytest.approx(10.0 * 10.0 + 0.1 * 10.0**2, rel=1e-6)
    assert car.accel_mps2 == pytest.approx(0.2)


@pytest.mark.parametrize("law", [ThesisDriverLaw(af_dis=1.3, af_vel=0.8), IdmLaw()])
def test_follower_settles_behind_a_constant_speed_leader(law) -> None:
    lead = TrafficVehicle(1, s_m=60.0, trace=_constant(20.0))
    follower = TrafficVehicle(2, s_m=0.0, speed_mps=25.0, law=law)
    traffic = Traffic([lead, follower])
    gaps = []
    for _ in range(int(120.0 / 0.05)):
        traffic.step(0.05)
        gaps.append(lead.s_m - follower.s_m - 4.8)
    assert min(gaps) > 2.0  # no collision
    assert follower.speed_mps == pytest.approx(20.0, abs=0.05)
    if isinstance(law, ThesisDriverLaw):  # eq. 4.18 equilibrium d0 + tau_h v
        p = CarFollowingParams()
        assert gaps[-1] == pytest.approx(p.standstill_gap_m + p.time_headway_s * 20.0, abs=0.2)


def test_stop_and_go_never_reverses_and_stops_at_standstill_gap() -> None:
    t = np.arange(0.0, 120.0, 0.1)
    v = np.clip(15.0 - 1.5 * np.maximum(t - 10.0, 0.0), 0.0, None)  # leader stops at 20 s
    v = np.where(t > 60.0, np.clip(1.0 * (t - 60.0), 0.0, 15.0), v)  # and goes again
    lead = TrafficVehicle(1, s_m=40.0, trace=SpeedTrace.from_arrays(time_s=t, speed_mps=v))
    follower = TrafficVehicle(2, s_m=0.0, speed_mps=15.0, law=ThesisDriverLaw())
    traffic = Traffic([lead, follower])
    speeds, gaps = [], []
    for _ in range(int(110.0 / 0.05)):
        traffic.step(0.05)
        speeds.append(follower.speed_mps)
        gaps.append(lead.s_m - follower.s_m - 4.8)
    speeds, gaps = np.array(speeds), np.array(gaps)
    assert speeds.min() >= 0.0 and gaps.min() > 1.0
    stopped = int(58.0 / 0.05)
    assert speeds[stopped] < 0.05
    assert gaps[stopped] == pytest.approx(CarFollowingParams().standstill_gap_m, abs=1.0)
    assert speeds[-1] > 10.0  # restarted


def test_cut_in_is_smooth_and_changes_the_leader() -> None:
    ego_lane_lead = TrafficVehicle(1, s_m=80.0, trace=_constant(20.0))
    cutter = TrafficVehicle(
        2, s_m=40.0, t_m=3.5, trace=_constant(20.0),
        lane_changes=(LaneChange(start_time_s=2.0, duration_s=4.0, target_offset_m=0.0),),
    )  # fmt: skip
    follower = TrafficVehicle(3, s_m=0.0, speed_mps=20.0, law=ThesisDriverLaw())
    traffic = Traffic([ego_lane_lead, cutter, follower])
    offsets, lateral, leaders, headings = [], [], [], []
    for _ in range(int(8.0 / 0.05)):
        traffic.step(0.05)
        headings.append(cutter.state().heading_rad)
        offsets.append(cutter.t_m)
        lateral.append(cutter.lateral_speed_mps)
        leaders.append(traffic.leader_of(follower).vehicle_id)
    offsets, lateral = np.array(offsets), np.array(lateral)
    assert np.all(np.diff(offsets) <= 1e-12) and offsets[-1] == 0.0
    assert abs(lateral[0]) < 1e-9 and abs(lateral[-1]) < 1e-9
    assert np.max(np.abs(lateral)) == pytest.approx(3.5 * 1.875 / 4.0, rel=0.02)  # quintic peak
    assert leaders[0] == 1 and leaders[-1] == 2
    assert min(headings) < -0.05 and max(headings) <= 0.0  # yawed right while moving right


def test_traffic_validation() -> None:
    with pytest.raises(ValueError, match="exactly one of trace, law"):
        TrafficVehicle(1, s_m=0.0)
    with pytest.raises(ValueError, match="unique"):
        Traffic(
            [TrafficVehicle(1, s_m=0.0, law=IdmLaw()), TrafficVehicle(1, s_m=9.0, law=IdmLaw())]
        )
    with pytest.raises(ValueError, match="duration_s"):
        LaneChange(start_time_s=0.0, duration_s=0.0, target_offset_m=0.0)
