"""Longitudinal force model inputs of the dual UKF (thesis eq. 2.14-2.16, corrected 2.15).

The longitudinal filter uses the force model only through its step-to-step increment (brake
onset, throttle tip-in), so offsets of efficiency, mass or rolling resistance never bias the
speed derivative; see docs/dual-ukf.md §3. The gear comes from the bus or, when the bus reports
-1 (unknown), from the turbine speed over the wheel speed (§2.2: engine and turbine speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjdrive.models.params import VehicleParams


@dataclass(frozen=True, slots=True)
class DriveForceModel:
    """Engine and brake forces per unit mass from nominal parameters."""

    mass_kg: float
    tire_radius_m: float
    final_drive_ratio: float
    gear_ratios: tuple[float, ...]
    efficiency_per_gear: tuple[float, ...]
    brake_gain_n_per_bar: float
    brake_front_share: float
    longitudinal_stiffness_n: float  # per tyre
    drag_n_per_mps2: float  # 0.5 rho C_d A (eq. 2.17)
    rolling_resistance_n: float  # F_rolling (thesis §2.6.1)
    wheel_inertia_kgm2: float
    engine_inertia_kgm2: float
    gear_match_tolerance: float = 0.10  # relative error accepted when matching a gear ratio
    lockup_slip: float = 0.03  # |w_e - w_t| / w_e below this: torque converter locked

    @classmethod
    def from_params(cls, params: VehicleParams) -> DriveForceModel:
        pt = params.powertrain
        return cls(
            mass_kg=params.chassis.mass_kg,
            tire_radius_m=params.tire.radius_m,
            final_drive_ratio=pt.final_drive_ratio,
            gear_ratios=pt.gear_ratios,
            efficiency_per_gear=pt.efficiency_per_gear,
            brake_gain_n_per_bar=pt.brake_gain_n_per_bar,
            brake_front_share=pt.brake_front_share,
            longitudinal_stiffness_n=params.tire.longitudinal_stiffness_n,
            drag_n_per_mps2=0.5
            * params.aero.air_density_kgpm3
            * params.aero.drag_coefficient
            * params.aero.frontal_area_m2,
            rolling_resistance_n=params.tire.rolling_resistance_n,
            wheel_inertia_kgm2=params.tire.wheel_inertia_kgm2,
            engine_inertia_kgm2=pt.engine_inertia_kgm2,
        )

    def gear(self, *, reported: int, turbine_speed_radps: float, wheel_speed_mps: float) -> int:
        """Engaged gear 1..n, or 0 when neutral or not identifiable."""
        if 1 <= reported <= len(self.gear_ratios):
            return reported
        if reported == 0:
            return 0
        if not (math.isfinite(turbine_speed_radps) and math.isfinite(wheel_speed_mps)):
            return 0
        if wheel_speed_mps < 1.0:
            return 0
        ratio = (
            turbine_speed_radps * self.tire_radius_m / (wheel_speed_mps * self.final_drive_ratio)
        )
        best = min(range(len(self.gear_ratios)), key=lambda i: abs(self.gear_ratios[i] - ratio))
        if abs(self.gear_ratios[best] - ratio) > self.gear_match_tolerance * self.gear_ratios[best]:
            return 0
        return best + 1

    def locked(self, *, engine_speed_radps: float, turbine_speed_radps: float) -> bool:
        """Torque converter lock-up from the engine and turbine speeds."""
        if not (math.isfinite(engine_speed_radps) and math.isfinite(turbine_speed_radps)):
            return False
        if engine_speed_radps <= 1.0:
            return False
        return (
            abs(engine_speed_radps - turbine_speed_radps) <= self.lockup_slip * engine_speed_radps
        )

    def engine_specific_force(self, *, engine_torque_nm: float, gear: int) -> float:
        """eta T_eng i_g i_f / (r_w m) (eq. 2.15 corrected); NaN without a known gear."""
        if not 1 <= gear <= len(self.gear_ratios) or not math.isfinite(engine_torque_nm):
            return math.nan
        i = gear - 1
        force = (
            self.efficiency_per_gear[i]
            * engine_torque_nm
            * self.gear_ratios[i]
            * self.final_drive_ratio
            / self.tire_radius_m
        )
        return force / self.mass_kg

    def brake_specific_force(self, *, brake_pressure_bar: float) -> float:
        """-K_b P_brake / m (eq. 2.16); pressure below zero counts as zero."""
        return -self.brake_gain_n_per_bar * max(brake_pressure_bar, 0.0) / self.mass_kg

    def wheel_slip(
        self, *, engine_specific_force: float, brake_pressure_bar: float
    ) -> tuple[float, float, float, float]:
        """Longitudinal slip of each wheel (WHEEL_ORDER) from the force model, kappa = F_x / C_x:
        the engine drives the front axle (front-wheel drive), the brakes split by the front
        share. The ABS wheel speeds read v (1 + kappa); dividing by it removes the slip."""
        brake = self.brake_gain_n_per_bar * max(brake_pressure_bar, 0.0)
        drive = (
            engine_specific_force * self.mass_kg if math.isfinite(engine_specific_force) else 0.0
        )
        front = (max(drive, 0.0) - self.brake_front_share * brake) / (
            2.0 * self.longitudinal_stiffness_n
        )
        rear = -(1.0 - self.brake_front_share) * brake / (2.0 * self.longitudinal_stiffness_n)
        return (front, front, rear, rear)

    def resistance_specific_force(self, *, vx_mps: float) -> float:
        """-(F_aero + F_rolling) / m (eq. 2.17 and the coast-down F_rolling)."""
        return -(self.drag_n_per_mps2 * vx_mps * vx_mps + self.rolling_resistance_n) / self.mass_kg

    def rotating_mass_ratio(self, *, gear: int) -> float:
        """(4 J_w + J_e (i_g i_f)^2) / (m r_w^2): the wheel and (locked) engine inertia that the
        tyre forces also accelerate, as a fraction of the vehicle mass (0 for the engine part
        without a gear)."""
        j = 4.0 * self.wheel_inertia_kgm2
        if 1 <= gear <= len(self.gear_ratios):
            j += (
                self.engine_inertia_kgm2
                * (self.gear_ratios[gear - 1] * self.final_drive_ratio) ** 2
            )
        return j / (self.mass_kg * self.tire_radius_m**2)
