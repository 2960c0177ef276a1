/* The protocol of vibro transition (src/cli/transition.c) on synthetic outcome functions with a
 * known answer: where the outcome changes, whether hot and cold starts differ, and the shape of
 * the active branch. No engine runs: each case is a function of (value, start, seed). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "transition.h"

typedef struct outcome {
    double xc_hot, xc_cold;  /* hot / cold seeds survive above these values */
    double T_jump, c, beta;  /* active branch T = T_jump + c (x - xc_hot)^beta */
    double width;            /* > 0: survival is random, probability logistic in (x - xc) / width */
    int reverse;             /* active below xc instead of above */
} outcome;

/* A reproducible uniform number in [0, 1) per (value, start, seed). */
static double uhash(double x, int start, int seed) {
    uint64_t h = (uint64_t)llround(x * 1e9) * 0x9E3779B97F4A7C15ull ^ (uint64_t)(start * 7919 + seed) * 0xC2B2AE3D27D4EB4Full;
    h ^= h >> 31;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 29;
    return (double)(h >> 11) / 9007199254740992.0;
}

static void eval(const outcome *o, double x, int start, int seed, int *active, double *T, double *e) {
    double xc = start == VB_TR_HOT ? o->xc_hot : o->xc_cold;
    double d = o->reverse ? xc - x : x - xc;
    if (o->width > 0)
        *active = uhash(x, start, seed) < 1.0 / (1.0 + exp(-d / o->width));
    else
        *active = d > 0;
    double dh = o->reverse ? o->xc_hot - x : x - o->xc_hot;
    *T = *active ? o->T_jump + o->c * pow(fmax(dh, 0.0), o->beta) : 0.0;
    if (*active && !(*T > 0)) *T = 1e-9;
    *e = 0.01 * *T;
}

/* Run the protocol to the end; returns the runs it asked for. */
static long search(vb_tr *s, const outcome *o, vb_tr_verdict *v, int slots) {
    long runs = 0;
    int n;
    while ((n = vb_tr_next(s, slots)) > 0) {
        for (int i = s->npts - n; i < s->npts; i++)
            for (int j = 0; j < s->seeds; j++) {
                int a;
                double T, e;
                eval(o, s->pts[i].x, s->pts[i].start, j, &a, &T, &e);
                vb_tr_record(s, i, j, a, T, e);
                runs++;
            }
    }
    CHECK(n == 0);
    vb_tr_classify(s, v);
    return runs;
}

/* Runs of the fixed grid that resolves [a, b] to +- tol: one value every 2 tol, hot and cold. */
static long grid_runs(double a, double b, double tol, int seeds) { return 2L * seeds * ((long)ceil((b - a) / (2 * tol)) + 1); }

static void test_fisher(void) {
    CHECK_NEAR(vb_tr_fisher(4, 4, 0, 4), 1.0 / 70, 1e-12);  /* C(8,4) = 70 */
    CHECK_NEAR(vb_tr_fisher(3, 3, 0, 3), 1.0 / 20, 1e-12);
    CHECK_NEAR(vb_tr_fisher(2, 4, 2, 4), 53.0 / 70, 1e-12); /* (36 + 16 + 1) / 70 */
    CHECK_NEAR(vb_tr_fisher(0, 4, 4, 4), 1.0, 1e-12);
    /* 5 of 6 against 1 of 6: K = 6, P(5) = C(6,5) C(6,1) / C(12,6) = 36/924, P(6) = 1/924 */
    CHECK_NEAR(vb_tr_fisher(5, 6, 1, 6), 37.0 / 924, 1e-12);
}

/* tau_s = inf-like: a continuous DP onset at 0.095, the same for hot and cold starts. */
static void test_continuous(void) {
    outcome o = {0.095, 0.095, 0.0, 0.02, VB_TR_DP_BETA, 0, 0};
    vb_tr s;
    vb_tr_verdict v;
    CHECK(vb_tr_init(&s, 0.05, 0.30, 0.0025, 4, 9) == 0);
    long runs = search(&s, &o, &v, 8);
    CHECK(!strcmp(v.order, "continuous"));
    CHECK(v.phi_c_err <= 0.0025 + 1e-12);
    CHECK(fabs(v.phi_c - 0.095) <= v.phi_c_err + 1e-12);
    CHECK(fabs(v.phi_c_cold - 0.095) <= v.phi_c_cold_err + 1e-12);
    CHECK(v.n_bistable == 0);
    CHECK(v.T_below == 0 && v.T_above > 0);
    CHECK(v.n_fit >= 3);
    /* the onset fit with the true exponent finds the true onset */
    CHECK_NEAR(v.x0, 0.095, 3 * v.x0_err + 1e-6);
    CHECK(runs < grid_runs(0.05, 0.30, 0.0025, 4) / 2);
    fprintf(stderr, "continuous: phi_c = %g +- %g, %ld runs (fixed grid %ld); %s\n", v.phi_c, v.phi_c_err, runs,
            grid_runs(0.05, 0.30, 0.0025, 4), v.evidence);
    vb_tr_free(&s);
}

/* A mean-field onset (beta = 1) is continuous too: the DP line then crosses zero past phi_c. */
static void test_mean_field_onset(void) {
    outcome o = {0.2, 0.2, 0.0, 0.05, 1.0, 0, 0};
    vb_tr s;
    vb_tr_verdict v;
    vb_tr_init(&s, 0.05, 0.5, 0.005, 4, 9);
    search(&s, &o, &v, 4);
    CHECK(!strcmp(v.order, "continuous"));
    CHECK(fabs(v.phi_c - 0.2) <= v.phi_c_err + 1e-12);
    CHECK(v.x0 > v.x_lo);
    vb_tr_free(&s);
}

/* tau_s = 10-like: hot starts survive above 0.18, cold ones ignite above 0.19: hysteresis. */
static void test_hysteresis(void) {
    outcome o = {0.18, 0.19, 5.6e-3, 0.02, 1.0, 0, 0};
    vb_tr s;
    vb_tr_verdict v;
    vb_tr_init(&s, 0.10, 0.30, 0.0025, 4, 9);
    long runs = search(&s, &o, &v, 8);
    CHECK(!strcmp(v.order, "discontinuous (hysteresis)"));
    CHECK(fabs(v.phi_c - 0.18) <= v.phi_c_err + 1e-12 && v.phi_c_err <= 0.0025 + 1e-12);
    CHECK(fabs(v.phi_c_cold - 0.19) <= v.phi_c_cold_err + 1e-12);
    CHECK_NEAR(v.fisher_p, 1.0 / 70, 1e-12);
    CHECK(v.x_bistable > 0.18 && v.x_bistable < 0.19);
    CHECK(v.n_bistable >= 2); /* the values between the brackets, every 2 tol */
    CHECK_NEAR(v.T_above, 5.6e-3 + 0.02 * (v.x_hi - 0.18), 1e-12);
    fprintf(stderr, "hysteresis: phi_c = %g, phi_c_cold = %g, %ld runs; %s\n", v.phi_c, v.phi_c_cold, runs, v.evidence);
    vb_tr_free(&s);
}

/* A jump without hysteresis (both starts change at 0.15, T jumps to 5e-3): the DP onset
 * extrapolated from the active branch lies deep in the absorbing side. */
static void test_jump(void) {
    outcome o = {0.15, 0.15, 5e-3, 0.01, 1.0, 0, 0};
    vb_tr s;
    vb_tr_verdict v;
    vb_tr_init(&s, 0.05, 0.30, 0.0025, 4, 9);
    search(&s, &o, &v, 8);
    CHECK(!strcmp(v.order, "discontinuous (jump)"));
    CHECK(v.n_bistable == 0);
    CHECK(v.x0 < v.x_lo - 2 * 0.0025);
    vb_tr_free(&s);
}

/* Active at low values (e.g. a drive amplitude scanned downwards): the same answers mirrored. */
static void test_reverse(void) {
    outcome o = {0.4, 0.4, 0.0, 0.02, VB_TR_DP_BETA, 0, 1};
    vb_tr s;
    vb_tr_verdict v;
    vb_tr_init(&s, 0.1, 0.6, 0.005, 4, 9);
    search(&s, &o, &v, 8);
    CHECK(s.dir == -1);
    CHECK(!strcmp(v.order, "continuous"));
    CHECK(fabs(v.phi_c - 0.4) <= v.phi_c_err + 1e-12);
    CHECK(v.x_hi < v.x_lo);
    vb_tr_free(&s);
}

/* Random survival (finite-size): the bracket closes on the 50 % point within a few widths,
 * the same search for every number of slots gives a valid answer, and no transition in the
 * range is reported as none. */
static void test_random_and_none(void) {
    outcome o = {0.2, 0.2, 0.0, 0.02, VB_TR_DP_BETA, 0.002, 0};
    for (int slots = 1; slots <= 64; slots *= 4) {
        vb_tr s;
        vb_tr_verdict v;
        vb_tr_init(&s, 0.05, 0.35, 0.0025, 8, 9);
        search(&s, &o, &v, slots);
        CHECK(v.phi_c_err <= 0.0025 + 1e-12);
        CHECK(fabs(v.phi_c - 0.2) < 0.0025 + 4 * 0.002);
        vb_tr_free(&s);
    }
    outcome none = {0.01, 0.01, 0.0, 0.02, 1.0, 0, 0};
    vb_tr s;
    vb_tr_verdict v;
    vb_tr_init(&s, 0.05, 0.35, 0.0025, 4, 9);
    long runs = search(&s, &none, &v, 8);
    CHECK(!strcmp(v.order, "none"));
    CHECK(runs == 2 * 4 * 9); /* the coarse pass only */
    vb_tr_free(&s);
    CHECK(vb_tr_init(&s, 0.3, 0.2, 0.01, 4, 9) != 0);
    CHECK(vb_tr_init(&s, 0.2, 0.3, 0.01, VB_TR_MAX_SEEDS + 1, 9) != 0);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {{"fisher", test_fisher},         {"continuous", test_continuous},
                                       {"mean_field_onset", test_mean_field_onset}, {"hysteresis", test_hysteresis},
                                       {"jump", test_jump},             {"reverse", test_reverse},
                                       {"random_and_none", test_random_and_none}};
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
