"""The thesis's car-following model (eq. 4.9-4.21) and the driver laws built on it and on IDM."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mjdrive.estimation.car_following import (
    CarFollowingParams,
    desired_acceleration,
    desired_acceleration_scalar,
    distance_gain_base,
    velocity_gain_base,
)
from mjdrive.world.car_following_laws import ConstantTimeGapAcc, IdmLaw, Stimulus, ThesisDriverLaw

P = CarFollowingParams()


def test_gain_schedules_stay_in_fig_4_4_ranges() -> None:
    v = np.linspace(0.0, 200.0 / 3.6, 201)
    k_d, k_v = distance_gain_base(P, v), velocity_gain_base(P, v)
    assert np.all((k_d > 0.0) & (k_d <= 0.4))
    assert np.all((k_v >= 0.29) & (k_v <= 0.32))
    assert k_d.max() - k_d.min() > 0.1  # k_d is scheduled, k_v nearly constant (Fig. 4.4)


def test_equilibrium_gives_zero_desired_acceleration() -> None:
    v = np.array([0.0, 10.0, 30.0])
    gap = P.standstill_gap_m + P.time_headway_s * v
    a = desired_acceleration(P, speed_mps=v, gap_m=gap, relative_speed_mps=0.0, lead_accel_mps2=0.0)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_negative_weighting_makes_closing_more_urgent() -> None:
    gap0 = P.standstill_gap_m + P.time_headway_s * 20.0
    kw = dict(speed_mps=20.0, lead_accel_mps2=0.0)
    too_far = desired_acceleration(P, gap_m=gap0 + 2.0, relative_speed_mps=0.0, **kw)
    too_close = desired_acceleration(P, gap_m=gap0 - 2.0, relative_speed_mps=0.0, **kw)
    assert too_close == pytest.approx(-P.distance_negative_weight * too_far)
    opening = desired_acceleration(P, gap_m=gap0, relative_speed_mps=1.0, **kw)
    closing = desired_acceleration(P, gap_m=gap0, relative_speed_mps=-1.0, **kw)
    assert closing == pytest.approx(-P.velocity_negative_weight * opening)


def test_aggressivity_factors_scale_their_terms_and_scalar_matches_vector() -> None:
    kw = dict(speed_mps=15.0, gap_m=20.0, relative_speed_mps=-1.5, lead_accel_mps2=0.5)
    base = desired_acceleration(P, **kw)
    only_dis = desired_acceleration(P, af_dis=2.0, af_vel=0.0, **kw) - 0.5 * P.accel_gain
    only_vel = desired_acceleration(P, af_dis=0.0, af_vel=2.0, **kw) - 0.5 * P.accel_gain
    assert base == pytest.approx(0.5 * (only_dis + only_vel) + 0.5 * P.accel_gain)
    for afd, afv in ((1.0, 1.0), (1.4, 0.7), (0.3, 2.5)):
        vec = desired_acceleration(P, af_dis=afd, af_vel=afv, **kw)
        assert desired_acceleration_scalar(P, af_dis=afd, af_vel=afv, **kw) == pytest.approx(vec)


def test_params_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="time_headway_s"):
        CarFollowingParams(time_headway_s=0.0)


def _drive(law, stimuli: list[Stimulus], dt: float) -> list[float]:
    return [law.acceleration(s, dt_s=dt) for s in stimuli]


def test_thesis_driver_reaction_delay_jerk_and_accel_limits() -> None:
    dt = 0.05
    law = ThesisDriverLaw(af_dis=1.0, af_vel=1.0, reaction_delay_s=0.4, jerk_max_mps3=2.0)
    gap_eq = P.standstill_gap_m + P.time_headway_s * 20.0
    stim = [
        Stimulus(time_s=k * dt, speed_mps=20.0, accel_mps2=0.0, gap_m=gap_eq,
                 lead_speed_mps=20.0 if k * dt < 1.0 else 10.0)  # leader speed drop at 1 s
        for k in range(80)
    ]  # fmt: skip
    a = np.array(_drive(law, stim, dt))
    t = dt * np.arange(80)
    assert np.all(a[t < 1.0 + 0.4 - 1.5 * dt] == 0.0)  # nothing before the reaction delay
    assert a[-1] < -1.0  # then it brakes
    assert np.max(np.abs(np.diff(a))) <= 2.0 * dt + 1e-12  # jerk limit
    hard = ThesisDriverLaw(reaction_delay_s=0.0, accel_min_mps2=-3.0, jerk_max_mps3=1e3)
    close = Stimulus(time_s=0.0, speed_mps=20.0, accel_mps2=0.0, gap_m=1.0, lead_speed_mps=0.0)
    out = [hard.acceleration(replace(close, time_s=k * dt), dt_s=dt) for k in range(100)]
    assert min(out) >= -3.0 - 1e-12 and out[-1] == pytest.approx(-3.0, abs=1e-3)


def test_idm_sign_fix_closing_leader_brakes_harder() -> None:
    idm = IdmLaw()
    base = dict(time_s=0.0, speed_mps=20.0, accel_mps2=0.0, gap_m=40.0)
    same = idm.acceleration(Stimulus(lead_speed_mps=20.0, **base), dt_s=0.1)
    closing = idm.acceleration(Stimulus(lead_speed_mps=15.0, **base), dt_s=0.1)
    opening = idm.acceleration(Stimulus(lead_speed_mps=25.0, **base), dt_s=0.1)
    assert closing < same < opening
    free = idm.acceleration(Stimulus(time_s=0.0, speed_mps=0.0, accel_mps2=0.0), dt_s=0.1)
    assert free == pytest.approx(idm.accel_max_mps2)


@pytest.mark.parametrize(
    "law", [ThesisDriverLaw(af_dis=1.4, af_vel=0.7), IdmLaw(), ConstantTimeGapAcc()]
)
def test_laws_never_push_a_stopped_car_backwards(law) -> None:
    stim = Stimulus(time_s=0.0, speed_mps=0.0, accel_mps2=0.0, gap_m=1.0, lead_speed_mps=0.0)
    for k in range(20):
        assert law.acceleration(replace(stim, time_s=0.05 * k), dt_s=0.05) >= 0.0


def test_law_validation() -> None:
    with pytest.raises(ValueError, match="af_dis"):
        ThesisDriverLaw(af_dis=0.0)
    with pytest.raises(ValueError, match="desired_speed_mps"):
        IdmLaw(desired_speed_mps=-1.0)
    assert math.isfinite(ThesisDriverLaw().commanded(Stimulus(0.0, 10.0, 0.0)))
