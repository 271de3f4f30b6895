"""The one-pass UKF update (hx once, gate and update sharing its transform) against a per-point
reference written out loop by loop: the previous implementation's behaviour, to 1e-12."""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints

from mjdrive.estimation.ukf import VectorisedUkf

DT = 0.02
NAMES = ("angle", "mix", "rate")


def _fx(x, *, dt, inputs):
    out = np.empty_like(x)
    out[:, 0] = x[:, 0] + dt * x[:, 1]
    out[:, 1] = x[:, 1] + dt * (-9.0 * np.sin(x[:, 0]) - 0.3 * x[:, 1] + inputs)
    out[:, 2] = x[:, 2]
    return out


def _hx(x, *, inputs):
    return np.c_[np.sin(x[:, 0]), x[:, 1] ** 2 + x[:, 0], x[:, 1] + x[:, 2]]


class PerPointUkf:
    """Textbook additive UKF, one sigma point at a time; gating and partial measurements as
    `VectorisedUkf.update` documents them (gate on the full transform, then the finite,
    ungated components only)."""

    def __init__(self, x, P, Q, R, alpha, beta, kappa):
        self.x, self.P, self.Q, self.R = x.copy(), P.copy(), Q.copy(), R.copy()
        self.points = MerweScaledSigmaPoints(len(x), alpha=alpha, beta=beta, kappa=kappa)
        self.sigmas = None

    def _draw(self):
        return self.points.sigma_points(self.x, self.P)  # filterpy's per-point loop

    def _transform(self, rows, noise):
        wm, wc = self.points.Wm, self.points.Wc
        mean = sum(w * r for w, r in zip(wm, rows, strict=True))
        cov = noise.copy()
        for w, r in zip(wc, rows, strict=True):
            cov += w * np.outer(r - mean, r - mean)
        return mean, cov

    def predict(self, u):
        rows = [_fx(s[None, :], dt=DT, inputs=u)[0] for s in self._draw()]
        self.x, self.P = self._transform(rows, self.Q)
        self.P = 0.5 * (self.P + self.P.T)
        self.sigmas = self._draw()

    def update(self, z, u, gate):
        Z = [_hx(s[None, :], inputs=u)[0] for s in self.sigmas]
        zp, S = self._transform(Z, self.R)
        use = []
        for i in range(len(z)):
            finite = math.isfinite(z[i])
            beyond = finite and abs(z[i] - zp[i]) > gate * math.sqrt(max(S[i, i], 0.0))
            use.append(finite and not beyond)
        idx = [i for i, ok in enumerate(use) if ok]
        if not idx:
            return use
        Zs = [zz[idx] for zz in Z]
        zp_s, S_s = self._transform(Zs, self.R[np.ix_(idx, idx)])
        Pxz = np.zeros((len(self.x), len(idx)))
        for w, s, zz in zip(self.points.Wc, self.sigmas, Zs, strict=True):
            Pxz += w * np.outer(s - self.x, zz - zp_s)
        K = Pxz @ np.linalg.inv(S_s)
        self.x = self.x + K @ (z[idx] - zp_s)
        self.P = self.P - K @ Pxz.T
        self.P = 0.5 * (self.P + self.P.T)
        return use


def test_one_pass_update_with_gate_and_gaps_matches_the_per_point_reference():
    x0, P0 = np.array([0.4, -0.2, 0.1]), np.diag([0.1, 0.2, 0.05])
    Q, R = np.diag([1e-5, 1e-3, 1e-4]), np.diag([0.01, 0.02, 0.015])
    ours = VectorisedUkf(
        fx=_fx, hx=_hx, x0=x0, P0=P0, Q=Q, R=R, alpha=0.5, beta=2.0, kappa=0.0,
        measurement_names=NAMES, nis_window=20, nis_threshold_per_dof=10.0,
    )  # fmt: skip
    ref = PerPointUkf(x0, P0, Q, R, 0.5, 2.0, 0.0)
    rng = np.random.default_rng(5)
    outcomes = set()
    for k in range(300):
        u = math.sin(0.05 * k)
        ours.predict(dt=DT, inputs=u)
        ref.predict(u)
        z = np.array([math.sin(0.3), 0.05, -0.1]) + 0.05 * rng.standard_normal(3)
        if k % 7 == 0:
            z[1] = np.nan  # a missing component
        if k % 11 == 0:
            z[2] += 5.0  # an outlier for the gate
        if k % 37 == 0:
            z[:] = np.nan
        result = ours.update(z, inputs=u, gate_sigma=4.0)
        use = ref.update(z, u, 4.0)
        used = tuple(n for n, ok in zip(NAMES, use, strict=True) if ok)
        assert set(result.skipped) == set(NAMES) - set(used)
        assert result.dof == len(used)
        outcomes.add((len(used), bool(result.gated)))
        np.testing.assert_allclose(ours.x, ref.x, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(ours.P, ref.P, rtol=0.0, atol=1e-12)
    # every path was taken: full, partial, gated and empty updates
    assert {(3, False), (0, False)} <= outcomes and any(g for _, g in outcomes)
    assert any(n in (1, 2) for n, _ in outcomes)
