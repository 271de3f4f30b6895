"""The ACC's own fuel model (thesis eq. 5.4-5.10): a polynomial fit to the engine map.

    m_base = c0 + c1 w + c2 T + c3 w^2 + c4 w T                                   (5.4)
    w = i_g i_f v / r_w,   T = r_w (M a + F_air + F_rr) / (i_g i_f eta)           (5.5-5.7)

Corrections (docs/acc.md, digest 4.2): standard ratios (> 1), so (5.5) multiplies by the
ratios and (5.6) divides by them and by the driveline efficiency eta the thesis omits. Units
here are w in rad/s, T in N m and fuel in g/s (the thesis's kg/h is 3.6 x g/s). The adjustment
(5.9)-(5.10) as printed gives 0, not the 1.13 kg/h idle flow, at m_l = 0; this module uses the
smooth floor m_f = f + (m_l - f)(1/2 + atan(k (m_l - f)) / pi) of the digest with the floor f = 0
by default (the plant's engine map cuts fuel on overrun) and the thesis's k = 50 h/kg
(180 s/g). `thesis_adjustment` keeps the printed form for comparison.

Every function accepts numpy arrays or CasADi symbols (the NMPC builds its cost from them).
The plant's fuel figures never come from here: they come from `models.engine_map`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mjdrive.models.engine_map import RPM_PER_RADPS, EngineMap
from mjdrive.models.params import VehicleParams

THESIS_ADJ_GAIN_S_PER_G = 50.0 * 3.6  # 50 h/kg of eq. 5.9, for fuel in g/s


def _atan(x):
    if isinstance(x, ca.SX | ca.MX | ca.DM):
        return ca.atan(x)
    return np.arctan(x)


@dataclass(frozen=True, slots=True)
class FuelFit:
    """Coefficients of eq. 5.4 (w rad/s, T N m, g/s) and the fit quality on its range."""

    coefficients: tuple[float, float, float, float, float]
    r_squared: float
    rms_gps: float
    max_abs_error_gps: float
    mean_rate_gps: float
    n_points: int
    speed_range_rpm: tuple[float, float]
    torque_range_nm: tuple[float, float]


def _design(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(w), w, t, w * w, w * t])


def fit_fuel_map(
    engine_map: EngineMap,
    *,
    speed_range_rpm: tuple[float, float] = (1000.0, 4000.0),
    torque_range_nm: tuple[float, float] = (-40.0, 200.0),
    n_speed: int = 31,
    n_torque: int = 41,
) -> FuelFit:
    """Least-squares fit of eq. 5.4 to the engine map over the ACC operating range.

    The range follows Fig. 5.2 (1000-4000 rpm) widened in torque down to light engine braking,
    where the ACC spends much of its time; points above full load or below closed throttle are
    not operating points and are left out.
    """
    if not (0.0 < speed_range_rpm[0] < speed_range_rpm[1]):
        raise ValueError(
            f"fit_fuel_map: speed_range_rpm must be (low, high) > 0, got {speed_range_rpm}"
        )
    if not torque_range_nm[0] < torque_range_nm[1]:
        raise ValueError(
            f"fit_fuel_map: torque_range_nm must be (low, high), got {torque_range_nm}"
        )
    w_axis = np.linspace(*speed_range_rpm, n_speed) / RPM_PER_RADPS
    t_axis = np.linspace(*torque_range_nm, n_torque)
    w, t = (g.ravel() for g in np.meshgrid(w_axis, t_axis, indexing="ij"))
    keep = (t <= engine_map.max_torque_nm(w)) & (t >= engine_map.motoring_torque_nm(w))
    w, t = w[keep], t[keep]
    fuel = np.asarray(engine_map.fuel_rate_gps(w, t))
    coeffs, *_ = np.linalg.lstsq(_design(w, t), fuel, rcond=None)
    resid = fuel - _design(w, t) @ coeffs
    ss_tot = float(np.sum((fuel - fuel.mean()) ** 2))
    return FuelFit(
        coefficients=tuple(float(c) for c in coeffs),
        r_squared=1.0 - float(np.sum(resid**2)) / ss_tot,
        rms_gps=float(np.sqrt(np.mean(resid**2))),
        max_abs_error_gps=float(np.max(np.abs(resid))),
        mean_rate_gps=float(fuel.mean()),
        n_points=int(fuel.size),
        speed_range_rpm=speed_range_rpm,
        torque_range_nm=torque_range_nm,
    )


@dataclass(frozen=True, slots=True)
class Driveline:
    """What eq. 5.5-5.7 need from the vehicle, SI."""

    mass_kg: float
    wheel_radius_m: float
    final_drive_ratio: float
    gear_ratios: tuple[float, ...]
    efficiency_per_gear: tuple[float, ...]
    drag_factor_kgpm: float  # 1/2 rho A C_d
    rolling_resistance_n: float

    @classmethod
    def from_params(cls, params: VehicleParams) -> Driveline:
        a, pt = params.aero, params.powertrain
        return cls(
            mass_kg=params.chassis.mass_kg,
            wheel_radius_m=params.tire.radius_m,
            final_drive_ratio=pt.final_drive_ratio,
            gear_ratios=pt.gear_ratios,
            efficiency_per_gear=pt.efficiency_per_gear,
            drag_factor_kgpm=0.5 * a.air_density_kgpm3 * a.frontal_area_m2 * a.drag_coefficient,
            rolling_resistance_n=params.tire.rolling_resistance_n,
        )

    def check_gear(self, gear: int) -> int:
        if not 1 <= int(gear) <= len(self.gear_ratios):
            raise ValueError(f"gear must be in 1..{len(self.gear_ratios)}, got {gear}")
        return int(gear)

    def speed_ratio_1pm(self, gear: int) -> float:
        """w_e / v = i_g i_f / r_w (rad per m), eq. 5.5."""
        g = self.check_gear(gear)
        return self.gear_ratios[g - 1] * self.final_drive_ratio / self.wheel_radius_m

    def road_load_n(self, speed_mps, accel_mps2):
        """M a + F_air + F_rr (eq. 5.6-5.7), flat road, no rotating inertia."""
        return (
            self.mass_kg * accel_mps2
            + self.drag_factor_kgpm * speed_mps * speed_mps
            + self.rolling_resistance_n
        )

    def engine_speed_radps(self, speed_mps, gear: int):
        """Eq. 5.5 (corrected ratio convention), torque converter locked."""
        return self.speed_ratio_1pm(gear) * speed_mps

    def engine_torque_nm(self, speed_mps, accel_mps2, gear: int):
        """Eq. 5.6 with the driveline efficiency: engine torque that produces the road load."""
        eta = self.efficiency_per_gear[self.check_gear(gear) - 1]
        return self.road_load_n(speed_mps, accel_mps2) / (self.speed_ratio_1pm(gear) * eta)


def smooth_floor(rate_gps, floor_gps: float = 0.0, gain_s_per_g: float = THESIS_ADJ_GAIN_S_PER_G):
    """No-negative-fuel adjustment (eq. 5.9-5.10 as corrected): ~rate above the floor,
    ~floor below it; the arctan blend of the thesis, centred on the floor."""
    x = rate_gps - floor_gps
    return floor_gps + x * (0.5 + _atan(gain_s_per_g * x) / np.pi)


def thesis_adjustment(rate_gps, gain_s_per_g: float = THESIS_ADJ_GAIN_S_PER_G):
    """Eq. 5.9-5.10 exactly as printed: m_l (1.05 atan(50 m_l) / pi + 0.475), m_l in kg/h."""
    return rate_gps * (1.05 * _atan(gain_s_per_g * rate_gps) / np.pi + 0.475)


@dataclass(frozen=True, slots=True)
class FuelLinearisation:
    """Eq. 5.8 about (v0, a0): m_l = rate + d_dv (v - v0) + d_da (a - a0), g/s."""

    speed_mps: float
    accel_mps2: float
    rate_gps: float
    d_dv: float
    d_da: float


class FuelModel:
    """Eq. 5.4-5.10 for one vehicle: fitted map, driveline kinematics, floor."""

    def __init__(self, *, fit: FuelFit, driveline: Driveline, floor_gps: float = 0.0) -> None:
        self.fit = fit
        self.driveline = driveline
        self.floor_gps = float(floor_gps)

    @classmethod
    def from_params(cls, params: VehicleParams, engine_map: EngineMap, **fit_kwargs) -> FuelModel:
        return cls(
            fit=fit_fuel_map(engine_map, **fit_kwargs), driveline=Driveline.from_params(params)
        )

    def base_rate_gps(self, engine_speed_radps, engine_torque_nm):
        """Eq. 5.4 (g/s)."""
        c0, c1, c2, c3, c4 = self.fit.coefficients
        w, t = engine_speed_radps, engine_torque_nm
        return c0 + c1 * w + c2 * t + c3 * w * w + c4 * w * t

    def unadjusted_rate_gps(self, speed_mps, accel_mps2, gear: int):
        """f(v, a) = eq. 5.4 at eq. 5.5-5.6."""
        d = self.driveline
        return self.base_rate_gps(
            d.engine_speed_radps(speed_mps, gear), d.engine_torque_nm(speed_mps, accel_mps2, gear)
        )

    def rate_gps(self, speed_mps, accel_mps2, gear: int):
        """Adjusted fuel rate (eq. 5.10 with the corrected floor) at speed and acceleration."""
        return smooth_floor(self.unadjusted_rate_gps(speed_mps, accel_mps2, gear), self.floor_gps)

    def linearise(self, *, speed_mps: float, accel_mps2: float, gear: int) -> FuelLinearisation:
        """Eq. 5.8 with the analytic partial derivatives of the digest (4.2)."""
        d = self.driveline
        c0, c1, c2, c3, c4 = self.fit.coefficients
        ratio = d.speed_ratio_1pm(gear)
        eta = d.efficiency_per_gear[gear - 1]
        w = ratio * speed_mps
        t = d.engine_torque_nm(speed_mps, accel_mps2, gear)
        d_dv = (c1 + 2 * c3 * w + c4 * t) * ratio + (c2 + c4 * w) * (
            2 * d.drag_factor_kgpm * speed_mps / (ratio * eta)
        )
        d_da = (c2 + c4 * w) * d.mass_kg / (ratio * eta)
        return FuelLinearisation(
            speed_mps=float(speed_mps),
            accel_mps2=float(accel_mps2),
            rate_gps=float(self.base_rate_gps(w, t)),
            d_dv=float(d_dv),
            d_da=float(d_da),
        )
