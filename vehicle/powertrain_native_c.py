"""C text of the compiled powertrain step (`pt_step`): `Powertrain.step` + `Transmission.select`.

Line for line the Python of `vehicle.powertrain`, `vehicle.transmission`,
`vehicle.torque_converter` and `vehicle.engine` (`ScalarEngine`), in the same operation order;
the ctypes mirrors, parameter binding and state transfer are in `vehicle.powertrain_native`,
which explains why it is compiled.
"""

SOURCE = r"""
#include <math.h>
#define MAXG 16
typedef struct {
    double ratios[MAXG]; double eff[MAXG]; double up[MAXG]; double down[MAXG];
    const double *wot_w; const double *wot_t;
    const double *grid_w; const double *grid_t; const double *bsfc;
    double idle_fuel;
    double final_drive, min_w, max_w, rpm_per_radps, max_sched_rpm;
    double shift_dwell, shift_time, knee, kickdown_knee, gain, demand_filter;
    double k_mot, src_max, w_idle, w_max;
    double inv_k2, inv_k2c, csr, stall_tr, overrun;
    double j_e, lock_on, lock_off, lag, gov_gain, j_t, t_drag;
    double lock_delay, lock_capacity, lock_ramp, lock_release, lock_release_bar;
    int top, n_wot, n_gw, n_gt;
} PtParams;

typedef struct {
    double tss, ratio_from, box_demand;
    double lock_cap, release_rate, w_e, w_t_free, w_t_prev, combustion, t_eng, demand;
    int gear, locked, lock_wanted, pad;
} PtState;

typedef struct { double drive, w_e, w_t, t_eng, j_refl, fuel; int gear, locked; } PtOut;

static double pt_interp(double x, const double *xs, const double *ys, int n) {
    if (x <= xs[0]) return ys[0];
    if (x >= xs[n - 1]) return ys[n - 1];
    int i = 0;
    while (i + 2 < n && xs[i + 1] <= x) ++i;
    double t = (x - xs[i]) / (xs[i + 1] - xs[i]);
    return ys[i] + t * (ys[i + 1] - ys[i]);
}
static double pt_motoring(const PtParams *p, double w) {
    double r = w / p->src_max;
    return p->k_mot * (9.0 * r * r + 14.0 * r);
}
static double pt_motoring_slope(const PtParams *p, double w) {
    double r = w / p->src_max;
    return p->k_mot * (18.0 * r + 14.0) / p->src_max;
}
static double pt_max_torque(const PtParams *p, double w) {
    return pt_interp(w, p->wot_w, p->wot_t, p->n_wot);
}
static double pt_throttle_for_torque(const PtParams *p, double w, double t) {
    double low = pt_motoring(p, w);
    double span = pt_max_torque(p, w) - low;
    span = 1e-6 > span ? 1e-6 : span;
    double u = (t - low) / span;
    return u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
}
static void pt_pump(const PtParams *p, double wp, double wt, double *tp, double *slope) {
    double w = wp > 0.0 ? wp : 0.0;
    if (wt <= p->csr * w) { *tp = w * w * p->inv_k2; *slope = 2.0 * w * p->inv_k2; return; }
    double c = p->inv_k2c;
    if (wt > w) c *= p->overrun;
    *tp = w * (w - wt) * c;
    *slope = (2.0 * w - wt) * c;
}
static double pt_torque_ratio(const PtParams *p, double sr) {
    if (sr >= p->csr) return 1.0;
    double s = sr > 0.0 ? sr : 0.0;
    return p->stall_tr - (p->stall_tr - 1.0) * s / p->csr;
}
/* ScalarEngine.fuel_rate_gps: bilinear BSFC, Willans line below the grid, idle floor. */
static int pt_cell(const double *g, int n, double x) {
    int c = 0;
    while (c < n && g[c] <= x) ++c;
    c -= 1;
    c = c > 0 ? c : 0;
    return c < n - 2 ? c : n - 2;
}
static double pt_fuel(const PtParams *p, double speed, double torque) {
    const double *gw = p->grid_w, *gt = p->grid_t;
    int nw = p->n_gw, nt = p->n_gt;
    double w = 0.0 > speed ? 0.0 : speed;
    double lw = gw[0] > w ? gw[0] : w;
    lw = gw[nw - 1] < lw ? gw[nw - 1] : lw;
    double t_min = gt[0];
    double lt = t_min > torque ? t_min : torque;
    lt = gt[nt - 1] < lt ? gt[nt - 1] : lt;
    int i = pt_cell(gw, nw, lw), j = pt_cell(gt, nt, lt);
    double fw = (lw - gw[i]) / (gw[i + 1] - gw[i]);
    double ft = (lt - gt[j]) / (gt[j + 1] - gt[j]);
    const double *b0 = p->bsfc + i * nt, *b1 = p->bsfc + (i + 1) * nt;
    double low = b0[j] + ft * (b0[j + 1] - b0[j]);
    double high = b1[j] + ft * (b1[j + 1] - b1[j]);
    double bsfc = low + fw * (high - low);
    double fuel;
    if (torque >= t_min) {
        fuel = bsfc * torque * w / 3.6e6;
    } else {
        double t_closed = pt_motoring(p, w);
        double span = t_min - t_closed;
        span = 1e-6 > span ? 1e-6 : span;
        double frac = (torque - t_closed) / span;
        frac = frac < 0.0 ? 0.0 : (frac > 1.0 ? 1.0 : frac);
        fuel = frac * bsfc * t_min * w / 3.6e6;
    }
    if (w <= 1.05 * p->w_idle && fuel < p->idle_fuel) fuel = p->idle_fuel;
    return fuel;
}

static double box_overall(const PtParams *p, int g) { return p->ratios[g] * p->final_drive; }
static double box_effective(const PtParams *p, const PtState *s) {
    double target = box_overall(p, s->gear);
    double progress = s->tss / p->shift_time;
    if (progress >= 1.0 || s->gear == 0 || s->ratio_from == 0.0) return target;
    return s->ratio_from + (target - s->ratio_from) * progress;
}
static double box_rate(const PtParams *p, const PtState *s) {
    if (s->gear == 0 || s->ratio_from == 0.0 || s->tss >= p->shift_time) return 0.0;
    return (box_overall(p, s->gear) - s->ratio_from) / p->shift_time;
}
static void box_engage(const PtParams *p, PtState *s, int g) {
    if (g == s->gear) return;
    s->ratio_from = box_effective(p, s);
    s->gear = g;
    s->tss = 0.0;
}
static int box_initial(const PtParams *p, double speed) {
    int g = 1;
    while (g < p->top && speed > p->up[g - 1]) ++g;
    return g;
}
/* Transmission.demand_factor */
static double box_demand_factor(const PtParams *p, double demand, double knee) {
    double excess = demand - knee;
    excess = 0.0 > excess ? 0.0 : excess;
    excess = excess / (1.0 - knee);
    return 1.0 + p->gain * (1.0 < excess ? 1.0 : excess);
}
static int box_scheduled(const PtParams *p, double speed, int current, double demand,
                         double wheel) {
    int g = current > 1 ? current : 1;
    double f_up = box_demand_factor(p, demand, p->knee);
    double f_down = box_demand_factor(p, demand, p->kickdown_knee);
    if (g < p->top && speed > p->up[g - 1] * f_up) return g + 1;
    if (g > 1 && speed < p->down[g - 2] * f_down) {
        double w_t = fabs(wheel) * box_overall(p, g - 1);
        if (w_t * p->rpm_per_radps <= p->max_sched_rpm) return g - 1;
    }
    return g;
}
static int box_request_allowed(const PtParams *p, const PtState *s, int g, double wheel) {
    if (g == 0 || g == s->gear) return 1;
    double w_t = fabs(wheel) * box_overall(p, g);
    if (w_t > p->max_w) return 0;
    return g == 1 || w_t >= p->min_w;
}
/* Transmission.select; request < 0 means none (validated in Python). */
static void box_select(const PtParams *p, PtState *s, double dt, int request, double speed,
                       double wheel, double demand) {
    s->tss += dt;
    s->box_demand += (demand - s->box_demand) * dt / (p->demand_filter + dt);
    if (request >= 0 && box_request_allowed(p, s, request, wheel)) {
        box_engage(p, s, request);
        return;
    }
    if (s->tss < p->shift_dwell && s->gear != 0) return;
    if (s->gear == 0) { box_engage(p, s, box_initial(p, speed)); return; }
    box_engage(p, s, box_scheduled(p, speed, s->gear, s->box_demand, wheel));
}

/* Powertrain.step (fuel and brakes excepted). */
void pt_step(const PtParams *p, PtState *s, double dt, double throttle, double brake_bar,
             int request, double wheel_in, double speed_in, PtOut *o) {
    double u = throttle > 0.0 ? throttle : 0.0;
    u = u > 1.0 ? 1.0 : u;
    double wheel = isfinite(wheel_in) ? wheel_in : 0.0;
    double speed = isfinite(speed_in) ? speed_in : 0.0;
    box_select(p, s, dt, request, speed, wheel, s->demand);
    int gear = s->gear;
    double n = box_effective(p, s);
    double w_t = gear ? wheel * n : s->w_t_free;
    int want = gear > 0 && !(brake_bar > p->lock_release_bar)
               && speed > (s->lock_wanted ? p->lock_off : p->lock_on)
               && w_t > 1.1 * p->w_idle && (s->lock_wanted || s->tss >= p->lock_delay);
    s->lock_wanted = want;
    if (want) {
        double c = s->lock_cap + p->lock_ramp * dt;
        s->lock_cap = p->lock_capacity < c ? p->lock_capacity : c;
        s->release_rate = 0.0;
    } else {
        if (s->release_rate == 0.0) {
            double te = fabs(s->t_eng);
            s->lock_cap = te < s->lock_cap ? te : s->lock_cap;
            double mc = 1.0 > s->lock_cap ? 1.0 : s->lock_cap;
            s->release_rate = mc / p->lock_release;
        }
        double c = s->lock_cap - s->release_rate * dt;
        s->lock_cap = 0.0 > c ? 0.0 : c;
    }
    if (gear == 0) { s->lock_cap = 0.0; s->locked = 0; }
    double cap = s->lock_cap;
    double w_e = s->locked ? w_t : s->w_e;
    double u_driver = u;
    if (w_e > p->w_max) u = 0.0;
    double t_mot = pt_motoring(p, w_e);
    double t_pump, slope;
    if (s->locked) { t_pump = 0.0; slope = 0.0; }
    else {
        pt_pump(p, w_e, w_t, &t_pump, &slope);
        double t_gov = t_pump + p->gov_gain * (p->w_idle - w_e);
        double u_gov = pt_throttle_for_torque(p, w_e, t_gov);
        u = u_gov > u ? u_gov : u;
    }
    double t_max = pt_max_torque(p, w_e);
    double demand = (t_mot + u_driver * (t_max - t_mot)) / t_max;
    s->demand = demand > 0.0 ? demand : 0.0;
    double target = u * (t_max - t_mot);
    s->combustion += (target - s->combustion) * dt / (p->lag + dt);
    double t_eng = t_mot + s->combustion;
    s->t_eng = t_eng;
    double a_t = (w_t - s->w_t_prev) / dt;
    s->w_t_prev = w_t;
    double slip = w_e - w_t;
    double t_hold = t_eng - t_pump - p->j_e * a_t;
    double t_turbine, w_e_new;
    if (cap > 0.0 && fabs(t_hold) <= cap && (s->locked || fabs(slip) < 1e-9)) {
        s->locked = 1; t_turbine = t_eng; w_e_new = w_t;
    } else {
        double direction = slip != 0.0 ? slip : t_hold;
        double t_clutch = cap > 0.0 ? copysign(cap, direction) : 0.0;
        double denom = p->j_e + dt * (slope - pt_motoring_slope(p, w_e));
        w_e_new = w_e + dt * (t_eng - t_pump - t_clutch) / denom;
        int crossed = cap > 0.0 && (w_e_new - w_t) * direction <= 0.0;
        if (crossed && fabs(t_hold) <= cap) {
            s->locked = 1; t_turbine = t_eng; w_e_new = w_t;
        } else {
            s->locked = 0;
            if (crossed) w_e_new = w_t;
            double sr = w_e > 1e-6 ? w_t / w_e : 1.0;
            double ratio = t_pump > 0.0 ? pt_torque_ratio(p, sr) : 1.0;
            t_turbine = ratio * t_pump + t_clutch;
            w_e_new = w_e_new > 0.0 ? w_e_new : 0.0;
        }
    }
    s->w_e = w_e_new;
    double drive, j_refl;
    if (gear) {
        double eta = p->eff[gear];
        drive = t_turbine >= 0.0 ? t_turbine * n * eta : t_turbine * n / eta;
        double j_side = p->j_t + (s->locked ? p->j_e : 0.0);
        j_refl = j_side * n * n;
        double rate = box_rate(p, s);
        if (rate > 0.0) drive -= j_side * n * wheel * rate;
    } else {
        double k_slope = p->t_drag + (0.0 > w_e ? 0.0 : w_e) * p->inv_k2c;
        s->w_t_free += dt * (t_turbine - p->t_drag * s->w_t_free) / (p->j_t + dt * k_slope);
        drive = 0.0; j_refl = 0.0;
    }
    o->drive = drive; o->w_e = w_e_new; o->w_t = w_t; o->t_eng = t_eng; o->j_refl = j_refl;
    o->fuel = pt_fuel(p, w_e_new, t_eng);
    o->gear = gear; o->locked = s->locked;
}
"""
