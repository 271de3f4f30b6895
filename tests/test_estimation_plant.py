"""The dual UKF's models and the whole estimator against the MuJoCo plant (issue 5).

Model checks: the plant drives on a plane with bank -3 deg and grade +4 % at about 20 m/s,
weaving (+/-1 m/s^2) and changing speed (+/-1 m/s^2), with ideal sensors
(`SensorConfig.noiseless()`); each model function of `estimation/road_models.py` is evaluated
on the plant's true states and compared with the plant's own signal. Tolerances are set by the
modelling simplifications named at each check (observed values in brackets, from this drive).
Scenario checks: a shortened `est-road` and the full `est-flat` through the scenario stack.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.estimation import road_models as rm
from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

DT_S = 0.01
SETTLE_S = 2.0


pytestmark = pytest.mark.slow  # the tests share drives on the MuJoCo plant


@pytest.fixture(scope="module")
def params():
    return load_vehicle("sedan")


@pytest.fixture(scope="module")
def constants(params):
    return rm.ModelConstants.from_params(params)


@pytest.fixture(scope="module")
def drive(params):
    """12 s on the tilted plane; truth, ideal signals and the dual UKF's estimates at 100 Hz."""
    from mjdrive.models.engine_map import load_engine_map
    from mjdrive.vehicle.bus import MotionCommand
    from mjdrive.vehicle.lowlevel import AccelerationTracker
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.sensors import SensorConfig
    from mjdrive.vehicle.validation_cases import make_road

    road = make_road(
        name="tilted-plane",
        plan_view=[{"type": "line", "length_m": 800.0}],
        bank_deg=-3.0,
        grade_pct=4.0,
    )
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(station_m=30.0, speed_mps=20.0),
        sensors=SensorConfig.noiseless(),
        rng=np.random.default_rng(0),
    )
    tracker = AccelerationTracker(params=params, engine_map=load_engine_map(params.powertrain))
    from mjdrive.scenarios.config import resolve_scenario

    calibrated = resolve_scenario("est-road")["estimator"]["config"]  # the plant's pitch arm
    ukf = DualUkf(params, DualUkfConfig(**calibrated))
    n_steps = plant.steps_for_period(DT_S)
    names = ("t", "vx", "vy", "r", "ax", "ay", "roll", "roll_rate", "bank", "grade", "delta")
    names += ("fx", "fy", "gyro", "grade_est", "bank_est", "roll_est")
    rows = []
    for k in range(1200):
        t = k * DT_S
        sample, truth, ideal = plant.sense(), plant.truth(), plant.ideal_signals()
        est = ukf.step(sample)
        rows.append(
            (
                t,
                truth.vx_mps,
                truth.vy_mps,
                truth.yaw_rate_radps,
                truth.ax_mps2,
                truth.ay_mps2,
                truth.roll_rad,
                truth.roll_rate_radps,
                truth.road_bank_rad,
                truth.road_grade_rad,
                truth.road_wheel_angle_rad,
                ideal.specific_force_mps2[0],
                ideal.specific_force_mps2[1],
                ideal.yaw_rate_radps,
                est.grade_rad,
                est.bank_rad,
                est.roll_rad,
            )
        )
        # weave about the lane (a light truth feedback keeps the car on the plane) at 0.5 Hz
        steer = 0.02 * math.sin(math.pi * t) if t > 1.0 else 0.0
        steer -= 0.01 * truth.lateral_offset_m + 0.2 * truth.heading_error_rad
        accel = math.sin(2.0 * math.pi * 0.1 * t)
        command = tracker.command(
            motion=MotionCommand(road_wheel_angle_rad=steer, acceleration_mps2=accel),
            sample=sample,
            dt_s=DT_S,
        )
        plant.step(command, n_steps=n_steps)
    data = dict(zip(names, np.asarray(rows).T, strict=True))
    data["window"] = data["t"] >= SETTLE_S
    return data


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def test_drive_excites_the_models(drive):
    w = drive["window"]
    assert np.ptp(drive["ay"][w]) > 1.5  # weaving, m/s^2
    assert np.ptp(drive["ax"][w]) > 1.2  # speed changes
    assert np.degrees(np.ptp(drive["roll"][w])) > 0.5


def test_lateral_accelerometer_model_matches_plant_imu(drive, constants):
    """`imu_lateral` (corrected eq. 2.28) on true a_y, roll, roll acceleration, bank and grade vs
    the plant's IMU specific force. Neglected: the Coriolis term 2 r h_R roll_rate, the roll axis
    taken at the MuJoCo suspension's roll centre, the truth a_y taken at the reference point
    instead of the roll axis: <= 0.06 m/s^2 (0.021 observed, signal rms 0.84)."""
    d, w = drive, drive["window"]
    roll_acc = np.gradient(d["roll_rate"], d["t"])
    h_r = constants.roll_arm_m
    model = rm.imu_lateral(d["ay"], d["roll"], roll_acc, d["bank"], d["grade"], h_r)
    error = (model - d["fy"])[w]
    assert np.max(np.abs(error)) < 0.06
    # gravity enters through bank + roll: without it the model is off by g sin(3 deg) ~ 0.5
    flat = rm.imu_lateral(d["ay"], d["roll"], roll_acc, 0.0 * d["bank"], d["grade"], h_r)
    assert np.mean(np.abs((flat - d["fy"])[w])) > 0.4


def test_longitudinal_accelerometer_model_matches_plant_imu(drive):
    """`imu_longitudinal` (gravity through grade, body pitch by a static pitch gradient, here
    the plant-calibrated ground arm of est-road) vs the plant's IMU: the pitch lags its static
    value (pitch mode): |mean| <= 0.02, std <= 0.04 m/s^2 (-0.006 / 0.017 observed; with the
    default wheel-centre arm -0.015 / 0.024). 0.02 m/s^2 is 0.12 deg of grade."""
    from mjdrive.scenarios.config import resolve_scenario

    d, w = drive, drive["window"]
    k_p = resolve_scenario("est-road")["estimator"]["config"]["pitch_gradient_radpmps2"]
    model = rm.imu_longitudinal(d["ax"], 0.0, 0.0, d["grade"], k_p, GRAVITY_MPS2)
    error = (model - d["fx"])[w]
    assert abs(np.mean(error)) < 0.02
    assert np.std(error) < 0.04
    # the 4 % grade is g sin(2.29 deg) = 0.39 m/s^2 of the reading
    no_gravity = d["ax"] * (1.0 + GRAVITY_MPS2 * k_p)
    assert abs(np.mean((no_gravity - d["fx"])[w])) > 0.35


def test_yaw_gyro_model_matches_plant_gyro(drive):
    """eq. 2.13 with the road pitch rate of eq. 2.8 (zero grade rate on a plane): exact up to
    the body's own pitch rate on the suspension times sin(roll): <= 1e-3 rad/s (1.4e-4)."""
    d, w = drive, drive["window"]
    model = rm.yaw_gyro(d["r"], d["roll"], d["bank"], 0.0 * d["r"])
    assert np.max(np.abs((model - d["gyro"])[w])) < 1e-3
    assert _rms(d["gyro"][w]) > 0.02  # the car does yaw


def test_linear_tyre_model_matches_plant_lateral_force(drive, constants):
    """eq. 2.20-2.21 (linear, per-axle stiffness) on the true vy, r and road-wheel angle vs the
    plant's road-plane tyre force over mass, a_y + g cos(grade) sin(bank) (eq. 2.19): the plant's
    tyres are nonlinear, load-sensitive and have relaxation: rms error <= 10 % of the signal rms
    (4.7 % observed at +/-1.1 m/s^2)."""
    d, w = drive, drive["window"]
    model = np.array(
        [
            rm.tyre_lateral_specific_force(
                vy,
                r,
                inputs=rm.LateralInputs(road_wheel_angle_rad=delta, vx_mps=vx, grade_rad=grade),
                c=constants,
            )[0]
            for vy, r, delta, vx, grade in zip(
                d["vy"], d["r"], d["delta"], d["vx"], d["grade"], strict=True
            )
        ]
    )
    plant = d["ay"] + GRAVITY_MPS2 * np.cos(d["grade"]) * np.sin(d["bank"])
    assert _rms((model - plant)[w]) < 0.10 * _rms(plant[w])


def test_roll_model_follows_plant_roll(drive, constants):
    """eq. 2.23 (single roll axis, kinematic a_y, linear stiffness and damping from the springs,
    dampers and anti-roll bars) integrated from the plant's roll at 2 s, driven by the plant's
    a_y, bank and grade, vs the plant's roll: rms error <= 25 % of the roll rms and <= 0.08 deg
    (9 % and 0.033 deg observed); the static roll on the bank (0.2 deg) is included."""
    d, w = drive, drive["window"]
    c = constants
    i_eq = c.roll_inertia_eq_kgm2
    k = c.sprung_mass_kg * c.roll_arm_m / i_eq
    start = int(np.argmax(w))
    roll, rate = float(d["roll"][start]), float(d["roll_rate"][start])
    sim = np.empty(len(d["t"]) - start)
    sub = 5
    for j, i in enumerate(range(start, len(d["t"]))):
        sim[j] = roll
        g_cos = GRAVITY_MPS2 * math.cos(d["grade"][i])
        for _ in range(sub):
            acc = (
                -c.roll_stiffness_nmprad / i_eq * roll
                - c.roll_damping_nmsprad / i_eq * rate
                + k * (g_cos * math.sin(roll + d["bank"][i]) + d["ay"][i] * math.cos(roll))
            )
            rate += acc * DT_S / sub
            roll += rate * DT_S / sub
    truth = d["roll"][start:]
    error = sim - truth
    assert _rms(error) < 0.25 * _rms(truth)
    assert math.degrees(_rms(error)) < 0.08


def test_dual_ukf_on_ideal_plant_signals_finds_grade_and_bank(drive):
    """The whole estimator (with the plant's pitch arm) on the noiseless bus: over 6-12 s the
    mean estimates sit on the plane's 2.29 deg grade and -3 deg bank within 0.2 deg and on the
    plant's roll within 0.05 deg (+0.14, -0.02, +0.015 observed; the grade error swings between
    0.01 and 0.26 deg with the +/-1 m/s^2 speed cycle: pitch lag and the force-model ax-bias
    state, which has had 12 s of a one-minute convergence)."""
    d = drive
    late = d["t"] >= 6.0
    for name, truth in (("grade", d["grade"]), ("bank", d["bank"]), ("roll", d["roll"])):
        error = np.degrees(d[f"{name}_est"] - truth)[late]
        assert np.all(np.isfinite(error)), name
        bound = 0.05 if name == "roll" else 0.2
        assert abs(np.mean(error)) < bound, (name, np.mean(error))


# --- scenarios through the stack ---


def _run(name: str, overrides: list[str], tmp_path):
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.outputs import run_scenario

    outputs = run_scenario(resolve_scenario(name, overrides), tmp_path / name, record=False)
    assert outputs.completed
    return outputs.metrics


def test_est_road_shortened_meets_relaxed_bounds(tmp_path):
    """60 s of est-road (curves, grades, superelevation run-offs) with default noise and the
    sensor biases removed (ay and steering biases are indistinguishable from bank, a documented
    -0.3 deg bank offset): the issue's targets relaxed by about 1.5x for the short window."""
    from mjdrive.scenarios.studies.estimation_study import NO_BIAS

    m = _run("est-road", [*NO_BIAS, "duration_s=60.0"], tmp_path)
    assert abs(m["grade_err_mean_deg"]) < 0.1
    assert m["grade_err_std_deg"] < 0.3
    assert abs(m["bank_err_mean_deg"]) < 0.15
    assert m["bank_err_std_deg"] < 0.3
    assert m["bankroll_err_std_deg"] < 0.3
    assert m["roll_err_std_deg"] < 0.1


def test_est_flat_metrics_are_finite_and_small(tmp_path):
    """The Fig. 2.16 manoeuvre (double lane changes at 60 km/h, braking): every contract
    metric exists and is finite; vx, vy, yaw rate, side-slip and roll errors stay small."""
    m = _run("est-flat", [], tmp_path)
    keys = (
        "vx_err_rms_mps",
        "vy_err_rms_mps",
        "yaw_rate_err_rms_degps",
        "sideslip_err_rms_deg",
        "roll_err_rms_deg",
    )
    assert all(math.isfinite(m[k]) for k in keys), {k: m.get(k) for k in keys}
    assert m["peak_ay_mps2"] > 1.5  # the lane changes happened
    assert m["vx_err_rms_mps"] < 0.2
    assert m["vy_err_rms_mps"] < 0.05
    assert m["yaw_rate_err_rms_degps"] < 0.5
    assert m["sideslip_err_rms_deg"] < 0.2
    assert m["roll_err_rms_deg"] < 0.2


# --- study and reproduction plumbing (no plant) ---


def _trace_with_spike(spike_at_s: float):
    """100 s at 20 Hz: a slow ay manoeuvre with noise and one 1.5 m/s^2 seam spike, and a bank
    error that jumps by 1 deg only at the spike."""
    from mjdrive.scenarios.trace import Trace

    trace = Trace()
    rng = np.random.default_rng(3)
    for k in range(2000):
        t = 0.05 * k
        spike = abs(t - spike_at_s) < 0.01
        ay = 2.0 * math.sin(0.3 * t) + 0.03 * rng.standard_normal() + (1.5 if spike else 0.0)
        trace.begin_row(t)
        trace.scalar("sensors/ay_mps2", ay)
        error = 1.0 if spike else 0.01 * rng.standard_normal()
        trace.pair("bank_deg", estimate=error, truth=0.0)
    trace.finish()
    return trace


def test_seam_metrics_remove_only_the_spike_neighbourhood():
    from mjdrive.scenarios.studies.estimation_study import seam_mask, seam_metrics

    trace = _trace_with_spike(50.0)
    keep = seam_mask(trace)
    time = trace.time_s
    assert not keep[np.argmin(np.abs(time - 50.0))]
    assert np.all(keep[np.abs(time - 50.0) > 1.01])
    out = seam_metrics(trace, settle_s=5.0)
    assert out["ay_spike_excluded_fraction"] == pytest.approx(2.0 / 95.0, abs=0.005)
    assert out["bank_err_std_noseam_deg"] < 0.015  # the 1 deg error at the spike is gone


def test_reproduction_rows_judge_targets_from_metrics():
    from mjdrive.scenarios.studies.estimation_rows import rows_from_metrics

    good = {
        "grade_err_mean_deg": 0.01,
        "grade_err_std_deg": 0.1,
        "bankroll_err_mean_deg": -0.3,
        "bankroll_err_std_deg": 0.1,
        "bank_err_mean_deg": -0.3,
        "bank_err_std_deg": 0.1,
        "roll_err_std_deg": 0.02,
    }
    rows = rows_from_metrics("case", good, completed=True)
    assert [r.met for r in rows] == [True, True, None, True, None, True, True]
    bad = {**good, "grade_err_mean_deg": -0.06, "roll_err_std_deg": 0.25}
    met = {r.quantity: r.met for r in rows_from_metrics("case", bad, completed=True)}
    assert met["grade error mean"] is False and met["roll error std"] is False
    interrupted = rows_from_metrics("case", good, completed=False)
    assert not any(r.met for r in interrupted)


def test_estimator_config_table_reaches_the_dual_ukf(params):
    from mjdrive.scenarios.config import ScenarioError, resolve_scenario
    from mjdrive.scenarios.stack import build_estimator

    scenario = resolve_scenario("est-road", ["estimator.config.lumped_bank_roll=true"])
    ukf = build_estimator("dual-ukf", params=params, config=scenario["estimator"]["config"])
    assert ukf.config.lumped_bank_roll and ukf.config.pitch_gradient_radpmps2 == 0.00374
    ukf = build_estimator("dual-ukf", params=params, config={"q_long_std": [1e-3] * 4})
    assert ukf.config.q_long_std == (1e-3,) * 4  # TOML lists become tuples
    with pytest.raises(ScenarioError, match="estimator.config.lumped_bank_rol"):
        build_estimator("dual-ukf", params=params, config={"lumped_bank_rol": True})
