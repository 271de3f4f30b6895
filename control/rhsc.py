"""Receding Horizon Sliding Control as a condensed QP (thesis eq. 3.26-3.42).

State x = [e_y, e_psi, beta, r, delta, I] (eq. 3.27 plus the offset integral I = int e_y dt of
eq. 3.33), predicted by the exact zero-order-hold discretisation of the lane-keeping error model
(`control.lane_error_model.error_model`; the literal Euler form 3.28-3.32 is unstable at 0.2 s).
Control error e = e_y + eta1 e_psi + eta2 I (3.33-3.34), sliding variable s_i = rho e_i - e_{i+1}
(3.35), cost sum s^2 + w1 (r - V kappa)^2 + w2 r^2 (3.36) plus a small move penalty, limits on the
steering angle and rate, a soft |e_y| limit (3.38-3.40; per-step slacks with an exact L1 plus
an L2 penalty) and an optional terminal s = 0 (3.44).
The QP solver (DAQP by default, or OSQP: `RhscConfig.qp_solver`, `control/rhsc_qp_solvers.py`)
is set up once per horizon size and updated in place (q, l, u always; P, A when the speed
changes), warm-started (OSQP: the shifted previous plan; DAQP: its previous working set).
The prediction step and N follow the prediction model (`RhscConfig.horizon`): a switch swaps
in that size's cached structures and solver (built on first use) and resamples the plan onto
the new grid.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mjdrive.control.lane_error_model import STATE_NAMES, ErrorModel, discretise_zoh, error_model
from mjdrive.control.lateral_models import LateralParams, yaw_mode_damping, yaw_mode_frequency
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_native import RhscKernels
from mjdrive.control.rhsc_native import library as rhsc_library
from mjdrive.control.rhsc_problem import (
    RhscProblem,
    RhscSolution,
    error_weights,
    manifold_speed,
    prediction_matrices,
)
from mjdrive.control.rhsc_qp_solvers import RhscQpSolver, make_qp_solver


class RhscQp:
    """Condensed RHSC QP over z = [u_0..u_{N-1}, slack_1..slack_N]; built once, updated in place."""

    # the structures that depend on the horizon size N (and step), cached per size in `_sizes`
    _SIZED = (
        "n_u", "step_s", "n_z", "_prev_z", "_p_mask", "_a_mask", "_diff", "_r_rows",
        "_ey_rows", "_solver", "_templates_for", "_q", "_lo", "_hi", "_first_step", "_shifted",
        "_shift_index", "_kernels",
    )  # fmt: skip

    def __init__(
        self, p: LateralParams, config: RhscConfig, *, max_angle_rad: float, max_rate_radps: float
    ) -> None:
        self.p, self.cfg = p, config
        self.max_angle, self.max_rate = max_angle_rad, max_rate_radps
        self.speed_mps = np.nan  # the speed the matrices are built for (`set_speed`)
        self._model: ErrorModel | None = None
        self.dynamic = False  # the model is the dynamic bicycle (`RhscConfig.dynamic_model`)
        self._sizes: dict[tuple[float, int], dict[str, object]] = {}
        self.manifold_speed_mps = manifold_speed(p, config)  # V_s of `hold_manifold_distance`
        self.rho = config.rho  # per step at the current speed (`rho_at`)
        self.builds = 0  # horizon sizes built (each once: a switch back reuses the cache)
        # the per-solve vector work: "compiled" (control.rhsc_native) or "python" (numpy)
        self._library = rhsc_library()
        self.compute_path = "compiled" if self._library is not None else "python"
        self._build_size(config.prediction_step_s, config.horizon_steps)
        self.set_speed(max(1.0, config.min_speed_mps))

    def _build_size(self, step_s: float, n_u: int) -> None:
        """Sparsity patterns and selection matrices for N = n_u steps of step_s (the solver
        itself is set up by `set_speed`, the q/l/u templates by the first solve)."""
        self.builds += 1
        self.n_u, self.step_s = n_u, step_s
        self.n_z = 2 * n_u  # u_0..u_{N-1}, then one offset slack per step
        self._prev_z = np.zeros(self.n_z)
        tri = np.tril(np.ones((n_u, n_u), dtype=bool))
        eye = np.eye(n_u, dtype=bool)
        # rows: the commands' and the slacks' bounds first (a dense solver's simple bounds,
        # `rhsc_qp_solvers.DaqpSolver`), then the rate limits, |e_y| above, |e_y| below,
        # and the terminal s_N = 0 (free unless `terminal_sliding`)
        a_mask = np.zeros((5 * n_u + 1, self.n_z), dtype=bool)
        a_mask[:n_u, :n_u] = eye
        a_mask[2 * n_u : 3 * n_u, :n_u] = eye | np.eye(n_u, k=-1, dtype=bool)
        a_mask[3 * n_u : 4 * n_u, :n_u] = tri
        a_mask[4 * n_u : 5 * n_u, :n_u] = tri
        for k in (1, 3, 4):
            a_mask[k * n_u : (k + 1) * n_u, n_u:] = eye
        a_mask[5 * n_u, :n_u] = True
        p_mask = np.zeros((self.n_z, self.n_z), dtype=bool)
        p_mask[:n_u, :n_u] = np.triu(np.ones((n_u, n_u), dtype=bool))
        p_mask[n_u:, n_u:] = eye
        self._p_mask, self._a_mask = p_mask, a_mask  # the patterns OSQP stores
        self._diff = np.eye(n_u) - np.eye(n_u, k=-1)
        n_x = len(STATE_NAMES)
        self._r_rows = n_x * np.arange(1, n_u + 1) + STATE_NAMES.index("r")  # r_1..r_N in X
        self._ey_rows = n_x * np.arange(1, n_u + 1) + STATE_NAMES.index("e_y")
        self._solver: RhscQpSolver | None = None
        self._templates_for: tuple[float, float] | None = None  # (max_angle, max_rate)
        self._q = self._lo = self._hi = self._shifted = np.zeros(0)  # `_set_templates`
        self._first_step = 0.0
        self._shift_index = np.zeros(0, dtype=int)
        lib = self._library
        self._kernels = RhscKernels(lib, n=n_u, nx=n_x) if lib is not None else None

    def _switch_size(self, step_s: float, n_u: int) -> None:
        """Store this size's structures, swap in those of (step_s, n_u) (built on first use),
        and seed the warm start with the current plan resampled onto the new grid (held past
        its end); the cached solver's duals are reset, as a fresh setup has them."""
        old_plan, old_step = self._prev_z[: self.n_u].copy(), self.step_s
        self._sizes[(self.step_s, self.n_u)] = {k: getattr(self, k) for k in self._SIZED}
        cached = self._sizes.get((step_s, n_u))
        if cached is None:
            self._build_size(step_s, n_u)
        else:
            for k, value in cached.items():
                setattr(self, k, value)
            self._prev_z[:] = 0.0
            if self._solver is not None:
                self._solver.reset_duals()
        index = np.floor(np.arange(n_u) * step_s / old_step + 1e-9).astype(int)
        self._prev_z[:n_u] = old_plan[np.minimum(index, old_plan.size - 1)]

    def _schedule(self, speed_mps: float) -> tuple[bool, float, int]:
        """(dynamic, step, N) that `set_speed(speed_mps)` would take, from the model in use."""
        cfg = self.cfg
        dynamic = cfg.dynamic_model(
            yaw_mode_damping(self.p, speed_mps=speed_mps), dynamic_now=self.dynamic
        )
        step_s, n_steps = cfg.horizon(
            dynamic=dynamic, yaw_frequency_radps=yaw_mode_frequency(self.p, speed_mps=speed_mps)
        )
        return dynamic, step_s, n_steps

    def horizon_for(self, speed_mps: float) -> tuple[float, int]:
        """The (step, N) that `set_speed(speed_mps)` would schedule, from the model in use."""
        return self._schedule(speed_mps)[1:]

    def rho_at(self, speed_mps: float) -> float:
        """The sliding coefficient per step at V (`RhscConfig.hold_manifold_distance`)."""
        cfg, v_s = self.cfg, self.manifold_speed_mps
        if not cfg.hold_manifold_distance or speed_mps <= v_s:
            return cfg.rho
        return cfg.rho ** (self.step_s * speed_mps / (cfg.prediction_step_s * v_s))

    def set_speed(self, speed_mps: float) -> None:
        """Schedule the model, step and N for V (`RhscConfig.dynamic_model`, `.horizon`) and
        rebuild the V-dependent matrices; P and A are then updated in place (a new size's
        solver is set up once)."""
        cfg = self.cfg
        self.speed_mps = speed_mps
        self.dynamic, step_s, n_steps = self._schedule(speed_mps)
        if (step_s, n_steps) != (self.step_s, self.n_u):
            self._switch_size(step_s, n_steps)
        n_u = self.n_u
        self.rho = self.rho_at(speed_mps)  # sel: s_i = rho e_i - e_{i+1} as rows over e_0..e_N
        sel = (self.rho * np.eye(n_u + 1) - np.eye(n_u + 1, k=1))[:n_u]
        self._model = discretise_zoh(
            error_model(self.p, speed_mps=speed_mps, dynamic=self.dynamic), dt_s=self.step_s
        )
        phi, gam, psi = prediction_matrices(self._model, n_u)
        c = error_weights(
            eta1_m=cfg.eta1_s * speed_mps, eta2_per_s=cfg.eta2_per_s, course_error=cfg.course_error
        )
        self._ms = (sel[:, :, None] * c[None, None, :]).reshape(n_u, -1)  # s = ms @ X
        self._phi, self._gam, self._psi = phi, gam, psi
        gs, gr = self._ms @ gam, gam[self._r_rows]
        self._gs, self._gr, self._gey = gs, gr, gam[self._ey_rows]
        hess = np.zeros((self.n_z, self.n_z))
        hess[:n_u, :n_u] = 2.0 * (
            gs.T @ gs + (cfg.w1 + cfg.w2) * gr.T @ gr + cfg.w_du * self._diff.T @ self._diff
        )
        hess[n_u:, n_u:] = 2.0 * cfg.w_slack * np.eye(n_u)
        eye = np.eye(n_u)
        a = np.zeros((5 * n_u + 1, self.n_z))
        a[:n_u, :n_u] = eye  # row blocks as in `_build_size`
        a[n_u : 2 * n_u, n_u:] = eye
        a[2 * n_u : 3 * n_u, :n_u] = self._diff
        a[3 * n_u : 4 * n_u, :n_u] = self._gey
        a[4 * n_u : 5 * n_u, :n_u] = self._gey
        a[3 * n_u : 4 * n_u, n_u:] = -eye
        a[4 * n_u : 5 * n_u, n_u:] = eye
        a[5 * n_u, :n_u] = gs[-1]
        self._build_maps(phi, gam, psi)
        if self._solver is None:
            self._solver = make_qp_solver(
                cfg, hess=hess, a=a, p_mask=self._p_mask, a_mask=self._a_mask
            )
        else:
            self._solver.set_matrices(hess, a)

    def _set_templates(self) -> None:
        """q, l and u with their speed- and state-independent entries, in the solver's
        infinity (each solve writes the state-dependent ones in place). Rebuilt when
        `max_angle` or `max_rate` is changed."""
        assert self._solver is not None
        cfg, n_u, inf = self.cfg, self.n_u, self._solver.infinity
        self._templates_for = (self.max_angle, self.max_rate)
        step = np.full(n_u, self.max_rate * self.step_s)
        step[0] = self.max_rate * cfg.control_period_s
        angle, big, zero = np.full(n_u, self.max_angle), np.full(n_u, inf), np.zeros(n_u)
        # the per-solve vectors, written in place: only the state-dependent entries change
        self._q = np.full(self.n_z, cfg.w_slack_linear)  # slacks: exact L1 plus quadratic
        self._lo = np.concatenate([-angle, zero, -step, -big, zero, [-inf]])  # `_build_size`
        self._hi = np.concatenate([angle, big, step, zero, big, [inf]])
        self._first_step = step[0]  # the rate limit around the previous command
        self._shifted = np.zeros(self.n_z)  # warm start: the plan shifted, slacks zero
        self._shift_index = np.minimum(np.arange(1, n_u + 1), n_u - 1)  # 1..N-1, N-1
        if self._kernels is not None:
            self._kernels.bind_vectors(self._q, self._lo, self._hi)

    def _build_maps(self, phi: np.ndarray, gam: np.ndarray, psi: np.ndarray) -> None:
        """The per-solve data as linear maps of v = [x0, exogenous (row-major), yaw-rate
        reference, previous command] (precomputed per speed, one product per solve): rows
        q_u (the plan's linear cost), e_y free response (the offset limits), s_{N-1} free
        response (the terminal constraint); and X = [Phi Psi Gamma] [x0, W, U]. A steering
        disturbance d adds to every command: its column of the maps (`_maps_d`, the maps
        applied to Gamma 1) is added only when d != 0; it is the last column of `_post_map`,
        which gives the states and the sliding values from [x0, W, U, d] in one product."""
        cfg, n_u = self.cfg, self.n_u
        free = np.hstack([phi, psi])  # h = free @ [x0, W]: the free response
        q_of_h = 2.0 * (self._gs.T @ self._ms)
        q_of_h[:, self._r_rows] += 2.0 * (cfg.w1 + cfg.w2) * self._gr.T
        n_v = free.shape[1] + n_u + 1
        maps = np.zeros((2 * n_u + 1, n_v))
        maps[:n_u, : free.shape[1]] = q_of_h @ free
        maps[:n_u, free.shape[1] : -1] = -2.0 * cfg.w1 * self._gr.T
        maps[:n_u, -1] = -2.0 * cfg.w_du * self._diff.T[:, 0]
        maps[n_u : 2 * n_u, : free.shape[1]] = free[self._ey_rows]
        maps[2 * n_u, : free.shape[1]] = self._ms[-1] @ free
        self._maps = maps
        ones = gam.sum(axis=1)  # the states' response to d on every command (Gamma 1)
        self._maps_d = np.concatenate((q_of_h @ ones, ones[self._ey_rows], [self._ms[-1] @ ones]))
        # after the solve, [states (row-major); sliding] = post @ [x0, W, U, d] in one product
        states_map = np.hstack([free, gam, ones[:, None]])
        self._post_map = np.vstack([states_map, self._ms @ states_map])
        if self._kernels is not None:
            self._kernels.bind_maps(maps=maps, maps_d=self._maps_d, post=self._post_map)

    def problem(
        self,
        *,
        x0: np.ndarray,
        speed_mps: float,
        curvature_1pm: np.ndarray,
        curvature_end_1pm: np.ndarray,
        bank_accel_mps2: np.ndarray,
        previous_command_rad: float,
        steer_disturbance_rad: float = 0.0,
    ) -> RhscProblem:
        """Assemble one horizon; rebuilds the model when the speed moved by > speed_tol."""
        v = max(float(speed_mps), self.cfg.min_speed_mps)
        if abs(v - self.speed_mps) > self.cfg.speed_tolerance_mps:
            self.set_speed(v)
        assert self._model is not None
        exogenous = np.empty((self.n_u, 2))
        exogenous[:, 0], exogenous[:, 1] = curvature_1pm, bank_accel_mps2
        return RhscProblem(
            x0=np.asarray(x0, dtype=float),
            model=self._model,
            exogenous=exogenous,
            yaw_rate_ref=self.speed_mps * np.asarray(curvature_end_1pm, dtype=float),
            previous_command_rad=float(previous_command_rad),
            eta1_m=self.cfg.eta1_s * self.speed_mps,
            eta2_per_s=self.cfg.eta2_per_s,
            course_error=self.cfg.course_error,
            rho=self.rho,
            steer_disturbance_rad=float(steer_disturbance_rad),
        )

    def solve(self, prob: RhscProblem) -> RhscSolution:
        """Solve one horizon; `ok` is False on a failed, non-finite or late solve."""
        t0, c0 = time.perf_counter(), time.thread_time()
        cfg, n_u = self.cfg, self.n_u
        assert self._solver is not None
        if self._templates_for != (self.max_angle, self.max_rate):
            self._set_templates()
        prev, d = prob.previous_command_rad, prob.steer_disturbance_rad
        q, lo, hi = self._q, self._lo, self._hi  # written in place (`_set_templates`)
        kernels = self._kernels
        if kernels is not None:
            kernels.vectors(
                x0=prob.x0, exogenous=prob.exogenous, yaw_rate_ref=prob.yaw_rate_ref,
                previous=prev, disturbance=d, first_step=self._first_step,
                max_offset=cfg.max_offset_m, terminal=cfg.terminal_sliding,
            )  # fmt: skip
        else:
            v = np.concatenate((prob.x0, prob.exogenous.ravel(), prob.yaw_rate_ref, (prev,)))
            data = self._maps.dot(v)  # q_u, free e_y, free s_{N-1} (`_build_maps`)
            if d != 0.0:
                data += d * self._maps_d
            q[:n_u] = data[:n_u]
            hey = data[n_u : 2 * n_u]
            lo[2 * n_u] = prev - self._first_step  # the rate limit around the previous command
            hi[2 * n_u] = prev + self._first_step
            np.subtract(-cfg.max_offset_m, hey, out=lo[4 * n_u : 5 * n_u])
            np.subtract(cfg.max_offset_m, hey, out=hi[3 * n_u : 4 * n_u])
            if cfg.terminal_sliding:
                lo[-1] = hi[-1] = -data[-1]
        self._solver.set_vectors(q, lo, hi)
        if self._solver.primal_warm_start:  # OSQP; DAQP starts from its working set
            shifted = self._shifted  # the plan shifted by one (its last command held), slacks 0
            self._prev_z.take(self._shift_index, out=shifted[:n_u])
            self._solver.warm_start(shifted)
        x, solved, status, iterations = self._solver.solve()
        # late on CPU time, not wall time (RhscConfig.time_budget_s): the same seed gives the
        # same run however loaded the machine is
        c1 = time.thread_time()
        late = c1 - c0 > cfg.time_budget_s
        plan = x[:n_u].copy()
        ok = solved and not late and all(map(math.isfinite, plan.tolist()))
        status = "late" if late else status
        if ok:
            self._prev_z = x.copy()
            if kernels is not None:
                post = kernels.post(plan, d)
            else:
                n_in = v.size - n_u - 1  # x0 and W, the start of v
                post = self._post_map.dot(np.concatenate((v[:n_in], plan, (d,))))
            n_states = post.size - n_u
            states, sliding = post[:n_states].reshape(n_u + 1, -1), post[n_states:]
        else:
            plan = np.full(n_u, np.nan)
            states = np.full((n_u + 1, prob.x0.size), np.nan)
            sliding = np.full(n_u, np.nan)
        return RhscSolution(
            steer_plan_rad=plan,
            states=states,
            sliding=sliding,
            status=status,
            ok=ok,
            iterations=iterations,
            solve_time_s=time.perf_counter() - t0,
            cpu_time_s=c1 - c0,
        )

    def reset_warm_start(self, plan: np.ndarray) -> None:
        """Seed the next warm start (after a fallback the shifted plan is the best guess)."""
        self._prev_z[: self.n_u] = plan
