/* Unit tests of free-flight skipping (dem.skip, src/engine/dem/dem_freeflight.c) against the
 * stepped engine: the same trajectory bit for bit (contacts on the same steps, flights by the
 * same expression), snapshots and resume bit for bit, observables that do not step the free
 * grains, the same state for 1 and 2 threads (which share the neighbour-list builds), and the
 * steps it saves. */
#include "check.h"
#include "vibro/dem.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* Largest difference between two runs' grains (positions, velocities, spins). */
static double state_diff(vb_dem *a, vb_dem *b, vb_dem_grain *ga, vb_dem_grain *gb) {
    size_t n = vb_dem_n(a);
    CHECK(vb_dem_get_grains(a, ga) == 0);
    CHECK(vb_dem_get_grains(b, gb) == 0);
    double e = 0;
    for (size_t i = 0; i < n; i++) {
        const double *pa = &ga[i].x, *pb = &gb[i].x;
        for (int c = 0; c < 9; c++) {
            double d = fabs(pa[c] - pb[c]);
            if (!(d <= e)) e = d; /* NaN propagates */
        }
    }
    return e;
}

/* One cell run three periods with and without skipping (the skipping run on 1 thread and on 2,
 * which step the two halves of the cell side by side while they cannot meet), compared every
 * 1/64 period (the skipping runs are stopped there, as observables stop a run, and read through get_grains, which
 * evaluates the free grains on their flights): every grain's position, velocity and spin, the
 * collision, plate-impact and neighbour-list counters and the contacts are the same, bit for
 * bit. Both engines evaluate a flight by one expression (dem_flight) and skipping starts every
 * contact on the stepped engine's step, so nothing is left to round-off; any contact begun a
 * step late would show as a difference of v dt ~ 2e-5 sigma at once, and the cell's chaos
 * amplifies any difference by orders of magnitude per period (measured: a stepped run
 * translated by 1e-3 sigma, which rounds every x sum differently, departs by 5e-3 at N = 20 and
 * 0.8 at N = 1000 in three periods). */
static void compare_run(long N, double phi, int contact) {
    vb_dem_params p = scene(N, phi, contact);
    vb_err err;
    vb_dem *a = vb_dem_create(&p, &err);
    p.skip = 1;
    vb_dem *b = vb_dem_create(&p, &err);
    p.threads = 2;
    vb_dem *c = vb_dem_create(&p, &err);
    CHECK(a && b && c);
    if (!a || !b || !c) return;
    CHECK(vb_dem_threads(c) == 2);
    vb_dem_grain *ga = malloc((size_t)N * sizeof *ga), *gb = malloc((size_t)N * sizeof *gb);
    long spp = vb_dem_steps_per_period(a);
    double worst = 0, worst2 = 0;
    vb_dem_counts ca, cb, cc;
    for (int s = 1; s <= 3 * 64; s++) {
        long k = spp * s / 64 - spp * (s - 1) / 64;
        CHECK(vb_dem_step(a, k, &err) == VB_OK);
        CHECK(vb_dem_step(b, k, &err) == VB_OK);
        CHECK(vb_dem_step(c, k, &err) == VB_OK);
        if (s == 64) {
            /* a grain changed from outside (vb_dem_set_grain) in both runs */
            vb_dem_grain g;
            CHECK(vb_dem_get_grain(a, 1, &g) == 0);
            g.vx += 0.25;
            CHECK(vb_dem_set_grain(a, 1, &g, &err) == VB_OK);
            CHECK(vb_dem_set_grain(b, 1, &g, &err) == VB_OK);
            CHECK(vb_dem_set_grain(c, 1, &g, &err) == VB_OK);
        }
        vb_dem_get_counts(a, &ca);
        vb_dem_get_counts(b, &cb);
        vb_dem_get_counts(c, &cc);
        double d = state_diff(a, b, ga, gb);
        if (!(d <= worst)) worst = d;
        d = state_diff(a, c, ga, gb);
        if (!(d <= worst2)) worst2 = d;
        CHECK(vb_dem_hash(b) == vb_dem_hash(c));
        CHECK(cb.grain_steps == cc.grain_steps && cb.flights == cc.flights);
        CHECK(ca.collisions_gg == cc.collisions_gg && ca.rebuilds == cc.rebuilds);
        CHECK(ca.collisions_gg == cb.collisions_gg);
        CHECK(ca.impacts_floor == cb.impacts_floor);
        CHECK(ca.impacts_ceil == cb.impacts_ceil);
        CHECK(ca.rebuilds == cb.rebuilds);
        CHECK(ca.contacts_gg == cb.contacts_gg);
        CHECK(ca.contacts_floor == cb.contacts_floor);
    }
    CHECK(worst == 0);
    CHECK(worst2 == 0);
    if (N >= 1000) CHECK(cc.split_steps > spp); /* the halves did step apart */
    CHECK(vb_dem_temperature(a) == vb_dem_temperature(b));
    CHECK(vb_dem_total_energy(a) == vb_dem_total_energy(b));
    CHECK(ca.impacts_floor > 0); /* plate impacts */
    if (N > 2) CHECK(ca.collisions_gg > N / 2); /* and grain impacts */
    printf("N = %ld phi = %g contact %d: identical over 3 periods (%ld grain collisions, %ld + %ld plate "
           "impacts); %.0f steps per grain per period of %ld, %.2f flights; on 2 threads %ld of %ld steps split, "
           "%ld chunks redone\n",
           N, phi, contact, ca.collisions_gg, ca.impacts_floor, ca.impacts_ceil,
           (double)cb.grain_steps / (double)N / 3.0, spp, (double)cb.flights / (double)N / 3.0, cc.split_steps,
           3 * spp, cc.redos);
    free(ga);
    free(gb);
    vb_dem_destroy(a);
    vb_dem_destroy(b);
    vb_dem_destroy(c);
}

/* N = 2: free flights and plate impacts only (the box is 5.6 sigma wide). */
static void test_same_contacts_n2(void) { compare_run(2, 0.05, VB_DEM_CONTACT_VIBRO); }

static void test_same_contacts_n20(void) {
    compare_run(20, 0.3, VB_DEM_CONTACT_VIBRO);
    compare_run(20, 0.3, VB_DEM_CONTACT_LAMMPS);
}

/* phi = 0.5 as well: there the 2-thread run's intervals often end early at a border grain's wake
 * (measured: 6 in 3 periods, and the chunk redone when the other half had already passed it). */
static void test_same_contacts_n1000(void) {
    compare_run(1000, 0.3, VB_DEM_CONTACT_VIBRO);
    compare_run(1000, 0.5, VB_DEM_CONTACT_VIBRO);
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

/* The same state for 1, 2 and 3 threads: with a team the two halves of the cell step side by
 * side while no border grain is active, and the team shares the neighbour-list builds
 * (dem_freeflight.c). N = 2000 at a small skin (0.03 sigma), so that one period has dozens of
 * builds, re-sorts among them (every 16th build renumbers the grains); compared every 1/16
 * period: the 2- and 3-thread skipping runs' hashes (grains, contacts and the scheduler's
 * arrays) equal the 1-thread one's, and the 2-thread run's grains equal the stepped engine's,
 * bit for bit; the 2-thread run did split (most of its steps). */
static void test_skip_threads(void) {
    const long N = 2000;
    vb_dem *w[4];
    vb_err err;
    for (int r = 0; r < 4; r++) {
        vb_dem_params p = scene(N, 0.3, VB_DEM_CONTACT_VIBRO);
        p.skin = 0.03;
        p.skip = r != 2; /* 0: skipping, 1 thread; 1: skipping, 2 threads; 2: stepped; 3: skipping, 3 threads */
        p.threads = r == 1 ? 2 : r == 3 ? 3 : 1;
        w[r] = vb_dem_create(&p, &err);
        CHECK(w[r] != NULL);
        if (!w[r]) return;
    }
    vb_dem_info info;
    vb_dem_get_info(w[1], &info);
    CHECK(info.skip == 1);
    CHECK(vb_dem_threads(w[1]) == 2);
    CHECK(vb_dem_threads(w[3]) == 3);
    vb_dem_grain *ga = malloc((size_t)N * sizeof *ga), *gb = malloc((size_t)N * sizeof *gb);
    long spp = vb_dem_steps_per_period(w[0]);
    double worst = 0;
    for (int s = 1; s <= 16; s++) {
        long k = spp * s / 16 - spp * (s - 1) / 16;
        for (int r = 0; r < 4; r++) CHECK(vb_dem_step(w[r], k, &err) == VB_OK);
        CHECK(vb_dem_hash(w[0]) == vb_dem_hash(w[1]));
        CHECK(vb_dem_hash(w[0]) == vb_dem_hash(w[3]));
        double d = state_diff(w[1], w[2], ga, gb);
        if (!(d <= worst)) worst = d;
    }
    CHECK(worst == 0);
    vb_dem_counts c[3];
    for (int r = 0; r < 3; r++) vb_dem_get_counts(w[r], &c[r]);
    CHECK(c[1].rebuilds == c[2].rebuilds && c[0].rebuilds == c[2].rebuilds);
    CHECK(c[1].rebuilds > 2 * 16); /* builds with and without a re-sort */
    CHECK(c[1].grain_steps == c[0].grain_steps && c[1].flights == c[0].flights);
    CHECK(c[0].split_steps == 0 && c[1].split_steps > spp / 2);
    CHECK(c[1].collisions_gg == c[2].collisions_gg && c[1].collisions_gg > N / 2);
    printf("N = %ld, skin 0.03: 1, 2 and 3 threads identical over 1 period, %ld list builds, %ld grain collisions, "
           "%ld of %ld steps split, %ld chunks redone\n",
           N, c[1].rebuilds, c[1].collisions_gg, c[1].split_steps, spp, c[1].redos);
    free(ga);
    free(gb);
    for (int r = 0; r < 4; r++) vb_dem_destroy(w[r]);
}

/* What skipping saves: in a dilute cell (phi = 0.1) a grain is stepped a few tens of steps per
 * period of 45 008 (plate and grain contacts of 30-34 steps, one or two a period), with T equal
 * to the stepped run's. */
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
    CHECK(vb_dem_temperature(b) == vb_dem_temperature(a));
    vb_dem_destroy(a);
    vb_dem_destroy(b);
}

/* dem.skip is refused outside {0, 1}, and used only where a period has enough steps for it to
 * pay (VB_DEM_SKIP_MIN_STEPS: the default steel's 45 008, not the soft E = 1e8 Pa's ~1950). */
static void test_skip_validation(void) {
    vb_dem_params q = vb_dem_params_default();
    q.N = 200;
    q.skip = 1;
    vb_err e2;
    vb_dem_info info;
    vb_dem *w = vb_dem_create(&q, &e2);
    CHECK(w != NULL);
    if (w) {
        vb_dem_get_info(w, &info);
        CHECK(info.skip == 1 && info.steps_per_period >= VB_DEM_SKIP_MIN_STEPS);
        vb_dem_destroy(w);
    }
    q.E = 1e8;
    w = vb_dem_create(&q, &e2);
    CHECK(w != NULL);
    if (w) {
        vb_dem_get_info(w, &info);
        CHECK(info.skip == 0 && info.steps_per_period < VB_DEM_SKIP_MIN_STEPS);
        vb_dem_destroy(w);
    }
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
