"""The RHSC's horizon data and its prediction (thesis eq. 3.27-3.37): the problem one solve
takes (shared by `control/rhsc.py`'s QP and the IPOPT reference `control/rhsc_reference.py`),
its solution, the condensed prediction matrices, the control error's weights, the sliding
values, and the speed above which the sliding manifold holds its decay length (docs/
lane-keeping.md §7.5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.control.lane_error_model import ErrorModel
from mjdrive.control.lateral_models import LateralParams, yaw_mode_damping
from mjdrive.control.rhsc_config import RhscConfig


@dataclass(frozen=True, slots=True)
class RhscProblem:
    """One horizon's data, shared by the OSQP solver and the IPOPT reference.

    `exogenous` (N, 2) holds [kappa, g sin(bank)] over each prediction step, `yaw_rate_ref`
    (N,) is V kappa at the end of each step, `previous_command_rad` the last applied command.
    `steer_disturbance_rad` d is a measured road-wheel angle offset from the actuator model
    (the wheel sits at the actuator state + d), held over the horizon: with eq. 3.32 the wheel
    then follows delta' = (u + d - delta) / tau_s, an input disturbance (offset-free MPC).
    """

    x0: np.ndarray
    model: ErrorModel
    exogenous: np.ndarray
    yaw_rate_ref: np.ndarray
    previous_command_rad: float
    eta1_m: float
    eta2_per_s: float
    course_error: bool
    rho: float  # the sliding coefficient per step of this horizon (eq. 3.35)
    steer_disturbance_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class RhscSolution:
    """A solve's plan (N commands), predicted states (N+1, 6) and sliding values s_0..s_{N-1}."""

    steer_plan_rad: np.ndarray
    states: np.ndarray
    sliding: np.ndarray
    status: str
    ok: bool
    iterations: int
    solve_time_s: float  # wall clock: condensing, update and solve
    cpu_time_s: float  # this thread's CPU time to the end of the QP solve (the late check's)


def error_weights(*, eta1_m: float, eta2_per_s: float, course_error: bool) -> np.ndarray:
    """Row vector c with e = c x: eq. 3.33, or with e_psi + beta when `course_error`."""
    return np.array([1.0, eta1_m, eta1_m if course_error else 0.0, 0.0, 0.0, eta2_per_s])


def prediction_matrices(model: ErrorModel, horizon: int) -> tuple[np.ndarray, ...]:
    """Stacked x_0..x_N = Phi x0 + Gamma U + Psi W for a discrete model (condensing)."""
    n = model.a.shape[0]
    phi = np.zeros(((horizon + 1) * n, n))
    gam = np.zeros(((horizon + 1) * n, horizon))
    psi = np.zeros(((horizon + 1) * n, 2 * horizon))
    phi[:n] = np.eye(n)
    for i in range(1, horizon + 1):
        rows, prev = slice(i * n, (i + 1) * n), slice((i - 1) * n, i * n)
        phi[rows] = model.a @ phi[prev]
        gam[rows] = model.a @ gam[prev]
        gam[rows, i - 1] = model.b[:, 0]
        psi[rows] = model.a @ psi[prev]
        psi[rows, 2 * (i - 1) : 2 * i] = model.e
    return phi, gam, psi


def predict(problem: RhscProblem, plan: np.ndarray) -> np.ndarray:
    """States x_0..x_N under a steering plan (plain recursion, the model of eq. 3.37; the
    steering disturbance adds to each command)."""
    m, d = problem.model, problem.steer_disturbance_rad
    x = np.empty((len(plan) + 1, m.a.shape[0]))
    x[0] = problem.x0
    for i, u in enumerate(plan):
        x[i + 1] = m.a @ x[i] + m.b[:, 0] * (u + d) + m.e @ problem.exogenous[i]
    return x


def sliding_values(problem: RhscProblem, states: np.ndarray, rho: float) -> np.ndarray:
    """s_i = rho e_i - e_{i+1}, i = 0..N-1 (eq. 3.35)."""
    c = error_weights(
        eta1_m=problem.eta1_m, eta2_per_s=problem.eta2_per_s, course_error=problem.course_error
    )
    e = states @ c
    return rho * e[:-1] - e[1:]


def manifold_speed(p: LateralParams, config: RhscConfig) -> float:
    """V_s: the lowest speed at which the yaw mode's damping is below
    `dynamic_below_yaw_damping` (it falls monotonically with V; bisection to 1 mm/s), inf if
    none below 150 m/s."""
    threshold = config.dynamic_below_yaw_damping
    low, high = max(config.min_speed_mps, 0.1), 150.0
    if yaw_mode_damping(p, speed_mps=high) >= threshold:
        return math.inf
    if yaw_mode_damping(p, speed_mps=low) < threshold:
        return low
    while high - low > 1e-3:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if yaw_mode_damping(p, speed_mps=mid) >= threshold else (low, mid)
    return high
