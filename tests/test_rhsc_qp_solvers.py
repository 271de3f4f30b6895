"""The RHSC's two QP solvers (`control/rhsc_qp_solvers.py`) solve the same problem: DAQP (the
default) and OSQP give the same plans along a sequence of horizons with speed changes and a
horizon-size switch, and DAQP takes any row order with unit rows for its bounds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjdrive.control.lateral_models import LateralParams
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_qp_solvers import DaqpSolver, OsqpSolver
from mjdrive.control.rhsc_reference import RhscReference
from mjdrive.models.params import load_vehicle

LAT = LateralParams.from_vehicle(load_vehicle())


def _plans(solver: str, **config: object) -> list[tuple[np.ndarray, np.ndarray]]:
    """(plan, IPOPT's plan of the same problem) along `SPEEDS`, one reference per horizon size."""
    cfg = RhscConfig(qp_solver=solver, **config)
    qp = RhscQp(LAT, cfg, max_angle_rad=0.5, max_rate_radps=0.4)
    references: dict[tuple[float, int], RhscReference] = {}
    rng = np.random.default_rng(7)
    plans, previous = [], 0.0
    for speed in SPEEDS:
        step, n = qp.horizon_for(speed)
        prob = qp.problem(
            x0=rng.normal(0.0, [0.4, 0.02, 0.004, 0.02, 0.01, 0.1]),
            speed_mps=speed,
            curvature_1pm=np.full(n, rng.normal(0.0, 2e-3)),
            curvature_end_1pm=np.full(n, rng.normal(0.0, 2e-3)),
            bank_accel_mps2=np.full(n, rng.normal(0.0, 0.5)),
            previous_command_rad=previous,
        )
        sol = qp.solve(prob)
        assert sol.ok, (solver, speed, sol.status)
        previous = float(sol.steer_plan_rad[0])
        if (step, n) not in references:
            sized = dataclasses.replace(cfg, horizon_steps=n, prediction_step_s=step)
            references[step, n] = RhscReference(sized, max_angle_rad=0.5, max_rate_radps=0.4)
        plans.append((sol.steer_plan_rad, references[step, n].solve(prob).steer_plan_rad))
    return plans


# 46 m/s crosses into the dynamic rows (with `schedule_step` a finer step, N = 24) and back
SPEEDS = [25.0] * 5 + [25.5, 26.0, 30.0, 46.0, 46.0, 46.5, 30.0, 25.0, 12.0, 12.0]


@pytest.mark.parametrize(
    "config",
    [{}, {"terminal_sliding": True}, {"schedule_step": True}],
    ids=["default", "terminal", "schedule-step"],
)
def test_daqp_is_exact_and_osqp_within_its_tolerance(config):
    """Both against IPOPT on the same horizons (rate limits active in most): DAQP's active set
    is exact to its primal tolerance (measured: at most 2e-7 rad from IPOPT), OSQP's ADMM to
    its own (1e-6 on the scaled residuals; measured: median 6e-6, at most 4e-4 rad)."""
    daqp, osqp = _plans("daqp", **config), _plans("osqp", **config)
    if config.get("schedule_step"):
        assert {plan.size for plan, _ in daqp} == {12, 24}
    for (dense, ref), (admm, ref_admm) in zip(daqp, osqp, strict=True):
        np.testing.assert_allclose(dense, ref, atol=1e-6)
        np.testing.assert_allclose(admm, ref_admm, atol=1e-3)


def _bounded_qp() -> tuple[np.ndarray, ...]:
    """min 1/2 z'Hz + q'z with the bound rows last and out of order (DAQP reorders them)."""
    hess = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    a = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0],
                  [0.0, 1.0, 0.0]])  # fmt: skip
    q = np.array([-3.0, 1.0, -2.0])
    lo = np.array([1.0, -0.2, -0.3, -1.0, -1.0])
    hi = np.array([1.0, 0.2, 0.3, 1.0, 1.0])
    return hess, a, q, lo, hi


def test_daqp_reorders_rows_and_matches_osqp():
    hess, a, q, lo, hi = _bounded_qp()
    dense = DaqpSolver(hess=hess, a=a)
    admm = OsqpSolver(
        hess=hess, a=a, p_mask=np.triu(hess != 0.0), a_mask=a != 0.0, verbose=False,
        eps_abs=1e-10, eps_rel=1e-10, polishing=True,
    )  # fmt: skip
    for solver in (dense, admm):
        solver.set_vectors(q, lo, hi)
    x_dense, ok_dense, status, _ = dense.solve()
    x_admm, ok_admm, _, _ = admm.solve()
    assert ok_dense and ok_admm and status == "solved"
    np.testing.assert_allclose(x_dense, x_admm, atol=1e-7)
    assert x_dense.sum() == pytest.approx(1.0)  # the equality row (lo = hi)
    dense.reset_duals()  # a fresh working set gives the same solution
    np.testing.assert_allclose(dense.solve()[0], x_dense, atol=1e-12)


def test_daqp_reports_an_infeasible_problem():
    hess, a, q, lo, hi = _bounded_qp()
    dense = DaqpSolver(hess=hess, a=a)
    lo[0] = hi[0] = 5.0  # z_0 + z_1 + z_2 = 5 with |z_0|, |z_1| <= 1 and |z_2| <= 0.3
    dense.set_vectors(q, lo, hi)
    x, ok, status, _ = dense.solve()
    assert not ok and status.startswith("daqp exitflag -")


def test_daqp_needs_a_unit_row_per_variable():
    with pytest.raises(ValueError, match="every variable needs a unit row"):
        DaqpSolver(hess=np.eye(2), a=np.array([[1.0, 1.0], [1.0, 0.0]]))
