"""The RHSC's QP solvers behind one interface: DAQP (dense dual active set, the default) and
OSQP (ADMM, updated in place), chosen by `RhscConfig.qp_solver` (issue 15).

The RHSC's QP is small and dense (N commands and N slacks, 5N + 1 rows; 24 x 61 at N = 12),
and consecutive solves differ little. DAQP (Arnstrom, Bemporad and Axehill, IEEE TAC 67(8),
2022) keeps its working set and its LDL' factors between solves, so a solve whose active set
did not change is one iteration; OSQP runs at least one termination check (25 ADMM
iterations) every solve. Both solve the same problem: the RHSC states it once as
min 1/2 z'Pz + q'z s.t. lo <= A z <= hi, with +-`infinity` for an absent bound, and each
solver takes it in its own form. DAQP wants the simple bounds l <= z <= u of every variable
first: the rows of A that are unit rows e_j' (one per variable) are taken as those, found once
from the matrix, and the other rows are its general constraints. An equality (lo = hi) is a
row with equal bounds in both. Measured on lk-road (docs/speed.md, session 8): the plans of
both agree within 1e-8 rad; OSQP's tolerance is `RhscConfig.osqp_eps`, DAQP's is exact up to
its primal tolerance (1e-6 on a constraint).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from mjdrive.control.rhsc_config import RhscConfig

_DAQP_INFINITY = 1e30  # DAQP's own infinity (DAQP_INF)


def _csc_pattern(mask: np.ndarray) -> tuple[object, np.ndarray, np.ndarray]:
    """A CSC matrix with a fixed pattern, and the (row, col) of each stored entry in order."""
    import scipy.sparse as sp

    rows, cols = np.nonzero(mask)
    mat = sp.csc_matrix((np.ones(len(rows)), (rows, cols)), shape=mask.shape)
    mat.sort_indices()
    col_of = np.repeat(np.arange(mask.shape[1]), np.diff(mat.indptr))
    return mat, mat.indices.copy(), col_of


class RhscQpSolver(Protocol):
    """What `RhscQp` asks of a solver: data in, plan out, warm start across solves."""

    infinity: float
    primal_warm_start: bool  # whether `warm_start` uses the primal guess it is given

    def set_matrices(self, hess: np.ndarray, a: np.ndarray) -> None: ...
    def set_vectors(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None: ...
    def warm_start(self, z: np.ndarray) -> None: ...
    def reset_duals(self) -> None: ...
    def solve(self) -> tuple[np.ndarray, bool, str, int]: ...


class OsqpSolver:
    """OSQP on fixed sparsity patterns (`p_mask`: P's upper triangle, `a_mask`), set up once
    and updated in place (`control/osqp_inplace.py`)."""

    def __init__(
        self, *, hess: np.ndarray, a: np.ndarray, p_mask: np.ndarray, a_mask: np.ndarray,
        **settings: object,
    ) -> None:  # fmt: skip
        import osqp

        from mjdrive.control.osqp_inplace import InPlaceOsqp

        p_csc, self._p_rows, self._p_cols = _csc_pattern(p_mask)
        a_csc, self._a_rows, self._a_cols = _csc_pattern(a_mask)
        p_csc.data[:] = hess[self._p_rows, self._p_cols]
        a_csc.data[:] = a[self._a_rows, self._a_cols]
        self._n_c = n_c = a.shape[0]
        self.osqp = InPlaceOsqp(
            P=p_csc, q=np.zeros(a.shape[1]), A=a_csc, l=-np.ones(n_c), u=np.ones(n_c),
            **settings,
        )  # fmt: skip
        self.infinity = self.osqp.infinity
        self.primal_warm_start = True
        self._ok = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)

    def set_matrices(self, hess: np.ndarray, a: np.ndarray) -> None:
        """New values of P and A on the same patterns (a speed change)."""
        self.osqp.update_matrices(
            Px=hess[self._p_rows, self._p_cols], Ax=a[self._a_rows, self._a_cols]
        )

    def set_vectors(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        self.osqp.update_vectors(q=q, l=lo, u=hi)

    def warm_start(self, z: np.ndarray) -> None:
        self.osqp.warm_start(z)

    def reset_duals(self) -> None:
        self.osqp.solver.warm_start(y=np.zeros(self._n_c))

    def solve(self) -> tuple[np.ndarray, bool, str, int]:
        x, status_val, status, iterations = self.osqp.solve()
        return x, status_val in self._ok, status, iterations


class DaqpSolver:
    """DAQP's workspace (`daqp.Model`), set up once; its working set carries between solves."""

    infinity = _DAQP_INFINITY
    primal_warm_start = False  # it starts from its previous working set

    def __init__(self, *, hess: np.ndarray, a: np.ndarray) -> None:
        import daqp

        self._daqp = daqp
        n = a.shape[1]
        bound_rows = []
        for j in range(n):  # the unit row of variable j, if A has one
            unit = np.flatnonzero((a[:, j] == 1.0) & (np.count_nonzero(a, axis=1) == 1))
            bound_rows.append(int(unit[0]) if unit.size else -1)
        if min(bound_rows) < 0:
            raise ValueError("DaqpSolver: every variable needs a unit row of A (its bounds)")
        general = np.setdiff1d(np.arange(a.shape[0]), bound_rows)
        self._order = np.concatenate((bound_rows, general)).astype(int)  # DAQP's row order
        self._in_order = bool((self._order == np.arange(self._order.size)).all())
        self._general = general
        self._sense = np.zeros(self._order.size, dtype=np.int32)
        self._hess = hess.copy()
        self._a_general = np.ascontiguousarray(a[general])  # DAQP's general rows of A
        self._model = None  # set up by the first solve (`_setup`), with its vectors
        self._q = np.zeros(n)
        self._lo = np.zeros(self._order.size)
        self._hi = np.zeros(self._order.size)

    def set_matrices(self, hess: np.ndarray, a: np.ndarray) -> None:
        """New H and A (same bound rows: a speed change keeps the constraint structure)."""
        self._hess = hess.copy()
        self._a_general = np.ascontiguousarray(a[self._general])
        if self._model is not None:
            self._model.update(H=self._hess, A=self._a_general)

    def set_vectors(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        if self._model is not None and self._in_order:  # the RHSC's rows are DAQP's
            self._model.update(f=q, bupper=hi, blower=lo)  # DAQP copies them in
            return
        self._q[:] = q
        if self._in_order:
            self._lo[:], self._hi[:] = lo, hi
        else:
            lo.take(self._order, out=self._lo)
            hi.take(self._order, out=self._hi)
        if self._model is not None:
            self._model.update(f=self._q, bupper=self._hi, blower=self._lo)

    def warm_start(self, z: np.ndarray) -> None:
        """Nothing to do: DAQP starts from its previous working set."""

    def reset_duals(self) -> None:
        """Forget the working set (a new horizon size): the next solve sets up afresh."""
        self._model = None

    def _setup(self) -> None:
        self._model = self._daqp.Model()
        self._model.setup(self._hess, self._q, self._a_general, self._hi, self._lo, self._sense)

    def solve(self) -> tuple[np.ndarray, bool, str, int]:
        if self._model is None:
            self._setup()
        x, _, exitflag, info = self._model.solve()
        ok = exitflag >= 1  # 1 optimal, 2 soft optimal; < 0 infeasible, cycling, ...
        status = "solved" if ok else f"daqp exitflag {exitflag}"
        return np.asarray(x), ok, status, int(info["iterations"])


def make_qp_solver(
    config: RhscConfig, *, hess: np.ndarray, a: np.ndarray, p_mask: np.ndarray,
    a_mask: np.ndarray,
) -> RhscQpSolver:  # fmt: skip
    """The solver `config.qp_solver` names, set up on (hess, a)."""
    if config.qp_solver == "daqp":
        return DaqpSolver(hess=hess, a=a)
    return OsqpSolver(
        hess=hess, a=a, p_mask=p_mask, a_mask=a_mask, verbose=False, warm_starting=True,
        polishing=config.osqp_polish, eps_abs=config.osqp_eps, eps_rel=config.osqp_eps,
        max_iter=config.osqp_max_iter,  # no OSQP time_limit: it is wall time (RhscConfig)
    )  # fmt: skip
