"""Recorded multi-vehicle traffic (issue 18): the platoon loader and its spacing check, the
replay reproducing the recorded gaps within the radar's noise (kinematic and on the MuJoCo
runner), the `[traffic] recorded` table and its errors, the online IDM fit on synthetic IDM
traffic, and the pooled scoring."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mjdrive.estimation.lead_idm import PARAM_NAMES, OnlineIdmFit
from mjdrive.estimation.lead_scoring import HORIZONS_S, METHODS, PairScore, Stats, pool
from mjdrive.estimation.lead_ukf import LeadUkf
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.scenarios.config import ScenarioError, resolve_scenario
from mjdrive.scenarios.studies.lead_offline import simulate_string
from mjdrive.scenarios.traffic_spec import build_plan
from mjdrive.vehicle.radar import RadarConfig
from mjdrive.world.car_following_laws import ConstantTimeGapAcc, IdmLaw
from mjdrive.world.recorded_traffic import RecordedPlatoon, load_recorded_platoon
from mjdrive.world.traffic import SpeedTrace, TraceError, TrafficVehicle

FHWA = Path(__file__).resolve().parents[1] / "data" / "traffic" / "fhwa_acc_platoon_10hz.csv"
LANE = dict(ego_station_m=100.0, ego_speed_mps=0.0, ego_front_m=2.0)


def _plan(table):
    return build_plan(table, **LANE, lane_centre_m=0.0, lane_width_m=3.6)


def test_loader_reads_the_fhwa_platoon_and_reports_the_spacing_drift():
    platoon = load_recorded_platoon(FHWA)
    assert platoon.count == 5 and platoon.spacings_m.shape == (4, platoon.time_s.size)
    checks = platoon.spacing_checks()
    assert [c.pair for c in checks] == [(1, 2), (2, 3), (3, 4), (4, 5)]
    assert all(c.max_abs_m > 0.5 for c in checks)  # the file's spacings and speeds disagree
    assert "spacing is kept" in checks[0].describe()
    # stations keep the spacing exactly: bumper gap = recorded spacing
    s = platoon.stations_m(4.8)
    np.testing.assert_allclose(s[0] - s[1] - 4.8, platoon.spacings_m[0], atol=1e-9)


def test_spacing_check_is_zero_for_consistent_data_and_sees_a_drift():
    t = np.arange(0.0, 100.0, 0.1)
    v_lead = 15.0 + np.sin(0.1 * t)
    v_f = np.full_like(t, 15.0)
    gap = 20.0 + (1.0 - np.cos(0.1 * t)) * 10.0  # integral of v_lead - v_f
    ok = RecordedPlatoon(t, np.vstack([v_lead, v_f]), gap[None, :])
    assert ok.spacing_checks()[0].max_abs_m < 0.01
    drift = RecordedPlatoon(t, np.vstack([v_lead, v_f]), (gap + 0.02 * t)[None, :])
    assert drift.spacing_checks()[0].final_m == pytest.approx(0.02 * t[-1], abs=0.02)


def test_loader_errors_name_the_column(tmp_path):
    csv = tmp_path / "p.csv"
    csv.write_text("t,a,b,gap\n0,1,1,5\n0.1,1,1,5\n0.2,1,1,5\n")
    with pytest.raises(TraceError, match="time column 'Time'"):
        load_recorded_platoon(csv)
    with pytest.raises(TraceError, match="one spacing column fewer"):
        load_recorded_platoon(csv, time_column="t", speed_columns=("a", "b"), spacing_columns=())
    platoon = load_recorded_platoon(
        csv, time_column="t", speed_columns=("a", "b"), spacing_columns=("gap",)
    )
    assert platoon.count == 2
    csv.write_text("t,a,b,gap\n0,1,1,5\n0.1,1,x,5\n0.2,1,1,5\n")
    with pytest.raises(TraceError, match="column 'b' must be a number"):
        load_recorded_platoon(
            csv, time_column="t", speed_columns=("a", "b"), spacing_columns=("gap",)
        )


def test_replay_reproduces_the_recorded_gaps_within_the_radar_noise():
    platoon = load_recorded_platoon(FHWA)
    motions = platoon.motions()
    start = 1500.0
    ff = TrafficVehicle(1, s_m=0.0, motion=motions[0], trace_time_offset_s=start)
    f = TrafficVehicle(2, s_m=0.0, motion=motions[1], trace_time_offset_s=start)
    ego = TrafficVehicle(3, s_m=f.s_m - 30.0, speed_mps=f.speed_mps, law=ConstantTimeGapAcc())
    radar = RadarConfig(mount_offset_m=2.4, dropout_probability=0.0)
    run = simulate_string(
        ff=ff, f=f, ego=ego, duration_s=60.0, rng=np.random.default_rng(3), radar_config=radar
    )
    t = np.array([s.time_s for s in run.samples])
    measured = np.array([s.front_of_front.range_m - s.front.range_m - 4.8 for s in run.samples])
    recorded = np.interp(t + start, platoon.time_s, platoon.spacings_m[0])
    truth_gap = np.interp(run.time_s + start, platoon.time_s, platoon.spacings_m[0])
    np.testing.assert_allclose(run.gap_f_m, truth_gap, atol=1e-6)  # the spacing is kept
    residual = measured - recorded
    noise = math.sqrt(2.0) * radar.range_noise_std_m  # two independent ranges
    assert abs(residual.mean()) < 0.3 * noise
    assert residual.std() == pytest.approx(noise, rel=0.25)
    rates = np.array([s.front.range_rate_mps for s in run.samples])
    assert np.all(np.isfinite(rates))


def test_recorded_table_places_cars_ahead_of_the_ego_and_checks_its_keys():
    plan = _plan({"recorded": str(FHWA), "recorded_behind": 3, "start_s": 1.0})
    assert [v.vehicle_id for v in plan.vehicles] == [1, 2, 3]
    platoon = load_recorded_platoon(FHWA)
    car3 = plan.vehicles[2]
    # car 3's rear bumper at the recorded spacing of car 3 to car 4 ahead of the ego front
    assert car3.s_m - 0.5 * car3.length_m == pytest.approx(102.0 + platoon.spacings_m[2][0])
    gap12 = plan.vehicles[0].s_m - plan.vehicles[1].s_m - 4.8
    assert gap12 == pytest.approx(platoon.spacings_m[0][0])
    assert len(plan.notes) == 2 and "pair 1-2" in plan.notes[0]
    assert len(_plan({"recorded": str(FHWA)}).vehicles) == 5  # default: behind the last car


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ({"recorded": "no/such.csv"}, ["traffic.recorded", "not found"]),
        ({"recorded": str(FHWA), "recorded_behind": 9}, ["traffic.recorded_behind", "0..5"]),
        ({"recorded": str(FHWA), "vehicles": [{"driver": "idm"}]}, ["not both"]),
        ({"recorded": str(FHWA), "recorded_columns": {"speed": []}}, ["recorded_columns.speed"]),
        ({"recorded": str(FHWA), "start_s": 9999.0}, ["traffic.start_s", "outside"]),
        ({"recorded": str(FHWA), "recorded_gap_m": -1.0}, ["traffic.recorded_gap_m"]),
    ],
)
def test_bad_recorded_table_names_the_key(table, words):
    with pytest.raises(ScenarioError) as info:
        _plan(table)
    for word in words:
        assert word in str(info.value)


def test_set_traffic_recorded_from_the_cli_overrides(tmp_path):
    csv = tmp_path / "two.csv"
    t = np.arange(0.0, 30.0, 0.1)
    csv.write_text("time,v1,v2,gap\n" + "".join(f"{a:.1f},10,10,15\n" for a in t))
    scenario = resolve_scenario(
        "cf-predict-recorded",
        [
            f"traffic.recorded={csv}",
            'traffic.recorded_columns={time = "time", speeds = ["v1", "v2"], spacings = ["gap"]}',
            "traffic.recorded_behind=0",
            "traffic.start_s=0.0",
        ],
    )
    plan = _plan(scenario["traffic"])
    assert len(plan.vehicles) == 2 and plan.vehicles[1].speed_mps == pytest.approx(10.0)


@pytest.mark.slow
def test_online_idm_fit_recovers_known_parameters_on_synthetic_idm_traffic():
    """f drives a known IDM behind a lively leader; the fit sees only the radar and the ego."""
    t = np.arange(0.0, 900.0, 0.1)
    v_lead = 14.0 + 4.0 * np.sin(2 * np.pi * t / 40.0) + 2.0 * np.sin(2 * np.pi * t / 13.0)
    lead = SpeedTrace.from_arrays(time_s=t, speed_mps=v_lead, smoothing_s=0.2)
    true = IdmLaw(accel_max_mps2=1.2, comfortable_decel_mps2=1.8, time_headway_s=1.1,
                  min_gap_m=2.5, desired_speed_mps=33.0)  # fmt: skip
    ff = TrafficVehicle(1, s_m=60.0, trace=lead)
    f = TrafficVehicle(2, s_m=60.0 - 4.8 - 2.5 - 1.1 * 14.0, speed_mps=14.0, law=true)
    ego = TrafficVehicle(3, s_m=f.s_m - 4.8 - 27.0, speed_mps=14.0, law=ConstantTimeGapAcc())
    run = simulate_string(ff=ff, f=f, ego=ego, duration_s=880.0, rng=np.random.default_rng(5))
    ukf = LeadUkf(config=LeadUkfConfig(process_std=(0.05, 0.2, 0.01, 0.01, 0.1, 0.05, 0.2,
                                                    0.004, 0.004)))  # fmt: skip
    fit = OnlineIdmFit()
    for sample, v_ego in zip(run.samples, run.ego_speed_measured_mps, strict=True):
        est = ukf.step(sample, ego_speed_mps=float(v_ego))
        if est is not None and est.time_s == sample.time_s:
            fit.step(
                est, measured_accel_mps2=sample.front.acceleration_mps2 if sample.front else None
            )
    got = fit.params
    truth = dict(zip(PARAM_NAMES, (1.2, 1.8, 1.1, 2.5), strict=True))
    assert fit.updates > 3000
    for name in ("accel_max_mps2", "time_headway_s", "min_gap_m"):
        assert got[name] == pytest.approx(truth[name], rel=0.15), (name, got)
    assert got["comfortable_decel_mps2"] == pytest.approx(1.8, rel=0.35), got


def _score(label: str, errs: dict[str, np.ndarray]) -> PairScore:
    speed = {m: {h: errs[m] * h for h in HORIZONS_S} for m in errs}
    gap = {m: {h: 2.0 * errs[m] * h for h in HORIZONS_S} for m in errs}
    times = {m: {h: np.arange(errs[m].size, dtype=float) for h in HORIZONS_S} for m in errs}
    return PairScore(label, speed, gap, times)


def test_pooled_scoring_concatenates_every_prediction_of_every_pair():
    a = _score("a", {"constant_acceleration": np.array([1.0, -1.0]),
                     "car_following": np.array([0.5, -0.5])})  # fmt: skip
    b = _score("b", {"constant_acceleration": np.array([2.0, 2.0, -2.0, 2.0]),
                     "car_following": np.array([1.0, 3.0, -1.0, 1.0])})  # fmt: skip
    pooled = pool([a, b])
    ca = pooled.speed_stats("constant_acceleration", 2.0)
    assert ca.count == 6
    assert ca.mean_abs == pytest.approx(2.0 * (2 * 1.0 + 4 * 2.0) / 6)
    cfm = np.concatenate([[0.5, -0.5], [1.0, 3.0, -1.0, 1.0]]) * 2.0
    assert pooled.speed_stats("car_following", 2.0) == Stats.of(cfm)
    assert pooled.gap_stats("car_following", 1.0).mean_abs == pytest.approx(
        np.mean(np.abs(cfm)))  # gap errors are 2 x speed errors x h / 2 s here # fmt: skip
    # pooling weights predictions, not pairs: not the mean of the per-pair reductions
    expected = 100.0 * (1.0 - np.mean(np.abs(cfm)) / ca.mean_abs)
    assert pooled.reduction_pct("car_following", 2.0) == pytest.approx(expected)
    mean_of_pairs = 0.5 * (
        a.reduction_pct("car_following", 2.0) + b.reduction_pct("car_following", 2.0)
    )
    assert pooled.reduction_pct("car_following", 2.0) != pytest.approx(mean_of_pairs)
    assert set(pooled.methods()) == {"constant_acceleration", "car_following"}
    assert set(pooled.methods()) <= set(METHODS)


@pytest.mark.slow
def test_cf_predict_recorded_on_the_runner_measures_the_recorded_gap():
    """10 s of the MuJoCo scenario from 1500 s into the trace (ego behind car 2): the radar's
    f-to-ff gap is the recorded IVS1 within its noise; the spacing note is in the events."""
    from mjdrive.scenarios.runner import ScenarioRun

    scenario = resolve_scenario(
        "cf-predict-recorded",
        ["road.name=flat-straight", "traffic.start_s=1500.0", "initial.speed_kph=64.0",
         "duration_s=10.0"],
    )  # fmt: skip
    trace = ScenarioRun(scenario).run().trace
    t = trace.column("radar/time_s")
    ok = (
        np.isfinite(trace.column("radar/ff_range_m"))
        & np.isfinite(trace.column("radar/front_range_m"))
        & (trace.time_s == t)
    )
    gap = (trace.column("radar/ff_range_m") - trace.column("radar/front_range_m"))[ok] - 4.8
    platoon = load_recorded_platoon(FHWA)
    recorded = np.interp(trace.time_s[ok] + 1500.0, platoon.time_s, platoon.spacings_m[0])
    assert ok.sum() > 30
    noise = math.sqrt(2.0) * RadarConfig().range_noise_std_m
    assert abs(np.mean(gap - recorded)) < 0.1
    assert np.std(gap - recorded) < 2.0 * noise
    assert np.all(
        trace.column("traffic/front_id")[np.isfinite(trace.column("traffic/front_id"))] == 2
    )
    assert any("pair 1-2" in text and "spacing is kept" in text for _, text in trace.events)


def test_cli_names_a_bad_recorded_path(capsys, tmp_path):
    from mjdrive.scenarios.cli import EXIT_BAD_INPUT, main

    argv = ["run", "cf-predict-recorded", "--set", "traffic.recorded=no/such.csv",
            "--duration", "1", "--no-rerun", "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("mjdrive: error: ") and "traffic.recorded" in err
    assert not (tmp_path / "out" / "metrics.json").exists()
