"""Hydraulic brakes: master-cylinder pressure to per-wheel brake torque (thesis eq. 2.16).

The thesis identifies the whole-vehicle brake force F_brake = K_b P (eq. 2.16, K_b = 210 N/bar
from braking in neutral, §2.6.1). We split it front/rear by `brake_front_share` (a fixed
proportioning valve), equally left/right, and turn each wheel's share into a torque at the
tire radius, so that with no wheel slip the summed ground force is exactly K_b P.
Torques are magnitudes; the plant applies them against the wheel's rotation (and as static
friction at standstill).
"""

from __future__ import annotations

import numpy as np

from mjdrive.models.params import VehicleParams


class Brakes:
    """Per-wheel brake torque in `vehicle.bus.WHEEL_ORDER` (FL, FR, RL, RR)."""

    __slots__ = ("_front_nm_per_bar", "_rear_nm_per_bar", "_last_bar", "_last")

    def __init__(self, params: VehicleParams) -> None:
        pt, r = params.powertrain, params.tire.radius_m
        self._front_nm_per_bar = 0.5 * pt.brake_front_share * pt.brake_gain_n_per_bar * r
        self._rear_nm_per_bar = 0.5 * (1.0 - pt.brake_front_share) * pt.brake_gain_n_per_bar * r
        self._last_bar = -1.0
        self._last = np.zeros(4)

    def torque_nm(self, pressure_bar: float) -> np.ndarray:
        """(4,) read-only brake torques for a pressure (negative or NaN pressure -> 0).

        The array is cached while the pressure is unchanged, so a held pedal allocates
        nothing; it is read-only so a caller cannot corrupt the cache."""
        p = pressure_bar if pressure_bar > 0.0 else 0.0  # NaN compares False -> 0
        if p != self._last_bar:
            f, r = self._front_nm_per_bar * p, self._rear_nm_per_bar * p
            out = np.array((f, f, r, r))
            out.flags.writeable = False
            self._last, self._last_bar = out, p
        return self._last
