"""LQ baseline ACC: gains, closed-loop stability, use of current gap and relative speed only."""

import numpy as np
import pytest

from mjdrive.control.acc_config import GapPolicy, Limits, LqConfig
from mjdrive.control.acc_lq import LqAcc, lq_gains


def _model(ts: float, th: float):
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([[-th * ts - 0.5 * ts * ts], [-ts]])
    return a, b


def test_gains_are_positive_and_the_loop_is_stable():
    gap = GapPolicy()
    g = lq_gains(
        weight_gap=0.05, weight_rel_speed=0.1, weight_input=1.0, gap=gap, sample_time_s=0.2
    )
    assert g.gap_1ps2 > 0.0 and g.rel_speed_1ps > 0.0
    a, b = _model(0.2, gap.time_gap_s)
    k = -np.array([[g.gap_1ps2, g.rel_speed_1ps]])
    assert np.max(np.abs(np.linalg.eigvals(a - b @ k))) < 1.0
    assert np.all(np.linalg.eigvalsh(g.cost_to_go) > 0.0)


def test_heavier_gap_weight_gives_a_stiffer_law():
    gap = GapPolicy()
    soft = lq_gains(
        weight_gap=0.05, weight_rel_speed=0.1, weight_input=1.0, gap=gap, sample_time_s=0.2
    )
    stiff = lq_gains(
        weight_gap=0.5, weight_rel_speed=0.1, weight_input=1.0, gap=gap, sample_time_s=0.2
    )
    assert stiff.gap_1ps2 > soft.gap_1ps2


def test_law_signs_equilibrium_and_saturation():
    lq = LqAcc(config=LqConfig(), gap=GapPolicy(), limits=Limits(), sample_time_s=0.2)
    v = 22.0
    d_des = float(GapPolicy().desired_gap_m(v))
    assert lq.accel_mps2(speed_mps=v, gap_m=d_des, rel_speed_mps=0.0) == pytest.approx(0.0)
    assert lq.accel_mps2(speed_mps=v, gap_m=d_des + 10, rel_speed_mps=0.0) > 0.0
    assert lq.accel_mps2(speed_mps=v, gap_m=d_des, rel_speed_mps=-2.0) < 0.0
    assert lq.accel_mps2(speed_mps=v, gap_m=5.0, rel_speed_mps=-20.0) == Limits().accel_min_mps2


def test_closed_loop_converges_after_a_gap_step():
    gap, ts = GapPolicy(), 0.2
    lq = LqAcc(config=LqConfig(), gap=gap, limits=Limits(), sample_time_s=ts)
    v, v_f, d = 22.0, 22.0, float(gap.desired_gap_m(22.0)) + 17.0  # Table 5.1's +17 m
    for _ in range(300):  # 60 s
        a = lq.accel_mps2(speed_mps=v, gap_m=d, rel_speed_mps=v_f - v)
        d += ts * (v_f - v) - 0.5 * ts * ts * a
        v += ts * a
    assert d - gap.desired_gap_m(v) == pytest.approx(0.0, abs=0.2)
    assert v == pytest.approx(v_f, abs=0.05)


def test_bad_weights_are_rejected():
    with pytest.raises(ValueError, match="weights"):
        lq_gains(
            weight_gap=0.0,
            weight_rel_speed=0.1,
            weight_input=1.0,
            gap=GapPolicy(),
            sample_time_s=0.2,
        )
