"""The wheel contact planes placed in C: `world.road.Road.frame` and `world.road_contact`'s
foot-point solver, compiled into the plant's kernel library.

`contact_place` reads each wheel body's centre (`mjData.xpos` after `mj_kinematics`, or the
centres `vehicle.wheel_contact_centres` computes), solves the foot point on the analytic road
from the packed road (`world.road_pack.pack_road`: plan-view knots, cubic elevation and
superelevation records, the crossfall records and the lateral shape's pieces, groups and
rows) and writes the plane's mocap pose. `plant_steps` (`vehicle.plant_native`) places the
planes before every `mj_step1`, so they follow the wheels without leaving C. The arithmetic
is the Python reference's (same formulas; `tests/test_wheel_contact*.py` check agreement),
with shortcuts (docs/speed.md, "Plant wrapper"): a line or arc knot's position is the closed
form of the quadrature's integral, (cos, sin)(h0 + w) sin(w) / w, and its heading the angle
sum, both from the knot heading's cosine and sine (packed once): one sincos a frame (the
8-point Gauss-Legendre quadrature stays for clothoid knots; they agree to 1e-9 m); each
wheel's solve starts with the frame its last solve ended on (a one-point cache: the road is
immutable, so the same (s, t) is the same frame to the last bit); the grade's atan/sin/cos
and the bank's sin/cos are reused while the slope and bank repeat; the iteration stops when
the steps still to come are below the tolerance (`world.road_contact.foot_points`); a solve
swinging across a crease station (packed `road_creases`) ends on the crease as
`world.road_contact._crease_foot` does (`crease_foot`), and the solves, their iterations and
the crease feet are counted (`WheelContacts.counts`).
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
    /* lane heights (world.lane_height): pieces (S0, S1, dir, c, road length, map row, map rows,
       section row, sections, laneOffset row, laneOffset rows), station map rows (u, a, da/du)
       of offset pieces, laneOffset rows (s, a, b, c, d), sections (s, lane row, lanes), lanes
       (id, width row, widths, height row, heights, 0) by side (left, right) then |id|, width
       rows (sOffset, a, b, c, d), height rows (sOffset, inner, outer) */
    const double *lhp, *lhm, *lho, *lhs, *lhl, *lhw, *lhh;
    const double *lhb;      /* route stations where a lane height may jump along s, sorted */
    int nlh, nlhb;
    double *cache;          /* per wheel the last frame (s, t, P, dP/ds, dP/dt), or NULL */
    double *trig;           /* the last grade slope and bank with their atan, sin, cos, or NULL */
    const double *ktrig;    /* per knot (cos, sin) of its heading, or NULL */
    /* where the surface may have a crease (world.road_contact.road_creases), sorted: record
       stations (s) and lateral creases (t), or NULL */
    const double *cs, *ct;
    int ncs, nct;
    double solves, iterated, on_crease;  /* counts: solves, their iterations, crease feet */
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

/* road_lane_height: (h, dh/ds, dh/dt) of an OpenDRIVE road's lane heights at road station s,
   lateral t; pc is its piece row. */
static void road_lane_height(const ContactArgs *a, const double *pc, double s, double t,
                             double *h, double *hs, double *ht) {
    *h = 0.0; *hs = 0.0; *ht = 0.0;
    const double *secs = a->lhs + 3 * (int)pc[7];
    const double *sec = secs + 3 * last_le(secs, 3, (int)pc[8], s);
    double base, dbase, ds = s - sec[0];
    profile(a->lho + 5 * (int)pc[9], (int)pc[10], s, &base, &dbase, NULL);
    int side = t > base ? 1 : -1;
    const double *lanes = a->lhl + 6 * (int)sec[1];
    int nl = (int)sec[2], n = 0, count = 0;
    for (int i = 0; i < nl; ++i) count += lanes[6 * i] * side > 0;
    double tt = base, dtt = dbase;
    for (int i = 0; i < nl; ++i) {
        const double *ln = lanes + 6 * i;
        if (ln[0] * side <= 0) continue;
        double w, dw;
        profile(a->lhw + 5 * (int)ln[1], (int)ln[2], ds, &w, &dw, NULL);
        double t_in = tt, t_out = tt + side * w, d_in = dtt, d_out = dtt + side * dw;
        tt = t_out; dtt = d_out;
        int last = ++n == count;
        if (!(last || (t - t_out) * side <= 0.0)) continue;
        const double *hr = a->lhh + 3 * (int)ln[3];
        int nh = (int)ln[4];
        if (nh == 0 || ds < hr[0]) return;
        const double *r = hr + 3 * last_le(hr, 3, nh, ds);
        double inner = r[1], outer = r[2], wl = t_out - t_in;
        if (fabs(wl) < 1e-12 || inner == outer) { *h = fabs(wl) < 1e-12 ? outer : inner; return; }
        double u = (t - t_in) / wl;
        if (u < 0.0 || u > 1.0) { *h = u > 1.0 ? outer : inner; return; }
        double dh = outer - inner;
        *h = inner + u * dh;
        *hs = -dh * (d_in + u * (d_out - d_in)) / wl;
        *ht = dh / wl;
        return;
    }
}

/* The lane-height piece under route station S (RouteLaneHeights._piece), or NULL; its road
   station and d s_road / dS. */
static const double *lane_piece(const ContactArgs *a, double S, double *sr, double *dsr) {
    int i = -1;
    for (int k = 0; k < a->nlh; ++k) if (a->lhp[11 * k] <= S) i = k;
    if (i < 0) return NULL;
    const double *pc = a->lhp + 11 * i;
    if (!(S < pc[1] || i == a->nlh - 1)) return NULL;
    double u = S - pc[0], len = pc[1] - pc[0];
    u = u < 0.0 ? 0.0 : (u > len ? len : u);
    double base = u, dbase = 1.0;
    int nm = (int)pc[6];
    if (nm > 0) {  /* offset curve: cubic Hermite of the base station (u, a, da/du) */
        const double *m = a->lhm + 3 * (int)pc[5];
        const double *r = m + 3 * last_le(m, 3, nm - 1, u);
        double hh = r[3] - r[0], x = (u - r[0]) / hh, m0 = r[2] * hh, m1 = r[5] * hh;
        double x2 = x * x, x3 = x2 * x;
        base = (2 * x3 - 3 * x2 + 1) * r[1] + (x3 - 2 * x2 + x) * m0 + (-2 * x3 + 3 * x2) * r[4]
               + (x3 - x2) * m1;
        dbase = ((6 * x2 - 6 * x) * r[1] + (3 * x2 - 4 * x + 1) * m0 + (-6 * x2 + 6 * x) * r[4]
                 + (3 * x2 - 2 * x) * m1) / hh;
    }
    *sr = pc[2] > 0 ? base : pc[4] - base;
    *dsr = pc[2] * dbase;
    return pc;
}

/* RouteLaneHeights.height_at: (h, dh/dS, dh/dtau) at a route point. */
static void lane_height(const ContactArgs *a, double S, double tau, double *h, double *hs,
                        double *ht) {
    double sr, dsr;
    const double *pc = lane_piece(a, S, &sr, &dsr);
    *h = 0.0; *hs = 0.0; *ht = 0.0;
    if (!pc) return;
    road_lane_height(a, pc, sr, pc[2] * (tau + pc[3]), h, hs, ht);
    *hs *= dsr;
    *ht *= pc[2];
}

/* RouteLateral.height: crossfall, lane heights and the shape of the piece under s. */
static void lateral_height(const ContactArgs *a, double s, double t, double *h, double *hs,
                           double *ht) {
    double cf, dcf;
    if (t > 0.0) profile(a->cfl, a->ncl, s, &cf, &dcf, NULL);
    else profile(a->cfr, a->ncr, s, &cf, &dcf, NULL);
    double tn = tan(cf), at = fabs(t), sg = (t > 0.0) - (t < 0.0), c = cos(cf);
    *h = -at * tn;
    *hs = -at * dcf / (c * c);
    *ht = -sg * tn;
    if (a->nlh) {
        double lh, lhs_, lht;
        lane_height(a, s, t, &lh, &lhs_, &lht);
        *h += lh; *hs += lhs_; *ht += lht;
    }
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

/* x and y the same double, sign of zero included (a cache key) */
static int same(double x, double y) { return x == y && signbit(x) == signbit(y); }

/* Road.frame: P(s, t), dP/ds, dP/dt. */
static void road_frame(const ContactArgs *a, double s, double t, double *P, double *Ps,
                       double *Pt) {
    /* knot (s, x, y, heading, curvature, curvature rate, arc length per station) */
    int ki = last_le(a->knots, 7, a->nk, s);
    const double *kn = a->knots + 7 * ki;
    double u = s - kn[0], h0 = kn[3], k0 = kn[4], dk = kn[5], sc = kn[6];
    double cx = 0.0, cy = 0.0, ch, sh;  /* ch, sh: cos, sin of the heading at s */
    double heading = h0 + sc * (k0 * u + 0.5 * dk * u * u), k = k0 + dk * u;
    if (dk == 0.0) {
        /* a line or an arc: the quadrature's integral in closed form, (1/u) int_0^u
           (cos, sin)(h0 + sc k0 v) dv = (cos, sin)(h0 + w) sin(w) / w, w = sc k0 u / 2;
           the heading h0 + 2 w by the angle sum */
        double w = 0.5 * sc * k0 * u, cw = cos(w), sw = sin(w), cm, sm;
        double sinc = fabs(w) < 1e-4 ? 1.0 - w * w / 6.0 : sw / w;
        if (a->ktrig) {  /* (cos, sin)(h0 + w) by the angle sum from the knot's heading */
            const double *kt = a->ktrig + 2 * ki;
            cm = kt[0] * cw - kt[1] * sw;
            sm = kt[1] * cw + kt[0] * sw;
        } else {
            cm = cos(h0 + w);
            sm = sin(h0 + w);
        }
        cx = sinc * cm;
        cy = sinc * sm;
        ch = cm * cw - sm * sw;
        sh = sm * cw + cm * sw;
    } else {
        for (int j = 0; j < 8; ++j) {
            double uu = u * a->gl[j];
            double th = h0 + sc * (k0 * uu + 0.5 * dk * uu * uu);
            cx += a->gl[8 + j] * cos(th);
            cy += a->gl[8 + j] * sin(th);
        }
        ch = cos(heading);
        sh = sin(heading);
    }
    double x = kn[1] + sc * u * cx, y = kn[2] + sc * u * cy;
    double z, dz, ddz, phi, dphi;
    profile(a->elev, a->ne, s, &z, &dz, &ddz);
    profile(a->sup, a->ns, s, &phi, &dphi, NULL);
    double dg = ddz / (1.0 + dz * dz), g, sg, cg, sp, cp;
    double *tc = a->trig;  /* grade and bank repeat along a constant-grade / -bank stretch */
    if (tc && same(tc[0], dz)) {
        g = tc[1]; sg = tc[2]; cg = tc[3];
    } else {
        g = atan(dz); sg = sin(g); cg = cos(g);
        if (tc) { tc[0] = dz; tc[1] = g; tc[2] = sg; tc[3] = cg; }
    }
    if (tc && same(tc[4], phi)) {
        sp = tc[5]; cp = tc[6];
    } else {
        sp = sin(phi); cp = cos(phi);
        if (tc) { tc[4] = phi; tc[5] = sp; tc[6] = cp; }
    }
    double tx = ch, ty = sh, nx = -sh, ny = ch;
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

/* The nearest point Q of the wall between the surface points (sa, ta) and (sb, tb) (just
   either side of a step); where nearer to c than *best, it becomes the contact (P, n). */
static void step_wall(const ContactArgs *a, const double *c, double sa, double ta, double sb,
                      double tb, double *best, double *P, double *n) {
    double pa[3], pb[3], d1[3], d2[3];
    road_frame(a, sa, ta, pa, d1, d2);
    road_frame(a, sb, tb, pb, d1, d2);
    double u[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    double x = ((c[0] - pa[0]) * u[0] + (c[1] - pa[1]) * u[1] + (c[2] - pa[2]) * u[2]) / uu;
    x = x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x);
    double q[3] = {pa[0] + x * u[0], pa[1] + x * u[1], pa[2] + x * u[2]};
    double e[3] = {c[0] - q[0], c[1] - q[1], c[2] - q[2]};
    double d = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    if (d < *best) {
        *best = d;
        for (int k = 0; k < 3; ++k) { P[k] = q[k]; n[k] = e[k] / d; }
    }
}

#define MAX_BORDERS 64

/* RouteLaneHeights.borders_at: (tau, dtau/dS) of the lane borders at route station S (centre,
   left lanes outwards, right lanes outwards; at most MAX_BORDERS); returns how many (0: no
   lane-height piece there). */
static int lane_borders(const ContactArgs *a, double S, double *tau, double *rate) {
    double sr, dsr;
    const double *pc = lane_piece(a, S, &sr, &dsr);
    if (!pc) return 0;
    const double *secs = a->lhs + 3 * (int)pc[7];
    const double *sec = secs + 3 * last_le(secs, 3, (int)pc[8], sr);
    double base, dbase, ds = sr - sec[0];
    profile(a->lho + 5 * (int)pc[9], (int)pc[10], sr, &base, &dbase, NULL);
    const double *lanes = a->lhl + 6 * (int)sec[1];
    double tl = base, tr = base, dl = dbase, dr = dbase;  /* the borders, outwards each side */
    int n = 0;
    for (int i = 0; i <= (int)sec[2] && n < MAX_BORDERS; ++i) {
        double tb = base, db = dbase;
        if (i > 0) {
            const double *ln = lanes + 6 * (i - 1);
            double w, dw;
            profile(a->lhw + 5 * (int)ln[1], (int)ln[2], ds, &w, &dw, NULL);
            if (ln[0] > 0) { tl += w; dl += dw; tb = tl; db = dl; }
            else { tr -= w; dr -= dw; tb = tr; db = dr; }
        }
        tau[n] = pc[2] * tb - pc[3];
        rate[n] = pc[2] * db * dsr;
        ++n;
    }
    return n;
}

/* The lane height's jump across tau at route station S (lane_height either side). */
static double lane_jump(const ContactArgs *a, double S, double tau) {
    double lo, hi, x1, x2;
    lane_height(a, S, tau - 1e-9, &lo, &x1, &x2);
    lane_height(a, S, tau + 1e-9, &hi, &x1, &x2);
    return fabs(hi - lo);
}

/* world.road_contact._nearest_step: the walls of the lane-height steps within 1 m of the foot
   point (s, t) (RouteLaneHeights.steps_near: lane borders, then stations), where nearer to the
   centre c, replace the contact (P, n). */
static void nearest_step(const ContactArgs *a, const double *c, double s, double t, double *P,
                         double *n) {
    double eps = 1e-9, x1, x2, tau[MAX_BORDERS], rate[MAX_BORDERS];
    double best = sqrt((c[0] - P[0]) * (c[0] - P[0]) + (c[1] - P[1]) * (c[1] - P[1])
                       + (c[2] - P[2]) * (c[2] - P[2]));
    int nb = lane_borders(a, s, tau, rate);
    for (int i = 0; i < nb; ++i) {
        if (fabs(tau[i] - t) > 1.0) continue;
        if (lane_jump(a, s, tau[i]) > 1e-6)
            step_wall(a, c, s, tau[i] - eps, s, tau[i] + eps, &best, P, n);
    }
    for (int i = 0; i < a->nlhb; ++i) {
        double sb = a->lhb[i], lo, hi;
        if (sb < s - 1.0 || sb > s + 1.0) continue;
        lane_height(a, sb - eps, t, &lo, &x1, &x2);
        lane_height(a, sb + eps, t, &hi, &x1, &x2);
        if (fabs(hi - lo) > 1e-6) step_wall(a, c, sb - eps, t, sb + eps, t, &best, P, n);
    }
}

static double clip_step(double x) { return x < -5.0 ? -5.0 : (x > 5.0 ? 5.0 : x); }

static double vdot(const double *x, const double *y) {
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
}

/* world.road_contact._swings: a step reversing the one before without shrinking to half */
static int swings(double step, double before) {
    return step * before < 0.0 && fabs(step) >= 0.5 * fabs(before);
}

/* world.road_contact._breakpoint_between: the first of the n sorted points in [a, b] (either
   order) into *x; 0 if none. */
static int breakpoint_between(const double *pts, int n, double a, double b, double *x) {
    double lo = a < b ? a : b, hi = a < b ? b : a;
    int l = 0, h = n;  /* first index with pts >= lo */
    while (l < h) {
        int m = (l + h) / 2;
        if (pts[m] < lo) l = m + 1; else h = m;
    }
    if (l < n && pts[l] <= hi) { *x = pts[l]; return 1; }
    return 0;
}

/* A crease line (world.road_contact._crease_lines): coordinate `axis` (0: s, 1: t) is x, or
   (border >= 0) the lane border `border` of `count` at the other coordinate. */
typedef struct { int axis, border, count; double x; } CreaseLine;

/* The line's coordinate and its rate at the other coordinate u; 0 if the border is gone. */
static int crease_at(const ContactArgs *a, const CreaseLine *L, double u, double *x,
                     double *rate) {
    if (L->border < 0) { *x = L->x; *rate = 0.0; return 1; }
    double tau[MAX_BORDERS], r[MAX_BORDERS];
    if (lane_borders(a, u, tau, r) != L->count) return 0;
    *x = tau[L->border];
    *rate = r[L->border];
    return 1;
}

/* world.road_contact._on_crease: the foot point on one crease line from (s1, t1); returns
   the iterations it took and sets s, t, P and the normal (c - P) / |c - P|, or returns 0. */
static int on_crease(const ContactArgs *a, const double *c, const CreaseLine *L, double s1,
                     double t1, double *s, double *t, double *P, double *n) {
    double st[2] = {s1, t1}, Q[3], Ps[3], Pt[3], d[3], tg[3], rate;
    int axis = L->axis, free = 1 - axis, its = 0, ok = 0;
    while (its < 20) {
        ++its;
        if (!crease_at(a, L, st[free], &st[axis], &rate)) return 0;
        road_frame(a, st[0], st[1], Q, Ps, Pt);
        const double *pu = axis == 0 ? Pt : Ps, *px = axis == 0 ? Ps : Pt;
        for (int i = 0; i < 3; ++i) { tg[i] = pu[i] + rate * px[i]; d[i] = c[i] - Q[i]; }
        double du = vdot(d, tg) / vdot(tg, tg);  /* along the crease */
        st[free] += clip_step(du);
        if (fabs(du) < 1e-10) { ok = 1; break; }
    }
    if (!ok || !crease_at(a, L, st[free], &st[axis], &rate)) return 0;
    road_frame(a, st[0], st[1], Q, Ps, Pt);
    for (int i = 0; i < 3; ++i) d[i] = c[i] - Q[i];
    double lean[2];  /* the 1-D step each side would take off the crease */
    for (int k = 0; k < 2; ++k) {
        double u[2] = {st[0], st[1]}, X[3];
        u[axis] += k == 0 ? -1e-9 : 1e-9;
        road_frame(a, u[0], u[1], X, Ps, Pt);
        const double *pu = axis == 0 ? Ps : Pt;
        lean[k] = vdot(d, pu) / vdot(pu, pu);
    }
    if (!(lean[0] >= -1e-10 && lean[1] <= 1e-10)) return 0;
    double norm = sqrt(vdot(d, d));
    *s = st[0];
    *t = st[1];
    for (int i = 0; i < 3; ++i) { P[i] = Q[i]; n[i] = d[i] / norm; }
    return its;
}

/* world.road_contact._crease_foot: the foot point on a crease the iteration swung across
   (from (sp[0], tp[0]) to (sp[1], tp[1])): a record station, a lateral crease, a lane-height
   kink, in that order; returns the iterations it took (0: none). */
static int crease_foot(const ContactArgs *a, const double *c, const double *sp,
                       const double *tp, double *s, double *t, double *P, double *n) {
    CreaseLine L = {0, -1, 0, 0.0};
    int it;
    if (a->cs && breakpoint_between(a->cs, a->ncs, sp[0], sp[1], &L.x)) {
        L.axis = 0;
        if ((it = on_crease(a, c, &L, sp[1], tp[1], s, t, P, n))) return it;
    }
    if (a->ct && breakpoint_between(a->ct, a->nct, tp[0], tp[1], &L.x)) {
        L.axis = 1;
        if ((it = on_crease(a, c, &L, sp[1], tp[1], s, t, P, n))) return it;
    }
    if (!a->nlh) return 0;
    double tau[MAX_BORDERS], rate[MAX_BORDERS];
    double lo = tp[0] < tp[1] ? tp[0] : tp[1], hi = tp[0] < tp[1] ? tp[1] : tp[0];
    int count = lane_borders(a, sp[1], tau, rate);
    for (int k = 0; k < count; ++k) {
        if (!(lo <= tau[k] && tau[k] <= hi)) continue;
        if (lane_jump(a, sp[1], tau[k]) <= 1e-6) {  /* a kink (a step is nearest_step's) */
            CreaseLine B = {1, k, count, 0.0};
            return on_crease(a, c, &B, sp[1], tp[1], s, t, P, n);
        }
    }
    return 0;
}

/* road_frame through a one-point cache (s, t, P, Ps, Pt: 11 doubles, or NULL): a wheel's
   solve starts where its last one ended, so its first frame is the last one's final frame
   (the road is immutable: the same (s, t) gives the same frame to the last bit). */
static void frame_cached(const ContactArgs *a, double *cache, double s, double t, double *P,
                         double *Ps, double *Pt) {
    if (cache && same(cache[0], s) && same(cache[1], t)) {
        for (int i = 0; i < 3; ++i) {
            P[i] = cache[2 + i]; Ps[i] = cache[5 + i]; Pt[i] = cache[8 + i];
        }
        return;
    }
    road_frame(a, s, t, P, Ps, Pt);
    if (cache) {
        cache[0] = s; cache[1] = t;
        for (int i = 0; i < 3; ++i) {
            cache[2 + i] = P[i]; cache[5 + i] = Ps[i]; cache[8 + i] = Pt[i];
        }
    }
}

/* world.road_contact.foot_points for one centre; returns iterations, negated if the step
   never fell below the tolerance. */
static int foot(ContactArgs *a, const double *c, double *s, double *t, double *P,
                double *n, double *cache) {
    double Ps[3], Pt[3], last = 0.0, last_ds = 0.0, last_dt = 0.0;
    int it = 0, ok = 0, on_crease = 0;
    while (it < 20) {
        frame_cached(a, cache, *s, *t, P, Ps, Pt);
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
        double step = fabs(ds) > fabs(dt) ? fabs(ds) : fabs(dt);
        if (step < 1e-10) { ok = 1; break; }
        /* converging linearly at the ratio r = step / last: the steps still to come sum to
           about step r / (1 - r) (world.road_contact.foot_points) */
        if (it > 1 && step < 0.5 * last && step * step / (last - step) < 1e-10) {
            ok = 1;
            break;
        }
        if (it > 1 && (swings(ds, last_ds) || swings(dt, last_dt))) {  /* over a ridge */
            double sp[2] = {*s - ds, *s}, tp[2] = {*t - dt, *t};
            int extra = crease_foot(a, c, sp, tp, s, t, P, n);
            if (extra) {
                it += extra;
                ok = on_crease = 1;
                a->on_crease += 1.0;
                break;
            }
        }
        last = step;
        last_ds = ds;
        last_dt = dt;
    }
    if (!on_crease) {
        frame_cached(a, cache, *s, *t, P, Ps, Pt);
        n[0] = Ps[1] * Pt[2] - Ps[2] * Pt[1];
        n[1] = Ps[2] * Pt[0] - Ps[0] * Pt[2];
        n[2] = Ps[0] * Pt[1] - Ps[1] * Pt[0];
        double norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int i = 0; i < 3; ++i) n[i] /= norm;
    }
    if (a->nlh) nearest_step(a, c, *s, *t, P, n);
    return ok ? it : -it;
}

int contact_foot(ContactArgs *a, const double *c, double *s, double *t, double *P,
                 double *n) {
    return foot(a, c, s, t, P, n, NULL);
}

/* Place every wheel's plane at its foot point (mjData.xpos must be current). */
void contact_place(ContactArgs *a, const double *xpos, double *mocap_pos, double *mocap_quat) {
    for (int w = 0; w < a->nwheel; ++w) {
        double *P = a->pos + 3 * w, *n = a->normal + 3 * w;
        double *cache = a->cache ? a->cache + 11 * w : NULL;
        int it = foot(a, xpos + 3 * a->body[w], a->s + w, a->t + w, P, n, cache);
        a->iterations[w] = it;
        if (it < 0) a->failures += 1;
        a->solves += 1.0;
        a->iterated += it < 0 ? -it : it;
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
        + [(name, _P) for name in ("lhp", "lhm", "lho", "lhs", "lhl", "lhw", "lhh", "lhb")]
        + [("nlh", ctypes.c_int), ("nlhb", ctypes.c_int)]
        + [("cache", _P), ("trig", _P), ("ktrig", _P)]
        + [("cs", _P), ("ct", _P), ("ncs", ctypes.c_int), ("nct", ctypes.c_int)]
        + [(name, ctypes.c_double) for name in ("solves", "iterated", "on_crease")]
    )


def declare(lib) -> None:
    """Set the ctypes signatures of the contact functions in a loaded kernel library."""
    lib.contact_struct_size.restype = ctypes.c_int
    lib.contact_place.argtypes = [ctypes.POINTER(ContactArgs), _P, _P, _P]
    lib.contact_place.restype = None
    lib.contact_frame.argtypes = [ctypes.POINTER(ContactArgs), ctypes.c_double, ctypes.c_double]
    lib.contact_frame.argtypes += [_P, _P, _P]
    lib.contact_frame.restype = None
    lib.contact_foot.argtypes = [ctypes.POINTER(ContactArgs), _P, _P, _P, _P, _P]
    lib.contact_foot.restype = ctypes.c_int
    if lib.contact_struct_size() != ctypes.sizeof(ContactArgs):
        raise RuntimeError("wheel contact kernel: ctypes mirror does not match the C layout")


__all__ = ["CONTACT_SOURCE", "ContactArgs", "declare"]
