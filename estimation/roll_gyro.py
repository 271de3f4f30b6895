"""The roll-rate gyro as a measurement of the dual UKF's lateral filter (docs/dual-ukf.md §12).

The body is rolled by `roll` about the road frame's x axis, so the body-x rate is exactly the
road frame's roll rate plus the roll rate relative to the road: omega_x = bank_rate + roll_rate
(the x row of eq. 2.8-2.13 with the body and road x axes common). The measurement is linear in
the lateral state [vy, r, bank, bank_rate, roll, roll_rate], so its update after the UKF's
[ay, yaw rate] update is the Kalman update, exact (a sequential update: the sensors' noises are
independent). `roll_rate_update` is the Python filter's (`VectorisedUkf.step(roll_rate=...)`) and
the reference of the compiled filter's, which runs the same operations in its C step
(`ukf_native_c.py`, `sum_update`; tests/test_ukf_native.py holds them together).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BANK_RATE, ROLL_RATE = 3, 5  # indices in road_models.LAT_STATES


@dataclass(frozen=True, slots=True)
class RollRateUpdate:
    """x, P after the update; innovation and its 1-sigma; `gated` when it was rejected."""

    x: np.ndarray
    P: np.ndarray
    innovation: float
    innovation_std: float
    gated: bool


def roll_rate_update(
    x: np.ndarray, P: np.ndarray, *, z: float, r_std: float, gate_sigma: float
) -> RollRateUpdate:
    """Kalman update with z = bank_rate + roll_rate + noise (std `r_std`); a NaN z or an
    innovation beyond `gate_sigma` predicted sigmas (0: no gate) leaves x, P unchanged."""
    ph = P[:, BANK_RATE] + P[:, ROLL_RATE]  # P h, h = e_bank_rate + e_roll_rate
    s = float(ph[BANK_RATE] + ph[ROLL_RATE]) + r_std * r_std
    nu = z - float(x[BANK_RATE] + x[ROLL_RATE])
    std = math.sqrt(s)
    if not math.isfinite(nu) or (gate_sigma and abs(nu) > gate_sigma * std):
        return RollRateUpdate(x=x, P=P, innovation=nu, innovation_std=std, gated=math.isfinite(nu))
    k = ph / s
    # P - K S K^T = P - (P h)(P h)^T / s: for one scalar measurement with the optimal gain the
    # Joseph form is this same matrix (at a third of its cost: 9 against 24 us); symmetrised
    # exactly, as the products round differently
    P_new = P - k[:, None] * ph
    P_new += P_new.T  # numpy copies an overlapping operand first: exact
    P_new *= 0.5
    return RollRateUpdate(x=x + k * nu, P=P_new, innovation=nu, innovation_std=std, gated=False)
