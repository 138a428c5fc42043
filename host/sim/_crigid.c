/* Compiled batch integrator of the rigid disc model (host.sim.batch, engine "c").
 *
 *   integrate(Y, h0, params, tables, t_end, x_end, y_end, z_max, landed) -> n_steps
 *
 * Y: (12, N) float64 C-contiguous initial states (position, velocity, disc axis,
 * angular momentum; host.sim.batch.initial_states), h0: (N,) first steps,
 * params: float64 array laid out as the P_* indices below (host.sim.batch
 * _c_params writes it from a host.sim.batch_rates.BatchRates), tables: None
 * (law "hummel") or the tuple of host.sim.aero_tables.FusedTables' precomputed
 * arrays (law "tables"; the spline coefficients are not re-derived here).
 * Outputs: (N,) float64 t_end, x_end, y_end, z_max and (N,) bool landed.
 * Returns the number of sweeps the numpy engine would take (the most steps,
 * accepted or rejected, of any throw). Raises FloatingPointError as
 * host.sim.integrate.columns does, for the throw and step numpy would report.
 *
 * Each throw is integrated on its own, in a plain loop over the columns with the
 * GIL released. The derivative is host.sim.batch_rates.BatchRates.into for one
 * column, and the stepping host.sim.integrate.columns.integrate_columns for one
 * column (classic RK4 with the FSAL 3rd-order estimate, the RMS error norm summed
 * in the same order, COLUMNS_CONTROL's factors, the nutation cap, the apex and
 * the Hermite ground contact by cubic_root): the same floating-point operations
 * in the same order, so results differ from the numpy engine only where libm's
 * atan2, log, sin, cos or pow differ from numpy's in the last bit.
 *
 *   rk4_fixed(Y, h, n_t, params, tables, states, rates) -> None
 *
 * The fixed-grid integration of host.flight.reconstruct.simulate_features (through
 * host.sim.fixed_rk4): classic RK4 at the step h from the (12, N) states Y for n_t
 * grid points (n_t - 1 steps), the same derivative as integrate. Writes states
 * (n_t, 12, N), the state at each point, and rates (n_t, 7, N): the acceleration
 * (3), the transverse body rate wt (3) and the spin r there (core_rates' outputs
 * 0-2, 9-11 and 12). Nothing is checked for finiteness: a column that is not
 * finite stays so and the others are unaffected (numpy's result, columns being
 * independent). GIL released.
 *
 * Compiled without floating-point contraction (no FMA), see setup.py.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

enum {
    P_LAW, P_BLEND, P_LOG_WIND, P_IZZ, P_INV_IXX, P_INV_M, P_G, P_D, P_K, P_CNR,
    P_WX, P_WY, P_WZ, P_Z0, P_LOG_REF, P_LO, P_HI, P_BW, P_CN90, P_CDF, P_KCP,
    P_CRP, P_CMQ, P_DAMP, P_SQRT_DG, P_ALPHA0, P_CLA, P_CL0, P_CDA, P_CD0, P_CMA,
    P_CM0, P_CRR, P_T_MAX, P_ZG, P_DT, P_TOL, P_U_LO, P_U_HI, P_AX_LO, P_AX_HI,
    P_AL_LO, P_AL_HI, P_COUNT
};

enum { LAW_HUMMEL = 0, LAW_TABLES = 1 };

/* the fused tables (FusedTables' attributes), nu alpha knots in the union */
typedef struct {
    const double *knots;     /* union (nu) */
    Py_ssize_t nu;
    const double *coef1;     /* (12, nu + 1): row p * 3 + s */
    const double *left1;     /* (3, nu + 1) */
    const double *lo1, *hi1; /* (3) each: every 1D table's own range */
    const double *ax_knots;  /* (nx) advance-ratio knots */
    Py_ssize_t nx;
    const double *ax_left;   /* (nx + 1) */
    const int64_t *ax_row;   /* (nx + 1) */
    const int64_t *al_piece; /* (nu + 1) */
    const double *al_left;   /* (nu + 1) */
    const double *patch;     /* (16, npatch): row q * 4 + p */
    Py_ssize_t npatch;
} Tables;

typedef struct {
    const double *p;
    const Tables *tab;       /* NULL: law hummel */
} Model;

/* numpy's maximum and minimum (a NaN in the first operand propagates; the second
 * is never NaN here) */
static inline double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }

/* numpy.searchsorted(a, x, side="right"): how many of a[0..n) are <= x */
static inline Py_ssize_t search_right(const double *a, Py_ssize_t n, double x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (a[mid] <= x) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* FusedTables.evaluate_into for one point: CL, CD, CM, CRr into B[0..3] (the
 * ranges of the union and of the two CRr axes are in params) */
static void tables_eval(const Tables *T, const double *P, double alpha, double adv,
                          double *B) {
    Py_ssize_t w = T->nu + 1;
    double xc = np_min(np_max(alpha, P[P_U_LO]), P[P_U_HI]);
    Py_ssize_t idx = search_right(T->knots, T->nu, xc);
    for (int s = 0; s < 3; s++) {
        double c0 = T->coef1[(0 * 3 + s) * w + idx], c1 = T->coef1[(1 * 3 + s) * w + idx];
        double c2 = T->coef1[(2 * 3 + s) * w + idx], c3 = T->coef1[(3 * 3 + s) * w + idx];
        double t = np_min(np_max(xc, T->lo1[s]), T->hi1[s]) - T->left1[s * w + idx];
        B[s] = c0 + t * (c1 + t * (c2 + t * c3));
    }
    double ac = np_min(np_max(adv, P[P_AX_LO]), P[P_AX_HI]);
    Py_ssize_t ja = search_right(T->ax_knots, T->nx, ac);
    double s = ac - T->ax_left[ja];
    double yc = np_min(np_max(xc, P[P_AL_LO]), P[P_AL_HI]);
    double tt = yc - T->al_left[idx];
    int64_t col = T->ax_row[ja] + T->al_piece[idx];
    if (col < 0) col = 0;
    if (col >= T->npatch) col = T->npatch - 1;
    const double *cc = T->patch + col;
    Py_ssize_t st = T->npatch;
    double rows[4];
    for (int p = 0; p < 4; p++)
        rows[p] = cc[p * st] + tt * (cc[(4 + p) * st] + tt * (cc[(8 + p) * st]
                                                              + tt * cc[(12 + p) * st]));
    B[3] = rows[0] + s * (rows[1] + s * (rows[2] + s * rows[3]));
}

/* BatchRates._coefficients for one column: CL, CD, CM, CRr, CRp, CMq */
static void coefficients(const Model *m, double alpha, double r, double V, double *B) {
    const double *P = m->p;
    if (m->tab != NULL) {
        double adv = (fabs(r) * P[P_D]) / (np_max(V, 1e-12) * 2.0);
        tables_eval(m->tab, P, alpha, adv, B);
        B[4] = P[P_CRP];
        B[5] = P[P_CMQ];
    } else {
        double t1 = alpha - P[P_ALPHA0];
        B[0] = alpha * P[P_CLA] + P[P_CL0];
        B[1] = (t1 * P[P_CDA]) * t1 + P[P_CD0];
        B[2] = alpha * P[P_CMA] + P[P_CM0];
        B[3] = P[P_CRR];
        B[4] = P[P_CRP];
        B[5] = P[P_CMQ];
    }
    if (P[P_BLEND] != 0.0 && (alpha < P[P_LO] || alpha > P[P_HI])) {
        double lo = P[P_LO], hi = P[P_HI], bw = P[P_BW], a = alpha;
        double s = np_min((a - (lo - bw)) / bw, ((hi + bw) - a) / bw);
        s = np_min(np_max(s, 0.0), 1.0);
        double w = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
        double v = 1.0 - w;
        double sa = sin(a), co = cos(a);
        double cn = P[P_CN90] * sa;
        double F[6];
        F[0] = cn * co;
        F[1] = P[P_CDF] * co * co + cn * sa;
        F[2] = (P[P_KCP] * cn) * co;
        F[3] = 0.0;
        F[4] = P[P_DAMP];
        F[5] = P[P_DAMP];
        for (int i = 0; i < 6; i++) B[i] = w * B[i] + v * F[i];
    }
}

/* BatchRates.into for one column: the (12) derivative of Y into out; aux NULL or 4
 * values: the transverse rate wt (3) and the spin r that core_rates returns too */
static void rates(const Model *m, const double *Y, double *out, double *aux) {
    const double *P = m->p;
    const double *H = Y + 9;
    double n[3], wt[3], u[3], upv[3], xv[3], yv[3], B[6];
    out[0] = Y[3];
    out[1] = Y[4];
    out[2] = Y[5];
    double nn = sqrt((Y[6] * Y[6] + Y[7] * Y[7]) + Y[8] * Y[8]);
    for (int i = 0; i < 3; i++) n[i] = Y[6 + i] / nn;
    double hn = (H[0] * n[0] + H[1] * n[1]) + H[2] * n[2];
    double r = hn / P[P_IZZ];
    for (int i = 0; i < 3; i++) wt[i] = (H[i] - hn * n[i]) * P[P_INV_IXX];
    for (int i = 0; i < 3; i++) {
        int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
        out[6 + i] = wt[i1] * n[i2] - wt[i2] * n[i1];
    }
    if (P[P_LOG_WIND] != 0.0) {
        double h = np_max(Y[2] - P[P_ZG], P[P_Z0]);
        double f = log(h / P[P_Z0]) / P[P_LOG_REF];
        for (int i = 0; i < 3; i++) u[i] = Y[3 + i] - P[P_WX + i] * f;
    } else {
        for (int i = 0; i < 3; i++) u[i] = Y[3 + i] - P[P_WX + i];
    }
    double V2 = (u[0] * u[0] + u[1] * u[1]) + u[2] * u[2];
    double V = sqrt(V2);
    double un = (u[0] * n[0] + u[1] * n[1]) + u[2] * n[2];
    for (int i = 0; i < 3; i++) upv[i] = u[i] - n[i] * un;
    double up = sqrt((upv[0] * upv[0] + upv[1] * upv[1]) + upv[2] * upv[2]);
    double alpha = atan2(-un, up);
    coefficients(m, alpha, r, V, B);
    double k = P[P_K];
    double up_s = np_max(up, 1e-12);
    double fd = (B[1] * -k) * V;
    double fl = (((B[0] * k) * V2) * V) / up_s;
    double cc = un / np_max(V2, 1e-24);
    for (int i = 0; i < 3; i++)
        out[3 + i] = (u[i] * fd + (n[i] - u[i] * cc) * fl) * P[P_INV_M];
    out[5] -= P[P_G];
    for (int i = 0; i < 3; i++) xv[i] = upv[i] / up_s;
    for (int i = 0; i < 3; i++) {
        int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
        yv[i] = xv[i2] * n[i1] - xv[i1] * n[i2];
    }
    double pr = (wt[0] * xv[0] + wt[1] * xv[1]) + wt[2] * xv[2];
    double qr = (wt[0] * yv[0] + wt[1] * yv[1]) + wt[2] * yv[2];
    double kd = (V2 * k) * P[P_D];
    double t1;
    if (m->tab != NULL) {
        double sg = r > 0 ? 1.0 : (r < 0 ? -1.0 : (r == 0 ? 0.0 : r));
        t1 = -sg * B[3];
    } else {
        t1 = ((-B[3]) * P[P_SQRT_DG]) * r;
    }
    double t2 = (B[4] * pr + t1) * kd;
    double t3 = (B[5] * qr - B[2]) * kd;
    double t4 = r * P[P_CNR];
    for (int i = 0; i < 3; i++) out[9 + i] = (xv[i] * t2 + yv[i] * t3) + n[i] * t4;
    if (aux != NULL) {
        for (int i = 0; i < 3; i++) aux[i] = wt[i];
        aux[3] = r;
    }
}

/* host.sim.integrate.hermite.cubic_root for one step */
static double cubic_root(double za, double va, double zb, double vb, double h) {
    double hva = h * va, hvb = h * vb;
    double c1 = hva;
    double c2 = 3.0 * (zb - za) - 2.0 * hva - hvb;
    double c3 = 2.0 * (za - zb) + hva + hvb;
    double d2 = 2.0 * c2, d3 = 3.0 * c3;
    double lo = 0.0, hi = 1.0;
    double s = za / (za - zb);
    for (int it = 0; it < 50; it++) {
        double f = za + s * (c1 + s * (c2 + s * c3));
        if (f > 0) lo = s;
        else hi = s;
        double df = c1 + s * (d2 + s * d3);
        double sn = s - f / df;
        if (!isfinite(sn) || sn < lo || sn > hi) sn = 0.5 * (lo + hi);
        int stop = fabs(sn - s) < 1e-13 || (hi - lo) < 1e-13;
        s = sn;
        if (stop) break;
    }
    return s;
}

/* host.sim.integrate.hermite.hermite */
static double hermite(double y0, double f0, double y1, double f1, double h, double s) {
    double q = (1 - s) * (1 - s);
    return (1 + 2 * s) * q * y0 + s * q * h * f0 + s * s * (3 - 2 * s) * y1
           + s * s * (s - 1) * h * f1;
}

typedef struct {
    double t_end, x_end, y_end, z_max;
    int landed;
    long steps;
    int fail;        /* 0 ok, 1 not finite on a tiny step, 2 not finite (fixed steps) */
    double fail_t;
} Outcome;

static int all_finite(const double *a, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(a[i])) return 0;
    return 1;
}

/* integrate_columns for one column Y0 (12 values), first step h */
static void integrate_one(const Model *m, const double *Y0, double h, Outcome *o) {
    const double *P = m->p;
    const double t_max = P[P_T_MAX], zg = P[P_ZG], dt = P[P_DT], tol = P[P_TOL];
    const int fixed = !(tol > 0);
    const double inv_ixx = P[P_INV_IXX];
    double Y[12], Yn[12], K1[12], K5[12], k2[12], k3[12], k4[12], S[12];
    memcpy(Y, Y0, sizeof Y);
    o->t_end = t_max;
    o->z_max = Y[2];
    o->landed = 0;
    o->steps = 0;
    o->fail = 0;
    if (Y[2] <= zg && Y[5] <= 0) {         /* released on or below the ground going down */
        o->t_end = 0.0;
        o->x_end = Y[0];
        o->y_end = Y[1];
        o->landed = 1;
        return;
    }
    double T = 0.0, H = h, zm = Y[2];
    rates(m, Y, K1, NULL);
    for (;;) {
        double w = sqrt((Y[9] * Y[9] + Y[10] * Y[10]) + Y[11] * Y[11]) * inv_ixx;
        double cap = np_min(dt, 2.0 / np_max(w, 1e-300));
        double hs = np_min(np_min(H, cap), t_max - T);
        double half = 0.5 * hs;
        for (int i = 0; i < 12; i++) S[i] = K1[i] * half + Y[i];
        rates(m, S, k2, NULL);
        for (int i = 0; i < 12; i++) S[i] = k2[i] * half + Y[i];
        rates(m, S, k3, NULL);
        for (int i = 0; i < 12; i++) S[i] = k3[i] * hs + Y[i];
        rates(m, S, k4, NULL);
        double h6 = hs / 6.0;
        for (int i = 0; i < 12; i++) {
            double a = (k2[i] + k3[i]) * 2.0;
            a = K1[i] + a;
            a += k4[i];
            a *= h6;
            Yn[i] = Y[i] + a;
        }
        rates(m, Yn, K5, NULL);
        o->steps++;
        int finite, ok;
        if (fixed) {
            finite = all_finite(Yn, 12) && all_finite(K5, 12);
            ok = finite;
            H = hs;
        } else {
            double q[12];
            for (int i = 0; i < 12; i++) {
                double A = np_max(fabs(Y[i]), fabs(Yn[i])) * tol + tol;
                double e = (k4[i] - K5[i]) / A;
                q[i] = e * e;
            }
            double p0 = (q[0] + q[6]) + (q[3] + q[9]);
            double p1 = (q[1] + q[7]) + (q[4] + q[10]);
            double p2 = (q[2] + q[8]) + (q[5] + q[11]);
            double err = h6 * sqrt(((p0 + p1) + p2) / 12.0);
            finite = isfinite(err) && all_finite(Yn, 12);
            ok = finite && err <= 1.0;
            double fac;
            if (!finite) {
                fac = 0.1;
            } else {
                double raw = 0.9 * pow(err, -0.25);
                fac = ok ? np_min(4.0, raw) : np_max(0.2, raw);
            }
            H = hs * fac;
        }
        if (!finite && (hs < 1e-9 || fixed)) {
            o->fail = hs < 1e-9 ? 1 : 2;
            o->fail_t = T;
            return;
        }
        int hit = ok && Y[2] > zg && Yn[2] <= zg;
        if (ok) {
            if (Y[5] > 0 && Yn[5] <= 0) {       /* apex inside the step */
                double acc = (Y[5] - Yn[5]) / hs;
                double zt = Y[2] + Y[5] * Y[5] / (2.0 * np_max(acc, 1e-12));
                zm = np_max(zm, zt);
            }
            zm = np_max(zm, Yn[2]);
        }
        if (hit) {
            double s = cubic_root(Y[2] - zg, Y[5], Yn[2] - zg, Yn[5], hs);
            o->t_end = T + s * hs;
            o->x_end = hermite(Y[0], Y[3], Yn[0], Yn[3], hs, s);
            o->y_end = hermite(Y[1], Y[4], Yn[1], Yn[4], hs, s);
            o->landed = 1;
            o->z_max = zm;
            return;
        }
        if (ok) {
            T = T + hs;
            memcpy(Y, Yn, sizeof Y);
            memcpy(K1, K5, sizeof K1);
        }
        if (T >= t_max - 1e-12) {              /* still in the air at t_max */
            o->x_end = Y[0];
            o->y_end = Y[1];
            o->z_max = zm;
            return;
        }
    }
}

/* ------------------------------------------------------------------ buffers */

typedef struct {
    Py_buffer view;
    int held;
} Buf;

/* a C-contiguous buffer of n_items items of format fmt ('d', 'q' or '?'); n < 0: any */
static int get_buf(PyObject *obj, int writable, char fmt, Py_ssize_t n, const char *what,
                   Buf *b) {
    int flags = PyBUF_FORMAT | PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    b->held = 0;
    if (PyObject_GetBuffer(obj, &b->view, flags) < 0) return -1;
    b->held = 1;
    const char *f = b->view.format ? b->view.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    int good;
    if (fmt == 'd') good = (*f == 'd' && b->view.itemsize == 8);
    else if (fmt == 'q') good = ((*f == 'q' || *f == 'l') && b->view.itemsize == 8);
    else good = (*f == '?' && b->view.itemsize == 1);
    if (!good) {
        PyErr_Format(PyExc_TypeError, "_crigid: %s has the wrong item type", what);
        return -1;
    }
    Py_ssize_t items = b->view.len / b->view.itemsize;
    if (n >= 0 && items != n) {
        PyErr_Format(PyExc_ValueError, "_crigid: %s has %zd items, %zd expected", what, items,
                     n);
        return -1;
    }
    return 0;
}

static void release(Buf *b, int count) {
    for (int i = 0; i < count; i++)
        if (b[i].held) PyBuffer_Release(&b[i].view);
}

enum { B_Y, B_H0, B_P, B_T, B_X, B_YE, B_Z, B_L, B_UNION, B_COEF1, B_LEFT1, B_LO1, B_HI1,
       B_AXK, B_AXL, B_AXR, B_ALP, B_ALL, B_PATCH, B_COUNT };

/* the model of params (b[B_P], already held) and tables (None or the tuple of 11 arrays;
 * their buffers held in b) */
static int load_model(PyObject *otab, Buf *b, Tables *tab, Model *m) {
    m->p = (const double *)b[B_P].view.buf;
    m->tab = NULL;
    if ((int)m->p[P_LAW] == LAW_TABLES) {
        if (!PyTuple_Check(otab) || PyTuple_GET_SIZE(otab) != 11) {
            PyErr_SetString(PyExc_TypeError, "_crigid: tables must be a tuple of 11 arrays");
            return -1;
        }
        PyObject **t = &PyTuple_GET_ITEM(otab, 0);
        if (get_buf(t[0], 0, 'd', -1, "union", &b[B_UNION]) < 0) return -1;
        Py_ssize_t nu = b[B_UNION].view.len / 8;
        if (nu < 2) {
            PyErr_SetString(PyExc_ValueError, "_crigid: the union of knots needs two points");
            return -1;
        }
        if (get_buf(t[1], 0, 'd', 12 * (nu + 1), "coef1", &b[B_COEF1]) < 0) return -1;
        if (get_buf(t[2], 0, 'd', 3 * (nu + 1), "left1", &b[B_LEFT1]) < 0) return -1;
        if (get_buf(t[3], 0, 'd', 3, "lo1", &b[B_LO1]) < 0) return -1;
        if (get_buf(t[4], 0, 'd', 3, "hi1", &b[B_HI1]) < 0) return -1;
        if (get_buf(t[5], 0, 'd', -1, "ax_knots", &b[B_AXK]) < 0) return -1;
        Py_ssize_t nx = b[B_AXK].view.len / 8;
        if (nx < 2) {
            PyErr_SetString(PyExc_ValueError, "_crigid: the advance ratios need two points");
            return -1;
        }
        if (get_buf(t[6], 0, 'd', nx + 1, "ax_left", &b[B_AXL]) < 0) return -1;
        if (get_buf(t[7], 0, 'q', nx + 1, "ax_row", &b[B_AXR]) < 0) return -1;
        if (get_buf(t[8], 0, 'q', nu + 1, "al_piece", &b[B_ALP]) < 0) return -1;
        if (get_buf(t[9], 0, 'd', nu + 1, "al_left", &b[B_ALL]) < 0) return -1;
        if (get_buf(t[10], 0, 'd', -1, "patch", &b[B_PATCH]) < 0) return -1;
        Py_ssize_t np_ = b[B_PATCH].view.len / 8;
        if (np_ < 16 || np_ % 16) {
            PyErr_SetString(PyExc_ValueError, "_crigid: patch must have 16 rows");
            return -1;
        }
        tab->knots = b[B_UNION].view.buf;
        tab->nu = nu;
        tab->coef1 = b[B_COEF1].view.buf;
        tab->left1 = b[B_LEFT1].view.buf;
        tab->lo1 = b[B_LO1].view.buf;
        tab->hi1 = b[B_HI1].view.buf;
        tab->ax_knots = b[B_AXK].view.buf;
        tab->nx = nx;
        tab->ax_left = b[B_AXL].view.buf;
        tab->ax_row = b[B_AXR].view.buf;
        tab->al_piece = b[B_ALP].view.buf;
        tab->al_left = b[B_ALL].view.buf;
        tab->patch = b[B_PATCH].view.buf;
        tab->npatch = np_ / 16;
        m->tab = tab;
    }
    return 0;
}

static PyObject *integrate(PyObject *self, PyObject *args) {
    PyObject *oY, *oh0, *oP, *otab, *oT, *oX, *oYe, *oZ, *oL;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOOO", &oY, &oh0, &oP, &otab, &oT, &oX, &oYe, &oZ, &oL))
        return NULL;
    Buf b[B_COUNT];
    memset(b, 0, sizeof b);
    PyObject *result = NULL;
    Tables tab;
    Model m;
    Outcome *out = NULL;
    if (get_buf(oh0, 0, 'd', -1, "h0", &b[B_H0]) < 0) goto done;
    Py_ssize_t N = b[B_H0].view.len / 8;
    if (get_buf(oY, 0, 'd', 12 * N, "Y", &b[B_Y]) < 0) goto done;
    if (get_buf(oP, 0, 'd', P_COUNT, "params", &b[B_P]) < 0) goto done;
    if (get_buf(oT, 1, 'd', N, "t_end", &b[B_T]) < 0) goto done;
    if (get_buf(oX, 1, 'd', N, "x_end", &b[B_X]) < 0) goto done;
    if (get_buf(oYe, 1, 'd', N, "y_end", &b[B_YE]) < 0) goto done;
    if (get_buf(oZ, 1, 'd', N, "z_max", &b[B_Z]) < 0) goto done;
    if (get_buf(oL, 1, '?', N, "landed", &b[B_L]) < 0) goto done;
    if (load_model(otab, b, &tab, &m) < 0) goto done;
    out = PyMem_RawMalloc((size_t)(N > 0 ? N : 1) * sizeof(Outcome));
    if (out == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const double *Y = b[B_Y].view.buf, *h0 = b[B_H0].view.buf;
    long n_steps = 0;
    Py_ssize_t bad = -1;
    Py_BEGIN_ALLOW_THREADS
    double col[12];
    for (Py_ssize_t j = 0; j < N; j++) {
        for (int i = 0; i < 12; i++) col[i] = Y[i * N + j];
        integrate_one(&m, col, h0[j], &out[j]);
        if (out[j].steps > n_steps) n_steps = out[j].steps;
        /* numpy raises at the first sweep where a throw fails, for the first such throw */
        if (out[j].fail && (bad < 0 || out[j].steps < out[bad].steps)) bad = j;
    }
    Py_END_ALLOW_THREADS
    if (bad >= 0) {
        if (out[bad].fail == 1) {
            char *ts = PyOS_double_to_string(out[bad].fail_t, 'f', 3, 0, NULL);
            if (ts == NULL) goto done;
            PyErr_Format(PyExc_FloatingPointError, "batch: throw %zd not finite at t = %s s",
                         bad, ts);
            PyMem_Free(ts);
        } else {
            PyErr_Format(PyExc_FloatingPointError, "batch: throw %zd not finite", bad);
        }
        goto done;
    }
    {
        double *te = b[B_T].view.buf, *xe = b[B_X].view.buf, *ye = b[B_YE].view.buf;
        double *zx = b[B_Z].view.buf;
        char *ld = b[B_L].view.buf;
        for (Py_ssize_t j = 0; j < N; j++) {
            te[j] = out[j].t_end;
            xe[j] = out[j].x_end;
            ye[j] = out[j].y_end;
            zx[j] = out[j].z_max;
            ld[j] = (char)(out[j].landed != 0);
        }
    }
    result = PyLong_FromLong(n_steps);
done:
    PyMem_RawFree(out);
    release(b, B_COUNT);
    return result;
}

/* classic RK4 at the fixed step h for one column Y (12 values) over n_t grid points:
 * the state and the rates at each point into states / rates (strided by N), as
 * host.flight.reconstruct.simulate_features' numpy loop computes them (the same
 * stages and sums in the same order) */
static void rk4_one(const Model *m, double *Y, double h, Py_ssize_t n_t, Py_ssize_t N,
                    double *states, double *rts) {
    double K1[12], k2[12], k3[12], k4[12], S[12], aux[4];
    const double half = 0.5 * h, h6 = h / 6.0;
    for (Py_ssize_t t = 0; t < n_t; t++) {
        rates(m, Y, K1, aux);
        double *st = states + t * 12 * N, *rt = rts + t * 7 * N;
        for (int i = 0; i < 12; i++) st[i * N] = Y[i];
        for (int i = 0; i < 3; i++) {
            rt[i * N] = K1[3 + i];              /* acceleration */
            rt[(3 + i) * N] = aux[i];           /* transverse rate */
        }
        rt[6 * N] = aux[3];                     /* spin */
        if (t == n_t - 1) break;
        for (int i = 0; i < 12; i++) S[i] = Y[i] + half * K1[i];
        rates(m, S, k2, NULL);
        for (int i = 0; i < 12; i++) S[i] = Y[i] + half * k2[i];
        rates(m, S, k3, NULL);
        for (int i = 0; i < 12; i++) S[i] = Y[i] + h * k3[i];
        rates(m, S, k4, NULL);
        for (int i = 0; i < 12; i++) {
            double a = K1[i] + 2.0 * k2[i];
            a = a + 2.0 * k3[i];
            a = a + k4[i];
            Y[i] = Y[i] + h6 * a;
        }
    }
}

static PyObject *rk4_fixed(PyObject *self, PyObject *args) {
    PyObject *oY, *oP, *otab, *oS, *oR;
    double h;
    Py_ssize_t n_t;
    (void)self;
    if (!PyArg_ParseTuple(args, "OdnOOOO", &oY, &h, &n_t, &oP, &otab, &oS, &oR)) return NULL;
    Buf b[B_COUNT];
    memset(b, 0, sizeof b);
    PyObject *result = NULL;
    Tables tab;
    Model m;
    if (n_t < 1) {
        PyErr_SetString(PyExc_ValueError, "_crigid: n_t must be at least 1");
        return NULL;
    }
    if (get_buf(oY, 0, 'd', -1, "Y", &b[B_Y]) < 0) goto done;
    Py_ssize_t items = b[B_Y].view.len / 8;
    if (items % 12) {
        PyErr_SetString(PyExc_ValueError, "_crigid: Y must have 12 rows");
        goto done;
    }
    Py_ssize_t N = items / 12;
    if (get_buf(oP, 0, 'd', P_COUNT, "params", &b[B_P]) < 0) goto done;
    if (get_buf(oS, 1, 'd', n_t * 12 * N, "states", &b[B_X]) < 0) goto done;
    if (get_buf(oR, 1, 'd', n_t * 7 * N, "rates", &b[B_YE]) < 0) goto done;
    if (load_model(otab, b, &tab, &m) < 0) goto done;
    {
        const double *Y0 = b[B_Y].view.buf;
        double *states = b[B_X].view.buf, *rts = b[B_YE].view.buf;
        Py_BEGIN_ALLOW_THREADS
        double col[12];
        for (Py_ssize_t j = 0; j < N; j++) {
            for (int i = 0; i < 12; i++) col[i] = Y0[i * N + j];
            rk4_one(&m, col, h, n_t, N, states + j, rts + j);
        }
        Py_END_ALLOW_THREADS
    }
    result = Py_None;
    Py_INCREF(result);
done:
    release(b, B_COUNT);
    return result;
}

static PyMethodDef methods[] = {
    {"integrate", integrate, METH_VARARGS,
     "integrate(Y, h0, params, tables, t_end, x_end, y_end, z_max, landed) -> n_steps"},
    {"rk4_fixed", rk4_fixed, METH_VARARGS,
     "rk4_fixed(Y, h, n_t, params, tables, states, rates) -> None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_crigid",
    "Compiled batch integrator of the rigid disc model (host.sim.batch).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__crigid(void) { return PyModule_Create(&module); }
