"""RHSC tuning (thesis §3.3-3.4); open values are argued in docs/lane-keeping.md."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

PREDICTION_MODELS = ("scheduled", "steady-state", "dynamic")
QP_SOLVERS = ("daqp", "osqp")  # the RHSC QP's solvers (`control/rhsc_qp_solvers.py`)


@dataclass(frozen=True, slots=True)
class RhscConfig:
    """Horizon, weights and limits of the lane keeper.

    eta1 = `eta1_s` * V (m/rad): the heading weight as a look-ahead time, so that on s = 0 the
    offset decays with time constant ~ eta1_s at any speed. With `course_error` (default) the
    heading term is the course error e_psi + beta (the velocity direction, since
    e_y' = V (e_psi + beta), eq. 3.17) instead of the thesis's e_psi, which leaves an offset
    eta1 * beta_ss in any steady curve (see docs/lane-keeping.md). `eta2_per_s` weights the offset
    integral I = int e_y dt (m s), bounded to |I| <= `integral_limit_ms` and only
    accumulated while |e_y| <= `integral_zone_m` (anti-windup). Steering limits default
    to the vehicle's (`None`). `xi_end` is the bank-estimate weight of eq. 3.43 at the end of
    the horizon (1 at its start, linear in between). `steer_state_from_model` starts each
    prediction from the nominal actuator model driven by the commands (lag tau_s and rate
    limit, eq. 3.32) instead of the measured steering-wheel angle: the plan's gain on the
    initial road-wheel angle is large (~ -5 rad/rad at 100 km/h, the slow actuator is
    over-driven), so a 0.3 deg hand-wheel sensor bias would otherwise hold a ~5 cm offset.
    The model is re-synchronised to the measurement when they differ by more than
    `steer_resync_rad` (a driver override, or an actuator that does not follow the model).
    With `steer_disturbance` the measured wheel angle's offset from that model beyond
    `steer_deadband_rad` (5.5x the sensor's 0.3 deg hand-wheel bias, at the road wheel) is an
    input disturbance held over the horizon: the prediction starts from the measured wheel and
    every command is offset by it (the servo yielding to the wheel's moments under load). On by
    default: zero inside the deadband on the thesis's roads (their runs are unchanged), exact
    for the gyroscopic steer deflection on the 60 deg speedway (docs/lane-keeping.md §7.1-7.2).
    `prediction_model` is the beta/r part of the prediction: "steady-state" (the thesis's
    eq. 3.7-3.8 with the lag tau_v of 3.15-3.16), "dynamic" (the linear dynamic bicycle,
    eq. 3.3-3.4, with the transient yaw response) or "scheduled" (default): the dynamic model
    where the yaw mode's damping ratio (`lateral_models.yaw_mode_damping`) is below
    `dynamic_below_yaw_damping`, the steady state elsewhere. A first-order lag has no overshoot:
    it matches the well-damped yaw mode of ordinary speeds (zeta 0.75, 9 % yaw-rate overshoot at
    100 km/h: the thesis's experiments), not the lightly damped one at high speed (zeta 0.55,
    39 % at 166 km/h; docs/lane-keeping.md §7.2). The dynamic model is singular as V -> 0 (the
    thesis's reason for the steady state), which the schedule avoids. Once dynamic, the
    schedule returns to the steady state only above `dynamic_below_yaw_damping` +
    `schedule_hysteresis` (0.02 in damping: ~1.8 m/s of speed), so it does not chatter.
    With `schedule_step` the prediction step follows the model: where the dynamic rows run, the
    largest whole multiple of `control_period_s` with omega_n T <= `yaw_mode_step_rad`
    (omega_n = `lateral_models.yaw_mode_frequency`; at least one control period, at most
    `prediction_step_s`), and N such that the horizon time stays `horizon_steps` x
    `prediction_step_s` (2.4 s): 0.1 s x 24 on the sedan at every speed above 115 km/h. The
    thesis's 0.2 s holds each command over most of the lightly damped yaw mode's time constant
    (omega_n T = 1.4 at 166 km/h; digital-control practice is 0.2-0.6). Where the steady state
    runs, the step and N are `prediction_step_s` and `horizon_steps` as configured (the thesis's
    0.2 s x 12). rho and the weights are per prediction step, as in the thesis. Off by default:
    it meets the 60 deg speedway's 1 m at 166 km/h on every seed, but through the faster
    sliding manifold (rho per 0.1 s), and at 200 km/h the loop rings and leaves the road
    (docs/lane-keeping.md §7.4).
    `hold_manifold_distance`: above the speed V_s where the yaw mode's damping falls below
    `dynamic_below_yaw_damping` (where the dynamic rows take over; 115 km/h on the sedan), the
    sliding coefficient per step is rho^((T V) / (T_0 V_s)) (T the step in use, T_0 =
    `prediction_step_s`) instead of rho: the control error then decays over the same road
    length as at V_s (L = V_s tau, tau = -T_0 / ln rho = 0.70 s) rather than in the same time,
    a manifold whose time constant falls as 1 / V (0.48 s at 166 km/h). At and below V_s,
    rho as tuned (the thesis's roads unchanged, bit for bit). docs/lane-keeping.md §7.5.
    `bank_rate_hold` extrapolates the bank estimate over the horizon at the roll-rate gyro's
    rate, phi_est + p t_i in place of phi_est in eq. 3.43 (bounded to +-90 deg), instead of
    holding it: a first-order hold of the bank through a superelevation transition (§7.2).
    On by default: on public roads the bank rates, and with them the term, are near zero
    (the lane rows unchanged, docs/lane-keeping.md §7.3).
    `lane_filter` fuses the camera's offset and heading with the gyro (control.lane_observer)
    before they enter the prediction, and removes the estimated gyro bias from the yaw rate;
    without the camera's lane (a dropout, lost markings) it dead-reckons the errors for
    `lane_loss_hold_s`, then the keeper falls back to its previous plan (docs/faults.md).
    """

    horizon_steps: int = 12
    prediction_step_s: float = 0.2
    control_period_s: float = 0.1
    rho: float = 0.75
    eta1_s: float = 1.0
    course_error: bool = True
    eta2_per_s: float = 0.1
    integral_limit_ms: float = 1.0
    integral_zone_m: float = 0.3
    w1: float = 20.0
    w2: float = 2.0
    w_du: float = 1.0
    w_slack: float = 10.0
    w_slack_linear: float = 100.0
    max_offset_m: float = 1.5
    terminal_sliding: bool = False
    max_road_wheel_angle_rad: float | None = None
    max_rate_radps: float | None = None
    xi_end: float = 0.0
    steer_state_from_model: bool = True
    steer_resync_rad: float = 0.02
    steer_disturbance: bool = True  # zero inside the deadband on the thesis's roads (§7.2)
    steer_deadband_rad: float = 0.002
    bank_rate_hold: bool = True  # bank + roll-rate gyro x time over the horizon, §7.2
    prediction_model: str = "scheduled"  # "steady-state", "dynamic" (eq. 3.3-3.4), §7.2
    dynamic_below_yaw_damping: float = 0.7  # 1/sqrt(2): the classical well-damped limit
    schedule_hysteresis: float = 0.02  # back to the steady state above 0.7 + this damping
    schedule_step: bool = False  # the step follows the model (off: unstable at 200 km/h, §7.4)
    yaw_mode_step_rad: float = 0.7  # omega_n T of the dynamic rows' step (0.1 s at 166 km/h)
    hold_manifold_distance: bool = True  # above the dynamic rows' speed: rho^(V/V_s), §7.5
    lane_filter: bool = True
    # dead-reckon the lane this long without the camera's lane: the observer's residual gyro
    # bias (~0.05 deg/s) grows an offset error of V b t^2 / 2, 0.2 m after 4 s at 100 km/h
    lane_loss_hold_s: float = 4.0
    use_design_table: bool = True
    design_speed_mps: float = 100.0 / 3.6
    design_e_max: float = 0.10
    min_speed_mps: float = 2.0
    speed_tolerance_mps: float = 0.25
    # A solve whose thread CPU time exceeds this is late and falls back to the previous plan.
    # CPU time, not wall time: in the car the solver has its core, and a simulation's results
    # must not depend on the machine's load (wall time is still reported as solve_time_s).
    time_budget_s: float = 0.05
    qp_solver: str = "daqp"  # or "osqp" (`control/rhsc_qp_solvers.py`; the same plans)
    osqp_eps: float = 1.0e-6
    osqp_max_iter: int = 4000
    osqp_polish: bool = False

    def __post_init__(self) -> None:
        for name in ("schedule_step", "hold_manifold_distance"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"RhscConfig.{name} must be true or false, got {getattr(self, name)!r}"
                )
        for name in ("yaw_mode_step_rad", "schedule_hysteresis"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"RhscConfig.{name} must be a number, got {value!r}")
        if not isinstance(self.horizon_steps, int) or isinstance(self.horizon_steps, bool):
            raise ValueError(
                f"RhscConfig.horizon_steps must be an integer, got {self.horizon_steps!r}"
            )
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"RhscConfig.{f.name} must be finite, got {value}")
        if self.horizon_steps < 2:
            raise ValueError(f"RhscConfig.horizon_steps must be >= 2, got {self.horizon_steps}")
        if not 0.0 <= self.rho < 1.0:
            raise ValueError(f"RhscConfig.rho must lie in [0, 1) (digest §2.7), got {self.rho}")
        if self.prediction_model not in PREDICTION_MODELS:
            raise ValueError(
                f"RhscConfig.prediction_model must be one of {', '.join(PREDICTION_MODELS)}, "
                f"got {self.prediction_model!r}"
            )
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(
                f"RhscConfig.qp_solver must be one of {', '.join(QP_SOLVERS)}, "
                f"got {self.qp_solver!r}"
            )
        if not 0.0 <= self.xi_end <= 1.0:
            raise ValueError(f"RhscConfig.xi_end must lie in [0, 1], got {self.xi_end}")
        positive = (
            "prediction_step_s",
            "control_period_s",
            "max_offset_m",
            "min_speed_mps",
            "time_budget_s",
            "osqp_eps",
            "w_slack",
            "lane_loss_hold_s",
            "yaw_mode_step_rad",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"RhscConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in (
            "eta1_s",
            "eta2_per_s",
            "integral_limit_ms",
            "integral_zone_m",
            "w1",
            "w2",
            "w_du",
            "steer_resync_rad",
            "steer_deadband_rad",
            "dynamic_below_yaw_damping",
            "schedule_hysteresis",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"RhscConfig.{name} must be >= 0, got {getattr(self, name)}")

    def dynamic_model(self, yaw_damping: float, *, dynamic_now: bool = False) -> bool:
        """True when the prediction uses the dynamic bicycle (eq. 3.3-3.4) at a speed where
        the yaw mode's damping ratio is `yaw_damping`; `dynamic_now` (the model in use) widens
        the scheduled threshold by `schedule_hysteresis`."""
        if self.prediction_model == "scheduled":
            band = self.schedule_hysteresis if dynamic_now else 0.0
            return yaw_damping < self.dynamic_below_yaw_damping + band
        return self.prediction_model == "dynamic"

    def horizon(self, *, dynamic: bool, yaw_frequency_radps: float) -> tuple[float, int]:
        """(prediction step T in s, steps N) for the model in use: `prediction_step_s` x
        `horizon_steps` for the steady state (or without `schedule_step`); for the dynamic rows
        the largest whole multiple k of `control_period_s` with omega_n T <= `yaw_mode_step_rad`
        (k >= 1, T <= `prediction_step_s`) and N = round(horizon time / T) (>= 2)."""
        if not (dynamic and self.schedule_step):
            return self.prediction_step_s, self.horizon_steps
        tc = self.control_period_s
        if yaw_frequency_radps > 0.0:
            k = max(1, math.floor(self.yaw_mode_step_rad / (yaw_frequency_radps * tc) + 1e-9))
        else:  # no oscillatory yaw mode to resolve
            k = math.inf
        if k * tc >= self.prediction_step_s:
            return self.prediction_step_s, self.horizon_steps
        step = k * tc
        return step, max(2, round(self.horizon_steps * self.prediction_step_s / step))

    def bank_weights(self, n: int | None = None) -> list[float]:
        """xi_i of eq. 3.43 for N prediction steps (`horizon_steps` unless given): 1 at the
        start, `xi_end` at the end."""
        n = self.horizon_steps if n is None else n
        return [1.0 - (1.0 - self.xi_end) * i / (n - 1) for i in range(n)]
