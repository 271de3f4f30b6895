"""Explicit tire model, vectorised over the four wheels: transient combined slip, friction limit.

MuJoCo supplies only the normal load (frictionless contacts); this module supplies every
tangential tire force. Per wheel:

1. Carcass deflections rho_x, rho_y (a single-contact-point transient model, Pacejka, *Tire and
   Vehicle Dynamics*, 3rd ed., §7.2): d rho / dt = -v_slip - (|V_x| / sigma) rho, with sigma the
   relaxation length. In steady rolling rho_x = sigma kappa and rho_y = sigma tan(alpha), so the
   model reproduces the slip-based forces at speed and becomes a damped spring at standstill (a
   parked car on a bank or grade holds without creep).
2. Load-dependent linear stiffnesses C(F_z) = C_0 (F_z / F_z0) (1 + eps (1 - F_z / F_z0)) with
   F_z0 the static corner load: exactly the parameter set's per-tire cornering stiffness (thesis
   §2.6.2) at nominal load, degressive (exponent 1 - eps = 0.7 at F_z0) as real tires are.
3. Combined slip by normalised slip magnitude (isotropic similarity method): u = C_k kappa /
   (mu F_z), w = C_a tan(alpha) / (mu F_z), s = |(u, w)|, total force mu F_z f(s) along (u, w) with
   the Magic-Formula shape f(s) = sin(C atan(B s - E (B s - atan(B s)))), B = 1 / C so that
   f'(0) = 1. With C = 1.3, E = -1 the curve stays within 1 % of linear up to 0.2 mu F_z.

Sign convention: slip velocity is that of the wheel's material point in the contact patch, in
the wheel's heading frame on the road plane (x along the wheel heading, y left). Forces act on the
wheel at the contact patch, in the same frame.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.models.params import VehicleParams

SHAPE_C = 1.3
SHAPE_E = -1.0
LOAD_SENSITIVITY = 0.3
LONGITUDINAL_DAMPING_S = 0.006  # carcass damping / stiffness; damps the wheel-spin mode
LATERAL_DAMPING_S = 0.05  # low-speed lateral damping, faded out by FADE_SPEED_MPS
FADE_SPEED_MPS = 3.0
MIN_LOAD_N = 1.0


def _shape(s: np.ndarray) -> np.ndarray:
    b = 1.0 / SHAPE_C
    bs = b * s
    return np.sin(SHAPE_C * np.arctan(bs - SHAPE_E * (bs - np.arctan(bs))))


def _peak_slip() -> float:
    """Normalised slip at the peak of f (bisection on the monotone argument)."""
    target = math.tan(math.pi / (2.0 * SHAPE_C))
    b = 1.0 / SHAPE_C
    lo, hi = 0.0, 100.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        bs = b * mid
        if bs - SHAPE_E * (bs - math.atan(bs)) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class TireModel:
    """Four tires with carcass-deflection states; `step` advances them and returns forces."""

    def __init__(self, *, params: VehicleParams, nominal_load_n: np.ndarray, dt_s: float) -> None:
        t = params.tire
        nominal = np.asarray(nominal_load_n, dtype=float)
        if nominal.shape != (4,) or np.any(nominal <= 0.0):
            raise ValueError("nominal_load_n must be four positive corner loads (N)")
        self.sigma_m = t.relaxation_length_m
        if self.sigma_m <= 0.0:
            raise ValueError("tire.relaxation_length_m must be > 0")
        self.mu = t.friction_coefficient
        self.nominal_load_n = nominal
        self.c_alpha0 = np.array(
            [t.cornering_stiffness_front_nprad] * 2 + [t.cornering_stiffness_rear_nprad] * 2
        )
        self.c_kappa0 = np.full(4, t.longitudinal_stiffness_n)
        self.clamp_slip = 2.0 * _peak_slip()
        self._inv_nominal = 1.0 / nominal
        self._c0_over_sigma = np.vstack([self.c_kappa0, self.c_alpha0]) / self.sigma_m
        self._tau_over_dt = np.zeros((2, 4))  # damping time / step, set by slow_update
        self._decay = np.ones(4)
        self._gain = np.zeros(4)
        self._k = self._c0_over_sigma.copy()
        if self.mu <= 0.0:
            raise ValueError("tire.friction_coefficient must be > 0")
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.rho = np.zeros((2, 4))  # carcass deflections: row 0 longitudinal, row 1 lateral (m)
        self.slow_update(load_n=nominal, speed_x_mps=np.zeros(4))

    def reset(self, rho: np.ndarray | None = None) -> None:
        """Set the deflections (2, 4) (zero by default)."""
        self.rho[...] = 0.0 if rho is None else np.asarray(rho, dtype=float).reshape(2, 4)

    def stiffness_scale(self, load_n: np.ndarray) -> np.ndarray:
        """C(F_z) / C_0: 1 at the nominal load, degressive above it."""
        r = load_n / self.nominal_load_n
        return r * (1.0 + LOAD_SENSITIVITY * (1.0 - r))

    def step(self, *, load_n: np.ndarray, slip_mps: np.ndarray) -> np.ndarray:
        """Advance the deflections over one step; return the forces (2, 4): rows Fx, Fy (N).

        `slip_mps` (2, 4) is the contact-patch material-point velocity (row 0 longitudinal,
        V_x - omega r; row 1 lateral). The deflection ODE is integrated exactly for a constant
        slip over the step, with the relaxation rate |V_x| / sigma and the load-dependent
        stiffness refreshed by `slow_update` (every few steps: speed and the stiffness's load
        dependence change slowly); the friction limit uses the current load. A wheel off the
        ground relaxes its deflections and produces no force. This is the per-step hot path:
        each line is one vectorised operation on all four wheels.
        """
        on = load_n > 0.0
        rho_old = self.rho.copy()
        rho = self.rho  # updated in place: a compiled kernel may hold a pointer to it
        rho[...] = (rho_old * self._decay - slip_mps * self._gain) * on
        lin = self._k * (rho + self._tau_over_dt * (rho - rho_old))
        mu_fz = np.maximum(load_n, MIN_LOAD_N) * self.mu
        s = np.sqrt((lin * lin).sum(axis=0)) / mu_fz + 1e-9
        bs = s * (1.0 / SHAPE_C)
        f = np.sin(SHAPE_C * np.arctan((1.0 - SHAPE_E) * bs + SHAPE_E * np.arctan(bs)))
        return lin * (f / s * on)

    def slow_update(self, *, load_n: np.ndarray, speed_x_mps: np.ndarray) -> None:
        """Every few steps: the relaxation rate |V_x| / sigma and its exact step factors, the
        load-dependent stiffness C(F_z) / sigma, the low-speed lateral damping (faded out with
        speed), and a clamp of the deflections at twice the peak slip (a sliding patch stops
        winding up)."""
        dt_s = self.dt_s
        a = np.abs(speed_x_mps) * (dt_s / self.sigma_m) + 1e-9
        self._decay[:] = np.exp(-a)
        self._gain[:] = (1.0 - self._decay) / a * dt_s
        fz = np.maximum(load_n, MIN_LOAD_N)
        self._k[...] = self._c0_over_sigma * self.stiffness_scale(fz)
        s = np.sqrt(((self._k * self.rho) ** 2).sum(axis=0)) / (self.mu * fz)
        self.rho *= np.minimum(1.0, self.clamp_slip / (s + 1e-12))
        fade = np.maximum(0.0, 1.0 - np.abs(speed_x_mps) / FADE_SPEED_MPS)
        self._tau_over_dt[0] = LONGITUDINAL_DAMPING_S / dt_s
        self._tau_over_dt[1] = LATERAL_DAMPING_S * fade / dt_s

    def steady_state(
        self, *, load_n: float, kappa: float, tan_alpha: float, wheel: int = 0
    ) -> np.ndarray:
        """Steady-state (Fx, Fy) of one wheel at a given slip and load (tests, documentation)."""
        fz = float(load_n)
        r = fz / self.nominal_load_n[wheel]
        scale = r * (1.0 + LOAD_SENSITIVITY * (1.0 - r)) / (self.mu * fz)
        u = np.array([self.c_kappa0[wheel] * kappa, self.c_alpha0[wheel] * tan_alpha]) * scale
        s = float(np.hypot(*u)) + 1e-12
        clamped = min(s, self.clamp_slip)
        return u / s * (self.mu * fz * float(_shape(np.array(clamped))))
