"""The RHSC's per-solve data from precomputed maps, and OSQP called through its extension
object: the same QP data and the same plans as the per-solve construction they replace."""

from __future__ import annotations

import logging

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from mjdrive.control import osqp_inplace
from mjdrive.control.lateral_models import LateralParams
from mjdrive.control.osqp_inplace import InPlaceOsqp
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.models.params import load_vehicle

LAT = LateralParams.from_vehicle(load_vehicle())


def _problem(qp: RhscQp, *, speed: float, k: int):
    n = qp.cfg.horizon_steps
    rng = np.random.default_rng(k)
    return qp.problem(
        x0=rng.normal(0.0, [0.5, 0.02, 0.005, 0.03, 0.01, 0.2]),
        speed_mps=speed,
        curvature_1pm=rng.normal(0.0, 2e-3, n),
        curvature_end_1pm=rng.normal(0.0, 2e-3, n),
        bank_accel_mps2=rng.normal(0.0, 0.5, n),
        previous_command_rad=float(rng.normal(0.0, 0.02)),
    )


def _reference_vectors(qp: RhscQp, prob) -> tuple[np.ndarray, ...]:
    """q, l, u as `RhscQp.solve` built them per solve before the maps (the previous code)."""
    cfg, n_u, inf = qp.cfg, qp.cfg.horizon_steps, np.inf
    h = qp._phi @ prob.x0 + qp._psi @ prob.exogenous.ravel()
    hs, hr, hey = qp._ms @ h, h[qp._r_rows], h[qp._ey_rows]
    d0 = np.zeros(n_u)
    d0[0] = prob.previous_command_rad
    q = np.full(qp.n_z, cfg.w_slack_linear)
    q[:n_u] = 2.0 * (
        qp._gs.T @ hs
        + cfg.w1 * qp._gr.T @ (hr - prob.yaw_rate_ref)
        + cfg.w2 * qp._gr.T @ hr
        - cfg.w_du * qp._diff.T @ d0
    )
    step = np.full(n_u, qp.max_rate * cfg.prediction_step_s)
    step[0] = qp.max_rate * cfg.control_period_s
    lo = np.concatenate(
        [np.full(n_u, -qp.max_angle), np.zeros(n_u), d0 - step, np.full(n_u, -inf),
         -cfg.max_offset_m - hey, [-inf]]
    )  # fmt: skip
    hi = np.concatenate(
        [np.full(n_u, qp.max_angle), np.full(n_u, inf), d0 + step, cfg.max_offset_m - hey,
         np.full(n_u, inf), [inf]]
    )  # fmt: skip
    if cfg.terminal_sliding:
        lo[-1] = hi[-1] = -hs[-1]
    big = qp._solver.infinity
    return q, np.maximum(lo, -big), np.minimum(hi, big)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
@pytest.mark.parametrize("terminal", [False, True])
def test_per_solve_data_equals_the_direct_construction(terminal, solver, monkeypatch):
    config = RhscConfig(terminal_sliding=terminal, qp_solver=solver)
    qp = RhscQp(LAT, config, max_angle_rad=0.5, max_rate_radps=0.4)
    seen = {}
    original = qp._solver.set_vectors

    def capture(q, lo, hi):
        seen.update(q=q.copy(), l=lo.copy(), u=hi.copy())
        original(q, lo, hi)

    monkeypatch.setattr(qp._solver, "set_vectors", capture)
    for k, speed in enumerate((25.0, 25.1, 12.0, 31.0)):
        prob = _problem(qp, speed=speed, k=k)
        sol = qp.solve(prob)
        assert sol.ok
        want = _reference_vectors(qp, prob)
        for got, ref in zip((seen["q"], seen["l"], seen["u"]), want, strict=True):
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
        states = (qp._phi @ prob.x0 + qp._gam @ sol.steer_plan_rad).reshape(13, -1)
        states += (qp._psi @ prob.exogenous.ravel()).reshape(13, -1)
        np.testing.assert_allclose(sol.states, states, rtol=1e-12, atol=1e-12)


def _small_qp():
    P = sp.csc_matrix(np.array([[4.0, 1.0], [0.0, 2.0]]))  # upper triangle
    A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
    return dict(P=P, q=np.array([1.0, 1.0]), A=A, l=np.array([1.0, 0.0, 0.0]),
                u=np.array([1.0, 0.7, 0.7]))  # fmt: skip


def _run(solver: InPlaceOsqp) -> list[tuple]:
    out = []
    for q in ([1.0, 1.0], [2.0, -1.0], [0.5, 3.0]):
        solver.update_vectors(
            q=np.array(q), l=np.array([1.0, 0.0, -solver.infinity]), u=np.array([1.0, 0.7, 0.7])
        )
        solver.warm_start(np.array([0.3, 0.7]))
        x, status_val, status, iters = solver.solve()
        out.append((x.copy(), status_val, status, iters))
    return out


def test_extension_calls_equal_the_public_interface(monkeypatch, caplog):
    settings = dict(verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=False)
    fast = _run(InPlaceOsqp(**_small_qp(), **settings))
    monkeypatch.setattr(osqp_inplace, "_EXT_METHODS", ("no_such_method",))
    with caplog.at_level(logging.WARNING, logger="mjdrive.control.osqp_inplace"):
        public_solver = InPlaceOsqp(**_small_qp(), **settings)
    assert "public update/solve calls" in caplog.text  # the fallback is announced
    public = _run(public_solver)
    for (x_fast, *info_fast), (x_public, *info_public) in zip(fast, public, strict=True):
        np.testing.assert_array_equal(x_fast, x_public)
        assert info_fast == info_public
        assert info_fast[0] == osqp.SolverStatus.OSQP_SOLVED
