"""The stack's adaptive lead estimator (`aggressivity-ukf-adaptive`): the ch. 4 UKF with the
front driver's time headway estimated (`estimation.lead_ukf_config.adaptive_config`), and why
the recorded-platoon venue uses it. A front car that holds its speed at a time gap shorter
than the base model's tau_h = 1.4 s (a recorded ACC follower keeps about 1 s) is seen by the
filter as printed as d_e < 0 all the time: eq. 4.21 commands braking that never comes, AF_dis
sits on its lower bound, and the Steps A-D prediction falls by 0.5-0.8 m/s over 2 s."""

from __future__ import annotations

import numpy as np
from bus_samples import sensor_sample

from mjdrive.estimation.lead_ukf_config import LeadUkfConfig, adaptive_config
from mjdrive.scenarios.config import builtin_components, resolve_scenario
from mjdrive.scenarios.stack import LeadPredictor, build_lead_estimator
from mjdrive.vehicle.bus import RadarSample, RadarTrack


def test_the_adaptive_name_builds_the_adaptive_filter() -> None:
    assert "aggressivity-ukf-adaptive" in builtin_components()["lead_estimator"]
    printed = build_lead_estimator("aggressivity-ukf")
    adaptive = build_lead_estimator("aggressivity-ukf-adaptive")
    assert isinstance(printed, LeadPredictor) and isinstance(adaptive, LeadPredictor)
    assert printed._ukf.config == LeadUkfConfig()
    assert adaptive._ukf.config == adaptive_config()
    assert adaptive._ukf.config.estimate_time_headway


def test_the_recorded_platoon_venue_uses_the_adaptive_filter() -> None:
    scenario = resolve_scenario("acc-traffic-platoon")
    assert scenario["stack"]["lead_estimator"] == "aggressivity-ukf-adaptive"


def _two_second_speed_drop(name: str, *, time_gap_s: float, seconds: float = 30.0) -> float:
    """Mean over the last 10 s of v_f(now) - v_f(now + 2 s) as predicted by Steps A-D, for a
    front car and its leader both at a constant 19.5 m/s, the front car `time_gap_s` behind
    (gap d0 + tau v with d0 = 4 m), seen through noisy radar tracks."""
    rng = np.random.default_rng(7)
    lead = build_lead_estimator(name)
    v, ego_gap, length = 19.5, 30.0, LeadUkfConfig().front_length_m
    gap_ff = 4.0 + time_gap_s * v
    drops = []
    for k in range(int(seconds / 0.05)):
        t = 0.05 * k
        front = RadarTrack(1, ego_gap + rng.normal(0, 0.1), rng.normal(0, 0.05),
                           rng.normal(0, 0.15), 0.0)  # fmt: skip
        ff = RadarTrack(2, ego_gap + length + gap_ff + rng.normal(0, 0.1), rng.normal(0, 0.05),
                        rng.normal(0, 0.15), 0.0)  # fmt: skip
        sample = sensor_sample(time_s=t, wheel_speed_mps=np.full(4, v), gear=6)
        _, predictions = lead.step(radar=RadarSample(t, front, ff), sample=sample)
        if predictions and t >= seconds - 10.0:
            p = predictions["car_following"]
            drops.append(float(p.speed_mps[0] - p.speed_at(2.0)))
    return float(np.mean(drops))


def test_a_short_time_gap_follower_is_not_predicted_to_brake() -> None:
    # the filter as printed: the fixed tau_h = 1.4 s makes a steady 1 s follower "too close"
    assert _two_second_speed_drop("aggressivity-ukf", time_gap_s=1.0) > 0.3  # 0.50 m/s
    # the adaptive filter learns the follower's own tau_h and predicts it holding its speed
    assert abs(_two_second_speed_drop("aggressivity-ukf-adaptive", time_gap_s=1.0)) < 0.15
    # and at the base model's own headway it agrees with the printed filter's steady state
    assert abs(_two_second_speed_drop("aggressivity-ukf-adaptive", time_gap_s=1.4)) < 0.15
