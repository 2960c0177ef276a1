/* DEM engine: time stepping (the grain and pair phases of a step, the chunk loop the threads
 * run together, the rollback checkpoint and the step's error reports).
 * Integration: velocity Verlet for positions and spins in its leapfrog form (velocities kept at
 * half steps). Forces at t depend on the velocity at t; the leapfrog only has v(t - dt/2). The
 * tangential spring grows by the half-step slip times dt (midpoint rule, second order), and the
 * damping terms (normal and tangential) take the predicted full-step velocity
 *   v*(t) = v(t - dt/2) + a(t - dt) dt / 2,
 * which is v(t) + O(dt^2), so dissipative contacts converge at second order in dt (with the
 * half-step velocity itself, as LAMMPS fix nve/sphere uses, they are first order). On the first
 * step of a contact the damping factor d^(1/4) is replaced by its mean over the kick interval
 * from the interpolated onset (vb_dem_onset_mean): its steep rise otherwise makes the
 * restitution depend on where the first contact step falls (a spread ~ dt^(5/4)); likewise the
 * tangential spring of a fresh contact starts from the slip over the time since that onset, not
 * over a whole step (a first-order error of the stick regime otherwise).
 * Threads (dem_threads.c): each thread owns a fixed range of grains and the pairs whose first
 * grain is in it; every grain's sum of contact terms is taken in pair order (plate terms first),
 * the same for any thread count. Grains without contacts take the short path (gravity kick and
 * drift only), which is most of them in a dilute monolayer. */
#include "dem_contact.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* Full-step accelerations (gravity, plates, pairs in pair order) into a (6 n: ax ay az, then
 * angular accelerations). */
void dem_total_accel(const vb_dem *w, double *a) {
    size_t n = w->n;
    double *ax = a, *ay = a + n, *az = a + 2 * n, *tx = a + 3 * n, *ty = a + 4 * n, *tz = a + 5 * n;
    for (size_t i = 0; i < n; i++) {
        ax[i] = w->awx[i];
        ay[i] = w->awy[i];
        az[i] = w->awz[i] - w->g;
        tx[i] = w->rot ? w->twx[i] : 0;
        ty[i] = w->rot ? w->twy[i] : 0;
        tz[i] = w->rot ? w->twz[i] : 0;
    }
    const dem_pairs *P = &w->pairs;
    for (size_t k = 0; k < P->n; k++) {
        if (!P->c[k]) continue;
        int i = P->i[k], j = P->j[k];
        ax[i] += P->fx[k];
        ay[i] += P->fy[k];
        az[i] += P->fz[k];
        ax[j] -= P->fx[k];
        ay[j] -= P->fy[k];
        az[j] -= P->fz[k];
        tx[i] += P->tx[k];
        ty[i] += P->ty[k];
        tz[i] += P->tz[k];
        tx[j] += P->tx[k];
        ty[j] += P->ty[k];
        tz[j] += P->tz[k];
    }
}

/* ---------------------------------------------------------------- checkpoints */

/* Index of the first non-finite per-grain value (field-major block), or -1. */
static long first_nonfinite(const vb_dem *w) {
    for (size_t f = 0; f < G_NFIELDS; f++)
        for (size_t i = 0; i < w->n; i++)
            if (!isfinite(w->g_block[f * w->fs + i])) return (long)(f * w->n + i);
    return -1;
}

/* Save the state as the last good one: -1 when out of memory, -2 (nothing saved) when the
 * state is not finite. */
static int checkpoint_save(vb_dem *w) {
    dem_checkpoint *c = &w->ck;
    if (first_nonfinite(w) >= 0) return -2;
    if (!c->g) {
        c->g = malloc((size_t)G_NFIELDS * w->fs * sizeof(double));
        c->wall = malloc(w->n);
        c->touch = malloc(w->n);
        c->id = malloc(w->n * sizeof(int));
        if (!c->g || !c->wall || !c->touch || !c->id) return -1;
    }
    memcpy(c->id, w->id, w->n * sizeof(int));
    memcpy(c->g, w->g_block, (size_t)G_NFIELDS * w->fs * sizeof(double));
    memcpy(c->wall, w->wall, w->n);
    memcpy(c->touch, w->touch, w->n);
    if (dem_pairs_copy(&c->pairs, &w->pairs) != 0) return -1;
    c->step = w->step;
    c->ncoll = w->ncoll;
    c->nimp_floor = w->nimp_floor;
    c->nimp_ceil = w->nimp_ceil;
    if (w->ff.on) {
        size_t n = w->n;
        if (!c->ff_act) {
            c->ff_act = malloc(n);
            c->ff_wake = malloc(3 * n * sizeof(long));
            if (!c->ff_act || !c->ff_wake) return -1;
            c->ff_pwake = c->ff_wake + n;
            c->ff_mstep = c->ff_wake + 2 * n;
        }
        memcpy(c->ff_act, w->ff.act, n);
        memcpy(c->ff_wake, w->ff.wake, n * sizeof(long));
        memcpy(c->ff_pwake, w->ff.pwake, n * sizeof(long));
        memcpy(c->ff_mstep, w->ff.mstep, n * sizeof(long));
        c->ff_grain_steps = w->ff.grain_steps;
        c->ff_flights = w->ff.flights;
    }
    c->rebuilds = w->rebuilds;
    c->last_sort = w->rb.last_sort;
    c->valid = 1;
    return 0;
}

static int checkpoint_restore(vb_dem *w) {
    dem_checkpoint *c = &w->ck;
    if (!c->valid) return -1;
    memcpy(w->g_block, c->g, (size_t)G_NFIELDS * w->fs * sizeof(double));
    memcpy(w->wall, c->wall, w->n);
    memcpy(w->touch, c->touch, w->n);
    memcpy(w->id, c->id, w->n * sizeof(int));
    for (size_t q = 0; q < w->n; q++) w->slot[w->id[q]] = (int)q;
    if (dem_pairs_copy(&w->pairs, &c->pairs) != 0) return -1;
    w->step = c->step;
    w->ncoll = c->ncoll;
    w->nimp_floor = c->nimp_floor;
    w->nimp_ceil = c->nimp_ceil;
    if (w->ff.on) {
        size_t n = w->n;
        memcpy(w->ff.act, c->ff_act, n);
        memcpy(w->ff.wake, c->ff_wake, n * sizeof(long));
        memcpy(w->ff.pwake, c->ff_pwake, n * sizeof(long));
        memcpy(w->ff.mstep, c->ff_mstep, n * sizeof(long));
        w->ff.grain_steps = c->ff_grain_steps;
        w->ff.flights = c->ff_flights;
        w->ff.dirty = 1;
    }
    w->rebuilds = c->rebuilds;
    w->rb.last_sort = c->last_sort;
    return 0;
}

/* ---------------------------------------------------------------- stepping */

/* Per-thread buffers: active-contact list (capacity: the pair list's) and busy list (n). */
int dem_slots_reserve(vb_dem *w) {
    for (int t = 0; t < w->nthreads; t++) {
        dem_slot *ts = &w->slots[t];
        if (ts->act_cap < w->pairs.cap || !ts->act) {
            size_t cap = w->pairs.cap ? w->pairs.cap : 1;
            int *q = realloc(ts->act, cap * sizeof *q);
            if (!q) return -1;
            ts->act = q;
            q = realloc(ts->xact, cap * sizeof *q);
            if (!q) return -1;
            ts->xact = q;
            ts->act_cap = cap;
        }
        if (!ts->bl) {
            ts->bl = malloc(w->n * sizeof *ts->bl);
            if (!ts->bl) return -1;
        }
        if (!ts->pl) {
            ts->pl = malloc(w->n * sizeof *ts->pl);
            if (!ts->pl) return -1;
        }
    }
    return 0;
}

/* Forces at the current state (positions, velocities as stored) without moving: used at
 * creation and after vb_dem_set_grain. */
void dem_forces_in_place(vb_dem *w) {
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    dem_slot *ts = &w->slots[0];
    ts->bad = LONG_MAX;
    long ci = ts->nimp_floor, cc = ts->nimp_ceil, cg = ts->ncoll;
    size_t n = w->n;
    memset(w->awx, 0, (2 * w->fs + n) * sizeof(double)); /* awx, awy, awz are consecutive fields */
    memset(w->twx, 0, (2 * w->fs + n) * sizeof(double));
    /* the stored velocities are the full-step ones here: no prediction */
    memset(w->pvx, 0, (5 * w->fs + n) * sizeof(double)); /* pvx ... pwz are consecutive fields */
    double hgdt = w->hgdt;
    w->hgdt = 0;
    w->onset = 0; /* contacts of a prepared state are not fresh impacts */
    memset(w->busy, 0, n);
    ts->nbl = 0;
    for (size_t i = 0; i < n; i++) plate_grain(w, i, zb, vw, ts);
    for (size_t k = 0; k < w->pairs.n; k++) pair_force(w, k, ts);
    w->hgdt = hgdt;
    w->onset = 1;
    memset(w->busy, 0, n);
    ts->nbl = 0;
    /* contacts present in a prepared state are not counted as collisions */
    ts->nimp_floor = ci;
    ts->nimp_ceil = cc;
    ts->ncoll = cg;
}

/* Convert between stored half-step velocities and full-step ones: v_half = v_full - a dt/2. */
int dem_shift_velocities(vb_dem *w, double sign) {
    size_t n = w->n;
    double *a = malloc(6 * n * sizeof *a);
    if (!a) return -1;
    dem_total_accel(w, a);
    double h = 0.5 * w->dt * sign;
    for (size_t i = 0; i < n; i++) {
        w->vx[i] += h * a[i];
        w->vy[i] += h * a[n + i];
        w->vz[i] += h * a[2 * n + i];
        if (w->rot) {
            w->wx[i] += h * a[3 * n + i];
            w->wy[i] += h * a[4 * n + i];
            w->wz[i] += h * a[5 * n + i];
        }
    }
    free(a);
    /* back at half steps: every flight starts from here */
    if (sign < 0)
        for (size_t i = 0; i < n; i++) dem_rebase(w, i, w->step);
    return 0;
}

/* Runaway or non-finite velocity or spin of grain i (half-step values): its largest component
 * (sigma f; spins as the surface speed R w) when beyond w->vlim, else 0. */
double dem_runaway_speed(const vb_dem *w, size_t i) {
    const double c[6] = {w->vx[i], w->vy[i], w->vz[i], GRAIN_R * w->wx[i], GRAIN_R * w->wy[i], GRAIN_R * w->wz[i]};
    for (int k = 0; k < 6; k++)
        if (!(fabs(c[k]) < w->vlim)) return isnan(c[k]) ? NAN : fabs(c[k]);
    return 0;
}

/* Grain with a non-finite or escaped position (*kind = BAD_NAN, *val = z) or a runaway or
 * non-finite velocity (*kind = BAD_VEL, *val = the speed), or -1. */
static long find_escaped(const vb_dem *w, double zb, double zlim, int *kind, double *val) {
    for (size_t i = 0; i < w->n; i++) {
        if (!isfinite(w->x[i]) || !isfinite(w->y[i]) || !(fabs(w->z[i] - zb - 0.5 * w->h) < zlim)) {
            *kind = BAD_NAN;
            *val = w->z[i];
            return (long)i;
        }
        double v = dem_runaway_speed(w, i);
        if (v != 0) {
            *kind = BAD_VEL;
            *val = v;
            return (long)i;
        }
    }
    return -1;
}

/* Gravity kick and drift of n grains to step `step` (the arrays start at the first), from their
 * flight bases; near[i]: grain i touches a
 * plate (z below zlo or above zhi) or touched one at the last step (wall[i]); *moved: one moved beyond
 * sqrt(lim2) from its list position; *esc: one left the band |z - zmid| < zlim or has a velocity
 * component beyond vlim (or NaN, which fails every comparison: z alone would miss a horizontal
 * overflow, which the periodic wrap hides). A function of its own so that the restrict
 * parameters let the compiler vectorise the loop (block-scope restrict pointers do not: eight
 * arrays need more run-time alias checks than it makes). */
static void drift(double *restrict x, double *restrict y, double *restrict z, const double *restrict vx,
                  const double *restrict vy, double *restrict vz, const double *restrict xb, const double *restrict yb,
                  const double *restrict zb, const double *restrict vzb, const double *restrict sb,
                  const double *restrict x0, const double *restrict y0, const unsigned char *restrict wall,
                  unsigned char *restrict near, size_t n, double step, double gdt, double dt, double lim2, double zmid,
                  double zlim, double vlim, double zlo, double zhi, int *moved, int *esc) {
    int mv = 0, es = 0;
    for (size_t i = 0; i < n; i++) {
        /* the flight from the last kick (dem_flight): the same numbers as a skipped flight */
        double xn, yn, zn, v;
        dem_flight(xb[i], yb[i], zb[i], vzb[i], vx[i], vy[i], step - sb[i], dt, gdt, &xn, &yn, &zn, &v);
        vz[i] = v;
        x[i] = xn;
        y[i] = yn;
        z[i] = zn;
        double ddx = xn - x0[i], ddy = yn - y0[i];
        mv |= !(ddx * ddx + ddy * ddy <= lim2);
        near[i] = (zn < zlo) | (zn > zhi) | (wall[i] != 0);
        es |= !(fabs(zn - zmid) < zlim) | !(fabs(vx[i]) < vlim) | !(fabs(vy[i]) < vlim) | !(fabs(v) < vlim);
    }
    *moved = mv;
    *esc = es;
}

/* A spin component of n grains beyond wlim (or NaN). */
static int spin_runaway(const double *restrict wx, const double *restrict wy, const double *restrict wz, size_t n,
                        double wlim) {
    int es = 0;
    for (size_t i = 0; i < n; i++) es |= !(fabs(wx[i]) < wlim) | !(fabs(wy[i]) < wlim) | !(fabs(wz[i]) < wlim);
    return es;
}


/* One thread's share of the per-grain phase of a step: kicks with the contact accelerations
 * of the previous step (plates first, then pairs in pair order), gravity kick, drift, plate
 * forces at the new positions. Returns DEM_FLAG_* bits. */
static int grain_phase(vb_dem *w, dem_slot *ts, size_t g0, size_t g1, long stepn, double zb, double vw, double zlim) {
    const double dt = w->dt;
    const dem_pairs *P = &w->pairs;
    double *restrict awx = w->awx, *restrict awy = w->awy, *restrict awz = w->awz;
    double *restrict twx = w->twx, *restrict twy = w->twy, *restrict twz = w->twz;
    /* pair terms of the grains in [g0, g1) in pair order: the pairs are sorted by i (j > i) and
     * each thread's range holds the pairs whose i is in its grain range, so a grain of this
     * range appears as j in the crossing contacts of lower threads first, then as i or j in
     * this thread's own contacts; higher threads' pairs never touch it */
    for (int t = 0, tid = (int)(ts - w->slots); t < tid; t++) {
        const dem_slot *os = &w->slots[t];
        for (size_t q = 0; q < os->nxact; q++) {
            int k = os->xact[q];
            size_t j = (size_t)P->j[k];
            if (j >= g0 && j < g1) dem_pair_term(w, P, k, j, -1, ts);
        }
    }
    for (size_t q = 0; q < ts->nact; q++) {
        int k = ts->act[q];
        size_t j = (size_t)P->j[k];
        dem_pair_term(w, P, k, (size_t)P->i[k], 1, ts);
        if (j < g1) dem_pair_term(w, P, k, j, -1, ts);
    }
    /* contact kicks (sparse), keeping half of each as the velocity prediction of the damping
     * terms, then clear the contact accelerations; the kicked grains' list becomes the list of
     * nonzero predictions. Spins change only here, so only kicked spins are checked for a
     * runaway, except on the first step of a chunk, which checks them all (vb_dem_set_grain may
     * have set any). */
    int spin_bad = 0;
    {
        double *restrict vx = w->vx, *restrict vy = w->vy, *restrict vz = w->vz;
        double *restrict wx = w->wx, *restrict wy = w->wy, *restrict wz = w->wz;
        double *restrict pvx = w->pvx, *restrict pvy = w->pvy, *restrict pvz = w->pvz;
        double *restrict pwx = w->pwx, *restrict pwy = w->pwy, *restrict pwz = w->pwz;
        int rot = w->rot;
        const double wlim = w->vlim / GRAIN_R;
        const double hk = w->lmp ? 0.0 : 0.5; /* LAMMPS mode: forces see the half-step velocity */
        for (size_t q = 0; q < ts->npl; q++) {
            size_t i = (size_t)ts->pl[q];
            pvx[i] = pvy[i] = pvz[i] = 0;
            pwx[i] = pwy[i] = pwz[i] = 0;
        }
        for (size_t q = 0; q < ts->nbl; q++) {
            size_t i = (size_t)ts->bl[q];
            double kx = awx[i] * dt, ky = awy[i] * dt, kz = awz[i] * dt;
            vx[i] += kx;
            vy[i] += ky;
            vz[i] += kz;
            pvx[i] = hk * kx;
            pvy[i] = hk * ky;
            pvz[i] = hk * kz;
            awx[i] = awy[i] = awz[i] = 0;
            if (rot) {
                double qx = twx[i] * dt, qy = twy[i] * dt, qz = twz[i] * dt;
                wx[i] += qx;
                wy[i] += qy;
                wz[i] += qz;
                pwx[i] = hk * qx;
                pwy[i] = hk * qy;
                pwz[i] = hk * qz;
                twx[i] = twy[i] = twz[i] = 0;
                spin_bad |= !(fabs(wx[i]) < wlim) | !(fabs(wy[i]) < wlim) | !(fabs(wz[i]) < wlim);
            }
            w->busy[i] = 0;
            /* a new flight from the kicked state (dem_rebase, through the restrict pointers) */
            w->xb[i] = w->x[i];
            w->yb[i] = w->y[i];
            w->zb[i] = w->z[i];
            w->vzb[i] = vz[i];
            w->sb[i] = (double)(stepn - 1);
        }
        int *tmp = ts->pl;
        ts->pl = ts->bl;
        ts->npl = ts->nbl;
        ts->bl = tmp;
        ts->nbl = 0;
    }
    /* gravity kick and drift; flags: moved beyond skin/2, escaped or NaN */
    int moved = 0, esc = 0;
    {
        const double gdt = w->g * dt, lim2 = 0.25 * w->p.skin * w->p.skin, zmid = zb + 0.5 * w->h;
        const double zlo = zb + GRAIN_R, zhi = zb + w->h - GRAIN_R;
        drift(w->x + g0, w->y + g0, w->z + g0, w->vx + g0, w->vy + g0, w->vz + g0, w->xb + g0, w->yb + g0, w->zb + g0,
              w->vzb + g0, w->sb + g0, w->x0 + g0, w->y0 + g0, w->wall + g0, w->near + g0, g1 - g0, (double)stepn, gdt,
              dt, lim2, zmid, zlim, w->vlim, zlo, zhi, &moved, &esc);
        if (w->rot && ts->spin_all) {
            spin_bad |= spin_runaway(w->wx + g0, w->wy + g0, w->wz + g0, g1 - g0, w->vlim / GRAIN_R);
            ts->spin_all = 0;
        }
        esc |= spin_bad;
    }
    /* plate forces where a grain touches a plate or just left one: a few grains in a hundred,
     * found eight flags at a time (whole words inside the range only: the flags beyond it are
     * the next thread's, written meanwhile) */
    {
        const unsigned char *near = w->near;
        size_t i = g0;
        for (; i < g1 && (i & 7); i++)
            if (near[i]) plate_grain(w, i, zb, vw, ts);
        for (; i + 8 <= g1; i += 8) {
            uint64_t m;
            memcpy(&m, near + i, 8);
            if (!m) continue;
            for (size_t q = i; q < i + 8; q++)
                if (near[q]) plate_grain(w, q, zb, vw, ts);
        }
        for (; i < g1; i++)
            if (near[i]) plate_grain(w, i, zb, vw, ts);
    }
    return (moved ? DEM_FLAG_MOVED : 0) | (esc || ts->bad != LONG_MAX ? DEM_FLAG_ERR : 0);
}

/* Prepare the per-thread lists at the start of a chunk: active contacts of the thread's pair
 * range, busy grains (in plate contact) of its grain range. */
/* ov[k] = pair k (of n, the arrays start at the first) overlaps: the test that opens
 * pair_force, vectorised (gathers) in a function of its own for the restrict parameters. */
static void pairs_overlap(const int *restrict pi, const int *restrict pj, const double *restrict x,
                          const double *restrict y, const double *restrict z, const double *restrict sx,
                          const double *restrict sy, size_t n, unsigned char *restrict ov) {
    for (size_t k = 0; k < n; k++) {
        int i = pi[k], j = pj[k];
        double dx = x[i] - x[j] + sx[k], dy = y[i] - y[j] + sy[k], dz = z[i] - z[j];
        ov[k] = dx * dx + dy * dy + dz * dz < 1.0;
    }
}

/* One thread's pair phase: pair_force for its pairs that overlap or were in contact (the others
 * have no force and nothing to clear), found eight at a time; the contacts go to the thread's
 * active list, those reaching beyond its grain range [.., g1) also to its crossing list. */
static void pair_phase(vb_dem *w, dem_slot *ts, size_t g1) {
    dem_pairs *P = &w->pairs;
    const size_t k0 = ts->k0, k1 = ts->k1;
    ts->nact = ts->nxact = 0;
    if (k1 <= k0) return;
    pairs_overlap(P->i + k0, P->j + k0, w->x, w->y, w->z, P->sx + k0, P->sy + k0, k1 - k0, P->overlap + k0);
    const unsigned char *ov = P->overlap, *c = P->c;
    for (size_t k = k0; k < k1;) {
        if (!(k & 7) && k + 8 <= k1) {
            uint64_t a, b;
            memcpy(&a, ov + k, 8);
            memcpy(&b, c + k, 8);
            if (!(a | b)) {
                k += 8;
                continue;
            }
        }
        size_t e = (k | 7) + 1 < k1 ? (k | 7) + 1 : k1; /* to the end of this group of eight */
        for (; k < e; k++)
            if ((ov[k] | c[k]) && pair_force(w, k, ts)) {
                ts->act[ts->nact++] = (int)k;
                if ((size_t)P->j[k] >= g1) ts->xact[ts->nxact++] = (int)k;
            }
    }
}

/* Pair range of thread tid: the pairs whose i lies in its grain range (the list is sorted by i). */
static void pair_range(vb_dem *w, int tid, int nt) {
    dem_slot *ts = &w->slots[tid];
    const size_t n = w->n, np = w->pairs.n;
    size_t b[2];
    for (int e = 0; e < 2; e++) {
        size_t g = n * (size_t)(tid + e) / (size_t)nt, lo = 0, hi = np; /* first pair with i >= g */
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if ((size_t)w->pairs.i[mid] < g) lo = mid + 1;
            else hi = mid;
        }
        b[e] = lo;
    }
    ts->k0 = b[0];
    ts->k1 = b[1];
}

void dem_chunk_lists(vb_dem *w, int tid, int nt) {
    dem_slot *ts = &w->slots[tid];
    size_t n = w->n, g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
    pair_range(w, tid, nt);
    ts->nact = ts->nxact = 0;
    for (size_t k = ts->k0; k < ts->k1; k++)
        if (w->pairs.c[k]) {
            ts->act[ts->nact++] = (int)k;
            if ((size_t)w->pairs.j[k] >= g1) ts->xact[ts->nxact++] = (int)k;
        }
    ts->nbl = 0;
    ts->npl = 0;
    ts->spin_all = 1;
    for (size_t i = g0; i < g1; i++) {
        w->busy[i] = 0;
        if (w->wall[i]) mark_busy(w, i, ts);
        if (w->pvx[i] != 0 || w->pvy[i] != 0 || w->pvz[i] != 0 || w->pwx[i] != 0 || w->pwy[i] != 0 || w->pwz[i] != 0)
            ts->pl[ts->npl++] = (int)i;
    }
}

/* The step loop of one chunk, run by thread tid of the team (all w->nthreads threads run it
 * together; the job's inputs and outputs are in w->job). Two barriers per step (positions
 * complete before the pair forces; pair forces complete before the kicks) and one at the end
 * (the job is done when every thread is past it). Every flag read after a barrier is written by
 * its owner only after the next barrier, so all threads take the same branch. */
void dem_team_body(vb_dem *w, int tid) {
    dem_job *J = &w->job;
    dem_barrier *bar = w->nthreads > 1 ? &w->pool.bar : NULL;
    const int nt = w->nthreads;
    const size_t n = w->n;
    const double zlim = J->zlim;
    dem_slot *ts = &w->slots[tid];
    size_t g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
    dem_chunk_lists(w, tid, nt);
    team_barrier(bar);
    const long nsteps = J->nsteps, step0 = w->step;
    long s = 0;
    for (; s < nsteps; s++) {
        long stepn = step0 + s + 1;
        double zb, vw;
        plate_at(w, stepn, &zb, &vw);
        ts->flag = grain_phase(w, ts, g0, g1, stepn, zb, vw, zlim);
        team_barrier(bar);
        int any = 0;
        for (int t = 0; t < nt; t++) any |= w->slots[t].flag;
        if (any & DEM_FLAG_ERR) {
            if (tid == 0) {
                int kind = BAD_NONE;
                double val = 0;
                long bad = find_escaped(w, zb, zlim, &kind, &val);
                if (bad >= 0) {
                    J->fail = 1;
                    J->fail_kind = kind;
                    J->fail_idx = bad;
                    J->fail_step = stepn;
                    J->fail_val = val;
                }
            }
            break; /* plate overlaps are resolved after the chunk */
        }
        if (any & DEM_FLAG_MOVED) {
            int rc = dem_rebuild_team(w, tid, nt, bar, stepn);
            if (tid == 0 && (rc != 0 || dem_slots_reserve(w) != 0)) {
                J->fail = 1;
                J->rebuild_fail = 1;
            }
            team_barrier_serial(bar); /* thread 0 joined the pair list alone */
            if (J->rebuild_fail) break;
            if (w->rb.sort) dem_chunk_lists(w, tid, nt); /* the grains were renumbered: the lists again */
            else pair_range(w, tid, nt);
        }
        pair_phase(w, ts, g1);
        ts->pflag = ts->bad != LONG_MAX;
        team_barrier(bar);
        int perr = 0;
        for (int t = 0; t < nt; t++) perr |= w->slots[t].pflag;
        if (perr) break;
    }
    if (tid == 0) J->done = s; /* steps completed without error */
    team_barrier(bar);
}

/* run_chunk_team: the chunk was undone (the state is the checkpoint's again); run on from there. */
#define DEM_REDO 1000

/* Run nsteps steps with the team of w->nthreads threads (the pool's workers and the calling
 * thread). Returns VB_OK, VB_ERR_RUNTIME (err filled) or DEM_REDO. */
static int run_chunk_team(vb_dem *w, long nsteps, vb_err *err) {
    int nt = w->nthreads;
    if (dem_slots_reserve(w) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    for (int t = 0; t < nt; t++) w->slots[t].bad = LONG_MAX;
    dem_job *J = &w->job;
    memset(J, 0, sizeof *J);
    J->nsteps = nsteps;
    J->zlim = 0.5 * w->h + 0.5; /* centre beyond a plate's surface plus a radius: escaped */
    J->fail_kind = BAD_NONE;
    if (w->ff.on) {
        /* free-flight skipping: the calling thread steps; the workers join its neighbour-list
         * builds (dem_ff_helper) */
        if (nt > 1) dem_pool_wake(w);
        dem_ff_body(w);
        if (J->redo) {
            /* the halves met (dem_freeflight.c): back to the checkpoint, to step on whole */
            for (int t = 0; t < w->nslots; t++) w->slots[t].ncoll = w->slots[t].nimp_floor = w->slots[t].nimp_ceil = 0;
            if (checkpoint_restore(w) != 0)
                return vb_err_set(err, VB_ERR_RUNTIME, "DEM: no checkpoint to redo a chunk from");
            return DEM_REDO;
        }
    } else {
        if (nt > 1) dem_pool_wake(w); /* publish the job and wake the workers */
        dem_team_body(w, 0);
        w->ff.grain_steps += (long)w->n * J->done;
    }
    int fail = J->fail, fail_kind = J->fail_kind, rebuild_fail = J->rebuild_fail;
    long fail_step = J->fail_step, fail_idx = J->fail_idx, done = J->done;
    double fail_val = J->fail_val;
    if (!fail) {
        /* a plate or pair error: plates first, then the lowest index */
        long best = LONG_MAX;
        int kind = BAD_NONE;
        double val = 0;
        for (int t = 0; t < nt; t++) {
            dem_slot *ts = &w->slots[t];
            if (ts->bad == LONG_MAX) continue;
            int plate = ts->bad_kind != BAD_PAIR && ts->bad_kind != BAD_FAST_PAIR;
            int best_plate = kind != BAD_PAIR && kind != BAD_FAST_PAIR && kind != BAD_NONE;
            if (kind == BAD_NONE || (plate && !best_plate) || (plate == best_plate && ts->bad < best)) {
                best = ts->bad;
                kind = ts->bad_kind;
                val = ts->bad_val;
            }
        }
        if (kind != BAD_NONE) {
            fail = 1;
            fail_kind = kind;
            fail_idx = best;
            fail_val = val;
            fail_step = w->step + done + 1;
        }
    }
    for (int t = 0; t < nt; t++) {
        w->ncoll += w->slots[t].ncoll;
        w->nimp_floor += w->slots[t].nimp_floor;
        w->nimp_ceil += w->slots[t].nimp_ceil;
        w->slots[t].ncoll = w->slots[t].nimp_floor = w->slots[t].nimp_ceil = 0;
    }
    if (!fail) {
        w->step += nsteps;
        return VB_OK;
    }
    double t = (double)fail_step / (double)w->spp;
    /* messages name the caller's grain indices, taken before the checkpoint's order returns */
    int pair_fail = fail_kind == BAD_PAIR || fail_kind == BAD_FAST_PAIR;
    int gi = -1, gj = -1;
    if (pair_fail && fail_idx >= 0 && (size_t)fail_idx < w->pairs.n) {
        gi = w->id[w->pairs.i[fail_idx]];
        gj = w->id[w->pairs.j[fail_idx]];
    } else if (!pair_fail && fail_idx >= 0 && (size_t)fail_idx < w->n) {
        fail_idx = w->id[fail_idx];
    }
    if (rebuild_fail) {
        checkpoint_restore(w);
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory while rebuilding the neighbour list");
    }
    if (fail_kind == BAD_FAST_PAIR || fail_kind == BAD_FAST_FLOOR || fail_kind == BAD_FAST_CEIL) {
        int pair = fail_kind == BAD_FAST_PAIR;
        char who[96];
        if (pair)
            snprintf(who, sizeof who, "grains %d and %d meet", gi, gj);
        else
            snprintf(who, sizeof who, "grain %ld hits the %s plate", fail_idx,
                     fail_kind == BAD_FAST_FLOOR ? "bottom" : "top");
        double nref = pair ? w->nref_gg : w->nref_gw, vmax = pair ? w->vmax_gg : w->vmax_gw;
        double nsteps_c = nref * pow(w->v_ref / fail_val, 0.2);
        char rel[64] = "";
        if (w->info.v_tc > 0) snprintf(rel, sizeof rel, " = %.3g x dem.v_tc", fail_val / w->info.v_tc);
        checkpoint_restore(w);
        return vb_err_set(err, VB_ERR_RUNTIME,
                          "DEM step %ld (t = %.6f periods): %s at %.4g sigma f%s: its Hertz contact lasts %.2f "
                          "steps < %g, too few for the integrator (the restitution can exceed 1); impacts above "
                          "%.4g sigma f need a smaller step: lower dem.dt, raise dem.dt_per_tc (t_c / dt = %.3g "
                          "at dem.v_tc = %g sigma f) or raise dem.v_tc towards the fastest impact; state restored "
                          "to the last good checkpoint at t = %.6f periods",
                          fail_step, t, who, fail_val, rel, nsteps_c, DEM_MIN_CONTACT_STEPS, vmax, w->nref_gg,
                          w->v_ref,                           vb_dem_time(w));
    }
    if (fail_kind == BAD_PAIR) {
        checkpoint_restore(w);
        return vb_err_set(err, VB_ERR_RUNTIME,
                          "DEM step %ld (t = %.6f periods): grains %d and %d overlap by %.4g sigma > "
                          "dem.max_overlap = %g sigma (time step too large for this impact?); state restored to "
                          "the last good checkpoint at t = %.6f periods",
                          fail_step, t, gi, gj, fail_val, w->max_ov, vb_dem_time(w));
    }
    checkpoint_restore(w);
    if (fail_kind == BAD_FLOOR || fail_kind == BAD_CEIL)
        return vb_err_set(err, VB_ERR_RUNTIME,
                          "DEM step %ld (t = %.6f periods): grain %ld overlaps the %s plate by %.4g sigma > "
                          "dem.max_overlap = %g sigma (time step too large for this impact?); state restored to the "
                          "last good checkpoint at t = %.6f periods",
                          fail_step, t, fail_idx, fail_kind == BAD_FLOOR ? "bottom" : "top", fail_val, w->max_ov,
                          vb_dem_time(w));
    if (fail_kind == BAD_VEL)
        return vb_err_set(err, VB_ERR_RUNTIME,
                          "DEM step %ld (t = %.6f periods): grain %ld has a non-finite or runaway velocity "
                          "(%g sigma f, the bound is %g sigma f: a radius per step); state restored to the last good "
                          "checkpoint at t = %.6f periods",
                          fail_step, t, fail_idx, fail_val, w->vlim, vb_dem_time(w));
    return vb_err_set(err, VB_ERR_RUNTIME,
                      "DEM step %ld (t = %.6f periods): grain %ld escaped the plates or is not finite (z = %g sigma); "
                      "state restored to the last good checkpoint at t = %.6f periods",
                      fail_step, t, fail_idx, fail_val, vb_dem_time(w));
}

/* Run nsteps steps. */
static int run_chunk(vb_dem *w, long nsteps, vb_err *err) {
    /* called from inside a caller's parallel region (runs side by side): the cores are taken,
     * so a team of one (the results do not depend on the thread count) */
    int nt_saved = w->nthreads;
#ifdef _OPENMP
    if (nt_saved > 1 && omp_in_parallel()) w->nthreads = 1;
#endif
    int st = run_chunk_team(w, nsteps, err);
    w->nthreads = nt_saved;
    return st;
}

/* Checkpoint, or the error of a failed one. */
static int checkpoint_or_fail(vb_dem *w, vb_err *err) {
    int rc = checkpoint_save(w);
    if (rc == 0) return VB_OK;
    if (rc == -1) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the checkpoint");
    long k = first_nonfinite(w);
    return vb_err_set(err, VB_ERR_RUNTIME,
                      "DEM step %ld (t = %.6f periods): grain %ld has a non-finite value (field %ld); not taken as a "
                      "checkpoint, the last good one is at t = %.6f periods",
                      w->step, vb_dem_time(w), (long)w->id[k % (long)w->n], k / (long)w->n,
                      (double)w->ck.step / (double)w->spp);
}

int vb_dem_step(vb_dem *w, long nsteps, vb_err *err) {
    if (nsteps <= 0) return VB_OK;
    int cst = checkpoint_or_fail(w, err);
    if (cst != VB_OK) return cst;
    const long target = w->step + nsteps;
    long since_ck = 0;
    while (w->step < target) {
        if (vb_cancel_requested())
            return vb_err_set(err, VB_ERR_CANCEL, "DEM run interrupted at step %ld (t = %.6f periods)", w->step,
                              vb_dem_time(w));
        long c = target - w->step < CHUNK_STEPS ? target - w->step : CHUNK_STEPS;
        int st = run_chunk(w, c, err);
        if (st == DEM_REDO) { /* back at the checkpoint: on from there */
            since_ck = 0;
            continue;
        }
        if (st != VB_OK) return st;
        since_ck += c;
        if (since_ck >= w->spp && w->step < target) {
            cst = checkpoint_or_fail(w, err);
            if (cst != VB_OK) return cst;
            since_ck = 0;
        }
    }
    return VB_OK;
}

int vb_dem_run_until(vb_dem *w, double t, vb_err *err) {
    double target = ceil(t * (double)w->spp - 1e-9);
    if (!(target < 9e18)) return vb_err_set(err, VB_ERR_INPUT, "DEM run_until: t = %g periods is out of range", t);
    long n = (long)target - w->step;
    return vb_dem_step(w, n, err);
}

