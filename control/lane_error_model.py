"""The linear lane-keeping error model of RHSC and the LQR, and its exact discretisation.

x = [e_y, e_psi, beta, r, delta, I]: the offset and heading-error dynamics (eq. 3.17-3.18), the
steady-state model with the vehicle lag (eq. 3.7-3.8, 3.15-3.16) or, with `dynamic=True`, the
linear dynamic bicycle (eq. 3.3-3.4), the steering lag (eq. 3.32) and the offset integral of
eq. 3.33. `discretise_zoh` is exact for a held input; the thesis's
eq. 3.28-3.32 are `discretise_euler`, unstable at 0.2 s with tau_v = 0.06 s (docs/lane-keeping.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.control.lateral_models import LateralParams, steady_state_gains

STATE_NAMES = ("e_y", "e_psi", "beta", "r", "delta", "offset_integral")
EXOGENOUS_NAMES = ("curvature_1pm", "bank_accel_mps2")  # kappa and g sin(bank)


@dataclass(frozen=True, slots=True)
class ErrorModel:
    """x' = A x + B u + E w (continuous) or x+ = A x + B u + E w (discrete, `dt_s` > 0).

    x = [e_y, e_psi, beta, r, delta, integral of e_y] (eq. 3.27 plus the integral of 3.33),
    u = commanded road-wheel angle, w = [kappa, g sin(bank)] held over a step.
    """

    a: np.ndarray
    b: np.ndarray
    e: np.ndarray
    speed_mps: float
    dt_s: float = 0.0


def error_model(p: LateralParams, *, speed_mps: float, dynamic: bool = False) -> ErrorModel:
    """Continuous lane-keeping model: eq. 3.17-3.18 + steady state with lag (3.15-3.16) + 3.32.

    `dynamic`: the beta and r rows are the linear dynamic bicycle of eq. 3.3-3.4
    (`lateral_models.dynamic_rates`, rear slip as eq. 2.21) instead of the steady state with
    the lag tau_v: it has the transient yaw response (the yaw-rate overshoot of a lightly
    damped car at high speed) that the first-order lag does not (docs/lane-keeping.md §7.2).
    Its steady state is the same (eq. 3.5-3.8 solve 3.3-3.4 at rest). Singular as V -> 0.
    """
    tv, ts, v = p.vehicle_lag_s, p.actuator_lag_s, speed_mps
    a = np.zeros((6, 6))
    b = np.zeros((6, 1))
    e = np.zeros((6, 2))
    a[0, 1] = a[0, 2] = v
    a[1, 3] = 1.0
    e[1, 0] = -v
    if dynamic:
        if v <= 0.0:
            raise ValueError(f"error_model: the dynamic model needs speed_mps > 0, got {v}")
        cf, cr, lf, lr = 2.0 * p.cf_nprad, 2.0 * p.cr_nprad, p.lf_m, p.lr_m  # per axle
        m, iz = p.mass_kg, p.yaw_inertia_kgm2
        # eq. 3.3: beta' = -r + (F_f + F_r) / (m V) - g sin(bank) / V,
        # F_f = C_f (delta - beta - l_f r / V), F_r = C_r (-beta + l_r r / V)
        a[2, 2] = -(cf + cr) / (m * v)
        a[2, 3] = -1.0 + (cr * lr - cf * lf) / (m * v * v)
        a[2, 4] = cf / (m * v)
        e[2, 1] = -1.0 / v
        # eq. 3.4: r' = (l_f F_f - l_r F_r) / I_z
        a[3, 2] = (cr * lr - cf * lf) / iz
        a[3, 3] = -(cf * lf * lf + cr * lr * lr) / (iz * v)
        a[3, 4] = cf * lf / iz
    else:
        k = steady_state_gains(p, speed_mps=speed_mps)
        a[2, 2], a[2, 4], e[2, 1] = -1.0 / tv, k.slip_per_steer / tv, k.slip_per_bank_accel / tv
        a[3, 3], a[3, 4], e[3, 1] = -1.0 / tv, k.yaw_per_steer / tv, k.yaw_per_bank_accel / tv
    a[4, 4], b[4, 0] = -1.0 / ts, 1.0 / ts
    a[5, 0] = 1.0
    return ErrorModel(a=a, b=b, e=e, speed_mps=speed_mps)


def expm_small(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-16 Taylor series.

    To machine precision for the small matrices here (norm scaled to <= 0.5: truncation below
    1e-19); used instead of scipy.linalg.expm, whose LAPACK calls stall for milliseconds under
    multi-threaded OpenBLAS on a loaded machine.
    """
    norm = float(np.abs(m).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    a = m / 2.0**squarings
    out = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 17):
        term = term @ a / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def discretise_zoh(model: ErrorModel, *, dt_s: float) -> ErrorModel:
    """Exact zero-order-hold discretisation: expm of the block matrix [[A, B E], [0, 0]] dt."""
    n, m = model.a.shape[0], model.b.shape[1] + model.e.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = model.a
    block[:n, n:] = np.hstack([model.b, model.e])
    phi = expm_small(block * dt_s)
    nb = model.b.shape[1]
    return ErrorModel(
        a=phi[:n, :n],
        b=phi[:n, n : n + nb],
        e=phi[:n, n + nb :],
        speed_mps=model.speed_mps,
        dt_s=dt_s,
    )


def discretise_euler(model: ErrorModel, *, dt_s: float) -> ErrorModel:
    """Forward Euler (the literal eq. 3.28-3.32); kept to show its instability at 0.2 s."""
    n = model.a.shape[0]
    return ErrorModel(
        a=np.eye(n) + dt_s * model.a,
        b=dt_s * model.b,
        e=dt_s * model.e,
        speed_mps=model.speed_mps,
        dt_s=dt_s,
    )
