"""Kalman filter on the lane errors for the lane keeper: camera offset/heading fused with the gyro.

The lane camera's heading error is noisy (a few mrad, correlated over ~0.5 s) and the RHSC plan's
gain on it is large (~2 rad/rad at 100 km/h, through eta1 = V * 1 s), so fed raw it moves the
hand wheel by several degrees. This filter predicts the errors with eq. 3.17-3.18,

    e_y'   = V (e_psi + beta)        e_psi' = (r_meas - b_r) - V kappa        b_r' = 0,

from the measured yaw rate, the side-slip estimate and the preview curvature at the car, and
corrects them with each new camera sample; b_r is the gyro bias (0.2 deg/s on this sensor),
which would otherwise integrate into the heading. Exact discretisation of the linear model for
the step; the camera noise is treated as white with an inflated variance (its correlation is
not modelled, so it is smoothed rather than removed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class LaneFilterConfig:
    """Noise levels (1 sigma). Measurement stds are the camera's, inflated for correlation."""

    offset_meas_std_m: float = 0.05
    heading_meas_std_rad: float = 0.02
    offset_process_std_mps: float = 0.02  # side-slip and model error, as a lateral speed
    heading_process_std_radps: float = 0.003  # gyro noise and curvature error
    bias_process_std_radps2: float = 2.0e-4
    initial_bias_std_radps: float = 0.01
    max_camera_gap_s: float = 0.5  # dead-reckon through shorter camera dropouts only

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"LaneFilterConfig.{name} must be finite and > 0, got {value}")


@dataclass(frozen=True, slots=True)
class LaneFilterState:
    lateral_offset_m: float
    heading_error_rad: float
    gyro_bias_radps: float


class LaneObserver:
    """Three-state Kalman filter [e_y, e_psi, b_r]; one `step` per controller call."""

    def __init__(self, config: LaneFilterConfig | None = None) -> None:
        self.config = cfg = config or LaneFilterConfig()
        # constant matrices, built once: process noise per second, measurement map and noise
        self._q_rate = np.diag(
            [
                cfg.offset_process_std_mps**2,
                cfg.heading_process_std_radps**2,
                cfg.bias_process_std_radps2**2,
            ]
        )
        self._h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self._r = np.diag([cfg.offset_meas_std_m**2, cfg.heading_meas_std_rad**2])
        self._eye = np.eye(3)
        self.reset()

    def reset(self) -> None:
        self._x: np.ndarray | None = None
        self._p = np.zeros((3, 3))
        self._last_camera_t: float | None = None
        self._since_camera_s = 0.0

    def step(
        self,
        *,
        dt_s: float,
        speed_mps: float,
        sideslip_rad: float,
        yaw_rate_radps: float,
        curvature_1pm: float,
        camera_time_s: float,
        offset_m: float,
        heading_rad: float,
    ) -> LaneFilterState:
        """Predict over `dt_s`, then correct with the camera if its sample is new and finite.

        After more than `max_camera_gap_s` without a camera sample the filter resets and
        returns NaN errors (the lane keeper then falls back) until the camera returns."""
        cfg = self.config
        meas = np.array([offset_m, heading_rad])
        meas_ok = math.isfinite(offset_m) and math.isfinite(heading_rad)
        if self._x is None:
            if not meas_ok:
                return LaneFilterState(offset_m, heading_rad, 0.0)
            self._x = np.array([offset_m, heading_rad, 0.0])
            self._p = np.diag(
                [
                    cfg.offset_meas_std_m**2,
                    cfg.heading_meas_std_rad**2,
                    cfg.initial_bias_std_radps**2,
                ]
            )
            self._last_camera_t = camera_time_s
            return self.state
        v, t = speed_mps, max(dt_s, 0.0)
        if t > 0.0 and all(
            math.isfinite(x) for x in (v, sideslip_rad, yaw_rate_radps, curvature_1pm)
        ):
            # x+ = F x + G w, F = [[1, vT, -vT^2/2], [0, 1, -T], [0, 0, 1]] (exact for held inputs)
            f = np.array([[1.0, v * t, -0.5 * v * t * t], [0.0, 1.0, -t], [0.0, 0.0, 1.0]])
            heading_rate = yaw_rate_radps - v * curvature_1pm
            drive = np.array(
                [v * t * sideslip_rad + 0.5 * v * t * t * heading_rate, t * heading_rate, 0.0]
            )
            q = self._q_rate * t  # diag(std^2 t)
            self._x = f @ self._x + drive
            self._p = f @ self._p @ f.T + q
        new = self._last_camera_t is None or camera_time_s > self._last_camera_t
        self._since_camera_s += t
        if new and meas_ok:
            self._last_camera_t = camera_time_s
            self._since_camera_s = 0.0
            h, r = self._h, self._r
            s = h @ self._p @ h.T + r
            k = np.linalg.solve(s, h @ self._p).T
            self._x = self._x + k @ (meas - h @ self._x)
            self._p = (self._eye - k @ h) @ self._p
            self._p = 0.5 * (self._p + self._p.T)
        elif self._since_camera_s > cfg.max_camera_gap_s:
            self.reset()
            return LaneFilterState(math.nan, math.nan, 0.0)
        return self.state

    @property
    def state(self) -> LaneFilterState:
        x = self._x if self._x is not None else np.zeros(3)
        return LaneFilterState(float(x[0]), float(x[1]), float(x[2]))
