"""The first-order lag fit recovers the lag of a synthetic command/response pair."""

from __future__ import annotations

import math

import pytest

from mjdrive.scenarios.studies.actuator_lag import lag_fit_residuals
from mjdrive.scenarios.trace import Trace


def _trace(tau: float) -> Trace:
    trace, a, dt = Trace(), 0.0, 0.05
    alpha = math.exp(-dt / tau)
    for k in range(400):
        command = 1.0 if (k // 40) % 2 else -0.5
        trace.begin_row(k * dt)
        trace.scalar("commands/acceleration_mps2", command)
        trace.scalar("truth/ax_mps2", a)
        a = alpha * a + (1.0 - alpha) * command
    trace.finish()
    return trace


def test_the_true_lag_fits_best():
    residuals = lag_fit_residuals(_trace(0.2), taus_s=(0.05, 0.1, 0.2, 0.4))
    assert min(residuals, key=residuals.get) == 0.2
    assert residuals[0.2] < 1e-9 < residuals[0.1]


def test_bad_tau_is_refused():
    with pytest.raises(ValueError, match="taus_s"):
        lag_fit_residuals(_trace(0.2), taus_s=(0.0,))
