"""The ground truth's road projection in C: `Road.project`, the road angles and the road-plane
kinematics of `Plant.truth` in one call.

Why (docs/speed.md, "Plant wrapper"): with the body-frame arithmetic compiled
(`vehicle.readout_native`), a `truth()` call still cost about 45 us, 27 of them `Road.project`
in Python (a warm-started Newton iteration on the plan view, each step an 8-point
Gauss-Legendre pose) and most of the rest the road angles at the projected station.
`plant_truth_road` runs `plant_readout`, then `Road.project` (the foot point on the reference
line, then the 2-D Newton step on the banked cross-section), `PlanView.pose` and
`CubicProfile.value_and_slope` for the angles and the road normal
(`NativeReader._road_angles`), then `plant_truth_fill`: the Python formulas in the Python
operation order (`bisect_right`, the quadrature's node order, Python's `min`/`max`
semantics), built without FMA, so the truth is the Python path's to the last bit
(tests/test_plant_truth_native.py checks that on many points and roads).

It covers the roads whose surface is the reference-line construction alone: a `world.road.Road`
with a `PlanView` of lines, arcs and clothoids (no `world.planview_curves` pieces) and no
lateral surface (`Road.lateral`: crossfall, lane heights, shapes). Other roads keep the Python
projection (`pack_projection` returns None); the numbers are the same either way.
"""

from __future__ import annotations

import ctypes

import numpy as np

from mjdrive.world import planview
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road import Road

PROJECT_SOURCE = r"""
typedef struct {
    const double *ks, *kx, *ky, *kh, *kk, *kd;  /* plan-view knots (PlanView._*_list) */
    const double *gx, *gw;                      /* quadrature nodes and weights, 8 */
    const double *es, *erows, *ss, *srows;      /* elevation, superelevation: s, (a, b, c, d) */
    int nk, ne, ns, sup_zero;
    double length, s_guess;
    double res[5];                              /* station, offset, heading, bank, grade */
} ProjArgs;

int project_struct_size(void) { return (int)sizeof(ProjArgs); }

/* Python's bisect.bisect_right */
static int bisect_right(const double *a, int n, double x) {
    int lo = 0, hi = n;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (x < a[mid]) hi = mid; else lo = mid + 1;
    }
    return lo;
}

/* PlanView.pose: x, y, heading, curvature */
static void pv_pose(const ProjArgs *p, double s, double *x, double *y, double *h, double *k) {
    int i = bisect_right(p->ks, p->nk, s) - 1;
    i = i > 0 ? i : 0;
    i = i < p->nk - 1 ? i : p->nk - 1;
    double u = s - p->ks[i], h0 = p->kh[i], k0 = p->kk[i], dk = p->kd[i];
    double cx = 0.0, cy = 0.0;
    for (int j = 0; j < 8; ++j) {
        double v = u * p->gx[j];
        double th = h0 + v * (k0 + 0.5 * dk * v);
        cx += p->gw[j] * cos(th);
        cy += p->gw[j] * sin(th);
    }
    *x = p->kx[i] + u * cx;
    *y = p->ky[i] + u * cy;
    *h = h0 + u * (k0 + 0.5 * dk * u);
    *k = k0 + dk * u;
}

/* CubicProfile.value_and_slope */
static void cubic(const double *st, const double *rows, int n, double s, double *v, double *d1) {
    int i = bisect_right(st, n, s) - 1;
    i = i > 0 ? i : 0;
    i = i < n - 1 ? i : n - 1;
    const double *r = rows + 4 * i;
    double a = r[0], b = r[1], c = r[2], d = r[3], u = s - st[i];
    *v = a + u * (b + u * (c + u * d));
    *d1 = b + u * (2.0 * c + 3.0 * d * u);
}

static double py_max(double a, double b) { return b > a ? b : a; }  /* max(a, b) */
static double py_min(double a, double b) { return b < a ? b : a; }  /* min(a, b) */

/* Road.project(x, y, s_guess) for a road without lateral surface: res[0], res[1] */
static void road_project(ProjArgs *p, double x, double y) {
    double s = py_min(py_max(p->s_guess, -10.0), p->length + 10.0);
    double lat = 0.0, rx, ry, h, k;
    for (int it = 0; it < 50; ++it) {
        pv_pose(p, s, &rx, &ry, &h, &k);
        double ch = cos(h), sh = sin(h);
        double dx = x - rx, dy = y - ry;
        double along = dx * ch + dy * sh;
        lat = -dx * sh + dy * ch;
        double step = py_min(py_max(along / py_max(1.0 - k * lat, 0.1), -25.0), 25.0);
        s += step;
        if (fabs(step) < 1e-9) break;
    }
    double t = lat;
    if (!p->sup_zero) {
        for (int it = 0; it < 8; ++it) {
            pv_pose(p, s, &rx, &ry, &h, &k);
            double ch = cos(h), sh = sin(h), z, dz, phi, dphi;
            cubic(p->es, p->erows, p->ne, s, &z, &dz);
            cubic(p->ss, p->srows, p->ns, s, &phi, &dphi);
            double sg = dz / sqrt(1.0 + dz * dz);
            double a = -sg * sin(phi), b = cos(phi);
            double ex = a * ch - b * sh, ey = a * sh + b * ch;
            double fx = rx + t * ex - x, fy = ry + t * ey - y;
            if (fx * fx + fy * fy < 1e-22) break;
            double da = -sg * cos(phi) * dphi;
            double db = -sin(phi) * dphi;
            double ta = 1.0 + t * (da - b * k), na = t * (a * k + db);
            double sx = ta * ch - na * sh, sy = ta * sh + na * ch;
            double det = sx * ey - sy * ex;
            s -= (fx * ey - fy * ex) / det;
            t -= (sx * fy - sy * fx) / det;
        }
    }
    p->res[0] = s;
    p->res[1] = t;
}

/* plant_readout; Road.project of the body origin from s_guess; the road angles and normal of
   NativeReader._road_angles at the projected station; plant_truth_fill. */
void plant_truth_road(ReadArgs *a, ProjArgs *p) {
    plant_readout(a);
    road_project(p, a->out[11], a->out[12]);
    double station = p->res[0], rx, ry, heading, k, z, dz, bank, dbank;
    pv_pose(p, station, &rx, &ry, &heading, &k);
    cubic(p->es, p->erows, p->ne, station, &z, &dz);
    cubic(p->ss, p->srows, p->ns, station, &bank, &dbank);
    double grade = atan(dz);
    double ch = cos(heading), sh = sin(heading), cg = cos(grade), sg = sin(grade);
    double cb = cos(bank), sb = sin(bank);
    double *n = a->normal;
    n[0] = sh * sb - sg * cb * ch;
    n[1] = -sg * cb * sh - ch * sb;
    n[2] = cg * cb;
    p->res[2] = heading;
    p->res[3] = bank;
    p->res[4] = grade;
    plant_truth_fill(a);
}
"""


class ProjArgs(ctypes.Structure):
    """Mirror of the C `ProjArgs`."""

    _fields_ = (
        [
            (name, ctypes.c_void_p)
            for name in ("ks", "kx", "ky", "kh", "kk", "kd", "gx", "gw", "es", "erows", "ss")
        ]
        + [("srows", ctypes.c_void_p)]
        + [(name, ctypes.c_int) for name in ("nk", "ne", "ns", "sup_zero")]
        + [("length", ctypes.c_double), ("s_guess", ctypes.c_double)]
        + [("res", ctypes.c_double * 5)]
    )


def _profile_arrays(profile: CubicProfile) -> tuple[np.ndarray, np.ndarray]:
    """The records `CubicProfile.value_and_slope` reads (its float lists), as arrays."""
    return np.array(profile._s_list, dtype=float), np.array(profile._rows, dtype=float).ravel()


def pack_projection(road) -> tuple[ProjArgs, tuple] | None:
    """The `ProjArgs` of a road `plant_truth_road` reproduces, and the arrays it points into
    (keep them with it); None for other roads (see the module docstring)."""
    pv = getattr(road, "plan_view", None)
    profiles = (getattr(road, "elevation", None), getattr(road, "superelevation", None))
    if not (
        type(road) is Road
        and road.lateral is None
        and type(pv) is planview.PlanView
        and not pv._curve_knots
        and all(type(p) is CubicProfile for p in profiles)
    ):
        return None
    knots = [
        np.array(v, dtype=float)
        for v in (pv._knots_list, pv._kx_list, pv._ky_list, pv._kh_list, pv._kk_list)
    ]
    knots.append(np.array(pv._kd_list, dtype=float))
    nodes = [np.array([n[j] for n in planview._GL_NODES], dtype=float) for j in (0, 1)]
    if len(nodes[0]) != 8:
        return None
    es, erows = _profile_arrays(road.elevation)
    ss, srows = _profile_arrays(road.superelevation)
    arrays = (*knots, *nodes, es, erows, ss, srows)
    names = ("ks", "kx", "ky", "kh", "kk", "kd", "gx", "gw", "es", "erows", "ss", "srows")
    args = ProjArgs(
        nk=len(knots[0]),
        ne=len(es),
        ns=len(ss),
        sup_zero=int(road.superelevation.is_zero),
        length=float(road.length_m),
    )
    for name, array in zip(names, arrays, strict=True):
        setattr(args, name, array.ctypes.data)
    return args, arrays


def declare(lib, read_args: type[ctypes.Structure]) -> None:
    """Set the ctypes signature of `plant_truth_road` in a loaded kernel library
    (`read_args`: `vehicle.readout_native.ReadArgs`)."""
    lib.plant_truth_road.argtypes = [ctypes.POINTER(read_args), ctypes.POINTER(ProjArgs)]
    lib.plant_truth_road.restype = None
    lib.project_struct_size.restype = ctypes.c_int
    if lib.project_struct_size() != ctypes.sizeof(ProjArgs):
        raise RuntimeError("truth projection kernel: ctypes mirror does not match the C layout")


__all__ = ["PROJECT_SOURCE", "ProjArgs", "declare", "pack_projection"]
