"""The lead predictor's two hot loops compiled: the UKF's process model on every sigma point
(`LeadUkf.propagate`) and the 40-substep car-following prediction (`predict_car_following`).

Why (docs/speed.md, "Lead predictor"): profiled on `mjdrive bench lead`, the sequential
car-following loop was 39 % of a step and the sigma-point propagation (some 60 numpy calls on
a 35 x 17 array) 26 %; both are a few hundred flops in C. The C code is the Python reference
line for line, in the same order of operations, built by `vehicle.native_build` (system
compiler, per-user cache, `-ffp-contract=off`), so it rounds like the reference paths, which
stay in `estimation.lead_ukf` / `estimation.lead_prediction` and run when the library is
unavailable (`MJDRIVE_NO_NATIVE=1`, no compiler, a failed build). That is announced once on
stderr and recorded in a run's `metrics.json` (`lead_kernels_compiled`, from `compute_path()`).
tests/test_lead_native.py checks both kernels against the reference paths on random inputs.
"""

from __future__ import annotations

import ctypes

import numpy as np

from mjdrive.vehicle.native_build import KernelLibrary, failure_reason

STEM = "lead_kernel"

# Eq. 4.21 (`models.car_following.desired_acceleration_scalar`), the response lag's exact FOH
# step (`LeadUkf._lag_step`), the process model (`LeadUkf.propagate`) and Steps A-D
# (`lead_prediction.predict_car_following`). Parameter vector `p` (CF_FIELDS order):
# d0, tau_h, k_a, a_d1, b_d1, b_d2, a_d2, b_d3, k_d0, a_v1, b_v1, b_v2, k_v0, w_d, w_v.
SOURCE = r"""
#include <math.h>
#include <stddef.h>

static double a_des(const double *p, double v, double gap, double vr, double aff,
                    double afd, double afv) {
    double d_e = gap - (p[0] + p[1] * v);
    double k_d = p[3] * atan(p[4] * (v - p[5])) + p[6] * atan(p[7] * v) + p[8];
    double k_v = p[9] * atan(p[10] * (v - p[11])) + p[12];
    if (d_e < 0.0) k_d *= p[13];
    if (vr < 0.0) k_v *= p[14];
    return k_d * afd * d_e + k_v * afv * vr + p[2] * aff;
}

static double clip(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

static double floor0(double x) { return x < 0.0 ? 0.0 : x; }

/* tau_x a' = u - a over Ts for u ramping u0 -> u1; c: Ts, Ts^2, tau_x, exp(-Ts/tau_x) */
static void lag_step(const double *c, double v, double a, double u0, double u1,
                     double *v_n, double *a_n) {
    double Ts = c[0], Ts2 = c[1], tau = c[2], e = c[3];
    double r = (u1 - u0) / Ts;
    double k = a - u0 + r * tau;
    *a_n = u1 - r * tau + k * e;
    *v_n = floor0(v + u0 * Ts + 0.5 * r * Ts2 - r * tau * Ts + k * tau * (1.0 - e));
}

/* a_des with the estimated tau_h (x9) shifting the gap; tau NULL: the model's tau_h */
static double a_des_x(const double *p, const double *tau, int row, double v, double d,
                      double vr, double aff, double afd, double afv) {
    if (tau) d = d + (p[1] - tau[row]) * v;
    return a_des(p, v, d, vr, aff, afd, afv);
}

/* LeadUkf.propagate on the rows of X (rows x n, row-major) into Y. c: Ts, Ts^2, tau_x,
   exp(-Ts/tau_x), accel lo, hi. nc: core states (9 or 10), nd: delay steps. */
void lead_propagate(const double *p, const double *c, const double *X, double *Y,
                    int rows, int n, int nc, int nd, int with_ff) {
    double Ts = c[0], lo = c[4], hi = c[5];
    static const int stim_idx[4] = {0, 2, 3, 4};
    for (int r = 0; r < rows; ++r) {
        const double *x = X + (long)r * n;
        double *y = Y + (long)r * n;
        double v = x[0], a = x[1], d = x[2], vr = x[3], aff = x[4], j = x[6];
        double afd = x[7], afv = x[8];
        const double *tau = nc > 9 ? x + 9 : NULL;
        double v_n, a_n;
        if (!with_ff) {
            lag_step(c, v, a, a, a, &v_n, &a_n);
        } else if (nd == 0) {
            double u0 = clip(a_des_x(p, tau, 0, v, d, vr, aff, afd, afv), lo, hi);
            double v1, unused;
            lag_step(c, v, a, u0, u0, &v1, &unused);
            double vr1 = floor0(v + vr + Ts * aff) - v1;
            double u1 = a_des_x(p, tau, 0, v1, d + 0.5 * Ts * (vr + vr1), vr1, aff + Ts * j,
                                afd, afv);
            lag_step(c, v, a, u0, clip(u1, lo, hi), &v_n, &a_n);
        } else {
            const double *s0 = x + nc + 4 * (nd - 1);   /* stimulus of step k - n_d */
            double s1[4];                               /* and of step k - n_d + 1 */
            for (int i = 0; i < 4; ++i) s1[i] = nd == 1 ? x[stim_idx[i]] : x[nc + 4 * (nd - 2) + i];
            double u0 = clip(a_des_x(p, tau, 0, s0[0], s0[1], s0[2], s0[3], afd, afv), lo, hi);
            double u1 = clip(a_des_x(p, tau, 0, s1[0], s1[1], s1[2], s1[3], afd, afv), lo, hi);
            lag_step(c, v, a, u0, u1, &v_n, &a_n);
        }
        if (v_n <= 0.0) a_n = a_n < 0.0 ? 0.0 : a_n;
        for (int i = 0; i < n; ++i) y[i] = x[i];
        if (nd) {
            for (int i = nc + 4; i < n; ++i) y[i] = x[i - 4];
            for (int i = 0; i < 4; ++i) y[nc + i] = x[stim_idx[i]];
        }
        y[0] = v_n;
        y[1] = a_n;
        if (with_ff) {
            double v_ff = floor0(v + vr + Ts * aff + 0.5 * c[1] * j);
            double vr_n = v_ff - v_n;
            y[2] = d + 0.5 * Ts * (vr + vr_n);
            y[3] = vr_n;
            y[4] = aff + Ts * j;
            y[5] = a_des_x(p, tau, 0, v_n, y[2], vr_n, y[4], afd, afv);
        }
    }
}

/* eq. 4.21 on the delayed stimuli of steps k - nd .. k of one augmented state x with its
   AFs (and estimated tau_h when nc > 9): LeadEstimate.pending_commands_mps2 */
void lead_commands(const double *p, const double *x, int nc, int nd, double *out) {
    static const int stim_idx[4] = {0, 2, 3, 4};
    const double *tau = nc > 9 ? x + 9 : NULL;
    for (int q = 0; q <= nd; ++q) {
        int lag = nd - q;
        double st[4];
        for (int i = 0; i < 4; ++i) st[i] = lag == 0 ? x[stim_idx[i]] : x[nc + 4 * (lag - 1) + i];
        out[q] = a_des_x(p, tau, 0, st[0], st[1], st[2], st[3], x[7], x[8]);
    }
}

/* np.interp for one x on increasing xp (numpy's formula and end rules). */
static double interp(double x, const double *xp, const double *fp, int n) {
    if (x != x) return x;
    if (x < xp[0]) return fp[0];
    if (x >= xp[n - 1]) return fp[n - 1];
    int j = 0;
    while (j + 1 < n && xp[j + 1] <= x) ++j;
    if (xp[j] == x) return fp[j];
    double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    double out = slope * (x - xp[j]) + fp[j];
    if (out != out) {
        out = slope * (x - xp[j + 1]) + fp[j + 1];
        if (out != out && fp[j] == fp[j + 1]) out = fp[j];
    }
    return out;
}

/* Steps A-D (predict_car_following), the commands acting at substep boundaries. */
typedef struct {
    const double *p, *pending, *sv, *sd, *sff;
    double h, span, a_ff, afd, afv, pend_t[64];
    int delay_sub, n_pending;
} Commands;

/* eq. 4.21 acting at substep boundary j: pipeline commands, then delayed stimuli (of the
   nstim recorded so far) */
static double command(const Commands *c, int j, int nstim) {
    if (j * c->h <= c->span + 1e-9) return interp(j * c->h, c->pend_t, c->pending, c->n_pending);
    int idx = j - c->delay_sub;
    idx = idx < 0 ? 0 : idx;
    idx = idx > nstim - 1 ? nstim - 1 : idx;
    return a_des(c->p, c->sv[idx], c->sd[idx], c->sff[idx] - c->sv[idx], c->a_ff, c->afd, c->afv);
}

/* s: h, command period, decay, lo, hi, tau_x, jump, v, a, d, v_ff, a_ff, afd, afv;
   k: m, substeps, delay_sub, n_pending. work: 3 (m + 1) doubles (the stimuli at each substep
   start); speeds, accels, gaps: m / substeps + 1 each. */
static void cf_predict(const double *p, const double *s, const int *k, const double *pending,
                       double *work, double *speeds, double *accels, double *gaps) {
    double h = s[0], period = s[1], decay = s[2], lo = s[3], hi = s[4], tau_x = s[5];
    double jump = s[6], v = s[7], a = s[8], d = s[9], v_ff = s[10], a_ff = s[11];
    int m = k[0], substeps = k[1], no = m / substeps + 1;
    double *sv = work, *sd = work + (m + 1), *sff = work + 2 * (m + 1);
    Commands c = {p, pending, sv, sd, sff, h, (k[3] - 1) * period, a_ff, s[12], s[13], {0},
                  k[2], k[3]};
    for (int q = 0; q < k[3]; ++q) c.pend_t[q] = period * q;
    int o = 0;
    speeds[o] = v; accels[o] = a; gaps[o] = d; ++o;
    double u0, u1 = 0.0;
    for (int i = 0; i < m; ++i) {
        sv[i] = v; sd[i] = d; sff[i] = v_ff;
        /* the command at the end of substep i starts substep i + 1 */
        u0 = i == 0 ? clip(command(&c, 0, i + 1), lo, hi) : u1;
        u1 = clip(command(&c, i + 1, i + 1), lo, hi);
        double r = (u1 - u0) / h;  /* exact lag response to the command ramp (FOH) */
        double lagged = u1 - r * tau_x + (a - u0 + r * tau_x) * decay;
        double a_new = clip(lagged, a - jump, a + jump);
        double v_new = floor0(v + 0.5 * h * (a + a_new));
        if (v_new <= 0.0) a_new = a_new < 0.0 ? 0.0 : a_new;
        double v_ff_new = floor0(v_ff + h * a_ff);
        d += 0.5 * h * ((v_ff - v) + (v_ff_new - v_new));
        v = v_new; a = a_new; v_ff = v_ff_new;
        if ((i + 1) % substeps == 0 && o < no) {
            speeds[o] = v; accels[o] = a; gaps[o] = d; ++o;
        }
    }
}

/* _ca_profile: constant acceleration stopping at zero speed (speed, travelled distance) */
static void ca_profile(double v0, double a0, const double *tau, int n, double *v, double *s) {
    for (int i = 0; i < n; ++i) {
        double tc = tau[i];
        if (a0 < 0.0 && v0 > 0.0) {
            double stop = v0 / -a0;
            tc = tau[i] < stop ? tau[i] : stop;
        } else if (a0 < 0.0) {
            tc = 0.0;
        }
        if (v) v[i] = v0 + a0 * tc;
        s[i] = v0 * tc + 0.5 * a0 * (tc * tc);
    }
}

/* The prediction grid of every method: time_s + dt i. */
static void grid(double t0, double dt, int n, double *t) {
    for (int i = 0; i < n; ++i) t[i] = t0 + dt * (double)i;
}

/* predict_all: s as cf_predict, then time_s, dt_s, v_rel, has_ff; k as cf_predict, then n
   (grid points). out: 12 rows of n: car-following, constant-acceleration, constant-speed, each
   time, speed, accel, gap. work: 3 (m + 1) + n doubles. */
void lead_predict_all(const double *p, const double *s, const int *k, const double *pending,
                      double *work, double *out) {
    int n = k[4], has_ff = s[17] != 0.0;
    double v0 = s[7], a0 = s[8], gap0 = s[9], a_ff = s[11], t0 = s[14], dt = s[15];
    double *row[12];
    for (int i = 0; i < 12; ++i) row[i] = out + (long)i * n;
    for (int q = 0; q < 3; ++q) grid(t0, dt, n, row[4 * q]);
    double *tau = work + 3 * (k[0] + 1);
    for (int i = 0; i < n; ++i) tau[i] = row[4][i] - row[4][0];
    /* constant acceleration (eq. 4.1) */
    double *s_f = row[11];  /* scratch: the constant-speed gap is written last */
    ca_profile(v0, a0, tau, n, row[5], s_f);
    for (int i = 0; i < n; ++i) row[6][i] = (row[5][i] <= 0.0 && tau[i] > 0.0) ? 0.0 : a0;
    if (has_ff) {
        double v_ff0 = floor0(v0 + s[16]);
        ca_profile(v_ff0, a_ff, tau, n, NULL, row[7]);
        for (int i = 0; i < n; ++i) row[7][i] = gap0 + row[7][i] - s_f[i];
    } else {
        for (int i = 0; i < n; ++i) row[7][i] = NAN;
    }
    /* constant speed (eq. 4.2) */
    for (int i = 0; i < n; ++i) {
        row[9][i] = v0;
        row[10][i] = 0.0;
        row[11][i] = has_ff ? gap0 + s[16] * (row[8][i] - row[8][0]) : NAN;
    }
    /* car following (Steps A-D), or constant acceleration without a vehicle ahead of f */
    if (has_ff) {
        cf_predict(p, s, k, pending, work, row[1], row[2], row[3]);
    } else {
        for (int i = 0; i < n; ++i) {
            row[1][i] = row[5][i]; row[2][i] = row[6][i]; row[3][i] = row[7][i];
        }
    }
}

/* predict_car_following alone: out rows time, speed, accel, gap (s, k as lead_predict_all). */
void lead_cf_predict(const double *p, const double *s, const int *k, const double *pending,
                     double *work, double *out) {
    int n = k[4];
    grid(s[14], s[15], n, out);
    cf_predict(p, s, k, pending, work, out + n, out + 2 * n, out + 3 * n);
}
"""

CF_FIELDS = (
    "standstill_gap_m",
    "time_headway_s",
    "accel_gain",
    "alpha_d1",
    "beta_d1",
    "beta_d2",
    "alpha_d2",
    "beta_d3",
    "k_d0",
    "alpha_v1",
    "beta_v1",
    "beta_v2",
    "k_v0",
    "distance_negative_weight",
    "velocity_negative_weight",
)
MAX_PENDING = 64  # the C side's table of pending-command times

_P = ctypes.c_void_p


def _configure(lib: ctypes.CDLL) -> None:
    lib.lead_propagate.argtypes = [_P, _P, _P, _P] + [ctypes.c_int] * 5
    lib.lead_propagate.restype = None
    lib.lead_commands.argtypes = [_P, _P, ctypes.c_int, ctypes.c_int, _P]
    lib.lead_commands.restype = None
    for name in ("lead_cf_predict", "lead_predict_all"):
        getattr(lib, name).argtypes = [_P] * 6
        getattr(lib, name).restype = None


KERNELS = KernelLibrary(
    source=SOURCE, stem=STEM, component="the lead predictor", configure=_configure
)


def library() -> ctypes.CDLL | None:
    """The compiled lead kernels (built once per process and source), or None; the first
    None is announced on stderr with its reason."""
    return KERNELS.get()


def compute_path() -> str:
    """Which code runs: "compiled" (the C kernels) or "python" (the reference paths)."""
    return "compiled" if library() is not None else "python"


def fallback_reason() -> str | None:
    return failure_reason(STEM)


def param_vector(params) -> np.ndarray:
    """A `CarFollowingParams` as the kernels' parameter vector (CF_FIELDS order)."""
    return np.array([float(getattr(params, name)) for name in CF_FIELDS])


class Propagator:
    """`LeadUkf.propagate` and the posterior's pending commands compiled, for one filter's
    parameters and dimensions."""

    def __init__(self, lib: ctypes.CDLL, *, params, config, n: int, nc: int) -> None:
        ts, lag = config.dt_s, config.response_lag_s
        self._fn, self._commands = lib.lead_propagate, lib.lead_commands
        self._p = param_vector(params)
        self._c = np.array(
            [ts, ts**2, lag, float(np.exp(-ts / lag)), config.accel_min_mps2, config.accel_max_mps2]
        )
        self._pp, self._cp = self._p.ctypes.data, self._c.ctypes.data
        self._n, self._nc, self._nd = n, nc, config.delay_steps

    def __call__(self, X: np.ndarray, *, with_ff: bool) -> np.ndarray:
        X = np.ascontiguousarray(X, dtype=float)
        Y = np.empty_like(X)
        self._fn(
            self._pp, self._cp, X.ctypes.data, Y.ctypes.data, X.shape[0], self._n, self._nc,
            self._nd, int(with_ff),
        )  # fmt: skip
        return Y

    def commands(self, x: np.ndarray) -> np.ndarray:
        """Eq. 4.21 on the stimuli of steps k-n_d .. k of the augmented state `x` (contiguous
        float64) with its AFs: `LeadEstimate.pending_commands_mps2`."""
        out = np.empty(self._nd + 1)
        self._commands(self._pp, x.ctypes.data, self._nc, self._nd, out.ctypes.data)
        return out


class PredictionKernel:
    """`predict_car_following`'s substep loop (and, for `predict_all`, the two baselines)
    compiled. `run` returns the grid, speeds, accelerations and gaps as rows of one array:
    4 rows (car following) or 12 (car following, constant acceleration, constant speed)."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self._fns = {False: lib.lead_cf_predict, True: lib.lead_predict_all}
        self._s = np.empty(18)
        self._k = np.empty(5, dtype=np.intc)
        self._sp, self._kp = self._s.ctypes.data, self._k.ctypes.data
        self._params_key = None
        self._pp = 0
        self._work = np.empty(0)
        self._wp = 0

    def run(
        self, params, scalars: tuple, ints: tuple, pending: np.ndarray, *, every: bool
    ) -> np.ndarray:
        """`scalars`, `ints`: the C side's `s` and `k` (see `lead_predict_all`)."""
        if params is not self._params_key:
            self._p = param_vector(params)
            self._pp, self._params_key = self._p.ctypes.data, params
        m, n = ints[0], ints[4]
        if len(pending) > MAX_PENDING:
            raise ValueError(f"at most {MAX_PENDING} pending commands, got {len(pending)}")
        if self._work.size < 3 * (m + 1) + n:
            self._work = np.empty(3 * (m + 1) + n)
            self._wp = self._work.ctypes.data
        self._s[:] = scalars
        self._k[:] = ints
        pending = np.ascontiguousarray(pending, dtype=float)
        out = np.empty((12 if every else 4, n))
        fn, data = self._fns[every], out.ctypes.data
        fn(self._pp, self._sp, self._kp, pending.ctypes.data, self._wp, data)
        return out


_kernel: PredictionKernel | None = None


def prediction_kernel() -> PredictionKernel | None:
    """The process-wide compiled prediction loops, or None (the reference paths run)."""
    global _kernel
    if _kernel is None:
        lib = library()
        if lib is None:
            return None
        _kernel = PredictionKernel(lib)
    return _kernel


__all__ = [
    "CF_FIELDS",
    "PredictionKernel",
    "Propagator",
    "compute_path",
    "library",
    "param_vector",
    "prediction_kernel",
]
