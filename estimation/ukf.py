"""An additive-noise UKF whose models take all sigma points at once (thesis §2.5, Table 2.1).

Built on filterpy's `MerweScaledSigmaPoints` (the scaling of Table 2.1) and `unscented_transform`;
filterpy's `UnscentedKalmanFilter` calls the models once per sigma point, which is too slow for the
0.25 ms budget of a dual step. Robustness: a missing or NaN measurement component is skipped and
named; the covariance is symmetrised every step and repaired (eigenvalue floor) if it stops being
positive definite; divergence is the windowed mean of the normalised innovation squared (NIS)
per measurement degree of freedom exceeding a threshold, which the caller answers with `reset`.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, unscented_transform
from scipy.linalg.lapack import dpotrf

from mjdrive.estimation.innovation_gate import InnovationGate

LOG = logging.getLogger(__name__)

ProcessFn = Callable[..., np.ndarray]  # fx(x (N, n), *, dt, inputs) -> (N, n)
MeasurementFn = Callable[..., np.ndarray]  # hx(x (N, n), *, inputs) -> (N, m)


def _cholesky_upper(matrix: np.ndarray) -> np.ndarray:
    """Upper factor U with U^T U = matrix (filterpy takes sigma offsets from U's rows)."""
    return np.linalg.cholesky(matrix).T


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
        self.points = MerweScaledSigmaPoints(
            n, alpha=alpha, beta=beta, kappa=kappa, sqrt_method=_cholesky_upper
        )
        self.Wm, self.Wc = self.points.Wm, self.points.Wc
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
        return np.concatenate((self.x[None, :], self.x + U, self.x - U))

    def predict(self, *, dt: float, inputs: Any = None, noise_scale: float = 1.0) -> None:
        """Propagate the sigma points through fx and add Q times `noise_scale` (eq. 2.32; the
        caller scales Q by dt over the nominal step), then redraw the sigma points."""
        sigmas = self.fx(self._sigma_points(), dt=dt, inputs=inputs)
        Q = self.Q if noise_scale == 1.0 else self.Q * noise_scale
        self.x, P = unscented_transform(sigmas, self.Wm, self.Wc, Q)
        self.P = 0.5 * (P + P.T)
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
        `gated`; the others are used. With `gate` (its own sigma), only the components it
        classes as faults are rejected; for a fast real change it inflates P first."""
        if (gate_sigma is not None or gate is not None) and z is not None:
            gated = self._gated(np.asarray(z, dtype=float), inputs, gate_sigma, gate)
            if gated:
                z = np.where(gated, np.nan, np.asarray(z, dtype=float))
                result = self.update(z, inputs=inputs)
                names = tuple(n for n, g in zip(self.measurement_names, gated, strict=True) if g)
                return UpdateResult(
                    result.innovation, result.innovation_std, result.skipped, result.nis,
                    result.dof, names,
                )  # fmt: skip
        m = len(self.measurement_names)
        if z is None:
            nan = np.full(m, np.nan)
            return UpdateResult(nan, nan, self.measurement_names, math.nan, 0)
        z = np.asarray(z, dtype=float)
        if z.shape != (m,):
            raise ValueError(f"measurement must have shape ({m},) {self.measurement_names}")
        ok = np.isfinite(z)
        dof = int(ok.sum())
        skipped = ()
        if dof < m:
            skipped = tuple(
                n for n, good in zip(self.measurement_names, ok, strict=True) if not good
            )
            if dof == 0:
                nan = np.full(m, np.nan)
                return UpdateResult(nan, nan, skipped, math.nan, 0)
        sigmas = self._sigmas if self._sigmas is not None else self._sigma_points()
        Z = self.hx(sigmas, inputs=inputs)
        if dof < m:
            Z, z, R = Z[:, ok], z[ok], self.R[np.ix_(ok, ok)]
        else:
            R = self.R
        zp, S = unscented_transform(Z, self.Wm, self.Wc, R)
        Pxz = (sigmas - self.x).T @ (self._wc_column * (Z - zp))
        S_inv = _inverse(S)
        if S_inv is None:
            LOG.warning("UKF innovation covariance singular; update skipped")
            nan = np.full(m, np.nan)
            return UpdateResult(nan, nan, self.measurement_names, math.nan, 0)
        nu = z - zp
        K = Pxz @ S_inv
        nis = float(nu @ S_inv @ nu)
        self.x = self.x + K @ nu
        P = self.P - K @ Pxz.T
        self.P = 0.5 * (P + P.T)
        self._sigmas = None
        if len(self._nis) == self._nis.maxlen:
            old_nis, old_dof = self._nis[0]
            self._nis_sum -= old_nis
            self._dof_sum -= old_dof
        self._nis.append((nis, dof))
        self._nis_sum += nis
        self._dof_sum += dof
        nu_std = np.sqrt(S.diagonal())
        if dof < m:
            innovation, innovation_std = np.full(m, np.nan), np.full(m, np.nan)
            innovation[ok], innovation_std[ok] = nu, nu_std
            return UpdateResult(innovation, innovation_std, skipped, nis, dof)
        return UpdateResult(nu, nu_std, skipped, nis, dof)

    def _gated(
        self, z: np.ndarray, inputs: Any, gate_sigma: float | None, gate: InnovationGate | None
    ) -> list[bool]:
        """Which finite components of z lie beyond the gate (per-component innovation test);
        with `gate`, those it classes as faults, after any covariance inflation it asks for."""
        ok = np.isfinite(z)
        if z.shape != (len(self.measurement_names),) or not ok.any():
            return []
        sigmas = self._sigmas if self._sigmas is not None else self._sigma_points()
        Z = self.hx(sigmas, inputs=inputs)
        zp, S = unscented_transform(Z, self.Wm, self.Wc, self.R)
        if gate is not None:
            innovation = np.where(ok, z - zp, np.nan)
            rejected, inflation = gate.screen(innovation, S.diagonal(), np.diag(self.R))
            if inflation > 1.0:
                self.P = self.P * inflation
                self._sigmas = self._sigma_points()
            return rejected.tolist() if rejected.any() else []
        bound = gate_sigma * np.sqrt(np.maximum(S.diagonal(), 0.0))
        gated = ok & (np.abs(np.where(ok, z, zp) - zp) > bound)
        return gated.tolist() if gated.any() else []

    @property
    def mean_nis_per_dof(self) -> float:
        """Windowed mean NIS per measurement degree of freedom (1 for a consistent filter)."""
        return self._nis_sum / self._dof_sum if self._dof_sum else 0.0

    @property
    def diverged(self) -> bool:
        """A full window whose mean NIS per dof exceeds the threshold, or a non-finite state."""
        if not (math.isfinite(float(self.x.sum())) and math.isfinite(float(self.P.sum()))):
            return True
        full = len(self._nis) == self._nis.maxlen
        return full and self.mean_nis_per_dof > self.nis_threshold_per_dof

    def reset(self, *, x0: Sequence[float] | np.ndarray, P0: np.ndarray) -> None:
        """Re-initialise the state and covariance and clear the NIS window."""
        self.x = np.array(x0, dtype=float)
        self.P = _checked_matrix("P0", P0, self.x.size)
        self._sigmas = None
        self._nis.clear()
        self._nis_sum, self._dof_sum = 0.0, 0


def _checked_matrix(name: str, matrix: np.ndarray, n: int) -> np.ndarray:
    """A copy of a symmetric positive-definite n x n matrix, or a clear error."""
    a = np.array(matrix, dtype=float)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite {n}x{n} matrix, got shape {a.shape}")
    if not np.allclose(a, a.T):
        raise ValueError(f"{name} must be symmetric")
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"{name} must be positive definite") from exc
    return a


def _repair(P: np.ndarray) -> np.ndarray:
    """Nearest symmetric matrix with eigenvalues floored at 1e-9 times the largest."""
    sym = 0.5 * (P + P.T)
    sym = np.where(np.isfinite(sym), sym, 0.0)
    w, v = np.linalg.eigh(sym)
    floor = max(1e-12, 1e-9 * float(np.max(np.abs(w))))
    return (v * np.maximum(w, floor)) @ v.T


def _inverse(S: np.ndarray) -> np.ndarray | None:
    """Inverse of a small SPD innovation covariance (closed form up to 3 x 3), None if singular."""
    m = S.shape[0]
    if m == 1:
        return 1.0 / S if S[0, 0] > 0.0 else None
    if m == 2:
        (a, b), (c, d) = S.tolist()
        det = a * d - b * c
        return np.array([[d, -b], [-c, a]]) / det if det > 0.0 else None
    if m == 3:
        (a, b, c), (d, e, f), (g, h, k) = S.tolist()
        co = [e * k - f * h, c * h - b * k, b * f - c * e]
        det = a * co[0] + d * co[1] + g * co[2]
        if not det > 0.0:
            return None
        adj = [
            co,
            [f * g - d * k, a * k - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d],
        ]
        return np.array(adj) / det
    try:
        return np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return None
