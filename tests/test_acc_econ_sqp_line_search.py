"""The economic NMPC's globalised SQP iteration (`sqp_line_search`, docs/acc.md "Does a QP
step lower the true cost?"): a QP step is taken only where the plan's true cost does not rise,
halved otherwise, refused if no halving lowers it; off by default, and recording the true
costs (`sqp_trace`) changes no plan."""

import dataclasses

import numpy as np
import pytest

from mjdrive.control.acc import Acc
from mjdrive.control.acc_config import AccConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.acc_nmpc import FollowState

STATE = FollowState(20.0, 0.0, 34.0, -1.5)  # closing on a front car that slows for 2 s
LEAD = np.r_[np.full(10, -0.5), np.zeros(20)]


def _econ(vehicle, **keys):
    params, engine_map = vehicle
    # no lateness check: a loaded machine's CPU time is not what is tested
    cfg = AccConfig(economic=EconomicConfig(max_solve_time_s=60.0, **keys))
    return Acc(params, cfg, "economic", engine_map=engine_map).economic


def _solve(econ, warm=None):
    return econ.solve_candidates(state=STATE, lead_accel_mps2=LEAD, warm_starts={5: warm})[5]


def _bent_qp(econ, start: np.ndarray, factor: float):
    """Make the QP's step from `start` `factor` times as long as the solver's."""
    real, n = econ._qp.solve, econ.config.horizon

    def bent(**kwargs):
        r = real(**kwargs)
        x = r.x.copy()
        x[:n] = start + factor * (r.x[:n] - start)
        return dataclasses.replace(r, x=x)

    econ._qp.solve = bent


def test_off_by_default_and_recording_changes_no_plan(vehicle):
    assert EconomicConfig().sqp_line_search is False
    plain = _solve(_econ(vehicle, sqp_iterations=2))
    traced_econ = _econ(vehicle, sqp_iterations=2)
    traced_econ.sqp_trace = []
    traced = _solve(traced_econ)
    np.testing.assert_array_equal(plain.inputs_mps2, traced.inputs_mps2)
    assert plain.cost == traced.cost
    (record,) = traced_econ.sqp_trace
    assert [it["alpha"][5] for it in record["iters"]] == [1.0, 1.0]
    # the recorded cost after the last iteration is the plan's own (true) cost
    assert record["iters"][-1]["taken"][5] == pytest.approx(traced.cost, abs=1e-9)


def test_a_step_that_lowers_the_true_cost_is_taken_in_full(vehicle):
    plain = _solve(_econ(vehicle, sqp_iterations=2))
    econ = _econ(vehicle, sqp_iterations=2, sqp_line_search=True)
    econ.sqp_trace = []
    searched = _solve(econ)
    (record,) = econ.sqp_trace
    befores = [record["start"][5], record["iters"][0]["taken"][5]]
    assert all(it["full"][5] <= b for it, b in zip(record["iters"], befores, strict=True))
    np.testing.assert_array_equal(plain.inputs_mps2, searched.inputs_mps2)


def test_a_step_that_raises_the_true_cost_is_halved(vehicle):
    first = _solve(_econ(vehicle))  # a plan to warm-start from
    start = first.warm_start.z[: first.inputs_mps2.size]
    econ = _econ(vehicle, sqp_line_search=True)
    _bent_qp(econ, start, 4.0)  # overshoots the step: the full step raises the true cost
    econ.sqp_trace = []
    plan = _solve(econ, first.warm_start)
    (record,) = econ.sqp_trace
    it = record["iters"][0]
    assert it["full"][5] > record["start"][5]
    assert it["alpha"][5] == 0.5 and it["taken"][5] <= record["start"][5]
    assert plan.cost == pytest.approx(it["taken"][5], abs=1e-9)
    full = _econ(vehicle)
    _bent_qp(full, start, 4.0)
    unsearched = _solve(full, first.warm_start)  # without the search: the full step
    assert unsearched.cost == pytest.approx(it["full"][5], abs=1e-9)


def test_a_step_no_halving_lowers_is_refused_and_the_iteration_stops(vehicle):
    first = _solve(_econ(vehicle))
    start = first.warm_start.z[: first.inputs_mps2.size]
    econ = _econ(vehicle, sqp_iterations=3, sqp_line_search=True, sqp_backtracks=1)
    _bent_qp(econ, start, -3.0)  # uphill: no shorter step is downhill either
    econ.sqp_trace = []
    plan = _solve(econ, first.warm_start)
    (record,) = econ.sqp_trace
    assert len(record["iters"]) == 1  # refused: the same linearisation, the same step
    assert record["iters"][0]["alpha"][5] == 0.0
    np.testing.assert_allclose(plan.inputs_mps2, start)  # the plan stays where it was
    assert plan.success and plan.cost == pytest.approx(record["start"][5], abs=1e-9)
    # the next step warm-starts from the plan applied, shifted by one step
    np.testing.assert_allclose(plan.warm_start.z[: start.size], np.append(start[1:], start[-1]))


def test_backtracks_must_not_be_negative():
    with pytest.raises(ValueError, match="EconomicConfig.sqp_backtracks"):
        EconomicConfig(sqp_backtracks=-1)
