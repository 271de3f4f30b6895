"""The RHSC problem in CasADi with IPOPT (thesis eq. 3.26, 3.36-3.42): a reference for the QP.

Formulated independently of `control.rhsc`'s condensing: states stay decision variables
(multiple shooting on the same discrete model), the model matrices and the horizon data are
parameters, so the NLP is built once and re-solved. Too slow for the 10 Hz loop on a small
CPU but exact to the solver tolerance; tests and `mjdrive bench` compare it with OSQP.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import RhscProblem, error_weights


@dataclass(frozen=True, slots=True)
class ReferenceSolution:
    steer_plan_rad: np.ndarray
    states: np.ndarray
    cost: float
    status: str
    ok: bool
    solve_time_s: float


class RhscReference:
    """IPOPT reference for `RhscQp`; same cost, limits, soft offset bound and terminal option."""

    def __init__(
        self,
        config: RhscConfig,
        *,
        max_angle_rad: float,
        max_rate_radps: float,
        horizon: tuple[float, int] | None = None,
    ) -> None:
        """`horizon` = (prediction step s, N), as `RhscQp.step_s`, `RhscQp.n_u` schedule them;
        the configured `prediction_step_s` x `horizon_steps` by default."""
        step_s, n = horizon or (config.prediction_step_s, config.horizon_steps)
        cfg, nx = config, 6
        self.cfg = cfg
        opti = ca.Opti()
        u = opti.variable(n)
        x = opti.variable(nx, n + 1)
        slack = opti.variable(n)
        self._p = {
            "x0": opti.parameter(nx),
            "a": opti.parameter(nx, nx),
            "b": opti.parameter(nx),
            "e": opti.parameter(nx, 2),
            "w": opti.parameter(2, n),
            "rref": opti.parameter(n),
            "uprev": opti.parameter(),
            "d": opti.parameter(),  # steering disturbance, added to each command
            "c": opti.parameter(1, nx),
            "rho": opti.parameter(),  # the horizon's sliding coefficient (RhscProblem.rho)
        }
        p = self._p
        opti.subject_to(x[:, 0] == p["x0"])
        for i in range(n):
            step = p["a"] @ x[:, i] + p["b"] * (u[i] + p["d"]) + p["e"] @ p["w"][:, i]
            opti.subject_to(x[:, i + 1] == step)
        err = p["c"] @ x  # e_0..e_N
        s = p["rho"] * err[0, :n] - err[0, 1:]
        r = x[3, 1:]
        du = ca.vertcat(u[0] - p["uprev"], u[1:] - u[:-1])
        cost = (
            ca.sumsqr(s)
            + cfg.w1 * ca.sumsqr(r.T - p["rref"])
            + cfg.w2 * ca.sumsqr(r)
            + cfg.w_du * ca.sumsqr(du)
            + cfg.w_slack * ca.sumsqr(slack)
            + cfg.w_slack_linear * ca.sum1(slack)
        )
        opti.minimize(cost)
        opti.subject_to(opti.bounded(-max_angle_rad, u, max_angle_rad))
        step0 = max_rate_radps * cfg.control_period_s
        step = max_rate_radps * step_s
        opti.subject_to(opti.bounded(-step0, du[0], step0))
        opti.subject_to(opti.bounded(-step, du[1:], step))
        opti.subject_to(slack >= 0)
        opti.subject_to(x[0, 1:].T - slack <= cfg.max_offset_m)
        opti.subject_to(x[0, 1:].T + slack >= -cfg.max_offset_m)
        if cfg.terminal_sliding:
            opti.subject_to(s[n - 1] == 0)
        opti.solver(
            "ipopt",
            {"print_time": False, "error_on_fail": False},
            {"print_level": 0, "sb": "yes", "tol": 1e-10, "hessian_constant": "yes"},
        )
        self._opti, self._u, self._x, self._cost = opti, u, x, cost

    def solve(self, prob: RhscProblem) -> ReferenceSolution:
        """Solve the horizon described by `prob` (the same data `RhscQp.solve` takes)."""
        t0 = time.perf_counter()
        opti, p, m = self._opti, self._p, prob.model
        opti.set_value(p["x0"], prob.x0)
        opti.set_value(p["a"], m.a)
        opti.set_value(p["b"], m.b[:, 0])
        opti.set_value(p["e"], m.e)
        opti.set_value(p["w"], prob.exogenous.T)
        opti.set_value(p["rref"], prob.yaw_rate_ref)
        opti.set_value(p["uprev"], prob.previous_command_rad)
        opti.set_value(p["d"], prob.steer_disturbance_rad)
        opti.set_value(p["rho"], prob.rho)
        c = error_weights(
            eta1_m=prob.eta1_m, eta2_per_s=prob.eta2_per_s, course_error=prob.course_error
        )
        opti.set_value(p["c"], c.reshape(1, -1))
        sol = opti.solve()
        stats = opti.stats()
        ok = bool(stats.get("success", False))
        return ReferenceSolution(
            steer_plan_rad=np.asarray(sol.value(self._u), dtype=float).ravel(),
            states=np.asarray(sol.value(self._x), dtype=float).T,
            cost=float(sol.value(self._cost)),
            status=str(stats.get("return_status", "unknown")),
            ok=ok,
            solve_time_s=time.perf_counter() - t0,
        )
