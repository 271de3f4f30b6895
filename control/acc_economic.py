"""Economic NMPC for the ACC (issue 19): fuel plus comfort, the gap held in a corridor.

Same model as the thesis NMPC (`control.acc_nmpc`, eq. 5.26-5.36, exact ZOH), but the cost is
economic instead of per-step quadratic tracking, over 6 s instead of 2 s:

    J = sum_k Ts [ w_f m_f(v_k, a_k; g) + w_a a_k^2 + w_j j_k^2 + w_in e_k^2
                   + w_c (s_lo,k^2 + s_hi,k^2) + w_cl (s_lo,k + s_hi,k) ]
        + w_T [e_N, v_rel,N] P [e_N, v_rel,N]' + w_f kappa (v_f,N - v_N) + W (s_safe + s_safe^2)
    e_k = d_k - d_des(v_k)                                                     (eq. 5.25)
    -tau_lo v_k - s_lo,k <= e_k <= tau_hi v_k + s_hi,k         soft corridor around tau_h
    d_k + s_safe >= eta_min d_des(v_k)                         safety floor (eq. 5.43), exact
                                                               penalty W: hard when feasible
    a_min <= u_k <= min(a_max, full-load accel),  j_min <= j_k <= j_max (eq. 5.38-5.41)

m_f is the plant-consistent fuel model (`control.fuel_model_plant`: cut-off on overrun, idle,
converter, the gear engaged); P the LQ Riccati cost-to-go (`control.acc_lq`); kappa = dm_f/da
at (v_0, 0) prices the speed lacking against the front vehicle's predicted end speed (eq. 5.8).

Solver: real-time iteration. The dynamics are linear, so the states are x = x_free + G u with
G built once; m_f is expanded to second order (Hessian projected onto the PSD cone) about the
previous plan shifted by one step; that QP (`control.acc_rti`, qpOASES, built once) is solved once
per step, warm-started, and the plan's cost is then evaluated on the nonlinear model (it is what
the gear enumeration of sec. 5.3.3 compares). The interface is `AccNmpc`'s, so the fallback
chain (`control.acc_follower`) and the gear selection (`control.gear_selection`) work unchanged.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjdrive.control.acc_config import GapPolicy, Limits, LqConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_lq import lq_gains
from mjdrive.control.acc_nmpc import FollowState, NmpcPlan, WarmStart, simulate_plan
from mjdrive.control.acc_rti import QpResult, RtiQp
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.models.engine_map import EngineMap


def extend_lead_accel(
    lead_accel_mps2: np.ndarray, *, covered: int, lead_speed_mps: float, config: EconomicConfig
) -> np.ndarray:
    """a_f over the horizon: the prediction's first `covered` steps, then its last value
    decaying to zero (time constant `lead_accel_decay_s`); never below standstill."""
    ts, n = config.sample_time_s, config.horizon
    seq = np.asarray(lead_accel_mps2, dtype=float)[:n].copy()
    covered = int(np.clip(covered, 1, n))
    if covered < n:
        tail = np.arange(1, n - covered + 1) * ts
        decay = np.exp(-tail / config.lead_accel_decay_s) if config.lead_accel_decay_s > 0 else 0
        seq[covered:] = seq[covered - 1] * decay
    v = lead_speed_mps + ts * np.concatenate([[0.0], np.cumsum(seq[:-1])])
    return np.where((v <= 0.0) & (seq < 0.0), 0.0, seq)


class EconomicNmpc:
    """The economic NMPC; `solve` has the signature of `AccNmpc.solve`."""

    def __init__(
        self,
        *,
        config: EconomicConfig,
        gap: GapPolicy,
        limits: Limits,
        fuel_model: PlantFuelModel,
        engine_map: EngineMap,
        lq: LqConfig | None = None,
    ) -> None:
        self.config, self.gap, self.limits, self.fuel_model = config, gap, limits, fuel_model
        self.engine_map = engine_map
        n, ts = config.horizon, config.sample_time_s
        self._fuel = fuel_model.casadi_rate()
        self._fuel_n = self._fuel.map(n)
        self._rate_n = fuel_model.casadi_rate(derivatives=False).map(n)
        # condensed prediction: quantities at k = 1..N are free(x0, a_f) + G u
        self._free_x = self._response(np.eye(4), None)  # (4 states, 4 x0 components) per k
        self._free_f = self._response(None, np.eye(n))
        self._g = self._response(None, None)
        gv, ga, gd, gr = self._g
        diff = (np.eye(n) - np.eye(n, k=-1)) / ts
        gj = diff @ ga
        tau, frac = gap.time_gap_s, gap.min_gap_fraction
        ge = gd - tau * gv
        self._gj, self._ge = gj, ge
        gm = gd - frac * tau * gv
        glo = ge + config.corridor_below_s * gv
        ghi = ge - config.corridor_above_s * gv
        nz = 3 * n + 2  # u, s_safe, s_jerk, s_lo, s_hi
        self._n_z = nz
        i_n, zc, z_n = np.eye(n), np.zeros((n, 1)), np.zeros((n, n))
        rows = [
            np.hstack([gj, zc, np.ones((n, 1)), z_n, z_n]),  # j + s_j >= j_min
            np.hstack([gj, zc, -np.ones((n, 1)), z_n, z_n]),  # j - s_j <= j_max
            np.hstack([gm, np.ones((n, 1)), zc, z_n, z_n]),  # safety floor
            np.hstack([glo, zc, zc, i_n, z_n]),  # corridor below
            np.hstack([ghi, zc, zc, z_n, -i_n]),  # corridor above
        ]
        self._qp = RtiQp(a=np.vstack(rows), n_dense=n, solver=config.qp_solver,
                         eps=config.qp_eps, max_iter=config.qp_max_iter)  # fmt: skip
        cfg = config
        lq = lq or LqConfig()  # the terminal cost-to-go is the LQ baseline's, same weights
        p_lq = lq_gains(
            weight_gap=lq.weight_gap,
            weight_rel_speed=lq.weight_rel_speed,
            weight_input=lq.weight_input,
            gap=gap,
            sample_time_s=ts,
        ).cost_to_go
        self._p_term = cfg.terminal_weight * np.asarray(p_lq)
        hess = 2.0 * ts * (cfg.weight_accel * ga.T @ ga + cfg.weight_jerk * gj.T @ gj)
        hess += 2.0 * ts * cfg.weight_gap_inner * ge.T @ ge
        gt = np.vstack([ge[-1], gr[-1]])
        hess += 2.0 * gt.T @ self._p_term @ gt
        self._hess_fixed = hess
        self._slack_diag = np.concatenate(
            [[2.0 * cfg.safety_slack_weight] * 2, np.full(2 * n, 2.0 * ts * cfg.weight_corridor)]
        )
        self._slack_lin = np.concatenate(
            [[cfg.safety_slack_weight] * 2, np.full(2 * n, ts * cfg.weight_corridor_linear)]
        )

    @property
    def qp_builds(self) -> int:
        """How many times the QP solver was set up (once, at construction)."""
        return self._qp.builds

    def _response(self, x0_basis, lead_basis) -> np.ndarray:
        """Columns of the linear map to (v, a, d, v_rel) at k = 1..N: shape (4, N, columns)."""
        cfg, n = self.config, self.config.horizon
        cols = []
        width = 4 if x0_basis is not None else n
        for c in range(width):
            x0 = x0_basis[c] if x0_basis is not None else np.zeros(4)
            u = np.zeros(n) if x0_basis is not None or lead_basis is not None else np.eye(n)[c]
            af = lead_basis[c] if lead_basis is not None else np.zeros(n)
            v, a, _, d, vr = simulate_plan(cfg, FollowState(*x0), u, af)
            cols.append(np.stack([v[1:], a[1:], d[1:], vr[1:]]))
        return np.stack(cols, axis=-1)

    def _states(self, state: FollowState, inputs, lead) -> tuple[np.ndarray, ...]:
        """(v, a, j, d, v_rel) at k = 0..N from the condensed model (as `simulate_plan`)."""
        x = self._free(state, lead) + self._g @ np.asarray(inputs, dtype=float)
        x0 = (state.speed_mps, state.accel_mps2, state.gap_m, state.rel_speed_mps)
        v, a, d, vr = (np.concatenate([[x0[i]], x[i]]) for i in range(4))
        return v, a, np.concatenate([[0.0], np.diff(a) / self.config.sample_time_s]), d, vr

    def _free(self, state: FollowState, lead: np.ndarray) -> np.ndarray:
        x0 = np.array([state.speed_mps, state.accel_mps2, state.gap_m, state.rel_speed_mps])
        return self._free_x @ x0 + self._free_f @ lead  # (4, N)

    def _gear_terms(self, gear: int, speeds: np.ndarray):
        ratio, eta, m_eff = self.fuel_model.driveline.gear_terms(gear)
        locked = (speeds >= self.fuel_model.driveline.lockup_speed_mps).astype(float)
        n = speeds.size
        return np.full(n, ratio), np.full(n, eta), np.full(n, m_eff), locked

    def _accel_cap(self, speed: float, gear: int) -> float:
        """Full-load acceleration at the current speed in this gear (held over the horizon)."""
        d = self.fuel_model.driveline
        ratio, eta, m_eff = d.gear_terms(gear)
        w = max(ratio * speed, d.idle_speed_radps)
        torque = float(np.asarray(self.engine_map.max_torque_nm(np.array([w])))[0])
        road = d.drag_factor_kgpm * speed * speed + d.rolling_resistance_n
        cap = (torque * ratio * eta - road) / m_eff
        return float(np.clip(cap, 0.2, self.limits.accel_max_mps2))

    def solve(
        self,
        *,
        state: FollowState,
        lead_accel_mps2: np.ndarray,
        set_speed_mps: float,
        gear: int,
        warm_start: WarmStart | None = None,
    ) -> NmpcPlan:
        """One real-time iteration (or `sqp_iterations`) for a gear held over the horizon."""
        del set_speed_mps  # the free-cruise branch of Fig. 5.1 enforces it (min selection)
        cfg, n, lim = self.config, self.config.horizon, self.limits
        lead = np.asarray(lead_accel_mps2, dtype=float)
        if lead.shape != (n,) or not np.all(np.isfinite(lead)):
            raise ValueError(f"lead_accel_mps2 must be {n} finite values, got {lead!r}")
        a0 = float(np.clip(state.accel_mps2, lim.accel_min_mps2, lim.accel_max_mps2))
        state = FollowState(state.speed_mps, a0, state.gap_m, state.rel_speed_mps)
        start, start_cpu = time.perf_counter(), time.thread_time()
        u_ref = np.full(n, a0) if warm_start is None else warm_start.z[:n].copy()
        warm = None
        if warm_start is not None:
            warm = QpResult(warm_start.z, warm_start.lam_g, warm_start.lam_x, "warm", 0, True)
        status, ok, iters, res = "not solved", False, 0, None
        try:
            free = self._free(state, lead)
            kappa = self._kappa(state.speed_mps, gear)
            for _ in range(cfg.sqp_iterations):
                h, g, lba, uba, lbx, ubx = self._qp_data(state, free, u_ref, gear, kappa)
                res = self._qp.solve(h=h, g=g, lba=lba, uba=uba, lbx=lbx, ubx=ubx, warm=warm)
                status, ok, iters = res.status, res.ok, iters + res.iterations
                if not ok:
                    break
                u_ref, warm = res.x[:n].copy(), res
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            status, ok = f"error: {exc}", False
        cpu = time.thread_time() - start_cpu
        if cpu > cfg.max_solve_time_s:  # compute time, not wall time (EconomicConfig)
            status, ok = f"late ({cpu * 1e3:.1f} ms CPU): {status}", False
        inputs = u_ref if ok else np.full(n, a0)
        if not np.all(np.isfinite(inputs)):
            status, ok, inputs = f"non-finite: {status}", False, np.full(n, a0)
        cost = self.plan_cost(state, inputs, lead, gear, kappa) if ok else float("inf")
        elapsed = time.perf_counter() - start
        plan = self._plan(state, inputs, lead, cost, status, ok, elapsed, iters)
        shifted = None
        if ok and res is not None:  # the next step's guess: inputs shifted by one step
            z = res.x.copy()
            z[:n] = np.append(z[1:n], z[n - 1])
            shifted = WarmStart(z=z, lam_x=res.lam_x.copy(), lam_g=res.lam_a.copy())
        return _with(plan, warm_start=shifted, solve_cpu_s=cpu)

    def _qp_data(self, state, free, u_ref, gear, kappa):
        """Hessian, gradient and bounds of the QP about the plan u_ref."""
        cfg, n, ts, lim = self.config, self.config.horizon, self.config.sample_time_s, self.limits
        gv, ga, _, _ = self._g
        fv, fa, fd, fr = free
        v_ref, a_ref = fv + gv @ u_ref, fa + ga @ u_ref
        _, grad, hess = _rows(self._fuel_n, v_ref, a_ref, *self._gear_terms(gear, v_ref))
        h = _psd_2x2(hess[0], hess[1], hess[2])
        wf = cfg.weight_fuel * ts
        hf = wf * (gv.T @ (h[0][:, None] * gv) + gv.T @ (h[1][:, None] * ga)
                   + ga.T @ (h[1][:, None] * gv) + ga.T @ (h[2][:, None] * ga))  # fmt: skip
        qf = wf * (gv.T @ grad[0] + ga.T @ grad[1]) - hf @ u_ref
        hf += 2.0 * cfg.weight_prox * np.eye(n)  # damping about the linearisation point
        qf -= 2.0 * cfg.weight_prox * u_ref
        fj = self._gj_free(fa, state.accel_mps2)
        fe = fd - self.gap.desired_gap_m(fv)
        gt = np.vstack([self._ge[-1], self._g[3][-1]])
        ft = np.array([fe[-1], fr[-1]])
        q_u = qf + 2.0 * ts * (cfg.weight_accel * ga.T @ fa + cfg.weight_jerk * self._gj.T @ fj)
        q_u += 2.0 * ts * cfg.weight_gap_inner * self._ge.T @ fe + 2.0 * gt.T @ self._p_term @ ft
        if cfg.terminal_fuel_credit:
            q_u -= cfg.weight_fuel * kappa * gv[-1]
        h = np.zeros((self._n_z, self._n_z))
        h[:n, :n] = self._hess_fixed + hf
        h[np.arange(n, self._n_z), np.arange(n, self._n_z)] = self._slack_diag
        g = np.concatenate([q_u, self._slack_lin])
        inf = np.full(n, np.inf)
        fm = fd - self.gap.min_gap_m(fv)
        flo = fe + cfg.corridor_below_s * fv
        fhi = fe - cfg.corridor_above_s * fv
        lba = np.concatenate([lim.jerk_min_mps3 - fj, -inf, -fm, -flo, -inf])
        uba = np.concatenate([inf, lim.jerk_max_mps3 - fj, inf, inf, -fhi])
        cap = self._accel_cap(state.speed_mps, gear)
        lbx = np.concatenate([np.full(n, lim.accel_min_mps2), np.zeros(2 * n + 2)])
        ubx = np.concatenate([np.full(n, cap), np.full(2 * n + 2, np.inf)])
        return h, g, lba, uba, lbx, ubx

    def _gj_free(self, free_a: np.ndarray, a0: float) -> np.ndarray:
        ts = self.config.sample_time_s
        return (free_a - np.concatenate([[a0], free_a[:-1]])) / ts

    def _kappa(self, speed_mps: float, gear: int) -> float:
        """dm_f/da at (v_0, 0), g/s per m/s^2: the marginal fuel of regaining speed."""
        speeds = np.array([max(speed_mps, 1.0)])
        _, grad, _ = _rows(self._fuel, speeds, [0.0], *self._gear_terms(gear, speeds))
        return max(float(grad[1, 0]), 0.0)

    def plan_cost(self, state: FollowState, inputs, lead, gear: int, kappa: float) -> float:
        """The nonlinear cost J of a plan (what the gear candidates compare); kappa as
        `_kappa`."""
        cfg, ts = self.config, self.config.sample_time_s
        v, a, j, d, vr = (x[1:] for x in self._states(state, inputs, lead))
        rate = _rows(self._rate_n, v, a, *self._gear_terms(gear, v))[0].ravel()
        e = d - self.gap.desired_gap_m(v)
        s_lo = np.maximum(-cfg.corridor_below_s * v - e, 0.0)
        s_hi = np.maximum(e - cfg.corridor_above_s * v, 0.0)
        s_safe = float(np.max(np.maximum(self.gap.min_gap_m(v) - d, 0.0)))
        term = np.array([e[-1], vr[-1]])
        cost = ts * np.sum(cfg.weight_fuel * rate + cfg.weight_accel * a**2
                           + cfg.weight_jerk * j**2 + cfg.weight_gap_inner * e**2
                           + cfg.weight_corridor * (s_lo**2 + s_hi**2)
                           + cfg.weight_corridor_linear * (s_lo + s_hi))  # fmt: skip
        cost += float(term @ self._p_term @ term)
        cost += cfg.safety_slack_weight * (s_safe + s_safe**2)
        if cfg.terminal_fuel_credit:
            v_lead_end = state.speed_mps + state.rel_speed_mps + ts * float(np.sum(lead))
            cost += cfg.weight_fuel * kappa * (v_lead_end - v[-1])
        return float(cost)

    def rollout(
        self, *, state: FollowState, inputs: np.ndarray, lead_accel_mps2: np.ndarray
    ) -> NmpcPlan:
        """A plan for given inputs (the fallback chain vets the shifted previous plan)."""
        inputs, lead = np.asarray(inputs, float), np.asarray(lead_accel_mps2, float)
        return self._plan(state, inputs, lead, float("nan"), "rollout", True, 0.0, 0)

    def _plan(self, state, inputs, lead, cost, status, success, elapsed, iterations) -> NmpcPlan:
        v, a, j, d, vr = self._states(state, inputs, lead)
        return NmpcPlan(
            time_s=self.config.sample_time_s * np.arange(self.config.horizon + 1),
            inputs_mps2=inputs, speed_mps=v, accel_mps2=a, jerk_mps3=j, gap_m=d,
            rel_speed_mps=vr, lead_accel_mps2=lead, cost=cost, status=status, success=success,
            solve_time_s=elapsed, iterations=iterations,
        )  # fmt: skip


def _with(plan: NmpcPlan, **changes) -> NmpcPlan:
    return dataclasses.replace(plan, **changes)


def _rows(fn, *args):
    """Evaluate a mapped CasADi function on 1-D arrays (one column per point)."""
    out = fn(*(np.reshape(np.asarray(a, dtype=float), (1, -1)) for a in args))
    return [np.asarray(o) for o in (out if isinstance(out, tuple | list) else [out])]


def _psd_2x2(hvv: np.ndarray, hva: np.ndarray, haa: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per point, the 2x2 Hessian [[hvv, hva], [hva, haa]] with negative eigenvalues set to 0."""
    h = np.stack([np.stack([hvv, hva], -1), np.stack([hva, haa], -1)], -2).reshape(-1, 2, 2)
    lam, vec = np.linalg.eigh(h)
    h = (vec * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(vec, 1, 2)
    return h[:, 0, 0], h[:, 0, 1], h[:, 1, 1]
