"""The wheel contact planes placed in C: `world.road.Road.frame` and `world.road_contact`'s
foot-point solver, compiled into the plant's kernel library.

`contact_place` reads each wheel body's centre from `mjData.xpos` (current after
`mj_kinematics`), solves the foot point on the analytic road from the packed road
(`world.road_contact.pack_road`: plan-view knots with their 8-point Gauss-Legendre
quadrature, cubic elevation and superelevation records, the crossfall records and the lateral
shape's pieces, groups and rows) and writes the plane's mocap pose.
`plant_steps` (`vehicle.plant_native`) calls `mj_kinematics` and `contact_place` before every
`mj_step1`, so the planes follow the wheels without leaving C. The arithmetic is the Python
reference's (same formulas, same order; `tests/test_wheel_contact.py` checks agreement).
"""

from __future__ import annotations

import ctypes

CONTACT_SOURCE = r"""
#include <math.h>
#include <stddef.h>

typedef struct {
    const double *knots, *elev, *sup, *gl;
    int nk, ne, ns, nwheel;
    double *s, *t;          /* warm starts / solutions, one per wheel */
    double *pos, *normal;   /* last foot points (nwheel x 3) */
    int *iterations;        /* iterations of the last solve (negative: not converged) */
    const int *body, *mocap;
    int failures, pad;
    /* the lateral surface h e_h (world.crossfall, world.lateral_shape); lateral = 0: none */
    const double *cfl, *cfr;               /* crossfall left / right records (s, a, b, c, d) */
    const double *spieces, *sgroups, *srows; /* shape pieces (s0, s1, entry, dir, g0, ng),
                                                groups (s, r0, nr), rows (t, a, b, c, d) */
    int ncl, ncr, nsp, lateral;
} ContactArgs;

int contact_struct_size(void) { return (int)sizeof(ContactArgs); }

/* numpy.searchsorted(side="right") - 1, clipped to [0, n - 1], on a strided column. */
static int last_le(const double *col, int stride, int n, double s) {
    int lo = 0, hi = n;  /* first index with col > s lies in [lo, hi] */
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (col[mid * stride] <= s) lo = mid + 1; else hi = mid;
    }
    int i = lo - 1;
    return i < 0 ? 0 : (i > n - 1 ? n - 1 : i);
}

static void profile(const double *rec, int n, double s, double *v, double *d1, double *d2) {
    const double *r = rec + 5 * last_le(rec, 5, n, s);
    double u = s - r[0], a = r[1], b = r[2], c = r[3], d = r[4];
    *v = a + u * (b + u * (c + u * d));
    *d1 = b + u * (2.0 * c + 3.0 * d * u);
    if (d2) *d2 = 2.0 * c + 6.0 * d * u;
}

/* (h, dh/dt) of one shape group's cross-section at t (RoadShape._section). */
static void shape_section(const ContactArgs *a, int g, double t, double *h, double *dh) {
    const double *grp = a->sgroups + 3 * g;
    int r0 = (int)grp[1], nr = (int)grp[2];
    const double *r = a->srows + 5 * (r0 + last_le(a->srows + 5 * r0, 5, nr, t));
    double u = t - r[0];
    *h = r[1] + u * (r[2] + u * (r[3] + u * r[4]));
    *dh = r[2] + u * (2.0 * r[3] + 3.0 * r[4] * u);
}

/* RouteLateral.height without lane heights: crossfall plus the shape of the piece under s. */
static void lateral_height(const ContactArgs *a, double s, double t, double *h, double *hs,
                           double *ht) {
    double cf, dcf;
    if (t > 0.0) profile(a->cfl, a->ncl, s, &cf, &dcf, NULL);
    else profile(a->cfr, a->ncr, s, &cf, &dcf, NULL);
    double tn = tan(cf), at = fabs(t), sg = (t > 0.0) - (t < 0.0), c = cos(cf);
    *h = -at * tn;
    *hs = -at * dcf / (c * c);
    *ht = -sg * tn;
    for (int p = 0; p < a->nsp; ++p) {
        const double *pc = a->spieces + 6 * p;
        if (!(s >= pc[0] && s < pc[1])) continue;
        double dir = pc[3], sr = pc[2] + dir * (s - pc[0]), tr = dir * t;
        int g0 = (int)pc[4], ng = (int)pc[5];
        int k = 0;  /* bisect_right over the group stations - 1, clipped */
        while (k + 1 < ng && a->sgroups[3 * (g0 + k + 1)] <= sr) ++k;
        double h0, d0, h1, d1, v, sl, dv;
        shape_section(a, g0 + k, tr, &h0, &d0);
        if (k + 1 >= ng || sr < a->sgroups[3 * g0]) {
            v = h0; sl = 0.0; dv = d0;
        } else {
            double sa = a->sgroups[3 * (g0 + k)], sb = a->sgroups[3 * (g0 + k + 1)];
            shape_section(a, g0 + k + 1, tr, &h1, &d1);
            double w = (sr - sa) / (sb - sa);
            v = (1 - w) * h0 + w * h1; sl = (h1 - h0) / (sb - sa); dv = (1 - w) * d0 + w * d1;
        }
        *h += v; *hs += dir * sl; *ht += dir * dv;
    }
}

/* Road.frame: P(s, t), dP/ds, dP/dt. */
static void road_frame(const ContactArgs *a, double s, double t, double *P, double *Ps,
                       double *Pt) {
    /* knot (s, x, y, heading, curvature, curvature rate, arc length per station) */
    const double *kn = a->knots + 7 * last_le(a->knots, 7, a->nk, s);
    double u = s - kn[0], h0 = kn[3], k0 = kn[4], dk = kn[5], sc = kn[6];
    double cx = 0.0, cy = 0.0;
    for (int j = 0; j < 8; ++j) {
        double uu = u * a->gl[j];
        double th = h0 + sc * (k0 * uu + 0.5 * dk * uu * uu);
        cx += a->gl[8 + j] * cos(th);
        cy += a->gl[8 + j] * sin(th);
    }
    double x = kn[1] + sc * u * cx, y = kn[2] + sc * u * cy;
    double heading = h0 + sc * (k0 * u + 0.5 * dk * u * u), k = k0 + dk * u;
    double z, dz, ddz, phi, dphi;
    profile(a->elev, a->ne, s, &z, &dz, &ddz);
    profile(a->sup, a->ns, s, &phi, &dphi, NULL);
    double g = atan(dz), dg = ddz / (1.0 + dz * dz);
    double ch = cos(heading), sh = sin(heading);
    double tx = ch, ty = sh, nx = -sh, ny = ch;
    double sg = sin(g), cg = cos(g), sp = sin(phi), cp = cos(phi);
    double ea = -sg * sp, eb = cp, ec = cg * sp;
    double da = -cg * dg * sp - sg * cp * dphi;
    double db = -sp * dphi;
    double dc = -sg * dg * sp + cg * cp * dphi;
    double et[3] = {ea * tx + eb * nx, ea * ty + eb * ny, ec};
    double det[3] = {(da - eb * k) * tx + (ea * k + db) * nx,
                     (da - eb * k) * ty + (ea * k + db) * ny, dc};
    double r[3] = {x, y, z}, dr[3] = {tx, ty, dz};
    for (int i = 0; i < 3; ++i) {
        P[i] = r[i] + t * et[i];
        Ps[i] = dr[i] + t * det[i];
        Pt[i] = et[i];
    }
    if (a->lateral) {  /* + h e_h, e_h the reference frame's normal (world.crossfall) */
        double h, hs, ht, cb = cp, sb = sp;
        lateral_height(a, s, t, &h, &hs, &ht);
        double eh[3] = {sh * sb - sg * cb * ch, -sg * cb * sh - ch * sb, cg * cb};
        double d_h[3] = {ch * sb + sg * cb * sh, -sg * cb * ch + sh * sb, 0.0};
        double d_g[3] = {-cg * cb * ch, -cg * cb * sh, -sg * cb};
        double d_b[3] = {sh * cb + sg * sb * ch, sg * sb * sh - ch * cb, -cg * sb};
        for (int i = 0; i < 3; ++i) {
            double rate = k * d_h[i] + dg * d_g[i] + dphi * d_b[i];
            P[i] += h * eh[i];
            Ps[i] += hs * eh[i] + h * rate;
            Pt[i] += ht * eh[i];
        }
    }
}

/* Road.frame at one point, for tests: P, dP/ds, dP/dt (3 each). */
void contact_frame(const ContactArgs *a, double s, double t, double *P, double *Ps, double *Pt) {
    road_frame(a, s, t, P, Ps, Pt);
}

static double clip_step(double x) { return x < -5.0 ? -5.0 : (x > 5.0 ? 5.0 : x); }

/* world.road_contact.foot_points for one centre; returns iterations, negated if the step
   never fell below the tolerance. */
int contact_foot(const ContactArgs *a, const double *c, double *s, double *t, double *P,
                 double *n) {
    double Ps[3], Pt[3];
    int it = 0, ok = 0;
    while (it < 20) {
        road_frame(a, *s, *t, P, Ps, Pt);
        double d[3] = {c[0] - P[0], c[1] - P[1], c[2] - P[2]};
        double a11 = Ps[0] * Ps[0] + Ps[1] * Ps[1] + Ps[2] * Ps[2];
        double a12 = Ps[0] * Pt[0] + Ps[1] * Pt[1] + Ps[2] * Pt[2];
        double a22 = Pt[0] * Pt[0] + Pt[1] * Pt[1] + Pt[2] * Pt[2];
        double b1 = d[0] * Ps[0] + d[1] * Ps[1] + d[2] * Ps[2];
        double b2 = d[0] * Pt[0] + d[1] * Pt[1] + d[2] * Pt[2];
        double det = a11 * a22 - a12 * a12;
        double ds = clip_step((a22 * b1 - a12 * b2) / det);
        double dt = clip_step((a11 * b2 - a12 * b1) / det);
        *s += ds;
        *t += dt;
        ++it;
        if (fabs(ds) < 1e-10 && fabs(dt) < 1e-10) { ok = 1; break; }
    }
    road_frame(a, *s, *t, P, Ps, Pt);
    n[0] = Ps[1] * Pt[2] - Ps[2] * Pt[1];
    n[1] = Ps[2] * Pt[0] - Ps[0] * Pt[2];
    n[2] = Ps[0] * Pt[1] - Ps[1] * Pt[0];
    double norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int i = 0; i < 3; ++i) n[i] /= norm;
    return ok ? it : -it;
}

/* Place every wheel's plane at its foot point (mjData.xpos must be current). */
void contact_place(ContactArgs *a, const double *xpos, double *mocap_pos, double *mocap_quat) {
    for (int w = 0; w < a->nwheel; ++w) {
        double *P = a->pos + 3 * w, *n = a->normal + 3 * w;
        int it = contact_foot(a, xpos + 3 * a->body[w], a->s + w, a->t + w, P, n);
        a->iterations[w] = it;
        if (it < 0) a->failures += 1;
        double *mp = mocap_pos + 3 * a->mocap[w], *mq = mocap_quat + 4 * a->mocap[w];
        mp[0] = P[0]; mp[1] = P[1]; mp[2] = P[2];
        double q[4] = {1.0 + n[2], -n[1], n[0], 0.0};
        double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        for (int i = 0; i < 4; ++i) mq[i] = q[i] / qn;
    }
}
"""

_P = ctypes.c_void_p


class ContactArgs(ctypes.Structure):
    """Mirror of the C `ContactArgs`."""

    _fields_ = (
        [(name, _P) for name in ("knots", "elev", "sup", "gl")]
        + [(name, ctypes.c_int) for name in ("nk", "ne", "ns", "nwheel")]
        + [(name, _P) for name in ("s", "t", "pos", "normal", "iterations", "body", "mocap")]
        + [("failures", ctypes.c_int), ("pad", ctypes.c_int)]
        + [(name, _P) for name in ("cfl", "cfr", "spieces", "sgroups", "srows")]
        + [(name, ctypes.c_int) for name in ("ncl", "ncr", "nsp", "lateral")]
    )


def declare(lib) -> None:
    """Set the ctypes signatures of the contact functions in a loaded kernel library."""
    lib.contact_struct_size.restype = ctypes.c_int
    lib.contact_place.argtypes = [ctypes.POINTER(ContactArgs), _P, _P, _P]
    lib.contact_place.restype = None
    lib.contact_frame.argtypes = [ctypes.POINTER(ContactArgs), ctypes.c_double, ctypes.c_double]
    lib.contact_frame.argtypes += [_P, _P, _P]
    lib.contact_frame.restype = None
    if lib.contact_struct_size() != ctypes.sizeof(ContactArgs):
        raise RuntimeError("wheel contact kernel: ctypes mirror does not match the C layout")


__all__ = ["CONTACT_SOURCE", "ContactArgs", "declare"]
