"""The camera-preview, sensor-screen and trace fast paths of issue 15 give, to the last bit,
what the computations they replace give (each reference is the replaced code, written out)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from bus_samples import sensor_sample

from mjdrive.estimation.sensor_screen import SensorScreen
from mjdrive.scenarios.recorded_channels import DEG, record_row
from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import WHEEL_ORDER
from mjdrive.vehicle.camera import CameraConfig, LaneCamera, LaneGeometry
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.profiles import CubicProfile


def _bits_equal(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _profile(rng: np.random.Generator, n: int) -> CubicProfile:
    s = np.cumsum(rng.uniform(5.0, 400.0, n)) - 50.0
    return CubicProfile(s_m=s, coefficients=rng.normal(scale=[0.05, 1e-3, 1e-5, 1e-8], size=(n, 4)))


def _evaluate_reference(profile: CubicProfile, s: np.ndarray, derivative: int) -> np.ndarray:
    """`CubicProfile.evaluate` as it was: the clipped `searchsorted - 1` record index."""
    i = np.maximum(np.searchsorted(profile.s_m, s, side="right") - 1, 0)
    a, b, c, d = profile.coefficients[i].T
    u = s - profile.s_m[i]
    if derivative == 0:
        return a + u * (b + u * (c + u * d))
    return b + u * (2.0 * c + 3.0 * d * u)


@pytest.mark.parametrize("records", [1, 2, 34])
def test_profile_lookup_and_preview_pass_match_the_clipped_searchsorted(records) -> None:
    rng = np.random.default_rng(records)
    profile = _profile(rng, records)
    lo, hi = profile.s_m[0] - 100.0, profile.s_m[-1] + 500.0
    cases = [np.sort(rng.uniform(lo, hi, 200))]
    for start in [lo, *profile.s_m, *rng.uniform(lo, hi, 300)]:  # on a record start, inside
        cases.append(start + np.linspace(0.0, rng.uniform(1.0, 120.0), 16))
    cases.append(np.full(16, profile.s_m[-1]))
    for s in cases:
        value, slope = profile.values_and_slopes(s)
        assert _bits_equal(value, _evaluate_reference(profile, s, 0))
        assert _bits_equal(slope, _evaluate_reference(profile, s, 1))
        assert _bits_equal(profile.evaluate(s), value)
        assert _bits_equal(profile.evaluate(s, 1), slope)


def test_plan_view_knot_is_the_clipped_searchsorted() -> None:
    pv = PlanView(
        [
            Segment("line", 120.0, 0.0, 0.0),
            Segment("spiral", 80.0, 0.0, 0.004),
            Segment("arc", 300.0, 0.004, 0.004),
            Segment("spiral", 60.0, 0.004, -0.002),
        ]
    )
    knots = pv._ks
    s = np.concatenate([[-10.0, 0.0], knots, np.random.default_rng(2).uniform(-5, 600, 500)])
    i, u = pv._knot(s)
    reference = np.maximum(np.searchsorted(knots, s, side="right") - 1, 0)
    np.testing.assert_array_equal(i, reference)
    assert _bits_equal(u, s - knots[reference])


def test_camera_noise_is_the_three_vector_recursion() -> None:
    config = CameraConfig().scaled(1.7)
    camera = LaneCamera(
        road=SimpleNamespace(length_m=1000.0),
        lane=LaneGeometry(centre_offset_m=0.0, width_m=3.5),
        config=config,
        rng=np.random.default_rng(11),
    )
    rng = np.random.default_rng(11)  # the reference: the replaced numpy recursion
    std = np.array(
        [config.offset_noise_std_m, config.heading_noise_std_rad, config.curvature_noise_std_1pm]
    )
    times = np.cumsum(np.r_[0.0, np.full(50, 0.05), 0.1, 0.05, np.full(20, 0.033)])
    noise = None
    for k, t in enumerate(times):
        if noise is None:
            noise = std * rng.standard_normal(3)
        else:
            decay = np.exp(-(t - times[k - 1]) / config.noise_correlation_s)
            noise = decay * noise + (std * np.sqrt(1.0 - decay**2)) * rng.standard_normal(3)
        got = camera._correlated_noise(float(t))
        assert all(type(v) is float for v in got)
        assert _bits_equal(got, noise)


def _outliers_reference(wheels: list[float]) -> list[int]:
    """The replaced per-wheel loop over the sorted four (all finite)."""
    _, low, high, _ = sorted(wheels)
    bad = [
        i
        for i, w in enumerate(wheels)
        if abs(w - (high if w < high else low)) > 2.0 + 0.1 * abs(high if w < high else low)
    ]
    return bad if len(bad) == 1 else []


def test_wheel_spread_shortcut_agrees_at_the_tolerance_edge() -> None:
    """Spreads just inside, at and just outside the tolerance, where the shortcut must not
    clear a wheel the loop would flag."""
    rng = np.random.default_rng(7)
    flagged = 0
    for _ in range(3000):
        base = float(rng.uniform(-30.0, 30.0))
        tol = 2.0 + 0.1 * abs(base)
        wheels = [base, base, base, base]
        k = int(rng.integers(4))
        wheels[k] = base + float(rng.choice([-1.0, 1.0])) * tol * (1.0 + rng.normal(scale=1e-15))
        if rng.random() < 0.5:
            wheels[int(rng.integers(4))] += float(rng.normal(scale=0.3))
        screen = SensorScreen()
        screen.screen(sensor_sample(wheel_speed_mps=np.array(wheels)))
        bad = _outliers_reference(wheels)
        expected = [f"wheel_speed {WHEEL_ORDER[i]} implausible" for i in bad]
        assert [f for f in screen.flags if "implausible" in f] == expected
        flagged += bool(expected)
    assert 100 < flagged < 2900  # both sides of the edge were tried


def test_trace_row_keeps_a_repeated_channel_first_place_last_value() -> None:
    trace = Trace()
    for i in range(3):
        trace.begin_row(float(i))
        trace.scalar("a", i)
        trace.scalars(("b", "a", "c"), (10 * i, 100 * i, -i))
        trace.pair("grade_deg", estimate=i + 0.5, truth=i)
        if i == 1:
            trace.pair("bank_deg", estimate=1.0, truth=2.0, std=0.1)
    assert np.isnan(trace.column("a")[-1])  # the open row reads NaN until it is closed
    trace.finish()
    np.testing.assert_array_equal(trace.column("a"), [0.0, 100.0, 200.0])
    np.testing.assert_array_equal(trace.column("c"), [0.0, -1.0, -2.0])
    np.testing.assert_array_equal(trace.column("pairs/grade_deg/estimate"), [0.5, 1.5, 2.5])
    np.testing.assert_array_equal(trace.column("pairs/bank_deg/std"), [np.nan, 0.1, np.nan])
    assert "pairs/grade_deg/std" not in trace
    assert trace.names() == sorted(
        ["a", "b", "c", *(f"pairs/{n}" for n in ("grade_deg/estimate", "grade_deg/truth"))]
        + [f"pairs/bank_deg/{k}" for k in ("estimate", "truth", "std")]
    )
    assert trace.nbytes() == 8 * (3 + 3 * 5 + 3 + 3)  # times, values, row numbers
    with pytest.raises(ValueError, match="2 names for 3 values"):
        trace.scalars(("x", "y"), (1.0, 2.0, 3.0))


_TRUTH_FIELDS = (
    "time_s", "station_m", "lateral_offset_m", "heading_error_rad", "x_m", "y_m", "z_m",
    "speed_mps", "ax_mps2", "ay_mps2", "road_wheel_angle_rad", "engine_speed_radps",
    "fuel_rate_gps", "road_grade_rad", "road_bank_rad", "roll_rad", "vx_mps", "vy_mps",
    "yaw_rate_radps", "sideslip_rad",
)  # fmt: skip
_ESTIMATE_FIELDS = ("grade_rad", "bank_rad", "roll_rad", "vx_mps", "vy_mps", "yaw_rate_radps")


def test_record_row_writes_each_channel_as_its_own_call_did() -> None:
    """The grouped `record_row` against the channel-by-channel log it replaced."""
    rng = np.random.default_rng(4)
    v = iter(rng.normal(size=200).tolist())
    truth = SimpleNamespace(
        **{f: next(v) for f in _TRUTH_FIELDS},
        gear=3,
        wheel_normal_load_n=rng.uniform(3e3, 5e3, 4),
    )
    estimate = SimpleNamespace(
        **{f: next(v) for f in _ESTIMATE_FIELDS},
        sideslip_rad=next(v),
        std={"grade_rad": 0.01, "vx_mps": 0.2, "vy_mps": 0.1, "bankroll_rad": 0.03},
        innovation={"ax": 0.5, "yaw_rate": 0.02},
        innovation_std={"ax": 0.1},
    )
    sample = sensor_sample(wheel_speed_mps=np.array([20.0, np.nan, 21.0, 22.0]))
    command = SimpleNamespace(road_wheel_angle_rad=0.01, throttle=0.2, brake_pressure_bar=0.0)
    lane = LaneGeometry(centre_offset_m=1.5, width_m=3.5)
    trace = Trace()
    record_row(
        trace=trace,
        truth=truth,
        sample=sample,
        estimate=estimate,
        command=command,
        accel_cmd_mps2=0.3,
        lateral_details={"solve_ms": 0.2, "fallback": 0.0},
        lane=lane,
        pose=None,
        steering_ratio=15.0,
    )
    trace.finish()
    got = {name: trace.column(name)[0] for name in trace.names()}
    speed2 = estimate.vx_mps**2 + estimate.vy_mps**2
    expected = {
        "truth/lateral_offset_m": truth.lateral_offset_m - 1.5,
        "truth/steering_wheel_deg": truth.road_wheel_angle_rad * 15.0 * DEG,
        "truth/gear": 3.0,
        "truth/normal_load_2_n": truth.wheel_normal_load_n[2],
        "sensors/wheel_speed_mean_kph": 21.0 * 3.6,
        "commands/throttle": 0.2,
        "commands/acceleration_mps2": 0.3,
        "control/solve_ms": 0.2,
        "pairs/grade_deg/estimate": estimate.grade_rad * DEG,
        "pairs/grade_deg/truth": truth.road_grade_rad * DEG,
        "pairs/grade_deg/std": 0.01 * DEG,
        "pairs/bank_deg/std": math.nan,
        "pairs/bank_plus_roll_deg/std": 0.03 * DEG,
        "pairs/vy_mps/std": 0.1,
        "pairs/sideslip_deg/estimate": estimate.sideslip_rad * DEG,
        "pairs/sideslip_deg/std": DEG
        * math.hypot(estimate.vy_mps * 0.2, estimate.vx_mps * 0.1)
        / speed2,
        "innovations/ax_mps2/value": 0.5,
        "innovations/ax_mps2/plus_3sigma": 3.0 * 1.0 * 0.1,
        "innovations/yaw_rate_degps/value": DEG * 0.02,
        "innovations/yaw_rate_degps/minus_3sigma": math.nan,
    }
    for name, value in expected.items():
        assert _bits_equal(got[name], value), name
    assert len(got) == 14 + 4 + 7 + 4 + 2 + 3 * 8 + 3 * 2
