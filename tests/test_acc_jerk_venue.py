"""A trace-driven vehicle's own `column` of the lead trace (issue 19's held-out peak jerk):
`acc-traffic-platoon` and the acc-pareto platoon and follower windows name the recorded car a
vehicle drives (`column = "SpeedK"`, no own `trace`); it must drive that column, not the lead
trace's auto-detected Speed1. Before the fix every such vehicle drove Speed1, so the ego of
window car4@1951 started at car 4's 3.5 m/s 5.5 m behind a car at car 1's 0.3 m/s."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.traffic_spec import build_plan
from mjdrive.world.traffic import load_speed_trace

FHWA = "data/traffic/fhwa_acc_platoon_10hz.csv"
LANE = dict(ego_station_m=100.0, ego_speed_mps=20.0, ego_front_m=2.0)


def _plan(table):
    return build_plan(table, **LANE, lane_centre_m=0.0, lane_width_m=3.6)


def _column(name: str):
    from mjdrive.scenarios.traffic_spec import resolve_path

    return load_speed_trace(resolve_path(FHWA), speed_column=name, smoothing_s=1.0)


def test_vehicle_column_selects_that_column_of_the_lead_trace():
    table = {
        "lead_trace": FHWA,
        "start_s": 1951.0,
        "vehicles": [
            {"id": 4, "driver": "trace", "column": "Speed4", "gap_m": 5.0, "time_gap_s": 1.665},
            {"id": 3, "driver": "trace", "column": "Speed3", "gap_m": 7.671},
            {"id": 1, "driver": "trace", "gap_m": 10.0},  # no column: the lead trace's own
        ],
    }
    car4, car3, car1 = _plan(table).vehicles
    times = 1951.0 + np.array([0.0, 1.0, 2.0, 3.0])
    for vehicle, column in ((car4, "Speed4"), (car3, "Speed3"), (car1, "Speed1")):
        expected = [_column(column).speed_at(float(t)) for t in times]
        assert [vehicle.trace.speed_at(float(t)) for t in times] == pytest.approx(expected)
    # recorded at 1951 s: car 4 at 3.48 m/s, car 1 at 0.26 m/s; the gap rule uses the former
    assert car4.speed_mps == pytest.approx(_column("Speed4").speed_at(1951.0))
    assert car4.speed_mps > 3.0 > 1.0 > car1.speed_mps
    gap = car4.s_m - 0.5 * car4.length_m - (LANE["ego_station_m"] + LANE["ego_front_m"])
    assert gap == pytest.approx(5.0 + 1.665 * car4.speed_mps)


def test_acc_traffic_platoon_drives_cars_2_and_1():
    scenario = resolve_scenario("acc-traffic-platoon")
    car2, car1 = _plan(scenario["traffic"]).vehicles
    start = scenario["traffic"]["start_s"]
    for vehicle, column in ((car2, "Speed2"), (car1, "Speed1")):
        assert vehicle.trace.speed_at(start + 25.0) == pytest.approx(
            _column(column).speed_at(start + 25.0)
        )
    # the two recorded cars differ there (1525 s: 14.83 against 13.37 m/s)
    assert abs(car2.trace.speed_at(start + 25.0) - car1.trace.speed_at(start + 25.0)) > 1.0


def test_unknown_vehicle_column_names_the_key():
    table = {"lead_trace": FHWA, "vehicles": [{"driver": "trace", "column": "Speed9"}]}
    with pytest.raises(ScenarioError, match=r"vehicles\[0\]\.column.*Speed9"):
        _plan(table)
