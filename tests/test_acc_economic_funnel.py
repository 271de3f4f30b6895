"""The economic NMPC's return funnel (issue 19): a gap error is priced by returning slower
than a comfortable critically damped return, not by its distance from the desired gap."""

import numpy as np
import pytest

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.control.acc_economic import return_path
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_nmpc import FollowState

TIGHT = {"weight_gap_inner": 0.5, "weight_corridor": 5.0, "corridor_below_s": 0.02,
         "corridor_above_s": 0.03}  # fmt: skip


def _nmpc(vehicle, **economic):
    params, engine_map = vehicle
    cfg = AccConfig(set_speed_mps=30.0, economic=EconomicConfig(**economic))
    return Acc(params, cfg, "economic", engine_map=engine_map).economic


def _inside_and_closing(gap_error_m: float = -2.0) -> FollowState:
    """20 m/s, `gap_error_m` from d_des (5 m + 1.665 s x 20 m/s) and 1 m/s faster."""
    return FollowState(20.0, 0.0, 5.0 + 1.665 * 20.0 + gap_error_m, -1.0)


def test_return_path_is_critically_damped_and_off_at_zero():
    cfg = EconomicConfig(corridor_return_s=2.0)
    from mjdrive.control.acc_config import GapPolicy

    gap = GapPolicy()
    state = _inside_and_closing()
    e = return_path(state, gap=gap, config=cfg)
    t = cfg.sample_time_s * np.arange(1, cfg.horizon + 1)
    np.testing.assert_allclose(e, (-2.0 + (-1.0 - 1.0) * t) * np.exp(-t / 2.0))
    # it overshoots with the closing speed, then returns monotonically
    low = int(np.argmin(e))
    assert e[low] < -2.0 and np.all(np.diff(e[low:]) > 0.0) and abs(e[-1]) < 0.3 * abs(e[low])
    off = return_path(state, gap=gap, config=EconomicConfig(corridor_return_s=0.0))
    assert np.array_equal(off, np.zeros(cfg.horizon))


def test_a_window_that_opens_inside_the_gap_brakes_comfortably(vehicle):
    """The tight corridor brakes hard for the distance outside; with the funnel the same
    weights return at the funnel's rate, and neither plan crosses the safety floor."""
    lead = np.zeros(30)
    state = _inside_and_closing()
    hard = _nmpc(vehicle, **TIGHT, corridor_return_s=0.0).solve(
        state=state, lead_accel_mps2=lead, set_speed_mps=30.0, gear=6
    )
    soft = _nmpc(vehicle, **TIGHT, corridor_return_s=2.0).solve(
        state=state, lead_accel_mps2=lead, set_speed_mps=30.0, gear=6
    )
    assert hard.success and soft.success
    assert hard.inputs_mps2.min() < soft.inputs_mps2.min() - 0.3
    assert soft.inputs_mps2.min() > -0.8
    for plan in (hard, soft):
        assert np.all(plan.gap_m >= 0.5 * (5.0 + 1.665 * plan.speed_mps) - 1e-6)


def test_the_funnel_only_shrinks_and_is_rebuilt_on_a_jump(vehicle):
    nmpc = _nmpc(vehicle, **TIGHT, corridor_return_s=2.0, corridor_reset_m=1.0)
    state = _inside_and_closing()
    lo0, hi0, pull0 = nmpc._step_funnel(state, fresh=True)
    assert np.all(hi0 == 0.0) and np.array_equal(pull0, lo0) and lo0.min() < -2.0
    again = nmpc._step_funnel(state, fresh=False)  # the same step, another gear
    assert all(np.array_equal(a, b) for a, b in zip(again, (lo0, hi0, pull0), strict=True))
    # the next step lags 0.5 m behind the funnel: the funnel does not widen with it
    lagging = FollowState(20.0, 0.0, state.gap_m - 0.2 - 0.5 + lo0[0] - (-2.0), -1.0)
    lo1, _, _ = nmpc._step_funnel(lagging, fresh=False)
    assert np.all(lo1[:-1] >= lo0[1:] - 1e-12)
    # a cut-in 10 m closer: rebuilt from the new state
    cut_in = FollowState(20.0, 0.0, state.gap_m - 10.0, -1.0)
    lo2, _, _ = nmpc._step_funnel(cut_in, fresh=False)
    assert lo2.min() < -10.0


@pytest.mark.slow
def test_the_funnel_keeps_the_safety_floor_on_a_cut_in_and_a_hard_brake(vehicle):
    """The cut-in of test_acc_economic with the funnel on: rebuilt on the jump, the floor
    holds, no NaN, no fallback."""
    from mjdrive.control.acc_sim import AccScenario, LeadEvent, simulate_acc

    params, engine_map = vehicle
    t = np.array([0.0, 8.0, 10.8, 1000.0])
    v = np.array([70.0, 70.0, 40.0, 40.0]) / 3.6
    scenario = AccScenario(lead_time_s=t, lead_speed_mps=v, initial_speed_mps=80.0 / 3.6,
                           initial_gap_m=None, duration_s=20.0,
                           events=(LeadEvent(1.0, 30.0),))  # fmt: skip
    cfg = AccConfig(set_speed_mps=80.0 / 3.6,
                    economic=EconomicConfig(**TIGHT, corridor_return_s=1.0))  # fmt: skip
    acc = Acc(params, cfg, "economic", engine_map=engine_map)
    trace = simulate_acc(acc=acc, scenario=scenario, engine_map=engine_map)
    lead = np.isfinite(trace.gap_m)
    assert np.all(np.isfinite(trace.accel_cmd_mps2)) and not np.any(trace.fallback)
    assert np.all(trace.gap_m[lead] >= cfg.gap.min_gap_m(trace.speed_mps[lead]))
