"""The QP of one real-time iteration (issue 19), built once: qpOASES or OSQP through CasADi.

The economic NMPC (`control.acc_economic`) condenses its linear dynamics, so its QP has a
constant constraint matrix A and a Hessian whose sparsity never changes: a dense block on the
inputs (comfort plus the fuel model's curvature, which moves with the linearisation point) and
a constant diagonal on the slacks:

    min 1/2 z' H z + g' z   s.t.   lba <= A z <= uba,   lbx <= z <= ubx

The solver is created once with those sparsities (`casadi.conic`) and A passed once. Each
iteration writes the new dense block, g and bounds into preallocated arrays that a
`casadi.FunctionBuffer` reads in place (no numpy-to-DM conversion per call: that conversion
cost more than qpOASES's own hot start). Each `slot` (the economic NMPC uses one per gear) is a
buffer with its own solver memory, so each gear's QP hot-starts from its own previous working
set (qpOASES, dense active set, default; Ferreau et al., qpOASES, 2014): consecutive QPs of one
gear differ little, and an active-set method then needs few or no working-set changes. OSQP
(ADMM) is the alternative; it uses the primal/dual warm start given. No solver time limit: those
are wall or process clocks; the caller judges lateness on the thread's CPU time.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mjdrive.control.solver_banner import banner_silenced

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


def _options(solver: str, *, eps: float, max_iter: int, posdef: bool) -> dict:
    if solver == "qpoases":
        opts = {"printLevel": "none", "error_on_fail": False, "nWSR": max_iter, "sparse": False}
        if posdef:  # qpOASES then skips its semi-definiteness handling (regularisation)
            opts["hessian_type"] = "posdef"
        return opts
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


class _Slot:
    """One solver memory and the arrays its FunctionBuffer reads and writes in place."""

    def __init__(self, solver: ca.Function, a_nz: np.ndarray, n_h: int, n_z: int, n_rows: int):
        with banner_silenced():  # a new qpOASES memory prints its licence banner
            self.buffer, self.trigger = solver.buffer()
        self.h = np.zeros(n_h)
        self.a = a_nz  # shared, constant
        self.g, self.lbx, self.ubx = np.zeros(n_z), np.zeros(n_z), np.zeros(n_z)
        self.lba, self.uba = np.zeros(n_rows), np.zeros(n_rows)
        self.x0, self.lam_x0, self.lam_a0 = np.zeros(n_z), np.zeros(n_z), np.zeros(n_rows)
        self.x, self.cost = np.zeros(n_z), np.zeros(1)
        self.lam_a, self.lam_x = np.zeros(n_rows), np.zeros(n_z)
        args = (self.h, self.g, self.a, self.lba, self.uba, self.lbx, self.ubx,
                self.x0, self.lam_x0, self.lam_a0)  # fmt: skip
        for i, arr in enumerate(args):  # conic inputs h, g, a, lba, uba, lbx, ubx, x0, ...
            self.buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate((self.x, self.cost, self.lam_a, self.lam_x)):
            self.buffer.set_res(i, memoryview(arr))


class RtiQp:
    """A parametric QP with fixed sparsity (dense leading `n_dense` block of H, the constant
    diagonal `diag` elsewhere; A dense as given), solved by `solver`; set up once."""

    def __init__(
        self,
        *,
        a: np.ndarray,
        n_dense: int,
        diag: np.ndarray,
        solver: str,
        eps: float,
        max_iter: int,
        posdef: bool = False,
    ):
        n_z = a.shape[1]
        if diag.shape != (n_z - n_dense,):
            raise ValueError(f"RtiQp diag must have {n_z - n_dense} entries, got {diag.shape}")
        pattern = np.eye(n_z)
        pattern[:n_dense, :n_dense] = 1.0
        h_sparsity = ca.sparsify(ca.DM(pattern)).sparsity()
        a_dm = ca.sparsify(ca.DM(a))
        with banner_silenced():  # qpOASES prints its licence banner here
            self._solver = ca.conic(
                "acc_rti",
                solver,
                {"h": h_sparsity, "a": a_dm.sparsity()},
                _options(solver, eps=eps, max_iter=max_iter, posdef=posdef),
            )
        # column-major nonzeros: the dense block's n_dense^2 first, then the diagonal's
        self._a_nz = np.asarray(a_dm.nonzeros(), dtype=float)
        self._diag = np.asarray(diag, dtype=float)
        self._n_block = n_dense * n_dense
        self.n_z, self.n_rows, self.n_dense = n_z, a.shape[0], n_dense
        self._slots: dict[int, _Slot] = {}
        self.builds = 1  # the solver is created here and only here

    def _slot(self, key: int) -> _Slot:
        slot = self._slots.get(key)
        if slot is None:  # a new solver memory (cold start), not a new solver
            slot = _Slot(self._solver, self._a_nz, self._n_block + self._diag.size,
                         self.n_z, self.n_rows)  # fmt: skip
            slot.h[self._n_block :] = self._diag
            self._slots[key] = slot
        return slot

    def solve(
        self,
        *,
        h_block: np.ndarray,
        g: np.ndarray,
        lba: np.ndarray,
        uba: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        warm: QpResult | None,
        slot: int = 0,
    ) -> QpResult:
        """One QP in solver memory `slot`; `h_block` the symmetric dense block of H."""
        s = self._slot(slot)
        s.h[: self._n_block] = h_block.ravel()  # symmetric: row-major = column-major
        s.g[:], s.lba[:], s.uba[:], s.lbx[:], s.ubx[:] = g, lba, uba, lbx, ubx
        if warm is not None:  # OSQP's warm start; qpOASES hot-starts from its working set
            s.x0[:], s.lam_x0[:], s.lam_a0[:] = warm.x, warm.lam_x, warm.lam_a
        s.trigger()
        stats = s.buffer.stats()
        x = s.x.copy()
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(x)))
        return QpResult(
            x=x,
            lam_a=s.lam_a.copy(),
            lam_x=s.lam_x.copy(),
            status=str(stats.get("return_status", "")),
            iterations=int(stats.get("iter_count", -1)),
            ok=ok,
        )
