"""Hydrodynamic torque converter: capacity (K-factor) and torque-ratio curves.

The thesis assumes the converter locked (eq. 2.15, §2.6.1) and gives no converter data, so this
is the standard quasi-static model (Kotwicki 1982, SAE 820393; Gillespie, *Fundamentals of
Vehicle Dynamics*, §2):

- speed ratio SR = w_turbine / w_pump;
- pump (impeller) torque T_p = (w_pump / K)^2 below the coupling point SR_c, where K is the
  capacity factor `params.powertrain.converter_k_factor` (rad/s per sqrt(N m));
- above SR_c the capacity rises until the torque vanishes at SR = 1; we use the slip-linear
  form T_p = w_p (w_p - w_t) / (K^2 (1 - SR_c)), continuous with the quadratic at SR_c and
  smooth through SR = 1, so overrun (SR > 1, the wheels driving the engine) gives negative
  pump torque without a special case;
- turbine torque T_t = TR(SR) T_p, TR falling linearly from the stall ratio TR_0 at SR = 0 to
  1 at SR_c (the coupling range above it has TR = 1).

- in overrun (SR > 1) the converter works as a reversed, poorly shaped turbine and its
  capacity is lower; the torque there is scaled by `OVERRUN_CAPACITY_RATIO` (Kotwicki
  reports reverse capacity a half to a third of forward capacity).

TR_0 = 2.0, SR_c = 0.85 and the overrun ratio are typical of passenger-car converters
(Kotwicki; Gillespie Fig. 2.15); they are module constants because the parameter set has no
fields for them.

Compiled twin in `vehicle.powertrain_native` (the plant's hot path); change both together
(tests/test_powertrain_native.py compares them).
"""

from __future__ import annotations

from dataclasses import dataclass

STALL_TORQUE_RATIO = 2.0
COUPLING_SPEED_RATIO = 0.85
OVERRUN_CAPACITY_RATIO = 0.5


@dataclass(frozen=True, slots=True)
class ConverterTorque:
    """Pump torque, its derivative with pump speed (for the semi-implicit engine update), and
    turbine torque."""

    pump_torque_nm: float
    pump_slope_nmsprad: float
    turbine_torque_nm: float


class TorqueConverter:
    """Quasi-static converter of capacity factor K (rad/s per sqrt(N m))."""

    __slots__ = ("k_factor", "_inv_k2", "_inv_k2_coupling")

    def __init__(self, *, k_factor: float) -> None:
        if not k_factor > 0.0:
            raise ValueError(f"powertrain.converter_k_factor must be > 0, got {k_factor}")
        self.k_factor = float(k_factor)
        self._inv_k2 = 1.0 / (self.k_factor * self.k_factor)
        self._inv_k2_coupling = self._inv_k2 / (1.0 - COUPLING_SPEED_RATIO)

    @property
    def coupling_coefficient(self) -> float:
        """c in T_p = w_p (w_p - w_t) c, the coupling-range law, N m s^2/rad^2."""
        return self._inv_k2_coupling

    @staticmethod
    def torque_ratio(speed_ratio: float) -> float:
        """TR(SR): TR_0 at stall, 1 at and above the coupling point."""
        if speed_ratio >= COUPLING_SPEED_RATIO:
            return 1.0
        sr = speed_ratio if speed_ratio > 0.0 else 0.0
        return STALL_TORQUE_RATIO - (STALL_TORQUE_RATIO - 1.0) * sr / COUPLING_SPEED_RATIO

    def pump_torque(self, pump_radps: float, turbine_radps: float) -> tuple[float, float]:
        """(T_p, dT_p/dw_p) at pump speed w_p >= 0 and any turbine speed."""
        w_p = pump_radps if pump_radps > 0.0 else 0.0
        if turbine_radps <= COUPLING_SPEED_RATIO * w_p:
            return w_p * w_p * self._inv_k2, 2.0 * w_p * self._inv_k2
        c = self._inv_k2_coupling
        if turbine_radps > w_p:
            c *= OVERRUN_CAPACITY_RATIO
        return w_p * (w_p - turbine_radps) * c, (2.0 * w_p - turbine_radps) * c

    def turbine_slope(self, pump_radps: float) -> float:
        """Upper bound of -dT_t/dw_t (the coupling-range slope), N m s/rad."""
        return max(pump_radps, 0.0) * self._inv_k2_coupling

    def evaluate(self, *, pump_radps: float, turbine_radps: float) -> ConverterTorque:
        """Pump and turbine torque (allocates a result; the powertrain's hot path uses the
        tuple form `pump_torque` and `torque_ratio` directly)."""
        t_p, slope = self.pump_torque(pump_radps, turbine_radps)
        sr = turbine_radps / pump_radps if pump_radps > 1e-9 else 1.0
        t_t = t_p * self.torque_ratio(sr) if t_p > 0.0 else t_p
        return ConverterTorque(pump_torque_nm=t_p, pump_slope_nmsprad=slope, turbine_torque_nm=t_t)
