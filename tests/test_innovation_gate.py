"""The innovation gate: a jump past it is a fault (rejected for the whole run), a drift past it
is a fast real change (accepted with the covariance inflated); in a UKF, a filter whose model
allows only a slow change follows a fast ramp with the gate and rejects a step fault."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.estimation.innovation_gate import InnovationGate
from mjdrive.estimation.ukf import VectorisedUkf

S = np.array([0.01, 0.01])  # predicted innovation variances (sigma 0.1)
R = np.array([0.008, 0.008])


def test_a_jump_past_the_gate_is_rejected_for_the_whole_run():
    gate = InnovationGate(2, gate_sigma=5.0)
    assert not gate.screen(np.array([0.05, 0.0]), S, R)[0].any()
    rejected, inflation = gate.screen(np.array([1.0, 0.0]), S, R)  # 0.5 -> 10 sigma in a step
    assert rejected.tolist() == [True, False] and inflation == 1.0
    for value in (1.02, 1.05, 1.1):  # still beyond, now changing slowly: the same fault
        rejected, inflation = gate.screen(np.array([value, 0.0]), S, R)
        assert rejected.tolist() == [True, False] and inflation == 1.0
    rejected, _ = gate.screen(np.array([0.1, 0.0]), S, R)  # back inside: the run ends
    assert not rejected.any()


def test_a_drift_past_the_gate_is_accepted_with_the_covariance_inflated():
    gate = InnovationGate(2, gate_sigma=5.0)
    inflations = []
    for value in np.arange(0.0, 0.8, 0.05):  # creeps past 5 sigma (0.5) by half a sigma a step
        rejected, inflation = gate.screen(np.array([value, 0.0]), S, R)
        # beyond the gate (from 0.55): rejected until it has stayed there drift_steps (5) steps
        assert rejected.tolist() == [0.5 < value < 0.74, False]
        inflations.append(inflation)
    assert inflations[:15] == [1.0] * 15  # inside the gate, then four rejected steps
    nu = 0.75  # the last innovation becomes one predicted sigma of S(lambda)
    assert inflations[-1] == pytest.approx((nu**2 - R[0]) / (S[0] - R[0]))
    assert gate.inflations == sum(i > 1.0 for i in inflations)


def test_beyond_the_gate_without_history_counts_as_a_fault_and_reset_forgets():
    gate = InnovationGate(1, gate_sigma=5.0)
    assert gate.screen(np.array([1.0]), S[:1], R[:1])[0].tolist() == [True]
    gate.reset()
    assert gate.screen(np.array([np.nan]), S[:1], R[:1])[0].tolist() == [False]
    assert gate.screen(np.array([1.0]), S[:1], R[:1])[0].tolist() == [True]


@pytest.mark.parametrize("kw", [{"gate_sigma": 1.0}, {"gate_sigma": 5.0, "max_inflation": 0.5}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ValueError, match="InnovationGate"):
        InnovationGate(2, **kw)


def _random_walk_filter() -> VectorisedUkf:
    """A level measured directly, modelled as a slow random walk (1e-3 per step)."""
    return VectorisedUkf(
        fx=lambda x, *, dt, inputs: x.copy(),
        hx=lambda x, *, inputs: x.copy(),
        x0=[0.0],
        P0=np.eye(1) * 1e-4,
        Q=np.eye(1) * 1e-6,
        R=np.eye(1) * 0.01**2,
        alpha=1.0,
        beta=2.0,
        kappa=0.0,
        measurement_names=("level",),
    )


def _run(truth: np.ndarray, measured: np.ndarray, gate: InnovationGate | None, sigma=None):
    ukf = _random_walk_filter()
    est = []
    for z in measured:
        ukf.predict(dt=0.02)
        ukf.update(np.array([z]), gate=gate, gate_sigma=sigma)
        est.append(ukf.x[0])
    return np.abs(np.array(est) - truth)


def test_the_ukf_follows_a_fast_ramp_and_rejects_a_step_fault():
    rng = np.random.default_rng(3)
    n = 400
    noise = 0.01 * rng.standard_normal(n)
    ramp = np.clip(np.arange(n) - 100, 0, 100) * 0.01  # 0 -> 1 over 100 steps, then held
    plain = _run(ramp, ramp + noise, None, sigma=5.0)  # the plain 5-sigma gate loses it
    gated = _run(ramp, ramp + noise, InnovationGate(1, gate_sigma=5.0))
    assert plain[-50:].mean() > 0.3
    assert gated[-50:].mean() < 0.02 and gated[100:200].max() < 0.2
    step = np.where(np.arange(n) >= 200, 1.0, 0.0)  # a bias step on a constant level
    faulted = _run(np.zeros(n), step + noise, InnovationGate(1, gate_sigma=5.0))
    assert faulted.max() < 0.02  # rejected: the level estimate never moves


def test_noise_beyond_the_gate_on_alternating_sides_is_rejected_not_inflated():
    """Noise larger than the filter assumes crosses the gate without staying on one side: a
    plain rejection, never a covariance inflation (x4 noise once inflated into divergence)."""
    gate = InnovationGate(1, gate_sigma=5.0)
    gate.screen(np.array([0.45]), S[:1], R[:1])
    for value in (0.55, 0.6, 0.58, 0.7, -0.2, 0.6, -0.1, 0.56):  # never 5 beyond on one side
        rejected, inflation = gate.screen(np.array([value]), S[:1], R[:1])
        assert rejected.tolist() == [abs(value) > 0.5] and inflation == 1.0
    assert gate.inflations == 0
