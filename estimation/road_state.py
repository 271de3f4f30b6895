"""The dual UKF's result: vehicle motion, road grade and bank, body roll (thesis ch. 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class RoadStateEstimate:
    """One estimate, public signs (docs/conventions.md): grade positive uphill, bank positive left
    edge up, roll ISO (right side down), relative to the road plane.

    `ax_bias_mps2` and `yaw_rate_bias_radps` are the estimated accelerometer-x and yaw-gyro
    biases (0 when not estimated).
    `std` holds 1-sigma values of the main states keyed like the fields (plus `bankroll_rad`, the
    std of bank + roll including their correlation). `valid` is False during the warm-up after a
    start or re-initialisation. `skipped` names the measurements not used and the inputs held at
    their last good value in this step; `gated` those the innovation gate rejected (docs/faults.md).
    `innovation` / `innovation_std` are keyed `vx_wheel`, `ax`,
    `force_model`, `ay`, `yaw_rate`, `yaw_rate_wheels` (NaN where skipped or not used).
    """

    time_s: float
    vx_mps: float
    vx_rate_mps2: float
    vy_mps: float
    yaw_rate_radps: float
    sideslip_rad: float
    grade_rad: float
    grade_rate_radps: float
    bank_rad: float
    roll_rad: float
    roll_rate_radps: float
    ax_bias_mps2: float = 0.0
    yaw_rate_bias_radps: float = 0.0
    std: dict[str, float] = field(default_factory=dict)
    valid: bool = False
    reinitialised: bool = False
    skipped: tuple[str, ...] = ()
    innovation: dict[str, float] = field(default_factory=dict)
    innovation_std: dict[str, float] = field(default_factory=dict)
    gated: tuple[str, ...] = ()  # measurements rejected by the innovation gate this step

    @property
    def bank_plus_roll_rad(self) -> float:
        """Road bank plus body roll: the body's roll relative to the horizontal (what a
        body-mounted reference IMU sees, thesis Fig. 2.21)."""
        return self.bank_rad + self.roll_rad


def sideslip_rad(*, vx_mps: float, vy_mps: float) -> float:
    """eq. 2.37, beta = atan(vy / vx); atan2 keeps it defined at standstill."""
    return math.atan2(vy_mps, abs(vx_mps)) if vx_mps != 0.0 or vy_mps != 0.0 else 0.0
