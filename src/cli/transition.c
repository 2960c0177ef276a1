/* The protocol of vibro transition (see transition.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "transition.h"

#define MAX_BETWEEN 6  /* values between the hot and the cold bracket tested for bistability */
#define N_BEYOND 3     /* hot values beyond phi_c for the onset fit */
#define MAX_PER_BRACKET 7

int vb_tr_init(vb_tr *s, double a, double b, double tol, int seeds, int n_coarse) {
    memset(s, 0, sizeof *s);
    if (!(a < b) || !(tol > 0) || seeds < 1 || seeds > VB_TR_MAX_SEEDS || n_coarse < 2) return -1;
    s->a = a;
    s->b = b;
    s->tol = tol;
    s->seeds = seeds;
    s->n_coarse = n_coarse;
    return 0;
}

void vb_tr_free(vb_tr *s) {
    free(s->pts);
    s->pts = NULL;
    s->npts = s->cap = 0;
}

/* Values on a grid of 1e-9 of the range, so that the same value asked twice is one point. */
static double snap(const vb_tr *s, double x) {
    double q = (s->b - s->a) * 1e-9;
    return s->a + nearbyint((x - s->a) / q) * q;
}

static int find(const vb_tr *s, double x, int start) {
    double eps = (s->b - s->a) * 1e-8;
    for (int i = 0; i < s->npts; i++)
        if (s->pts[i].start == start && fabs(s->pts[i].x - x) < eps) return i;
    return -1;
}

/* Add (x, start) unless it exists or lies outside [a, b]; 1 if added, 0 if not, -1 out of memory. */
static int add(vb_tr *s, double x, int start) {
    x = snap(s, x);
    double eps = (s->b - s->a) * 1e-8;
    if (x < s->a - eps || x > s->b + eps || find(s, x, start) >= 0) return 0;
    if (s->npts == s->cap) {
        int c = s->cap ? 2 * s->cap : 64;
        vb_tr_point *p = realloc(s->pts, (size_t)c * sizeof *p);
        if (!p) return -1;
        s->pts = p;
        s->cap = c;
    }
    vb_tr_point *p = &s->pts[s->npts++];
    memset(p, 0, sizeof *p);
    p->x = x;
    p->start = start;
    p->round = s->round;
    return 1;
}

void vb_tr_record(vb_tr *s, int i, int j, int active, double T, double T_err) {
    if (i < 0 || i >= s->npts || j < 0 || j >= s->seeds) return;
    vb_tr_point *p = &s->pts[i];
    p->active[j] = active;
    p->T[j] = T;
    p->T_err[j] = T_err;
    if (j + 1 > p->n_done) p->n_done = j + 1;
}

int vb_tr_active(const vb_tr_point *p) {
    int k = 0;
    for (int j = 0; j < p->n_done; j++) k += p->active[j] != 0;
    return p->n_done > 0 && 2 * k >= p->n_done;
}

static int n_active(const vb_tr_point *p) {
    int k = 0;
    for (int j = 0; j < p->n_done; j++) k += p->active[j] != 0;
    return k;
}

/* The bracket of one start: *lo = the last absorbing value counted from the absorbing end, *hi
 * its active neighbour (NaN where there is none). Returns 1 when both exist. */
static int bracket(const vb_tr *s, int start, double *lo, double *hi) {
    *lo = *hi = NAN;
    double ulo = -INFINITY;
    int have_lo = 0;
    for (int i = 0; i < s->npts; i++) {
        const vb_tr_point *p = &s->pts[i];
        if (p->start != start || p->n_done < s->seeds || vb_tr_active(p)) continue;
        double u = s->dir * p->x;
        if (!have_lo || u > ulo) ulo = u, *lo = p->x, have_lo = 1;
    }
    double uhi = INFINITY;
    for (int i = 0; i < s->npts; i++) {
        const vb_tr_point *p = &s->pts[i];
        if (p->start != start || p->n_done < s->seeds || !vb_tr_active(p)) continue;
        double u = s->dir * p->x;
        if ((!have_lo || u > ulo) && u < uhi) uhi = u, *hi = p->x;
    }
    return have_lo && isfinite(*hi);
}

static int outcome_at(const vb_tr *s, double x, int start) {
    int i = find(s, snap(s, x), start);
    return i < 0 || s->pts[i].n_done < s->seeds ? -1 : vb_tr_active(&s->pts[i]);
}

int vb_tr_next(vb_tr *s, int slots) {
    int added = 0, r;
    if (s->phase == 0) {
        s->round++;
        for (int k = 0; k < s->n_coarse; k++) {
            double x = k == s->n_coarse - 1 ? s->b : s->a + (s->b - s->a) * k / (s->n_coarse - 1);
            for (int st = 0; st < 2; st++) {
                if ((r = add(s, x, st)) < 0) return -1;
                added += r;
            }
        }
        s->phase = 1;
        return added;
    }
    if (s->phase == 1 && s->dir == 0) {
        int ha = outcome_at(s, s->a, VB_TR_HOT), hb = outcome_at(s, s->b, VB_TR_HOT);
        if (ha == 0 && hb == 1)
            s->dir = 1;
        else if (ha == 1 && hb == 0)
            s->dir = -1;
        else {
            s->phase = 3; /* no transition seen in [a, b] */
            return 0;
        }
    }
    if (s->phase == 1) {
        s->round++;
        double lo[2], hi[2];
        int open[2], nopen = 0;
        for (int st = 0; st < 2; st++) {
            open[st] = bracket(s, st, &lo[st], &hi[st]) && fabs(hi[st] - lo[st]) > 2 * s->tol * (1 + 1e-9);
            nopen += open[st];
        }
        if (nopen) {
            int m = slots / (s->seeds * nopen);
            if (m < 1) m = 1;
            if (m > MAX_PER_BRACKET) m = MAX_PER_BRACKET;
            for (int st = 0; st < 2; st++) {
                if (!open[st]) continue;
                /* no more values than needed to reach the tolerance */
                double w = fabs(hi[st] - lo[st]);
                int need = (int)ceil(w / (2 * s->tol) - 1e-9) - 1;
                int mm = m < need ? m : need;
                if (mm < 1) mm = 1;
                for (int k = 1; k <= mm; k++) {
                    if ((r = add(s, lo[st] + (hi[st] - lo[st]) * k / (mm + 1), st)) < 0) return -1;
                    added += r;
                }
            }
            if (added) return added;
        }
        /* both brackets resolved: the values near phi_c */
        s->phase = 2;
        double step = 2 * s->tol * s->dir;
        if (isfinite(hi[VB_TR_HOT])) {
            double xh = hi[VB_TR_HOT];
            if ((r = add(s, xh, VB_TR_COLD)) < 0) return -1;
            added += r;
            /* towards the cold bracket's absorbing end (or the range's end) */
            double uend = isfinite(lo[VB_TR_COLD]) ? s->dir * lo[VB_TR_COLD] : s->dir * (s->dir > 0 ? s->b : s->a);
            for (int k = 1; k <= MAX_BETWEEN && s->dir * (xh + k * step) < uend - 1e-9 * (s->b - s->a); k++)
                for (int st = 0; st < 2; st++) {
                    if ((r = add(s, xh + k * step, st)) < 0) return -1;
                    added += r;
                }
            if (isfinite(lo[VB_TR_COLD]) && s->dir * lo[VB_TR_COLD] > s->dir * xh) {
                if ((r = add(s, lo[VB_TR_COLD], VB_TR_HOT)) < 0) return -1;
                added += r;
            }
            for (int k = 1; k <= N_BEYOND; k++) {
                if ((r = add(s, xh + k * step, VB_TR_HOT)) < 0) return -1;
                added += r;
            }
        }
        if (added) return added;
    }
    s->phase = 3;
    return 0;
}

double vb_tr_fisher(int k1, int n1, int k2, int n2) {
    int K = k1 + k2, N = n1 + n2;
    /* P(X = k) = C(n1, k) C(n2, K - k) / C(N, K), summed over k >= k1 */
    double p = 0;
    for (int k = k1; k <= n1 && k <= K; k++) {
        if (K - k > n2) continue;
        p += exp(lgamma(n1 + 1.0) - lgamma(k + 1.0) - lgamma(n1 - k + 1.0) + lgamma(n2 + 1.0) - lgamma(K - k + 1.0) -
                 lgamma(n2 - K + k + 1.0) - lgamma(N + 1.0) + lgamma(K + 1.0) + lgamma(N - K + 1.0));
    }
    return p > 1 ? 1 : p;
}

/* Mean T over the seeds and its error (scatter of the seeds and their own errors). */
static void mean_T(const vb_tr_point *p, double *m, double *e) {
    double s = 0, s2 = 0, se2 = 0;
    int n = p->n_done;
    for (int j = 0; j < n; j++) s += p->T[j], s2 += p->T[j] * p->T[j], se2 += p->T_err[j] * p->T_err[j];
    *m = n ? s / n : NAN;
    double var = n > 1 ? (s2 - s * s / n) / (n - 1) : 0;
    if (var < 0) var = 0;
    *e = n ? sqrt(var / n + se2 / ((double)n * n)) : NAN;
}

static int cmp_u(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

void vb_tr_classify(const vb_tr *s, vb_tr_verdict *v) {
    memset(v, 0, sizeof *v);
    v->phi_c = v->phi_c_err = v->phi_c_cold = v->phi_c_cold_err = NAN;
    v->x_lo = v->x_hi = v->T_below = v->T_below_err = v->T_above = v->T_above_err = NAN;
    v->x0 = v->x0_err = v->x_bistable = NAN;
    v->fisher_p = 1;
    if (s->dir == 0) {
        snprintf(v->order, sizeof v->order, "none");
        int ha = outcome_at(s, s->a, VB_TR_HOT), hb = outcome_at(s, s->b, VB_TR_HOT);
        snprintf(v->evidence, sizeof v->evidence, "hot starts are %s at both ends of the range: no transition in it",
                 ha == 1 && hb == 1 ? "active" : ha == 0 && hb == 0 ? "absorbing" : "incomplete");
        return;
    }
    double lo, hi, clo, chi;
    if (!bracket(s, VB_TR_HOT, &lo, &hi)) {
        snprintf(v->order, sizeof v->order, "none");
        snprintf(v->evidence, sizeof v->evidence, "no bracket of the hot outcome");
        return;
    }
    v->x_lo = lo;
    v->x_hi = hi;
    v->phi_c = 0.5 * (lo + hi);
    v->phi_c_err = 0.5 * fabs(hi - lo);
    if (bracket(s, VB_TR_COLD, &clo, &chi)) {
        v->phi_c_cold = 0.5 * (clo + chi);
        v->phi_c_cold_err = 0.5 * fabs(chi - clo);
    }
    int ilo = find(s, lo, VB_TR_HOT), ihi = find(s, hi, VB_TR_HOT);
    mean_T(&s->pts[ilo], &v->T_below, &v->T_below_err);
    mean_T(&s->pts[ihi], &v->T_above, &v->T_above_err);
    /* bistability: every value with both starts complete */
    for (int i = 0; i < s->npts; i++) {
        const vb_tr_point *h = &s->pts[i];
        if (h->start != VB_TR_HOT || h->n_done < s->seeds) continue;
        int c = find(s, h->x, VB_TR_COLD);
        if (c < 0 || s->pts[c].n_done < s->seeds) continue;
        double p = vb_tr_fisher(n_active(h), h->n_done, n_active(&s->pts[c]), s->pts[c].n_done);
        if (p < 0.05) v->n_bistable++;
        if (p < v->fisher_p) v->fisher_p = p, v->x_bistable = h->x;
    }
    /* the onset fit: the active hot values from the bracket's active end on */
    double u[64 * 3];
    int nu = 0;
    for (int i = 0; i < s->npts && nu < 64; i++) {
        const vb_tr_point *p = &s->pts[i];
        if (p->start != VB_TR_HOT || p->n_done < s->seeds || !vb_tr_active(p) || s->dir * p->x < s->dir * hi - 1e-12) continue;
        u[3 * nu] = s->dir * p->x;
        mean_T(p, &u[3 * nu + 1], &u[3 * nu + 2]);
        nu++;
    }
    qsort(u, (size_t)nu, 3 * sizeof *u, cmp_u);
    int nf = nu < 1 + N_BEYOND ? nu : 1 + N_BEYOND;
    double S = 0, Sx = 0, Sy = 0, Sxx = 0, Sxy = 0;
    double xs[8], ys[8], ws[8];
    const double ib = 1.0 / VB_TR_DP_BETA;
    for (int k = 0; k < nf; k++) {
        double x = u[3 * k], T = u[3 * k + 1], e = u[3 * k + 2];
        if (!(T > 0)) continue;
        if (!(e > 1e-3 * T)) e = 1e-3 * T; /* a floor: no value gets all the weight */
        double y = pow(T, ib), ey = ib * pow(T, ib - 1) * e, w = 1 / (ey * ey);
        xs[v->n_fit] = x, ys[v->n_fit] = y, ws[v->n_fit] = w, v->n_fit++;
        S += w, Sx += w * x, Sy += w * y, Sxx += w * x * x, Sxy += w * x * y;
    }
    char fit[200] = "";
    int jump = 0;
    if (v->n_fit >= 3) {
        double D = S * Sxx - Sx * Sx;
        double c = (S * Sxy - Sx * Sy) / D, q = (Sxx * Sy - Sx * Sxy) / D;
        double vc = S / D, vq = Sxx / D, cqc = -Sx / D;
        double chi2 = 0;
        for (int k = 0; k < v->n_fit; k++) chi2 += ws[k] * (ys[k] - c * xs[k] - q) * (ys[k] - c * xs[k] - q);
        double sc = chi2 / (v->n_fit - 2) > 1 ? chi2 / (v->n_fit - 2) : 1;
        double u0 = -q / c;
        double var = (vq + u0 * u0 * vc + 2 * u0 * cqc) * sc / (c * c);
        v->x0 = s->dir * u0;
        v->x0_err = sqrt(var > 0 ? var : 0);
        double margin = fmax(2 * v->x0_err, 2 * s->tol);
        jump = !(c > 0) || u0 < s->dir * lo - margin;
        snprintf(fit, sizeof fit, "DP onset fit (beta = %.3f) on %d active values puts the onset at %.5g +- %.2g, %s the absorbing end %.5g by %.2g",
                 VB_TR_DP_BETA, v->n_fit, v->x0, v->x0_err, s->dir * u0 < s->dir * lo ? "below" : "beyond", lo, fabs(u0 - s->dir * lo));
    }
    char hys[200];
    if (v->n_bistable)
        snprintf(hys, sizeof hys, "hot survives and cold dies at %.5g (Fisher one-sided p = %.3g; %d value%s with p < 0.05)", v->x_bistable,
                 v->fisher_p, v->n_bistable, v->n_bistable > 1 ? "s" : "");
    else
        snprintf(hys, sizeof hys, "no hysteresis (smallest Fisher p = %.3g)", v->fisher_p);
    if (v->n_bistable)
        snprintf(v->order, sizeof v->order, "discontinuous (hysteresis)");
    else if (v->n_fit < 3)
        snprintf(v->order, sizeof v->order, "undecided");
    else
        snprintf(v->order, sizeof v->order, jump ? "discontinuous (jump)" : "continuous");
    snprintf(v->evidence, sizeof v->evidence, "phi_c = %.5g +- %.2g (hot), T_ss = %.4g below, %.4g above; %s; %s", v->phi_c, v->phi_c_err,
             v->T_below, v->T_above, hys, v->n_fit >= 3 ? fit : "fewer than 3 active values beyond phi_c for the onset fit");
}
