"""Fuel-efficiency following control: the NMPC of thesis eq. 5.11-5.44 in CasADi/IPOPT.

Model (eq. 5.26-5.36), state x = [v, a, j, d_rel, v_rel], input u (commanded acceleration),
disturbance a_f (the front vehicle's predicted acceleration). The discretisation is exact for the
actuator lag (eq. 5.13) and the kinematics under a zero-order-hold input (docs/acc.md), replacing
the thesis's mix of Euler (v) and constant-acceleration (d) forms:

    a+ = alpha a + (1 - alpha) u,        alpha = exp(-Ts / tau_a)        (5.14, exact ZOH)
    v+ = v + dv,   dv = u Ts + (a - u) c1,       c1 = tau_a (1 - alpha)   (5.32, exact)
    v_rel+ = v_rel + Ts a_f - dv                                         (5.36)
    d+ = d + Ts v_rel + Ts^2 a_f / 2 - u Ts^2 / 2 - (a - u) c2,
                                                 c2 = tau_a (Ts - c1)    (5.35, exact)
    j+ = (a+ - a) / Ts                                                   (5.34 with 5.15)

With Euler (alpha = 1 - Ts/tau) the thesis's (5.33)-(5.34) are recovered; no Ts is missing in
(5.34) once j is the backward difference. Cost eq. 5.37 over the predicted states 1..N plus two
terminal terms the thesis lacks (docs/acc.md): the LQ Riccati cost-to-go on [d_e, v_rel] and a
fuel credit for speed lost over the horizon (df/da of eq. 5.8). Constraints eq. 5.38-5.44:
input, acceleration and jerk hard; set speed, minimum gap and full-load torque soft with
exact-penalty slacks, so the NLP is always feasible. The solver is built once; each solve is
warm-started (primal and dual) from the shifted previous solution. The fallback chain for a
failed or late solve is `control.acc_follower`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mjdrive.control.acc_config import GapPolicy, Limits, NmpcConfig
from mjdrive.control.acc_lq import lq_gains
from mjdrive.control.fuel_model import FuelModel, smooth_floor
from mjdrive.models.engine_map import EngineMap

CREDIT_SMOOTHING_MPS = 0.2  # smooth max(x, 0) of the terminal fuel credit


@dataclass(frozen=True, slots=True)
class FollowState:
    """Current ego speed and acceleration, gap and v_rel = v_front - v_ego (SI); and the
    acceleration command applied last (nan: none yet), which the economic NMPC's command-rate
    term prices a change against."""

    speed_mps: float
    accel_mps2: float
    gap_m: float
    rel_speed_mps: float
    command_mps2: float = float("nan")


@dataclass(frozen=True, slots=True)
class WarmStart:
    """Primal and dual guess for the next solve: the last solution shifted by one step."""

    z: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


def _shift_blocks(v: np.ndarray, n: int, width: int, interleaved: bool) -> np.ndarray:
    """Shift a vector of `width` per-step blocks one step forward (last step repeated)."""
    m = v.reshape(n, width) if interleaved else v.reshape(width, n).T
    m = np.vstack([m[1:], m[-1:]])
    return m.ravel() if interleaved else m.T.ravel()


@dataclass(frozen=True, slots=True)
class NmpcPlan:
    """A predicted trajectory: inputs u_0..u_{N-1}; states at t = 0, Ts, .., N Ts."""

    time_s: np.ndarray
    inputs_mps2: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    jerk_mps3: np.ndarray
    gap_m: np.ndarray
    rel_speed_mps: np.ndarray
    lead_accel_mps2: np.ndarray
    cost: float
    status: str
    success: bool
    solve_time_s: float
    iterations: int
    warm_start: WarmStart | None = None
    solve_cpu_s: float = 0.0  # thread CPU time of the solve (wall time minus preemption)


def _step(cfg: NmpcConfig, x, u, a_f):
    """One step of the discrete model above; works on floats, numpy arrays and CasADi."""
    ts, tau = cfg.sample_time_s, cfg.actuator_lag_s
    alpha = float(np.exp(-ts / tau))
    # Exact integrals of a(t) = u + (a - u) exp(-t / tau) over the step: once (speed) and
    # twice (distance). They hold for any tau, also tau < Ts, where a linear-in-step a is poor.
    c1 = tau * (1.0 - alpha)
    c2 = tau * (ts - c1)
    v, a, _, d, vr = x
    a1 = alpha * a + (1.0 - alpha) * u
    dv = u * ts + (a - u) * c1
    v1 = v + dv
    vr1 = vr + ts * a_f - dv
    d1 = d + ts * vr + ts * ts * a_f / 2.0 - (u * ts * ts / 2.0 + (a - u) * c2)
    return (v1, a1, (a1 - a) / ts, d1, vr1)


def simulate_plan(
    cfg: NmpcConfig, state: FollowState, inputs, lead_accel
) -> tuple[np.ndarray, ...]:
    """Roll the model out from `state`: returns arrays (v, a, j, d, v_rel) of length N + 1."""
    x = (state.speed_mps, state.accel_mps2, 0.0, state.gap_m, state.rel_speed_mps)
    rows = [x]
    for u, af in zip(inputs, lead_accel, strict=True):
        x = _step(cfg, x, float(u), float(af))
        rows.append(x)
    return tuple(np.array(col, dtype=float) for col in zip(*rows, strict=True))


def _solver_options(config: NmpcConfig) -> dict:
    """IPOPT (interior point) or CasADi's SQP with its active-set QP `qrqp`."""
    if config.solver == "ipopt":
        return {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": config.max_iterations,
            # no IPOPT time limit: its clocks (wall, process CPU) move with the machine's load;
            # max_iter bounds the work and `solve` judges lateness on the thread's CPU time
            "ipopt.tol": 1e-6,
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-3,
        }
    if config.solver == "sqpmethod":
        return {
            "print_time": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "max_iter": config.max_iterations,
            "convexify_strategy": "regularize",
            "tol_pr": 1e-6,
            "tol_du": 1e-6,
            "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
            "error_on_fail": False,
        }
    raise ValueError(f"NmpcConfig.solver must be 'ipopt' or 'sqpmethod', got {config.solver!r}")


class AccNmpc:
    """The NLP of eq. 5.37-5.44 built once; `solve` fills in the parameters."""

    def __init__(
        self,
        *,
        config: NmpcConfig,
        gap: GapPolicy,
        limits: Limits,
        fuel_model: FuelModel,
        engine_map: EngineMap,
    ) -> None:
        self.config, self.gap, self.limits, self.fuel_model = config, gap, limits, fuel_model
        self.engine_map = engine_map
        n = config.horizon
        u = ca.SX.sym("u", n)
        s_gap = ca.SX.sym("s_gap", n)
        s_v = ca.SX.sym("s_v", n)
        s_t = ca.SX.sym("s_t", n)
        # v, a, d, v_rel, v_set, w/v ratio, eta, w_fuel, kappa, T_max, a_f[0..N-1]
        p = ca.SX.sym("p", 10 + n)
        v_set, ratio, eta, w_fuel, kappa, t_max = p[4], p[5], p[6], p[7], p[8], p[9]
        drive = fuel_model.driveline
        x = (p[0], p[1], 0.0, p[2], p[3])
        cost, g = 0.0, []
        for k in range(n):
            x = _step(config, x, u[k], p[10 + k])
            v, a, j, d, vr = x
            d_err = d - gap.desired_gap_m(v)
            torque = drive.road_load_n(v, a) / (ratio * eta)
            fuel = fuel_model.base_rate_gps(ratio * v, torque)
            cost += (
                config.weight_input * u[k] ** 2
                + config.weight_gap * d_err**2
                + config.weight_rel_speed * vr**2
                + w_fuel * smooth_floor(fuel, config.fuel_floor_gps, config.fuel_floor_gain_s_per_g)
                + config.slack_weight_linear * (s_gap[k] + s_v[k] + s_t[k])
                + config.slack_weight_quadratic * (s_gap[k] ** 2 + s_v[k] ** 2 + s_t[k] ** 2)
            )
            # eq. 5.38-5.43, plus full-load torque at the current engine speed (a 5.44 row)
            g += [
                a,
                j,
                d + s_gap[k] - gap.min_gap_m(v),
                v - s_v[k] - v_set,
                torque - s_t[k] - t_max,
            ]
        pm = (
            config.terminal_scale
            * lq_gains(
                weight_gap=config.weight_gap,
                weight_rel_speed=config.weight_rel_speed,
                weight_input=config.weight_input,
                gap=gap,
                sample_time_s=config.sample_time_s,
            ).cost_to_go
        )
        cost += pm[0, 0] * d_err**2 + 2.0 * pm[0, 1] * d_err * vr + pm[1, 1] * vr**2
        # Terminal fuel credit: speed the ego lacks at the horizon's end against the front
        # vehicle's predicted speed there costs the fuel to regain it at the marginal rate
        # kappa = df/da of eq. 5.8; speed above it is worth nothing (it is shed anyway).
        v_lead_end = p[0] + p[3] + config.sample_time_s * ca.sum1(p[10:])
        lacking = v_lead_end - v
        width = CREDIT_SMOOTHING_MPS
        shortfall = 0.5 * (lacking + ca.sqrt(lacking * lacking + width * width))
        cost += w_fuel * kappa * shortfall / config.sample_time_s
        nlp = {"x": ca.vertcat(u, s_gap, s_v, s_t), "p": p, "f": cost, "g": ca.vertcat(*g)}
        self._solver = ca.nlpsol("acc_nmpc", config.solver, nlp, _solver_options(config))
        lim = limits
        lbg = [lim.accel_min_mps2, lim.jerk_min_mps3, 0.0, -np.inf, -np.inf] * n
        ubg = [lim.accel_max_mps2, lim.jerk_max_mps3, np.inf, 0.0, 0.0] * n
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self._lbx = np.concatenate([np.full(n, lim.accel_min_mps2), np.zeros(3 * n)])
        self._ubx = np.concatenate([np.full(n, lim.accel_max_mps2), np.full(3 * n, np.inf)])

    def solve(
        self,
        *,
        state: FollowState,
        lead_accel_mps2: np.ndarray,
        set_speed_mps: float,
        gear: int,
        warm_start: WarmStart | None = None,
        fuel_weight: float | None = None,
    ) -> NmpcPlan:
        """Solve eq. 5.37-5.44 for the current state, the front vehicle's predicted
        accelerations a_f(0..N-1) and the gear held over the horizon (section 5.3.2)."""
        cfg, n = self.config, self.config.horizon
        lead = np.asarray(lead_accel_mps2, dtype=float)
        if lead.shape != (n,) or not np.all(np.isfinite(lead)):
            raise ValueError(f"lead_accel_mps2 must be {n} finite values, got {lead!r}")
        lim = self.limits
        a0 = float(np.clip(state.accel_mps2, lim.accel_min_mps2, lim.accel_max_mps2))
        state = FollowState(state.speed_mps, a0, state.gap_m, state.rel_speed_mps)
        drive = self.fuel_model.driveline
        w_fuel = cfg.weight_fuel if fuel_weight is None else float(fuel_weight)
        params = np.concatenate(
            [
                [state.speed_mps, a0, state.gap_m, state.rel_speed_mps, set_speed_mps],
                [drive.speed_ratio_1pm(gear), drive.efficiency_per_gear[gear - 1], w_fuel],
                [
                    self._marginal_fuel(state.speed_mps, gear),
                    self._full_load(state.speed_mps, gear),
                ],
                lead,
            ]
        )
        guess: dict[str, np.ndarray] = {"x0": np.concatenate([np.full(n, a0), np.zeros(3 * n)])}
        if warm_start is not None:
            guess = {"x0": warm_start.z, "lam_x0": warm_start.lam_x, "lam_g0": warm_start.lam_g}
        guess["x0"] = np.clip(guess["x0"], self._lbx, self._ubx)
        start, start_cpu = time.perf_counter(), time.thread_time()
        shifted = None
        try:
            sol = self._solver(
                p=params, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg, **guess
            )
            stats = self._solver.stats()
            status, success = str(stats["return_status"]), bool(stats["success"])
            iterations = int(stats.get("iter_count", -1))
            z = np.array(sol["x"]).ravel()
            inputs, cost = z[:n].copy(), float(sol["f"])
            shifted = WarmStart(
                z=_shift_blocks(z, n, 4, interleaved=False),
                lam_x=_shift_blocks(np.array(sol["lam_x"]).ravel(), n, 4, interleaved=False),
                lam_g=_shift_blocks(np.array(sol["lam_g"]).ravel(), n, 5, interleaved=True),
            )
        except RuntimeError as exc:  # CasADi raises on evaluation errors
            status, success, iterations = f"error: {exc}", False, -1
            inputs, cost = guess["x0"][:n].copy(), float("inf")
        elapsed, cpu = time.perf_counter() - start, time.thread_time() - start_cpu
        if cpu > cfg.max_solve_time_s:  # compute time, not wall time (NmpcConfig)
            status, success = f"late ({cpu * 1e3:.1f} ms CPU): {status}", False
        if not np.all(np.isfinite(inputs)) or not np.isfinite(cost):
            status, success = f"non-finite: {status}", False
            inputs = np.where(np.isfinite(inputs), inputs, 0.0)
        plan = self._plan(state, inputs, lead, cost, status, success, elapsed, iterations)
        return dataclasses.replace(plan, warm_start=shifted if success else None, solve_cpu_s=cpu)

    def _full_load(self, speed_mps: float, gear: int) -> float:
        """Full-load torque at the current engine speed (held over the horizon)."""
        w = max(self.fuel_model.driveline.engine_speed_radps(speed_mps, gear), 1.0)
        return float(np.asarray(self.engine_map.max_torque_nm(np.array([w])))[0])

    def _marginal_fuel(self, speed_mps: float, gear: int) -> float:
        """kappa = df/da at (v, 0) (eq. 5.8), g/s per m/s^2, zero when the engine would be
        on overrun at steady speed."""
        lin = self.fuel_model.linearise(speed_mps=max(speed_mps, 1.0), accel_mps2=0.0, gear=gear)
        if not self.config.terminal_fuel_credit or lin.rate_gps <= self.config.fuel_floor_gps:
            return 0.0
        return max(lin.d_da, 0.0)

    def rollout(
        self, *, state: FollowState, inputs: np.ndarray, lead_accel_mps2: np.ndarray
    ) -> NmpcPlan:
        """A plan for given inputs (used to vet the shifted previous plan)."""
        return self._plan(
            state,
            np.asarray(inputs, float),
            np.asarray(lead_accel_mps2, float),
            float("nan"),
            "rollout",
            True,
            0.0,
            0,
        )

    def _plan(self, state, inputs, lead, cost, status, success, elapsed, iterations) -> NmpcPlan:
        v, a, j, d, vr = simulate_plan(self.config, state, inputs, lead)
        ts = self.config.sample_time_s
        return NmpcPlan(
            time_s=ts * np.arange(self.config.horizon + 1),
            inputs_mps2=inputs,
            speed_mps=v,
            accel_mps2=a,
            jerk_mps3=j,
            gap_m=d,
            rel_speed_mps=vr,
            lead_accel_mps2=lead,
            cost=cost,
            status=status,
            success=success,
            solve_time_s=elapsed,
            iterations=iterations,
        )
