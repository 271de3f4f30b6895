"""Baseline lane keeper: discrete LQR on the RHSC error model, with steady-state feed-forward.

Same model as RHSC (`lane_error_model.error_model`, x = [e_y, e_psi, beta, r, delta, I], exact
ZOH at the control period) and the same bank information (the estimate, or a flat road), but
no horizon: the road curvature ahead at `preview_time_s` and the bank give the steady-state
cornering equilibrium (eq. 3.7-3.8 inverted), and u = u_eq - K (x - x_eq) with K from the
discrete Riccati equation. Returns the same `LaneKeepingOutput` as `LaneKeeper`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mjdrive.control.lane_error_model import discretise_zoh, error_model
from mjdrive.control.lane_keeping import LaneKeepingOutput
from mjdrive.control.lane_observer import LaneObserver
from mjdrive.control.lateral_models import (
    LateralParams,
    lag_step_exact,
    steady_state,
    steer_for_yaw_rate,
)
from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.bus import LanePreview, SensorSample, finite_or_zero


@dataclass(frozen=True, slots=True)
class LqrConfig:
    """Weights (offset m, heading rad, integral m s, steering rad) and timing."""

    q_offset: float = 1.0
    q_heading: float = 10.0
    q_integral: float = 0.01
    r_steer: float = 50.0
    control_period_s: float = 0.1
    preview_time_s: float = 0.5
    integral_limit_ms: float = 1.0
    integral_zone_m: float = 0.3
    min_speed_mps: float = 2.0
    horizon_steps: int = 12
    prediction_step_s: float = 0.2
    lane_filter: bool = True  # the same camera/gyro filter as the RHSC (control.lane_observer)
    steer_state_from_model: bool = True  # the same actuator model as the RHSC (RhscConfig)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"LqrConfig.{f.name} must be finite and >= 0, got {value}")
        if self.r_steer <= 0.0 or self.control_period_s <= 0.0:
            raise ValueError("LqrConfig.r_steer and control_period_s must be > 0")


class LaneLqr:
    """LQR lane keeper; `step` has the `LaneKeeper.step` signature."""

    def __init__(
        self, params: VehicleParams, config: LqrConfig | None = None, use_bank_estimate: bool = True
    ) -> None:
        self.config = config or LqrConfig()
        self.params, self.lat = params, LateralParams.from_vehicle(params)
        self.use_bank_estimate = use_bank_estimate
        self.max_angle = params.steering.max_road_wheel_angle_rad
        self.max_rate = params.steering.max_rate_radps
        self._gains: dict[float, tuple[np.ndarray, object]] = {}
        self._last: LaneKeepingOutput | None = None
        self._last_t: float | None = None
        self._integral = 0.0
        self._command = 0.0
        self._delta_hat = 0.0
        self._observer = LaneObserver() if self.config.lane_filter else None

    def gain(self, speed_mps: float) -> tuple[np.ndarray, object]:
        """K (1 x 6) and the discrete model at a speed, cached on a 0.25 m/s grid."""
        key = round(max(speed_mps, self.config.min_speed_mps) * 4.0) / 4.0
        if key not in self._gains:
            cfg = self.config
            m = discretise_zoh(error_model(self.lat, speed_mps=key), dt_s=cfg.control_period_s)
            q = np.diag([cfg.q_offset, cfg.q_heading, 0.0, 0.0, 0.0, cfg.q_integral])
            r = np.array([[cfg.r_steer]])
            from scipy.linalg import solve_discrete_are  # here: scipy.linalg is ~0.3 s of start-up

            p = solve_discrete_are(m.a, m.b, q, r)
            k = np.linalg.solve(r + m.b.T @ p @ m.b, m.b.T @ p @ m.a)
            self._gains[key] = (k, m)
        return self._gains[key]

    def step(
        self,
        *,
        sample: SensorSample,
        preview: LanePreview,
        bank_estimate_rad: float | None,
        speed_mps: float,
        yaw_rate_radps: float,
        sideslip_rad: float | None,
    ) -> LaneKeepingOutput:
        """u = u_eq - K (x - x_eq) every control period; holds in between."""
        cfg, t = self.config, float(sample.time_s)
        last, last_t = self._last, self._last_t
        if last is not None and last_t is not None and t < last_t + cfg.control_period_s - 1e-6:
            return dataclasses.replace(last, fresh=False)
        dt = cfg.control_period_s if self._last_t is None else t - self._last_t
        self._last_t = t
        v = max(float(speed_mps), cfg.min_speed_mps) if math.isfinite(speed_mps) else math.nan
        bank = 0.0
        if self.use_bank_estimate and bank_estimate_rad is not None:
            bank = bank_estimate_rad if math.isfinite(bank_estimate_rad) else 0.0
        delta = sample.steering_wheel_angle_rad / self.params.steering.ratio
        lagged = lag_step_exact(
            value=self._delta_hat,
            target=self._command,
            time_constant_s=self.lat.actuator_lag_s,
            dt_s=dt,
        )
        step = self.max_rate * dt
        self._delta_hat = float(np.clip(lagged, self._delta_hat - step, self._delta_hat + step))
        if cfg.steer_state_from_model:
            delta = self._delta_hat
        ey, epsi = preview.lateral_offset_m, preview.heading_error_rad
        if self._observer is not None and math.isfinite(v):
            slip = sideslip_rad if sideslip_rad is not None and math.isfinite(sideslip_rad) else 0.0
            est = self._observer.step(
                dt_s=dt,
                speed_mps=v,
                sideslip_rad=slip,
                yaw_rate_radps=yaw_rate_radps,
                curvature_1pm=float(preview.curvature_at(0.0)),
                camera_time_s=float(preview.time_s),
                offset_m=ey,
                heading_rad=epsi,
            )
            ey, epsi = est.lateral_offset_m, est.heading_error_rad
            yaw_rate_radps = yaw_rate_radps - est.gyro_bias_radps
        fallback, status = False, "solved"
        inputs = (v, delta, ey, epsi, yaw_rate_radps)
        if not all(math.isfinite(z) for z in inputs):
            fallback, status = True, "invalid input"
            command = self._command
            x = x_eq = np.full(6, np.nan)
            k, m = self.gain(cfg.min_speed_mps)
        else:
            kappa = float(preview.curvature_at(v * cfg.preview_time_s))
            u_eq = steer_for_yaw_rate(
                self.lat, speed_mps=v, yaw_rate_radps=v * kappa, bank_rad=bank
            )
            ss = steady_state(self.lat, speed_mps=v, road_wheel_angle_rad=u_eq, bank_rad=bank)
            if sideslip_rad is None or not math.isfinite(sideslip_rad):
                sideslip_rad = ss.sideslip_rad
            if abs(ey) <= cfg.integral_zone_m:
                lim = cfg.integral_limit_ms
                self._integral = float(np.clip(self._integral + dt * ey, -lim, lim))
            x = np.array([ey, epsi, sideslip_rad, yaw_rate_radps, delta, self._integral])
            x_eq = np.array([0.0, -ss.sideslip_rad, ss.sideslip_rad, v * kappa, u_eq, 0.0])
            k, m = self.gain(v)
            command = u_eq - float((k @ (x - x_eq))[0])
        step = self.max_rate * cfg.control_period_s
        command = float(np.clip(command, self._command - step, self._command + step))
        self._command = finite_or_zero(float(np.clip(command, -self.max_angle, self.max_angle)))
        states = self._predict(x - x_eq, k, m) + x_eq
        n = cfg.horizon_steps
        dist = (v if math.isfinite(v) else 0.0) * cfg.prediction_step_s * np.arange(n + 1)
        self._last = LaneKeepingOutput(
            road_wheel_angle_rad=self._command,
            predicted_x_m=dist,
            predicted_y_m=states[:, 0],
            predicted_heading_error_rad=states[:, 1],
            steer_plan_rad=np.full(n, self._command),
            sliding=np.full(n, np.nan),
            control_error_m=float(ey) if math.isfinite(ey) else math.nan,
            bank_horizon_rad=np.full(n, bank),
            curvature_horizon_1pm=np.asarray(preview.curvature_at(0.5 * (dist[1:] + dist[:-1]))),
            offset_integral_ms=self._integral,
            solve_time_s=0.0,
            status=status,
            fallback=fallback,
            fresh=True,
        )
        return self._last

    def _predict(self, dx: np.ndarray, k: np.ndarray, m) -> np.ndarray:
        """Closed-loop deviation prediction at the control rate, sampled at the RHSC steps."""
        cfg = self.config
        every = max(1, round(cfg.prediction_step_s / cfg.control_period_s))
        acl = m.a - m.b @ k
        out = [dx]
        x = dx
        for i in range(cfg.horizon_steps * every):
            x = acl @ x
            if (i + 1) % every == 0:
                out.append(x)
        return np.array(out)
