"""Innovation gate that tells a sensor fault from a fast real change (docs/faults.md).

A plain k-sigma gate rejects every innovation beyond `gate_sigma` predicted sigmas. That is
right for a fault, but a real change the process model does not expect this fast (the 60 deg
bank ramps of a speedway's clothoids: bank rates of 0.7 rad/s, where the random-walk model
of a public road's bank rate allows a few hundredths) also drives the innovation past the gate,
and a filter that rejects it predicts open-loop, its covariance small, and never recovers.

The two differ in how they arrive. Sensor faults of the kinds the stack meets (a bias step, a
stuck or dead signal, a spike) arrive in one sample: the innovation jumps past the gate
between two filter steps. A real change of a road and a car reaches the sensors through
bounded accelerations: the innovation creeps past the gate, its step-to-step change staying
small. So, per measurement component,

- a *jump*: beyond the gate, and the change of the normalised innovation since the previous
  step alone exceeds `gate_sigma` (|nu_k - nu_{k-1}| > gate sigma_k): rejected, and every
  following step of the same rejection run too (the caller's `gate_accept_s` rule decides
  when a persistent one is a new level);
- a *drift*: beyond the gate, but arrived gradually, and beyond it on the same side for
  `drift_steps` consecutive steps (sensor noise larger than the filter assumes also creeps
  past the gate now and then, but not for several steps on one side; without this rule, x4
  noise inflated the covariance into divergence): accepted, with the prior covariance inflated
  first so that the innovation is consistent (a fading-memory / strong-tracking step, Xia,
  Rao, Ying and Shen, "Adaptive fading Kalman filter with an application", Automatica 30
  (1994); lambda = (nu^2 - R) / (S - R) makes nu one predicted sigma of S(lambda) = lambda
  (S - R) + R, the innovation covariance of lambda P for a measurement linear in the state).
  Until then it is rejected, as a plain gate would.

For white noise the normalised step change has a standard deviation of sqrt(2): a false jump
needs a 3.5-sigma sample on top of an innovation already beyond the gate. A slow drift of a
sensor (a bias ramp) is, by this test, a real change: no single-channel test can tell them
apart (docs/faults.md, limits).
"""

from __future__ import annotations

import math

import numpy as np


class InnovationGate:
    """Per-component jump / drift classification over consecutive filter steps."""

    def __init__(
        self,
        size: int,
        *,
        gate_sigma: float,
        max_inflation: float = 1e4,
        target_sigma: float = 1.0,
        drift_steps: int = 5,
    ) -> None:
        if not gate_sigma > 1.0:
            raise ValueError(f"InnovationGate: gate_sigma must exceed 1, got {gate_sigma}")
        if not max_inflation >= 1.0:
            raise ValueError(f"InnovationGate: max_inflation must be >= 1, got {max_inflation}")
        self.gate_sigma = float(gate_sigma)
        self.max_inflation = float(max_inflation)
        self.target_sigma = float(target_sigma)
        if drift_steps < 1:
            raise ValueError(f"InnovationGate: drift_steps must be >= 1, got {drift_steps}")
        self.drift_steps = int(drift_steps)
        self._size = size
        self._beyond_run = [0] * size  # consecutive steps beyond the gate on one side
        self._previous = [math.nan] * size  # last normalised innovation per component
        self._faulted = [False] * size  # inside a rejection run that began by a jump
        self.inflations = 0  # steps on which the covariance was inflated
        # counts every change of the history (a compiled step that wrote it last skips the
        # copy in while it is unchanged: `ukf_native`)
        self.changes = 0

    def reset(self) -> None:
        """Forget the history (after the filter is re-initialised)."""
        self.changes += 1
        self._previous = [math.nan] * self._size
        self._faulted = [False] * self._size
        self._beyond_run = [0] * self._size

    def history(self) -> list[float]:
        """The per-component history as one list: normalised innovations, fault flags (0/1),
        one-sided run lengths (what a compiled step reads, `ukf_native`)."""
        return self._previous + self._faulted + self._beyond_run

    def set_history(self, values: list[float]) -> None:
        """Restore the history from `history()`'s layout (flags and counts as floats: `screen`
        reads them as truth values and numbers)."""
        m = self._size
        self.changes += 1
        self._previous, self._faulted, self._beyond_run = (
            values[:m],
            values[m : 2 * m],
            values[2 * m :],
        )

    def screen(
        self, innovation: np.ndarray, s_diag: np.ndarray, r_diag: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """(rejected components, covariance inflation factor >= 1) for one step's innovation
        (NaN where no measurement), its predicted variances S_ii and the noise variances R_ii.
        Per component in Python floats: two or three components a filter, where numpy's
        per-call cost was most of a dual-UKF step's gate."""
        gate, target_var = self.gate_sigma, self.target_sigma**2
        previous, faulted, run = self._previous, self._faulted, self._beyond_run
        self.changes += 1
        need_max, drifting = -math.inf, False
        rejected = [False] * len(faulted)
        for i, (x, s, r) in enumerate(
            zip(innovation.tolist(), s_diag.tolist(), r_diag.tolist(), strict=True)
        ):
            ok = math.isfinite(x)
            nu = x / math.sqrt(max(s, 1e-300)) if ok else math.nan
            beyond = ok and abs(nu) > gate
            jump = beyond and not abs(nu - previous[i]) <= gate  # a NaN history: a jump
            faulted[i] = beyond and (faulted[i] or jump)
            same_side = beyond and run[i] and (nu > 0.0) == (previous[i] > 0.0)
            run[i] = run[i] + 1 if same_side else int(beyond)
            previous[i] = nu
            if faulted[i] or (beyond and run[i] < self.drift_steps):
                rejected[i] = True  # a fault, or not yet a sustained one-sided drift (noise)
            elif beyond:  # a drift
                drifting = True
                need_max = max(need_max, (x * x / target_var - r) / max(s - r, 1e-300))
        inflation = 1.0
        if drifting:
            inflation = float(min(max(1.0, need_max), self.max_inflation))
            if math.isfinite(inflation) and inflation > 1.0:
                self.inflations += 1
            else:
                inflation = 1.0
        return np.array(rejected, dtype=bool), inflation
