"""The compiled dual-UKF filter step (`estimation.ukf_native`) against the Python reference.

Each case puts one filter in a random state (x, a correlated P, the gate's history), runs the
Python step (`VectorisedUkf.step`: predict, then update with the gate) and the compiled one
from the same state, and compares everything a step produces: state, covariance, innovations
and their 1-sigma, skipped and gated names, NIS, the gate's history and inflation count.
Measurements are drawn near, beyond and far beyond the prediction, with missing components,
so gate rejections, drift inflations and partial updates all occur (counted below).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.estimation import road_models as rm
from mjdrive.estimation import ukf_native
from mjdrive.estimation.dual_ukf import DualUkf, DualUkfConfig
from mjdrive.estimation.innovation_gate import InnovationGate
from mjdrive.estimation.ukf import VectorisedUkf
from mjdrive.models.params import load_vehicle

PARAMS = load_vehicle("sedan")
C = rm.ModelConstants.from_params(PARAMS)
RTOL = 1e-12


@pytest.fixture(scope="module")
def lib():
    kernel = ukf_native.load_kernel()
    require_compiled(kernel is not None, ukf_native.STEM)
    return kernel


def _filter(lib, model: str, n: int, m: int) -> ukf_native.NativeUkf:
    cache: dict = {}

    def lat_system(inputs):
        if cache.get("inputs") is not inputs:
            cache["inputs"], cache["system"] = inputs, rm.lateral_linear_system(inputs=inputs, c=C)
        return cache["system"]

    models = {
        "long": (
            lambda x, *, dt, inputs: rm.longitudinal_process(x, dt=dt, inputs=inputs, c=C),
            lambda x, *, inputs: rm.longitudinal_measurement(x, inputs=inputs, c=C),
        ),
        "lat": (
            lambda x, *, dt, inputs: rm.lateral_process(
                x, dt=dt, inputs=inputs, c=C, system=lat_system(inputs)
            ),
            lambda x, *, inputs: rm.lateral_measurement(
                x, inputs=inputs, c=C, system=lat_system(inputs)
            ),
        ),
        "lumped": (
            lambda x, *, dt, inputs: rm.lumped_process(x, dt=dt, inputs=inputs, c=C),
            lambda x, *, inputs: rm.lumped_measurement(x, inputs=inputs, c=C),
        ),
    }
    cfg = DualUkfConfig()
    fx, hx = models[model]
    names = (rm.LONG_MEASUREMENTS if model == "long" else rm.LAT_MEASUREMENTS)[:m]
    return ukf_native.NativeUkf(
        model=model,
        constants=C,
        lib=lib,
        fx=fx,
        hx=hx,
        x0=np.zeros(n),
        P0=np.eye(n),
        Q=np.diag(np.square(np.linspace(1e-3, 2e-2, n))),
        R=np.diag(np.square(np.linspace(0.02, 0.08, m))),
        alpha=cfg.alpha,
        beta=cfg.beta,
        kappa=cfg.kappa,
        measurement_names=names,
    )


STATE_STD = {
    "long": [8.0, 1.0, 0.05, 0.01, 0.05],
    "lat": [0.3, 0.2, 0.05, 0.02, 0.02, 0.05],
    "lumped": [0.3, 0.2, 0.05, 0.02],
}


def _random_case(rng, model: str, n: int):
    std = np.array(STATE_STD[model][:n])
    x = rng.standard_normal(n) * std
    if model == "long":
        x[0] = rng.uniform(0.0, 40.0)
        inputs = rm.LongitudinalInputs(
            accel_increment_mps2=0.1 * rng.standard_normal(),
            yaw_rate_times_vy=0.2 * rng.standard_normal(),
            rotating_mass_ratio=rng.uniform(0.0, 0.3),
        )
    else:
        inputs = rm.LateralInputs(
            road_wheel_angle_rad=0.03 * rng.standard_normal(),
            vx_mps=rng.uniform(0.5, 40.0),  # below min_speed_mps too (more sub-steps)
            grade_rad=0.05 * rng.standard_normal(),
            grade_rate_radps=0.01 * rng.standard_normal(),
        )
    a = rng.standard_normal((n, n))
    P = np.outer(std, std) * 0.01 * (a @ a.T / n + np.eye(n))
    dt = rng.uniform(0.005, 0.05)
    return x, P, inputs, dt


def _history(rng, m: int) -> list[float]:
    previous = [math.nan if rng.random() < 0.2 else 6.0 * rng.standard_normal() for _ in range(m)]
    faulted = [float(rng.random() < 0.2) for _ in range(m)]
    runs = [float(rng.integers(0, 7)) for _ in range(m)]
    return previous + faulted + runs


def _compare(python, native):
    (f_py, up_py, g_py), (f_c, up_c, g_c) = python, native
    scale_x = np.abs(f_py.x).max() + 1e-300
    np.testing.assert_allclose(f_c.x, f_py.x, rtol=RTOL, atol=RTOL * scale_x)
    np.testing.assert_allclose(f_c.P, f_py.P, rtol=RTOL, atol=RTOL * np.abs(f_py.P).max())
    for a, b in ((up_c.innovation, up_py.innovation), (up_c.innovation_std, up_py.innovation_std)):
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)  # z - zp: cancellation
    assert (up_c.skipped, up_c.gated, up_c.dof) == (up_py.skipped, up_py.gated, up_py.dof)
    assert up_c.nis == pytest.approx(up_py.nis, rel=1e-9, nan_ok=True)
    if g_py is not None:
        h_py, h_c = np.array(g_py.history()), np.array(g_c.history())
        np.testing.assert_allclose(h_c, h_py, rtol=1e-10, atol=1e-12)
        assert g_c.inflations == g_py.inflations


@pytest.mark.parametrize(
    ("model", "n", "m"), [("long", 5, 3), ("long", 4, 2), ("lat", 6, 2), ("lumped", 4, 2)]
)
def test_compiled_step_matches_the_python_step(lib, model, n, m) -> None:
    rng = np.random.default_rng(n * 10 + m + len(model))
    f = _filter(lib, model, n, m)
    seen = {"gated": 0, "partial": 0, "none": 0, "full": 0}
    for trial in range(400):
        x, P, inputs, dt = _random_case(rng, model, n)
        gate = InnovationGate(m, gate_sigma=5.0) if trial % 5 else None
        if gate is not None:
            gate.set_history(_history(rng, m))
        f.x, f.P = x.copy(), P.copy()
        z = rm.longitudinal_measurement(x[None], inputs=inputs, c=C)[0] if model == "long" else None
        if z is None:
            hx = rm.lateral_measurement if model == "lat" else rm.lumped_measurement
            z = hx(x[None], inputs=inputs, c=C)[0]
        z = z + rng.choice([0.01, 0.2, 2.0], size=m) * rng.standard_normal(m)
        z[rng.random(m) < 0.15] = math.nan
        if trial % 37 == 0:
            z[:] = math.nan  # nothing to update with
        results = []
        for step in (VectorisedUkf.step, ukf_native.NativeUkf.step):
            f.x, f.P, f._nis = x.copy(), P.copy(), f._nis.__class__(maxlen=f._nis.maxlen)
            g = copy.deepcopy(gate)
            up = step(f, dt=dt, inputs=inputs, z=z.copy(), noise_scale=dt / 0.02, gate=g)
            results.append((copy.copy(f), up, g))
        _compare(*results)
        up = results[0][1]
        seen["gated"] += bool(up.gated)
        seen["none"] += up.dof == 0
        seen["partial"] += 0 < up.dof < m
        seen["full"] += up.dof == m
    assert all(count >= 5 for count in seen.values()), seen


def test_gate_history_is_copied_in_whenever_it_changed(lib) -> None:
    """The compiled step skips copying a gate's history in while that history is what its last
    step wrote (`InnovationGate.changes`); a Python step, `set_history` or `reset` between two
    compiled steps changes it, and the next compiled step reads the new one. Mixed sequences
    of compiled and Python steps on one filter and gate equal the all-Python sequence."""
    rng = np.random.default_rng(21)
    mixed, ref = _filter(lib, "lat", 6, 2), _filter(lib, "lat", 6, 2)
    gate_mixed, gate_ref = InnovationGate(2, gate_sigma=5.0), InnovationGate(2, gate_sigma=5.0)
    x0, P0, inputs, _ = _random_case(rng, "lat", 6)
    for f in (mixed, ref):
        f.x, f.P = x0.copy(), P0 * 1e-2
    hx = rm.lateral_measurement
    compiled = gated = 0
    for k in range(120):
        z = hx(x0[None], inputs=inputs, c=C)[0] + 0.01 * rng.standard_normal(2)
        if 20 <= k < 45 or 70 <= k < 80:
            z[1] += 0.1  # a held yaw-rate fault: rejection runs across the Python steps
        if k == 60:
            for g in (gate_mixed, gate_ref):
                g.reset()
        if k == 90:
            history = _history(rng, 2)
            for g in (gate_mixed, gate_ref):
                g.set_history(list(history))
        use_compiled = k % 4 != 3  # runs of compiled steps, a Python step between them
        compiled += use_compiled
        step = ukf_native.NativeUkf.step if use_compiled else VectorisedUkf.step
        up = step(mixed, dt=0.02, inputs=inputs, z=z, gate=gate_mixed)
        up_ref = VectorisedUkf.step(ref, dt=0.02, inputs=inputs, z=z, gate=gate_ref)
        _compare((ref, up_ref, gate_ref), (mixed, up, gate_mixed))
        mixed.x, mixed.P = ref.x.copy(), ref.P.copy()  # held together, as above
        gated += bool(up_ref.gated)
    assert compiled > 80 and gated > 5


def test_compiled_roll_rate_update_matches_the_python_one(lib) -> None:
    """The roll-rate gyro's update after the UKF's (`roll_rate` of the step, docs/dual-ukf.md
    §12): compiled inside the lateral filter's C step, in Python `roll_gyro.roll_rate_update`
    after `update`; on updated, partial, skipped and all-missing steps, with and without a gyro
    value."""
    rng = np.random.default_rng(12)
    f = _filter(lib, "lat", 6, 2)
    moved = unchanged = 0
    for trial in range(200):
        x, P, inputs, dt = _random_case(rng, "lat", 6)
        gate = InnovationGate(2, gate_sigma=5.0) if trial % 3 else None
        z = rm.lateral_measurement(x[None], inputs=inputs, c=C)[0]
        z = z + rng.choice([0.01, 0.2, 2.0], size=2) * rng.standard_normal(2)
        z[rng.random(2) < 0.2] = math.nan
        gyro = x[3] + x[5] + rng.choice([0.005, 0.05, 0.5]) * rng.standard_normal()
        if trial % 7 == 0:
            gyro = math.nan  # no gyro sample since the last step: no update
        roll_rate = (gyro, rng.choice([0.01, 0.003]))
        results = []
        for step in (VectorisedUkf.step, ukf_native.NativeUkf.step):
            f.x, f.P, f._nis = x.copy(), P.copy(), f._nis.__class__(maxlen=f._nis.maxlen)
            g = copy.deepcopy(gate)
            if g is not None:
                g.set_history(_history(np.random.default_rng(trial), 2))
            up = step(f, dt=dt, inputs=inputs, z=z.copy(), gate=g, roll_rate=roll_rate)
            results.append((copy.copy(f), up, g))
        _compare(*results)
        # against the step without the gyro: its update moved the state exactly when it had a value
        f.x, f.P = x.copy(), P.copy()
        g = copy.deepcopy(gate)
        if g is not None:
            g.set_history(_history(np.random.default_rng(trial), 2))
        ukf_native.NativeUkf.step(f, dt=dt, inputs=inputs, z=z.copy(), gate=g)
        same = np.array_equal(f.x, results[1][0].x) and np.array_equal(f.P, results[1][0].P)
        assert same == math.isnan(gyro)
        moved += not same
        unchanged += same
    assert moved > 140 and unchanged > 15
    with pytest.raises(ValueError, match="roll-rate update needs model lat"):
        _filter(lib, "lumped", 4, 2).step(
            dt=0.02, inputs=rm.LateralInputs(road_wheel_angle_rad=0.0, vx_mps=20.0), z=None,
            roll_rate=(0.0, 0.01),
        )  # fmt: skip


@pytest.mark.parametrize("model", ["long", "lat"])
def test_compiled_steps_match_through_a_drift_and_a_fault(lib, model) -> None:
    """Consecutive steps with one gate: a drift of one measurement (accepted with covariance
    inflation after the drift steps), then a jump of another (rejected)."""
    n, m = (5, 3) if model == "long" else (6, 2)
    drift, rate = (0, 3e-3) if model == "long" else (1, 1e-4)  # vx_wheel, yaw_rate
    rng = np.random.default_rng(7)
    filters = [_filter(lib, model, n, m) for _ in range(2)]
    gates = [InnovationGate(m, gate_sigma=5.0) for _ in range(2)]
    x0, P0, inputs, _ = _random_case(rng, model, n)
    for f in filters:
        f.x, f.P = x0.copy(), P0 * 1e-2
    hx = {"long": rm.longitudinal_measurement, "lat": rm.lateral_measurement}[model]
    fault_gated = 0
    for k in range(150):
        z = hx(x0[None], inputs=inputs, c=C)[0] + 0.01 * rng.standard_normal(m)
        z[drift] += min(rate * k * k, 2.0)  # an accelerating drift to a new level
        if k >= 100:
            z[1 - drift] += 5.0  # a fault: one jump, then held
        results = []
        steps = (VectorisedUkf.step, ukf_native.NativeUkf.step)
        for f, g, step in zip(filters, gates, steps, strict=True):
            up = step(f, dt=0.02, inputs=inputs, z=z, gate=g)
            results.append((f, up, g))
        _compare(*results)
        # both continue from the reference state: each step is held to 1e-12, the sequence
        # only drives the gate through its states (independent runs drift apart at ~1e-11:
        # an inflation factor amplifies the last digits)
        filters[1].x, filters[1].P = filters[0].x.copy(), filters[0].P.copy()
        gates[1].set_history(gates[0].history())
        fault_gated += k >= 100 and filters[0].measurement_names[1 - drift] in results[0][1].gated
    assert gates[0].inflations > 0 and gates[1].inflations == gates[0].inflations
    assert fault_gated > 0


@pytest.mark.parametrize("roll_rate", [None, (0.02, 0.01)])
def test_a_covariance_to_repair_takes_the_python_step(lib, roll_rate) -> None:
    f = _filter(lib, "lat", 6, 2)
    inputs = rm.LateralInputs(road_wheel_angle_rad=0.01, vx_mps=20.0)
    bad = np.diag([1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-6])
    bad[0, 1] = bad[1, 0] = 2e-4  # not positive definite
    results = []
    for step in (VectorisedUkf.step, ukf_native.NativeUkf.step):
        f.x, f.P, f.covariance_repairs = np.zeros(6), bad.copy(), 0
        up = step(f, dt=0.02, inputs=inputs, z=np.array([0.1, 0.01]), roll_rate=roll_rate)
        results.append((copy.copy(f), up, None))
        assert f.covariance_repairs == 1
    _compare(*results)
    if roll_rate is not None:  # the gyro's update ran after the repaired Python step
        f.x, f.P = np.zeros(6), bad.copy()
        VectorisedUkf.step(f, dt=0.02, inputs=inputs, z=np.array([0.1, 0.01]))
        assert not np.array_equal(f.x, results[1][0].x)


@pytest.mark.slow
def test_dual_ukf_compiled_and_python_agree_over_a_faulty_drive() -> None:
    """The whole estimator over 20 s of the bench drive with gaps, spikes and a gyro step."""
    require_compiled(ukf_native.load_kernel() is not None, ukf_native.STEM)
    from mjdrive.benchmarks.bench_estimator import _samples

    samples = _samples(PARAMS, 2000, np.random.default_rng(3))
    faulty = []  # missing wheel speeds, ay spikes, a NaN accelerometer, a yaw-gyro step
    for k, s in enumerate(samples):
        fields = {f: getattr(s, f) for f in s.__dataclass_fields__}
        if k % 97 == 0:
            fields["wheel_speed_mps"] = np.full(4, math.nan)
        if k % 131 == 0:
            fields["specific_force_mps2"] = s.specific_force_mps2 + np.array([0.0, 3.0, 0.0])
        if k % 173 == 0:
            fields["specific_force_mps2"] = np.full(3, math.nan)
        if k >= 1200:
            fields["yaw_rate_radps"] = s.yaw_rate_radps + 0.05
        faulty.append(s.__class__(**fields))
    for cfg in (DualUkfConfig(), DualUkfConfig(lumped_bank_roll=True)):
        runs = []
        for path in ("python", "compiled"):
            est = DualUkf(PARAMS, cfg)
            est.compute_path = path
            runs.append([est.step(s) for s in faulty])
            assert isinstance(est.filters[0], ukf_native.NativeUkf) == (path == "compiled")
        gated = 0
        for a, b in zip(*runs, strict=True):
            assert (a.skipped, a.gated, a.valid, a.reinitialised) == (
                b.skipped, b.gated, b.valid, b.reinitialised
            )  # fmt: skip
            for key in ("vx_mps", "grade_rad", "bank_rad", "roll_rad", "yaw_rate_radps"):
                assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-9, abs=1e-12)
            assert b.std == pytest.approx(a.std, rel=1e-9)
            gated += bool(a.gated)
        assert gated > 0


@pytest.mark.slow
def test_metrics_record_which_estimator_step_ran(tmp_path, monkeypatch, capsys) -> None:
    import json

    from mjdrive.scenarios.cli import main

    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    argv = ["run", "est-flat", "--duration", "0.5", "--no-rerun", "--out", str(tmp_path)]
    assert main(argv) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["estimator_compiled"] == 0.0
    assert "the dual UKF runs its Python path (MJDRIVE_NO_NATIVE=1)" in capsys.readouterr().err
