"""Lateral vehicle models of thesis ch. 3: kinematic, dynamic, steady-state dynamic, lags, errors.

Every function is plain and stateless so the same code serves the `model-check` scenario, the
closed-loop test simulation and the controllers' prediction models. Signs are ISO 8855 and
`bank_rad` follows docs/conventions.md (positive = left edge higher = ISO roll, right side down):
gravity then pulls the car to the right, `-g sin(bank)` in the lateral force balance (eq. 3.3).
Cornering stiffnesses are per tire; an axle carries 2 C (thesis §2.6.2). Derivations and the
corrections to the printed equations are in docs/lane-keeping.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams


@dataclass(frozen=True, slots=True)
class LateralParams:
    """The bicycle-model subset of `VehicleParams` (per-tire cornering stiffness)."""

    mass_kg: float
    yaw_inertia_kgm2: float
    lf_m: float
    lr_m: float
    cf_nprad: float
    cr_nprad: float
    vehicle_lag_s: float  # tau_v, eq. 3.15-3.16
    actuator_lag_s: float  # tau_s, eq. 3.32

    @property
    def wheelbase_m(self) -> float:
        return self.lf_m + self.lr_m

    @property
    def understeer_gradient_radpmps2(self) -> float:
        """K_us = m (l_r C_r - l_f C_f) / (2 C_f C_r L) in rad/(m/s^2) (digest §2.3)."""
        return (
            self.mass_kg
            * (self.lr_m * self.cr_nprad - self.lf_m * self.cf_nprad)
            / (2.0 * self.cf_nprad * self.cr_nprad * self.wheelbase_m)
        )

    @classmethod
    def from_vehicle(cls, params: VehicleParams) -> LateralParams:
        c, t, s = params.chassis, params.tire, params.steering
        return cls(
            mass_kg=c.mass_kg,
            yaw_inertia_kgm2=c.yaw_inertia_kgm2,
            lf_m=c.cg_to_front_axle_m,
            lr_m=c.cg_to_rear_axle_m,
            cf_nprad=t.cornering_stiffness_front_nprad,
            cr_nprad=t.cornering_stiffness_rear_nprad,
            vehicle_lag_s=s.vehicle_response_lag_s,
            actuator_lag_s=s.actuator_lag_s,
        )


@dataclass(frozen=True, slots=True)
class YawSlip:
    """Yaw rate and CG side slip (a steady state, or a model's prediction)."""

    yaw_rate_radps: float
    sideslip_rad: float


@dataclass(frozen=True, slots=True)
class YawSlipRates:
    """Time derivatives of side slip and yaw rate."""

    sideslip_rate_radps: float
    yaw_accel_radps2: float


def kinematic(p: LateralParams, *, speed_mps: float, road_wheel_angle_rad: float) -> YawSlip:
    """Kinematic bicycle, eq. 3.1: beta = atan(l_r tan(delta) / L), r = V sin(beta) / l_r."""
    beta = math.atan(p.lr_m / p.wheelbase_m * math.tan(road_wheel_angle_rad))
    return YawSlip(yaw_rate_radps=speed_mps * math.sin(beta) / p.lr_m, sideslip_rad=beta)


def dynamic_rates(
    p: LateralParams,
    *,
    speed_mps: float,
    sideslip_rad: float,
    yaw_rate_radps: float,
    road_wheel_angle_rad: float,
    bank_rad: float = 0.0,
) -> YawSlipRates:
    """Linear dynamic bicycle, eq. 3.3-3.4 (rear slip sign corrected to eq. 2.21).

    Singular as the speed goes to zero; the thesis's reason for the steady-state model.
    """
    if speed_mps <= 0.0:
        raise ValueError(f"dynamic_rates: speed_mps must be > 0, got {speed_mps}")
    v, b, r = speed_mps, sideslip_rad, yaw_rate_radps
    fyf = 2.0 * p.cf_nprad * (road_wheel_angle_rad - b - p.lf_m * r / v)
    fyr = 2.0 * p.cr_nprad * (-b + p.lr_m * r / v)
    beta_dot = -r + (fyf + fyr) / (p.mass_kg * v) - GRAVITY_MPS2 * math.sin(bank_rad) / v
    r_dot = (p.lf_m * fyf - p.lr_m * fyr) / p.yaw_inertia_kgm2
    return YawSlipRates(sideslip_rate_radps=beta_dot, yaw_accel_radps2=r_dot)


def sideslip_lag(
    p: LateralParams,
    *,
    speed_mps: float,
    yaw_rate_radps: float,
    road_wheel_angle_rad: float,
    bank_rad: float = 0.0,
) -> tuple[float, float]:
    """eq. 3.3 with the yaw rate given (measured) as a first-order lag in beta:
    beta' = (beta_target - beta) / tau, tau = m V / (2 C_f + 2 C_r). Returns (target, tau)."""
    if speed_mps <= 0.0:
        raise ValueError(f"sideslip_lag: speed_mps must be > 0, got {speed_mps}")
    free = dynamic_rates(
        p,
        speed_mps=speed_mps,
        sideslip_rad=0.0,
        yaw_rate_radps=yaw_rate_radps,
        road_wheel_angle_rad=road_wheel_angle_rad,
        bank_rad=bank_rad,
    ).sideslip_rate_radps
    tau = p.mass_kg * speed_mps / (2.0 * (p.cf_nprad + p.cr_nprad))
    return free * tau, tau


def _yaw_mode_trace_det(p: LateralParams, speed_mps: float) -> tuple[float, float]:
    """Trace and determinant of the dynamic bicycle's 2 x 2 (beta, r) state matrix at V
    (eq. 3.3-3.4)."""
    if speed_mps <= 0.0:
        raise ValueError(f"yaw mode: speed_mps must be > 0, got {speed_mps}")
    v, cf, cr, lf, lr = speed_mps, 2.0 * p.cf_nprad, 2.0 * p.cr_nprad, p.lf_m, p.lr_m
    m, iz = p.mass_kg, p.yaw_inertia_kgm2
    a11 = -(cf + cr) / (m * v)
    a12 = -1.0 + (cr * lr - cf * lf) / (m * v * v)
    a21 = (cr * lr - cf * lf) / iz
    a22 = -(cf * lf * lf + cr * lr * lr) / (iz * v)
    return a11 + a22, a11 * a22 - a12 * a21


def yaw_mode_damping(p: LateralParams, *, speed_mps: float) -> float:
    """Damping ratio of the dynamic bicycle's yaw/side-slip mode (eq. 3.3-3.4 at speed V):
    zeta = -trace(A) / (2 sqrt(det A)) of its 2 x 2 state matrix; it falls as 1/V at speed
    (sedan: 0.98 at 10 m/s, 0.75 at 27.8, 0.55 at 46). 0 where det A <= 0 (an oversteering car
    above its critical speed: unstable)."""
    tr, det = _yaw_mode_trace_det(p, speed_mps)
    return -tr / (2.0 * math.sqrt(det)) if det > 0.0 else 0.0


def yaw_mode_frequency(p: LateralParams, *, speed_mps: float) -> float:
    """Undamped natural frequency omega_n = sqrt(det A) (rad/s) of the same yaw/side-slip mode
    (sedan: 18 rad/s at 10 m/s, 8.5 at 27.8, 6.9 at 46); 0 where det A <= 0."""
    _, det = _yaw_mode_trace_det(p, speed_mps)
    return math.sqrt(det) if det > 0.0 else 0.0


@dataclass(frozen=True, slots=True)
class SteadyStateGains:
    """Steady state as a linear map (eq. 3.7-3.8 re-derived, digest §2.3):

    r_ss = yaw_per_steer * delta + yaw_per_bank_accel * g sin(bank), same for beta_ss.
    """

    yaw_per_steer: float
    yaw_per_bank_accel: float
    slip_per_steer: float
    slip_per_bank_accel: float


def steady_state_gains(p: LateralParams, *, speed_mps: float) -> SteadyStateGains:
    """Closed-form steady-state gains; D = m V^2 (l_r C_r - l_f C_f) + 2 C_f C_r L^2 > 0.

    Regular at V = 0 (no 1/V); raises above the critical speed of an oversteering car.
    """
    v2 = speed_mps * speed_mps
    cf, cr, lf, lr, m, L = p.cf_nprad, p.cr_nprad, p.lf_m, p.lr_m, p.mass_kg, p.wheelbase_m
    d = m * v2 * (lr * cr - lf * cf) + 2.0 * cf * cr * L * L
    if d <= 0.0:
        raise ValueError(
            f"steady_state_gains: speed {speed_mps:.1f} m/s is above the critical speed of this "
            "oversteering vehicle (D <= 0 in eq. 3.7)"
        )
    return SteadyStateGains(
        yaw_per_steer=speed_mps * 2.0 * cf * cr * L / d,
        yaw_per_bank_accel=speed_mps * m * (lf * cf - lr * cr) / d,
        slip_per_steer=(2.0 * cf * cr * L * lr - m * v2 * lf * cf) / d,
        slip_per_bank_accel=-m * (cf * lf * lf + cr * lr * lr) / d,
    )


def steady_state(
    p: LateralParams, *, speed_mps: float, road_wheel_angle_rad: float, bank_rad: float = 0.0
) -> YawSlip:
    """Steady-state dynamic model, eq. 3.5-3.8 with the bank term."""
    k = steady_state_gains(p, speed_mps=speed_mps)
    gs = GRAVITY_MPS2 * math.sin(bank_rad)
    return YawSlip(
        yaw_rate_radps=k.yaw_per_steer * road_wheel_angle_rad + k.yaw_per_bank_accel * gs,
        sideslip_rad=k.slip_per_steer * road_wheel_angle_rad + k.slip_per_bank_accel * gs,
    )


def steer_for_yaw_rate(
    p: LateralParams, *, speed_mps: float, yaw_rate_radps: float, bank_rad: float = 0.0
) -> float:
    """Inverse of eq. 3.7: the road-wheel angle whose steady yaw rate is `yaw_rate_radps`."""
    k = steady_state_gains(p, speed_mps=max(speed_mps, 1e-3))
    return (yaw_rate_radps - k.yaw_per_bank_accel * GRAVITY_MPS2 * math.sin(bank_rad)) / (
        k.yaw_per_steer
    )


def lag_step_exact(*, value: float, target: float, time_constant_s: float, dt_s: float) -> float:
    """First-order lag tau x' + x = target (eq. 3.15-3.16, 3.32), zero-order hold, exact."""
    a = math.exp(-dt_s / time_constant_s)
    return target + (value - target) * a


def lag_step_euler(*, value: float, target: float, time_constant_s: float, dt_s: float) -> float:
    """The thesis's literal forward-Euler form (eq. 3.30-3.32); unstable for dt > 2 tau."""
    return value + dt_s / time_constant_s * (target - value)


def error_rates(
    *,
    speed_mps: float,
    heading_error_rad: float,
    sideslip_rad: float,
    yaw_rate_radps: float,
    curvature_1pm: float,
    lateral_offset_m: float = 0.0,
    exact: bool = False,
) -> tuple[float, float]:
    """Offset and heading-error rates, eq. 3.17-3.18 (first order), or the exact Frenet form.

    Returns (e_y', e_psi'). The exact form: e_y' = V sin(e_psi + beta) / cos(beta) and
    e_psi' = r - kappa V cos(e_psi + beta) / (cos(beta) (1 - kappa e_y)), with V = V_x.
    """
    v, ep, b, k = speed_mps, heading_error_rad, sideslip_rad, curvature_1pm
    if not exact:
        return v * (b + ep), yaw_rate_radps - v * k
    vy = v * math.tan(b)
    ey_dot = v * math.sin(ep) + vy * math.cos(ep)
    s_dot = (v * math.cos(ep) - vy * math.sin(ep)) / (1.0 - k * lateral_offset_m)
    return ey_dot, yaw_rate_radps - k * s_dot


# --- stateful one-model-per-class wrappers for open-loop comparison (`model-check`) ----------


class SteadyStateLagModel:
    """Steady-state dynamic model with the first-order vehicle lag (eq. 3.7-3.8, 3.15-3.16)."""

    def __init__(self, p: LateralParams, *, initial: YawSlip | None = None) -> None:
        self.p = p
        self.state = initial or YawSlip(yaw_rate_radps=0.0, sideslip_rad=0.0)

    def step(
        self, *, dt_s: float, speed_mps: float, road_wheel_angle_rad: float, bank_rad: float = 0.0
    ) -> YawSlip:
        """Advance by `dt_s` with the input held (exact lag)."""
        ss = steady_state(
            self.p,
            speed_mps=speed_mps,
            road_wheel_angle_rad=road_wheel_angle_rad,
            bank_rad=bank_rad,
        )
        tau = self.p.vehicle_lag_s
        self.state = YawSlip(
            yaw_rate_radps=lag_step_exact(
                value=self.state.yaw_rate_radps,
                target=ss.yaw_rate_radps,
                time_constant_s=tau,
                dt_s=dt_s,
            ),
            sideslip_rad=lag_step_exact(
                value=self.state.sideslip_rad,
                target=ss.sideslip_rad,
                time_constant_s=tau,
                dt_s=dt_s,
            ),
        )
        return self.state


class DynamicModel:
    """Dynamic bicycle (eq. 3.3-3.4) integrated by RK4 with sub-steps of at most `max_dt_s`."""

    def __init__(
        self, p: LateralParams, *, initial: YawSlip | None = None, max_dt_s: float = 0.002
    ) -> None:
        self.p = p
        self.max_dt_s = max_dt_s
        self.state = initial or YawSlip(yaw_rate_radps=0.0, sideslip_rad=0.0)

    def _f(self, x: np.ndarray, v: float, delta: float, bank: float) -> np.ndarray:
        d = dynamic_rates(
            self.p,
            speed_mps=v,
            sideslip_rad=float(x[0]),
            yaw_rate_radps=float(x[1]),
            road_wheel_angle_rad=delta,
            bank_rad=bank,
        )
        return np.array([d.sideslip_rate_radps, d.yaw_accel_radps2])

    def step(
        self, *, dt_s: float, speed_mps: float, road_wheel_angle_rad: float, bank_rad: float = 0.0
    ) -> YawSlip:
        """Advance by `dt_s` with the input held."""
        n = max(1, math.ceil(dt_s / self.max_dt_s - 1e-9))
        h = dt_s / n
        x = np.array([self.state.sideslip_rad, self.state.yaw_rate_radps])
        args = (speed_mps, road_wheel_angle_rad, bank_rad)
        for _ in range(n):
            k1 = self._f(x, *args)
            k2 = self._f(x + 0.5 * h * k1, *args)
            k3 = self._f(x + 0.5 * h * k2, *args)
            k4 = self._f(x + h * k3, *args)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.state = YawSlip(yaw_rate_radps=float(x[1]), sideslip_rad=float(x[0]))
        return self.state
