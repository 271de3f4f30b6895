"""The front driver as an Intelligent Driver Model with its parameters estimated online, and the
prediction that model gives (a second model-based predictor beside the thesis's Steps A-D).

Fit: a parameter UKF (`estimation.ukf.VectorisedUkf`) over theta = log(a_max, b, tau_h, d_min)
(log keeps them positive; random-walk process noise), measuring the radar's acceleration of f
against IDM (eq. 4.7-4.8, sign corrected; `models.car_following.idm_acceleration`) on the lead
UKF's posterior stimulus (v_f, d_rel,f, v_rel,f). The desired speed v_max is fixed (a follower
in traffic rarely shows it). Updates are skipped without a vehicle ahead of f and near
standstill, where a stopped car holds its brake and IDM's negative command is not observed.

Prediction: f follows IDM with the current parameters, ff keeps its estimated acceleration
(Step A), integrated at `dt_s / substeps`; without ff, constant acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.estimation.car_following import idm_acceleration, idm_acceleration_scalar
from mjdrive.estimation.lead_prediction import (
    LeadPrediction,
    PredictionConfig,
    predict_constant_acceleration,
)
from mjdrive.estimation.lead_ukf_config import LeadEstimate
from mjdrive.estimation.ukf import VectorisedUkf

PARAM_NAMES = ("accel_max_mps2", "comfortable_decel_mps2", "time_headway_s", "min_gap_m")


@dataclass(frozen=True, slots=True)
class IdmFitConfig:
    """Prior, noise and fixed constants of the online IDM fit (SI; stds of log parameters)."""

    initial: tuple[float, float, float, float] = (1.5, 2.0, 1.4, 2.0)
    initial_log_std: tuple[float, float, float, float] = (0.7, 0.7, 0.5, 0.7)
    process_log_std: float = 0.002  # per update
    accel_noise_std_mps2: float = 0.25  # radar accel noise plus model error
    desired_speed_mps: float = 33.0
    exponent: float = 4.0
    min_speed_mps: float = 1.0  # no update below (standstill hold)
    log_bounds: tuple[float, float] = (-3.0, 2.5)  # each parameter in e^-3 .. e^2.5

    def __post_init__(self) -> None:
        if len(self.initial) != 4 or min(self.initial) <= 0.0:
            raise ValueError("IdmFitConfig.initial needs 4 positive values " + str(PARAM_NAMES))
        if min(self.initial_log_std) <= 0.0 or self.process_log_std <= 0.0:
            raise ValueError("IdmFitConfig: initial_log_std and process_log_std must be > 0")
        if self.accel_noise_std_mps2 <= 0.0 or self.desired_speed_mps <= 0.0:
            raise ValueError("IdmFitConfig: accel_noise_std_mps2, desired_speed_mps must be > 0")


def idm_from_log(theta: np.ndarray, v, gap, v_rel, config: IdmFitConfig) -> np.ndarray:
    """IDM acceleration for log-parameter rows `theta` (..., 4)."""
    p = np.exp(theta)
    return idm_acceleration(
        speed_mps=v, gap_m=gap, relative_speed_mps=v_rel, accel_max_mps2=p[..., 0],
        comfortable_decel_mps2=p[..., 1], desired_speed_mps=config.desired_speed_mps,
        min_gap_m=p[..., 3], time_headway_s=p[..., 2], exponent=config.exponent,
    )  # fmt: skip


class OnlineIdmFit:
    """Recursive IDM parameter estimate for the front driver; reset for each new front track."""

    def __init__(self, config: IdmFitConfig | None = None) -> None:
        self.config = cfg = config or IdmFitConfig()
        self._x0 = np.log(np.asarray(cfg.initial, dtype=float))
        self._P0 = np.diag(np.square(cfg.initial_log_std))
        self._ukf = VectorisedUkf(
            fx=lambda X, dt, inputs: X,
            hx=self._measure,
            x0=self._x0,
            P0=self._P0,
            Q=np.eye(4) * cfg.process_log_std**2,
            R=np.array([[cfg.accel_noise_std_mps2**2]]),
            alpha=0.5,
            beta=2.0,
            kappa=0.0,
            measurement_names=("a_f",),
        )
        self._front_id: int | None = None
        self.updates = 0

    def _measure(self, X: np.ndarray, *, inputs) -> np.ndarray:
        v, gap, v_rel = inputs
        return idm_from_log(X, v, gap, v_rel, self.config)[:, None]

    @property
    def params(self) -> dict[str, float]:
        """Current estimate, by name (SI)."""
        return dict(zip(PARAM_NAMES, np.exp(self._ukf.x).tolist(), strict=True))

    @property
    def log_params(self) -> np.ndarray:
        return self._ukf.x.copy()

    def reset(self) -> None:
        self._ukf.reset(x0=self._x0, P0=self._P0)
        self.updates = 0

    def step(self, estimate: LeadEstimate, *, measured_accel_mps2: float | None) -> None:
        """One update with the lead estimate's stimulus and the radar's acceleration of f."""
        if estimate.front_track_id != self._front_id:
            self.reset()
            self._front_id = estimate.front_track_id
        if (
            not estimate.has_front_of_front
            or measured_accel_mps2 is None
            or estimate.speed_mps < self.config.min_speed_mps
        ):
            return
        inputs = (estimate.speed_mps, estimate.gap_m, estimate.relative_speed_mps)
        self._ukf.predict(dt=1.0)
        self._ukf.update(np.array([measured_accel_mps2]), inputs=inputs)
        lo, hi = self.config.log_bounds
        self._ukf.x = np.clip(self._ukf.x, lo, hi)
        self.updates += 1


def predict_idm(
    estimate: LeadEstimate, *, fit: OnlineIdmFit, config: PredictionConfig
) -> LeadPrediction:
    """f follows IDM with the fitted parameters, ff keeps its acceleration; held at v >= 0."""
    if not estimate.has_front_of_front:
        return predict_constant_acceleration(estimate, config=config, method="idm")
    h = config.dt_s / config.substeps
    a_max, b, tau_h, d_min = (float(x) for x in np.exp(fit.log_params))
    cfg = fit.config

    def idm(v: float, d: float, v_rel: float) -> float:
        return idm_acceleration_scalar(
            speed_mps=v, gap_m=d, relative_speed_mps=v_rel, accel_max_mps2=a_max,
            comfortable_decel_mps2=b, desired_speed_mps=cfg.desired_speed_mps, min_gap_m=d_min,
            time_headway_s=tau_h, exponent=cfg.exponent,
        )  # fmt: skip

    v, d = estimate.speed_mps, estimate.gap_m
    v_ff = max(estimate.speed_mps + estimate.relative_speed_mps, 0.0)
    a_ff = estimate.lead_accel_mps2
    lo, hi = config.accel_min_mps2, config.accel_max_mps2
    speeds, accels, gaps = [v], [estimate.accel_mps2], [d]
    for i in range(config.steps * config.substeps):
        a = min(max(idm(v, d, v_ff - v), lo), hi)
        v_new = max(v + h * a, 0.0)
        if v_new <= 0.0:
            a = max(a, 0.0)
        v_ff_new = max(v_ff + h * a_ff, 0.0)
        d += 0.5 * h * ((v_ff - v) + (v_ff_new - v_new))
        v, v_ff = v_new, v_ff_new
        if (i + 1) % config.substeps == 0:
            speeds.append(v)
            accels.append(a)
            gaps.append(d)
    return LeadPrediction(
        method="idm",
        time_s=estimate.time_s + config.dt_s * np.arange(config.steps + 1),
        speed_mps=np.array(speeds),
        accel_mps2=np.array(accels),
        gap_m=np.array(gaps),
    )
