"""The front car's small speed wander treated as noise (issue 19, `EconomicConfig.lead_wander_mps`).

Behind a recorded ACC follower the front car's speed wanders +-0.1-0.4 m/s around its mean for
seconds at a time. A controller that tracks that wander pays for it: at these loads in top
gear 0.25 m/s^2 doubles the fuel rate, and the fuel spent re-accelerating is not won back by
the coast after it. The whole-window optimum (docs/acc-pareto.md, "The ceiling") holds its
speed and lets the gap breathe. A front car that follows its own leader returns to its mean
speed, so the predicted motion is a return to it when the wander is small:

    v_f(t) = vbar_f + (v_f,0 - vbar_f) exp(-t / T_r)
    a_f(t) = -(v_f,0 - vbar_f) / T_r exp(-t / T_r)     (per step: its mean over the step)

vbar_f: the front car's speed (ego speed plus range rate) low-pass filtered with time constant
`lead_mean_time_s` (first order, the ACC's sample time); T_r = `lead_revert_s`. It replaces
the prediction only while the wander is small: |v_f,0 - vbar_f| <= `lead_wander_mps` and the
prediction's own accelerations within `lead_wander_accel_mps2` (a front car that really
brakes or accelerates keeps its prediction). The filter restarts with a new front track.
With `lead_wander_after_preview` the prediction is kept over the steps it covers (a V2V plan's
4 s) and the return to the mean starts from its last speed, v_f,0 + Ts sum a_f over them.
Inputs are the radar's front track and the ego's wheel speed: no truth.
"""

from __future__ import annotations

import numpy as np

from mjdrive.control.acc_economic_config import EconomicConfig


class LeadWander:
    """The front car's mean speed (first-order filter) and the wander-as-noise prediction."""

    def __init__(self, config: EconomicConfig) -> None:
        self.config = config
        self._mean: float | None = None
        self._track: int | None = None

    def reset(self) -> None:
        self._mean, self._track = None, None

    @property
    def enabled(self) -> bool:
        return self.config.lead_wander_mps > 0.0

    def update(self, lead_speed_mps: float, track_id: int) -> float:
        """One sample of the front car's speed; returns the filtered mean (m/s)."""
        v = float(lead_speed_mps)
        if self._mean is None or track_id != self._track or not np.isfinite(self._mean):
            self._mean, self._track = v, track_id
            return v
        alpha = min(self.config.sample_time_s / max(self.config.lead_mean_time_s, 1e-9), 1.0)
        self._mean += alpha * (v - self._mean)
        return self._mean

    def lead_accel(self, lead_accel_mps2: np.ndarray, lead_speed_mps: float,
                   covered: int) -> np.ndarray:  # fmt: skip
        """The horizon's a_f: the return to the mean speed if the wander is small (see the
        module docstring), else `lead_accel_mps2` unchanged. Call after `update`."""
        cfg, seq = self.config, np.asarray(lead_accel_mps2, dtype=float)
        if not self.enabled or self._mean is None:
            return seq
        ts, kept = cfg.sample_time_s, max(int(covered), 1)
        own = seq[:kept]
        if cfg.lead_wander_after_preview:  # the return starts where the prediction ends
            if kept >= seq.size:
                return seq
            dev = float(lead_speed_mps) + ts * float(np.sum(own)) - self._mean
        else:
            dev, kept = float(lead_speed_mps) - self._mean, 0
        if abs(dev) > cfg.lead_wander_mps or np.max(np.abs(own)) > cfg.lead_wander_accel_mps2:
            return seq
        t = ts * np.arange(seq.size - kept)
        # the mean over each step of the exponential return (so v_f lands on the path exactly)
        tr = cfg.lead_revert_s
        step = np.exp(-t / tr) * (1.0 - np.exp(-ts / tr)) * tr / ts
        return np.concatenate([seq[:kept], -dev / tr * step])
