/* Tests of the synchronization measures on synthetic vertical trajectories of each kind the
 * measures must tell apart: one shared orbit, one period-n orbit spread over its n slots,
 * aperiodic grains, and one orbit with random continuous time offsets. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "check.h"
#include "vibro/sync.h"

static uint64_t rs = 0x2545F4914F6CDD1DULL;
static double urand(void) {
    rs ^= rs >> 12;
    rs ^= rs << 25;
    rs ^= rs >> 27;
    return ((rs * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

/* A smooth orbit of period P drive periods (heights in sigma, t in periods) and its velocity. */
static double orbit_z(double t, int P) {
    return 0.62 + 0.21 * sin(2 * M_PI * t / P + 0.3) + 0.07 * sin(2 * M_PI * t + 1.1) + 0.03 * cos(6 * M_PI * t / P);
}
static double orbit_v(double t, int P) {
    return 0.21 * 2 * M_PI / P * cos(2 * M_PI * t / P + 0.3) + 0.07 * 2 * M_PI * cos(2 * M_PI * t + 1.1) -
           0.03 * 6 * M_PI / P * sin(6 * M_PI * t / P);
}

typedef struct {
    int P;           /* orbit period, periods; 0 = aperiodic */
    double *shift;   /* per-grain time shift, periods */
} scenario;

/* Aperiodic grains: each period k a height amplitude a_jk drawn from the grain's own logistic
 * map x -> 3.99 x (1 - x); z = 0.55 + a sin^2(pi t). */
static double **logistic;

static void feed(vb_sync *s, size_t n, const scenario *sc, int periods, int S) {
    double *z = malloc(n * sizeof *z), *v = malloc(n * sizeof *v);
    for (long k = 0; k < (long)periods * S; k++) {
        double t = (double)k / S;
        for (size_t i = 0; i < n; i++) {
            if (sc->P > 0) {
                double tt = t + sc->shift[i];
                z[i] = orbit_z(tt, sc->P);
                v[i] = orbit_v(tt, sc->P);
            } else {
                double a = 0.3 * logistic[i][k / S];
                z[i] = 0.55 + a * sin(M_PI * t) * sin(M_PI * t);
                v[i] = a * M_PI * sin(2 * M_PI * t);
            }
        }
        vb_sync_push(s, z, v);
    }
    free(z);
    free(v);
}

static vb_sync_result run(size_t n, const scenario *sc) {
    vb_sync_params p = vb_sync_params_default();
    vb_err err;
    vb_sync *s = vb_sync_create(n, &p, &err);
    VB_ASSERT(s);
    feed(s, n, sc, p.window + 3, p.samples_per_period);
    vb_sync_result r;
    CHECK(vb_sync_measure(s, &r) == VB_OK);
    vb_sync_destroy(s);
    return r;
}

/* For a uniform random phase the mean resultant length of N unit vectors has mean
 * sqrt(pi/(4N)) and standard deviation ~0.52/sqrt(N); 3.5 floors is > 4 standard deviations. */
#define FLOOR_FACTOR 3.5

static void sync_shared_orbit(void) {
    const size_t n = 700;
    double *shift = calloc(n, sizeof *shift);
    for (int P = 1; P <= 4; P *= 2) {
        scenario sc = {P, shift};
        vb_sync_result r = run(n, &sc);
        CHECK_NEAR(r.s, 1.0, 1e-12);
        CHECK(r.c == 1.0 && r.groups == 1 && r.c_period == P);
        CHECK(r.period_count[P] == (int)n && r.periodic == 1.0);
        CHECK(r.s_shuffled < FLOOR_FACTOR * r.s_floor);
        CHECK_REL(r.s_floor, sqrt(M_PI / (4.0 * n)), 1e-15);
    }
    free(shift);
}

static void sync_slots(void) {
    const size_t n = 2000;
    double *shift = malloc(n * sizeof *shift);
    for (int P = 2; P <= 4; P *= 2) {
        for (size_t i = 0; i < n; i++) shift[i] = (double)(int)(urand() * P); /* whole periods */
        scenario sc = {P, shift};
        vb_sync_result r = run(n, &sc);
        CHECK(r.s < FLOOR_FACTOR * r.s_floor);
        CHECK(r.period_count[P] == (int)n);
        CHECK(r.groups == P && r.c_period == P);
        /* the largest slot holds ~1/P of the grains (binomial, 2000 grains: +-0.03) */
        CHECK(r.c > 1.0 / P - 0.02 && r.c < 1.0 / P + 0.05);
    }
    free(shift);
}

static void sync_aperiodic(void) {
    const size_t n = 1500;
    const int periods = 40;
    logistic = malloc(n * sizeof *logistic);
    for (size_t i = 0; i < n; i++) {
        logistic[i] = malloc(periods * sizeof(double));
        double x = 0.1 + 0.8 * urand();
        for (int k = 0; k < periods; k++) {
            x = 3.99 * x * (1 - x);
            logistic[i][k] = x;
        }
    }
    scenario sc = {0, NULL};
    vb_sync_result r = run(n, &sc);
    CHECK(r.s < FLOOR_FACTOR * r.s_floor);
    CHECK(r.periodic < 0.01);
    CHECK(r.c <= 2.0 / n);
    for (size_t i = 0; i < n; i++) free(logistic[i]);
    free(logistic);
}

static void sync_continuous_offsets(void) {
    const size_t n = 1200;
    double *shift = malloc(n * sizeof *shift);
    for (size_t i = 0; i < n; i++) shift[i] = urand();
    scenario sc = {1, shift};
    vb_sync_result r = run(n, &sc);
    CHECK(r.s < FLOOR_FACTOR * r.s_floor);
    CHECK(r.period_count[1] == (int)n);
    CHECK(r.c < 0.02);
    free(shift);
}

static void sync_validation(void) {
    vb_sync_params p = vb_sync_params_default();
    vb_err err;
    p.window = 3;
    CHECK(vb_sync_create(10, &p, &err) == NULL && err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "sync.window = 3: must be in [2 max_period = 16, 1024]");
    p = vb_sync_params_default();
    p.samples_per_period = 2;
    CHECK(vb_sync_create(10, &p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "sync.samples_per_period = 2");
    p = vb_sync_params_default();
    vb_sync *s = vb_sync_create(3, &p, &err);
    vb_sync_result r;
    CHECK(s && !vb_sync_ready(s) && vb_sync_measure(s, &r) == VB_ERR_RUNTIME);
    vb_sync_destroy(s);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"sync_shared_orbit", sync_shared_orbit}, {"sync_slots", sync_slots},
        {"sync_aperiodic", sync_aperiodic},       {"sync_continuous_offsets", sync_continuous_offsets},
        {"sync_validation", sync_validation},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
