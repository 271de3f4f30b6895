"""Traffic in the scenario runner: the [traffic] table, radar target changes on a cut-in, the
`--set traffic.lead_trace` path and the cf-predict contract (a shortened MuJoCo run)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from mjdrive.scenarios.comparison import run_comparison
from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.trace import Trace
from mjdrive.scenarios.traffic_runtime import TrafficRuntime
from mjdrive.scenarios.traffic_spec import build_plan
from mjdrive.vehicle.camera import LaneGeometry
from mjdrive.vehicle.truth import road_frame_fast
from mjdrive.world.car_following_laws import IdmLaw, ThesisDriverLaw
from mjdrive.world.road_file import load_road

FHWA = "data/traffic/fhwa_acc_platoon_10hz.csv"
LANE = dict(ego_station_m=100.0, ego_speed_mps=20.0, ego_front_m=2.0)


def _plan(table):
    return build_plan(table, **LANE, lane_centre_m=0.0, lane_width_m=3.6)


def test_plan_places_vehicles_nearest_first():
    plan = _plan(
        {
            "vehicles": [
                {"driver": "thesis", "law": {"af_dis": 1.4}, "gap_m": 5.0, "time_gap_s": 1.0},
                {"driver": "profile", "speed_profile": [[0.0, 72.0]], "gap_m": 4.0},
                {"driver": "idm", "lane": 1, "ahead_of": 0, "gap_m": 30.0, "speed_kph": 90.0},
            ]
        }
    )
    f, ff, side = plan.vehicles
    # f: rear bumper 5 + 1.0 * 20 m ahead of the ego's front bumper (102 m); centre + 2.4 m
    assert f.s_m == pytest.approx(102.0 + 25.0 + 2.4)
    assert isinstance(f.law, ThesisDriverLaw) and f.law.af_dis == 1.4
    assert ff.s_m - 0.5 * ff.length_m == pytest.approx(f.s_m + 0.5 * f.length_m + 4.0)
    assert ff.speed_mps == pytest.approx(20.0)
    assert isinstance(side.law, IdmLaw) and side.t_m == pytest.approx(3.6)
    assert side.speed_mps == pytest.approx(25.0)
    assert [v.vehicle_id for v in plan.vehicles] == [1, 2, 3]


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ({"vehicles": [{"driver": "bus"}]}, ["vehicles[0].driver", "trace"]),
        ({"vehicles": [{"driver": "idm", "colour": 1}]}, ["vehicles[0].colour", "known"]),
        ({"vehicles": [{"driver": "trace"}]}, ["lead_trace"]),
        ({"vehicles": [{"driver": "idm", "law": {"af_dis": 1.0}}]}, ["law.af_dis"]),
        ({"vehicles": []}, ["traffic.vehicles"]),
        ({"lead_trace": "no/such.csv", "vehicles": [{"driver": "trace"}]}, ["not found"]),
        ({"vehicles": [{"driver": "acc", "ahead_of": 7}]}, ["ahead_of"]),
        ({"vehicles": [{"driver": "acc", "lane_changes": [[1.0, 0.0, 1]]}]}, ["lane_changes"]),
        ({"vehicles": [{"driver": "profile", "speed_profile": [[1, 2, 3]]}]}, ["speed_profile"]),
        (
            {"lead_trace": FHWA, "start_s": 5000.0, "vehicles": [{"driver": "trace"}]},
            ["traffic.start_s", "outside the lead trace"],
        ),
    ],
)
def test_bad_traffic_table_names_the_field(table, words):
    with pytest.raises(ScenarioError) as info:
        _plan(table)
    for word in words:
        assert word in str(info.value)


def test_set_lead_trace_replaces_the_leader(tmp_path):
    csv = tmp_path / "lead.csv"
    t = np.arange(0.0, 60.0, 0.1)
    csv.write_text("time_s,speed_mps\n" + "".join(f"{a:.1f},{12.0:.3f}\n" for a in t))
    scenario = resolve_scenario("cf-predict", [f"traffic.lead_trace={csv}"])
    assert scenario["traffic"]["lead_trace"] == str(csv)
    plan = _plan(scenario["traffic"])
    lead = plan.vehicles[1]
    assert lead.trace is not None and lead.trace.source == str(csv)
    assert lead.speed_mps == pytest.approx(12.0)


@dataclass(frozen=True)
class _Ego:
    """The GroundTruth fields the traffic runtime reads."""

    time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    yaw_rate_radps: float
    station_m: float
    lateral_offset_m: float


def test_cut_in_changes_the_radar_target_and_is_recorded():
    road = load_road("flat-straight")
    lane = LaneGeometry(centre_offset_m=road.lane_center_t_m(1), width_m=road.lane_width_m)
    plan = build_plan(
        {
            "radar": {"dropout_probability": 0.0},
            "vehicles": [
                {"driver": "profile", "speed_profile": [[0.0, 72.0]], "gap_m": 60.0},
                {
                    "driver": "profile",
                    "speed_profile": [[0.0, 54.0]],
                    "ahead_of": 0,
                    "gap_m": 40.0,
                    "lane": 1,
                    "lane_changes": [[2.0, 2.0, 0]],
                },
            ],
        },  # fmt: skip
        ego_station_m=100.0,
        ego_speed_mps=20.0,
        ego_front_m=2.0,
        lane_centre_m=lane.centre_offset_m,
        lane_width_m=lane.width_m,
    )
    runtime = TrafficRuntime(plan=plan, road=road, lane=lane, rng=np.random.default_rng(3))
    trace, fronts, s = Trace(), [], 100.0
    for k in range(120):  # 6 s at 20 Hz, ego at 15 m/s (the cut-in vehicle is slower)
        now = 0.05 * k
        frame = road_frame_fast(road, station_m=s, offset_m=lane.centre_offset_m)
        ego = _Ego(
            now, float(frame.position_m[0]), float(frame.position_m[1]), frame.heading_rad,
            15.0, 0.0, s, lane.centre_offset_m,
        )  # fmt: skip
        sample = runtime.radar(time_s=now, ego=ego)
        trace.begin_row(now)
        runtime.record(trace=trace, ego=ego, radar=sample, estimates=None, pose_due=k % 5 == 0)
        fronts.append(sample.front.track_id if sample.front else None)
        for _ in range(5):
            runtime.step(dt_s=0.01)
        s += 15.0 * 0.05
    trace.finish()
    assert fronts[0] is not None and fronts[-1] is not None and fronts[0] != fronts[-1]
    # before the cut-in the radar sees vehicle 1 at about 60 m, after it vehicle 2 nearer
    assert trace.column("radar/front_range_m")[0] == pytest.approx(60.0, abs=0.5)
    assert trace.column("traffic/front_id")[-1] == 2
    assert trace.column("radar/front_range_m")[-1] < 40.0
    texts = [text for _, text in trace.events]
    assert any(text.startswith("cut-in") for text in texts)
    assert any("radar front target" in text for text in texts[1:])
    assert trace.vectors("pose/traffic/2")[1].shape[1] == 7


@pytest.fixture(scope="module")
def cf_predict(tmp_path_factory):
    """30 s of cf-predict from 1500 s into the FHWA trace on the 2 km road."""
    scenario = resolve_scenario(
        "cf-predict",
        [
            "road.name=flat-straight",
            "traffic.start_s=1500.0",
            "initial.speed_kph=69.4",
            "duration_s=30.0",
            "metrics.settle_s=8.0",
        ],
    )
    return run_comparison(scenario, tmp_path_factory.mktemp("cf"), record=False)


@pytest.mark.slow
def test_cf_predict_contract_keys(cf_predict):
    m = cf_predict.metrics
    assert cf_predict.completed
    keys = (
        "pred_err_2s_cfm_mps", "pred_err_2s_const_accel_mps", "pred_err_2s_reduction_pct",
        "af_dis_est", "af_dis_true", "af_vel_est", "af_vel_true",
    )  # fmt: skip
    for key in keys:
        assert key in m and math.isfinite(m[key]), key
    for h in ("0.5", "1", "1.5", "2"):
        for method in ("cfm", "ca", "cs"):
            assert math.isfinite(m[f"pred_err_{h}s_{method}_std_mps"])
    assert (m["af_dis_true"], m["af_vel_true"]) == (1.4, 0.7)
    # errors grow with the horizon; constant speed is the worst predictor at 2 s
    assert m["pred_err_0.5s_cfm_mean_mps"] < m["pred_err_2s_cfm_mps"]
    assert m["pred_err_2s_const_speed_mps"] > m["pred_err_2s_const_accel_mps"]
    assert m["min_gap_ratio"] > 0.5  # the ego's ACC never closes below eta_min d_des
    assert (cf_predict.folder / "metrics.json").is_file()
