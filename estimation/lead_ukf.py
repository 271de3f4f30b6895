"""Nine-state UKF for the front vehicle and its driver's aggressivity factors (eq. 4.22-4.48).

State (eq. 4.22), indices 0..8:
    v_f, a_f, d_rel_f, v_rel_f, a_ff, a_des_f, j_ff, AF_dis, AF_vel
Measurements (eq. 4.32-4.36) from the radar and the ego speed: v_f = v_e + rr_f, a_f,
d_rel_f = r_ff - r_f - l_f (l_f, the front car's length, is assumed), v_rel_f = rr_ff - rr_f, a_ff.

Consistent discrete model at tau_s = 0.2 s (docs/car-following.md; corrections to the print):
  * eq. 4.41 integrates a_ff with x8 (AF_dis); it is x7 (j_ff): a_ff+ = a_ff + tau_s j_ff.
  * eq. 4.24/4.38 use tau_x and tau_v for one response lag; it is discretised exactly for a
    command ramping linearly over the step (first-order hold), not by Euler: tau_s / tau_x is
    not small, and a zero-order hold acts as an extra half-step delay that biased the AF
    estimates by ~15 % in tests.
  * a_des_f (x6) is algebraic in the other states through eq. 4.21; it is recomputed from the
    propagated state ("option A") instead of integrated, so it cannot drift.
  * The driver's reaction delay (Step D) is also in the filter: the command ramps from eq. 4.21
    on the stimulus (v_f, d, v_rel, a_ff) of step k - n_d to that of k - n_d + 1, with the
    current AF sigma points. The delayed stimuli are appended to the state (4 n_d extra
    entries, shifted each step), so they are smoothed by later measurements and their
    uncertainty enters the AF estimates; using posterior means as inputs instead biased the
    AFs by 6-8 % (errors in variables). n_d = 0 gives the thesis's undelayed model.
The measurement is linear in the state, so the UKF update is the exact Kalman update; the
unscented transform is used for the nonlinear prediction. AFs are clipped to a band and reset
to 1 when the front track id changes; without a vehicle ahead of the front one, a_f is a random
walk and the AFs are frozen (Step B is skipped).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.estimation import lead_native
from mjdrive.estimation.car_following import (
    CarFollowingParams,
    desired_acceleration,
    desired_acceleration_scalar,
)
from mjdrive.estimation.lead_ukf_config import N_STATES, STIM, LeadEstimate, LeadUkfConfig
from mjdrive.estimation.ukf_linalg import dpotrf
from mjdrive.vehicle.bus import RadarSample

STIM_IDX = [0, 2, 3, 4]  # the delayed-stimulus block's states

@dataclass
class LeadUkf:
    """Front-vehicle UKF; call `step` with every radar sample (it acts every `dt_s`)."""

    params: CarFollowingParams = field(default_factory=CarFollowingParams)
    config: LeadUkfConfig = field(default_factory=LeadUkfConfig)

    def __post_init__(self) -> None:
        cfg = self.config
        self.nc = nc = cfg.core_states
        self.n = n = nc + STIM * cfg.delay_steps
        q_core, p_core = list(cfg.process_std), list(cfg.initial_std)
        if cfg.estimate_time_headway:
            q_core.append(cfg.time_headway_process_std)
            p_core.append(cfg.time_headway_initial_std)
        self.Q = np.diag(np.concatenate([np.square(q_core), np.full(n - nc, 1e-12)]))
        self.R = np.diag(np.square(cfg.measurement_std))
        self.P0 = self._augment_cov(np.diag(np.square(p_core)))
        lam = cfg.sigma_alpha**2 * n - n
        self._spread = np.sqrt(n + lam)
        self.Wm = np.full(2 * n + 1, 0.5 / (n + lam))
        self.Wc = self.Wm.copy()
        self.Wm[0] = lam / (n + lam)
        self.Wc[0] = self.Wm[0] + 1.0 - cfg.sigma_alpha**2 + cfg.sigma_beta
        self._eye = np.eye(n)
        lib = lead_native.library()  # the compiled process model, else propagate_reference
        self._propagator = (
            None
            if lib is None
            else lead_native.Propagator(lib, params=self.params, config=cfg, n=n, nc=nc)
        )
        self.reset()

    def reset(self) -> None:
        self.x: np.ndarray | None = None
        self.P = self.P0.copy()
        self.estimate: LeadEstimate | None = None
        self._front_id: int | None = None
        self._ff_id: int | None = None
        self._last_step_s = -np.inf
        self._front_seen_s = -np.inf
        self._ff_seen_s = -np.inf
        self._ff_active = False

    def _augment_cov(self, P9: np.ndarray) -> np.ndarray:
        """Covariance of the augmented state when every delayed stimulus equals the current."""
        T = np.zeros((self.n, self.nc))
        T[: self.nc] = np.eye(self.nc)
        for j in range(self.config.delay_steps):
            T[self.nc + STIM * j + np.arange(STIM), STIM_IDX] = 1.0
        return T @ P9 @ T.T + 1e-9 * np.eye(self.n)

    def _stim(self, X: np.ndarray | list[float], lag: int) -> list:
        """Stimulus columns (v_f, d, v_rel, a_ff) of steps k-lag in the augmented state (rows
        of sigma points, or one state as a list of floats)."""
        base = self.nc + STIM * (lag - 1)
        if isinstance(X, list):
            return [X[i] for i in STIM_IDX] if lag == 0 else X[base : base + STIM]
        if lag == 0:
            return [X[..., i] for i in STIM_IDX]
        return [X[..., base + i] for i in range(STIM)]

    # -- model ---------------------------------------------------------------------------------
    def _a_des(self, v, d, vr, aff, afd, afv, tau=None) -> np.ndarray:
        """Eq. 4.21; with an estimated tau_h the gap is shifted so that d_e = d - d0 - tau v."""
        if tau is not None:
            d = d + (self.params.time_headway_s - tau) * v
        return desired_acceleration(
            self.params, speed_mps=v, gap_m=d, relative_speed_mps=vr, lead_accel_mps2=aff,
            af_dis=afd, af_vel=afv,
        )  # fmt: skip

    def _a_des_scalar(self, v, d, vr, aff, afd, afv, tau=None) -> float:
        """`_a_des` for Python floats (`desired_acceleration_scalar`)."""
        if tau is not None:
            d = d + (self.params.time_headway_s - tau) * v
        return desired_acceleration_scalar(
            self.params, speed_mps=v, gap_m=d, relative_speed_mps=vr, lead_accel_mps2=aff,
            af_dis=afd, af_vel=afv,
        )  # fmt: skip

    def _lag_step(self, v, a, u0, u1):
        """Exact response of the lag tau_x a' = u - a to a command ramping u0 -> u1 (FOH)."""
        Ts, tau = self.config.dt_s, self.config.response_lag_s
        e = np.exp(-Ts / tau)
        r = (u1 - u0) / Ts
        c = a - u0 + r * tau
        a_n = u1 - r * tau + c * e
        v_n = v + u0 * Ts + 0.5 * r * Ts**2 - r * tau * Ts + c * tau * (1.0 - e)
        return np.maximum(v_n, 0.0), a_n

    def propagate(self, X: np.ndarray, *, with_ff: bool) -> np.ndarray:
        """Process model on rows of X (augmented sigma points), one step of `dt_s`: compiled
        (`estimation.lead_native`) when available, else `propagate_reference`."""
        if self._propagator is not None:
            return self._propagator(X, with_ff=with_ff)
        return self.propagate_reference(X, with_ff=with_ff)

    def propagate_reference(self, X: np.ndarray, *, with_ff: bool) -> np.ndarray:
        """The process model in numpy. The command ramps linearly over the step between the
        delayed stimuli of steps k-n_d and k-n_d+1 (first-order hold; with n_d = 0 the end
        value comes from a ZOH predictor pass)."""
        cfg, Ts, nd = self.config, self.config.dt_s, self.config.delay_steps
        v, a, d, vr, aff, _, j, afd, afv = X[:, :N_STATES].T
        tau = X[:, N_STATES] if cfg.estimate_time_headway else None
        lo, hi = cfg.accel_min_mps2, cfg.accel_max_mps2
        if not with_ff:
            v_n, a_n = self._lag_step(v, a, a, a)
        elif cfg.delay_steps == 0:
            u0 = np.clip(self._a_des(v, d, vr, aff, afd, afv, tau), lo, hi)
            v1, _ = self._lag_step(v, a, u0, u0)
            vr1 = np.maximum(v + vr + Ts * aff, 0.0) - v1
            u1 = self._a_des(v1, d + 0.5 * Ts * (vr + vr1), vr1, aff + Ts * j, afd, afv, tau)
            v_n, a_n = self._lag_step(v, a, u0, np.clip(u1, lo, hi))
        else:  # eq. 4.21 on the stimuli of k-n_d and k-n_d+1 in one call (elementwise)
            pairs = zip(self._stim(X, nd), self._stim(X, nd - 1), strict=True)
            stim = [np.concatenate(pair) for pair in pairs]
            two = (afd, afd), (afv, afv), (tau, tau)
            af_tau = [None if pair[0] is None else np.concatenate(pair) for pair in two]
            u = np.clip(self._a_des(*stim, *af_tau), lo, hi)
            u0, u1 = u[: len(v)], u[len(v) :]
            v_n, a_n = self._lag_step(v, a, u0, u1)
        a_n = np.where(v_n <= 0.0, np.maximum(a_n, 0.0), a_n)
        Xn = X.copy()
        if nd:  # shift the delayed stimuli: k-1 <- k, k-j <- k-j+1
            Xn[:, self.nc + STIM :] = X[:, self.nc : self.n - STIM]
            Xn[:, self.nc : self.nc + STIM] = X[:, STIM_IDX]
        Xn[:, 0], Xn[:, 1] = v_n, a_n
        if with_ff:
            v_ff = np.maximum(v + vr + Ts * aff + 0.5 * Ts**2 * j, 0.0)
            vr_n = v_ff - v_n
            Xn[:, 2] = d + 0.5 * Ts * (vr + vr_n)
            Xn[:, 3] = vr_n
            Xn[:, 4] = aff + Ts * j  # eq. 4.41 corrected: x7, not x8
            Xn[:, 5] = self._a_des(v_n, Xn[:, 2], vr_n, Xn[:, 4], afd, afv, tau)
        return Xn

    # -- filter --------------------------------------------------------------------------------
    def _predict(self, *, with_ff: bool) -> None:
        L, info = dpotrf(self.P, lower=1, clean=1)  # LAPACK directly: numpy's wrapper costs more
        if info != 0:
            raise np.linalg.LinAlgError(f"lead UKF covariance not positive definite (info {info})")
        S = L.T * self._spread  # rows: the sigma offsets
        n, x = self.n, self.x
        X = np.empty((2 * n + 1, n))
        X[0] = x
        np.add(x, S, out=X[1 : n + 1])
        np.subtract(x, S, out=X[n + 1 :])
        Y = self.propagate(X, with_ff=with_ff)
        self.x = self.Wm.dot(Y)
        dY = Y - self.x
        self.P = (dY.T * self.Wc).dot(dY) + self.Q

    def _update(self, z: np.ndarray, k: int, *, frozen: slice | None = None) -> None:
        """Kalman update on the measured states 0..k-1 (linear measurement). States in `frozen`
        get no gain (a Schmidt "consider" update, Joseph form keeps P consistent)."""
        R = self.R[:k, :k]
        Pz = self.P[:k, :k] + R
        K = np.linalg.solve(Pz, self.P[:k]).T  # (scipy's dgesv differs from it by ~1e-13)
        if frozen is not None:
            K[frozen] = 0.0
        self.x = self.x + K.dot(z - self.x[:k])
        IKH = self._eye.copy()
        IKH[:, :k] -= K
        P = IKH.dot(self.P).dot(IKH.T) + K.dot(R).dot(K.T)
        P += P.T
        P *= 0.5
        self.P = P

    def _init(self, z: np.ndarray, with_ff: bool) -> None:
        x = np.zeros(self.n)
        x[[0, 1]] = z[[0, 1]]
        x[7:9] = 1.0
        if self.config.estimate_time_headway:
            x[N_STATES] = self.params.time_headway_s
        if with_ff:
            x[2:5] = z[2:5]
        for j in range(self.config.delay_steps):  # no history yet: delayed stimuli = current
            x[self.nc + STIM * j : self.nc + STIM * (j + 1)] = x[STIM_IDX]
        self.x, self.P = x, self.P0.copy()

    def _init_ff(self, z: np.ndarray) -> None:
        """A new vehicle ahead of the front one: restart d, v_rel, a_ff (now and delayed)."""
        for offset, i in ((1, 2), (2, 3), (3, 4)):
            group = [i] + [self.nc + STIM * j + offset for j in range(self.config.delay_steps)]
            self.x[group] = z[i]
            self.P[group, :] = 0.0
            self.P[:, group] = 0.0
            self.P[np.ix_(group, group)] = self.P0[i, i]
            self.P[group, group] += 1e-9
        self.x[6] = 0.0
        self.P[6, :] = self.P[:, 6] = 0.0
        self.P[6, 6] = self.P0[6, 6]

    def _pending_reference(self, x: np.ndarray, *, tau: float | None) -> np.ndarray:
        """x5 = eq. 4.21 on the posterior, and the pending commands (Python floats)."""
        xs = x.tolist()  # Python floats: eq. 4.21 on scalars without numpy's per-call cost
        x[5] = self._a_des_scalar(xs[0], xs[2], xs[3], xs[4], xs[7], xs[8], tau)
        return np.array(
            [
                self._a_des_scalar(*self._stim(xs, lag), xs[7], xs[8], tau)
                for lag in range(self.config.delay_steps, -1, -1)
            ]
        )

    def step(self, radar: RadarSample, *, ego_speed_mps: float) -> LeadEstimate | None:
        """Process one radar sample; returns the current estimate (None: no front vehicle)."""
        cfg, t = self.config, radar.time_s
        if t - self._last_step_s < cfg.dt_s - 1e-6:
            return self.estimate
        self._last_step_s = t
        f, ff = radar.front, radar.front_of_front
        if f is not None:
            self._front_seen_s = t
        if ff is not None:
            self._ff_seen_s = t
        if t - self._front_seen_s > cfg.lost_timeout_s:
            self.x, self.estimate, self._front_id = None, None, None
            return None
        with_ff = t - self._ff_seen_s <= cfg.lost_timeout_s
        reinit = False
        z = None
        if f is not None:
            z = np.full(5, np.nan)
            z[0], z[1] = ego_speed_mps + f.range_rate_mps, f.acceleration_mps2
            if ff is not None:
                z[2] = ff.range_m - f.range_m - cfg.front_length_m
                z[3], z[4] = ff.range_rate_mps - f.range_rate_mps, ff.acceleration_mps2
        if self.x is None or (f is not None and f.track_id != self._front_id):
            if f is None:
                return None
            self._init(z, ff is not None)
            self._front_id, self._ff_id, reinit = f.track_id, (ff.track_id if ff else None), True
        else:
            # A new vehicle ahead of the front one is (re)initialised from a measurement of
            # both; while the front track drops out, its gap cannot be formed: wait.
            new_ff = ff is not None and (ff.track_id != self._ff_id or not self._ff_active)
            if new_ff and z is not None:
                self._init_ff(z)
                self._ff_id = ff.track_id
                with_ff = True
            elif new_ff:
                with_ff = self._ff_active  # keep the old ff states (or none) until then
            self._predict(with_ff=with_ff)
            if z is not None:
                k = 5 if ff is not None else 2
                self._update(z[:k], k, frozen=None if with_ff else slice(2, self.n))
        self._ff_active = with_ff
        x = self.x
        lo, hi = cfg.af_bounds
        x[7], x[8] = min(max(x[7], lo), hi), min(max(x[8], lo), hi)  # np.clip on two floats
        tau = None
        if cfg.estimate_time_headway:
            lo, hi = cfg.time_headway_bounds
            x[N_STATES] = tau = float(min(max(x[N_STATES], lo), hi))
        x[0] = max(x[0], 0.0)
        if not with_ff:  # a_f is a random walk: no command model
            x[5] = x[1]
            pending = np.full(cfg.delay_steps + 1, x[1])
        elif self._propagator is not None:  # compiled eq. 4.21, the same numbers
            pending = self._propagator.commands(x)
            x[5] = pending[-1]  # the stimulus of step k: eq. 4.21 on the posterior
        else:
            pending = self._pending_reference(x, tau=tau)
        self.estimate = LeadEstimate(
            time_s=t, front_track_id=self._front_id, has_front_of_front=with_ff,
            state=x[:N_STATES].copy(), covariance=self.P[:N_STATES, :N_STATES].copy(),
            pending_commands_mps2=pending,
            reinitialised=reinit, time_headway_s=float("nan") if tau is None else tau,
        )  # fmt: skip
        return self.estimate
