"""The economic NMPC's wander-as-noise prediction and its in-plan gear shifts (issue 19):
`control.acc_wander` and `EconomicConfig.gear_pulse_steps`."""

import numpy as np

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig, GearConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_nmpc import FollowState
from mjdrive.control.acc_wander import LeadWander
from mjdrive.control.gear_selection import feasible_gears, pulse_candidates

WANDER = {"lead_wander_mps": 1.0, "lead_wander_accel_mps2": 0.8}


def _acc(vehicle, **economic) -> Acc:
    params, engine_map = vehicle
    cfg = AccConfig(set_speed_mps=30.0, economic=EconomicConfig(**economic))
    return Acc(params, cfg, "economic", engine_map=engine_map)


def _settled(config: EconomicConfig, mean_mps: float = 18.0) -> LeadWander:
    wander = LeadWander(config)
    for _ in range(200):  # 40 s at the mean speed
        wander.update(mean_mps, track_id=7)
    return wander


def test_off_by_default_and_the_prediction_passes_unchanged():
    wander = _settled(EconomicConfig())
    assert not wander.enabled
    seq = np.linspace(0.2, -0.1, 30)
    assert np.array_equal(wander.lead_accel(seq, 18.3, covered=11), seq)


def test_a_small_wander_is_predicted_to_return_to_the_mean():
    cfg = EconomicConfig(**WANDER, lead_revert_s=2.0)
    wander = _settled(cfg)
    wander.update(18.3, track_id=7)  # one sample 0.3 m/s above: the mean moves by 0.3 Ts / 5 s
    mean = 18.0 + 0.3 * cfg.sample_time_s / cfg.lead_mean_time_s
    a = wander.lead_accel(np.full(30, 0.2), 18.3, covered=11)
    assert np.all(a < 0.0) and np.all(np.diff(a) > 0.0)  # decelerating, less and less
    v = 18.3 + cfg.sample_time_s * np.cumsum(a)
    t = cfg.sample_time_s * np.arange(1, 31)
    np.testing.assert_allclose(v, mean + (18.3 - mean) * np.exp(-t / 2.0), atol=1e-12)


def test_after_the_preview_the_plan_is_kept_and_the_return_continues_it():
    cfg = EconomicConfig(**WANDER, lead_revert_s=2.0, lead_wander_after_preview=True)
    wander = _settled(cfg)
    preview = np.concatenate([np.full(20, 0.05), np.full(10, 0.05)])  # a V2V plan, 4 s
    a = wander.lead_accel(preview, 18.1, covered=20)
    np.testing.assert_array_equal(a[:20], preview[:20])  # the plan where it reaches
    v_end = 18.1 + cfg.sample_time_s * 20 * 0.05  # 18.3 m/s, 0.3 above the mean of 18
    v = v_end + cfg.sample_time_s * np.cumsum(a[20:])
    t = cfg.sample_time_s * np.arange(1, 11)
    np.testing.assert_allclose(v, 18.0 + 0.3 * np.exp(-t / 2.0), atol=1e-12)
    # a plan that covers the horizon, or ends far from the mean, is kept as it is
    assert np.array_equal(wander.lead_accel(preview, 18.1, covered=30), preview)
    fast = np.full(30, 0.6)  # 18.1 + 2.4 m/s at its end: not wander
    assert np.array_equal(wander.lead_accel(fast, 18.1, covered=20), fast)


def test_a_real_manoeuvre_keeps_its_prediction():
    cfg = EconomicConfig(**WANDER)
    wander = _settled(cfg)
    braking = np.full(30, -1.5)  # the prediction says it brakes: not wander
    assert np.array_equal(wander.lead_accel(braking, 18.2, covered=11), braking)
    far = np.zeros(30)  # 2 m/s above its mean: not wander either
    assert np.array_equal(wander.lead_accel(far, 20.0, covered=11), far)


def test_a_new_front_track_restarts_the_mean():
    wander = _settled(EconomicConfig(**WANDER))
    assert wander.update(12.0, track_id=8) == 12.0
    assert np.array_equal(wander.lead_accel(np.zeros(30), 12.0, covered=11), np.zeros(30))


def test_the_controller_holds_its_speed_through_a_wander(vehicle):
    """The front car runs 0.3 m/s above its mean: taking that at face value, the plan
    accelerates to follow it; predicting the return, it accelerates less."""
    gap = 5.0 + 1.665 * 18.0
    state = FollowState(18.0, 0.0, gap, 0.3)
    plans = []
    for economic in ({}, WANDER):
        acc = _acc(vehicle, weight_gap_inner=1.0, weight_corridor=10.0, corridor_below_s=0.02,
                   corridor_above_s=0.03, **economic)  # fmt: skip
        lead = np.zeros(30)
        if acc.wander is not None and acc.wander.enabled:
            for _ in range(200):
                acc.wander.update(18.0, track_id=1)
            acc.wander.update(18.3, track_id=1)
            lead = acc.wander.lead_accel(lead, 18.3, covered=11)
        plans.append(acc.economic.solve(state=state, lead_accel_mps2=lead, set_speed_mps=30.0,
                                        gear=6))  # fmt: skip
    plain, wander = plans
    assert plain.success and wander.success
    assert wander.inputs_mps2[0] < plain.inputs_mps2[0] - 0.02
    assert wander.speed_mps[-1] < plain.speed_mps[-1]


def test_pulse_schedules_shift_inside_the_plan(vehicle):
    acc = _acc(vehicle, gear_pulse_steps=5, weight_gap_inner=1.0, weight_corridor=10.0,
               corridor_below_s=0.02, corridor_above_s=0.03)
    nmpc = acc.economic
    assert np.array_equal(nmpc.schedule(6), np.full(30, 6))
    assert np.array_equal(nmpc.schedule((4, 6)), np.r_[np.full(5, 4), np.full(25, 6)])
    driveline, gear_cfg = nmpc.fuel_model.driveline, GearConfig()
    pulses = pulse_candidates(speed_mps=18.0, gear=6, driveline=driveline, config=gear_cfg)
    assert pulses == ((5, 6), (4, 6))  # no gear above 6th
    held = feasible_gears(speed_mps=18.0, gear=6, driveline=driveline, config=gear_cfg)
    state = FollowState(18.0, 0.0, 5.0 + 1.665 * 18.0 + 3.0, 1.0)  # behind and opening
    plans = nmpc.solve_candidates(state=state, lead_accel_mps2=np.zeros(30),
                                  warm_starts=dict.fromkeys(held + pulses))  # fmt: skip
    assert all(p.success for p in plans.values())
    # the full-load cap is the first gear's during the pulse: 6th cannot take what 4th can
    assert plans[6].inputs_mps2.max() <= nmpc._accel_cap(18.0, 6) + 1e-9
    assert plans[(4, 6)].inputs_mps2[:5].max() > nmpc._accel_cap(18.0, 6)


def test_without_pulses_the_candidates_are_the_thesis_three(vehicle):
    acc = _acc(vehicle)
    assert acc.economic.config.gear_pulse_steps == 0
    state = FollowState(18.0, 0.0, 5.0 + 1.665 * 18.0, 0.0)
    from mjdrive.control.gear_selection import select_gear

    seen = []
    solve = acc.follower.solve_gears

    def spy(**kw):
        seen.append(kw["gears"])
        return solve(**kw)

    acc.follower.solve_gears = spy  # type: ignore[method-assign]
    choice = select_gear(follower=acc.follower, state=state, lead_accel_mps2=np.zeros(30),
                         set_speed_mps=30.0, gear=5, config=acc.gear_config)  # fmt: skip
    assert seen == [(4, 5, 6)] and choice.gear in (4, 5, 6)


def test_a_speed_surplus_at_the_end_can_be_credited_less(vehicle):
    """`terminal_surplus_credit`: 1 is the linear term of eq. 5.8; below 1 a plan that ends
    faster than the front car is credited less for it, a deficit is priced as before."""
    tight = {"weight_gap_inner": 1.0, "weight_corridor": 10.0, "corridor_below_s": 0.02,
             "corridor_above_s": 0.03}  # fmt: skip
    linear = _acc(vehicle, **tight).economic
    half = _acc(vehicle, **tight, terminal_surplus_credit=0.5).economic
    assert linear._speed_credit(-0.4) == -0.4 and half._speed_credit(-0.4) == -0.2
    assert half._speed_credit(0.3) == linear._speed_credit(0.3) == 0.3
    # behind, accelerating, the front car 0.3 m/s faster: the linear credit lets the plan end
    # faster than the front car; crediting that surplus at half, it ends slower
    state = FollowState(18.0, 0.3, 5.0 + 1.665 * 18.0 + 1.0, 0.3)
    plans = [n.solve(state=state, lead_accel_mps2=np.zeros(30), set_speed_mps=30.0, gear=6)
             for n in (linear, half)]  # fmt: skip
    assert all(p.success for p in plans)
    assert plans[0].speed_mps[-1] > 18.3 and plans[1].speed_mps[-1] < plans[0].speed_mps[-1] - 0.05
