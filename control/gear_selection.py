"""Optimal gear selection (thesis section 5.3.3, Figs. 5.4-5.5).

The mixed-integer NLP is replaced, as in the thesis, by three NMPCs per step with the gear held
over the horizon: keep g, shift up g + 1, shift down g - 1. With J* their optimal costs,
dJ = J*_cand - J*_keep; the cheapest candidate wins only if dJ < -J_thr (hysteresis against
hunting). Feasibility: a downshift only if the engine speed after the shift is below 4000 rpm,
an upshift only if it stays above 800 rpm (the thesis does not say which speed is checked; the
post-shift speed w = v i_g(g +- 1) i_f / r_w is the one that matters). Only feasible and
successfully solved candidates compete. The chosen candidate's plan is what is applied, after
the follower's `refine` (the economic NMPC's further iterations for the applied gear only,
`sqp_iterations_applied`; the plan as solved otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_config import GearConfig
from mjdrive.control.acc_follower import NmpcFollower
from mjdrive.control.acc_nmpc import FollowState, NmpcPlan
from mjdrive.control.fuel_model import Driveline
from mjdrive.models.engine_map import RPM_PER_RADPS


@dataclass(frozen=True, slots=True)
class GearChoice:
    """The selected gear, the solve whose first move is applied, and the cost differences."""

    gear: int
    plan: NmpcPlan
    cost_keep: float
    delta_up: float  # J*_up - J*_keep (nan if not feasible or not solved)
    delta_down: float
    shifted: bool
    solve_time_s: float  # all candidate solves together
    solve_cpu_s: float


def feasible_gears(
    *, speed_mps: float, gear: int, driveline: Driveline, config: GearConfig
) -> tuple[int, ...]:
    """Candidates among g - 1, g, g + 1 whose post-shift engine speed is within the limits;
    the current gear is always kept as a candidate (it is engaged already)."""
    n = len(driveline.gear_ratios)
    out = []
    for cand in (gear - 1, gear, gear + 1):
        if not 1 <= cand <= n:
            continue
        rpm = driveline.engine_speed_radps(speed_mps, cand) * RPM_PER_RADPS
        ok_down = cand < gear and rpm < config.max_engine_speed_rpm
        ok_up = cand > gear and rpm > config.min_engine_speed_rpm
        if cand == gear or ok_down or ok_up:
            out.append(cand)
    return tuple(out)


def pulse_candidates(
    *, speed_mps: float, gear: int, driveline: Driveline, config: GearConfig
) -> tuple[tuple[int, int], ...]:
    """Candidates with a shift inside the plan (the economic NMPC's `gear_pulse_steps`):
    (g - 1, g) and (g - 2, g), a lower gear for a short pulse then back, and (g, g + 1), the
    current gear then one up; each first gear within the post-shift engine speed limits
    now, each second gear within them at the current speed."""
    n = len(driveline.gear_ratios)

    def rpm(g: int) -> float:
        return driveline.engine_speed_radps(speed_mps, g) * RPM_PER_RADPS

    out = []
    for first, then in ((gear - 1, gear), (gear - 2, gear), (gear, gear + 1)):
        if not (1 <= first <= n and 1 <= then <= n):
            continue
        if first < gear and not rpm(first) < config.max_engine_speed_rpm:
            continue
        if then > gear and not rpm(then) > config.min_engine_speed_rpm:
            continue
        out.append((first, then))
    return tuple(out)


def select_gear(
    *,
    follower: NmpcFollower,
    state: FollowState,
    lead_accel_mps2: np.ndarray,
    set_speed_mps: float,
    gear: int,
    config: GearConfig,
) -> GearChoice:
    """Solve the keep / up / down problems and pick the gear (section 5.3.3)."""
    driveline = follower.nmpc.fuel_model.driveline
    gears: tuple = feasible_gears(
        speed_mps=state.speed_mps, gear=gear, driveline=driveline, config=config
    )
    if getattr(follower.nmpc.config, "gear_pulse_steps", 0) > 0:
        gears += pulse_candidates(
            speed_mps=state.speed_mps, gear=gear, driveline=driveline, config=config
        )
    plans = follower.solve_gears(
        state=state,
        lead_accel_mps2=lead_accel_mps2,
        set_speed_mps=set_speed_mps,
        gears=gears,
    )
    keep = plans[gear]

    def delta(cand: int) -> float:
        plan = plans.get(cand)
        if plan is None or not plan.success or not keep.success:
            return float("nan")
        return plan.cost - keep.cost

    d_up, d_down = delta(gear + 1), delta(gear - 1)
    best, best_delta = gear, -config.cost_threshold
    others = (gear + 1, gear - 1, *(c for c in gears if isinstance(c, tuple)))
    for cand in others:
        d = delta(cand)
        if np.isfinite(d) and d < best_delta:
            best, best_delta = cand, d
    first = best[0] if isinstance(best, tuple) else best  # a schedule requests its first gear
    # the plans are compared as solved; only the applied one may get further iterations
    plans = {**plans, best: follower.refine(gear=best, plan=plans[best])}
    return GearChoice(
        gear=first,
        plan=plans[best],
        cost_keep=keep.cost,
        delta_up=d_up,
        delta_down=d_down,
        shifted=first != gear,
        solve_time_s=float(sum(p.solve_time_s for p in plans.values())),
        solve_cpu_s=float(sum(p.solve_cpu_s for p in plans.values())),
    )
