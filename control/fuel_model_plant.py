"""A fuel model consistent with the plant's powertrain, for the economic ACC (issue 19).

The five-term quadratic of eq. 5.4 (`control.fuel_model`) cannot follow the engine map's
Willans line to zero at closed throttle and over-predicts the plant by 14-15 % at the ACC's
light loads (docs/acc.md). This model keeps the physics the plant has and fits only the
fired part of the map:

    w_t = i_g i_f v / r_w                                  turbine speed (eq. 5.5)
    F   = M_eff a + 1/2 rho C_d A v^2 + F_rr,  M_eff = M + 4 J_w / r_w^2 + J_e (i_g i_f / r_w)^2
    T   = F r_w / (i_g i_f eta)                            engine torque at the pump (eq. 5.6)
    tau = T - T_mot(w_e)                                   torque the throttle adds, T_mot < 0
    s   = softplus(tau),   h = softplus(T - T_lo)        T_lo the map's lowest mapped torque
    m   = s P3(w) + h P3(w) + h^2 P2(w) + h^3 P1(w)         (13 terms, w scaled by 300 rad/s)

- fuel cut-off on overrun: s -> 0 as tau -> 0 (closed throttle, no fuel; the brakes do the
  rest); between closed throttle and T_lo the map is a Willans line (linear in s), above T_lo
  its BSFC surface: the hinge h puts the kink where the map has it;
- idle: where the engine turns at about idle speed the flow never falls below the idle flow
  (a smooth max, blended in by a sigmoid of w_e around 1.05 w_idle as the map does);
- torque converter: below `lockup_speed_mps` the engine speed follows the coupling law
  T = c w_e (w_e - w_t), c = 1 / (K^2 (1 - SR_c)) (Kotwicki, SR_c = 0.85), held at idle or above;
- the engaged gear enters through i_g, eta and the reflected engine inertia.

The 13 coefficients are a least-squares fit to `EngineMap.fuel_rate_gps` over the ACC's range
(idle to 4000 rpm, closed throttle to full load or 250 N m), weighted by 1 / rate so the fit
minimises relative error at light load. Every function takes floats, numpy arrays or CasADi
symbols. The plant's fuel figures still come only from `models.engine_map`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from mjdrive.control.fuel_model import Driveline
from mjdrive.models.engine_map import IDLE_FUEL_RATE_GPS, RPM_PER_RADPS, EngineMap
from mjdrive.models.params import VehicleParams

COUPLING_SPEED_RATIO = 0.85  # SR_c of a passenger-car converter (Kotwicki 1982, SAE 820393)
SOFTPLUS_TORQUE_NM = 2.0  # width of the smooth cut-off kink
HINGE_WIDTH_NM = 3.0  # width of the smooth Willans-to-map kink
SPEED_SCALE_RADPS = 300.0
IDLE_BLEND_RADPS = 1.5  # width of the idle-floor blend in engine speed
IDLE_BLEND_CENTRE = 1.08  # x w_idle: the map floors at 1.05 w_idle; the blend is on there
FIT_TARGET_PCT = 3.0  # issue 19: the model matches the plant within 3 % over the ACC range


def _is_casadi(x) -> bool:
    return isinstance(x, ca.SX | ca.MX | ca.DM)


def softplus(x, width: float):
    """width * log(1 + exp(x / width)): smooth max(x, 0)."""
    if _is_casadi(x):
        z = x / width
        return width * (ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z))))
    return width * np.logaddexp(0.0, np.asarray(x, dtype=float) / width)


def _sigmoid(x):
    if _is_casadi(x):
        return 0.5 * (1.0 + ca.tanh(0.5 * x))
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(x, dtype=float)))


def _sqrt(x):
    return ca.sqrt(x) if _is_casadi(x) else np.sqrt(x)


@dataclass(frozen=True, slots=True)
class PlantFuelFit:
    """The coefficients and the fit's quality on its grid; errors relative to the map's fuel."""

    coefficients: tuple[float, ...]
    hinge_torque_nm: float  # T_lo
    motoring_coefficients: tuple[float, float, float]  # T_mot = m0 + m1 w + m2 w^2
    mean_abs_error_pct: float  # mean |model - map| / mean map rate over the grid
    total_error_pct: float  # (sum model - sum map) / sum map: the bias over the grid
    max_abs_error_gps: float
    n_points: int


def _fit_basis(w, s, h):
    """s P3(w) + h P3(w) + h^2 P2(w) + h^3 P1(w), w scaled by SPEED_SCALE_RADPS."""
    x = w / SPEED_SCALE_RADPS
    x2 = x * x
    h2 = h * h
    return [s, s * x, s * x2, s * x2 * x, h, h * x, h * x2, h * x2 * x,
            h2, h2 * x, h2 * x2, h2 * h, h2 * h * x]  # fmt: skip


def fit_plant_fuel(
    engine_map: EngineMap,
    *,
    max_speed_rpm: float = 4000.0,
    max_torque_nm: float = 250.0,
    n_speed: int = 41,
    n_torque: int = 61,
) -> PlantFuelFit:
    """Weighted least squares of the fired model to the engine map (closed throttle to full
    load, idle to `max_speed_rpm`); idle-speed points are left to the idle floor."""
    w_idle = engine_map.idle_speed_radps
    w_axis = np.linspace(1.1 * w_idle, max_speed_rpm / RPM_PER_RADPS, n_speed)
    probe = np.array([0.0, 200.0, 400.0])
    mot = np.polyfit(probe, engine_map.motoring_torque_nm(probe), 2)[::-1]
    t_lo = float(engine_map.torque_grid_nm[0])
    rows, target = [], []
    for w in w_axis:
        t_mot = float(engine_map.motoring_torque_nm(w))
        t_hi = min(float(engine_map.max_torque_nm(w)), max_torque_nm)
        t = np.linspace(t_mot, t_hi, n_torque)[1:]
        rows.append(np.column_stack(_fit_basis(w, t - t_mot, softplus(t - t_lo, HINGE_WIDTH_NM))))
        target.append(np.asarray(engine_map.fuel_rate_gps(np.full_like(t, w), t)))
    a, y = np.vstack(rows), np.concatenate(target)
    weight = 1.0 / np.maximum(y, 0.1)
    coeffs, *_ = np.linalg.lstsq(a * weight[:, None], y * weight, rcond=None)
    resid = a @ coeffs - y
    return PlantFuelFit(
        coefficients=tuple(float(c) for c in coeffs),
        hinge_torque_nm=t_lo,
        motoring_coefficients=(float(mot[0]), float(mot[1]), float(mot[2])),
        mean_abs_error_pct=100.0 * float(np.mean(np.abs(resid)) / np.mean(y)),
        total_error_pct=100.0 * float(np.sum(resid) / np.sum(y)),
        max_abs_error_gps=float(np.max(np.abs(resid))),
        n_points=int(y.size),
    )


@dataclass(frozen=True, slots=True)
class PlantDriveline(Driveline):
    """The nominal driveline the model needs (SI), from `VehicleParams`: eq. 5.5-5.7's
    `Driveline` plus the inertias, the converter and the idle speed."""

    wheel_inertia_kgm2: float  # one wheel
    engine_inertia_kgm2: float
    lockup_speed_mps: float
    converter_k_factor: float
    idle_speed_radps: float

    @classmethod
    def from_params(cls, params: VehicleParams) -> PlantDriveline:
        pt = params.powertrain
        base = Driveline.from_params(params)
        return cls(
            **{f.name: getattr(base, f.name) for f in fields(Driveline)},
            wheel_inertia_kgm2=params.tire.wheel_inertia_kgm2,
            engine_inertia_kgm2=pt.engine_inertia_kgm2,
            lockup_speed_mps=pt.lockup_speed_mps,
            converter_k_factor=pt.converter_k_factor,
            idle_speed_radps=pt.idle_speed_rpm / RPM_PER_RADPS,
        )

    def speed_ratio_1pm(self, gear: int) -> float:
        """i_g i_f / r_w (rad per m)."""
        if not 1 <= int(gear) <= len(self.gear_ratios):
            raise ValueError(f"gear must be in 1..{len(self.gear_ratios)}, got {gear}")
        return self.gear_ratios[int(gear) - 1] * self.final_drive_ratio / self.wheel_radius_m

    def engine_speed_radps(self, speed_mps, gear: int):
        """Turbine (locked: engine) speed, eq. 5.5; what the gear feasibility checks."""
        return self.speed_ratio_1pm(gear) * speed_mps

    def gear_terms(self, gear: int) -> tuple[float, float, float]:
        """(ratio, eta, M_eff) of a gear: what the model needs of it."""
        ratio = self.speed_ratio_1pm(gear)
        m_eff = (
            self.mass_kg
            + 4.0 * self.wheel_inertia_kgm2 / self.wheel_radius_m**2
            + self.engine_inertia_kgm2 * ratio * ratio
        )
        return ratio, self.efficiency_per_gear[int(gear) - 1], m_eff


class PlantFuelModel:
    """Fuel rate (g/s) at speed, acceleration and gear, as the plant burns it (module doc)."""

    def __init__(self, *, fit: PlantFuelFit, driveline: PlantDriveline) -> None:
        self.fit, self.driveline = fit, driveline
        k = driveline.converter_k_factor
        self._coupling = 1.0 / (k * k * (1.0 - COUPLING_SPEED_RATIO))

    @classmethod
    def from_params(cls, params: VehicleParams, engine_map: EngineMap) -> PlantFuelModel:
        return cls(fit=fit_plant_fuel(engine_map), driveline=PlantDriveline.from_params(params))

    def motoring_torque_nm(self, engine_speed_radps):
        m0, m1, m2 = self.fit.motoring_coefficients
        w = engine_speed_radps
        return m0 + m1 * w + m2 * w * w

    def engine_rate_gps(self, engine_speed_radps, engine_torque_nm):
        """The fitted map at an engine operating point, with cut-off and the idle floor."""
        w = engine_speed_radps
        t = engine_torque_nm
        s = softplus(t - self.motoring_torque_nm(w), SOFTPLUS_TORQUE_NM)
        h = softplus(t - self.fit.hinge_torque_nm, HINGE_WIDTH_NM)
        basis = _fit_basis(w, s, h)
        fired = sum(c * b for c, b in zip(self.fit.coefficients, basis, strict=True))
        w_floor = IDLE_BLEND_CENTRE * self.driveline.idle_speed_radps
        near_idle = _sigmoid((w_floor - w) / IDLE_BLEND_RADPS)
        return fired + near_idle * softplus(IDLE_FUEL_RATE_GPS - fired, 0.02)

    def operating_point(self, speed_mps, accel_mps2, ratio, eta, m_eff, locked):
        """(engine speed, engine torque) at the road load; `locked` 1 (lock-up) or 0
        (converter in its coupling range), numbers or symbols; the gear as `gear_terms`."""
        d = self.driveline
        force = m_eff * accel_mps2 + d.drag_factor_kgpm * speed_mps**2 + d.rolling_resistance_n
        w_t = ratio * speed_mps
        # the efficiency acts on the engine side in drive and on the wheel side on overrun
        drive = force / (ratio * eta)
        torque = drive + softplus(-drive, 5.0) * (1.0 - eta * eta)
        pump = softplus(torque, SOFTPLUS_TORQUE_NM)
        w_slip = 0.5 * (w_t + _sqrt(w_t * w_t + 4.0 * pump / self._coupling))
        w_idle = d.idle_speed_radps
        w_conv = w_idle + softplus(w_slip - w_idle, 2.0)
        return locked * w_t + (1.0 - locked) * w_conv, torque

    def rate_gps(self, speed_mps, accel_mps2, gear: int):
        """Fuel rate at (v, a) in `gear`, lock-up by the vehicle's lock-up speed."""
        ratio, eta, m_eff = self.driveline.gear_terms(gear)
        locked = np.asarray(speed_mps) >= self.driveline.lockup_speed_mps
        w, t = self.operating_point(speed_mps, accel_mps2, ratio, eta, m_eff, locked * 1.0)
        return self.engine_rate_gps(w, t)

    def casadi_rate(self, *, derivatives: bool = True) -> ca.Function:
        """f(v, a, ratio, eta, m_eff, locked) -> rate and, with `derivatives`, d rate/d(v, a)
        and the Hessian [vv, va, aa] (common subexpressions eliminated)."""
        v, a, ratio, eta, m_eff, locked = (ca.SX.sym(n) for n in ("v", "a", "r", "e", "m", "l"))
        rate = self.engine_rate_gps(*self.operating_point(v, a, ratio, eta, m_eff, locked))
        outputs = [rate]
        if derivatives:
            hess, grad = ca.hessian(rate, ca.vertcat(v, a))
            outputs += [grad, ca.vertcat(hess[0, 0], hess[0, 1], hess[1, 1])]
        return ca.Function("plant_fuel", [v, a, ratio, eta, m_eff, locked], outputs, {"cse": True})
