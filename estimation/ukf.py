"""An additive-noise UKF whose models take all sigma points at once (thesis §2.5, Table 2.1).

The sigma points and weights are filterpy's `MerweScaledSigmaPoints` (Table 2.1; the weights
recomputed by `merwe_weights`, tested equal, because importing `filterpy.kalman` costs every run
1.3 s of scipy.stats), with filterpy's `unscented_transform` written out (the weights applied
as a column, not a diagonal matrix); filterpy's `UnscentedKalmanFilter` calls the models once
per sigma point, which is too slow for the budget of a dual step. An update runs `hx` once: the
innovation gate and the update share its transform (docs/dual-ukf.md §10). Robustness: a
missing or NaN measurement component is skipped and named; the covariance is symmetrised every
step and repaired (eigenvalue floor) if it stops being positive definite; divergence is the
windowed mean of the normalised innovation squared (NIS) per measurement degree of freedom
exceeding a threshold, which the caller answers with `reset`.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjdrive.estimation.innovation_gate import InnovationGate
from mjdrive.estimation.roll_gyro import roll_rate_update
from mjdrive.estimation.ukf_linalg import _checked_matrix, _inverse, _repair, dpotrf

LOG = logging.getLogger(__name__)

ProcessFn = Callable[..., np.ndarray]  # fx(x (N, n), *, dt, inputs) -> (N, n)
MeasurementFn = Callable[..., np.ndarray]  # hx(x (N, n), *, inputs) -> (N, m)


def merwe_weights(n: int, *, alpha: float, beta: float, kappa: float):
    """Mean and covariance weights of Merwe's scaled sigma points (Table 2.1, eq. 2.25):
    lambda = alpha^2 (n + kappa) - n; Wm_0 = lambda / (n + lambda), Wc_0 = Wm_0 + 1 - alpha^2 +
    beta, every other weight 1 / (2 (n + lambda)). filterpy's `MerweScaledSigmaPoints` computes
    the same numbers (tests/test_ukf.py checks them equal), but importing `filterpy.kalman`
    imports scipy.stats, 1.3 s of every run's start-up, for five lines of arithmetic."""
    lambda_ = alpha**2 * (n + kappa) - n
    weight = 0.5 / (n + lambda_)
    wm = np.full(2 * n + 1, weight)
    wc = np.full(2 * n + 1, weight)
    wc[0] = lambda_ / (n + lambda_) + (1 - alpha**2 + beta)
    wm[0] = lambda_ / (n + lambda_)
    return wm, wc


@dataclass(frozen=True, slots=True)
class UpdateResult:
    """What one update did: innovation and its 1-sigma per measurement (NaN where skipped),
    the names of skipped components, this step's NIS and NIS degrees of freedom."""

    innovation: np.ndarray
    innovation_std: np.ndarray
    skipped: tuple[str, ...]
    nis: float
    dof: int
    gated: tuple[str, ...] = ()  # components rejected by the innovation gate (in `skipped` too)


class VectorisedUkf:
    """UKF with additive process noise Q and measurement noise R, both given complete."""

    def __init__(
        self,
        *,
        fx: ProcessFn,
        hx: MeasurementFn,
        x0: Sequence[float] | np.ndarray,
        P0: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        alpha: float,
        beta: float,
        kappa: float,
        measurement_names: Sequence[str],
        nis_window: int = 50,
        nis_threshold_per_dof: float = 10.0,
    ) -> None:
        self.x = np.array(x0, dtype=float)
        n = self.x.size
        m = len(measurement_names)
        self.P = _checked_matrix("P0", P0, n)
        self.Q = _checked_matrix("Q", Q, n)
        self.R = _checked_matrix("R", R, m)
        if not np.all(np.isfinite(self.x)):
            raise ValueError(f"x0 must be finite, got {self.x}")
        if nis_window < 1 or nis_threshold_per_dof <= 1.0:
            raise ValueError("nis_window must be >= 1 and nis_threshold_per_dof > 1")
        self.fx, self.hx = fx, hx
        self.measurement_names = tuple(measurement_names)
        self.Wm, self.Wc = merwe_weights(n, alpha=alpha, beta=beta, kappa=kappa)
        self._spread = n + alpha**2 * (n + kappa) - n  # n + lambda of Table 2.1
        self._wc_column = self.Wc[:, None]
        self.nis_threshold_per_dof = nis_threshold_per_dof
        self._nis: deque[tuple[float, int]] = deque(maxlen=nis_window)
        self._nis_sum = 0.0
        self._dof_sum = 0
        self._sigmas: np.ndarray | None = None
        self.covariance_repairs = 0

    @property
    def std(self) -> np.ndarray:
        """1-sigma of each state."""
        return np.sqrt(np.diag(self.P))

    def _sigma_points(self) -> np.ndarray:
        """Merwe's scaled sigma points, rows x, x + U_k, x - U_k with U^T U = (n + lambda) P:
        filterpy's `MerweScaledSigmaPoints.sigma_points` without its per-point loop."""
        U, info = dpotrf(self._spread * self.P, lower=0, clean=1)
        if info != 0:
            self.P = _repair(self.P)
            self.covariance_repairs += 1
            LOG.warning("UKF covariance not positive definite; repaired (eigenvalue floor)")
            U = np.linalg.cholesky(self._spread * self.P).T
        x, n = self.x, self.x.size
        sigmas = np.empty((2 * n + 1, n))
        sigmas[0] = x
        np.add(x, U, out=sigmas[1 : n + 1])
        np.subtract(x, U, out=sigmas[n + 1 :])
        return sigmas

    def _transform(self, sigmas: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, ...]:
        """Unscented transform of propagated sigma points (filterpy's `unscented_transform`
        with the diagonal weight matrix applied as a column): mean, deviations, covariance."""
        mean = self.Wm.dot(sigmas)
        dev = sigmas - mean
        cov = dev.T.dot(self._wc_column * dev)
        cov += noise
        return mean, dev, cov

    def predict(self, *, dt: float, inputs: Any = None, noise_scale: float = 1.0) -> None:
        """Propagate the sigma points through fx and add Q times `noise_scale` (eq. 2.32; the
        caller scales Q by dt over the nominal step), then redraw the sigma points."""
        sigmas = self.fx(self._sigma_points(), dt=dt, inputs=inputs)
        Q = self.Q if noise_scale == 1.0 else self.Q * noise_scale
        self.x, _, P = self._transform(sigmas, Q)
        P += P.T
        P *= 0.5
        self.P = P
        # redraw from the prior so the cross covariance P_xz includes Q (as filterpy does)
        self._sigmas = self._sigma_points()

    def update(
        self,
        z: np.ndarray | Sequence[float] | None,
        *,
        inputs: Any = None,
        gate_sigma: float | None = None,
        gate: InnovationGate | None = None,
    ) -> UpdateResult:
        """Correct with the finite components of z; None or all-NaN skips the update. With
        `gate_sigma`, a component whose innovation exceeds `gate_sigma` times its predicted
        1-sigma (sqrt of S_ii) is rejected as an outlier (innovation gating) and named in
        `gated`; the others are used. With `gate` (an `InnovationGate`, its own sigma), only
        the components it classes as faults are rejected; for a fast real change it inflates P
        first (and the transform is redone on the redrawn sigma points). One pass otherwise:
        hx runs once on all sigma points, and the gate and the update share its transform."""
        names = self.measurement_names
        m = len(names)
        if z is None:
            return _no_update(m, names)
        z = np.asarray(z, dtype=float)
        if z.shape != (m,):
            raise ValueError(f"measurement must have shape ({m},) {names}")
        ok = np.isfinite(z)
        ok_list = ok.tolist()  # Python bools: cheaper to test than numpy reductions
        if not any(ok_list):
            return _no_update(m, names)
        sigmas = self._sigmas if self._sigmas is not None else self._sigma_points()
        zp, dev, S = self._transform(self.hx(sigmas, inputs=inputs), self.R)
        gated_names: tuple[str, ...] = ()
        if gate is not None or gate_sigma is not None:
            if gate is not None:
                innovation = np.where(ok, z - zp, np.nan)
                rejected, inflation = gate.screen(innovation, S.diagonal(), np.diag(self.R))
                if inflation > 1.0:  # a fast real change: P inflated, the transform redone
                    self.P = self.P * inflation
                    sigmas = self._sigmas = self._sigma_points()
                    zp, dev, S = self._transform(self.hx(sigmas, inputs=inputs), self.R)
                gated = (np.asarray(rejected, dtype=bool) & ok).tolist()
            else:
                gated = self._gate(z, ok, zp, S, gate_sigma).tolist()
            if any(gated):
                gated_names = tuple(n for n, g in zip(names, gated, strict=True) if g)
                ok_list = [good and not g for good, g in zip(ok_list, gated, strict=True)]
                if not any(ok_list):
                    return _no_update(m, names, gated_names)
                ok = np.array(ok_list)
        dof = sum(ok_list)
        skipped: tuple[str, ...] = ()
        if dof < m:
            skipped = tuple(n for n, good in zip(names, ok_list, strict=True) if not good)
            z, zp, dev, S = z[ok], zp[ok], dev[:, ok], S[np.ix_(ok, ok)]
        Pxz = (sigmas - self.x).T.dot(self._wc_column * dev)
        S_inv = _inverse(S)
        if S_inv is None:
            LOG.warning("UKF innovation covariance singular; update skipped")
            return _no_update(m, names, gated_names)
        nu = z - zp
        K = Pxz.dot(S_inv)
        nis = float(nu.dot(S_inv).dot(nu))
        self.x = self.x + K.dot(nu)
        P = self.P - K.dot(Pxz.T)
        P += P.T
        P *= 0.5
        self.P = P
        self._sigmas = None
        self._record_nis(nis, dof)
        nu_std = np.sqrt(S.diagonal())
        if dof < m:
            innovation, innovation_std = np.full(m, np.nan), np.full(m, np.nan)
            innovation[ok], innovation_std[ok] = nu, nu_std
            return UpdateResult(innovation, innovation_std, skipped, nis, dof, gated_names)
        return UpdateResult(nu, nu_std, skipped, nis, dof, gated_names)

    def step(
        self,
        *,
        dt: float,
        inputs: Any,
        z: np.ndarray | Sequence[float] | None,
        noise_scale: float = 1.0,
        gate: InnovationGate | None = None,
        roll_rate: tuple[float, float] | None = None,
    ) -> UpdateResult:
        """One filter step: `predict`, then `update` with the same inputs, then with
        `roll_rate` = (z, r_std) the roll-rate gyro's linear update of the lateral state
        (`roll_gyro.roll_rate_update`, not gated; NaN z: none). The Python reference of
        `ukf_native.NativeUkf.step`."""
        self.predict(dt=dt, inputs=inputs, noise_scale=noise_scale)
        result = self.update(z, inputs=inputs, gate=gate)
        if roll_rate is not None:
            z_roll, r_std = roll_rate
            up = roll_rate_update(self.x, self.P, z=z_roll, r_std=r_std, gate_sigma=0.0)
            if up.x is not self.x:
                self.x, self.P, self._sigmas = up.x, up.P, None
        return result

    def _record_nis(self, nis: float, dof: int) -> None:
        """Add one update's NIS to the divergence window."""
        if len(self._nis) == self._nis.maxlen:
            old_nis, old_dof = self._nis[0]
            self._nis_sum -= old_nis
            self._dof_sum -= old_dof
        self._nis.append((nis, dof))
        self._nis_sum += nis
        self._dof_sum += dof

    @staticmethod
    def _gate(
        z: np.ndarray, ok: np.ndarray, zp: np.ndarray, S: np.ndarray, gate_sigma: float
    ) -> np.ndarray:
        """Which finite components of z lie beyond the gate (per-component innovation test
        against the full predicted measurement zp and its covariance S)."""
        bound = gate_sigma * np.sqrt(np.maximum(S.diagonal(), 0.0))
        return ok & (np.abs(np.where(ok, z, zp) - zp) > bound)

    @property
    def mean_nis_per_dof(self) -> float:
        """Windowed mean NIS per measurement degree of freedom (1 for a consistent filter)."""
        return self._nis_sum / self._dof_sum if self._dof_sum else 0.0

    @property
    def diverged(self) -> bool:
        """A full window whose mean NIS per dof exceeds the threshold, or a non-finite state."""
        if not self._state_finite():
            return True
        full = len(self._nis) == self._nis.maxlen
        return full and self.mean_nis_per_dof > self.nis_threshold_per_dof

    def _state_finite(self) -> bool:
        return math.isfinite(float(self.x.sum())) and math.isfinite(float(self.P.sum()))

    def reset(self, *, x0: Sequence[float] | np.ndarray, P0: np.ndarray) -> None:
        """Re-initialise the state and covariance and clear the NIS window."""
        self.x = np.array(x0, dtype=float)
        self.P = _checked_matrix("P0", P0, self.x.size)
        self._sigmas = None
        self._nis.clear()
        self._nis_sum, self._dof_sum = 0.0, 0


def _no_update(m: int, names: tuple[str, ...], gated: tuple[str, ...] = ()) -> UpdateResult:
    """The result of an update that used nothing: NaN innovations, every component skipped."""
    nan = np.full(m, np.nan)
    return UpdateResult(nan, nan.copy(), names, math.nan, 0, gated)
