/* Unit tests of free-flight skipping (dem.skip, src/engine/dem/dem_freeflight.c) against the
 * stepped engine: the same contacts on the same steps, the same trajectory up to round-off and
 * its amplification by the dynamics, snapshots and resume bit for bit, observables that do not
 * step the free grains, the same state for 1 and 2 threads, and the steps it saves. */
#include "check.h"
#include "vibro/dem.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Round-off of a free flight: the stepped engine adds the drift k times (each addition rounds by
 * up to half an ulp of a value below 2, DBL_EPSILON; velocity and position), the skipping one
 * evaluates the parabola once; so the bound after k steps is 2 DBL_EPSILON k relative (5e-12
 * over a quarter period of 11 252 steps; observed 1.05e-12 for N = 2). */
static const double TOL_FREE_PER_STEP = 2.0 * DBL_EPSILON;
/* Below this difference between the two runs (relative, positions and velocities) no contact can
 * have begun on another step: a one-step shift moves a grain by v dt ~ 2e-5 sigma. */
static const double TOL_SAME_EVENTS = 1e-7;

static vb_dem_params scene(long N, double phi, int contact) {
    vb_dem_params p = vb_dem_params_default();
    p.N = N;
    p.phi = phi;
    p.seed = 4117;
    p.v0 = 1.0;
    p.threads = 1;
    p.contact = contact;
    return p;
}

/* Largest difference between two runs' grains, relative to max(|value|, 1); b's x is shifted by
 * shift (periodic) from a's. */
static double state_diff_shift(vb_dem *a, vb_dem *b, vb_dem_grain *ga, vb_dem_grain *gb, double shift) {
    size_t n = vb_dem_n(a);
    CHECK(vb_dem_get_grains(a, ga) == 0);
    CHECK(vb_dem_get_grains(b, gb) == 0);
    double e = 0;
    for (size_t i = 0; i < n; i++) {
        const double *pa = &ga[i].x, *pb = &gb[i].x;
        for (int c = 0; c < 9; c++) {
            double s = fabs(pa[c]) > 1 ? fabs(pa[c]) : 1;
            double dd = pa[c] - pb[c];
            if (c == 0) {
                double L = vb_dem_box(a);
                dd += shift;
                dd -= L * round(dd / L);
            }
            double d = fabs(dd) / s;
            if (!(d <= e)) e = d; /* NaN propagates */
        }
    }
    return e;
}

static double state_diff(vb_dem *a, vb_dem *b, vb_dem_grain *ga, vb_dem_grain *gb) {
    return state_diff_shift(a, b, ga, gb, 0.0);
}

/* One cell run three periods with and without skipping, compared every 1/64 period: while the
 * runs differ by less than TOL_SAME_EVENTS every contact has begun on the same step (collision,
 * plate-impact and rebuild counters equal); before the first contact they agree to TOL_FREE. The
 * remaining difference is round-off amplified by the dynamics (each impact on the vibrating plate
 * multiplies it by ~30, measured on N = 2; a first grain contact whose first overlap is tiny
 * amplifies it by 1e4 at once). For comparison, a stepped run of the same cell translated by
 * 1e-3 sigma in x (all its x sums round differently) departs from the untranslated one; printed
 * for the record beside the skipping run's difference. */
static void compare_run(long N, double phi, int contact, double *t_same) {
    vb_dem_params p = scene(N, phi, contact);
    vb_err err;
    vb_dem *a = vb_dem_create(&p, &err);
    vb_dem *c = vb_dem_create(&p, &err);
    p.skip = 1;
    vb_dem *b = vb_dem_create(&p, &err);
    CHECK(a && b && c);
    if (!a || !b || !c) return;
    const double shift = 1e-3; /* below dem.max_overlap: the grains not yet moved are not refused */
    for (long i = 0; i < N; i++) {
        /* the translated stepped run */
        vb_dem_grain g0;
        CHECK(vb_dem_get_grain(c, (size_t)i, &g0) == 0);
        g0.x += shift;
        CHECK(vb_dem_set_grain(c, (size_t)i, &g0, &err) == VB_OK);
    }
    vb_dem_grain *ga = malloc((size_t)N * sizeof *ga), *gb = malloc((size_t)N * sizeof *gb);
    long spp = vb_dem_steps_per_period(a);
    int events = 0, same = 1;
    double worst_free = 0, ab = 0, ac = 0;
    long free_steps = 0;
    *t_same = 0;
    for (int s = 1; s <= 3 * 64; s++) {
        long k = spp * s / 64 - spp * (s - 1) / 64;
        CHECK(vb_dem_step(a, k, &err) == VB_OK);
        CHECK(vb_dem_step(b, k, &err) == VB_OK);
        CHECK(vb_dem_step(c, k, &err) == VB_OK);
        vb_dem_counts ca, cb;
        vb_dem_get_counts(a, &ca);
        vb_dem_get_counts(b, &cb);
        ab = state_diff(a, b, ga, gb);
        ac = state_diff_shift(a, c, ga, gb, shift);
        events = ca.collisions_gg + ca.impacts_floor + ca.impacts_ceil > 0;
        if (!events) {
            if (ab > worst_free) worst_free = ab;
            free_steps = vb_dem_steps(a);
        }
        if (same && ab < TOL_SAME_EVENTS) {
            CHECK(ca.collisions_gg == cb.collisions_gg);
            CHECK(ca.impacts_floor == cb.impacts_floor);
            CHECK(ca.impacts_ceil == cb.impacts_ceil);
            CHECK(ca.rebuilds == cb.rebuilds);
            CHECK(ca.contacts_gg == cb.contacts_gg);
            *t_same = vb_dem_time(a);
        } else {
            same = 0;
        }
    }
    CHECK(worst_free <= TOL_FREE_PER_STEP * (double)free_steps);
    /* with grain impacts the stepped engine is itself not reproducible to round-off over three
     * periods: the translated run has departed as far (N = 20: 5e-3, N = 1000: 0.8 measured) */
    if (N >= 20) CHECK(ac > TOL_SAME_EVENTS);
    vb_dem_counts cb;
    vb_dem_get_counts(b, &cb);
    printf("N = %ld phi = %g contact %d: free flights to step %ld agree to %.2g; events on the same steps up to t = %.3f periods; at t = 3: "
           "skip - stepped %.2g, translated stepped - stepped %.2g; %.0f steps per grain per period "
           "(stepped: %ld)\n",
           N, phi, contact, free_steps, worst_free, *t_same, ab, ac, (double)cb.grain_steps / (double)N / 3.0, spp);
    free(ga);
    free(gb);
    vb_dem_destroy(a);
    vb_dem_destroy(b);
    vb_dem_destroy(c);
}

static void test_same_contacts_n2(void) {
    double t;
    compare_run(2, 0.05, VB_DEM_CONTACT_VIBRO, &t);
    CHECK(t >= 1.0); /* free flights and several plate impacts */
}

static void test_same_contacts_n20(void) {
    double t;
    compare_run(20, 0.3, VB_DEM_CONTACT_VIBRO, &t);
    CHECK(t >= 0.25);
    compare_run(20, 0.3, VB_DEM_CONTACT_LAMMPS, &t);
    CHECK(t >= 0.25);
}

static void test_same_contacts_n1000(void) {
    double t;
    compare_run(1000, 0.3, VB_DEM_CONTACT_VIBRO, &t);
    CHECK(t >= 0.1); /* hundreds of grain and plate impacts */
}

/* Snapshot and resume with skipping: the cell restored (1 and 2 threads) runs on to the same
 * state, scheduler included, hash for hash; sampling T, frames and grains on the way (as the
 * observables do) changes nothing and steps no free grain. */
static void test_skip_snapshot_resume(void) {
    vb_dem_params p = scene(400, 0.3, VB_DEM_CONTACT_VIBRO);
    p.skip = 1;
    vb_err err;
    vb_dem *a = vb_dem_create(&p, &err);
    CHECK(a != NULL);
    if (!a) return;
    long spp = vb_dem_steps_per_period(a);
    CHECK(vb_dem_step(a, spp * 7 / 10, &err) == VB_OK);
    vb_bytes snap = {0};
    CHECK(vb_dem_snapshot(a, &snap, &err) == VB_OK);
    CHECK(vb_dem_step(a, spp / 2, &err) == VB_OK);
    uint64_t h_end = vb_dem_hash(a);
    vb_dem_counts ca;
    vb_dem_get_counts(a, &ca);
    CHECK(ca.flights > 400);
    vb_dem_destroy(a);
    vb_frame *f = vb_frame_create(400);
    vb_dem_grain *g = malloc(400 * sizeof *g);
    for (int threads = 1; threads <= 2; threads++) {
        vb_bytes view = vb_bytes_view(snap.p, snap.n);
        vb_dem *b = vb_dem_restore(&view, threads, &err);
        CHECK(b != NULL);
        if (!b) continue;
        long left = spp / 2;
        if (threads == 2) {
            /* observed every 97 steps */
            while (left > 0) {
                long k = left < 97 ? left : 97;
                CHECK(vb_dem_step(b, k, &err) == VB_OK);
                left -= k;
                CHECK(isfinite(vb_dem_temperature(b)));
                CHECK(vb_dem_fill_frame(b, f) == 0);
                CHECK(vb_dem_get_grains(b, g) == 0);
            }
        } else {
            CHECK(vb_dem_step(b, left, &err) == VB_OK);
        }
        CHECK(vb_dem_hash(b) == h_end);
        vb_dem_counts cb;
        vb_dem_get_counts(b, &cb);
        CHECK(cb.grain_steps == ca.grain_steps);
        CHECK(cb.flights == ca.flights);
        CHECK(cb.collisions_gg == ca.collisions_gg);
        vb_dem_destroy(b);
    }
    vb_frame_destroy(f);
    free(g);
    vb_bytes cut = vb_bytes_view(snap.p, snap.n - 1);
    CHECK(vb_dem_restore(&cut, 1, &err) == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    vb_bytes_free(&snap);
}

/* The same state for 1 and 2 threads (skipping runs on the calling thread). */
static void test_skip_threads(void) {
    uint64_t h[2];
    for (int t = 1; t <= 2; t++) {
        vb_dem_params p = scene(1000, 0.5, VB_DEM_CONTACT_VIBRO);
        p.skip = 1;
        p.threads = t;
        vb_err err;
        vb_dem *w = vb_dem_create(&p, &err);
        CHECK(w != NULL);
        if (!w) return;
        CHECK(vb_dem_step(w, vb_dem_steps_per_period(w) / 4, &err) == VB_OK);
        h[t - 1] = vb_dem_hash(w);
        vb_dem_destroy(w);
    }
    CHECK(h[0] == h[1]);
}

/* What skipping saves: in a dilute cell (phi = 0.1) a grain is stepped a few tens of steps per
 * period of 45 008 (plate and grain contacts of 30-34 steps, one or two a period); T after one
 * period agrees with the stepped run's (the runs differ by amplified round-off only, far below
 * T's own fluctuations at N = 1000). */
static void test_skip_saves_steps(void) {
    vb_dem_params p = scene(1000, 0.1, VB_DEM_CONTACT_VIBRO);
    vb_err err;
    vb_dem *a = vb_dem_create(&p, &err);
    p.skip = 1;
    vb_dem *b = vb_dem_create(&p, &err);
    CHECK(a && b);
    if (!a || !b) return;
    long spp = vb_dem_steps_per_period(a);
    CHECK(vb_dem_step(a, spp, &err) == VB_OK);
    CHECK(vb_dem_step(b, spp, &err) == VB_OK);
    vb_dem_counts cb;
    vb_dem_get_counts(b, &cb);
    CHECK(cb.grain_steps > 0);
    CHECK((double)cb.grain_steps < 0.01 * (double)spp * 1000.0);
    CHECK_REL(vb_dem_temperature(b), vb_dem_temperature(a), 0.02);
    vb_dem_destroy(a);
    vb_dem_destroy(b);
}

static void test_skip_validation(void) {
    vb_dem_params p = vb_dem_params_default();
    p.skip = 2;
    vb_err err;
    CHECK(vb_dem_params_validate(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "dem.skip = 2");
    CHECK(vb_dem_create(&p, &err) == NULL);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"same_contacts_n2", test_same_contacts_n2},
        {"same_contacts_n20", test_same_contacts_n20},
        {"same_contacts_n1000", test_same_contacts_n1000},
        {"skip_snapshot_resume", test_skip_snapshot_resume},
        {"skip_threads", test_skip_threads},
        {"skip_saves_steps", test_skip_saves_steps},
        {"skip_validation", test_skip_validation},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
