"""Braking-onset detection and the braking lead of sec. 5.4.3 (Fig. 5.11)."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.control.acc_evaluation import braking_lead_s, braking_onsets


def test_a_dithering_command_starts_one_braking_episode():
    t = 0.2 * np.arange(60)
    a = np.zeros_like(t)
    a[10:30] = -0.5
    a[14] = -0.05  # eases off for one step: still the same episode
    a[45:50] = -0.4  # released for 3 s before: a new episode
    assert braking_onsets(t, a) == (t[10], t[45])


def test_braking_lead_matches_each_lq_onset_to_the_nearest_nmpc_onset():
    assert braking_lead_s((19.6, 40.0), (18.2, 39.5)) == pytest.approx((1.4 + 0.5) / 2)
    assert np.isnan(braking_lead_s((19.6,), (30.0,)))
