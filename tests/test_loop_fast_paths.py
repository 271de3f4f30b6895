"""The per-tick fast paths of issue 15 give what the plain computations they replace give.

Each fast path (plain floats instead of numpy calls, a table instead of a recomputation)
is held here to its reference on random inputs, to the last bit.
"""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from bus_samples import sensor_sample

from mjdrive.control.lane_keeping import _clip
from mjdrive.estimation.estimate_builder import STD_KEYS, build_estimate
from mjdrive.estimation.sample_average import SampleAverager
from mjdrive.estimation.sensor_screen import SensorScreen
from mjdrive.scenarios.recorded_channels import _nanmean
from mjdrive.scenarios.run_state import finite_mean
from mjdrive.scenarios.schedule import MultiRateSchedule
from mjdrive.scenarios.trace import Trace
from mjdrive.vehicle.bus import WHEEL_ORDER, SensorSample
from mjdrive.vehicle.camera import CameraConfig, LaneCamera, LaneGeometry
from mjdrive.world.superelevation import design_bank_rad, design_superelevation_rate


def _sample(wheels) -> SensorSample:
    return sensor_sample(
        specific_force_mps2=np.array([0.1, 0.2, 9.8]),
        yaw_rate_radps=0.01,
        wheel_speed_mps=np.asarray(wheels, dtype=float),
        engine_speed_radps=100.0,
        turbine_speed_radps=100.0,
        gear=3,
    )


def _outlier_reference(wheels: list[float]) -> list[int]:
    """The rule of the module docstring with `statistics.median` of the other three."""
    bad = []
    for i in range(4):
        others = [w for j, w in enumerate(wheels) if j != i and math.isfinite(w)]
        if len(others) < 2 or not math.isfinite(wheels[i]):
            continue
        ref = statistics.median(others)
        if abs(wheels[i] - ref) > 2.0 + 0.1 * abs(ref):
            bad.append(i)
    return bad if len(bad) == 1 else []


def test_wheel_outlier_from_one_sort_matches_the_median_of_the_others() -> None:
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(3000):
        wheels = (20.0 + rng.normal(size=4)).round(int(rng.integers(0, 3))).tolist()
        if rng.random() < 0.3:
            wheels[int(rng.integers(4))] = float(rng.choice([0.0, 40.0, 23.5]))
        if rng.random() < 0.1:
            wheels[int(rng.integers(4))] = math.nan
        screen = SensorScreen()
        screen.screen(_sample(wheels))
        expected = [f"wheel_speed {WHEEL_ORDER[i]} implausible" for i in _outlier_reference(wheels)]
        assert [f for f in screen.flags if "implausible" in f] == expected
        seen += bool(expected)
    assert seen > 100  # the rule fired often enough to be tested


def test_schedule_table_matches_the_modulo_rule() -> None:
    schedule = MultiRateSchedule.build(
        physics_step_s=0.002,
        rates_hz={"a": 100.0, "b": 20.0, "c": 50.0, "d": 10.0, "e": 25.0},
    )
    for tick in [*range(500), 10**6 + 7]:
        phase = tick * schedule.tick_steps
        expected = {n: phase % s == 0 for n, s in schedule.period_steps.items()}
        assert schedule.due_at(tick) == expected
    schedule.due_at(3)["a"] = False  # a caller's edit does not reach the table
    assert schedule.due_at(3)["a"] is True


def test_trace_rows_with_changing_channels_stay_aligned() -> None:
    rng = np.random.default_rng(1)
    trace, expected = Trace(), {n: [] for n in "abcd"}
    for row in range(300):
        trace.begin_row(0.05 * row)
        names = "abcd" if rng.random() < 0.7 else "".join(n for n in "abcd" if rng.random() < 0.5)
        for name in expected:
            if name in names:
                value = float(rng.normal())
                trace.scalar(name, value)
                expected[name].append(value)
            else:
                expected[name].append(math.nan)
    trace.finish()
    for name, values in expected.items():
        if name in trace:
            np.testing.assert_array_equal(trace.column(name), values)


def test_plain_float_helpers_match_numpy() -> None:
    rng = np.random.default_rng(2)
    for _ in range(2000):
        x = rng.normal(size=4) * 30.0
        x[rng.random(4) < 0.15] = math.nan
        x[rng.random(4) < 0.05] = math.inf
        finite = [float(v) for v in x if math.isfinite(v)]
        total = 0.0
        for v in finite:  # in order
            total += v
        assert finite_mean(x) == (total / len(finite) if finite else 0.0)
        if not np.all(np.isnan(x)):
            assert _nanmean(x) == float(np.nanmean(x)) or (
                math.isnan(_nanmean(x)) and math.isnan(float(np.nanmean(x)))
            )
        v, low, high = (float(a) for a in rng.normal(size=3))
        for value in (v, low, high, math.nan, -0.0):
            got, want = _clip(value, low, high), float(np.clip(value, low, high))
            assert got == want or (math.isnan(got) and math.isnan(want))
            assert math.copysign(1.0, got) == math.copysign(1.0, want)
    assert math.isnan(_nanmean([math.nan] * 4))


def test_design_bank_matches_the_per_point_rate() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        kappa = rng.normal(size=40) * 10.0 ** rng.uniform(-4, -2)
        kappa[rng.random(40) < 0.3] = 0.0
        speed, e_max = float(rng.uniform(40, 120) / 3.6), float(rng.choice([0.06, 0.08, 0.1]))
        expected = [
            -math.copysign(math.atan(design_superelevation_rate(1 / abs(k), speed, e_max)), k)
            if k != 0.0
            else 0.0
            for k in kappa
        ]
        np.testing.assert_array_equal(design_bank_rad(kappa, speed, e_max), expected)
    assert design_bank_rad(np.float64(0.0), 27.0).shape == ()


def test_camera_preview_distances_are_linspace() -> None:
    class _Road:
        length_m = 1000.0

    camera = LaneCamera(
        road=_Road(),
        lane=LaneGeometry(centre_offset_m=0.0, width_m=3.5),
        config=CameraConfig(),
        rng=np.random.default_rng(0),
    )
    for horizon in [30.0, 83.33333333333333, *np.random.default_rng(5).uniform(30, 300, 500)]:
        np.testing.assert_array_equal(
            camera._distances(float(horizon)), np.linspace(0.0, float(horizon), 16)
        )


def test_estimate_stds_are_numpy_square_roots() -> None:
    rng = np.random.default_rng(6)
    long_p, lat_p = np.diag(rng.uniform(0, 1, 5)), np.diag(rng.uniform(0, 1, 6))
    lat_p[2, 2] = -1e-12  # a slightly negative bank variance gives NaN, as np.sqrt does
    estimate = build_estimate(
        time_s=1.0,
        long_x=rng.normal(size=5),
        long_P=long_p,
        lat_x=rng.normal(size=6),
        lat_P=lat_p,
        lumped=False,
        gyro_bias=(0.0, 0.0),
        up_long=None,
        up_lat=None,
        skipped=(),
        valid=True,
        reinitialised=False,
    )
    with np.errstate(invalid="ignore"):
        expected = np.sqrt(np.concatenate([long_p.diagonal(), lat_p.diagonal()]))
    keys = [*STD_KEYS[:5], "vy_mps", "yaw_rate_radps", "bank_rad"]
    np.testing.assert_array_equal([estimate.std[k] for k in keys], expected[:8])
    assert math.isnan(estimate.std["bank_rad"])


def test_estimate_vy_with_the_bank_rotation_is_the_transformed_state() -> None:
    """`bank_height_m` h: the estimate's vy and its std are those of T x and T P T^T with
    T = I + h e_vy e_p^T (docs/dual-ukf.md §12), every other entry as without it (BLAS may fuse
    the products' multiply-adds: equal to the last bits only)."""
    rng = np.random.default_rng(8)
    for _ in range(300):
        a = rng.normal(size=(6, 6))
        lat_p = a @ a.T * rng.choice([1e-6, 1e-3, 1.0])
        lat_x, h = rng.normal(size=6), rng.uniform(0.3, 0.8)
        kwargs = dict(
            time_s=1.0, long_x=np.zeros(5), long_P=np.eye(5), lumped=False, gyro_bias=(0.0, 0.0),
            up_long=None, up_lat=None, skipped=(), valid=True, reinitialised=False,
        )  # fmt: skip
        T = np.eye(6)
        T[0, 3] = h
        expected = build_estimate(lat_x=T @ lat_x, lat_P=T @ lat_p @ T.T, **kwargs)
        got = build_estimate(lat_x=lat_x, lat_P=lat_p, bank_height_m=h, **kwargs)
        assert got.vy_mps == expected.vy_mps
        assert got.std["vy_mps"] == pytest.approx(expected.std["vy_mps"], rel=1e-14)
        assert got.sideslip_rad == expected.sideslip_rad
        others = [k for k in expected.std if k != "vy_mps"]
        assert [got.std[k] for k in others] == [expected.std[k] for k in others]
        for name in ("yaw_rate_radps", "bank_rad", "roll_rad", "roll_rate_radps"):
            assert getattr(got, name) == getattr(expected, name)


def test_add_and_take_is_add_then_take() -> None:
    rng = np.random.default_rng(7)
    for _ in range(500):
        samples = []
        for _ in range(int(rng.integers(1, 4))):
            wheels = rng.normal(size=4) * 20.0
            wheels[rng.random(4) < 0.2] = math.nan
            wheels[rng.random(4) < 0.1] = -0.0
            samples.append(_sample(wheels))
        a, b = SampleAverager(), SampleAverager()
        for s in samples:
            a.add(s)
        expected = a.take()
        for s in samples[:-1]:
            b.add(s)
        got = b.add_and_take(samples[-1])
        assert [math.copysign(1.0, v) for v in got] == [math.copysign(1.0, v) for v in expected]
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(b.take(), a.take())  # both fresh again
