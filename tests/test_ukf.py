"""The vectorised UKF: equal to filterpy's reference UKF and to a linear Kalman filter; missing
measurements skipped and named; covariance repair; divergence by windowed NIS; bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

from mjdrive.estimation.ukf import VectorisedUkf

DT = 0.02


def _pendulum_fx(x, *, dt, inputs):
    """A nonlinear 2-state model (pendulum angle and rate, torque input), vectorised."""
    out = np.empty_like(x)
    out[:, 0] = x[:, 0] + dt * x[:, 1]
    out[:, 1] = x[:, 1] + dt * (-9.0 * np.sin(x[:, 0]) - 0.3 * x[:, 1] + inputs)
    return out


def _pendulum_hx(x, *, inputs):
    return np.c_[np.sin(x[:, 0]), x[:, 1] ** 2 + x[:, 0]]


def _make(**kw):
    args = dict(
        fx=_pendulum_fx,
        hx=_pendulum_hx,
        x0=[0.4, -0.2],
        P0=np.diag([0.1, 0.2]),
        Q=np.diag([1e-5, 1e-3]),
        R=np.diag([0.01, 0.02]),
        alpha=1.0,
        beta=2.0,
        kappa=0.0,
        measurement_names=("angle", "mix"),
        nis_window=20,
        nis_threshold_per_dof=10.0,
    )
    args.update(kw)
    return VectorisedUkf(**args)


def test_matches_filterpy_reference_ukf():
    """Same sigma points and transform: state and covariance equal filterpy's per-point UKF."""
    ours = _make()
    points = MerweScaledSigmaPoints(2, alpha=1.0, beta=2.0, kappa=0.0)
    ref = UnscentedKalmanFilter(
        dim_x=2,
        dim_z=2,
        dt=DT,
        hx=lambda x, u: _pendulum_hx(x[None, :], inputs=u)[0],
        fx=lambda x, dt, u: _pendulum_fx(x[None, :], dt=dt, inputs=u)[0],
        points=points,
    )
    ref.x, ref.P, ref.Q, ref.R = ours.x.copy(), ours.P.copy(), ours.Q.copy(), ours.R.copy()
    rng = np.random.default_rng(0)
    for k in range(200):
        u = math.sin(0.05 * k)
        z = np.array([math.sin(0.3), 0.05]) + 0.05 * rng.standard_normal(2)
        ours.predict(dt=DT, inputs=u)
        ref.predict(dt=DT, u=u)
        ours.update(z, inputs=u)
        ref.update(z, u=u)
    np.testing.assert_allclose(ours.x, ref.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-8, atol=1e-14)


def test_linear_model_equals_the_kalman_filter():
    """On a linear model the UKF is exact: it must reproduce filterpy's KalmanFilter."""
    F = np.array([[1.0, DT], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    ukf = VectorisedUkf(
        fx=lambda x, *, dt, inputs: x @ F.T,
        hx=lambda x, *, inputs: x @ H.T,
        x0=[1.0, 0.5],
        P0=np.diag([2.0, 1.0]),
        Q=np.diag([1e-4, 1e-3]),
        R=np.array([[0.04]]),
        alpha=0.5,
        beta=2.0,
        kappa=1.0,
        measurement_names=("position",),
    )
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x, kf.P, kf.F, kf.H = np.array([1.0, 0.5]), np.diag([2.0, 1.0]), F, H
    kf.Q, kf.R = np.diag([1e-4, 1e-3]), np.array([[0.04]])
    rng = np.random.default_rng(1)
    for k in range(100):
        z = np.array([1.0 + 0.3 * k * DT + 0.2 * rng.standard_normal()])
        ukf.predict(dt=DT)
        kf.predict()
        ukf.update(z)
        kf.update(z)
    np.testing.assert_allclose(ukf.x, kf.x, rtol=1e-9)
    np.testing.assert_allclose(ukf.P, kf.P, rtol=1e-9)


def test_nan_component_is_skipped_and_named():
    full, partial, single = (
        _make(),
        _make(),
        _make(
            hx=lambda x, *, inputs: np.sin(x[:, :1]),
            R=np.array([[0.01]]),
            measurement_names=("angle",),
        ),
    )
    for f in (full, partial, single):
        f.predict(dt=DT, inputs=0.0)
    result = partial.update(np.array([0.38, np.nan]), inputs=0.0)
    single.update(np.array([0.38]), inputs=0.0)
    assert result.skipped == ("mix",)
    assert result.dof == 1 and math.isnan(result.innovation[1])
    assert np.isfinite(result.innovation[0])
    np.testing.assert_allclose(partial.x, single.x, rtol=1e-12)
    np.testing.assert_allclose(partial.P, single.P, rtol=1e-12)
    assert np.all(np.isfinite(partial.x)) and np.all(np.isfinite(partial.P))


def test_missing_measurement_keeps_the_prediction():
    f = _make()
    f.predict(dt=DT, inputs=0.0)
    x, P = f.x.copy(), f.P.copy()
    for z in (None, np.array([np.nan, np.nan])):
        result = f.update(z, inputs=0.0)
        assert result.skipped == ("angle", "mix")
        np.testing.assert_array_equal(f.x, x)
        np.testing.assert_array_equal(f.P, P)


def test_non_positive_definite_covariance_is_repaired():
    f = _make()
    f.P = np.array([[0.1, 0.2], [0.2, 0.1]])  # indefinite
    f.predict(dt=DT, inputs=0.0)
    assert f.covariance_repairs == 1
    assert np.allclose(f.P, f.P.T)
    assert np.all(np.linalg.eigvalsh(f.P) > 0.0)


def test_divergence_by_windowed_nis_and_reset():
    f = _make()
    rng = np.random.default_rng(2)
    x_true = np.array([[0.4, -0.2]])
    for _ in range(60):  # consistent: simulate the model itself
        x_true = _pendulum_fx(x_true, dt=DT, inputs=0.0)
        z = _pendulum_hx(x_true, inputs=0.0)[0] + rng.normal(0.0, [0.1, math.sqrt(0.02)])
        f.predict(dt=DT, inputs=0.0)
        f.update(z, inputs=0.0)
    assert not f.diverged
    assert f.mean_nis_per_dof < 3.0
    for _ in range(20):  # a sensor fault: the angle channel jumps by 3 rad
        f.predict(dt=DT, inputs=0.0)
        f.update(np.array([0.9, 5.0]), inputs=0.0)
    assert f.diverged
    f.reset(x0=[0.0, 0.0], P0=np.diag([0.1, 0.1]))
    assert not f.diverged and f.mean_nis_per_dof == 0.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"Q": np.eye(3)}, "Q must be a finite 2x2"),
        ({"R": np.array([[1.0, 0.0], [0.0, -1.0]])}, "R must be positive definite"),
        ({"P0": np.array([[1.0, 0.5], [0.0, 1.0]])}, "P0 must be symmetric"),
        ({"x0": [np.nan, 0.0]}, "x0 must be finite"),
    ],
)
def test_bad_matrices_are_rejected_with_their_name(override, message):
    with pytest.raises(ValueError, match=message):
        _make(**override)


def test_measurement_of_the_wrong_shape_is_rejected():
    f = _make()
    f.predict(dt=DT, inputs=0.0)
    with pytest.raises(ValueError, match="measurement must have shape"):
        f.update(np.array([1.0, 2.0, 3.0]), inputs=0.0)


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_closed_form_inverse_of_the_innovation_covariance(m):
    from mjdrive.estimation.ukf import _inverse

    a = np.random.default_rng(m).standard_normal((m, m))
    S = a @ a.T + 0.1 * np.eye(m)
    np.testing.assert_allclose(_inverse(S), np.linalg.inv(S), rtol=1e-10, atol=1e-12)
    assert _inverse(np.zeros((m, m))) is None


@pytest.mark.parametrize(
    ("n", "alpha", "beta", "kappa"), [(2, 1.0, 2.0, 0.0), (5, 0.1, 2.0, 0.0), (7, 0.5, 2.0, 3.0)]
)
def test_merwe_weights_equal_filterpys(n, alpha, beta, kappa):
    """The weights the UKF computes itself are filterpy's, to the last bit."""
    from mjdrive.estimation.ukf import merwe_weights

    points = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa)
    wm, wc = merwe_weights(n, alpha=alpha, beta=beta, kappa=kappa)
    np.testing.assert_array_equal(wm, points.Wm)
    np.testing.assert_array_equal(wc, points.Wc)


def test_a_run_does_not_import_filterpy():
    """filterpy is the tests' reference only: importing it costs a run 1.3 s of scipy.stats."""
    import subprocess
    import sys

    code = (
        "import sys; from mjdrive.scenarios.config import resolve_scenario; "
        "from mjdrive.scenarios.runner import ScenarioRun; "
        "ScenarioRun(resolve_scenario('lk-road', ['duration_s=0.1'])); "
        "print(sorted(m for m in ('filterpy', 'scipy.stats', 'scipy.signal', 'matplotlib') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
