"""A user-written road-bank estimator: a complementary filter on the lateral accelerometer, the
yaw rate and the wheel speeds, with the roll-rate gyro for the fast part. It sees what the dual
UKF sees (one `SensorSample` per call) and returns a `RoadStateEstimate` with NaN for what it
does not estimate (`mjdrive.road_estimate`).

Physics (ISO 8855 signs, docs/conventions.md): in a steady turn the accelerometer reads

    a_y = v_x r + g sin(bank + roll)          (v_y rate neglected)

so `asin((a_y - v_x r) / g)` measures bank + roll slowly and noisily (it is wrong while v_y
changes), and the roll-rate gyro p measures its rate quickly but with a bias. A PI
complementary filter (Mahony's form) takes the slow part of the first and the fast part of the
second and learns the gyro bias b:

    theta' = p - b + k_p (theta_meas - theta),    b' = -k_i (theta_meas - theta)

with k_p = 1 / tau and k_i = k_p^2 / 4 (critically damped). The yaw gyro's bias is learnt as the
slow mean of r minus the rear wheels' yaw rate (v_rr - v_rl) / track. Body roll relative to the
road follows the tyre force, i.e. the lateral specific force: roll = K a_y with the steady roll
gradient K = m_s h_R / (k_phi - m_s g h_R) of the nominal model (eq. 2.23 at steady state).
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive import ComponentContext, RoadStateEstimate, SensorSample, road_estimate

G = 9.81


class BankFilter:
    """Road bank = complementary-filtered (bank + roll) minus the steady-state body roll."""

    def __init__(
        self,
        *,
        context: ComponentContext,
        time_constant_s: float = 2.0,
        yaw_bias_time_constant_s: float = 20.0,
    ) -> None:
        params = context.params
        c = params.chassis
        m_s, h_r = c.sprung_mass_kg, c.roll_arm_m
        k_phi = params.suspension.roll_stiffness_nmprad(c)
        self.roll_gradient_radpmps2 = m_s * h_r / (k_phi - m_s * G * h_r)
        self.track_rear_m = c.track_rear_m
        self.k_p = 1.0 / time_constant_s
        self.k_i = 0.25 * self.k_p**2
        self.yaw_bias_time_constant_s = yaw_bias_time_constant_s
        self.dt_s = context.period_s
        self.bank_plus_roll_rad: float | None = None
        self.roll_rate_bias_radps = 0.0
        self.yaw_rate_bias_radps = 0.0
        self.ay_filtered_mps2 = 0.0

    def _yaw_rate(self, sample: SensorSample) -> float:
        """The gyro's yaw rate less its learnt bias (against the rear wheels' yaw rate)."""
        r = sample.yaw_rate_radps
        rear_left, rear_right = sample.wheel_speed_mps[2], sample.wheel_speed_mps[3]
        r_wheels = (rear_right - rear_left) / self.track_rear_m
        if math.isfinite(r) and math.isfinite(r_wheels):
            gain = self.dt_s / self.yaw_bias_time_constant_s
            self.yaw_rate_bias_radps += gain * (r - r_wheels - self.yaw_rate_bias_radps)
        return r - self.yaw_rate_bias_radps

    def step(self, sample: SensorSample) -> RoadStateEstimate:
        speeds = np.asarray(sample.wheel_speed_mps, dtype=float)
        speeds = speeds[np.isfinite(speeds)]
        vx = float(speeds.mean()) if speeds.size else math.nan
        ay, r, p = sample.ay_mps2, self._yaw_rate(sample), sample.roll_rate_radps
        if not all(math.isfinite(x) for x in (vx, ay, r)):
            return road_estimate(time_s=sample.time_s)  # nothing to estimate from
        measured = math.asin(float(np.clip((ay - vx * r) / G, -1.0, 1.0)))
        if self.bank_plus_roll_rad is None:
            self.bank_plus_roll_rad = measured
            self.ay_filtered_mps2 = ay
        error = measured - self.bank_plus_roll_rad
        rate = (p if math.isfinite(p) else 0.0) - self.roll_rate_bias_radps
        self.bank_plus_roll_rad += (rate + self.k_p * error) * self.dt_s
        self.roll_rate_bias_radps -= self.k_i * error * self.dt_s
        alpha = self.dt_s * self.k_p
        self.ay_filtered_mps2 += alpha * (ay - self.ay_filtered_mps2)
        roll = self.roll_gradient_radpmps2 * self.ay_filtered_mps2
        return road_estimate(
            time_s=sample.time_s,
            vx_mps=vx,
            yaw_rate_radps=r,
            bank_rad=self.bank_plus_roll_rad - roll,
            roll_rad=roll,
            valid=True,
        )
