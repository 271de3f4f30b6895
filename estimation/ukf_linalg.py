"""Small dense linear algebra of `estimation.ukf`: input checks, the covariance repair, the
closed-form inverse of the innovation covariance (its compiled twin: `ukf_native_c`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

_DPOTRF: Callable | None = None


def dpotrf(a: np.ndarray, *, lower: int, clean: int = 1) -> tuple[np.ndarray, int]:
    """LAPACK's Cholesky (`scipy.linalg.lapack.dpotrf`: (factor, info), info > 0 if not positive
    definite), imported on first use: `scipy.linalg` costs ~0.3 s of a run's start-up and the
    compiled filters never factor in Python."""
    global _DPOTRF
    if _DPOTRF is None:
        from scipy.linalg.lapack import dpotrf as lapack_dpotrf

        _DPOTRF = lapack_dpotrf
    return _DPOTRF(a, lower=lower, clean=clean)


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
