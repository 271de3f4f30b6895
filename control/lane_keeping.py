"""The lane-keeping component: RHSC with bank feed-forward (thesis ch. 3, eq. 3.27-3.43).

Takes only bus data (`SensorSample`, `LanePreview`), the ch. 2 bank estimate and the map's design
superelevation table; re-solves every `control_period_s` and holds the command in between. A
failed or late solve falls back to the previous plan shifted to the current time (logged); the
command is never NaN.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mjdrive.control.lane_observer import LaneFilterConfig, LaneObserver
from mjdrive.control.lateral_models import (
    LateralParams,
    lag_step_exact,
    sideslip_lag,
    steady_state,
)
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import RhscProblem, error_weights, predict, sliding_values
from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.vehicle.bus import LanePreview, SensorSample, finite_or_zero

log = logging.getLogger(__name__)

DesignBankFn = Callable[[np.ndarray, float, float], np.ndarray]


@dataclass(frozen=True, slots=True)
class LaneKeepingOutput:
    """One control step. Horizon arrays: states at i = 0..N, inputs and s at i = 0..N-1.

    `predicted_x_m`/`predicted_y_m` are the open-loop path in the lane frame (distance ahead
    along the lane, offset left of the centre; Fig. 3.12). `fresh` is True when this call
    solved (or fell back) rather than holding the last command. `solve_time_s` is the wall time
    of building the horizon (including a model rebuild after a speed change) and solving it.
    """

    road_wheel_angle_rad: float
    predicted_x_m: np.ndarray
    predicted_y_m: np.ndarray
    predicted_heading_error_rad: np.ndarray
    steer_plan_rad: np.ndarray
    sliding: np.ndarray
    control_error_m: float
    bank_horizon_rad: np.ndarray
    curvature_horizon_1pm: np.ndarray
    offset_integral_ms: float
    solve_time_s: float
    status: str
    fallback: bool
    fresh: bool

    @property
    def predicted_offset_m(self) -> np.ndarray:
        """e_y over the horizon (same as `predicted_y_m`)."""
        return self.predicted_y_m


def _default_design_bank() -> DesignBankFn:
    try:
        from mjdrive.world.superelevation import design_bank_rad
    except ImportError as exc:
        raise ImportError(
            "LaneKeeper: world.superelevation.design_bank_rad(curvature_1pm, design_speed_mps, "
            "e_max) is needed for the bank blend of eq. 3.43; pass design_bank=... or set "
            "RhscConfig(use_design_table=False)"
        ) from exc
    return design_bank_rad


def _clip(value: float, low: float, high: float) -> float:
    """`float(np.clip(value, low, high))` without the numpy call when value lies strictly
    between the bounds (the usual case); numpy's rules (NaN, signed zeros, crossed bounds)
    otherwise."""
    if low < value < high:
        return float(value)
    return float(np.clip(value, low, high))


class LaneKeeper:
    """RHSC lane keeper. `use_bank_estimate=False` is the thesis's "no bank information" case:
    the prediction then assumes a flat road (neither the estimate nor the design table)."""

    def __init__(
        self,
        params: VehicleParams,
        config: RhscConfig | None = None,
        use_bank_estimate: bool = True,
        *,
        design_bank: DesignBankFn | None = None,
    ) -> None:
        self.config = cfg = config or RhscConfig()
        self.params = params
        self.lat = LateralParams.from_vehicle(params)
        self.use_bank_estimate = use_bank_estimate
        self._design_bank = None
        if use_bank_estimate and cfg.use_design_table:
            self._design_bank = design_bank or _default_design_bank()
        st = params.steering
        self.max_angle = cfg.max_road_wheel_angle_rad or st.max_road_wheel_angle_rad
        self.max_rate = cfg.max_rate_radps or st.max_rate_radps
        self.qp = RhscQp(self.lat, cfg, max_angle_rad=self.max_angle, max_rate_radps=self.max_rate)
        self._layouts: dict[tuple[float, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._observer = (
            LaneObserver(LaneFilterConfig(max_camera_gap_s=cfg.lane_loss_hold_s))
            if cfg.lane_filter
            else None
        )
        self.last_problem: RhscProblem | None = None
        self._set_layout()
        self.reset()

    def _set_layout(self) -> None:
        """The horizon arrays for the QP's current step T and N (`RhscQp.set_speed` schedules
        them): step indices 0..N, step middles (the bank-rate hold) and xi of eq. 3.43; each
        size built once."""
        key = (self.qp.step_s, self.qp.n_u)
        self._tp, self._n = key
        layout = self._layouts.get(key)
        if layout is None:
            n = self._n
            layout = self._layouts[key] = (
                np.arange(n + 1),  # prediction step indices 0..N
                self._tp * (np.arange(n) + 0.5),  # step middles
                np.asarray(self.config.bank_weights(n)),
            )
        self._steps, self._t_mid, self._xi = layout

    def reset(self) -> None:
        """Forget the plan, the integral and the internal side-slip/steering estimates."""
        self._last_t: float | None = None
        self._plan: np.ndarray | None = None
        self._plan_t = 0.0
        self._plan_step = self.config.prediction_step_s
        self._command = 0.0
        self._integral = 0.0
        self._beta_hat = 0.0
        self._delta_hat = 0.0
        self._mismatch = 0.0  # measured road-wheel angle - actuator model, last solve
        self._last: LaneKeepingOutput | None = None
        self._held: LaneKeepingOutput | None = None  # `_last` as not fresh, made once per solve
        if getattr(self, "_observer", None) is not None:
            self._observer.reset()

    def _held_bank(
        self, bank_estimate_rad: float | None, sample: SensorSample
    ) -> np.ndarray | None:
        """phi_est of eq. 3.43 per step: the estimate held over the horizon, or with
        `bank_rate_hold` extrapolated at the roll-rate gyro's rate to the middle of each step
        (bounded to +-pi/2); None without a finite estimate."""
        est, cfg = bank_estimate_rad, self.config
        if est is None or not math.isfinite(est):
            return None
        p = sample.roll_rate_radps
        if not (cfg.bank_rate_hold and math.isfinite(p)):
            return np.full(self._n, float(est))
        held = est + p * self._t_mid
        ends = (float(held[0]), float(held[-1]))  # monotone in t: the extremes are the ends
        if max(ends) > 0.5 * math.pi or min(ends) < -0.5 * math.pi:
            np.clip(held, -0.5 * math.pi, 0.5 * math.pi, out=held)
        return held

    def _bank_horizon(self, held: np.ndarray | None, kappa: np.ndarray) -> np.ndarray:
        """eq. 3.43: phi_i = xi_i phi_est,i + (1 - xi_i) phi_design(kappa_i), phi_est,i from
        `_held_bank` (the table alone without an estimate)."""
        if not self.use_bank_estimate:
            return np.zeros_like(kappa)
        if self._design_bank is None:
            return held if held is not None else np.zeros_like(kappa)
        cfg = self.config
        design = np.asarray(self._design_bank(kappa, cfg.design_speed_mps, cfg.design_e_max), float)
        if design.shape != kappa.shape:
            design = np.broadcast_to(design, kappa.shape)
        if held is None:
            return design
        return self._xi * held + (1.0 - self._xi) * design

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
        """One call per sensor sample; solves every `control_period_s`, holds in between."""
        cfg, t = self.config, float(sample.time_s)
        if (
            self._last is not None
            and self._last_t is not None
            and t < self._last_t + cfg.control_period_s - 1e-6
        ):
            if self._held is None:  # frozen: one copy serves every held step
                self._held = dataclasses.replace(self._last, fresh=False)
            return self._held
        dt = cfg.control_period_s if self._last_t is None else t - self._last_t
        self._last_t = t
        v = max(float(speed_mps), cfg.min_speed_mps) if math.isfinite(speed_mps) else math.nan
        delta = sample.steering_wheel_angle_rad / self.params.steering.ratio
        lagged = lag_step_exact(
            value=self._delta_hat,
            target=self._command,
            time_constant_s=self.lat.actuator_lag_s,
            dt_s=dt,
        )
        step = self.max_rate * dt
        self._delta_hat = _clip(lagged, self._delta_hat - step, self._delta_hat + step)
        # resync to the measured wheel beyond steer_resync_rad; with steer_disturbance only
        # where the mismatch also jumped by that much since the last solve (an override, an
        # actuator that stopped following): one that builds up (the wheels' gyroscopic
        # deflection on a bank ramp) is the disturbance d, not a new actuator state
        mismatch, resync = delta - self._delta_hat, cfg.steer_resync_rad
        if abs(mismatch) > resync and (
            not cfg.steer_disturbance or not abs(mismatch - self._mismatch) <= resync
        ):
            self._delta_hat = delta
        self._mismatch = mismatch
        disturbance = 0.0
        if cfg.steer_state_from_model or not math.isfinite(delta):
            if math.isfinite(delta):
                disturbance = self._steer_disturbance(delta - self._delta_hat)
            delta = self._delta_hat + disturbance
        # a speed change (dv NaN when v is): the QP rebuilds in `problem`, except where its
        # step and N switch (`RhscConfig.horizon`): then here, before the horizon is sampled
        qp, dv = self.qp, v - self.qp.speed_mps
        moved = dv > cfg.speed_tolerance_mps or dv < -cfg.speed_tolerance_mps
        if moved and qp.horizon_for(v) != (self._tp, self._n):
            qp.set_speed(v)
            self._set_layout()
        n, tp = self._n, self._tp
        dist = (v if math.isfinite(v) else 0.0) * tp * self._steps
        kappa_mid = preview.curvature_at(0.5 * (dist[:-1] + dist[1:]))
        kappa_end = preview.curvature_at(dist[1:])
        bank = self._bank_horizon(self._held_bank(bank_estimate_rad, sample), kappa_mid)
        ey, epsi = preview.lateral_offset_m, preview.heading_error_rad
        if math.isfinite(v):
            target, tau = self._sideslip_target(v, yaw_rate_radps, delta, float(bank[0]))
            self._beta_hat = lag_step_exact(
                value=self._beta_hat, target=target, time_constant_s=tau, dt_s=dt
            )
        beta = (
            sideslip_rad
            if sideslip_rad is not None and math.isfinite(sideslip_rad)
            else (self._beta_hat)
        )
        r = yaw_rate_radps
        if self._observer is not None:
            est = self._observer.step(
                dt_s=dt,
                speed_mps=v,
                sideslip_rad=beta,
                yaw_rate_radps=r,
                curvature_1pm=float(preview.curvature_at(0.0)),
                camera_time_s=float(preview.time_s),
                offset_m=ey,
                heading_rad=epsi,
            )
            ey, epsi = est.lateral_offset_m, est.heading_error_rad
            r = r - est.gyro_bias_radps
        if math.isfinite(ey) and abs(ey) <= cfg.integral_zone_m:
            lim = cfg.integral_limit_ms
            self._integral = _clip(self._integral + dt * ey, -lim, lim)
        state = (ey, epsi, beta, r, delta, self._integral)
        x0 = np.array(state, dtype=float)
        valid = bool(
            all(map(math.isfinite, state))
            and np.isfinite(kappa_mid).all()
            and np.isfinite(bank).all()
            and math.isfinite(v)
        )
        prob = sol = None
        solve_time = 0.0
        if valid:
            t0 = time.perf_counter()
            prob = self.qp.problem(
                x0=x0,
                speed_mps=v,
                curvature_1pm=kappa_mid,
                curvature_end_1pm=kappa_end,
                bank_accel_mps2=GRAVITY_MPS2 * np.sin(bank),
                previous_command_rad=self._command,
                steer_disturbance_rad=disturbance,
            )
            self.last_problem = prob
            sol = self.qp.solve(prob)
            solve_time = time.perf_counter() - t0
        if sol is not None and sol.ok:
            plan, states, sliding = sol.steer_plan_rad, sol.states, sol.sliding
            self._plan, self._plan_t, self._plan_step = plan, t, tp
            command, status, fallback = float(plan[0]), sol.status, False
        else:
            status = sol.status if sol is not None else "invalid input"
            plan = self._shifted_plan(t)
            command = self._limit(float(plan[0]))
            plan = plan.copy()
            plan[0] = command
            fallback = True
            log.warning("RHSC solve failed (%s) at t=%.2f s: shifted previous plan", status, t)
            if prob is not None:
                self.qp.reset_warm_start(plan)
                states = predict(prob, plan)
                sliding = sliding_values(prob, states, prob.rho)
            else:
                states = np.full((n + 1, 6), np.nan)
                sliding = np.full(n, np.nan)
        self._command = finite_or_zero(command)
        c = error_weights(
            eta1_m=cfg.eta1_s * (v if math.isfinite(v) else 0.0),
            eta2_per_s=cfg.eta2_per_s,
            course_error=cfg.course_error,
        )
        self._held = None
        self._last = LaneKeepingOutput(
            road_wheel_angle_rad=self._command,
            predicted_x_m=dist,
            predicted_y_m=states[:, 0],
            predicted_heading_error_rad=states[:, 1],
            steer_plan_rad=plan,
            sliding=sliding,
            control_error_m=float(x0 @ c),
            bank_horizon_rad=bank,
            curvature_horizon_1pm=kappa_mid,
            offset_integral_ms=self._integral,
            solve_time_s=solve_time,
            status=status,
            fallback=fallback,
            fresh=True,
        )
        return self._last

    def _sideslip_target(
        self, v: float, yaw_rate: float, delta: float, bank: float
    ) -> tuple[float, float]:
        """The side-slip fallback's lag (target, time constant) in the prediction's model:
        steady state with tau_v (eq. 3.7-3.8, 3.15-3.16), or eq. 3.3 with the measured yaw rate
        where the prediction is the dynamic bicycle (`RhscQp.dynamic`)."""
        if math.isfinite(yaw_rate) and self.qp.dynamic:
            return sideslip_lag(
                self.lat, speed_mps=v, yaw_rate_radps=yaw_rate, road_wheel_angle_rad=delta,
                bank_rad=bank,
            )  # fmt: skip
        ss = steady_state(self.lat, speed_mps=v, road_wheel_angle_rad=delta, bank_rad=bank)
        return ss.sideslip_rad, self.lat.vehicle_lag_s

    def _steer_disturbance(self, mismatch_rad: float) -> float:
        """The measured road-wheel angle's offset from the actuator model (eq. 3.32) beyond
        `steer_deadband_rad` (soft threshold: the steering-angle sensor's bias and quantum stay
        inside it), or 0 without `steer_disturbance`. Under load the wheel does not sit at the
        actuator state: the steering servo yields to the moments on the wheel (on a bank ramp
        the wheels' gyroscopic moment, spin momentum x roll rate, deflects it by up to 2 deg on
        the 60 deg speedway; docs/lane-keeping.md §7)."""
        cfg = self.config
        if not cfg.steer_disturbance:
            return 0.0
        excess = abs(mismatch_rad) - cfg.steer_deadband_rad
        return math.copysign(excess, mismatch_rad) if excess > 0.0 else 0.0

    def _shifted_plan(self, t: float) -> np.ndarray:
        """The previous plan advanced to time t on the current grid (N steps of T, held at its
        last value), or hold the command. A plan made on another step (a schedule switch) is
        resampled: step j takes the command planned for time (t - t_plan) + j T."""
        n, tp = self._n, self._tp
        if self._plan is None or not np.all(np.isfinite(self._plan)):
            return np.full(n, self._command)
        if self._plan_step != tp or self._plan.size != n:
            ahead = (t - self._plan_t) + tp * np.arange(n)
            index = np.floor(ahead / self._plan_step + 1e-9).astype(int)
            return self._plan[np.clip(index, 0, self._plan.size - 1)]
        shift = int(math.floor((t - self._plan_t) / tp + 1e-9))
        shift = min(max(shift, 0), n - 1)
        return np.concatenate([self._plan[shift:], np.full(shift, self._plan[-1])])

    def _limit(self, command: float) -> float:
        """Angle and rate limits relative to the last command."""
        step = self.max_rate * self.config.control_period_s
        command = float(np.clip(command, self._command - step, self._command + step))
        return float(np.clip(command, -self.max_angle, self.max_angle))
