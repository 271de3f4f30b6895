"""How much fuel could any ACC save in a traffic window? A bound with the whole window known.

Given a reference run (the LQ ACC behind a front vehicle), `fuel_bound` solves the offline
optimal-control problem that an ACC with a perfect preview of the entire window would face:

    min over a_0..a_{N-1}   sum_k Ts m_f(v_k, a_k; g_k)          (eq. 5.4-5.10, the NMPC's model)
    v_{k+1} = v_k + Ts a_k
    d_{k+1} = d_k + Ts (v_f,k + v_f,k+1) / 2 - Ts v_k - Ts^2 a_k / 2
    (1/N) sum_k (d_k - d_des(v_k))^2 <= RMS gap error of the reference run squared
    v_N >= reference v_N,  d_N - d_des(v_N) >= reference end gap error  (no energy borrowed)
    a in [a_min, a_max], (a_k - a_{k-1}) / Ts in [j_min, j_max], a_{-1} = the reference's a_0

with the front vehicle's speed v_f and the reference run's gear g_k (held per step) taken as
given. The reference trajectory is scored with the same model, so `saving_pct` compares like with
like: it is the most any controller with this fuel model, this gap error and the whole future
known could save in the window. It uses the truth of a finished run (front speed, gaps), so it is
an evaluation, never a controller. The solver is IPOPT through CasADi's Opti.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mjdrive.control.acc_config import AccConfig, GapPolicy, Limits, NmpcConfig
from mjdrive.control.fuel_model import FuelModel, smooth_floor
from mjdrive.scenarios.trace import Trace

INPUT_REGULARISATION = 1e-3  # (m/s^2)^-2 g: keeps the optimum unique where fuel is flat
LIFT_OFF_MPS2 = -0.2  # a deceleration beyond this counts as having lifted off


def _first_below(accel: np.ndarray, ts: float) -> float:
    below = np.flatnonzero(accel < LIFT_OFF_MPS2)
    return ts * float(below[0]) if below.size else float("nan")


@dataclass(frozen=True, slots=True)
class FuelBound:
    """The optimum against the reference, both on the controller's fuel model."""

    reference_fuel_g: float
    optimum_fuel_g: float
    saving_pct: float
    reference_gap_rms_m: float
    optimum_gap_rms_m: float
    sample_time_s: float
    optimum_speed_mps: np.ndarray
    optimum_accel_mps2: np.ndarray
    lift_off_lead_s: float  # first a < LIFT_OFF_MPS2: reference time minus optimum time
    solver_status: str


def _fuel(model: FuelModel, nmpc: NmpcConfig, speed, accel, gear: int):
    """The fuel rate exactly as the NMPC's cost sees it (its floor and floor sharpness)."""
    rate = model.unadjusted_rate_gps(speed, accel, gear)
    return smooth_floor(rate, nmpc.fuel_floor_gps, nmpc.fuel_floor_gain_s_per_g)


def fuel_bound(
    *,
    speed_mps: np.ndarray,
    gap_m: np.ndarray,
    lead_speed_mps: np.ndarray,
    gear: np.ndarray,
    fuel_model: FuelModel,
    gap: GapPolicy,
    limits: Limits,
    sample_time_s: float,
    nmpc: NmpcConfig | None = None,
) -> FuelBound:
    """The bound for a reference run sampled every `sample_time_s` (arrays of length N + 1);
    `nmpc` supplies the fuel floor of the controller whose model is used (default settings)."""
    nmpc = nmpc or NmpcConfig()
    v_ref, d_ref, v_lead = (np.asarray(x, dtype=float) for x in (speed_mps, gap_m, lead_speed_mps))
    gears = np.maximum(np.asarray(gear, dtype=int), 1)
    n = v_ref.size - 1
    if n < 2 or not (v_ref.shape == d_ref.shape == v_lead.shape == gears.shape):
        raise ValueError("fuel_bound: speed, gap, lead speed and gear need one equal length >= 3")
    if not np.all(np.isfinite(np.concatenate([v_ref, d_ref, v_lead]))):
        raise ValueError("fuel_bound: the reference run must follow a front vehicle throughout")
    ts = float(sample_time_s)
    a_ref = np.diff(v_ref) / ts
    err_ref = d_ref - gap.desired_gap_m(v_ref)
    rms_ref = float(np.sqrt(np.mean(err_ref[1:] ** 2)))
    ref_fuel = float(
        sum(ts * _fuel(fuel_model, nmpc, v_ref[k], a_ref[k], int(gears[k])) for k in range(n))
    )  # fmt: skip

    opti = ca.Opti()
    u = opti.variable(n)
    v, d, cost, err2 = [float(v_ref[0])], [float(d_ref[0])], 0.0, 0.0
    for k in range(n):
        cost += ts * _fuel(fuel_model, nmpc, v[k], u[k], int(gears[k]))
        v.append(v[k] + ts * u[k])
        d.append(d[k] + ts * 0.5 * (v_lead[k] + v_lead[k + 1]) - ts * v[k] - 0.5 * ts * ts * u[k])
        err2 += (d[k + 1] - gap.desired_gap_m(v[k + 1])) ** 2
    regularisation = INPUT_REGULARISATION * ca.sumsqr(u)
    opti.minimize(cost + regularisation)
    opti.subject_to(err2 / n <= rms_ref**2)
    opti.subject_to(v[-1] >= v_ref[-1])
    opti.subject_to(d[-1] - gap.desired_gap_m(v[-1]) >= err_ref[-1])
    opti.subject_to(opti.bounded(limits.accel_min_mps2, u, limits.accel_max_mps2))
    jerk = (u - ca.vertcat(a_ref[0], u[:-1])) / ts
    opti.subject_to(opti.bounded(limits.jerk_min_mps3, jerk, limits.jerk_max_mps3))
    opti.set_initial(u, np.clip(a_ref, limits.accel_min_mps2, limits.accel_max_mps2))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 1000, "sb": "yes"})
    try:
        solution, status = opti.solve(), "Solve_Succeeded"
    except RuntimeError:  # infeasible or not converged: report the last iterate as such
        solution, status = opti.debug, str(opti.debug.stats()["return_status"])
    accel = np.asarray(solution.value(u), dtype=float).ravel()
    speed = v_ref[0] + ts * np.concatenate([[0.0], np.cumsum(accel)])
    optimum = float(solution.value(cost))
    err = np.array([float(solution.value(x)) for x in d[1:]]) - gap.desired_gap_m(speed[1:])
    return FuelBound(
        reference_fuel_g=ref_fuel,
        optimum_fuel_g=optimum,
        saving_pct=100.0 * (ref_fuel - optimum) / ref_fuel,
        reference_gap_rms_m=rms_ref,
        optimum_gap_rms_m=float(np.sqrt(np.mean(err**2))),
        sample_time_s=ts,
        optimum_speed_mps=speed,
        optimum_accel_mps2=accel,
        lift_off_lead_s=_first_below(a_ref, ts) - _first_below(accel, ts),
        solver_status=status,
    )


def trace_fuel_bound(trace: Trace, *, fuel_model: FuelModel, config: AccConfig) -> FuelBound:
    """`fuel_bound` for a recorded run (the scenario runner's trace), resampled to the NMPC's
    Ts, with the ACC's gap policy, bounds and fuel floor."""
    t = trace.time_s
    sample_time_s = config.nmpc.sample_time_s
    grid = np.arange(t[0], t[-1] + 1e-9, sample_time_s)

    def column(name: str) -> np.ndarray:
        return np.interp(grid, t, trace.column(name))

    gears = trace.column("truth/gear")
    valid = np.flatnonzero(gears >= 1)
    if valid.size == 0:
        raise ValueError("trace_fuel_bound: the run never engaged a gear")
    gears = np.where(gears >= 1, gears, gears[valid[0]])  # rows before the first step
    gear_index = np.searchsorted(t, grid).clip(0, t.size - 1)
    return fuel_bound(
        speed_mps=column("truth/speed_kph") / 3.6,
        gap_m=column("traffic/front_gap_m"),
        lead_speed_mps=column("traffic/front_speed_mps"),
        gear=gears[gear_index],
        fuel_model=fuel_model,
        gap=config.gap,
        limits=config.limits,
        sample_time_s=sample_time_s,
        nmpc=config.nmpc,
    )
