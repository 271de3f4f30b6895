"""The compiled filter step: `VectorisedUkf.predict` + `update` with an `InnovationGate`, in C.

`ukf_step` does what `estimation.ukf` does for one filter step, in the same order and with the
same formulas: Merwe sigma points from the upper Cholesky factor of (n + lambda) P (LAPACK
`dpotrf`'s column order), the process model (`road_models_c`), the unscented transform with
Wc applied as a column, Q times the noise scale, symmetrisation, the redraw from the prior,
the measurement model, the gate's per-component jump / drift decisions with its covariance
inflation and the redone transform (`innovation_gate.InnovationGate.screen`), the finite and
ungated components' block of the transform, the closed-form inverse up to 3 x 3
(`ukf_linalg._inverse`) and the Kalman correction, then, when given, the roll-rate gyro's
linear update (`roll_gyro.roll_rate_update`, ungated, the same operations in numpy's order:
`sum_update`) on whatever the step commits. Nothing is committed (state, covariance,
gate history) unless the step completes: a Cholesky factor that fails (a covariance that needs
`ukf_linalg._repair`) returns 1 and the caller runs the Python step from the unchanged state.
A singular innovation covariance returns 2 with the prediction committed and no correction, as
`update` skips it.
"""

from __future__ import annotations

SOURCE = r"""
typedef struct {
    int n, m, model, has_gate, drift_steps;
    double spread, dt, scale, gate_sigma, target_var, max_inflation;
    const double *in;                        /* the model's step inputs */
    const double *wm, *wc, *Q, *R;
    const Consts *c;
    double *x, *P, *z;                       /* x, P in and out; z: NaN = missing */
    double *gate_prev, *gate_faulted, *gate_run;  /* the gate's history, in and out */
    double *nu, *nu_std;                     /* out: innovation and 1-sigma, NaN unused */
    double nis;
    int used, gated, dof, updated, inflated, finite;
    /* after the update, a linear scalar measurement z = x[sum_i] + x[sum_j] (the roll-rate
       gyro, estimation.roll_gyro); NaN z: none */
    double sum_z, sum_r_std;
    int sum_i, sum_j;
} UkfArgs;

int ukf_args_size(void) { return (int)sizeof(UkfArgs); }

#define MAXN 6
#define MAXM 3
#define MAXS (2 * MAXN + 1)

/* Upper U with U^T U = spread P (dpotrf, upper); rows x, x + U_k, x - U_k. 0 if factored. */
static int draw(const double *x, const double *P, int n, double spread, double *sig) {
    double U[MAXN * MAXN];
    for (int i = 0; i < n * n; ++i) U[i] = spread * P[i];
    for (int j = 0; j < n; ++j) {
        double ajj = U[j * n + j];
        for (int k = 0; k < j; ++k) ajj -= U[k * n + j] * U[k * n + j];
        if (!(ajj > 0.0)) return 1;
        ajj = sqrt(ajj);
        U[j * n + j] = ajj;
        for (int i = j + 1; i < n; ++i) {
            double a = U[j * n + i];
            for (int k = 0; k < j; ++k) a -= U[k * n + j] * U[k * n + i];
            U[j * n + i] = a / ajj;
        }
    }
    for (int i = 0; i < n; ++i) {
        sig[i] = x[i];
        for (int j = 0; j < n; ++j) {
            double u = j >= i ? U[i * n + j] : 0.0;
            sig[(1 + i) * n + j] = x[j] + u;
            sig[(1 + n + i) * n + j] = x[j] - u;
        }
    }
    return 0;
}

/* _transform: mean, deviations (N x d), covariance dev^T (wc dev) + noise * scale */
static void transform(const double *rows, int N, int d, const double *wm, const double *wc,
                      const double *noise, double scale, double *mean, double *dev,
                      double *cov) {
    for (int j = 0; j < d; ++j) {
        double acc = 0.0;
        for (int k = 0; k < N; ++k) acc += wm[k] * rows[k * d + j];
        mean[j] = acc;
    }
    double wdev[MAXS * MAXN];
    for (int k = 0; k < N; ++k)
        for (int j = 0; j < d; ++j) {
            dev[k * d + j] = rows[k * d + j] - mean[j];
            wdev[k * d + j] = wc[k] * dev[k * d + j];
        }
    for (int i = 0; i < d; ++i)
        for (int j = 0; j < d; ++j) {
            double acc = 0.0;
            for (int k = 0; k < N; ++k) acc += dev[k * d + i] * wdev[k * d + j];
            cov[i * d + j] = acc + (scale == 1.0 ? noise[i * d + j] : noise[i * d + j] * scale);
        }
}

static void symmetrise(double *P, int n) {
    for (int i = 0; i < n; ++i)
        for (int j = i; j < n; ++j) {
            double s = (P[i * n + j] + P[j * n + i]) * 0.5;
            P[i * n + j] = P[j * n + i] = s;
        }
}

/* InnovationGate.screen on copies of the history; returns the inflation factor (>= 1). */
static double screen(UkfArgs *a, const double *innov, const double *S, double *prev,
                     double *faulted, double *run, int *rejected, int *inflated) {
    int m = a->m;
    double gate = a->gate_sigma, need_max = -INFINITY;
    int drifting = 0;
    for (int i = 0; i < m; ++i) {
        double x = innov[i], s = S[i * m + i], r = a->R[i * m + i];
        int ok = isfinite(x);
        double nu = ok ? x / sqrt(s > 1e-300 ? s : 1e-300) : NAN;
        int beyond = ok && fabs(nu) > gate;
        int jump = beyond && !(fabs(nu - prev[i]) <= gate);
        faulted[i] = (beyond && (faulted[i] != 0.0 || jump)) ? 1.0 : 0.0;
        int same_side = beyond && run[i] != 0.0 && ((nu > 0.0) == (prev[i] > 0.0));
        run[i] = same_side ? run[i] + 1.0 : (double)beyond;
        prev[i] = nu;
        rejected[i] = 0;
        if (faulted[i] != 0.0 || (beyond && run[i] < a->drift_steps)) {
            rejected[i] = 1;
        } else if (beyond) {
            drifting = 1;
            double sr = s - r;
            double need = (x * x / a->target_var - r) / (sr > 1e-300 ? sr : 1e-300);
            if (need > need_max) need_max = need;
        }
    }
    double inflation = 1.0;
    *inflated = 0;
    if (drifting) {
        inflation = need_max > 1.0 ? need_max : 1.0;
        if (a->max_inflation < inflation) inflation = a->max_inflation;
        if (isfinite(inflation) && inflation > 1.0) *inflated = 1;
        else inflation = 1.0;
    }
    return inflation;
}

/* ukf_linalg._inverse for 1 x 1 .. 3 x 3 (row major); 0 if invertible. */
static int inverse(const double *S, int m, double *out) {
    if (m == 1) {
        if (!(S[0] > 0.0)) return 1;
        out[0] = 1.0 / S[0];
        return 0;
    }
    if (m == 2) {
        double a = S[0], b = S[1], c = S[2], d = S[3], det = a * d - b * c;
        if (!(det > 0.0)) return 1;
        out[0] = d / det; out[1] = -b / det; out[2] = -c / det; out[3] = a / det;
        return 0;
    }
    double a = S[0], b = S[1], c = S[2], d = S[3], e = S[4], f = S[5], g = S[6], h = S[7],
           k = S[8];
    double co0 = e * k - f * h, co1 = c * h - b * k, co2 = b * f - c * e;
    double det = a * co0 + d * co1 + g * co2;
    if (!(det > 0.0)) return 1;
    double adj[9] = {co0, co1, co2, f * g - d * k, a * k - c * g, c * d - a * f,
                     d * h - e * g, b * g - a * h, a * e - b * d};
    for (int i = 0; i < 9; ++i) out[i] = adj[i] / det;
    return 0;
}

/* roll_gyro.roll_rate_update, ungated, in place: with h = e_i + e_j, P h, s = h^T P h + r^2,
   nu = z - h^T x, k = P h / s; x + k nu and P - k (P h)^T symmetrised as numpy does it
   ((A + A^T) * 0.5, each element from the unsymmetrised A). A non-finite nu: unchanged. */
static void sum_update(const UkfArgs *a, double *x, double *P) {
    int n = a->n, bi = a->sum_i, bj = a->sum_j;
    double nu = a->sum_z - (x[bi] + x[bj]);
    if (!isfinite(nu)) return;
    double ph[MAXN], k[MAXN], A[MAXN * MAXN];
    for (int i = 0; i < n; ++i) ph[i] = P[i * n + bi] + P[i * n + bj];
    double s = (ph[bi] + ph[bj]) + a->sum_r_std * a->sum_r_std;
    for (int i = 0; i < n; ++i) k[i] = ph[i] / s;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) A[i * n + j] = P[i * n + j] - k[i] * ph[j];
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) P[i * n + j] = (A[i * n + j] + A[j * n + i]) * 0.5;
    for (int i = 0; i < n; ++i) x[i] = x[i] + k[i] * nu;
}

static void commit(UkfArgs *a, double *x, double *P, const double *hist) {
    int n = a->n, m = a->m;
    if (!isnan(a->sum_z)) sum_update(a, x, P);
    double sx = 0.0, sp = 0.0;  /* VectorisedUkf._state_finite: the sums are finite */
    for (int i = 0; i < n; ++i) { a->x[i] = x[i]; sx += x[i]; }
    for (int i = 0; i < n * n; ++i) { a->P[i] = P[i]; sp += P[i]; }
    a->finite = isfinite(sx) && isfinite(sp);
    if (a->has_gate)
        for (int i = 0; i < m; ++i) {
            a->gate_prev[i] = hist[i];
            a->gate_faulted[i] = hist[m + i];
            a->gate_run[i] = hist[2 * m + i];
        }
}

int ukf_step(UkfArgs *a) {
    int n = a->n, m = a->m, N = 2 * n + 1;
    double sig[MAXS * MAXN], rows[MAXS * MAXN], dev[MAXS * MAXN], x[MAXN], P[MAXN * MAXN];
    double zs[MAXS * MAXM], zdev[MAXS * MAXM], zp[MAXM], S[MAXM * MAXM], hist[3 * MAXM];
    a->used = a->gated = a->dof = a->updated = a->inflated = 0;
    a->nis = NAN;
    for (int i = 0; i < m; ++i) a->nu[i] = a->nu_std[i] = NAN;
    if (a->has_gate)
        for (int i = 0; i < m; ++i) {
            hist[i] = a->gate_prev[i];
            hist[m + i] = a->gate_faulted[i];
            hist[2 * m + i] = a->gate_run[i];
        }
    /* predict (eq. 2.32), then the redraw from the prior */
    if (draw(a->x, a->P, n, a->spread, sig)) return 1;
    model_fx(a->model, sig, rows, N, n, a->dt, a->in, a->c);
    transform(rows, N, n, a->wm, a->wc, a->Q, a->scale, x, dev, P);
    symmetrise(P, n);
    if (draw(x, P, n, a->spread, sig)) return 1;
    int ok[MAXM], any = 0;
    for (int i = 0; i < m; ++i) { ok[i] = isfinite(a->z[i]); any |= ok[i]; }
    if (!any) { commit(a, x, P, hist); return 0; }
    model_hx(a->model, sig, zs, N, n, a->in, a->c);
    transform(zs, N, m, a->wm, a->wc, a->R, 1.0, zp, zdev, S);
    int use[MAXM], dof = 0;
    for (int i = 0; i < m; ++i) use[i] = ok[i];
    if (a->has_gate) {
        double innov[MAXM];
        int rejected[MAXM], inflated;
        for (int i = 0; i < m; ++i) innov[i] = ok[i] ? a->z[i] - zp[i] : NAN;
        double inflation = screen(a, innov, S, hist, hist + m, hist + 2 * m, rejected,
                                  &inflated);
        if (inflation > 1.0) { /* a fast real change: P inflated, the transform redone */
            for (int i = 0; i < n * n; ++i) P[i] = P[i] * inflation;
            if (draw(x, P, n, a->spread, sig)) return 1;
            model_hx(a->model, sig, zs, N, n, a->in, a->c);
            transform(zs, N, m, a->wm, a->wc, a->R, 1.0, zp, zdev, S);
        }
        a->inflated = inflated;
        for (int i = 0; i < m; ++i)
            if (rejected[i] && ok[i]) { a->gated |= 1 << i; use[i] = 0; }
    }
    int idx[MAXM];
    for (int i = 0; i < m; ++i) if (use[i]) { idx[dof++] = i; a->used |= 1 << i; }
    if (!dof) { commit(a, x, P, hist); return 0; }
    double Ss[MAXM * MAXM], Si[MAXM * MAXM], nu[MAXM];
    for (int i = 0; i < dof; ++i)
        for (int j = 0; j < dof; ++j) Ss[i * dof + j] = S[idx[i] * m + idx[j]];
    if (inverse(Ss, dof, Si)) { a->used = 0; commit(a, x, P, hist); return 2; }
    double Pxz[MAXN * MAXM], K[MAXN * MAXM];
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < dof; ++j) {
            double acc = 0.0;
            for (int k = 0; k < N; ++k)
                acc += (sig[k * n + i] - x[i]) * (a->wc[k] * zdev[k * m + idx[j]]);
            Pxz[i * dof + j] = acc;
        }
    for (int j = 0; j < dof; ++j) nu[j] = a->z[idx[j]] - zp[idx[j]];
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < dof; ++j) {
            double acc = 0.0;
            for (int l = 0; l < dof; ++l) acc += Pxz[i * dof + l] * Si[l * dof + j];
            K[i * dof + j] = acc;
        }
    double nis = 0.0;
    for (int j = 0; j < dof; ++j) {
        double t = 0.0;
        for (int l = 0; l < dof; ++l) t += nu[l] * Si[l * dof + j];
        nis += t * nu[j];
    }
    double xn[MAXN], Pn[MAXN * MAXN];
    for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int j = 0; j < dof; ++j) acc += K[i * dof + j] * nu[j];
        xn[i] = x[i] + acc;
        for (int j = 0; j < n; ++j) {
            double kp = 0.0;
            for (int l = 0; l < dof; ++l) kp += K[i * dof + l] * Pxz[j * dof + l];
            Pn[i * n + j] = P[i * n + j] - kp;
        }
    }
    symmetrise(Pn, n);
    for (int j = 0; j < dof; ++j) {
        a->nu[idx[j]] = nu[j];
        a->nu_std[idx[j]] = sqrt(Ss[j * dof + j]);
    }
    a->nis = nis;
    a->dof = dof;
    a->updated = 1;
    commit(a, xn, Pn, hist);
    return 0;
}
"""
