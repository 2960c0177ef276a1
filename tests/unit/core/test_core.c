/* Tests of the engine core: steady-state statistics, frames, hashing, errors. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "vibro/common.h"
#include "vibro/frame.h"
#include "vibro/stats.h"

/* xorshift64* + Box-Muller: an independent generator for synthetic series */
static uint64_t rng_state = 88172645463325252ULL;
static double urand(void) {
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return ((rng_state * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
static double grand(void) {
    double u = urand(), v = urand();
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2 * log(u)) * cos(2 * M_PI * v);
}

/* AR(1) series y_k = mu + a (y_{k-1} - mu) + s xi_k: the standard error of the mean of n samples
 * is sqrt(var (1 + a) / ((1 - a) n)) with var = s^2 / (1 - a^2) (large n). Averaged over 40
 * independent series the block estimate must match it within [0.75, 1.35]: the estimator's own
 * scatter over 40 series is about 5 %, and the plateau rule biases it up by at most ~20 %. */
static void steady_ar1_error(void) {
    const int reps = 40;
    const size_t n = 1 << 14;
    const double mu = 2.385, a = 0.9, s = 0.3;
    double *t = malloc(n * sizeof *t), *y = malloc(n * sizeof *y);
    double sum_err = 0, sum_mean = 0, sum_mean2 = 0;
    for (int r = 0; r < reps; r++) {
        double x = mu + s / sqrt(1 - a * a) * grand();
        for (size_t i = 0; i < n; i++) {
            t[i] = (double)i;
            y[i] = x;
            x = mu + a * (x - mu) + s * grand();
        }
        vb_steady st;
        vb_steady_state(t, y, n, 0.0, &st);
        CHECK(st.ok && st.n_used == n && st.converged); /* 16384 samples = 1700 tau_int */
        sum_err += st.err;
        sum_mean += st.mean;
        sum_mean2 += st.mean * st.mean;
    }
    double var = s * s / (1 - a * a);
    double true_err = sqrt(var * (1 + a) / ((1 - a) * (double)n));
    double mean_err = sum_err / reps;
    CHECK(mean_err > 0.75 * true_err && mean_err < 1.35 * true_err);
    double m = sum_mean / reps, sd = sqrt(sum_mean2 / reps - m * m);
    CHECK_NEAR(m, mu, 4 * true_err / sqrt(reps));
    CHECK(sd > 0.6 * true_err && sd < 1.5 * true_err); /* 40 samples: sd known to ~11 % */
    free(t);
    free(y);
}

/* A run only ~4 correlation times long (AR(1), a = 0.99: tau_int = (1 + a) / (2 (1 - a)) = 99.5
 * samples, 400 samples): block averaging alone cannot reach its plateau. The combined estimate
 * must stay within a factor 2 of the true scatter of the mean over 60 independent runs (whose
 * own uncertainty is ~9 %), and the result must say it is not converged. */
static void steady_short_run_error(void) {
    const int reps = 60;
    const size_t n = 400;
    const double a = 0.99, s = 0.1;
    double *t = malloc(n * sizeof *t), *y = malloc(n * sizeof *y);
    double sum_err = 0, sum_mean = 0, sum_mean2 = 0;
    int converged = 0;
    for (int r = 0; r < reps; r++) {
        double x = s / sqrt(1 - a * a) * grand();
        for (size_t i = 0; i < n; i++) {
            t[i] = (double)i;
            y[i] = 3.25 + x;
            x = a * x + s * grand();
        }
        vb_steady st;
        vb_steady_state(t, y, n, 0.0, &st);
        sum_err += st.err;
        sum_mean += st.mean;
        sum_mean2 += st.mean * st.mean;
        converged += st.converged;
    }
    double m = sum_mean / reps, sd = sqrt(sum_mean2 / reps - m * m), mean_err = sum_err / reps;
    CHECK(mean_err > 0.5 * sd && mean_err < 2.0 * sd);
    CHECK(converged == 0);
    free(t);
    free(y);
}

/* A decaying transient 3 e^{-t/25} on white noise of std 0.05: the transient falls below the
 * noise level at t = 25 ln(60) = 102; MSER-5 must cut somewhere after t = 50 and well before
 * the end, and the steady mean must be unbiased within 4 errors. */
static void steady_transient(void) {
    const size_t n = 4000;
    double *t = malloc(n * sizeof *t), *y = malloc(n * sizeof *y);
    for (size_t i = 0; i < n; i++) {
        t[i] = 0.5 * (double)i;
        y[i] = 1.25 + 3 * exp(-t[i] / 25) + 0.05 * grand();
    }
    vb_steady st;
    vb_steady_state(t, y, n, -1, &st);
    CHECK(st.ok);
    CHECK(st.t_start > 50 && st.t_start < 1000);
    CHECK_NEAR(st.mean, 1.25, 4 * st.err + 1e-3);
    /* explicit transient */
    vb_steady_state(t, y, n, 300.0, &st);
    CHECK(st.t_start >= 300.0 && st.t_start < 300.6);
    CHECK(st.n_used == n - 600);
    /* too short a series */
    vb_steady_state(t, y, 5, 0.0, &st);
    CHECK(!st.ok && isnan(st.err));
    free(t);
    free(y);
}

/* The drift statistic: stationary AR(1) runs (a = 0.9, 4000 samples) stay within 3 sigma in
 * all but a few of 100 (a standard normal exceeds 3 in 0.3 % of cases; the errors are estimates,
 * so allow 5); a layer dying slowly, T = 1e-3 e^{-t/4000} (by 1/e over the window, what a hot
 * start just below phi_c looks like) with 5 % correlated noise, drifts beyond 3 sigma in every
 * one of 20 runs. (A decay by many e-folds within the window is no straight line: its residuals
 * are correlated over the window and the statistic stays small; such a run ends absorbed.) */
static void steady_drift(void) {
    const size_t n = 4000;
    double *t = malloc(n * sizeof *t), *y = malloc(n * sizeof *y);
    int over = 0, under = 0;
    for (int r = 0; r < 100; r++) {
        double x = grand() / sqrt(1 - 0.81);
        for (size_t i = 0; i < n; i++) {
            t[i] = (double)i;
            y[i] = 5 + x;
            x = 0.9 * x + grand();
        }
        vb_steady st;
        vb_steady_state(t, y, n, 0.0, &st);
        over += fabs(st.drift) > 3;
    }
    CHECK(over <= 5);
    for (int r = 0; r < 20; r++) {
        double x = grand() / sqrt(1 - 0.81);
        for (size_t i = 0; i < n; i++) {
            t[i] = (double)i;
            y[i] = 1e-3 * exp(-t[i] / 4000) * (1 + 0.05 * x / sqrt(1 / (1 - 0.81)));
            x = 0.9 * x + grand();
        }
        vb_steady st;
        vb_steady_state(t, y, n, 0.0, &st);
        under += st.drift < -3;
    }
    CHECK(under == 20);
    free(t);
    free(y);
}

static void series_grows(void) {
    vb_series s = {0};
    for (int i = 0; i < 10000; i++) CHECK(vb_series_push(&s, i * 0.5, -i) == 0);
    CHECK(s.n == 10000 && s.t[9999] == 4999.5 && s.y[1234] == -1234);
    vb_series_free(&s);
    CHECK(s.n == 0 && s.t == NULL);
}

static void frame_copy(void) {
    vb_frame *a = vb_frame_create(5), *b = vb_frame_create(2);
    a->kind = VB_FRAME_DEM;
    a->t = 3.25;
    a->h = 1.88;
    snprintf(a->label, sizeof a->label, "panel A");
    for (int i = 0; i < 5; i++) {
        a->x[i] = i;
        a->vz[i] = -2.0 * i;
        a->phase[i] = 0.1 * i;
    }
    CHECK(vb_frame_copy(b, a) == 0);
    CHECK(b->n == 5 && b->cap >= 5 && b->t == 3.25 && b->h == 1.88 && !strcmp(b->label, "panel A"));
    CHECK(b->x != a->x && b->x[4] == 4 && b->vz[3] == -6 && b->phase[2] == 0.2);
    a->x[4] = 99;
    CHECK(b->x[4] == 4); /* deep copy */
    vb_frame_destroy(a);
    vb_frame_destroy(b);
}

static void errors_and_hash(void) {
    vb_err e;
    vb_err_clear(&e);
    CHECK(vb_err_set(&e, VB_ERR_INPUT, "cg.alpha = %g: must be in [0, 1]", 1.3) == VB_ERR_INPUT);
    CHECK(e.code == VB_ERR_INPUT && !strcmp(e.msg, "cg.alpha = 1.3: must be in [0, 1]"));
    CHECK(vb_err_set(NULL, VB_ERR_RUNTIME, "x") == VB_ERR_RUNTIME);
    /* FNV-1a reference value of "a" (published test vector) */
    CHECK(vb_hash_bytes(VB_HASH_INIT, "a", 1) == 0xaf63dc4c8601ec8cULL);
    CHECK(!vb_cancel_requested());
    vb_cancel_request();
    CHECK(vb_cancel_requested());
    vb_cancel_reset();
    CHECK(!vb_cancel_requested());
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"steady_ar1_error", steady_ar1_error}, {"steady_short_run_error", steady_short_run_error},
        {"steady_transient", steady_transient}, {"steady_drift", steady_drift}, {"series_grows", series_grows},
        {"frame_copy", frame_copy},             {"errors_and_hash", errors_and_hash},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
