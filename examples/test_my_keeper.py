"""Validating a user component with the mjdrive pytest plugin: `pytest examples/`.

The `mjdrive_run` fixture comes from the plugin mjdrive installs (pytest11 entry point); it
runs the scenario headless into the test's tmp_path. `pytest examples/ --mjdrive-duration 10`
shortens every run.
"""

from __future__ import annotations

from my_keeper import PidKeeper

from mjdrive.testing import assert_metrics, below, between


def test_pid_keeper_holds_the_lane_on_the_banked_curve(mjdrive_run) -> None:
    result = mjdrive_run("lk-bank", lateral=PidKeeper, duration_s=30.0)
    assert_metrics(
        result,
        offset_max_abs_m=below(0.5),  # the car's edge stays well inside a 3.5 m lane
        offset_rms_m=below(0.25),
        heading_err_std_deg=below(0.5),
        speed_mean_kph=between(95.0, 105.0),
    )
    assert result.scenario.stack.lateral == "my_keeper:PidKeeper"  # recorded by import path
