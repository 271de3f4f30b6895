"""The dual UKF's process and measurement models in C, for the compiled filter step.

A line-by-line transcription of `estimation.road_models` (eq. 2.14-2.29 as corrected there):
the same formulas in the same operation order, so the compiled step rounds like the numpy
reference up to the summation order of its small matrix products (tests/test_ukf_native.py
holds them together to 1e-12). Each model maps the `N` sigma-point rows of `x` (row major,
`n` columns) to the `N` rows of `out`; `in` holds the step's inputs, `c` the constants in the
field order of `road_models.ModelConstants` (checked by `ukf_native.CONSTANT_FIELDS`).
`ukf_native` compiles this text together with the filter core (`ukf_native_c.SOURCE`).
"""

from __future__ import annotations

# Inputs per model: long [accel_increment, r vy, rotating-mass ratio], lat and lumped
# [road-wheel angle, vx, grade, grade rate] (road_models.LongitudinalInputs, LateralInputs).
SOURCE = r"""
#include <math.h>
#include <string.h>

typedef struct {
    double mass, l_f, l_r, c_front, c_rear, izz, ms, h_r, i_eq, k_roll, c_roll, drag, pitch,
        min_speed, g, bank_h;
} Consts;

enum { MODEL_LONG = 0, MODEL_LAT = 1, MODEL_LUMPED = 2 };

/* longitudinal_process: [vx, vx_rate, grade, grade_rate (, ax_bias)] */
static void long_fx(const double *x, double *out, int N, int n, double dt, const double *in,
                    const Consts *c) {
    for (int k = 0; k < N; ++k) {
        const double *s = x + k * n;
        double *o = out + k * n;
        double vx = s[0], ax = s[1], grade = s[2], rate = s[3];
        o[0] = vx + dt * ax;
        double drag = 2.0 * c->drag / c->mass * vx * ax * dt;
        o[1] = ax + in[0] - c->g * cos(grade) * dt * rate - drag;
        o[2] = grade + dt * rate;
        o[3] = rate;
        if (n == 5) o[4] = s[4];
    }
}

/* longitudinal_measurement: [vx_wheel, ax (, force_model)] */
static void long_hx(const double *x, double *out, int N, int n, const double *in,
                    const Consts *c) {
    int m = n == 5 ? 3 : 2;
    for (int k = 0; k < N; ++k) {
        const double *s = x + k * n;
        double *z = out + k * m;
        double g = c->g;
        z[0] = s[0];
        double road = s[1] - in[1] + g * sin(s[2]);
        z[1] = road * (1.0 + g * cos(s[2]) * c->pitch);
        if (n == 5) {
            z[2] = road + in[2] * s[1];
            z[1] += s[4];
        }
    }
}

/* _bicycle_entries: m00, m01, m10, m11, b0, b1 */
static void bicycle(const double *in, const Consts *c, double *e) {
    double v = c->min_speed > in[1] ? c->min_speed : in[1];
    double cf = c->c_front, cr = c->c_rear, lf = c->l_f, lr = c->l_r, m = c->mass;
    double delta = in[0];
    e[0] = -(cf + cr) / (m * v);
    e[1] = (cr * lr - cf * lf) / (c->izz * v);
    e[2] = (cr * lr - cf * lf) / (m * v);
    e[3] = -(cf * lf * lf + cr * lr * lr) / (c->izz * v);
    e[4] = cf * delta / m;
    e[5] = lf * cf * delta / c->izz;
}

/* lateral_linear_system: W (6 x 7, row major), w (7) */
static void lat_system(const double *in, const Consts *c, double *W, double *w) {
    double e[6];
    bicycle(in, c, e);
    memset(W, 0, 42 * sizeof(double));
    W[0] = W[6] = e[0];
    W[1] = e[1];
    W[7] = e[2] - in[1];
    W[8] = e[3];
    W[13] = e[2];
    W[3 * 7 + 2] = 1.0;
    W[4 * 7 + 5] = -c->k_roll / c->i_eq;
    W[5 * 7 + 4] = 1.0;
    W[5 * 7 + 5] = -c->c_roll / c->i_eq;
    /* bank rotation: the tyres slip on vy + h bank_rate */
    W[3 * 7 + 0] = W[3 * 7 + 6] = c->bank_h * e[0];
    W[3 * 7 + 1] = c->bank_h * e[1];
    double wv[7] = {e[4], e[5], 0.0, 0.0, 0.0, 0.0, e[4]};
    memcpy(w, wv, sizeof wv);
}

/* lateral_substeps */
static int substeps(double dt, const double *in, const Consts *c) {
    double v = c->min_speed > in[1] ? c->min_speed : in[1];
    double lam_vy = (c->c_front + c->c_rear) / (c->mass * v);
    double lam_r = (c->c_front * (c->l_f * c->l_f) + c->c_rear * (c->l_r * c->l_r))
                   / (c->izz * v);
    double omega = sqrt(c->k_roll / c->i_eq);
    double fast = lam_vy + lam_r > 2.0 * omega ? lam_vy + lam_r : 2.0 * omega;
    int n_sub = (int)ceil(dt * fast / 0.6);
    return n_sub > 1 ? n_sub : 1;
}

/* lateral_derivatives_from (first return value), one row */
static void lat_deriv(const double *s, double *d, const double *W, const double *w,
                      const double *in, const Consts *c) {
    double g_cos = c->g * cos(in[2]);
    double full[7];
    for (int j = 0; j < 7; ++j) {
        double acc = 0.0;
        for (int i = 0; i < 6; ++i) acc += s[i] * W[i * 7 + j];
        full[j] = acc + w[j];
    }
    double bank = s[2], roll = s[4];
    double gravity = sin(bank) * g_cos;
    for (int j = 0; j < 6; ++j) d[j] = full[j];
    d[0] -= gravity;
    double ay_kin = full[6] - gravity;
    double q_road = (s[1] * sin(bank) - in[3]) / cos(bank);
    double az_kin = s[3] * s[0] - q_road * in[1];
    double roll_term = sin(roll + bank) * g_cos;
    roll_term += ay_kin * cos(roll);
    roll_term += az_kin * sin(roll);
    roll_term *= c->ms * c->h_r / c->i_eq;
    d[5] += roll_term;
}

/* lumped_process's derivatives, one row */
static void lumped_deriv(const double *s, double *d, const double *e, const double *in,
                         const Consts *c) {
    double g_cos = c->g * cos(in[2]);
    double ty0 = s[0] * e[0] + s[1] * e[2] + e[4];
    double ty1 = s[0] * e[1] + s[1] * e[3] + e[5];
    d[0] = ty0 - g_cos * sin(s[2]) - s[1] * in[1];
    d[1] = ty1;
    d[2] = s[3];
    d[3] = 0.0;
}

/* lateral_process / lumped_process: Heun steps, row by row */
static void lat_fx(int model, const double *x, double *out, int N, int n, double dt,
                   const double *in, const Consts *c) {
    int n_sub = substeps(dt, in, c);
    double h = dt / n_sub, W[42], w[7], e[6];
    if (model == MODEL_LAT) lat_system(in, c, W, w);
    else bicycle(in, c, e);
    for (int k = 0; k < N; ++k) {
        double s[6], k1[6], k2[6], t[6];
        memcpy(s, x + k * n, n * sizeof(double));
        for (int step = 0; step < n_sub; ++step) {
            if (model == MODEL_LAT) lat_deriv(s, k1, W, w, in, c);
            else lumped_deriv(s, k1, e, in, c);
            for (int i = 0; i < n; ++i) t[i] = s[i] + h * k1[i];
            if (model == MODEL_LAT) lat_deriv(t, k2, W, w, in, c);
            else lumped_deriv(t, k2, e, in, c);
            for (int i = 0; i < n; ++i) s[i] = s[i] + (0.5 * h) * (k1[i] + k2[i]);
        }
        memcpy(out + k * n, s, n * sizeof(double));
    }
}

/* lateral_measurement / lumped_measurement: [ay, yaw gyro] */
static void lat_hx(int model, const double *x, double *out, int N, int n, const double *in,
                   const Consts *c) {
    double W[42], w[7], e[6];
    if (model == MODEL_LAT) lat_system(in, c, W, w);
    else bicycle(in, c, e);
    double g_cos = c->g * cos(in[2]);
    double k_roll = c->ms * c->h_r / c->i_eq;
    for (int k = 0; k < N; ++k) {
        const double *s = x + k * n;
        double *z = out + 2 * k;
        if (model == MODEL_LUMPED) {
            z[0] = s[0] * e[0] + s[1] * e[2] + e[4];
            z[1] = s[1];
            continue;
        }
        double f5 = 0.0, f6 = 0.0;
        for (int i = 0; i < 6; ++i) {
            f5 += s[i] * W[i * 7 + 5];
            f6 += s[i] * W[i * 7 + 6];
        }
        f5 += w[5];
        f6 += w[6];
        double bank = s[2], roll = s[4];
        double sin_bank = sin(bank), sin_total = sin(roll + bank);
        double cos_roll = cos(roll), sin_roll = sin(roll);
        double ay_kin = f6 - g_cos * sin_bank;
        double q_road = (s[1] * sin_bank - in[3]) / cos(bank);
        double az_kin = s[3] * s[0] - q_road * in[1];
        double body_y = ay_kin * cos_roll + az_kin * sin_roll + g_cos * sin_total;
        double roll_acc = f5 + k_roll * body_y;
        z[0] = body_y - c->h_r * roll_acc;
        z[1] = s[1] * cos_roll - q_road * sin_roll;
    }
}

static void model_fx(int model, const double *x, double *out, int N, int n, double dt,
                     const double *in, const Consts *c) {
    if (model == MODEL_LONG) long_fx(x, out, N, n, dt, in, c);
    else lat_fx(model, x, out, N, n, dt, in, c);
}

static void model_hx(int model, const double *x, double *out, int N, int n, const double *in,
                     const Consts *c) {
    if (model == MODEL_LONG) long_hx(x, out, N, n, in, c);
    else lat_hx(model, x, out, N, n, in, c);
}
"""
