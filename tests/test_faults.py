"""Sensor faults (issue 13): the scenario's `sensors.faults`, their injection on the bus, the
stack's screens (plausibility, radar track confirmation, innovation gate) and the fault metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.estimation.radar_gate import RadarGateConfig, RadarTrackGate
from mjdrive.estimation.sensor_screen import SensorScreen
from mjdrive.estimation.ukf import VectorisedUkf
from mjdrive.scenarios.config import ScenarioError, builtin_scenario_names, resolve_scenario
from mjdrive.scenarios.fault_metrics import fault_metrics
from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import LanePreview, RadarSample, RadarTrack, SensorSample
from mjdrive.vehicle.faults import GHOST_TRACK_BASE, FaultInjector, parse_faults


def _sample(t: float, rng: np.random.Generator | None = None) -> SensorSample:
    """A noisy bus sample at 100 Hz (cruising at 25 m/s in a gentle left curve)."""
    n = (lambda: 0.0) if rng is None else (lambda: float(rng.normal(0.0, 0.03)))
    return SensorSample(
        time_s=t,
        specific_force_mps2=np.array([0.1 + n(), 0.6 + n(), 9.81 + n()]),
        yaw_rate_radps=0.025 + 0.1 * n(),
        roll_rate_radps=0.1 * n(),
        wheel_speed_mps=np.array([25.0 + n(), 25.1 + n(), 24.9 + n(), 25.0 + n()]),
        steering_wheel_angle_rad=0.05,
        engine_speed_radps=250.0,
        turbine_speed_radps=249.0,
        engine_torque_nm=80.0,
        brake_pressure_bar=0.0,
        gear=5,
    )


def _drive(faults: list[dict], seed: int = 0, n: int = 400) -> list[SensorSample]:
    injector = FaultInjector(parse_faults(faults), rng=np.random.default_rng(seed))
    noise = np.random.default_rng(99)
    return [injector.sample(_sample(0.01 * k, noise)) for k in range(n)]


def _column(samples, getter) -> np.ndarray:
    return np.array([getter(s) for s in samples])


T = np.arange(400) * 0.01
WINDOW = (T >= 1.0) & (T < 2.0)


def test_dropout_blanks_the_channel_for_the_window_only():
    out = _drive([{"kind": "dropout", "channel": "yaw_rate", "start_s": 1.0, "duration_s": 1.0}])
    yaw = _column(out, lambda s: s.yaw_rate_radps)
    assert np.all(np.isnan(yaw[WINDOW])) and np.all(np.isfinite(yaw[~WINDOW]))
    gear = _drive([{"kind": "dropout", "channel": "gear", "start_s": 1.0, "duration_s": 1.0}])
    assert set(_column(gear, lambda s: s.gear)[WINDOW]) == {-1}


def test_stuck_holds_the_last_value_or_the_given_one():
    out = _drive([{"kind": "stuck", "channel": "ay", "start_s": 1.0, "duration_s": 1.0}])
    ay = _column(out, lambda s: s.ay_mps2)
    assert np.all(ay[WINDOW] == ay[99]) and len(set(ay[~WINDOW])) > 100
    fixed = _drive(
        [{"kind": "stuck", "channel": "wheel_speed", "start_s": 1.0, "duration_s": 1.0, "value": 3}]
    )
    assert np.all(_column(fixed, lambda s: s.wheel_speed_mps)[WINDOW] == 3.0)


def test_bias_step_adds_the_value_in_the_window():
    clean = _drive([])
    biased = _drive(
        [{"kind": "bias", "channel": "ax", "start_s": 1.0, "duration_s": 1.0, "value": 0.4}]
    )
    diff = _column(biased, lambda s: s.ax_mps2) - _column(clean, lambda s: s.ax_mps2)
    assert np.allclose(diff[WINDOW], 0.4) and np.allclose(diff[~WINDOW], 0.0)


def test_nan_bursts_are_seeded_and_stay_in_the_window():
    fault = {
        "kind": "nan_burst",
        "channel": "yaw_rate",
        "start_s": 1.0,
        "duration_s": 1.0,
        "probability": 0.1,
        "burst_samples": 8,
    }
    masks = [
        np.isnan(_column(_drive([fault], seed), lambda s: s.yaw_rate_radps)) for seed in (1, 1, 2)
    ]
    assert np.array_equal(masks[0], masks[1]) and not np.array_equal(masks[0], masks[2])
    assert not masks[0][~WINDOW].any() and 0.1 < masks[0][WINDOW].mean() < 0.9
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], masks[0], [0]]))))[::2]
    assert runs.max() > 1  # bursts, not single samples


def test_wheel_failure_hits_one_wheel():
    out = _drive(
        [
            {
                "kind": "wheel_failure",
                "channel": "wheel_speed",
                "wheel": "rear_left",
                "start_s": 1.0,
                "duration_s": 1.0,
            }
        ]
    )
    wheels = _column(out, lambda s: s.wheel_speed_mps)
    assert np.all(wheels[WINDOW, 2] == 0.0) and np.all(wheels[WINDOW][:, [0, 1, 3]] > 24.0)


def _radar(t: float) -> RadarSample:
    return RadarSample(time_s=t, front=RadarTrack(7, 42.0, -0.5, 0.1, 0.0))


def test_radar_ghosts_and_lost_targets():
    ghost = {"kind": "radar_ghost", "channel": "radar", "start_s": 1.0, "duration_s": 1.0}
    runs = []
    for seed in (3, 3):
        injector = FaultInjector(parse_faults([ghost]), rng=np.random.default_rng(seed))
        runs.append([injector.radar(_radar(0.05 * k)) for k in range(80)])
    assert runs[0] == runs[1]
    ids = [r.front.track_id for r in runs[0]]
    ghosts = [r.front for r in runs[0] if r.front.track_id >= GHOST_TRACK_BASE]
    assert ghosts and all(1.0 <= r.time_s < 2.0 for r in runs[0] if r.front.track_id != 7)
    assert len({g.track_id for g in ghosts}) == len(ghosts) and ids.count(7) > 40
    assert all(5.0 <= g.range_m <= 40.0 for g in ghosts)
    lost = FaultInjector(
        parse_faults([{"kind": "radar_lost", "channel": "radar", "start_s": 1.0, "duration_s": 1}]),
        rng=np.random.default_rng(0),
    )
    assert lost.radar(_radar(1.5)).front is None and lost.radar(_radar(2.5)).front is not None


def test_lane_loss_blanks_offset_and_heading_but_keeps_the_map():
    injector = FaultInjector(
        parse_faults([{"kind": "lane_loss", "channel": "camera", "start_s": 1.0, "duration_s": 1}]),
        rng=np.random.default_rng(0),
    )
    kappa = np.full(4, 1e-3)
    preview = LanePreview(1.5, 0.1, 0.01, np.linspace(0, 30, 4), kappa, 3.6)
    lost = injector.preview(preview)
    assert math.isnan(lost.lateral_offset_m) and math.isnan(lost.heading_error_rad)
    assert np.array_equal(lost.curvature_1pm, kappa)
    assert injector.preview(
        LanePreview(2.5, 0.1, 0.01, preview.preview_distance_m, kappa, 3.6)
    ) == (LanePreview(2.5, 0.1, 0.01, preview.preview_distance_m, kappa, 3.6))


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ('{kind = "drop", channel = "ax", start_s = 1, duration_s = 1}', "faults[0].kind"),
        ('{kind = "bias", channel = "ax", start_s = 1, duration_s = 1}', "faults[0].value"),
        ('{kind = "dropout", channel = "accel", start_s = 1, duration_s = 1}', "faults[0].channel"),
        ('{kind = "dropout", channel = "ax", start = 1, duration_s = 1}', "did you mean 'start_s'"),
        ('{kind = "dropout", channel = "ax", start_s = 1, duration_s = 0}', "duration_s > 0"),
        (
            '{kind = "nan_burst", channel = "ax", start_s = 1, duration_s = 1, probability = 2}',
            "faults[0].probability",
        ),
        (
            '{kind = "wheel_failure", channel = "wheel_speed", wheel = "left", start_s = 1, '
            "duration_s = 1}",
            "faults[0].wheel",
        ),
        ('{kind = "lane_loss", channel = "radar", start_s = 1, duration_s = 1}', "camera"),
        ('"dropout"', "must be a table"),
    ],
)
def test_bad_faults_get_a_clear_error_naming_the_key(fault, message):
    with pytest.raises(ScenarioError, match="sensors.faults") as info:
        resolve_scenario("lk-bank", [f"sensors.faults=[{fault}]"])
    assert message in str(info.value)


def test_a_fault_after_the_run_is_announced(caplog):
    from mjdrive.scenarios.fault_runtime import FaultRuntime

    scenario = resolve_scenario("fault-bias", ["duration_s=10.0"])
    with caplog.at_level("WARNING", logger="mjdrive.scenarios.fault_runtime"):
        FaultRuntime(scenario, rng=np.random.default_rng(0), lane_margin_m=0.87)
    assert "sensors.faults[0] (bias on ay) starts at 20 s, after the run's end" in caplog.text


def test_fault_scenarios_resolve_and_name_one_kind_each():
    from mjdrive.vehicle.faults import KINDS

    names = [n for n in builtin_scenario_names() if n.startswith("fault-")]
    kinds = {parse_faults(resolve_scenario(n)["sensors"]["faults"])[0].kind for n in names}
    assert kinds == set(KINDS)


def test_screen_drops_a_frozen_live_channel_but_not_a_quiet_one():
    screen, noise = SensorScreen(), np.random.default_rng(5)
    out = []
    for k in range(300):
        s = _sample(0.01 * k, noise)
        if k >= 150:  # the gyro freezes
            s = SensorSample(**{**{f: getattr(s, f) for f in s.__slots__}, "yaw_rate_radps": 0.02})
        out.append(screen.screen(s))
    yaw = _column(out, lambda s: s.yaw_rate_radps)
    assert np.all(np.isfinite(yaw[:170])) and np.all(np.isnan(yaw[185:]))
    assert "yaw_rate frozen" in screen.flags
    quiet = SensorScreen()
    results = [quiet.screen(_sample(0.01 * k)) for k in range(300)]  # noiseless: constant
    assert all(np.isfinite(s.yaw_rate_radps) for s in results) and quiet.flags == ()


def test_screen_drops_one_implausible_wheel_only():
    screen = SensorScreen()
    s = _sample(0.0)
    broken = SensorSample(
        **{
            **{f: getattr(s, f) for f in s.__slots__},
            "wheel_speed_mps": np.array([25, 25, 0, 25.0]),
        }
    )
    out = screen.screen(broken)
    assert np.isnan(out.wheel_speed_mps[2]) and np.all(np.isfinite(out.wheel_speed_mps[[0, 1, 3]]))
    two = SensorSample(
        **{**{f: getattr(s, f) for f in s.__slots__}, "wheel_speed_mps": np.array([25, 0, 0, 25.0])}
    )
    assert np.all(np.isfinite(screen.screen(two).wheel_speed_mps))  # which two? not decidable


def test_radar_gate_withholds_fresh_tracks_until_confirmed():
    gate = RadarTrackGate()
    seen = [gate.step(RadarSample(0.05 * k, front=RadarTrack(9, 40.0, 0, 0, 0))) for k in range(5)]
    assert [s.front is not None for s in seen] == [False, False, True, True, True]
    ghost = gate.step(RadarSample(0.3, front=RadarTrack(GHOST_TRACK_BASE, 12.0, 0, 0, 0)))
    assert ghost.front is None and gate.rejected == (GHOST_TRACK_BASE,)
    assert gate.step(RadarSample(0.35, front=RadarTrack(9, 40.0, 0, 0, 0))).front is not None


def test_ukf_innovation_gate_rejects_the_outlier_component():
    def fx(x, *, dt, inputs):
        return x

    def hx(x, *, inputs):
        return x

    ukf = VectorisedUkf(
        fx=fx, hx=hx, x0=[0.0, 0.0], P0=np.eye(2) * 0.01, Q=np.eye(2) * 1e-6, R=np.eye(2) * 0.01,
        alpha=1.0, beta=2.0, kappa=0.0, measurement_names=("a", "b"),
    )  # fmt: skip
    ukf.predict(dt=0.1)
    result = ukf.update(np.array([0.05, 5.0]), gate_sigma=5.0)
    assert result.gated == ("b",) and "b" in result.skipped
    assert ukf.x[0] == pytest.approx(0.025, rel=1e-3) and abs(ukf.x[1]) < 1e-9


def _fault_trace(offset: np.ndarray, active: np.ndarray, detect: np.ndarray) -> Trace:
    trace = Trace()
    for k, (y, a, d) in enumerate(zip(offset, active, detect, strict=True)):
        trace.begin_row(0.05 * k)
        trace.scalar("truth/lateral_offset_m", y)
        trace.scalar("faults/active", a)
        trace.scalar("detect/any", d)
        trace.scalar("faults/lane_margin_m", 0.87)
        trace.pair("vx_mps", estimate=25.0 + 0.1 * y, truth=25.0)
    trace.finish()
    return trace


def test_fault_metrics_peak_offset_errors_and_recovery_time():
    t = np.arange(400) * 0.05  # 20 s
    active = ((t >= 8.0) & (t < 10.0)).astype(float)
    offset = np.where(t < 8.0, 0.05, 0.05)
    bump = (t >= 8.0) & (t < 13.0)
    offset = np.where(bump, 0.6 * np.sin(np.pi * (t - 8.0) / 5.0) + 0.05, offset)
    detect = ((t >= 8.3) & (t < 9.0)).astype(float)
    m = fault_metrics(_fault_trace(offset, active, detect), {"metrics": {"settle_s": 1.0}})
    assert m["fault_start_s"] == pytest.approx(8.0) and m["fault_end_s"] == pytest.approx(10.0)
    assert m["fault_detected"] == 1.0 and m["fault_detection_delay_s"] == pytest.approx(0.3)
    assert m["fault_offset_max_abs_during_m"] == pytest.approx(
        0.05 + 0.6 * math.sin(0.39 * math.pi)
    )
    assert m["fault_offset_max_abs_after_m"] == pytest.approx(0.65)
    assert m["fault_offset_max_abs_before_m"] == pytest.approx(0.05)
    assert m["fault_in_lane"] == 1.0 and m["fault_offset_end_abs_m"] == pytest.approx(0.05)
    # band 0.1 m: 0.6 sin(pi (t - 8) / 5) <= 0.05 from t = 12.9 s, 2.9 s after the end
    assert m["fault_recovery_s"] == pytest.approx(2.9, abs=0.06) and m["fault_recovered"] == 1.0
    assert m["fault_vx_err_rms_during_mps"] > m["fault_vx_err_rms_before_mps"]
    assert (
        fault_metrics(_fault_trace(offset, 0 * active, detect), {"metrics": {"settle_s": 1}}) == {}
    )


def _fault_run(name: str, overrides: list[str] | None = None):
    """A fault-* scenario run in memory; returns (result, metrics)."""
    from mjdrive.scenarios.metrics import compute_metrics
    from mjdrive.scenarios.runner import ScenarioRun

    scenario = resolve_scenario(name, overrides)
    result = ScenarioRun(scenario).run()
    metrics = compute_metrics(
        result.trace, scenario, completed=result.completed, wall_time_s=1.0, simulated_s=1.0
    )
    return result, metrics


FAULT_SCENARIOS = [n for n in builtin_scenario_names() if n.startswith("fault-")]


@pytest.mark.slow
@pytest.mark.parametrize("name", FAULT_SCENARIOS)
def test_the_stack_flags_survives_and_recovers_from_each_fault(name):
    """The scenario as `mjdrive run` runs it (30-45 s each)."""
    result, m = _fault_run(name)
    assert result.completed
    assert m["fault_detected"] == 1.0, m
    assert m["fault_in_lane"] == 1.0 and m["fault_offset_end_abs_m"] < m["fault_lane_margin_m"]
    assert m["fault_recovered"] == 1.0 and m["fault_recovery_s"] <= 5.0, m
    if "fault_gap_min_m" in m:
        assert m["fault_gap_min_m"] > 10.0
    events = [text for _, text in result.trace.events]
    assert any(text.startswith("fault start") for text in events)
    assert any(text.startswith("detected") for text in events)


@pytest.mark.slow
def test_a_fault_run_is_reproduced_by_its_seed():
    burst = "{kind = 'nan_burst', channel = 'yaw_rate', start_s = 4.0, duration_s = 6.0}"
    short = ["duration_s=12.0", f"sensors.faults=[{burst}]"]
    runs = [_fault_run("fault-nan-burst", short)[0].trace for _ in range(2)]
    other = _fault_run("fault-nan-burst", [*short, "seed=99"])[0].trace
    name = "sensors/yaw_rate_degps"
    assert np.array_equal(runs[0].column(name), runs[1].column(name), equal_nan=True)
    assert not np.array_equal(runs[0].column(name), other.column(name), equal_nan=True)


def test_fault_rows_judge_flag_lane_and_recovery():
    from mjdrive.scenarios.studies.fault_rows import rows_from_metrics

    good = {
        "fault_detected": 1.0,
        "fault_detection_delay_s": 0.3,
        "fault_offset_max_abs_before_m": 0.1,
        "fault_offset_max_abs_during_m": 0.3,
        "fault_offset_max_abs_after_m": 0.4,
        "fault_lane_margin_m": 0.87,
        "fault_in_lane": 1.0,
        "fault_recovery_s": 2.0,
        "fault_yaw_rate_err_rms_before_degps": 0.1,
        "fault_yaw_rate_err_rms_during_degps": 0.3,
        "fault_yaw_rate_err_rms_after_degps": 0.1,
    }
    rows = rows_from_metrics("fault-x", "stuck", "yaw_rate", good, completed=True)
    assert [r.met for r in rows] == [True, True, True, None]
    assert rows[1].ours.startswith("0.4 m") and "yaw rate" in rows[3].quantity
    bad = {**good, "fault_detected": 0.0, "fault_in_lane": 0.0, "fault_recovery_s": math.nan}
    assert [r.met for r in rows_from_metrics("fault-x", "stuck", "yaw_rate", bad, completed=True)][
        :3
    ] == [False, False, False]
    interrupted = rows_from_metrics("fault-x", "stuck", "yaw_rate", good, completed=False)
    assert not any(r.met for r in interrupted[:3])


def test_radar_gate_tracked_at_start_confirms_only_the_first_samples_tracks():
    gate = RadarTrackGate(RadarGateConfig(tracked_at_start=True))
    first = gate.step(RadarSample(0.0, front=RadarTrack(9, 40.0, 0, 0, 0)))
    assert first.front is not None and gate.rejected == ()
    fresh = gate.step(RadarSample(0.05, front=RadarTrack(GHOST_TRACK_BASE, 12.0, 0, 0, 0)))
    assert fresh.front is None and gate.rejected == (GHOST_TRACK_BASE,)  # later tracks wait


@pytest.mark.parametrize("tracked", [True, False])
def test_the_scenario_key_sets_the_gate_and_a_ghost_at_the_start_is_announced(caplog, tracked):
    from mjdrive.scenarios.fault_runtime import FaultRuntime

    ghost = (
        "{kind='radar_ghost', channel='radar', start_s=0.0, duration_s=5.0, probability=0.3, "
        "value=12.0}"
    )
    flag = f"sensors.radar_tracked_at_start={str(tracked).lower()}"
    scenario = resolve_scenario("fault-radar-ghost", [f"sensors.faults=[{ghost}]", flag])
    with caplog.at_level("WARNING", logger="mjdrive.scenarios.fault_runtime"):
        runtime = FaultRuntime(scenario, rng=np.random.default_rng(0), lane_margin_m=0.87)
    assert runtime.radar_gate.config.tracked_at_start is tracked
    assert ("a ghost there is believed" in caplog.text) is tracked
