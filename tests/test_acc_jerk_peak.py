"""The peak-jerk locator of issue 19's held-out study (scenarios/studies/acc_jerk_peak.py): it
finds the metric's own peak and names the low level's standstill hold when that made it."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.scenarios.studies.acc_jerk_peak import chosen_rows, jerk_peak, localised
from mjdrive.scenarios.trace import Trace
from mjdrive.scenarios.traffic_metrics import jerk_mps3
from mjdrive.vehicle.lowlevel import HOLD_BRAKE_BAR


def _trace(time, ax, speed, brake, throttle, gear, command) -> Trace:
    trace = Trace()
    for row in zip(time, ax, speed, brake, throttle, gear, command, strict=True):
        trace.begin_row(row[0])
        names = ("truth/ax_mps2", "truth/vx_mps", "commands/brake_pressure_bar",
                 "commands/throttle", "truth/gear", "commands/acceleration_mps2")  # fmt: skip
        trace.scalars(names, row[1:])
    trace.finish()
    return trace


def _creep_then_hold(n=200, dt=0.05, at=100):
    """At standstill a positive command releases the hold, the car creeps at 1 m/s^2, then a
    negative command puts 25 bar on at once (-3 m/s^2 until it stops)."""
    time = dt * np.arange(n)
    ax = np.zeros(n)
    ax[at - 4 : at] = 1.0
    ax[at : at + 2] = -3.0
    speed = np.clip(np.cumsum(ax) * dt, 0.0, None)
    brake = np.full(n, HOLD_BRAKE_BAR)
    brake[at - 4 : at] = 0.0
    throttle = np.where(brake == 0.0, 0.2, 0.0)
    command = np.where(brake == 0.0, 0.1, -0.3)
    return _trace(time, ax, speed, brake, throttle, np.ones(n), command)


def test_peak_is_the_metrics_and_names_the_hold():
    trace = _creep_then_hold()
    peak = jerk_peak(trace)
    jerk = jerk_mps3(trace)
    assert abs(peak.jerk_mps3) == pytest.approx(np.max(np.abs(jerk)))
    assert peak.time_s == pytest.approx(5.0, abs=0.15)  # the +1 -> -3 m/s^2 step at 5 s
    assert peak.event == "hold on"
    assert peak.hold_releases == 1
    assert peak.creep_rows == 4
    assert peak.brake_bar_max == pytest.approx(HOLD_BRAKE_BAR)


def test_a_shift_while_driving_is_named_as_such():
    n, dt = 200, 0.05
    time = dt * np.arange(n)
    ax = np.where(time < 5.0, 1.0, 0.2)  # the torque drops at an upshift
    gear = np.where(time < 5.0, 2, 3)
    trace = _trace(time, ax, 10.0 + np.cumsum(ax) * dt, np.zeros(n), np.full(n, 0.4), gear,
                   np.full(n, 1.0))  # fmt: skip
    peak = jerk_peak(trace)
    assert peak.event == "shift" and peak.gears == (2, 3)
    assert peak.hold_releases == 0 and peak.creep_rows == 0


def test_settle_excludes_the_start():
    trace = _creep_then_hold(at=20)
    assert jerk_peak(trace).time_s == pytest.approx(1.0, abs=0.15)
    assert abs(jerk_peak(trace, settle_s=3.0).jerk_mps3) < 1e-9  # nothing happens after 3 s
    with pytest.raises(ValueError, match="settle_s"):
        jerk_peak(trace, settle_s=100.0)


def test_rows_default_to_each_familys_largest_and_s2_apart():
    import pyarrow as pa

    table = pa.table({
        "front": ["car4", "car4", "car5", "car5", "car4"],
        "traffic.start_s": [1951.0, 1951.0, 31.0, 31.0, 31.0],
        "controller": ["lq:a", "econ-w:x", "lq:a", "econ-w:x,s2", "econ-w:y"],
        "status": ["ok"] * 5,
        "peak_jerk_mps3": [10.6, 15.0, 14.9, 3.0, 18.0],
        "scenario_toml": ["a", "b", "c", "d", "e"],
    })  # fmt: skip
    rows = chosen_rows(table)
    assert [(w, lab) for w, lab, _, _ in rows] == [
        ("car4@31", "econ-w:y"), ("car5@31", "lq:a"), ("car5@31", "econ-w:x,s2")]  # fmt: skip
    picked = chosen_rows(table, windows=("car4@1951",))
    assert [lab for _, lab, _, _ in picked] == ["econ-w:x", "lq:a"]
    assert len(chosen_rows(table, controllers=("lq:a",), top=1)) == 1


def test_a_lead_trace_of_another_checkout_is_found_in_this_ones_data():
    scenario = {"traffic": {"lead_trace": "/elsewhere/wt/x/data/traffic/fhwa_acc_platoon_10hz.csv"}}
    path = localised(scenario)["traffic"]["lead_trace"]
    assert path.endswith("data/traffic/fhwa_acc_platoon_10hz.csv") and "/elsewhere/" not in path
