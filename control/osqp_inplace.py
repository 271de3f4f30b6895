"""An OSQP problem set up once and updated in place, without the Python interface's per-call
bookkeeping (osqp >= 1.0).

`osqp.OSQP.update` clips l and u to +-OSQP_INFTY and refreshes a cache for derivatives, and
`osqp.OSQP.solve` copies every info field into a fresh namespace: together about as much time as
OSQP's own ADMM iterations on the RHSC's 24-variable QP. This class calls the extension's solver
object (`OSQP._solver`) directly for the per-solve vector update, warm start and solve; the
matrix updates (rare: a speed change) go through the public interface. Callers give l and u
already within +-`infinity`. If the installed osqp lacks that object, the public calls are used
and this is logged once: the same results, more overhead.
"""

from __future__ import annotations

import logging

import numpy as np
import osqp
import scipy.sparse as sp

LOG = logging.getLogger(__name__)
_EXT_METHODS = ("update_data_vec", "warm_start", "solve", "info", "solution")


class InPlaceOsqp:
    """`InPlaceOsqp(P=..., q=..., A=..., l=..., u=..., **settings)`, as `osqp.OSQP.setup`."""

    def __init__(
        self,
        *,
        P: sp.csc_matrix,
        q: np.ndarray,
        A: sp.csc_matrix,
        l: np.ndarray,  # noqa: E741 (OSQP's name)
        u: np.ndarray,
        **settings: object,
    ) -> None:
        self.solver = osqp.OSQP()
        self.solver.setup(P=P, q=q, A=A, l=l, u=u, **settings)
        self.infinity = float(self.solver.constant("OSQP_INFTY"))
        ext = getattr(self.solver, "_solver", None)
        self._ext = ext if all(hasattr(ext, name) for name in _EXT_METHODS) else None
        if self._ext is None:
            LOG.warning(
                "osqp %s: no extension solver object; using the public update/solve calls",
                getattr(osqp, "__version__", "?"),
            )

    def update_vectors(self, *, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:  # noqa: E741
        """Replace q, l and u (l and u within +-`infinity`, float64, contiguous)."""
        if self._ext is not None:
            self._ext.update_data_vec(q=q, l=l, u=u)
        else:
            self.solver.update(q=q, l=l, u=u)

    def update_matrices(self, *, Px: np.ndarray, Ax: np.ndarray) -> None:
        """Replace the stored values of P (upper triangle) and A, same sparsity pattern."""
        self.solver.update(Px=Px, Ax=Ax)

    def warm_start(self, x: np.ndarray) -> None:
        """Warm-start the primal variables (the duals keep the previous solve's)."""
        if self._ext is not None:
            self._ext.warm_start(x, None)
        else:
            self.solver.warm_start(x=x)

    def solve(self) -> tuple[np.ndarray, int, str, int]:
        """Solve; returns (x, status value, status text, iterations)."""
        if self._ext is not None:
            self._ext.solve()
            info = self._ext.info
            return self._ext.solution.x, info.status_val, info.status, int(info.iter)
        res = self.solver.solve(raise_error=False)
        return res.x, res.info.status_val, res.info.status, int(res.info.iter)
