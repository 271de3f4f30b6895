"""The NMPC's safe fallback chain and per-gear warm starts (issue 8: a failed or late solve
must never give a NaN command or a gap violation).

1. The NMPC's first move (eq. 5.19: only the first move is applied).
2. Else the previous successful plan shifted by the steps since it was solved (at most N - 1),
   accepted only if, re-simulated from the current state with the current prediction, it keeps
   d >= eta_min d_des (eq. 5.43).
3. Else a conservative gap-keeping law.
Every fallback is logged at WARNING.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_config import GapPolicy, Limits
from mjdrive.control.acc_nmpc import AccNmpc, FollowState, NmpcPlan, WarmStart

LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class FollowDecision:
    """The following controller's command and how it was obtained."""

    accel_mps2: float
    plan: NmpcPlan
    source: str  # "nmpc", "shifted" (previous plan) or "conservative" (gap-keeping law)
    solve: NmpcPlan | None  # the raw solve (None if none was attempted)


def conservative_accel(
    *, state: FollowState, lead_accel_mps2: float, gap: GapPolicy, limits: Limits
) -> float:
    """Fallback gap-keeping law: a PD law on the gap error and v_rel, and never less braking
    than the constant deceleration that stops the closing before the minimum gap."""
    d_err = state.gap_m - gap.desired_gap_m(state.speed_mps)
    pd = 0.1 * d_err + 0.6 * state.rel_speed_mps
    if state.rel_speed_mps < 0.0:
        room = max(state.gap_m - gap.min_gap_m(state.speed_mps), 0.5)
        pd = min(pd, min(lead_accel_mps2, 0.0) - state.rel_speed_mps**2 / (2.0 * room))
    return float(np.clip(pd, limits.accel_min_mps2, limits.accel_max_mps2))


class NmpcFollower:
    """Eq. 5.37-5.44 each step with the safe fallback chain: solve, else the previous plan
    shifted by one step (if it keeps the minimum gap under the current prediction), else the
    conservative law. Keeps one warm start per gear (section 5.3.3 solves several gears)."""

    def __init__(self, nmpc: AccNmpc) -> None:
        self.nmpc = nmpc
        self._warm: dict[int, WarmStart] = {}
        self._last_plan: NmpcPlan | None = None
        self._last_age = 0

    def reset(self) -> None:
        self._warm.clear()
        self._last_plan, self._last_age = None, 0

    def solve_gear(
        self, *, state: FollowState, lead_accel_mps2: np.ndarray, set_speed_mps: float, gear: int
    ) -> NmpcPlan:
        """One warm-started solve for a gear held over the horizon, the plan to apply: refined
        (`refine`) as the applied candidate, since it is the only one."""
        plan = self._solve_held(
            state=state, lead_accel_mps2=lead_accel_mps2, set_speed_mps=set_speed_mps, gear=gear
        )
        return self.refine(gear=gear, plan=plan)

    def _solve_held(
        self, *, state: FollowState, lead_accel_mps2: np.ndarray, set_speed_mps: float, gear: int
    ) -> NmpcPlan:
        plan = self.nmpc.solve(
            state=state,
            lead_accel_mps2=lead_accel_mps2,
            set_speed_mps=set_speed_mps,
            gear=gear,
            warm_start=self._warm.get(gear),
        )
        self._keep_warm(gear, plan)
        return plan

    def refine(self, *, gear: int | tuple[int, int], plan: NmpcPlan) -> NmpcPlan:
        """The plan to apply for the chosen gear: the NMPC's further iterations of the applied
        candidate if it has them (`EconomicNmpc.refine`, `sqp_iterations_applied`), which then
        warm-start that gear's next step; else the plan as it is. A refinement that falls back
        to the candidate's plan is logged at WARNING (its status says why)."""
        refine = getattr(self.nmpc, "refine", None)
        if refine is None:
            return plan
        refined, reason = refine(gear=gear, plan=plan)
        if reason is not None:
            LOG.warning("ACC NMPC refinement of gear %s fell back to its candidate's plan: %s",
                        gear, reason)  # fmt: skip
        self._keep_warm(gear, refined)
        return refined

    def solve_gears(
        self,
        *,
        state: FollowState,
        lead_accel_mps2: np.ndarray,
        set_speed_mps: float,
        gears: tuple[int, ...],
    ) -> dict[int, NmpcPlan]:
        """Warm-started solves for several gears, each held over the horizon: in one call if
        the NMPC solves candidates together (`EconomicNmpc.solve_candidates`), else one by
        one. Each gear keeps its own warm start."""
        batch = getattr(self.nmpc, "solve_candidates", None)
        if batch is None:
            return {
                g: self._solve_held(
                    state=state,
                    lead_accel_mps2=lead_accel_mps2,
                    set_speed_mps=set_speed_mps,
                    gear=g,
                )  # fmt: skip
                for g in gears
            }
        plans = batch(
            state=state,
            lead_accel_mps2=lead_accel_mps2,
            warm_starts={g: self._warm.get(g) for g in gears},
        )
        for g, plan in plans.items():
            self._keep_warm(g, plan)
        return plans

    def _keep_warm(self, gear: int, plan: NmpcPlan) -> None:
        if plan.warm_start is not None:
            self._warm[gear] = plan.warm_start
        else:
            self._warm.pop(gear, None)

    def decide(
        self, *, state: FollowState, lead_accel_mps2: np.ndarray, solve: NmpcPlan | None
    ) -> FollowDecision:
        """Apply a solve's first move, or fall back (logged) if it failed or was late."""
        if solve is not None and solve.success:
            self._last_plan, self._last_age = solve, 0
            return FollowDecision(float(solve.inputs_mps2[0]), solve, "nmpc", solve)
        n, gap = self.nmpc.config.horizon, self.nmpc.gap
        reason = "no solve" if solve is None else solve.status
        if self._last_plan is not None and self._last_age + 1 < n:
            self._last_age += 1
            prev = self._last_plan.inputs_mps2
            inputs = np.append(prev[self._last_age :], np.full(self._last_age, prev[-1]))
            shifted = self.nmpc.rollout(state=state, inputs=inputs, lead_accel_mps2=lead_accel_mps2)
            if np.all(shifted.gap_m[1:] >= gap.min_gap_m(shifted.speed_mps[1:])):
                LOG.warning(
                    "ACC NMPC fallback to shifted plan (age %d): %s", self._last_age, reason
                )
                return FollowDecision(float(inputs[0]), shifted, "shifted", solve)
        self._last_plan = None
        accel = conservative_accel(
            state=state, lead_accel_mps2=float(lead_accel_mps2[0]), gap=gap, limits=self.nmpc.limits
        )
        LOG.warning("ACC NMPC fallback to the conservative gap law: %s", reason)
        plan = self.nmpc.rollout(
            state=state, inputs=np.full(n, accel), lead_accel_mps2=lead_accel_mps2
        )
        return FollowDecision(accel, plan, "conservative", solve)
