"""The further real-time iterations for the applied gear candidate only
(`EconomicConfig.sqp_iterations_applied`, `EconomicNmpc.refine`, called once by `select_gear`
after choosing; docs/acc.md "Two iterations for the applied gear only")."""

import dataclasses
import logging
from collections import Counter

import numpy as np
import pytest

from mjdrive.control.acc_config import AccConfig, GearConfig
from mjdrive.control.acc_economic import EconomicNmpc
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_follower import NmpcFollower
from mjdrive.control.acc_nmpc import FollowState
from mjdrive.control.acc_rti import QpResult
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.control.gear_selection import select_gear
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle

# closing on a front car that slows for 2 s, in 5th at 20 m/s: candidates 4, 5 and 6
STATE = FollowState(20.0, 0.0, 34.0, -1.5)
LEAD = np.r_[np.full(10, -0.5), np.zeros(20)]
GEARS = GearConfig(cost_threshold=0.1)


@pytest.fixture(scope="module")
def vehicle():
    params = load_vehicle("sedan")
    engine_map = load_engine_map(params.powertrain)
    return PlantFuelModel.from_params(params, engine_map), engine_map


def _follower(vehicle, **keys) -> NmpcFollower:
    """A follower of a fresh economic NMPC; no lateness check unless given (a loaded machine
    is no real-time target), the QP calls counted by solver memory (`qp_calls`)."""
    fuel_model, engine_map = vehicle
    keys.setdefault("max_solve_time_s", 60.0)
    cfg = AccConfig()
    econ = EconomicNmpc(config=EconomicConfig(**keys), gap=cfg.gap, limits=cfg.limits,
                        fuel_model=fuel_model, engine_map=engine_map, lq=cfg.lq)  # fmt: skip
    calls: Counter = Counter()
    solve = econ._qp.solve

    def counting(**kwargs):
        calls[kwargs["slot"]] += 1
        return solve(**kwargs)

    econ._qp.solve = counting
    follower = NmpcFollower(econ)
    follower.qp_calls = calls  # type: ignore[attr-defined]
    return follower


def _select(follower: NmpcFollower, state: FollowState = STATE, gear: int = 5):
    return select_gear(follower=follower, state=state, lead_accel_mps2=LEAD,
                       set_speed_mps=25.0, gear=gear, config=GEARS)  # fmt: skip


def test_defaults_are_unchanged(vehicle):
    assert EconomicConfig().sqp_iterations_applied == 0
    follower = _follower(vehicle)
    plans = follower.solve_gears(state=STATE, lead_accel_mps2=LEAD, set_speed_mps=25.0,
                                 gears=(4, 5, 6))  # fmt: skip
    assert follower.refine(gear=5, plan=plans[5]) is plans[5]  # off: the plan as solved
    choice = _select(_follower(vehicle))
    assert choice.plan.success


def test_the_refinement_runs_for_the_applied_gear_only(vehicle):
    applied = _follower(vehicle, sqp_iterations_applied=2)
    choice = _select(applied)
    assert choice.plan.success
    others = [g for g in (4, 5, 6) if g != choice.gear]
    # one QP per candidate, one more for the chosen gear: 4 QPs, not 6
    assert applied.qp_calls == Counter({choice.gear: 2, others[0]: 1, others[1]: 1})
    both = _follower(vehicle, sqp_iterations=2)
    _select(both)
    assert both.qp_calls == Counter({4: 2, 5: 2, 6: 2})
    # the single-gear path (below the gear enumeration's speed) refines its one gear too
    single = _follower(vehicle, sqp_iterations_applied=3)
    plan = single.solve_gear(state=STATE, lead_accel_mps2=LEAD, set_speed_mps=25.0, gear=5)
    assert plan.success and single.qp_calls == Counter({5: 3})


def test_the_refined_plan_is_what_two_iterations_give_for_that_gear(vehicle):
    applied = _follower(vehicle, sqp_iterations_applied=2)
    both = _follower(vehicle, sqp_iterations=2)
    chosen = []
    for k in range(4):  # the same states into both: the chosen gear's history is the same
        state = FollowState(20.0 - 0.1 * k, -0.2, 34.0 - 0.3 * k, -1.5 + 0.1 * k)
        choice = _select(applied, state)
        plans = both.solve_gears(state=state, lead_accel_mps2=LEAD, set_speed_mps=25.0,
                                 gears=(4, 5, 6))  # fmt: skip
        chosen.append(choice.gear)
        ref = plans[choice.gear]
        assert choice.plan.success and ref.success
        np.testing.assert_allclose(choice.plan.inputs_mps2, ref.inputs_mps2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(choice.plan.gap_m, ref.gap_m, rtol=0, atol=1e-9)
        assert choice.plan.cost == pytest.approx(ref.cost, rel=1e-12)
        assert choice.plan.iterations == ref.iterations
        np.testing.assert_allclose(choice.plan.warm_start.z, ref.warm_start.z, atol=1e-12)
    assert len(set(chosen)) == 1  # one gear kept throughout: the comparison above holds


def test_a_failed_or_late_refinement_falls_back_and_says_so(vehicle, caplog):
    follower = _follower(vehicle, sqp_iterations_applied=2)
    econ = follower.nmpc
    plans = follower.solve_gears(state=STATE, lead_accel_mps2=LEAD, set_speed_mps=25.0,
                                 gears=(4, 5, 6))  # fmt: skip
    cand = plans[5]
    n, counting = econ.config.horizon, econ._qp.solve

    def failing(**kwargs):
        return QpResult(np.full(econ._n_z, np.nan), np.zeros(1), np.zeros(1), "failed", 3, False)

    econ._qp.solve = failing
    with caplog.at_level(logging.WARNING, logger="mjdrive.control.acc_follower"):
        plan = follower.refine(gear=5, plan=cand)
    assert plan.success and np.all(np.isfinite(plan.inputs_mps2))
    np.testing.assert_array_equal(plan.inputs_mps2, cand.inputs_mps2)
    assert "refinement fell back to the candidate's plan: error: QP status failed" in plan.status
    assert plan.iterations == cand.iterations + 3
    assert any("refinement of gear 5 fell back" in r.message for r in caplog.records)
    assert follower._warm[5] is cand.warm_start  # the candidate's own guess for the next step
    # late: the candidate's and the refinement's CPU time together over the limit
    econ._qp.solve = counting
    late = dataclasses.replace(cand, solve_cpu_s=econ.config.max_solve_time_s)
    plan, reason = econ.refine(gear=5, plan=late)
    assert reason.startswith("late (") and "refinement fell back" in plan.status
    np.testing.assert_array_equal(plan.inputs_mps2, cand.inputs_mps2)
    # a plan of an earlier step is not refined against this step's terms
    econ.solve_candidates(state=FollowState(19.0, 0.0, 33.0, -1.0), lead_accel_mps2=LEAD,
                          warm_starts={5: None})  # fmt: skip
    plan, reason = econ.refine(gear=5, plan=cand)
    assert reason == "error: the plan is not of the step solved last" and plan.success
    assert plan.inputs_mps2.shape == (n,)


def test_a_failed_candidate_is_not_refined(vehicle):
    follower = _follower(vehicle, sqp_iterations_applied=2)
    plans = follower.solve_gears(state=STATE, lead_accel_mps2=LEAD, set_speed_mps=25.0,
                                 gears=(5,))  # fmt: skip
    failed = dataclasses.replace(plans[5], success=False, status="failed")
    calls = sum(follower.qp_calls.values())
    assert follower.refine(gear=5, plan=failed) is failed
    assert sum(follower.qp_calls.values()) == calls


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"sqp_iterations_applied": 1}, "sqp_iterations_applied must be 0 (off) or more than"),
        ({"sqp_iterations": 2, "sqp_iterations_applied": 2}, "more than sqp_iterations (2)"),
        ({"sqp_iterations_applied": -1}, "got -1"),
    ],
)
def test_bad_applied_iterations_are_refused(keys, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        EconomicConfig(**keys)
