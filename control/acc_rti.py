"""The QP of one real-time iteration (issue 19), built once: qpOASES or OSQP through CasADi.

The economic NMPC (`control.acc_economic`) condenses its linear dynamics, so its QP has a
constant constraint matrix A and a Hessian whose sparsity never changes: a dense block on the
inputs (comfort plus the fuel model's curvature, which moves with the linearisation point) and
a diagonal on the slacks:

    min 1/2 z' H z + g' z   s.t.   lba <= A z <= uba,   lbx <= z <= ubx

The solver is created once with those sparsities (`casadi.conic`); each iteration passes the
new H, g and bounds and a primal/dual warm start. qpOASES (dense active set, default) hot-starts
from its previous working set, which is what a real-time iteration wants: consecutive QPs differ
little, and an active-set method then needs few or no working-set changes (Ferreau et al.,
qpOASES, 2014). OSQP (ADMM) is the alternative. No solver time limit: those are wall or process
clocks; the caller judges lateness on the thread's CPU time.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

QP_SOLVERS = ("qpoases", "osqp")


@dataclass(frozen=True, slots=True)
class QpResult:
    """Primal solution, duals of the rows and of the bounds, status and iterations; `ok` if
    the solver reports success and the solution is finite."""

    x: np.ndarray
    lam_a: np.ndarray
    lam_x: np.ndarray
    status: str
    iterations: int
    ok: bool


def _options(solver: str, *, eps: float, max_iter: int) -> dict:
    if solver == "qpoases":
        return {"printLevel": "none", "error_on_fail": False, "nWSR": max_iter, "sparse": False}
    if solver == "osqp":
        return {
            "error_on_fail": False,
            "warm_start_primal": True,
            "warm_start_dual": True,
            "osqp": {
                "verbose": False,
                "eps_abs": eps,
                "eps_rel": eps,
                "max_iter": max_iter,
                "polishing": True,
            },  # fmt: skip
        }
    raise ValueError(f"EconomicConfig.qp_solver must be one of {QP_SOLVERS}, got {solver!r}")


class RtiQp:
    """A parametric QP with fixed sparsity (dense leading `n_dense` block of H, diagonal
    elsewhere; A dense as given), solved by `solver`; set up once."""

    def __init__(self, *, a: np.ndarray, n_dense: int, solver: str, eps: float, max_iter: int):
        n_z = a.shape[1]
        pattern = np.eye(n_z)
        pattern[:n_dense, :n_dense] = 1.0
        self._h_sparsity = ca.sparsify(ca.DM(pattern)).sparsity()
        self._h_mask = pattern.astype(bool)  # symmetric: row-major = CasADi's column-major
        self._a = ca.sparsify(ca.DM(a))
        self._solver = ca.conic(
            "acc_rti",
            solver,
            {"h": self._h_sparsity, "a": self._a.sparsity()},
            _options(solver, eps=eps, max_iter=max_iter),
        )
        self.n_z, self.n_rows = n_z, a.shape[0]
        self.builds = 1  # the solver is created here and only here

    def solve(
        self,
        *,
        h: np.ndarray,
        g: np.ndarray,
        lba: np.ndarray,
        uba: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        warm: QpResult | None,
    ) -> QpResult:
        """One QP; `h` dense symmetric (only its pattern is read)."""
        args = {"h": ca.DM(self._h_sparsity, h[self._h_mask]), "g": g, "a": self._a,
                "lba": lba, "uba": uba, "lbx": lbx, "ubx": ubx}  # fmt: skip
        if warm is not None:
            args.update(x0=warm.x, lam_a0=warm.lam_a, lam_x0=warm.lam_x)
        sol = self._solver(**args)
        stats = self._solver.stats()
        x = np.asarray(sol["x"], dtype=float).ravel()
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(x)))
        return QpResult(
            x=x,
            lam_a=np.asarray(sol["lam_a"], dtype=float).ravel(),
            lam_x=np.asarray(sol["lam_x"], dtype=float).ravel(),
            status=str(stats.get("return_status", "")),
            iterations=int(stats.get("iter_count", -1)),
            ok=ok,
        )
