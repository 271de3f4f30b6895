"""The closed-loop lag from commanded to actual acceleration, identified on a recorded run.

The thesis models the low-level loop as a first-order lag (eq. 5.13) without giving tau_a. This
fits that model to a run: for each candidate tau, the commanded acceleration
(`commands/acceleration_mps2`) is filtered by the exact discrete first-order lag at the trace's
row period, and compared with the truth acceleration (`truth/ax_mps2`). The RMS residual per
tau says which lag the plant (low-level tracker + powertrain + tires) actually has; the NMPC's
`actuator_lag_s` is chosen from it (docs/acc.md).
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.trace import Trace

SKIP_S = 1.0  # the start, where the filter's initial state dominates


def lag_fit_residuals(trace: Trace, *, taus_s: tuple[float, ...]) -> dict[float, float]:
    """RMS (m/s^2) of truth ax minus the commanded acceleration through a lag tau, per tau."""
    t = trace.time_s
    if t.size < 3:
        raise ValueError("lag_fit_residuals: the trace needs at least 3 rows")
    dt = float(np.median(np.diff(t)))
    command = np.nan_to_num(trace.column("commands/acceleration_mps2"))
    actual = trace.column("truth/ax_mps2")
    keep = t >= t[0] + SKIP_S
    out = {}
    for tau in taus_s:
        if not tau > 0.0:
            raise ValueError(f"lag_fit_residuals: taus_s must be > 0, got {tau}")
        alpha = math.exp(-dt / tau)
        model = np.empty_like(actual)
        model[0] = actual[0]
        for k in range(1, t.size):
            model[k] = alpha * model[k - 1] + (1.0 - alpha) * command[k - 1]
        out[tau] = float(np.sqrt(np.mean((model - actual)[keep] ** 2)))
    return out
