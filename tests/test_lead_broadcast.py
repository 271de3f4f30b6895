"""The front vehicle's V2V broadcast (`acc.prediction = "broadcast"`, thesis sec. 5.4.2): the
message is the trace-driven vehicle's recorded future, a law-driven vehicle sends none, the ACC
takes it as its prediction, and a bad `acc.prediction` is refused with the field named."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.runner import ScenarioRun
from mjdrive.scenarios.stack_acc import BroadcastPrediction
from mjdrive.scenarios.traffic_runtime import TrafficRuntime
from mjdrive.scenarios.traffic_spec import build_plan
from mjdrive.vehicle.camera import LaneGeometry
from mjdrive.world.road_file import load_road

FHWA = "data/traffic/fhwa_acc_platoon_10hz.csv"


@dataclass
class _Ego:
    time_s: float
    station_m: float
    lateral_offset_m: float


def _runtime(vehicles, **table):
    road = load_road("flat-straight")
    lane = LaneGeometry(centre_offset_m=road.lane_center_t_m(1), width_m=road.lane_width_m)
    plan = build_plan(
        {"lead_trace": FHWA, "start_s": 1500.0, "vehicles": vehicles, **table},
        ego_station_m=100.0,
        ego_speed_mps=19.0,
        ego_front_m=2.0,
        lane_centre_m=lane.centre_offset_m,
        lane_width_m=lane.width_m,
    )
    runtime = TrafficRuntime(plan=plan, road=road, lane=lane, rng=np.random.default_rng(0))
    return runtime, lane


def test_trace_vehicle_broadcasts_its_recorded_future():
    runtime, lane = _runtime([{"driver": "trace", "gap_m": 30.0}])
    for _ in range(40):  # 2 s of traffic at 20 Hz
        runtime.step(dt_s=0.05)
    message = runtime.broadcast(time_s=2.0, ego=_Ego(2.0, 100.0, lane.centre_offset_m))
    trace = runtime.vehicles[0].trace
    assert message is not None and message.sender_id == runtime.vehicles[0].vehicle_id
    assert message.horizon_s[0] == 0.0 and message.horizon_s[-1] == pytest.approx(4.0)
    at = 1502.0 + message.horizon_s
    np.testing.assert_allclose(message.speed_mps, np.interp(at, trace.time_s, trace.speed_mps))
    assert message.speed_mps[0] == pytest.approx(runtime.vehicles[0].speed_mps)
    np.testing.assert_allclose(
        message.acceleration_mps2, np.interp(at, trace.time_s, trace.accel_mps2)
    )


def test_law_driven_vehicle_sends_no_plan():
    runtime, lane = _runtime([{"driver": "idm", "gap_m": 30.0}])
    assert runtime.broadcast(time_s=0.0, ego=_Ego(0.0, 100.0, lane.centre_offset_m)) is None


@pytest.mark.slow
def test_acc_receives_the_broadcast_as_its_prediction():
    scenario = resolve_scenario(
        "acc-traffic", ["stack.longitudinal=acc-nmpc", "acc.prediction=broadcast", "duration_s=1"]
    )
    run = ScenarioRun(scenario)
    seen = []
    original = run.longitudinal._prediction

    def spy(inputs):
        prediction = original(inputs)
        seen.append((inputs.time_s, prediction))
        return prediction

    run.longitudinal._prediction = spy
    run.run()
    assert len(seen) >= 5
    time_s, prediction = seen[-1]
    assert isinstance(prediction, BroadcastPrediction)
    assert prediction.time_s[0] == pytest.approx(time_s, abs=0.05)
    assert prediction.time_s[-1] - prediction.time_s[0] == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("name", "override", "words"),
    [
        ("acc-traffic", "acc.prediction=oracle", ["acc.prediction", "broadcast", "car_following"]),
        ("banked-curve", "acc.prediction=broadcast", ["acc.prediction", "[traffic]"]),
    ],
)
def test_bad_prediction_names_the_field(name, override, words):
    with pytest.raises(ScenarioError) as error:
        resolve_scenario(name, [override])
    for word in words:
        assert word in str(error.value)


def test_broadcast_horizon_is_configurable_and_checked():
    runtime, lane = _runtime([{"driver": "trace", "gap_m": 30.0}], broadcast_horizon_s=8.0)
    message = runtime.broadcast(time_s=0.0, ego=_Ego(0.0, 100.0, lane.centre_offset_m))
    assert message.horizon_s[-1] == pytest.approx(8.0) and message.horizon_s.size == 81
    with pytest.raises(ScenarioError, match="broadcast_horizon_s"):
        _runtime([{"driver": "trace", "gap_m": 30.0}], broadcast_horizon_s=0.0)
