"""Compiled per-step tire kernel (optional): the plant's hot path in C, called through ctypes.

The issue's cost budget ("vectorise, or compile the tire model") is tight: at the 2 ms step
the four-wheel numpy pipeline (the numpy branch of `Plant._physics_step`: corner kinematics,
`TireModel.step`, force application and drag, about 45 small-array operations) costs more
than a bare `mj_step`. This module compiles the same arithmetic, written once more in C below,
with the system C compiler into a per-user cache and calls it with one pointer to a struct of
stable MuJoCo and tire-state buffers, so a call costs about a microsecond. If no compiler is
available, or `MJDRIVE_NO_NATIVE=1` is set, `load_kernel()` returns None and the plant uses
the numpy path; `tests/test_plant_basic.py` checks that both give the same trajectory.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from vehicle.tire import MIN_LOAD_N, SHAPE_C, SHAPE_E

_SOURCE = r"""
#include <math.h>
typedef struct {
    const double *vel; const double *site_xmat; const int *sites; const double *qvel;
    const int *spin; const double *load; const double *normal; double *rho;
    const double *decay; const double *gain; const double *k; const double *tau;
    double *xfrc; const int *bodies; double *force;
    const double *body_xmat; const double *body_qvel; double *body_xfrc; double *speed;
    double mu, radius, shape_c, shape_e, min_load, aero_k;
} TireArgs;

void tire_step(TireArgs *a) {
    for (int w = 0; w < 4; ++w) {
        const double *m = a->site_xmat + 9 * a->sites[w];
        const double *n = a->normal + 3 * w;
        double dx = m[0] * n[0] + m[3] * n[1] + m[6] * n[2];
        double dy = m[1] * n[0] + m[4] * n[1] + m[7] * n[2];
        double ex[3], ey[3];
        for (int i = 0; i < 3; ++i) {
            ex[i] = m[3 * i] - dx * n[i];
            ey[i] = m[3 * i + 1] - dy * n[i];
        }
        double sx = a->vel[3 * w] - a->qvel[a->spin[w]] * a->radius;
        double sy = a->vel[3 * w + 1];
        double on = a->load[w] > 0.0 ? 1.0 : 0.0;
        double rx0 = a->rho[w], ry0 = a->rho[4 + w];
        double rx = (rx0 * a->decay[w] - sx * a->gain[w]) * on;
        double ry = (ry0 * a->decay[w] - sy * a->gain[w]) * on;
        a->rho[w] = rx;
        a->rho[4 + w] = ry;
        double lx = a->k[w] * (rx + a->tau[w] * (rx - rx0));
        double ly = a->k[4 + w] * (ry + a->tau[4 + w] * (ry - ry0));
        double fz = a->load[w] > a->min_load ? a->load[w] : a->min_load;
        double s = sqrt(lx * lx + ly * ly) / (fz * a->mu) + 1e-9;
        double bs = s * (1.0 / a->shape_c);
        double f = sin(a->shape_c * atan((1.0 - a->shape_e) * bs + a->shape_e * atan(bs)));
        double g = f / s * on;
        double fx = lx * g, fy = ly * g;
        a->force[w] = fx;
        a->force[4 + w] = fy;
        double *x = a->xfrc + 6 * a->bodies[w];
        for (int i = 0; i < 3; ++i) {
            x[i] = ex[i] * fx + ey[i] * fy;
            x[3 + i] = a->radius * (fy * ex[i] - fx * ey[i]);
        }
    }
    /* Aero drag (eq. 2.17) along the body x axis at the sprung CoM; speed for the powertrain. */
    const double *bx = a->body_xmat;
    double vx = a->body_qvel[0] * bx[0] + a->body_qvel[1] * bx[3] + a->body_qvel[2] * bx[6];
    double drag = -a->aero_k * vx * fabs(vx);
    for (int i = 0; i < 3; ++i) a->body_xfrc[i] = drag * bx[3 * i];
    a->speed[0] = vx;
}
"""


class TireArgs(ctypes.Structure):
    """Mirror of the C struct; every pointer refers to a buffer that never moves."""

    _fields_ = [
        (name, ctypes.c_void_p)
        for name in (
            "vel",
            "site_xmat",
            "sites",
            "qvel",
            "spin",
            "load",
            "normal",
            "rho",
            "decay",
            "gain",
            "k",
            "tau",
            "xfrc",
            "bodies",
            "force",
            "body_xmat",
            "body_qvel",
            "body_xfrc",
            "speed",
        )
    ] + [
        (name, ctypes.c_double)
        for name in ("mu", "radius", "shape_c", "shape_e", "min_load", "aero_k")
    ]


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mjdrive"


def load_kernel():
    """The compiled `tire_step`, or None (no compiler, build failure, MJDRIVE_NO_NATIVE=1)."""
    if os.environ.get("MJDRIVE_NO_NATIVE") == "1":
        return None
    digest = hashlib.sha256(_SOURCE.encode()).hexdigest()[:16]
    lib_path = _cache_dir() / f"tire_kernel_{digest}.so"
    if not lib_path.exists():
        compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        if compiler is None:
            return None
        try:
            lib_path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory() as tmp:
                src = Path(tmp) / "tire_kernel.c"
                src.write_text(_SOURCE)
                out = Path(tmp) / lib_path.name
                subprocess.run(
                    [compiler, "-O2", "-shared", "-fPIC", "-o", str(out), str(src), "-lm"],
                    check=True,
                    capture_output=True,
                    timeout=60,
                )
                os.replace(out, lib_path)
        except (OSError, subprocess.SubprocessError):
            return None
    try:
        lib = ctypes.CDLL(str(lib_path))
    except OSError:
        return None
    fn = lib.tire_step
    fn.argtypes = [ctypes.POINTER(TireArgs)]
    fn.restype = None
    return fn


def bind_kernel(plant):
    """The compiled kernel bound to a `Plant`'s buffers as a no-argument callable, or None
    (numpy path). Sets the plant's `_force` and `_native_speed` output buffers."""
    kernel = load_kernel()
    if kernel is None:
        return None
    d, ix, t = plant.data, plant.index, plant.tires
    ints = [
        np.ascontiguousarray(a, dtype=np.int32)
        for a in (ix.patch_sites, ix.spin_dofs, ix.wheel_bodies)
    ]
    plant._force = np.zeros((2, 4))
    plant._native_speed = np.zeros(1)
    buffers = (
        d.sensordata,
        d.site_xmat,
        d.xmat,
        d.qvel,
        d.xfrc_applied,
        plant.normal,
        t.rho,
        t._decay,
        t._gain,
        t._k,
        t._tau_over_dt,
        plant._force,
    )
    if not all(b.flags.c_contiguous and b.dtype == np.float64 for b in buffers):
        return None
    sd = d.sensordata.ctypes.data
    args = TireArgs(
        vel=sd + 8 * ix.velocimeter_slice.start,
        site_xmat=d.site_xmat.ctypes.data,
        sites=ints[0].ctypes.data,
        qvel=d.qvel.ctypes.data,
        spin=ints[1].ctypes.data,
        load=sd + 8 * ix.touch_slice.start,
        normal=plant.normal.ctypes.data,
        rho=t.rho.ctypes.data,
        decay=t._decay.ctypes.data,
        gain=t._gain.ctypes.data,
        k=t._k.ctypes.data,
        tau=t._tau_over_dt.ctypes.data,
        xfrc=d.xfrc_applied.ctypes.data,
        bodies=ints[2].ctypes.data,
        force=plant._force.ctypes.data,
        body_xmat=d.xmat.ctypes.data + 8 * 9 * ix.chassis_body,
        body_qvel=d.qvel.ctypes.data + 8 * ix.root_dof,
        body_xfrc=d.xfrc_applied.ctypes.data + 8 * 6 * ix.chassis_body,
        speed=plant._native_speed.ctypes.data,
        aero_k=plant._aero_k,
        mu=t.mu,
        radius=ix.radius_m,
        shape_c=SHAPE_C,
        shape_e=SHAPE_E,
        min_load=MIN_LOAD_N,
    )
    plant._native_keepalive = (args, ints)  # the struct and the index arrays it points into
    pointer = ctypes.byref(args)
    return lambda: kernel(pointer)
