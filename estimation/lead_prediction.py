"""Front-vehicle motion prediction over 2 s (thesis sec. 4.4, Steps A-D, eq. 4.49) and the
constant-acceleration (eq. 4.1) and constant-speed (eq. 4.2) baselines.

Car-following prediction from a `LeadEstimate`:
  A. the vehicle ahead of the front one (ff) keeps its estimated acceleration;
  B. the front driver's AF_dis, AF_vel come from the UKF (`estimation.lead_ukf`);
  C. its desired acceleration is eq. 4.21 with those factors;
  D. "reality": the command acts after the reaction delay (over the first n_d steps it ramps
     through the commands the UKF says are already in the pipeline), through the response lag
     tau_x, a jerk limit and acceleration limits; both vehicles are propagated at
     `dt_s / substeps`.
Without a vehicle ahead of the front one, Step B is skipped and the prediction is constant
acceleration (as the thesis says). Every predictor holds a stopped vehicle at zero speed. The
limits are not printed in the thesis; the defaults equal the true driver's defaults in
`world.car_following_laws.ThesisDriverLaw` (docs/car-following.md).
"""

from __future__ import annotations

import dataclasses
import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from mjdrive.estimation import lead_native
from mjdrive.estimation.car_following import CarFollowingParams, desired_acceleration_scalar
from mjdrive.estimation.lead_ukf_config import LeadEstimate


@dataclass(frozen=True, slots=True)
class PredictionConfig:
    horizon_s: float = 2.0
    dt_s: float = 0.2
    substeps: int = 4
    command_period_s: float = 0.2  # spacing of LeadEstimate.pending_commands_mps2 (UKF step)
    reaction_delay_s: float = 0.4
    response_lag_s: float = 0.3
    jerk_max_mps3: float = 2.5
    accel_max_mps2: float = 2.5
    accel_min_mps2: float = -6.0

    def __post_init__(self) -> None:
        if not (self.horizon_s > 0.0 and self.dt_s > 0.0 and self.substeps >= 1):
            raise ValueError("PredictionConfig: horizon_s, dt_s > 0 and substeps >= 1")
        if not (self.response_lag_s > 0.0 and self.jerk_max_mps3 > 0.0):
            raise ValueError("PredictionConfig: response_lag_s and jerk_max_mps3 must be > 0")

    @property
    def steps(self) -> int:
        return int(round(self.horizon_s / self.dt_s))


@dataclass(frozen=True, slots=True)
class LeadPrediction:
    """Predicted front-vehicle motion at `time_s` (absolute, first entry = now); `gap_m` is
    the gap between the front vehicle and the one ahead of it (NaN if none)."""

    method: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    gap_m: np.ndarray = field(repr=False)

    def speed_at(self, horizon_s: float) -> float:
        """Predicted speed `horizon_s` after the prediction start (linear interpolation)."""
        return float(np.interp(horizon_s, self.time_s - self.time_s[0], self.speed_mps))


def _grid(estimate: LeadEstimate, config: PredictionConfig) -> np.ndarray:
    return estimate.time_s + config.dt_s * np.arange(config.steps + 1)


def predict_constant_speed(estimate: LeadEstimate, *, config: PredictionConfig) -> LeadPrediction:
    """Eq. 4.2: the front vehicle keeps its speed."""
    t = _grid(estimate, config)
    n = len(t)
    gap = estimate.gap_m + estimate.relative_speed_mps * (t - t[0])
    return LeadPrediction(
        method="constant_speed",
        time_s=t,
        speed_mps=np.full(n, estimate.speed_mps),
        accel_mps2=np.zeros(n),
        gap_m=gap if estimate.has_front_of_front else np.full(n, np.nan),
    )


def _ca_profile(v0: float, a0: float, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant acceleration, stopping at zero speed: speed and travelled distance."""
    if a0 < 0.0 and v0 > 0.0:
        tau_stop = v0 / -a0
        tc = np.minimum(tau, tau_stop)
    elif a0 < 0.0:
        tc = np.zeros_like(tau)
    else:
        tc = tau
    return v0 + a0 * tc, v0 * tc + 0.5 * a0 * tc**2


def predict_constant_acceleration(
    estimate: LeadEstimate, *, config: PredictionConfig, method: str = "constant_acceleration"
) -> LeadPrediction:
    """Eq. 4.1: the front vehicle (and the one ahead of it) keep their accelerations."""
    t = _grid(estimate, config)
    tau = t - t[0]
    v, s = _ca_profile(estimate.speed_mps, estimate.accel_mps2, tau)
    accel = np.where((v <= 0.0) & (tau > 0.0), 0.0, estimate.accel_mps2)
    if estimate.has_front_of_front:
        v_ff0 = max(estimate.speed_mps + estimate.relative_speed_mps, 0.0)
        _, s_ff = _ca_profile(v_ff0, estimate.lead_accel_mps2, tau)
        gap = estimate.gap_m + s_ff - s
    else:
        gap = np.full(len(t), np.nan)
    return LeadPrediction(method=method, time_s=t, speed_mps=v, accel_mps2=accel, gap_m=gap)


def interp_scalar(x: float, xp: list[float], fp: list[float]) -> float:
    """`np.interp(x, xp, fp)` for one float on increasing `xp`, in plain Python (numpy's own
    formula and end rules, so the result is the same to the last bit)."""
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[-1]:
        return fp[-1]
    j = bisect_right(xp, x) - 1  # xp[j] <= x < xp[j + 1]
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    out = slope * (x - xp[j]) + fp[j]
    if out != out:  # numpy's fallback for a non-finite slope
        out = slope * (x - xp[j + 1]) + fp[j + 1]
        if out != out and fp[j] == fp[j + 1]:
            out = fp[j]
    return out


def _compiled(
    estimate: LeadEstimate, params: CarFollowingParams, config: PredictionConfig, *, every: bool
) -> np.ndarray | None:
    """The compiled predictions (`estimation.lead_native`: rows time, speed, accel, gap of car
    following, then, with `every`, of constant acceleration and constant speed), or None."""
    kernel = lead_native.prediction_kernel()
    pending = estimate.pending_commands_mps2
    if kernel is None or len(pending) > lead_native.MAX_PENDING:
        return None
    if math.isfinite(estimate.time_headway_s):  # the UKF's estimated tau_h (an extension)
        params = dataclasses.replace(params, time_headway_s=estimate.time_headway_s)
    h = config.dt_s / config.substeps
    v, a, d, v_rel, a_ff = estimate.state[:5].tolist()
    afd, afv = estimate.state[7:9].tolist()
    scalars = (
        h, config.command_period_s, math.exp(-h / config.response_lag_s),
        config.accel_min_mps2, config.accel_max_mps2, config.response_lag_s,
        config.jerk_max_mps3 * h, v, a, d, max(v + v_rel, 0.0), a_ff, afd, afv,
        estimate.time_s, config.dt_s, v_rel, float(estimate.has_front_of_front),
    )  # fmt: skip
    delay_sub = max(int(round(config.reaction_delay_s / h)), 1)
    steps = config.steps
    ints = (steps * config.substeps, config.substeps, delay_sub, len(pending), steps + 1)
    return kernel.run(params, scalars, ints, pending, every=every)


def _prediction(method: str, rows: np.ndarray) -> LeadPrediction:
    return LeadPrediction(
        method=method, time_s=rows[0], speed_mps=rows[1], accel_mps2=rows[2], gap_m=rows[3]
    )


def predict_car_following(
    estimate: LeadEstimate, *, params: CarFollowingParams, config: PredictionConfig
) -> LeadPrediction:
    """Steps A-D of sec. 4.4 (eq. 4.49), propagated at `dt_s / substeps`: the substep loop
    compiled (`estimation.lead_native`) when available, else `predict_car_following_reference`."""
    if not estimate.has_front_of_front:
        return predict_constant_acceleration(estimate, config=config, method="car_following")
    out = _compiled(estimate, params, config, every=False)
    if out is None:
        return predict_car_following_reference(estimate, params=params, config=config)
    return _prediction("car_following", out)


def predict_car_following_reference(
    estimate: LeadEstimate, *, params: CarFollowingParams, config: PredictionConfig
) -> LeadPrediction:
    """`predict_car_following` in plain Python (the reference the compiled loop follows)."""
    if not estimate.has_front_of_front:
        return predict_constant_acceleration(estimate, config=config, method="car_following")
    if math.isfinite(estimate.time_headway_s):  # the UKF's estimated tau_h (an extension)
        params = dataclasses.replace(params, time_headway_s=estimate.time_headway_s)
    h = config.dt_s / config.substeps
    m = config.steps * config.substeps
    pending = np.asarray(estimate.pending_commands_mps2, dtype=float).tolist()
    pending_span_s = (len(pending) - 1) * config.command_period_s
    delay_sub = max(int(round(config.reaction_delay_s / h)), 1)
    decay = math.exp(-h / config.response_lag_s)
    afd, afv = estimate.af_dis, estimate.af_vel
    v, a, d = estimate.speed_mps, estimate.accel_mps2, estimate.gap_m
    v_ff = max(v + estimate.relative_speed_mps, 0.0)
    a_ff = estimate.lead_accel_mps2
    stim: list[tuple[float, float, float]] = []  # (v_f, gap, v_ff) at each substep start

    pending_t = [config.command_period_s * k for k in range(len(pending))]
    commands: list[float] = []

    def command(i: int) -> float:
        """Eq. 4.21 acting at substep boundary i: pipeline commands, then delayed stimuli."""
        while len(commands) <= i:
            j = len(commands)
            if j * h <= pending_span_s + 1e-9:
                commands.append(interp_scalar(j * h, pending_t, pending))
            else:
                sv, sd, svff = stim[min(max(j - delay_sub, 0), len(stim) - 1)]
                commands.append(
                    desired_acceleration_scalar(
                        params, speed_mps=sv, gap_m=sd, relative_speed_mps=svff - sv,
                        lead_accel_mps2=a_ff, af_dis=afd, af_vel=afv,
                    )
                )  # fmt: skip
        return commands[i]

    speeds, accels, gaps = [v], [a], [d]
    lo, hi = config.accel_min_mps2, config.accel_max_mps2
    tau_x, jump = config.response_lag_s, config.jerk_max_mps3 * h
    u1 = math.nan
    for i in range(m):
        stim.append((v, d, v_ff))
        # the command at the end of substep i starts substep i + 1
        u0 = min(max(command(i), lo), hi) if i == 0 else u1
        u1 = min(max(command(i + 1), lo), hi)
        r = (u1 - u0) / h  # exact lag response to the command ramp (first-order hold)
        lagged = u1 - r * tau_x + (a - u0 + r * tau_x) * decay
        a_new = min(max(lagged, a - jump), a + jump)
        v_new = max(v + 0.5 * h * (a + a_new), 0.0)
        if v_new <= 0.0:
            a_new = max(a_new, 0.0)
        v_ff_new = max(v_ff + h * a_ff, 0.0)
        d += 0.5 * h * ((v_ff - v) + (v_ff_new - v_new))
        v, a, v_ff = v_new, a_new, v_ff_new
        if (i + 1) % config.substeps == 0:
            speeds.append(v)
            accels.append(a)
            gaps.append(d)
    return LeadPrediction(
        method="car_following",
        time_s=_grid(estimate, config),
        speed_mps=np.array(speeds),
        accel_mps2=np.array(accels),
        gap_m=np.array(gaps),
    )


def predict_all(
    estimate: LeadEstimate, *, params: CarFollowingParams, config: PredictionConfig
) -> dict[str, LeadPrediction]:
    """The car-following prediction and both baselines, keyed by method name (in one compiled
    call when available; the same numbers as the three functions)."""
    out = _compiled(estimate, params, config, every=True)
    if out is not None:
        names = ("car_following", "constant_acceleration", "constant_speed")
        return {name: _prediction(name, out[4 * q : 4 * q + 4]) for q, name in enumerate(names)}
    return {
        "car_following": predict_car_following(estimate, params=params, config=config),
        "constant_acceleration": predict_constant_acceleration(estimate, config=config),
        "constant_speed": predict_constant_speed(estimate, config=config),
    }
