"""Where the dual UKF's filters (re)start: their initial states, covariances and noise from the
current measurements (docs/dual-ukf.md, start-up and re-initialisation)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.estimation import road_models as rm
from mjdrive.estimation.dual_ukf_config import DualUkfConfig


@dataclass(frozen=True)
class FilterStart:
    """A filter's initial state x0 and covariance P0, its process and measurement noise
    (Q, R, covariances) and the names of its measurements, in order."""

    x0: list[float]
    P0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    measurement_names: tuple[str, ...]


def _finite_or_zero(value: float) -> float:
    return float(value) if math.isfinite(value) else 0.0


def longitudinal_start(
    z_long: list[float], *, config: DualUkfConfig, gravity_mps2: float
) -> FilterStart:
    """(vx, ax, grade, pitch[, ax bias]) from the wheel speed and the longitudinal specific
    force: at rest the accelerometer sees only gravity, so its reading is the grade; moving,
    it is the acceleration on a level road."""
    cfg = config
    vx, fx = _finite_or_zero(z_long[0]), _finite_or_zero(z_long[1])
    if abs(vx) < cfg.standstill_speed_mps:
        x0 = [vx, 0.0, math.asin(np.clip(fx / gravity_mps2, -0.3, 0.3)), 0.0]
    else:
        x0 = [vx, fx, 0.0, 0.0]
    p0, q, r = list(cfg.p0_long_std), list(cfg.q_long_std), list(cfg.r_long_std)
    names = rm.LONG_MEASUREMENTS[:2]
    if cfg.estimate_ax_bias:
        x0.append(0.0)
        p0.append(cfg.p0_ax_bias_std)
        q.append(cfg.q_ax_bias_std)
        r.append(cfg.r_force_model_std)
        names = rm.LONG_MEASUREMENTS
    return FilterStart(x0, _cov(p0), _cov(q), _cov(r), tuple(names))


def lateral_start(
    z_lat: list[float], *, config: DualUkfConfig, constants: rm.ModelConstants, vx_mps: float
) -> FilterStart:
    """(vy, r, bank, ., roll, roll rate) -- or the lumped (vy, r, bank + roll, .) -- in steady
    state: bank + roll from f_y - r vx = g sin(bank + roll), the roll following the measured
    lateral specific force (eq. 2.23, static)."""
    cfg, c = config, constants
    fy, r = _finite_or_zero(z_lat[0]), _finite_or_zero(z_lat[1])
    total = math.asin(float(np.clip((fy - r * vx_mps) / c.gravity_mps2, -0.3, 0.3)))
    if cfg.lumped_bank_roll:
        x0, q = [0.0, r, total, 0.0], cfg.q_lumped_std
    else:
        k_eff = c.roll_stiffness_nmprad - c.sprung_mass_kg * c.gravity_mps2 * c.roll_arm_m
        roll = c.sprung_mass_kg * c.roll_arm_m * fy / k_eff
        x0, q = [0.0, r, total - roll, 0.0, roll, 0.0], cfg.q_lat_std
    p0 = cfg.p0_lat_std[: len(x0)]
    return FilterStart(x0, _cov(p0), _cov(q), _cov(cfg.r_lat_std), tuple(rm.LAT_MEASUREMENTS))


def _cov(std) -> np.ndarray:
    return np.diag(np.square(std))
