"""Economic NMPC for the ACC (issue 19): fuel plus comfort, the gap held in a corridor.

Same model as the thesis NMPC (`control.acc_nmpc`, eq. 5.26-5.36, exact ZOH), but the cost is
economic instead of per-step quadratic tracking, over 6 s instead of 2 s:

    J = sum_k Ts [ w_f m_f(v_k, a_k; g) + w_a a_k^2 + w_j j_k^2 + w_in (e_k - r_k)^2
                   + w_c (s_lo,k^2 + s_hi,k^2) + w_cl (s_lo,k + s_hi,k) ]
        + w_T [e_N, v_rel,N] P [e_N, v_rel,N]' + w_f kappa (v_f,N - v_N) + W (s_safe + s_safe^2)
        + (w_u / Ts) (u_0 - u_applied)^2       command rate from the last applied command
                                               (not in the thesis; `weight_command_jerk`)
    e_k = d_k - d_des(v_k)                                                     (eq. 5.25)
    -tau_lo v_k - w_lo,k - s_lo,k <= e_k <= tau_hi v_k + w_hi,k + s_hi,k
                                                               soft corridor around tau_h,
                                                               widened by the return funnel
    d_k + s_safe >= eta_min d_des(v_k)                         safety floor (eq. 5.43), exact
                                                               penalty W: hard when feasible
    a_min <= u_k <= min(a_max, full-load accel),  j_min <= j_k <= j_max (eq. 5.38-5.41)

Return funnel (`corridor_return_s` = T > 0; with T = 0 all of it is zero and the corridor
fixed): [lo_k, hi_k] (lo <= 0 <= hi) holds a comfortable, critically damped return of the gap
error (`return_path`) and only shrinks from step to step (`_step_funnel`). The corridor is
widened to hold it (w_lo = max(-lo_k - tau_lo v_0, 0), w_hi = max(hi_k - tau_hi v_0, 0)) and
the inner pull is towards it (r_k = lo_k + hi_k), so a gap error is priced by returning slower
than in T, not by its distance from d_des: a window that opens inside the desired gap and
closing brakes at a comfortable rate instead of hard.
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
from collections.abc import Hashable

import numpy as np

from mjdrive.control.acc_config import GapPolicy, Limits, LqConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_fuel_eval import BatchedFuel
from mjdrive.control.acc_lq import lq_gains
from mjdrive.control.acc_nmpc import FollowState, NmpcPlan, WarmStart, simulate_plan
from mjdrive.control.acc_rti import QpResult, RtiQp
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.models.engine_map import EngineMap

# A gear candidate: an int (held over the horizon) or (first, then) (`EconomicNmpc.schedule`)
GearKey = Hashable
# `sqp_line_search`: a true cost that rises by no more than this (g, the QP's precision on a
# cost of tens of grams) has not risen
COST_TOL_G = 1e-6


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


def return_path(state: FollowState, *, gap: GapPolicy, config: EconomicConfig) -> np.ndarray:
    """The comfortable return of the gap error from where it is now, at k = 1..N (m): the
    critically damped

        e_ref(t) = (e_0 + (de_0 + e_0 / T) t) exp(-t / T),   T = corridor_return_s,

    e_0 = d_0 - d_des(v_0), de_0 = v_rel,0 (the gap's rate; the rate of d_des, tau_h a_0, is
    left out: a_0 is the noisy measured acceleration). `_step_funnel` makes the funnel of it.
    Zero with T = 0."""
    n, ts, big_t = config.horizon, config.sample_time_s, config.corridor_return_s
    if big_t <= 0.0:
        return np.zeros(n)
    e0 = state.gap_m - float(gap.desired_gap_m(state.speed_mps))
    t = ts * np.arange(1, n + 1)
    return (e0 + (state.rel_speed_mps + e0 / big_t) * t) * np.exp(-t / big_t)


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
        self._fuel = BatchedFuel(fuel_model)
        d = fuel_model.driveline  # (ratio, eta, m_eff) by gear, row 0 unused
        self._gear_terms = np.array([d.gear_terms(max(g, 1))
                                     for g in range(len(d.gear_ratios) + 1)])  # fmt: skip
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
        self._funnel_step: tuple[FollowState, tuple] | None = None  # `_step_funnel`
        # a list to record every step's true costs per SQP iteration into (a diagnosis's
        # trace, `scenarios.studies.acc_econ_sqp_trace`); None: nothing recorded
        self.sqp_trace: list[dict] | None = None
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
        self._gt = gt = np.vstack([ge[-1], gr[-1]])
        hess += 2.0 * gt.T @ self._p_term @ gt
        hess[0, 0] += 2.0 * cfg.weight_command_jerk / ts  # (u_0 - u_applied)^2 w / ts
        self._hess_fixed = hess + 2.0 * cfg.weight_prox * np.eye(n)  # with the damping
        self._slack_diag = np.concatenate(
            [[2.0 * cfg.safety_slack_weight] * 2, np.full(2 * n, 2.0 * ts * cfg.weight_corridor)]
        )
        self._slack_lin = np.concatenate(
            [[cfg.safety_slack_weight] * 2, np.full(2 * n, ts * cfg.weight_corridor_linear)]
        )
        self._lbx = np.concatenate([np.full(n, limits.accel_min_mps2), np.zeros(2 * n + 2)])
        self._ubx = np.full(nz, np.inf)  # the inputs' row: the gear's full-load cap
        # H is positive definite when the comfort or damping term covers the inputs and both
        # slack weights are positive (ga is invertible: the lag's diagonal is 1 - alpha > 0)
        posdef = cfg.weight_accel > 0.0 or cfg.weight_prox > 0.0
        posdef = posdef and cfg.safety_slack_weight > 0.0 and cfg.weight_corridor > 0.0
        self._qp = RtiQp(a=np.vstack(rows), n_dense=n, diag=self._slack_diag,
                         solver=config.qp_solver, eps=config.qp_eps,
                         max_iter=config.qp_max_iter, posdef=posdef)  # fmt: skip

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

    @property
    def fuel_model_path(self) -> str:
        """Which fuel-model code runs: "compiled" or "python" (`control.acc_fuel_eval`)."""
        return self._fuel.compute_path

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
        plans = self.solve_candidates(
            state=state, lead_accel_mps2=lead_accel_mps2, warm_starts={gear: warm_start}
        )
        return plans[gear]

    def solve_candidates(
        self,
        *,
        state: FollowState,
        lead_accel_mps2: np.ndarray,
        warm_starts: dict[GearKey, WarmStart | None],
    ) -> dict[GearKey, NmpcPlan]:
        """The QPs of several gears in one step (sec. 5.3.3's keep / up / down), each gear held
        over the horizon and linearised about its own warm start. The gear changes only the
        fuel model's parameters and the full-load cap, so the free response, the bounds and
        the comfort / gap / terminal terms are built once; the fuel model's derivatives for
        all gears are one evaluation, the plans' costs another; each gear's QP runs in its own
        solver memory (its own hot start). A plan's time is its own QP work plus an equal
        share of the common work, so the candidates' times add up to the step's."""
        cfg, n, lim = self.config, self.config.horizon, self.limits
        lead = np.asarray(lead_accel_mps2, dtype=float)
        if lead.shape != (n,) or not np.all(np.isfinite(lead)):
            raise ValueError(f"lead_accel_mps2 must be {n} finite values, got {lead!r}")
        a0 = float(np.clip(state.accel_mps2, lim.accel_min_mps2, lim.accel_max_mps2))
        state = dataclasses.replace(state, accel_mps2=a0)
        start, start_cpu = time.perf_counter(), time.thread_time()
        gears = tuple(warm_starts)
        own = {g: [0.0, 0.0] for g in gears}  # each gear's own (wall, CPU) seconds
        status = dict.fromkeys(gears, "not solved")
        ok, iters = dict.fromkeys(gears, False), dict.fromkeys(gears, 0)
        res: dict[int, QpResult | None] = dict.fromkeys(gears)
        u_ref, warm, kappa = {}, {}, dict.fromkeys(gears, 0.0)
        for g, ws in warm_starts.items():
            u_ref[g] = np.full(n, a0) if ws is None else ws.z[:n].copy()
            warm[g] = None if ws is None else QpResult(ws.z, ws.lam_g, ws.lam_x, "warm", 0, True)
        active, funnel = list(gears), None
        try:
            funnel = self._step_funnel(state, fresh=all(w is None for w in warm_starts.values()))
            common = self._common_terms(state, lead, funnel)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            status, active = dict.fromkeys(gears, f"error: {exc}"), []
        # the true cost checked per iteration: for the line search, or for a trace
        check = cfg.sqp_line_search or self.sqp_trace is not None
        record: dict = {"gears": gears, "speed_mps": state.speed_mps, "start": {}, "iters": []}
        for it in range(cfg.sqp_iterations):
            if not active:
                break
            try:
                lin = self._linearise(common, [(g, u_ref[g]) for g in active])
            except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
                status.update(dict.fromkeys(active, f"error: {exc}"))
                ok.update(dict.fromkeys(active, False))
                break
            steps = {}  # each gear's QP solution, taken (or not) by `_accept_steps`
            for g in active:
                t0, c0 = time.perf_counter(), time.thread_time()
                try:
                    if it == 0:
                        kappa[g] = lin[g][2]
                    qp = self._qp_terms(state, common, lin[g], u_ref[g], g, kappa[g])
                    r = self._qp.solve(**qp, warm=warm[g], slot=g)
                    status[g], ok[g], iters[g] = r.status, r.ok, iters[g] + r.iterations
                    if r.ok:
                        warm[g], res[g] = r, r
                        steps[g] = (r.x[:n].copy(), qp["lbx"][:n], qp["ubx"][:n])
                except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
                    status[g], ok[g] = f"error: {exc}", False
                own[g][0] += time.perf_counter() - t0
                own[g][1] += time.thread_time() - c0
            stalled: set = set()
            if check and steps:
                stalled = self._accept_steps(state, lead, funnel, kappa, u_ref, steps, record)
            else:
                u_ref.update({g: x for g, (x, _, _) in steps.items()})
            active = [g for g in active if ok[g] and g not in stalled]
        if self.sqp_trace is not None:
            self.sqp_trace.append(record)
        cpu = _share(time.thread_time() - start_cpu, {g: o[1] for g, o in own.items()})
        inputs = {}
        for g in gears:
            if cpu[g] > cfg.max_solve_time_s:  # compute time, not wall time (EconomicConfig)
                status[g], ok[g] = f"late ({cpu[g] * 1e3:.1f} ms CPU): {status[g]}", False
            inputs[g] = u_ref[g] if ok[g] else np.full(n, a0)
            if not np.all(np.isfinite(inputs[g])):
                status[g], ok[g], inputs[g] = f"non-finite: {status[g]}", False, np.full(n, a0)
        states = {g: self._states(state, inputs[g], lead) for g in gears}
        first = {g: float(inputs[g][0]) for g in gears}
        costs = self._plan_costs(state, states, lead, kappa, ok, funnel, first)
        wall = _share(time.perf_counter() - start, {g: o[0] for g, o in own.items()})
        cpu = _share(time.thread_time() - start_cpu, {g: o[1] for g, o in own.items()})
        plans = {}
        for g in gears:
            shifted = None
            if ok[g] and res[g] is not None:  # the next step's guess: inputs shifted by one step
                z = res[g].x.copy()  # the inputs applied (the QP's, or a shorter step)
                z[:n] = np.append(inputs[g][1:], inputs[g][-1])
                shifted = WarmStart(z=z, lam_x=res[g].lam_x.copy(), lam_g=res[g].lam_a.copy())
            plans[g] = self._plan(
                inputs[g], lead, costs[g], status[g], ok[g], wall[g], iters[g],
                states=states[g], warm_start=shifted, solve_cpu_s=cpu[g],
            )  # fmt: skip
        return plans

    def refine(self, *, gear: GearKey, plan: NmpcPlan) -> tuple[NmpcPlan, str | None]:
        """The applied candidate's further real-time iterations (`sqp_iterations_applied`):
        after the gear selection has compared the candidates' plans of this step
        (`solve_candidates`), the chosen gear's plan gets the iterations up to
        `sqp_iterations_applied`, each as in `solve_candidates`'s loop (linearised about the
        last QP's inputs, kappa and this step's funnel and common terms, hot-started in the
        gear's own solver memory from its last QP), so the result is the plan that many
        iterations for every candidate give for this gear. Returns (plan, None) if refined
        or if there is nothing to refine (off, or the candidate failed); (the candidate's
        plan with the reason appended to its status, reason) if a refinement QP fails, is
        non-finite or the candidate's and the refinement's CPU time together exceed
        `max_solve_time_s`: the candidate's plan is a valid solve and stays applied."""
        cfg, n = self.config, self.config.horizon
        extra = cfg.sqp_iterations_applied - cfg.sqp_iterations
        if extra <= 0 or not plan.success or plan.warm_start is None:
            return plan, None
        start, start_cpu = time.perf_counter(), time.thread_time()
        x0 = (plan.speed_mps[0], plan.accel_mps2[0], plan.gap_m[0], plan.rel_speed_mps[0])
        x0 = tuple(float(x) for x in x0)
        lead = plan.lead_accel_mps2
        ws = plan.warm_start  # the last QP's solution shifted by one step: undo the shift
        r = QpResult(np.concatenate([plan.inputs_mps2, ws.z[n:]]), ws.lam_g, ws.lam_x,
                     "warm", 0, True)  # fmt: skip
        u, iters, reason = plan.inputs_mps2.copy(), plan.iterations, None
        try:
            if self._funnel_step is None or dataclasses.astuple(self._funnel_step[0])[:4] != x0:
                raise ValueError("the plan is not of the step solved last")
            state = self._funnel_step[0]  # with the applied command the step was solved from
            funnel = self._funnel_step[1]
            common = self._common_terms(state, lead, funnel)
            for _ in range(extra):
                lin = self._linearise(common, [(gear, u)])[gear]
                qp = self._qp_terms(state, common, lin, u, gear, lin[2])
                r = self._qp.solve(**qp, warm=r, slot=gear)
                iters += r.iterations
                if not r.ok:
                    raise RuntimeError(f"QP status {r.status}")
                u = r.x[:n].copy()
            if not np.all(np.isfinite(u)):
                raise ValueError("non-finite inputs")
            states = self._states(state, u, lead)
            cost = self._plan_costs(state, {gear: states}, lead, {gear: lin[2]}, {gear: True},
                                    funnel, {gear: float(u[0])})[gear]  # fmt: skip
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            reason = f"error: {exc}"
        wall = plan.solve_time_s + time.perf_counter() - start
        cpu = plan.solve_cpu_s + time.thread_time() - start_cpu
        if reason is None and cpu > cfg.max_solve_time_s:
            reason = f"late ({cpu * 1e3:.1f} ms CPU)"
        if reason is not None:
            status = f"{plan.status}; refinement fell back to the candidate's plan: {reason}"
            fallback = dataclasses.replace(plan, status=status, solve_time_s=wall,
                                           solve_cpu_s=cpu, iterations=iters)  # fmt: skip
            return fallback, reason
        z = r.x.copy()  # the next step's guess, as `solve_candidates` makes it
        z[:n] = np.append(z[1:n], z[n - 1])
        shifted = WarmStart(z=z, lam_x=r.lam_x.copy(), lam_g=r.lam_a.copy())
        refined = self._plan(u, lead, cost, r.status, True, wall, iters, states=states,
                             warm_start=shifted, solve_cpu_s=cpu)  # fmt: skip
        return refined, None

    def _common_terms(self, state: FollowState, lead: np.ndarray, funnel) -> dict[str, np.ndarray]:
        """What every gear's QP shares: the free response, the gradient of the comfort, inner
        gap and terminal terms at u = 0, and the row bounds."""
        cfg, n, ts, lim = self.config, self.config.horizon, self.config.sample_time_s, self.limits
        gv, ga, _, _ = self._g
        free = self._free(state, lead)
        fv, fa, fd, fr = free
        fj = self._gj_free(fa, state.accel_mps2)
        fe = fd - self.gap.desired_gap_m(fv)
        ft = np.array([fe[-1], fr[-1]])
        q_u = 2.0 * ts * (cfg.weight_accel * ga.T @ fa + cfg.weight_jerk * self._gj.T @ fj)
        q_u += 2.0 * ts * cfg.weight_gap_inner * self._ge.T @ (fe - funnel[2])
        q_u += 2.0 * self._gt.T @ self._p_term @ ft
        q_u[0] -= 2.0 * cfg.weight_command_jerk / ts * self._applied(state)
        inf = np.full(n, np.inf)
        fm = fd - self.gap.min_gap_m(fv)
        flo = fe + cfg.corridor_below_s * fv
        fhi = fe - cfg.corridor_above_s * fv
        wide_lo, wide_hi = self._widening(state, funnel)
        lba = np.concatenate([lim.jerk_min_mps3 - fj, -inf, -fm, -flo - wide_lo, -inf])
        uba = np.concatenate([inf, lim.jerk_max_mps3 - fj, inf, inf, wide_hi - fhi])
        kappa_speed = max(state.speed_mps, 1.0)
        v_lead_end = state.speed_mps + state.rel_speed_mps + ts * float(np.sum(lead))
        return {"free": free, "q_u": q_u, "lba": lba, "uba": uba, "kappa_speed": kappa_speed,
                "v_lead_end": v_lead_end}  # fmt: skip

    def schedule(self, key: GearKey) -> np.ndarray:
        """The gear at each step k = 0..N-1 of a candidate: an int is held over the horizon;
        (first, then) is `first` for the first `gear_pulse_steps` steps, then `then` (a shift
        inside the plan: a lower gear for a short pulse, then back up)."""
        n = self.config.horizon
        if isinstance(key, tuple):
            k = min(self.config.gear_pulse_steps, n)
            return np.concatenate([np.full(k, key[0]), np.full(n - k, key[1])]).astype(int)
        return np.full(n, int(key))

    def _points(self, gears: np.ndarray, speeds: np.ndarray, accels: np.ndarray) -> np.ndarray:
        """The fuel model's arguments (v, a, ratio, eta, m_eff, locked) with `gears[i]`
        engaged at point i, (6, M)."""
        terms = self._gear_terms[np.asarray(gears, dtype=int)]  # (M, 3)
        locked = (speeds >= self.fuel_model.driveline.lockup_speed_mps).astype(float)
        return np.stack([speeds, accels, terms[:, 0], terms[:, 1], terms[:, 2], locked])

    def _linearise(self, common, candidates) -> dict[int, tuple]:
        """Per gear, the fuel model's gradient (n, 2) and PSD-projected Hessian (3 arrays of
        n) along its plan u_ref, and kappa = dm_f/da at (v_0, 0) in g/s per m/s^2, the
        marginal fuel of regaining speed: one evaluation for all gears."""
        n = self.config.horizon
        gv, ga, _, _ = self._g
        fv, fa = common["free"][0], common["free"][1]
        cols = [  # the horizon's n points, then kappa's point (v_0, 0) in the final gear
            self._points(
                np.append(sched := self.schedule(g), sched[-1]),
                np.append(fv + gv @ u, common["kappa_speed"]), np.append(fa + ga @ u, 0.0),
            )  # fmt: skip
            for g, u in candidates
        ]
        _, grad, hess = self._fuel.evaluate(np.hstack(cols), derivatives=True)
        h = _psd_2x2(hess[:, 0], hess[:, 1], hess[:, 2])
        out = {}
        for i, (g, _) in enumerate(candidates):
            rows, last = slice(i * (n + 1), (i + 1) * (n + 1) - 1), (i + 1) * (n + 1) - 1
            kappa = max(float(grad[last, 1]), 0.0)
            out[g] = (grad[rows], (h[0][rows], h[1][rows], h[2][rows]), kappa)
        return out

    def _qp_terms(self, state, common, lin, u_ref, gear, kappa) -> dict[str, np.ndarray]:
        """Hessian block, gradient and bounds of one gear's QP about its plan u_ref."""
        cfg, n, ts = self.config, self.config.horizon, self.config.sample_time_s
        gv, ga, _, _ = self._g
        grad, (h_vv, h_va, h_aa), _ = lin
        wf = cfg.weight_fuel * ts
        # B' W B with B = [G_v; G_a] and W the per-step 2x2 Hessians: two products
        m_v = h_vv[:, None] * gv + h_va[:, None] * ga
        m_a = h_va[:, None] * gv + h_aa[:, None] * ga
        hf = wf * (gv.T @ m_v + ga.T @ m_a)
        q_u = wf * (gv.T @ grad[:, 0] + ga.T @ grad[:, 1]) - hf @ u_ref
        q_u += common["q_u"] - 2.0 * cfg.weight_prox * u_ref  # damping about u_ref
        if cfg.terminal_fuel_credit:  # the slope of the side u_ref ends on (`_speed_credit`)
            slope = 1.0
            if cfg.terminal_surplus_credit != 1.0:
                v_end = float(common["free"][0][-1] + gv[-1] @ u_ref)
                slope = cfg.terminal_surplus_credit if v_end > common["v_lead_end"] else 1.0
            q_u -= cfg.weight_fuel * kappa * slope * gv[-1]
        ubx = self._ubx.copy()
        if isinstance(gear, tuple):  # a shift inside the plan: each step's own gear's cap
            sched = self.schedule(gear)
            caps = {int(g): self._accel_cap(state.speed_mps, int(g)) for g in np.unique(sched)}
            ubx[:n] = [caps[int(g)] for g in sched]
        else:
            ubx[:n] = self._accel_cap(state.speed_mps, gear)
        return {
            "h_block": self._hess_fixed + hf,  # _hess_fixed holds the damping's 2 w_prox I
            "g": np.concatenate([q_u, self._slack_lin]),
            "lba": common["lba"],
            "uba": common["uba"],
            "lbx": self._lbx,
            "ubx": ubx,
        }

    def _step_funnel(self, state: FollowState, *, fresh: bool) -> tuple[np.ndarray, ...]:
        """This step's return funnel at k = 1..N: (lower <= 0, upper >= 0, pull target).

        The critically damped return from the current state (`return_path`), tightened by the
        previous step's funnel shifted by one step: the funnel only shrinks as time goes on,
        so a plan that lags behind it is pulled back instead of being forgiven by a new
        funnel from the lagging state. It is rebuilt from the current state when the gap
        error is outside the shifted funnel by more than `corridor_reset_m` (a cut-in, a new
        front vehicle) or when the follower has no warm start (`fresh`: first step, reset).
        The pull target is lower + upper (the funnel's non-zero side). A second call with the
        same state (gears solved one by one in one step) gets the same funnel."""
        cfg = self.config
        if not fresh and self._funnel_step is not None and self._funnel_step[0] == state:
            return self._funnel_step[1]  # the same step solved again (one gear at a time)
        c = return_path(state, gap=self.gap, config=cfg)
        lo, hi = np.minimum(c, 0.0), np.maximum(c, 0.0)
        prev = None if fresh or self._funnel_step is None else self._funnel_step[1]
        if prev is not None and cfg.corridor_return_s > 0.0:
            decay = np.exp(-cfg.sample_time_s / cfg.corridor_return_s)
            e0 = state.gap_m - float(self.gap.desired_gap_m(state.speed_mps))
            p_lo, p_hi = (np.append(x[1:], x[-1] * decay) for x in prev[:2])
            if e0 >= prev[0][0] - cfg.corridor_reset_m:
                lo = np.maximum(lo, p_lo)
            if e0 <= prev[1][0] + cfg.corridor_reset_m:
                hi = np.minimum(hi, p_hi)
        funnel = (lo, hi, lo + hi)
        self._funnel_step = (state, funnel)
        return funnel

    def _widening(self, state: FollowState, funnel) -> tuple[np.ndarray, np.ndarray]:
        """How far the corridor is widened below and above (m, >= 0) to hold the funnel: its
        bounds become min(-tau_lo v_0, lower) and max(tau_hi v_0, upper)."""
        cfg, v0 = self.config, max(state.speed_mps, 0.0)
        below = np.maximum(-funnel[0] - cfg.corridor_below_s * v0, 0.0)
        return below, np.maximum(funnel[1] - cfg.corridor_above_s * v0, 0.0)

    def _speed_credit(self, lacking_mps: float) -> float:
        """The terminal term's speed, in m/s priced at kappa: the speed lacking against the
        front vehicle's predicted end speed, a surplus (negative) scaled by
        `terminal_surplus_credit` (1: the linear term of eq. 5.8; below 1 a speed surplus is
        worth less than regaining the same deficit costs, as a surplus is shed by coasting)."""
        if lacking_mps < 0.0:
            return self.config.terminal_surplus_credit * lacking_mps
        return lacking_mps

    @staticmethod
    def _applied(state: FollowState) -> float:
        """The command the first input's rate is priced from: the last applied, else a_0."""
        command = state.command_mps2
        return float(command) if np.isfinite(command) else state.accel_mps2

    def _gj_free(self, free_a: np.ndarray, a0: float) -> np.ndarray:
        ts = self.config.sample_time_s
        return (free_a - np.concatenate([[a0], free_a[:-1]])) / ts

    def _plan_costs(self, state, states, lead, kappa, ok, funnel, first) -> dict[int, float]:
        """The nonlinear cost J of each successful gear's plan (what the candidates compare;
        infinite for a failed one); the fuel rates of all plans in one evaluation. `first`:
        each gear's first input, for the command-rate term."""
        cfg, n, ts = self.config, self.config.horizon, self.config.sample_time_s
        gears = [g for g in states if ok[g]]
        costs = dict.fromkeys(states, float("inf"))
        if not gears:
            return costs
        wide_lo, wide_hi = self._widening(state, funnel)
        pts = [self._points(self.schedule(g), states[g][0][1:], states[g][1][1:]) for g in gears]
        rates = self._fuel.evaluate(np.hstack(pts), derivatives=False)[0]
        for i, g in enumerate(gears):
            v, a, j, d, vr = (x[1:] for x in states[g])
            rate = rates[i * n : (i + 1) * n]
            e = d - self.gap.desired_gap_m(v)
            s_lo = np.maximum(-cfg.corridor_below_s * v - wide_lo - e, 0.0)
            s_hi = np.maximum(e - cfg.corridor_above_s * v - wide_hi, 0.0)
            s_safe = float(np.max(np.maximum(self.gap.min_gap_m(v) - d, 0.0)))
            term = np.array([e[-1], vr[-1]])
            cost = ts * np.sum(cfg.weight_fuel * rate + cfg.weight_accel * a**2
                               + cfg.weight_jerk * j**2 + cfg.weight_gap_inner * (e - funnel[2])**2
                               + cfg.weight_corridor * (s_lo**2 + s_hi**2)
                               + cfg.weight_corridor_linear * (s_lo + s_hi))  # fmt: skip
            cost += float(term @ self._p_term @ term)
            cost += cfg.safety_slack_weight * (s_safe + s_safe**2)
            cost += cfg.weight_command_jerk / ts * (first[g] - self._applied(state)) ** 2
            if cfg.terminal_fuel_credit:
                v_lead_end = state.speed_mps + state.rel_speed_mps + ts * float(np.sum(lead))
                cost += cfg.weight_fuel * kappa[g] * self._speed_credit(v_lead_end - v[-1])
            costs[g] = float(cost)
        return costs

    def _accept_steps(self, state, lead, funnel, kappa, u_ref, steps, record) -> set:
        """Take this iteration's QP solutions `steps` (gear -> (x, lbx, ubx)) into `u_ref`:
        in full without `sqp_line_search` (as before), else only where the true cost
        (`_plan_costs`) does not rise, the step halved up to `sqp_backtracks` times; a gear
        whose step is refused keeps its plan and is returned (its iteration stops: the same
        linearisation would give the same step). A plan outside the QP's input box (a cold
        start above a gear's full-load cap) takes the full step. Appends the iteration's
        true costs to `record` (start, full step, step taken, its length)."""
        cfg, gears = self.config, list(steps)
        if not record["start"]:  # the first iteration: the cost of the plans it starts from
            start = {g: u_ref[g] for g in gears}
            record["start"] = self._costs_of(state, lead, funnel, kappa, start)
        j_ref = {g: record["iters"][-1]["taken"][g] if record["iters"] else record["start"][g]
                 for g in gears}  # fmt: skip
        full = self._costs_of(state, lead, funnel, kappa, {g: x for g, (x, _, _) in steps.items()})
        taken, alpha = dict(full), dict.fromkeys(gears, 1.0)
        if cfg.sqp_line_search:
            inside = {g: bool(np.all(u_ref[g] >= lb - 1e-9) and np.all(u_ref[g] <= ub + 1e-9))
                      for g, (_, lb, ub) in steps.items()}  # fmt: skip
            left = [g for g in gears if inside[g] and not full[g] <= j_ref[g] + COST_TOL_G]
            step = 1.0
            for _ in range(cfg.sqp_backtracks):
                if not left:
                    break
                step *= 0.5
                trial = {g: u_ref[g] + step * (steps[g][0] - u_ref[g]) for g in left}
                cost = self._costs_of(state, lead, funnel, kappa, trial)
                for g in [g for g in left if cost[g] <= j_ref[g] + COST_TOL_G]:
                    taken[g], alpha[g] = cost[g], step
                    u_ref[g] = trial[g]
                    left.remove(g)
            for g in left:  # refused: the plan stays where it was
                taken[g], alpha[g] = j_ref[g], 0.0
            for g in gears:
                if alpha[g] == 1.0:
                    u_ref[g] = steps[g][0]
            record["iters"].append({"full": full, "taken": taken, "alpha": alpha})
            return set(left)
        u_ref.update({g: x for g, (x, _, _) in steps.items()})
        record["iters"].append({"full": full, "taken": taken, "alpha": alpha})
        return set()

    def _costs_of(self, state, lead, funnel, kappa, inputs: dict) -> dict:
        """The true cost (`_plan_costs`) of each gear's inputs, one fuel evaluation."""
        states = {g: self._states(state, u, lead) for g, u in inputs.items()}
        first = {g: float(u[0]) for g, u in inputs.items()}
        return self._plan_costs(state, states, lead, kappa, dict.fromkeys(inputs, True), funnel,
                                first)  # fmt: skip

    def rollout(
        self, *, state: FollowState, inputs: np.ndarray, lead_accel_mps2: np.ndarray
    ) -> NmpcPlan:
        """A plan for given inputs (the fallback chain vets the shifted previous plan)."""
        inputs, lead = np.asarray(inputs, float), np.asarray(lead_accel_mps2, float)
        states = self._states(state, inputs, lead)
        return self._plan(inputs, lead, float("nan"), "rollout", True, 0.0, 0, states=states)

    def _plan(self, inputs, lead, cost, status, success, elapsed, iterations, *, states,
              **extra) -> NmpcPlan:  # fmt: skip
        v, a, j, d, vr = states
        return NmpcPlan(
            time_s=self.config.sample_time_s * np.arange(self.config.horizon + 1),
            inputs_mps2=inputs, speed_mps=v, accel_mps2=a, jerk_mps3=j, gap_m=d,
            rel_speed_mps=vr, lead_accel_mps2=lead, cost=cost, status=status, success=success,
            solve_time_s=elapsed, iterations=iterations, **extra,
        )  # fmt: skip


def _share(total: float, own: dict[int, float]) -> dict[int, float]:
    """Each candidate's own time plus an equal share of the rest of `total`."""
    common = max(total - sum(own.values()), 0.0) / max(len(own), 1)
    return {g: t + common for g, t in own.items()}


def _psd_2x2(hvv: np.ndarray, hva: np.ndarray, haa: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per point, the 2x2 Hessian [[hvv, hva], [hva, haa]] with negative eigenvalues set to 0."""
    h = np.stack([np.stack([hvv, hva], -1), np.stack([hva, haa], -1)], -2).reshape(-1, 2, 2)
    lam, vec = np.linalg.eigh(h)
    h = (vec * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(vec, 1, 2)
    return h[:, 0, 0], h[:, 0, 1], h[:, 1, 1]
