"""The lane camera's preview (`LaneCamera.observe` without OpenDRIVE lanes) compiled: the 16
preview distances and the lane curvature there, in one call.

Why (issue 15): after its numpy was cut to one record lookup per profile, the preview was still
about twenty numpy calls on 16 values, the largest Python piece of the 20 Hz camera. The C is
the numpy path element by element in the same order: `linspace`'s ramp times the step (the last
point the horizon), the stations clipped to the road only near its ends, the plan view's knot
`kk + kd u` (`PlanView.curvature`), the lane's `kappa / max(1 - kappa tau, 1e-3)`, then the
marking's geodesic curvature `kappa_lane cos(phi) - tau phi_s^2` from the superelevation record
(`CubicProfile.values_and_slopes`); record lookups count the record starts after the first at or
below the station, NaN last, as numpy's `searchsorted`. Built by `vehicle.native_build` (no FMA),
so the preview is the same to the last bit; tests/test_camera_native.py holds both paths
together. Without the library (`MJDRIVE_NO_NATIVE=1`, no compiler) the numpy path runs,
announced once on stderr; roads whose plan view has curve objects (paramPoly3, poly3) and lanes
that follow OpenDRIVE lane records always take it.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from mjdrive.vehicle.native_build import KernelLibrary

STEM = "camera_preview"

SOURCE = r"""
#include <math.h>

typedef struct {
    const double *knots, *kk, *kd;  /* plan-view knots: station, curvature, curvature rate */
    const double *se_s, *se_c;      /* superelevation records: starts, (a, b, c, d) rows */
    double *out;                    /* n distances, then the n lane curvatures */
    double length, tau;             /* road length, lane centre offset */
    int n_knots, n_se, n, bank;     /* bank: the superelevation is not zero */
} PreviewArgs;

int preview_struct_size(void) { return (int)sizeof(PreviewArgs); }

/* numpy's searchsorted(v[1:m], x, side="right"): the record of x (NaN sorts last) */
static int record(const double *v, int m, double x) {
    if (x != x) return m - 1;
    int lo = 1, hi = m;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (v[mid] <= x) lo = mid + 1; else hi = mid;
    }
    return lo - 1;
}

void camera_preview(const PreviewArgs *a, double station, double horizon, double step) {
    int n = a->n;
    double *dist = a->out, *curv = a->out + n, length = a->length;
    int clip = !(station + 0.0 > 0.0 && station + horizon < length);
    for (int j = 0; j < n; ++j) {
        double d = j == n - 1 ? horizon : (double)j * step;
        double s = station + d;
        if (clip) s = s < 0.0 ? 0.0 : (s > length ? length : s);
        dist[j] = d;
        int i = record(a->knots, a->n_knots, s);
        double kappa = a->kk[i] + a->kd[i] * (s - a->knots[i]);
        double f = 1.0 - kappa * a->tau;
        double lane = kappa / ((f >= 1e-3 || f != f) ? f : 1e-3);
        if (a->bank) {
            int r = record(a->se_s, a->n_se, s);
            const double *c = a->se_c + 4 * r;
            double u = s - a->se_s[r];
            double phi = c[0] + u * (c[1] + u * (c[2] + u * c[3]));
            double phi_s = c[1] + u * (2.0 * c[2] + 3.0 * c[3] * u);
            lane = lane * cos(phi) - a->tau * (phi_s * phi_s);
        }
        curv[j] = lane;
    }
}
"""

_P = ctypes.c_void_p


class PreviewArgs(ctypes.Structure):
    """Mirror of the C `PreviewArgs`."""

    _fields_ = (
        [(name, _P) for name in ("knots", "kk", "kd", "se_s", "se_c", "out")]
        + [("length", ctypes.c_double), ("tau", ctypes.c_double)]
        + [(name, ctypes.c_int) for name in ("n_knots", "n_se", "n", "bank")]
    )




def _configure(lib: ctypes.CDLL) -> None:
    lib.camera_preview.argtypes = [ctypes.POINTER(PreviewArgs), *[ctypes.c_double] * 3]
    lib.camera_preview.restype = None
    lib.preview_struct_size.restype = ctypes.c_int
    if lib.preview_struct_size() != ctypes.sizeof(PreviewArgs):
        raise RuntimeError("camera preview kernel: ctypes mirror does not match the C")


KERNELS = KernelLibrary(
    source=SOURCE, stem=STEM, component="the lane camera's preview", configure=_configure
)


def library() -> ctypes.CDLL | None:
    """The preview library (`camera_preview`), or None (announced once)."""
    return KERNELS.get()


class CompiledPreview:
    """`preview(station, horizon)` -> (distances, lane curvature) of one road and lane centre
    offset, or None where the numpy path must run (a step that is not a positive finite
    number: `np.linspace`'s own cases)."""

    def __init__(self, lib: ctypes.CDLL, *, road, centre_offset_m: float, points: int) -> None:
        pv, se = road.plan_view, road.superelevation
        f64 = np.ascontiguousarray
        # the buffers the C reads, held here for the life of the pointers
        self._arrays = arrays = [
            f64(pv._ks, dtype=float),
            f64(pv._kk, dtype=float),
            f64(pv._kd, dtype=float),
            f64(se.s_m, dtype=float),
            f64(se.coefficients, dtype=float),
        ]
        self._out = np.empty((2, points))
        self.args = PreviewArgs(
            *(a.ctypes.data for a in arrays),
            self._out.ctypes.data,
            float(road.length_m),
            float(centre_offset_m),
            len(arrays[0]),
            len(arrays[3]),
            points,
            0 if se.is_zero else 1,
        )
        self._steps = points - 1
        self._call = lib.camera_preview
        self._pointer = ctypes.byref(self.args)

    def __call__(self, station_m: float, horizon_m: float) -> tuple[np.ndarray, np.ndarray] | None:
        step = horizon_m / self._steps if self._steps > 0 else 0.0
        if not (step > 0.0 and math.isfinite(step)):
            return None
        self._call(self._pointer, station_m, horizon_m, step)
        distances, curvature = self._out.copy()  # the preview's own arrays: views of one copy
        return distances, curvature


def preview_applies(*, road, lane) -> bool:
    """True where the compiled preview can stand for the numpy path: a plan view without
    curve objects and a lane without OpenDRIVE lane records."""
    plan_view = getattr(road, "plan_view", None)
    return lane.lanes is None and plan_view is not None and not plan_view._curve_knots


def compiled_preview(*, road, lane, points: int) -> CompiledPreview | None:
    """The compiled preview of `road` and `lane` (`vehicle.camera.LaneGeometry`), or None
    where the numpy path runs: lanes from OpenDRIVE records, plan-view curve objects, or no
    library (announced once). A stand-in road without a plan view (a test's, for the camera's
    noise or distances alone) has no preview to compile either."""
    if not preview_applies(road=road, lane=lane):
        return None
    lib = library()
    if lib is None:
        return None
    return CompiledPreview(lib, road=road, centre_offset_m=lane.centre_offset_m, points=points)


__all__ = [
    "SOURCE", "STEM", "CompiledPreview", "PreviewArgs", "compiled_preview", "library",
    "preview_applies",
]  # fmt: skip
