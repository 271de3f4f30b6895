"""The dual UKF on synthetic drives (tests/synthetic_drive.py): grade, bank and roll recovery,
ablations, missing samples, divergence and re-initialisation, start-up, an hour of driving."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pytest
from synthetic_drive import RoadProfile, SensorNoise, simulate

from mjdrive.estimation.drive_force import DriveForceModel
from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
from mjdrive.estimation.gyro_bias import YawRateBiasObserver
from mjdrive.models.params import load_vehicle


@pytest.fixture(scope="module")
def params():
    return load_vehicle("sedan")


@pytest.fixture(scope="module")
def drive(params):
    """70 s at 25 m/s on a rolling, banked road, weaving, with a braking episode at 40-52 s."""
    return simulate(params, duration_s=70.0, rng=np.random.default_rng(7))


def _run(params, samples, config=None):
    estimator = DualUkf(params, config or DualUkfConfig())
    return estimator, [estimator.step(s) for s in samples]


def _errors_deg(drive, estimates, after_s=10.0):
    t = drive.column("time_s")
    keep = t >= after_s

    def est(name):
        return np.array([getattr(e, name) for e in estimates])

    out = {}
    for name in ("grade_rad", "bank_rad", "roll_rad"):
        out[name] = np.degrees(est(name) - drive.column(name))[keep]
    truth_bankroll = drive.column("bank_rad") + drive.column("roll_rad")
    out["bankroll"] = np.degrees(est("bank_rad") + est("roll_rad") - truth_bankroll)[keep]
    return out


def _summary(errors):
    return {k: (round(float(v.mean()), 3), round(float(v.std()), 3)) for k, v in errors.items()}


@pytest.fixture(scope="module")
def full_run(params, drive):
    return _run(params, drive.samples)


@pytest.mark.slow
def test_recovers_grade_bank_and_roll(drive, full_run):
    """Targets of issue 5 (judged later on the MuJoCo plant) with the default sensor noise."""
    estimator, estimates = full_run
    errors = _errors_deg(drive, estimates)
    print("dual UKF errors (mean, std) deg:", _summary(errors))
    assert abs(errors["grade_rad"].mean()) <= 0.05
    assert errors["grade_rad"].std() <= 0.2
    assert errors["bank_rad"].std() <= 0.3
    assert errors["roll_rad"].std() <= 0.2
    assert errors["bankroll"].std() <= 0.3
    # the truth varies far more than the error: the estimate tracks, not a constant
    assert np.degrees(drive.column("bank_rad")).std() > 1.5
    assert estimator.reinitialisations == 0
    t = drive.column("time_s")
    assert all(e.valid for e, ti in zip(estimates, t, strict=True) if ti >= 2.0)
    vx_err = np.array([e.vx_mps for e in estimates]) - drive.column("vx_mps")
    yaw_err = np.array([e.yaw_rate_radps for e in estimates]) - drive.column("yaw_rate_radps")
    assert np.sqrt(np.mean(vx_err[t > 10] ** 2)) < 0.05
    assert np.sqrt(np.mean(yaw_err[t > 10] ** 2)) < 0.002


@pytest.mark.slow
def test_reported_std_and_innovations_are_consistent(drive, full_run):
    """The 1-sigma values bound the actual errors (not over-confident); innovations are
    reported with their std for every channel."""
    _, estimates = full_run
    errors = _errors_deg(drive, estimates)
    late = estimates[-1]
    assert math.degrees(late.std["grade_rad"]) >= 0.7 * errors["grade_rad"].std()
    assert math.degrees(late.std["bank_rad"]) >= 0.7 * errors["bank_rad"].std()
    assert set(late.innovation) == {"vx_wheel", "ax", "force_model", "ay", "yaw_rate"}
    sensors = ("vx_wheel", "ax", "ay", "yaw_rate")  # force_model's R is deliberately wide
    normalised = np.array(
        [[e.innovation[k] / e.innovation_std[k] for k in sensors] for e in estimates[10:]]
    )
    rms = np.sqrt(np.nanmean(normalised**2, axis=0))
    assert np.all(rms < 1.5) and np.all(rms > 0.2)
    force = np.array([e.innovation["force_model"] for e in estimates])
    assert np.isfinite(force).mean() > 0.5  # used in steady gear most of the drive


@pytest.mark.slow
def test_ablations_lumped_bank_roll_and_uncoupled_grade(params, drive, full_run):
    """Without a roll state the body roll is read as bank (the prior work the thesis improves
    on); holding grade at zero in the lateral filter changes the estimate only slightly."""
    full = _errors_deg(drive, full_run[1])
    _, lumped_est = _run(params, drive.samples, DualUkfConfig(lumped_bank_roll=True))
    lumped = _errors_deg(drive, lumped_est)
    _, uncoupled_est = _run(params, drive.samples, DualUkfConfig(couple_grade=False))
    uncoupled = _errors_deg(drive, uncoupled_est)
    print("lumped:", _summary(lumped), "uncoupled:", _summary(uncoupled))
    assert lumped["bank_rad"].std() > 3.0 * full["bank_rad"].std()
    assert all(e.roll_rad == 0.0 for e in lumped_est)
    assert uncoupled["bank_rad"].std() >= 0.9 * full["bank_rad"].std()
    assert uncoupled["bank_rad"].std() < 0.3


@pytest.mark.slow
def test_sensor_biases_are_estimated(params):
    """Constant biases of ax (0.1 m/s^2, read as 0.58 deg of grade) and of the yaw gyro
    (0.2 deg/s, read as about 0.5 deg of bank at 25 m/s) are estimated against the force model
    and the rear wheel-speed difference, and removed from grade and bank."""
    biased = simulate(
        params,
        duration_s=80.0,
        rng=np.random.default_rng(8),
        noise=SensorNoise(accel_bias_mps2=(0.1, 0.0), yaw_rate_bias_radps=math.radians(0.2)),
    )
    _, estimates = _run(params, biased.samples)
    errors = _errors_deg(biased, estimates, after_s=30.0)
    last = estimates[-1]
    print("biased sensors:", _summary(errors), last.ax_bias_mps2, last.yaw_rate_bias_radps)
    assert abs(errors["grade_rad"].mean()) <= 0.05
    assert abs(errors["bank_rad"].mean()) <= 0.1
    assert errors["grade_rad"].std() <= 0.2 and errors["bank_rad"].std() <= 0.3
    assert last.ax_bias_mps2 == pytest.approx(0.1, abs=0.02)
    assert last.yaw_rate_bias_radps == pytest.approx(math.radians(0.2), abs=math.radians(0.05))
    assert last.std["ax_bias_mps2"] < 0.05 and last.std["yaw_rate_bias_radps"] < 0.002


@pytest.mark.slow
def test_four_times_the_sensor_noise_degrades_gracefully(params):
    """The noise sweep's worst case (x4 of the assumed noise): larger errors, no divergence and
    no bias lock-in (the gyro-bias gate adapts to the wheel-speed noise; a fixed gate locked the
    bank 0.66 deg off). At this noise the gyro-bias average itself still carries ~0.2 deg of bank
    error after 60 s."""
    noisy = simulate(
        params, duration_s=60.0, rng=np.random.default_rng(12), noise=SensorNoise(scale=4.0)
    )
    estimator, estimates = _run(params, noisy.samples)
    errors = _errors_deg(noisy, estimates)
    print("noise x4:", _summary(errors))
    assert estimator.reinitialisations == 0
    assert abs(errors["bank_rad"].mean()) < 0.35 and errors["bank_rad"].std() < 0.6
    assert abs(errors["grade_rad"].mean()) < 0.1 and errors["grade_rad"].std() < 0.4


def test_estimate_beyond_physical_bounds_reinitialises(params, drive, caplog):
    """A state pushed beyond the road-angle bound (a numerical blow-up) is re-initialised at the
    next step instead of being published."""
    estimator = DualUkf(params)
    for s in drive.samples[:500]:
        estimator.step(s)
    long_filter, _ = estimator.filters
    long_filter.x[2] = math.radians(40.0)
    with caplog.at_level(logging.WARNING, logger="mjdrive.estimation.dual_ukf"):
        e = estimator.step(drive.samples[500])
        e = estimator.step(drive.samples[501])
    assert e.reinitialised and not e.valid
    assert abs(math.degrees(e.grade_rad)) < 15.0
    assert any("longitudinal filter diverged" in r.message for r in caplog.records)


@pytest.mark.slow
def test_missing_and_nan_samples_are_skipped_and_flagged(params, drive):
    samples = list(drive.samples)
    rng = np.random.default_rng(3)
    bursts = {"ax": [], "wheels": [], "steer": []}
    for start in rng.integers(1000, len(samples) - 20, 12):
        kind = ["ax", "wheels", "steer"][start % 3]
        bursts[kind].append(int(start))
        for i in range(start, start + 10):  # 0.1 s bursts: whole filter steps lose the channel
            s = samples[i]
            if kind == "ax":
                force = s.specific_force_mps2.copy()
                force[0] = np.nan
                samples[i] = dataclasses.replace(s, specific_force_mps2=force)
            elif kind == "wheels":
                samples[i] = dataclasses.replace(s, wheel_speed_mps=np.full(4, np.nan))
            else:
                samples[i] = dataclasses.replace(s, steering_wheel_angle_rad=math.nan)
    _, estimates = _run(params, samples)
    values = np.array([[e.grade_rad, e.bank_rad, e.roll_rad, e.vx_mps] for e in estimates])
    assert np.all(np.isfinite(values))
    flagged = {name for e in estimates for name in e.skipped}
    assert {"ax", "vx_wheel", "steering"} <= flagged
    for start in bursts["ax"]:
        assert any("ax" in estimates[i].skipped for i in range(start, start + 10))
    errors = _errors_deg(drive, estimates)
    assert errors["grade_rad"].std() <= 0.25 and errors["bank_rad"].std() <= 0.35


def _yaw_step(drive):
    """The drive's samples with a +0.3 rad/s yaw-rate sensor fault from 30 to 34 s."""
    return [
        dataclasses.replace(s, yaw_rate_radps=s.yaw_rate_radps + 0.3)
        if 30.0 <= s.time_s < 34.0
        else s
        for s in drive.samples
    ]


@pytest.mark.slow
def test_divergence_triggers_a_logged_reinitialisation(params, drive, caplog):
    """A yaw-rate sensor fault (+0.3 rad/s for 4 s) drives the lateral NIS far outside its
    covariance; the filter re-initialises from the current samples and recovers afterwards.
    The innovation gate (which would reject the fault instead: the next test) is off here, so
    the divergence detector behind it is what is tested."""
    samples = _yaw_step(drive)
    with caplog.at_level(logging.WARNING, logger="mjdrive.estimation.dual_ukf"):
        estimator, estimates = _run(params, samples, DualUkfConfig(innovation_gate_sigma=0.0))
    assert estimator.reinitialisations >= 1
    assert any("re-initialised" in r.message for r in caplog.records)
    reinit_times = [e.time_s for e in estimates if e.reinitialised]
    assert reinit_times and 30.0 <= reinit_times[0] <= 34.0
    assert not estimates[[e.time_s for e in estimates].index(reinit_times[0])].valid
    errors = _errors_deg(drive, estimates, after_s=42.0)
    assert errors["bank_rad"].std() <= 0.3 and abs(errors["bank_rad"].mean()) <= 0.3


def test_start_up_at_rest_on_a_slope(params):
    """From the first sample of a car at rest, grade and bank come from gravity at once."""
    road = RoadProfile(
        grade_offset_rad=math.radians(4.0),
        grade_amp_rad=0.0,
        bank_offset_rad=math.radians(-3.0),
        bank_amp_rad=0.0,
    )
    rest = simulate(
        params,
        duration_s=6.0,
        rng=np.random.default_rng(5),
        road=road,
        steer=lambda t: 0.0,
        speed=lambda t: 0.0,
        v0_mps=0.0,
    )
    settled = 200  # the truth starts with unloaded tyres: feed the estimator from t = 2 s
    _, estimates = _run(params, rest.samples[settled:])
    first = estimates[0]
    assert not first.valid
    assert math.degrees(first.grade_rad) == pytest.approx(4.0, abs=0.5)
    truth_total = rest.column("bank_rad")[settled] + rest.column("roll_rad")[settled]
    assert math.degrees(first.bank_rad + first.roll_rad) == pytest.approx(
        math.degrees(truth_total), abs=0.5
    )
    last = estimates[-1]
    assert last.valid
    assert math.degrees(last.grade_rad) == pytest.approx(4.0, abs=0.15)
    assert math.degrees(last.bank_rad) == pytest.approx(-3.0, abs=0.3)


def test_filters_run_every_step_on_averaged_sample_pairs(params, drive):
    estimator = DualUkf(params)
    times = []
    for s in drive.samples[:201]:
        e = estimator.step(s)
        if not times or e.time_s != times[-1]:
            times.append(e.time_s)
    assert np.allclose(np.diff(times), 0.02)
    assert len(times) == 101


@pytest.mark.slow
def test_covariance_stays_symmetric_positive_definite_for_an_hour(params):
    """An hour of driving at a coarse 0.2 s filter step (noise scaled to the step, to keep the
    test fast), checking both covariances after every step."""
    hour = simulate(
        params,
        duration_s=3600.0,
        rng=np.random.default_rng(11),
        sample_s=0.2,
        substeps=10,
        noise=SensorNoise(scale=1.0 / math.sqrt(20.0)),  # 100 Hz noise averaged to 5 Hz
    )
    base = DualUkfConfig()
    k = math.sqrt(0.2 / base.step_s)
    config = dataclasses.replace(
        base,
        step_s=0.2,
        q_long_std=tuple(q * k for q in base.q_long_std),
        q_lat_std=tuple(q * k for q in base.q_lat_std),
    )
    estimator = DualUkf(params, config)
    worst = math.inf
    for s in hour.samples:
        estimator.step(s)
        for f in estimator.filters:
            assert np.array_equal(f.P, f.P.T)
            worst = min(worst, float(np.linalg.eigvalsh(f.P)[0]))
    assert worst > 0.0
    assert estimator.reinitialisations == 0
    assert sum(f.covariance_repairs for f in estimator.filters) == 0
    e = estimator.estimate
    assert abs(math.degrees(e.grade_rad - hour.column("grade_rad")[-1])) < 0.5


def test_yaw_rate_bias_observer():
    """Gyro minus the rear wheel-speed yaw rate, averaged: converges to the bias through noise."""
    rng = np.random.default_rng(9)
    observer = YawRateBiasObserver(track_rear_m=1.62, time_constant_s=60.0)
    assert observer.std_radps == math.inf
    for k in range(5000):
        r = 0.1 * math.sin(0.05 * k)
        left, right = 25.0 - 0.81 * r, 25.0 + 0.81 * r
        observer.update(
            gyro_radps=r + 0.004 + rng.normal(0.0, 0.0035),
            rear_left_mps=left + rng.normal(0.0, 0.02),
            rear_right_mps=right + rng.normal(0.0, 0.02),
            dt=0.02,
        )
    assert observer.bias_radps == pytest.approx(0.004, abs=3 * observer.std_radps)
    assert observer.std_radps < 0.001
    observer.update(gyro_radps=math.nan, rear_left_mps=25.0, rear_right_mps=25.0, dt=0.02)
    assert math.isfinite(observer.bias_radps)
    before = observer.bias_radps
    observer.update(gyro_radps=0.3, rear_left_mps=25.0, rear_right_mps=25.0, dt=0.02)  # a fault
    assert observer.bias_radps == before and observer.rejected == 1
    at_rest = YawRateBiasObserver(track_rear_m=1.62)
    at_rest.start_at_rest(0.003)
    assert at_rest.bias_radps == 0.003


def test_gear_from_turbine_speed_and_lockup(params):
    model = DriveForceModel.from_params(params)
    pt = params.powertrain
    v = 20.0
    turbine = v / params.tire.radius_m * pt.gear_ratios[3] * pt.final_drive_ratio
    assert model.gear(reported=-1, turbine_speed_radps=turbine, wheel_speed_mps=v) == 4
    assert model.gear(reported=5, turbine_speed_radps=turbine, wheel_speed_mps=v) == 5
    assert model.gear(reported=-1, turbine_speed_radps=1.5 * turbine, wheel_speed_mps=v) == 0
    assert model.locked(engine_speed_radps=turbine, turbine_speed_radps=turbine)
    assert not model.locked(engine_speed_radps=1.2 * turbine, turbine_speed_radps=turbine)


def test_time_going_backwards_is_an_error(params, drive):
    estimator = DualUkf(params)
    for s in drive.samples[:10]:
        estimator.step(s)
    with pytest.raises(ValueError, match="time_s must be finite and not go backwards"):
        estimator.step(drive.samples[0])


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="q_lat_std"):
        DualUkfConfig(q_lat_std=(1.0, 2.0))
    with pytest.raises(ValueError, match="step_s"):
        DualUkfConfig(step_s=0.0)


def test_innovation_gate_rejects_a_yaw_rate_step_without_reinitialising(params, drive):
    """The same fault with the gate on (the default): the yaw rate is rejected for the 4 s
    (`gated`, shorter than `gate_accept_s`), nothing re-initialises and bank stays tracked."""
    estimator, estimates = _run(params, _yaw_step(drive))
    assert estimator.reinitialisations == 0
    during = [e for e in estimates if 30.1 <= e.time_s < 34.0]
    assert all("yaw_rate" in e.gated for e in during)
    assert not any(e.gated for e in estimates if e.time_s < 29.9 or e.time_s > 34.1)
    errors = _errors_deg(drive, estimates, after_s=30.0)
    assert errors["bank_rad"].std() <= 0.3 and abs(errors["bank_rad"].mean()) <= 0.3
