"""LQ baseline ACC (thesis section 5.4.2): uses only the current gap error and relative speed.

State x = [d_e, v_rel] with d_e = d - d0 - tau_h v (eq. 5.24-5.25) and v_rel = v_f - v; input the
ego acceleration a; the front vehicle's acceleration is ignored (the thesis's LQ knows nothing of
the future):

    d_e' = v_rel - tau_h a,    v_rel' = -a                                   (from eq. 5.11, 5.25)

discretised exactly at Ts for a held input, then a = -K x from the discrete Riccati equation with
Q = diag(w_gap, w_vel), R = w_u. The thesis does not give its weights; the defaults equal the
NMPC's tracking weights so the comparison isolates prediction and the fuel term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_config import GapPolicy, Limits, LqConfig


@dataclass(frozen=True, slots=True)
class LqGains:
    """a = k_gap d_e + k_rel_speed v_rel; `cost_to_go` is the Riccati matrix P (x' P x is the
    optimal infinite-horizon cost, the NMPC's terminal cost)."""

    gap_1ps2: float
    rel_speed_1ps: float
    cost_to_go: np.ndarray


def lq_gains(
    *,
    weight_gap: float,
    weight_rel_speed: float,
    weight_input: float,
    gap: GapPolicy,
    sample_time_s: float,
) -> LqGains:
    """Infinite-horizon discrete LQ gains for the model above."""
    if not (weight_gap > 0 and weight_rel_speed >= 0 and weight_input > 0):
        raise ValueError("LQ weights must be positive (relative speed >= 0)")
    ts, th = sample_time_s, gap.time_gap_s
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([[-th * ts - 0.5 * ts * ts], [-ts]])
    q = np.diag([weight_gap, weight_rel_speed])
    r = np.array([[weight_input]])
    from scipy.linalg import solve_discrete_are  # here: scipy.linalg is ~0.3 s of start-up

    p = solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    return LqGains(gap_1ps2=float(-k[0, 0]), rel_speed_1ps=float(-k[0, 1]), cost_to_go=p)


class LqAcc:
    """The LQ following law, saturated to the acceleration bounds."""

    def __init__(self, *, config: LqConfig, gap: GapPolicy, limits: Limits, sample_time_s: float):
        self.gap, self.limits = gap, limits
        self.gains = lq_gains(
            weight_gap=config.weight_gap,
            weight_rel_speed=config.weight_rel_speed,
            weight_input=config.weight_input,
            gap=gap,
            sample_time_s=sample_time_s,
        )

    def accel_mps2(self, *, speed_mps: float, gap_m: float, rel_speed_mps: float) -> float:
        """Commanded acceleration from the current gap and relative speed."""
        d_err = gap_m - self.gap.desired_gap_m(speed_mps)
        a = self.gains.gap_1ps2 * d_err + self.gains.rel_speed_1ps * rel_speed_mps
        return float(np.clip(a, self.limits.accel_min_mps2, self.limits.accel_max_mps2))
