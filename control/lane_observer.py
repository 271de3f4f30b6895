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
    """Three-state Kalman filter [e_y, e_psi, b_r]; one `step` per controller call.

    Written out in scalars (the state, the six entries of the symmetric covariance and the
    2x2 innovation inverse): at 100 Hz numpy's per-call cost on 3x3 arrays was most of the
    lane keeper's time. `tests/test_lane_observer.py` checks it against the matrix form."""

    def __init__(self, config: LaneFilterConfig | None = None) -> None:
        self.config = cfg = config or LaneFilterConfig()
        # process noise per second (diagonal) and measurement noise (diagonal), built once
        self._q_rate = (
            cfg.offset_process_std_mps**2,
            cfg.heading_process_std_radps**2,
            cfg.bias_process_std_radps2**2,
        )
        self._r = (cfg.offset_meas_std_m**2, cfg.heading_meas_std_rad**2)
        self.reset()

    def reset(self) -> None:
        self._x: tuple[float, float, float] | None = None
        self._p = (0.0,) * 6  # p00, p01, p02, p11, p12, p22 of the symmetric covariance
        self._last_camera_t: float | None = None
        self._since_camera_s = 0.0

    @property
    def covariance(self) -> np.ndarray:
        """The 3x3 covariance of [e_y, e_psi, b_r]."""
        p00, p01, p02, p11, p12, p22 = self._p
        return np.array([[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]])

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
        meas_ok = math.isfinite(offset_m) and math.isfinite(heading_rad)
        if self._x is None:
            if not meas_ok:
                return LaneFilterState(offset_m, heading_rad, 0.0)
            self._x = (float(offset_m), float(heading_rad), 0.0)
            self._p = (
                cfg.offset_meas_std_m**2, 0.0, 0.0,
                cfg.heading_meas_std_rad**2, 0.0,
                cfg.initial_bias_std_radps**2,
            )  # fmt: skip
            self._last_camera_t = camera_time_s
            return self.state
        v, t = speed_mps, max(dt_s, 0.0)
        if t > 0.0 and all(
            math.isfinite(x) for x in (v, sideslip_rad, yaw_rate_radps, curvature_1pm)
        ):
            self._predict(v, t, sideslip_rad, yaw_rate_radps - v * curvature_1pm)
        new = self._last_camera_t is None or camera_time_s > self._last_camera_t
        self._since_camera_s += t
        if new and meas_ok:
            self._last_camera_t = camera_time_s
            self._since_camera_s = 0.0
            self._correct(offset_m, heading_rad)
        elif self._since_camera_s > cfg.max_camera_gap_s:
            self.reset()
            return LaneFilterState(math.nan, math.nan, 0.0)
        return self.state

    def _predict(self, v: float, t: float, sideslip: float, heading_rate: float) -> None:
        """x+ = F x + d, P+ = F P F^T + Q t with F = [[1, vT, -vT^2/2], [0, 1, -T], [0, 0, 1]]
        (eq. 3.17-3.18, exact for inputs held over the step)."""
        a, b = v * t, -0.5 * v * t * t
        x0, x1, x2 = self._x
        self._x = (x0 + a * x1 + b * x2 + a * sideslip - b * heading_rate,
                   x1 - t * x2 + t * heading_rate, x2)  # fmt: skip
        p00, p01, p02, p11, p12, p22 = self._p
        f00, f01, f02 = p00 + a * p01 + b * p02, p01 + a * p11 + b * p12, p02 + a * p12 + b * p22
        f11, f12 = p11 - t * p12, p12 - t * p22  # rows 0 and 1 of F P (row 2 is P's)
        q0, q1, q2 = self._q_rate
        self._p = (f00 + a * f01 + b * f02 + q0 * t, f01 - t * f02, f02,
                   f11 - t * f12 + q1 * t, f12, p22 + q2 * t)  # fmt: skip

    def _correct(self, offset_m: float, heading_rad: float) -> None:
        """The camera's update: H = [I2 0], K = P H^T S^-1, P+ = (I - K H) P, symmetrised."""
        p00, p01, p02, p11, p12, p22 = self._p
        s00, s11 = p00 + self._r[0], p11 + self._r[1]
        det = s00 * s11 - p01 * p01
        i00, i01, i11 = s11 / det, -p01 / det, s00 / det  # S^-1
        ph = ((p00, p01), (p01, p11), (p02, p12))  # P H^T
        k = [(pa * i00 + pb * i01, pa * i01 + pb * i11) for pa, pb in ph]
        x0, x1, x2 = self._x
        y0, y1 = offset_m - x0, heading_rad - x1
        self._x = (x0 + k[0][0] * y0 + k[0][1] * y1, x1 + k[1][0] * y0 + k[1][1] * y1,
                   x2 + k[2][0] * y0 + k[2][1] * y1)  # fmt: skip
        rows = ((p00, p01, p02), (p01, p11, p12))  # H P

        def entry(i: int, j: int, pij: float) -> float:
            return pij - k[i][0] * rows[0][j] - k[i][1] * rows[1][j]

        self._p = (entry(0, 0, p00), 0.5 * (entry(0, 1, p01) + entry(1, 0, p01)),
                   0.5 * (entry(0, 2, p02) + entry(2, 0, p02)), entry(1, 1, p11),
                   0.5 * (entry(1, 2, p12) + entry(2, 1, p12)), entry(2, 2, p22))  # fmt: skip

    @property
    def state(self) -> LaneFilterState:
        x = self._x if self._x is not None else (0.0, 0.0, 0.0)
        return LaneFilterState(float(x[0]), float(x[1]), float(x[2]))
