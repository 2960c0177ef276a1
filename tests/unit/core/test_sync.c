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
        /* the control shifts each history by a random whole number of drive periods: a period-1
         * orbit keeps every phase (s_shuffled = s), one slot of a period-2 or -4 orbit is spread
         * over the P slots (the floor) */
        if (P == 1) CHECK_NEAR(r.s_shuffled, r.s, 1e-12);
        else CHECK(r.s_shuffled < FLOOR_FACTOR * r.s_floor);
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
    CHECK(r.s_shuffled < FLOOR_FACTOR * r.s_floor);
    CHECK(r.periodic < 0.01);
    fprintf(stderr, "  aperiodic: c = %g (%g grains), groups %d, s = %g\n", r.c, r.c * n, r.groups, r.s);
    /* two logistic orbits (Lyapunov exponent ln 2) stay within tol_z / 0.3 = 0.067 in x over
     * the 16 periods of the window only if they start within ~0.067 2^-16: ~2e-6 per pair, a
     * couple of the 1.1e6 pairs, so a group of a few grains; 5 grains bound it */
    CHECK(r.c <= 5.0 / n);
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
    fprintf(stderr, "  continuous offsets: c = %g, groups %d, s = %g\n", r.c, r.groups, r.s);
    /* a grain shifted by d from another differs from it by ~|v| d at every sample, so a group
     * (the grains within tol_z of its leader at all samples) holds only grains whose offsets lie
     * within tol_z / vs of the leader's, vs the smallest over sample grids of the largest |v| at
     * the 32 samples (5 % for the curvature neglected): c is at most the largest count of
     * offsets in such an interval, counted here from the offsets themselves */
    const int S = vb_sync_params_default().samples_per_period;
    double vs = INFINITY;
    for (int u = 0; u < 1000; u++) {
        double m = 0;
        for (int k = 0; k < S; k++) m = fmax(m, fabs(orbit_v((k + u / 1000.0) / S, 1)));
        vs = fmin(vs, m);
    }
    double d = 1.05 * vb_sync_params_default().tol_z / vs;
    size_t most = 0;
    for (size_t i = 0; i < n; i++) {
        size_t in = 0;
        for (size_t j = 0; j < n; j++) {
            double x = fabs(shift[i] - shift[j]);
            in += fmin(x, 1.0 - x) <= d; /* offsets on a circle: the orbit has period 1 */
        }
        if (in > most) most = in;
    }
    double bound = (double)most / (double)n;
    fprintf(stderr, "  bound %g (offset half-width %g)\n", bound, d);
    CHECK(r.c <= bound);
    free(shift);
}


/* Grains on one period-2 orbit, each sample off by a uniform jitter of +-j (the repeat error
 * of the DEM's orbits at t_c/30 is 1e-3 to 3e-3 sigma), plus "transient" grains that start
 * 0.019 sigma above or below the orbit (within tol_z = 0.02 of it, 0.038 apart) and close in
 * by a factor 0.8 per period. All lie within tol_z of the orbit: one group, c = 1, period 2,
 * s ~ 1, and the jitter reported is the jittered members' repeat error, between j and 2 j. A
 * leader at the edge of the cloud (a transient grain) would leave the other side out. With the
 * former tolerance of 1e-3 sigma the same grains split. */
static void sync_jittered_orbit(void) {
    const size_t n = 600, nt = 40;
    const double j = 1e-3;
    vb_sync_params p = vb_sync_params_default();
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1) p.tol_z = 1e-3;
        vb_err err;
        vb_sync *s = vb_sync_create(n, &p, &err);
        VB_ASSERT(s);
        double *z = malloc(n * sizeof *z), *v = calloc(n, sizeof *v);
        const int S = p.samples_per_period, periods = p.window + 3;
        for (long k = 0; k < (long)periods * S; k++) {
            double t = (double)k / S, tw = t - 3.0; /* tw = 0 at the window's start */
            for (size_t i = 0; i < n; i++) {
                z[i] = orbit_z(t, 2);
                if (i < nt) z[i] += (i % 2 ? 0.019 : -0.019) * pow(0.8, tw > 0 ? tw : 0);
                else z[i] += j * (2 * urand() - 1);
            }
            vb_sync_push(s, z, v);
        }
        vb_sync_result r;
        CHECK(vb_sync_measure(s, &r) == VB_OK);
        fprintf(stderr, "  jittered orbit, tol_z = %g: c = %g (period %d), %d groups, s = %.4f, jitter %.3g\n", p.tol_z, r.c,
                r.c_period, r.groups, r.s, r.jitter);
        if (pass == 0) {
            CHECK(r.c == 1.0 && r.groups == 1 && r.c_period == 2);
            CHECK(r.s > 0.999);
            CHECK(r.jitter >= j && r.jitter <= 2 * j);
        } else {
            CHECK(r.c < 0.5);
        }
        free(z);
        free(v);
        vb_sync_destroy(s);
    }
}

/* c_period is the largest group's period, the most common among its members. The grain that
 * comes first (index 0, exactly periodic like the rest, so it may lead the group) has
 * a period-3 wiggle of 0.015 sigma on the shared period-1 orbit: within tol_z of the others,
 * but not period 1 itself (its repeat error at one period is sqrt(3) 0.015 > tol_z). Its own
 * period is 3; the group's, c_period, is 1. A period-3 minority group elsewhere does not count. */
static void sync_c_period_majority(void) {
    const size_t n = 30;
    vb_sync_params p = vb_sync_params_default();
    vb_err err;
    vb_sync *s = vb_sync_create(n, &p, &err);
    VB_ASSERT(s);
    double z[30], v[30] = {0};
    const int S = p.samples_per_period, periods = p.window + 2;
    for (long k = 0; k < (long)periods * S; k++) {
        double t = (double)k / S;
        for (size_t i = 0; i < n; i++) {
            if (i < 20) z[i] = orbit_z(t, 1) + (i == 0 ? 0.015 * sin(2 * M_PI * t / 3) : 0.0);
            else z[i] = orbit_z(t + 0.5 * (i % 2), 3) + 0.3; /* two slots of a period-3 orbit, 5 grains each */
        }
        vb_sync_push(s, z, v);
    }
    vb_sync_result r;
    CHECK(vb_sync_measure(s, &r) == VB_OK);
    const int *per = vb_sync_periods(s);
    fprintf(stderr, "  c = %g, c_period %d, groups %d, grain 0 period %d, grain 1 period %d\n", r.c, r.c_period, r.groups, per[0],
            per[1]);
    CHECK(per[0] == 3 && per[1] == 1);
    CHECK_NEAR(r.c, 20.0 / 30.0, 1e-12);
    CHECK(r.c_period == 1);
    CHECK(r.period_count[1] == 19 && r.period_count[3] == 11);
    vb_sync_destroy(s);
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
        {"sync_jittered_orbit", sync_jittered_orbit}, {"sync_c_period_majority", sync_c_period_majority},
        {"sync_validation", sync_validation},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
