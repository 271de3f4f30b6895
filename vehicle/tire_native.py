"""Compiled per-step tire kernel (optional): the plant's hot path in C, called through ctypes.

The issue's cost budget ("vectorise, or compile the tire model") is tight: at the 2 ms step
the four-wheel numpy pipeline (the numpy branch of `Plant._physics_step`: corner kinematics,
`TireModel.step`, force application and drag, about 45 small-array operations) costs more
than a bare `mj_step`. This module compiles the same arithmetic, written once more in C below,
with the system C compiler into a per-user cache and calls it with one pointer to a struct of
stable MuJoCo and tire-state buffers, so a call costs about a microsecond. If no compiler is
available, or `MJDRIVE_NO_NATIVE=1` is set, `load_kernel()` returns None and the plant uses
the numpy path; `tests/test_plant_basic.py` checks that both give the same trajectory.
`vehicle.plant_native` compiles `SOURCE` into its whole-step library and binds it with
`bind_kernel(plant, lib=...)`; the build itself is `vehicle.native_build`.
"""

from __future__ import annotations

import ctypes

import numpy as np

from mjdrive.vehicle.native_build import load_library
from mjdrive.vehicle.tire import (
    FADE_SPEED_MPS,
    LATERAL_DAMPING_S,
    LOAD_SENSITIVITY,
    LONGITUDINAL_DAMPING_S,
    MIN_LOAD_N,
    SHAPE_C,
    SHAPE_E,
)

SOURCE = r"""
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

typedef struct {
    const double *touch; const double *vel; double *load; double *normal; const int *g2w;
    const char *contact; double *rho; double *decay; double *gain; double *k; double *tau;
    const double *c0s; const double *nominal;
    int stride, off_geom, off_frame, off_efc;
    double dt, sigma, mu, clamp, eps, long_damp, lat_damp, fade_speed, min_load;
} SlowArgs;

/* Every few steps, after mj_step2: the loads, the load-weighted contact normals (as
   ChassisIndex.contact_normals + Plant.refresh_normals) and TireModel.slow_update. */
void tire_slow(SlowArgs *a, int ncon, const double *efc_force) {
    double acc[12] = {0.0};
    for (int i = 0; i < ncon; ++i) {
        const char *c = a->contact + (long)i * a->stride;
        const int *g = (const int *)(c + a->off_geom);
        int w1 = a->g2w[g[0]], w2 = a->g2w[g[1]];
        int w = w1 > w2 ? w1 : w2;
        int adr = *(const int *)(c + a->off_efc);
        if (w < 0 || adr < 0) continue;
        double f = efc_force[adr];
        double sg = w1 >= 0 ? -f : f;
        const double *fr = (const double *)(c + a->off_frame);
        for (int j = 0; j < 3; ++j) acc[3 * w + j] += fr[j] * sg;
    }
    for (int w = 0; w < 4; ++w) {
        double *n = acc + 3 * w;
        double norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        norm = norm > 1e-9 ? norm : 1e-9;
        for (int j = 0; j < 3; ++j) n[j] /= norm;
        if (n[2] != 0.0)
            for (int j = 0; j < 3; ++j) a->normal[3 * w + j] = n[j];
        a->load[w] = a->touch[w];
    }
    double ds = a->dt / a->sigma;
    for (int w = 0; w < 4; ++w) {
        double v = fabs(a->vel[3 * w]);
        double x = v * ds + 1e-9;
        a->decay[w] = exp(-x);
        a->gain[w] = (1.0 - a->decay[w]) / x * a->dt;
        double fz = a->load[w] > a->min_load ? a->load[w] : a->min_load;
        double r = fz / a->nominal[w];
        double scale = r * (1.0 + a->eps * (1.0 - r));
        a->k[w] = a->c0s[w] * scale;
        a->k[4 + w] = a->c0s[4 + w] * scale;
        double ux = a->k[w] * a->rho[w], uy = a->k[4 + w] * a->rho[4 + w];
        double s = sqrt(ux * ux + uy * uy) / (a->mu * fz);
        double lim = a->clamp / (s + 1e-12);
        lim = lim < 1.0 ? lim : 1.0;
        a->rho[w] *= lim;
        a->rho[4 + w] *= lim;
        double fade = 1.0 - v / a->fade_speed;
        fade = fade > 0.0 ? fade : 0.0;
        a->tau[w] = a->long_damp / a->dt;
        a->tau[4 + w] = a->lat_damp * fade / a->dt;
    }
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


class SlowArgs(ctypes.Structure):
    """Mirror of the C `SlowArgs` (the every-few-steps update, `tire_slow`)."""

    _fields_ = (
        [
            (name, ctypes.c_void_p)
            for name in (
                "touch",
                "vel",
                "load",
                "normal",
                "g2w",
                "contact",
                "rho",
                "decay",
                "gain",
                "k",
                "tau",
                "c0s",
                "nominal",
            )
        ]
        + [(name, ctypes.c_int) for name in ("stride", "off_geom", "off_frame", "off_efc")]
        + [
            (name, ctypes.c_double)
            for name in (
                "dt",
                "sigma",
                "mu",
                "clamp",
                "eps",
                "long_damp",
                "lat_damp",
                "fade_speed",
                "min_load",
            )
        ]
    )


def load_kernel():
    """The compiled library (`tire_step`, `tire_slow`), or None (no compiler, build failure,
    MJDRIVE_NO_NATIVE=1)."""
    lib = load_library(source=SOURCE, stem="tire_kernel")
    if lib is not None:
        declare(lib)
    return lib


def declare(lib) -> None:
    """Set the ctypes signatures of `tire_step` and `tire_slow` on a loaded library."""
    lib.tire_step.argtypes = [ctypes.POINTER(TireArgs)]
    lib.tire_step.restype = None
    lib.tire_slow.argtypes = [ctypes.POINTER(SlowArgs), ctypes.c_int, ctypes.c_void_p]
    lib.tire_slow.restype = None


def _contact_layout(data) -> tuple[int, int, int, int, int]:
    """(address, stride, geom, frame, efc_address offsets) of MuJoCo's contact array. Once
    there are contacts the array sits at the start of the data arena, so its address is fixed
    for an MjData (with none, the bindings return a placeholder address)."""
    con = data.contact
    base = con.dist.ctypes.data
    return (
        base,
        int(con.dist.strides[0]),
        con.geom.ctypes.data - base,
        con.frame.ctypes.data - base,
        con.efc_address.ctypes.data - base,
    )


def bind_kernel(plant, lib=None):
    """The compiled kernel bound to a `Plant`'s buffers as a no-argument callable, or None
    (numpy path). Sets the plant's `_force` and `_native_speed` output buffers,
    `_tire_args` (the bound `TireArgs`) and `_native_slow`, the bound every-few-steps update
    (call after `mj_step2`). `lib` is a loaded library holding `SOURCE` (default: build
    the tire kernel alone)."""
    lib = load_kernel() if lib is None else lib
    if lib is None:
        return None
    kernel = lib.tire_step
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
    g2w = np.ascontiguousarray(ix.geom_to_wheel, dtype=np.int32)
    c0s = np.ascontiguousarray(t._c0_over_sigma, dtype=np.float64)
    nominal = np.ascontiguousarray(t.nominal_load_n, dtype=np.float64)
    load = np.zeros(4)  # the kernel's own copy: plant.load_n may be rebound (plant_state)
    slow = SlowArgs(
        touch=sd + 8 * ix.touch_slice.start,
        vel=sd + 8 * ix.velocimeter_slice.start,
        load=load.ctypes.data,
        normal=plant.normal.ctypes.data,
        g2w=g2w.ctypes.data,
        contact=None,  # set at the first call with contacts (see _contact_layout)
        rho=t.rho.ctypes.data,
        decay=t._decay.ctypes.data,
        gain=t._gain.ctypes.data,
        k=t._k.ctypes.data,
        tau=t._tau_over_dt.ctypes.data,
        c0s=c0s.ctypes.data,
        nominal=nominal.ctypes.data,
        dt=t.dt_s,
        sigma=t.sigma_m,
        mu=t.mu,
        clamp=t.clamp_slip,
        eps=LOAD_SENSITIVITY,
        long_damp=LONGITUDINAL_DAMPING_S,
        lat_damp=LATERAL_DAMPING_S,
        fade_speed=FADE_SPEED_MPS,
        min_load=MIN_LOAD_N,
    )
    # the structs and every array they point into
    plant._native_keepalive = (args, ints, slow, g2w, c0s, nominal, load)
    pointer, slow_pointer, slow_fn = ctypes.byref(args), ctypes.byref(slow), lib.tire_slow

    def native_slow() -> None:
        ncon = d.ncon
        if ncon and slow.contact is None:
            slow.contact, slow.stride, slow.off_geom, slow.off_frame, slow.off_efc = (
                _contact_layout(d)
            )
        slow_fn(slow_pointer, ncon, d.efc_force.ctypes.data)

    plant._native_slow = native_slow
    plant._tire_args = args
    return lambda: kernel(pointer)
