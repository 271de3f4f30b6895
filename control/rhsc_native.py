"""The RHSC's per-solve vector work in C: the QP's q, l, u from the horizon's data, and the
predicted states and sliding values from the plan (`control/rhsc.py`, `RhscQp.solve`).

Both are products with the maps `RhscQp._build_maps` precomputes per speed, followed by a
scatter into the solver's vectors: in numpy that is a dozen calls on arrays of 10-50 entries,
each paying numpy's dispatch, which at 10 Hz between the plant and the filters runs cache-cold.
Here each is one call. The arithmetic is the numpy path's, in the same order within each row
(sums left to right; BLAS may group differently, so the two agree to rounding, not bitwise:
`tests/test_rhsc_native.py`). Built by `vehicle.native_build`; without a compiler or with
`MJDRIVE_NO_NATIVE=1` the numpy path runs, announced once on stderr and recorded in a run's
metrics (`rhsc_kernels_compiled`).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mjdrive.vehicle.native_build import KernelLibrary

STEM = "rhsc_kernels"
SOURCE = r"""
/* v = [x0 (nx), W (2n, row-major), yaw-rate ref (n), previous command] (the caller writes all
   but the last entry); data = maps v + d maps_d: rows 0..n-1 q_u, n..2n-1 the e_y free
   response, 2n the terminal sliding value's. Rows of l, u (RhscQp._build_size): 2n the rate
   limit around the previous command, 3n..4n-1 e_y above (u), 4n..5n-1 e_y below (l), 5n the
   terminal s_N = 0. */
void rhsc_vectors(const double *maps, const double *maps_d, int n, int nx, double *v,
                  double prev, double d, double first_step, double max_offset, int terminal,
                  double *q, double *lo, double *hi)
{
    int nv = nx + 3 * n + 1;
    v[nv - 1] = prev;
    for (int r = 0; r <= 2 * n; ++r) {
        const double *row = maps + (long)r * nv;
        double s = 0.0;
        for (int j = 0; j < nv; ++j) s += row[j] * v[j];
        if (d != 0.0) s += d * maps_d[r];
        if (r < n) {
            q[r] = s;
        } else if (r < 2 * n) {
            lo[4 * n + r - n] = -max_offset - s;
            hi[3 * n + r - n] = max_offset - s;
        } else if (terminal) {
            lo[5 * n] = -s;
            hi[5 * n] = -s;
        }
    }
    lo[2 * n] = prev - first_step;
    hi[2 * n] = prev + first_step;
}

/* out = post z, z = [v[0..nx+2n-1], plan (n), d]: the states (row-major), then the sliding
   values. */
void rhsc_post(const double *post, int rows, int nx, int n, const double *v,
               const double *plan, double d, double *out)
{
    int n_in = nx + 2 * n, cols = n_in + n + 1;
    for (int r = 0; r < rows; ++r) {
        const double *row = post + (long)r * cols;
        double s = 0.0;
        for (int j = 0; j < n_in; ++j) s += row[j] * v[j];
        for (int j = 0; j < n; ++j) s += row[n_in + j] * plan[j];
        out[r] = s + row[cols - 1] * d;
    }
}
"""

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double


def _configure(lib: ctypes.CDLL) -> None:
    lib.rhsc_vectors.argtypes = [_P, _P, _I, _I, _P, _D, _D, _D, _D, _I, _P, _P, _P]
    lib.rhsc_vectors.restype = None
    lib.rhsc_post.argtypes = [_P, _I, _I, _I, _P, _P, _D, _P]
    lib.rhsc_post.restype = None


KERNELS = KernelLibrary(
    source=SOURCE, stem=STEM, component="the RHSC's vector work", configure=_configure
)


def library() -> ctypes.CDLL | None:
    """The compiled RHSC kernels (built once per process and source), or None; the first None
    is announced on stderr with its reason."""
    return KERNELS.get()


class RhscKernels:
    """The two kernels for one horizon size, with its buffers; `bind` the speed's maps and
    the solver's vectors before use. Pointers are taken once: per call only the inputs are
    copied into `v` (a numpy slice copy is a third of `ndarray.ctypes.data`'s cost)."""

    def __init__(self, lib: ctypes.CDLL, *, n: int, nx: int) -> None:
        self._vectors, self._post = lib.rhsc_vectors, lib.rhsc_post
        self.n, self.nx = n, nx
        self.v = np.zeros(nx + 3 * n + 1)  # [x0, W (row-major), yaw-rate ref, previous]
        self._x0, self._yaw_ref = self.v[:nx], self.v[nx + 2 * n : nx + 3 * n]
        self._w = self.v[nx : nx + 2 * n].reshape(n, 2)
        self._plan = np.zeros(n)
        self._vp, self._plan_p = self.v.ctypes.data, self._plan.ctypes.data
        self._maps: tuple[np.ndarray, ...] = ()
        self._out = np.zeros(0)
        self._vec_p = (0, 0, 0)

    def bind_maps(self, *, maps: np.ndarray, maps_d: np.ndarray, post: np.ndarray) -> None:
        """The speed's maps (`RhscQp._build_maps`), kept alive here while their pointers are."""
        n, nv = self.n, self.v.size
        if maps.shape != (2 * n + 1, nv) or maps_d.shape != (2 * n + 1,) or post.shape[1] != nv:
            raise ValueError(
                f"RhscKernels.bind_maps: maps {maps.shape}, maps_d {maps_d.shape}, post "
                f"{post.shape} do not fit N={n} with {self.nx} states"
            )
        self._maps = tuple(np.ascontiguousarray(a, dtype=float) for a in (maps, maps_d, post))
        self._map_p = tuple(a.ctypes.data for a in self._maps)
        if self._out.size != post.shape[0]:
            self._out = np.zeros(post.shape[0])
            self._out_p = self._out.ctypes.data

    def bind_vectors(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """The solver's q, l, u (`RhscQp._set_templates`), written in place by `vectors`."""
        for name, a in (("q", q), ("lo", lo), ("hi", hi)):
            if not (a.flags.c_contiguous and a.dtype == np.float64):
                raise ValueError(f"RhscKernels.bind_vectors: {name} must be contiguous float64")
        self._vec = (q, lo, hi)
        self._vec_p = (q.ctypes.data, lo.ctypes.data, hi.ctypes.data)

    def vectors(
        self, *, x0: np.ndarray, exogenous: np.ndarray, yaw_rate_ref: np.ndarray,
        previous: float, disturbance: float, first_step: float, max_offset: float,
        terminal: bool,
    ) -> None:  # fmt: skip
        """Write q_u and the state-dependent rows of l, u in place."""
        self._x0[:], self._w[...], self._yaw_ref[:] = x0, exogenous, yaw_rate_ref
        maps_p, maps_d_p, _ = self._map_p
        q_p, lo_p, hi_p = self._vec_p
        self._vectors(
            maps_p, maps_d_p, self.n, self.nx, self._vp, previous, disturbance, first_step,
            max_offset, 1 if terminal else 0, q_p, lo_p, hi_p,
        )  # fmt: skip

    def post(self, plan: np.ndarray, disturbance: float) -> np.ndarray:
        """A new array [states (row-major); sliding] for `plan`, with the last `vectors`' v."""
        self._plan[:] = plan
        self._post(
            self._map_p[2], self._out.size, self.nx, self.n, self._vp, self._plan_p,
            disturbance, self._out_p,
        )  # fmt: skip
        return self._out.copy()
