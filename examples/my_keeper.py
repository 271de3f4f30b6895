"""A user-written lane keeper: PID on the lateral offset, with heading damping and a curvature
feed-forward. It sees what mjdrive's own RHSC sees (a `LateralInputs`: the sensor sample, the
road-state estimate, the camera's lane preview) and returns a `LateralOutput`.

Use it from Python (`mjdrive.run("lk-bank", lateral=PidKeeper)`) or name it in a scenario file:

    [stack]
    lateral = "my_keeper:PidKeeper"

    [stack.lateral_options]
    kp_radpm = 0.008
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive import ComponentContext, LateralInputs, LateralOutput


class PidKeeper:
    """Road-wheel angle = feed-forward + PID on the offset + heading and yaw-rate damping:

        delta = (L + K_us v^2) kappa(v T) - kp e_y - ki int e_y dt - kpsi e_psi
                - kr (r - v kappa(0))

    `kappa(v T)` is the preview curvature where the car will be after the steering lag T; the
    integral removes the steady offset a road bank causes (no bank estimate needed); e_psi is
    the offset's rate over v, and r - v kappa the heading error's rate, so the last two terms
    are the D part of the loop (the 0.85 s steering lag needs both to be damped)."""

    def __init__(
        self,
        *,
        context: ComponentContext,
        kp_radpm: float = 0.008,
        ki_radpms: float = 0.002,
        kpsi: float = 0.5,
        kr_s: float = 0.4,
        integral_limit_ms: float = 40.0,
    ) -> None:
        params = context.params
        c, t = params.chassis, params.tire
        cf, cr = t.cornering_stiffness_front_nprad, t.cornering_stiffness_rear_nprad
        self.wheelbase_m = c.wheelbase_m
        self.understeer_radpmps2 = (
            c.mass_kg
            * (c.cg_to_rear_axle_m * cr - c.cg_to_front_axle_m * cf)
            / (2.0 * cf * cr * c.wheelbase_m)
        )
        self.preview_s = params.steering.actuator_lag_s
        self.max_angle_rad = params.steering.max_road_wheel_angle_rad
        self.dt_s = context.period_s
        self.kp, self.ki, self.kpsi, self.kr = kp_radpm, ki_radpms, kpsi, kr_s
        self.integral_limit_ms = integral_limit_ms
        self.integral_ms = 0.0
        self.speed_mps = 0.0

    def step(self, inputs: LateralInputs) -> LateralOutput:
        speeds = np.asarray(inputs.sample.wheel_speed_mps, dtype=float)
        speeds = speeds[np.isfinite(speeds)]
        if speeds.size:
            self.speed_mps = float(speeds.mean())
        v = self.speed_mps
        preview = inputs.preview
        e_y, e_psi = preview.lateral_offset_m, preview.heading_error_rad
        if not (math.isfinite(e_y) and math.isfinite(e_psi)):
            e_y, e_psi = 0.0, 0.0  # no lane seen: hold the feed-forward only
        self.integral_ms = float(
            np.clip(self.integral_ms + e_y * self.dt_s, -self.integral_limit_ms,
                    self.integral_limit_ms)
        )  # fmt: skip
        kappa = float(preview.curvature_at(v * self.preview_s))
        feedforward = (self.wheelbase_m + self.understeer_radpmps2 * v**2) * kappa
        heading_rate = inputs.sample.yaw_rate_radps - v * float(preview.curvature_at(0.0))
        if not math.isfinite(heading_rate):
            heading_rate = 0.0
        feedback = (
            -self.kp * e_y - self.ki * self.integral_ms - self.kpsi * e_psi
            - self.kr * heading_rate
        )  # fmt: skip
        angle = float(np.clip(feedforward + feedback, -self.max_angle_rad, self.max_angle_rad))
        return LateralOutput(
            road_wheel_angle_rad=angle,
            details={"pid_feedforward_rad": feedforward, "pid_integral_ms": self.integral_ms},
        )
