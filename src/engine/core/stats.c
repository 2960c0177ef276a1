/* vibro statistics: time series and steady-state averages.
 *
 * Transient: MSER-5 (White, Simulation 69, 323 (1997)): batch the series in groups of 5, and
 * choose the truncation d (in batches, d <= half of them) minimising
 *   sum_{j>d} (b_j - mean_d)^2 / (k - d)^2,
 * i.e. the squared standard error of the retained batch means.
 * Error: Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989): repeated blocking; each level
 * halves the sample count, and the error estimate sqrt(var / (n - 1)) rises to a plateau once
 * blocks are longer than the correlation time. We take the largest estimate among levels that
 * keep at least 16 blocks, and the larger of it and the autocorrelation estimate
 * sqrt(2 tau_int var / n) (Sokal, "Monte Carlo methods in statistical mechanics", 1997, with his
 * automatic window): on runs not much longer than the correlation time the blocks never reach
 * the plateau and underestimate the error (by up to 13x on short cg runs), while the windowed
 * autocorrelation sum still sees the correlation. */
#include "vibro/stats.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int vb_series_push(vb_series *s, double t, double y) {
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 256;
        double *nt = realloc(s->t, cap * sizeof *nt);
        if (!nt) return -1;
        s->t = nt;
        double *ny = realloc(s->y, cap * sizeof *ny);
        if (!ny) return -1;
        s->y = ny;
        s->cap = cap;
    }
    s->t[s->n] = t;
    s->y[s->n] = y;
    s->n++;
    return 0;
}

void vb_series_free(vb_series *s) {
    free(s->t);
    free(s->y);
    memset(s, 0, sizeof *s);
}

int vb_series_save(const vb_series *s, vb_bytes *b, const char *name) {
    char nm[2 * VB_SNAP_NAME_MAX];
    snprintf(nm, sizeof nm, "%s.t", name);
    vb_snap_put(b, nm, VB_C_DOUBLE, s->t, sizeof(double), s->n);
    snprintf(nm, sizeof nm, "%s.y", name);
    vb_snap_put(b, nm, VB_C_DOUBLE, s->y, sizeof(double), s->n);
    return b->fail ? -1 : 0;
}

int vb_series_has(const vb_bytes *b, const char *name, uint64_t *n) {
    char nt[2 * VB_SNAP_NAME_MAX], ny[2 * VB_SNAP_NAME_MAX];
    snprintf(nt, sizeof nt, "%s.t", name);
    snprintf(ny, sizeof ny, "%s.y", name);
    return vb_snap_count(b, nt, n) == 0 && vb_snap_has(b, nt, VB_C_DOUBLE, *n) && vb_snap_has(b, ny, VB_C_DOUBLE, *n);
}

int vb_series_load(vb_series *s, const vb_bytes *b, const char *name) {
    char nt[2 * VB_SNAP_NAME_MAX], ny[2 * VB_SNAP_NAME_MAX];
    snprintf(nt, sizeof nt, "%s.t", name);
    snprintf(ny, sizeof ny, "%s.y", name);
    uint64_t n; /* the field's length: backed by the snapshot's own bytes */
    if (vb_snap_count(b, nt, &n) != 0) return -1;
    vb_series_free(s);
    if (n) {
        s->t = malloc((size_t)n * sizeof(double));
        s->y = malloc((size_t)n * sizeof(double));
        if (!s->t || !s->y) return -1;
        s->cap = s->n = (size_t)n;
    }
    return vb_snap_get(b, nt, VB_C_DOUBLE, s->t, sizeof(double), s->n) ||
                   vb_snap_get(b, ny, VB_C_DOUBLE, s->y, sizeof(double), s->n)
               ? -1
               : 0;
}

enum { MSER_BATCH = 5, MIN_SAMPLES = 8, MIN_BLOCKS = 16 };
/* Sokal's window constant (tau_int is summed up to the first W >= SOKAL_C tau_int(W)) and the run
 * length, in units of tau_int, above which the error estimate counts as converged. */
#define SOKAL_C 5.0
#define CONVERGED_TAUS 50.0

/* Integrated autocorrelation time (in samples) of y[0..m), 1/2 + sum_{t=1}^{W} rho(t), with
 * Sokal's automatic window; the sum stops at m/4 lags at most (then the estimate is a bound). */
static double tau_int_sokal(const double *y, size_t m, double mean, double var) {
    if (m < 4 || !(var > 0)) return 0.5;
    double tau = 0.5;
    size_t wmax = m / 4;
    for (size_t t = 1; t <= wmax; t++) {
        double c = 0;
        for (size_t i = 0; i + t < m; i++) c += (y[i] - mean) * (y[i + t] - mean);
        c /= (double)(m - t) * var;
        tau += c;
        if ((double)t >= SOKAL_C * tau) break;
    }
    return tau < 0.5 ? 0.5 : tau;
}

static size_t mser5_start(const double *y, size_t n) {
    size_t k = n / MSER_BATCH;
    if (k < 4) return 0;
    double *b = malloc(k * sizeof *b);
    if (!b) return 0;
    for (size_t j = 0; j < k; j++) {
        double s = 0;
        for (size_t i = 0; i < MSER_BATCH; i++) s += y[j * MSER_BATCH + i];
        b[j] = s / MSER_BATCH;
    }
    /* suffix sums for O(k) evaluation of every truncation */
    double best = INFINITY;
    size_t best_d = 0;
    double s1 = 0, s2 = 0;
    double *suf1 = malloc((k + 1) * sizeof *suf1), *suf2 = malloc((k + 1) * sizeof *suf2);
    if (!suf1 || !suf2) {
        free(b); free(suf1); free(suf2);
        return 0;
    }
    suf1[k] = suf2[k] = 0;
    for (size_t j = k; j-- > 0;) {
        s1 += b[j];
        s2 += b[j] * b[j];
        suf1[j] = s1;
        suf2[j] = s2;
    }
    for (size_t d = 0; d <= k / 2; d++) {
        double m = (double)(k - d);
        double mean = suf1[d] / m;
        double ss = suf2[d] - m * mean * mean;
        if (ss < 0) ss = 0;
        double v = ss / (m * m);
        if (v < best) {
            best = v;
            best_d = d;
        }
    }
    free(b); free(suf1); free(suf2);
    return best_d * MSER_BATCH;
}

void vb_steady_state(const double *t, const double *y, size_t n, double t_transient, vb_steady *out) {
    memset(out, 0, sizeof *out);
    out->mean = NAN;
    out->err = NAN;
    size_t i0 = 0;
    if (t_transient >= 0) {
        while (i0 < n && t[i0] < t_transient) i0++;
    } else {
        i0 = mser5_start(y, n);
    }
    size_t m = n - i0;
    if (m == 0) return;
    out->t_start = t[i0];
    out->n_used = m;
    double mean = 0;
    for (size_t i = i0; i < n; i++) mean += y[i];
    mean /= (double)m;
    out->mean = mean;
    if (m < MIN_SAMPLES) {
        out->err = NAN;
        return;
    }
    out->ok = 1;
    double *b = malloc(m * sizeof *b);
    if (!b) return;
    memcpy(b, y + i0, m * sizeof *b);
    size_t nb = m, len = 1;
    double err_best = 0;
    size_t len_best = 1;
    while (nb >= MIN_BLOCKS) {
        double bm = 0, v = 0;
        for (size_t i = 0; i < nb; i++) bm += b[i];
        bm /= (double)nb;
        for (size_t i = 0; i < nb; i++) v += (b[i] - bm) * (b[i] - bm);
        v /= (double)nb;
        double e = sqrt(v / (double)(nb - 1));
        if (e >= err_best) {
            err_best = e;
            len_best = len;
        }
        for (size_t i = 0; i < nb / 2; i++) b[i] = 0.5 * (b[2 * i] + b[2 * i + 1]);
        nb /= 2;
        len *= 2;
    }
    if (len == 1) { /* fewer than 16 samples: plain standard error */
        double v = 0;
        for (size_t i = 0; i < m; i++) v += (b[i] - mean) * (b[i] - mean);
        err_best = sqrt(v / ((double)m * (double)(m - 1)));
    }
    free(b);
    /* autocorrelation estimate: sqrt(2 tau_int var / m) */
    double var = 0;
    for (size_t i = i0; i < n; i++) var += (y[i] - mean) * (y[i] - mean);
    var /= (double)m;
    double tau = tau_int_sokal(y + i0, m, mean, var);
    double err_acf = sqrt(2.0 * tau * var / (double)m);
    out->tau_int = tau;
    out->converged = (double)m >= CONVERGED_TAUS * tau;
    /* drift: the slope of a straight line through the window in units of its error, from the
     * residuals' variance and their own correlation time (a stationary run gives a standard
     * normal; a decay gives a large negative value, whereas the window's own error estimate is
     * inflated by the trend) */
    {
        double tm = 0, Stt = 0, Sty = 0;
        for (size_t i = i0; i < n; i++) tm += t[i];
        tm /= (double)m;
        for (size_t i = i0; i < n; i++) Stt += (t[i] - tm) * (t[i] - tm), Sty += (t[i] - tm) * (y[i] - mean);
        double *res = Stt > 0 ? malloc(m * sizeof *res) : NULL;
        if (res) {
            double slope = Sty / Stt, vr = 0;
            for (size_t i = 0; i < m; i++) {
                res[i] = y[i0 + i] - mean - slope * (t[i0 + i] - tm);
                vr += res[i] * res[i];
            }
            vr /= (double)m;
            double tr = tau_int_sokal(res, m, 0.0, vr);
            double es = sqrt(2.0 * tr * vr / Stt);
            out->drift = es > 0 ? slope / es : (slope == 0 ? 0.0 : copysign(INFINITY, slope));
            free(res);
        }
    }
    out->err = err_acf > err_best ? err_acf : err_best;
    out->block_len = len_best;
}
