/* DEM engine: free-flight skipping (dem.skip).
 *
 * In the vibrated monolayer a grain touches a plate or another grain during well under 1 % of its
 * steps. Between contacts the leapfrog under constant gravity is a parabola on the step grid,
 * and the stepped engine itself evaluates every grain's flight in closed form from its base
 * (dem_flight: the state at its last kick or neighbour-list build). So a grain with no contact,
 * no plate contact and no pending damping prediction is "free": it is not stepped, its state at
 * any step is dem_flight of its base (the stepped engine's numbers, bit for bit), and it is
 * stepped again from the step wake on, the first step at which a contact could begin, found
 * conservatively:
 *   - a plate: the gap G(t) between the parabola and A sin(2 pi t) (+ h for the ceiling) has
 *     |G''| <= C = g + 4 pi^2 A, so G(t + tau) >= G + G' tau - C tau^2 / 2; stepping tau to the
 *     root of that lower bound never passes a root of G (FF_GAP_TOL of margin), and converges
 *     like Newton's method at a transversal root;
 *   - another free grain: gravity cancels, the relative motion on the grid is a straight line;
 *     the first step within 1 + FF_GAP_TOL of contact is a quadratic root;
 *   - an active grain: the pair is checked at every step (the free grain's position evaluated on
 *     its flight); when it overlaps, the free grain is woken at that step, before the pair force,
 *     exactly where the stepped engine computes its first contact force;
 *   - the neighbour list: the first step at which the grain has moved skin / 2 from its list
 *     position (a lower bound, checked exactly on the step), so that the list is rebuilt on the
 *     same steps as in the stepped engine.
 * Contacts therefore start on the stepped engine's steps from the same states, and the whole
 * trajectory is the stepped engine's, bit for bit (tests/unit/dem/test_dem_skip.c). Observables
 * read a free grain's state at the current step (dem_ff_state) without stepping it.
 * Determinism: everything that decides when a grain is woken or freed is in the arrays act,
 * wake, pwake, mstep and the flight bases (kept by snapshots and the rollback checkpoint); grains
 * are freed in index order, and the derived structures (active list, heaps, adjacency) are
 * rebuilt from them, so a resumed run takes the same decisions. Which grain is stepped changes
 * no number (a stepped free grain follows its flight), and the order in which the stepped grains
 * are visited changes none either (forces are summed per pair and then in pair order).
 * Threads: a team of two or more steps the cell as two halves side by side. Grains are kept in
 * cell order, so the halves [0, n/2) and [n/2, n) are two bands of the box; the border grains
 * are those with a pair across the halves (known at every list build). While no pair across has
 * an active grain at both ends and the free border grains stay free, a half reads the other
 * half's grains only on their flights and changes none of them: its active grains' pairs, its
 * candidates' neighbours and its wake-ups stay inside it (the earlier wakes that freeing one of
 * its border grains gives grains across are kept and applied when the halves join). So from
 * such a step on, the halves are stepped apart (thread 0 and thread 1, each with its own heap,
 * active list and slot) up to the first step at which they may need each other: the earliest
 * wake of a free border grain, the earliest possible list build (the lowest rebuild check), the
 * step before an active border grain could reach a grain across at a closing speed bound, and
 * the chunk's end. A border grain's wake brought inside the interval (by a neighbour's new
 * flight) ends the interval there for both halves; a half that has already passed it, or that
 * would reach across otherwise (touch a grain across or a free border grain, owe a grain across
 * a wake inside the interval, a list build due to an active grain, an error), makes the chunk be
 * redone whole from the last checkpoint (dem_step.c). Measured at N = 20 000, phi = 0.3: 95 % of
 * the steps split, in ~230 intervals a period, 2-3 chunks redone in 6 periods. Each grain sees
 * exactly the operations of the whole step, so the results are the same, bit for bit, for
 * 1 thread (which never splits) and for 2. The team also shares each neighbour-list build
 * (ff_rebuild_team), with results that do not depend on the thread count. */
#include "dem_contact.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Predicted gaps below this (sigma) count as contact: covers the round-off between the analytic
 * flight and the stepped one (~1e-15 sigma per step, ~1e-11 over a period). */
#define FF_GAP_TOL 1e-8
/* Flights shorter than this (steps) are stepped: freeing costs a prediction. */
#define FF_MIN_FLIGHT 4
/* Steps between attempts to free a grain whose predicted flight was too short. */
#define FF_RETRY 8
/* Bracketing steps of a plate root before the bound reached is taken as the answer. */
#define FF_MAX_ITER 200
/* A flight is re-examined after at most this many periods (a waking that finds nothing). */
#define FF_HORIZON 4.0

/* ---------------------------------------------------------------- storage */

int dem_ff_alloc(vb_dem *w) {
    dem_ff *F = &w->ff;
    size_t n = w->n;
    F->on = 1;
    F->act = malloc(n);
    F->wake = malloc(n * sizeof(long));
    F->pwake = malloc(n * sizeof(long));
    F->mstep = malloc(n * sizeof(long));
    F->al = malloc(n * sizeof(int));
    F->cand = malloc(n * sizeof(int));
    F->adj_off = malloc((n + 1) * sizeof(int));
    F->bord = malloc(n);
    F->blist = malloc(n * sizeof(int));
    for (int h = 0; h < 2 && w->nthreads > 1; h++) { /* the split intervals of a team */
        F->hal[h] = malloc(n * sizeof(int));
        F->hcand[h] = malloc(n * sizeof(int));
        if (!F->hal[h] || !F->hcand[h]) return -1;
    }
    if (!F->act || !F->wake || !F->pwake || !F->mstep || !F->al || !F->cand || !F->adj_off || !F->bord || !F->blist)
        return -1;
    memset(F->act, 1, n);
    for (size_t i = 0; i < n; i++) {
        F->wake[i] = 0; /* active grains: the first step they may be freed */
        F->pwake[i] = 0;
        F->mstep[i] = LONG_MAX;
    }
    F->dirty = 1;
    return 0;
}

void dem_ff_free(vb_dem *w) {
    dem_ff *F = &w->ff;
    free(F->act);
    free(F->wake);
    free(F->pwake);
    free(F->mstep);
    free(F->al);
    free(F->cand);
    for (int h = 0; h < 2; h++) {
        free(F->heap[h].hk);
        free(F->heap[h].hg);
        free(F->hal[h]);
        free(F->hcand[h]);
        free(F->xj[h]);
        free(F->xt[h]);
    }
    free(F->bord);
    free(F->blist);
    free(F->adj_off);
    free(F->adj);
    free(F->pstamp);
    free(F->pt);
    memset(F, 0, sizeof *F);
}

/* ---------------------------------------------------------------- the flight */

/* Position of grain i at step m (after that step's drift) on its flight from the last kick, the
 * stepped engine's numbers (dem_flight), and its half-step v_z. */
static inline void ff_flight(const vb_dem *w, size_t i, long m, double *x, double *y, double *z, double *vz) {
    const double dt = w->dt, gdt = w->g * dt;
    dem_flight(w->xb[i], w->yb[i], w->zb[i], w->vzb[i], w->vx[i], w->vy[i], (double)m - w->sb[i], dt, gdt, x, y, z, vz);
}

static inline void ff_pos(const vb_dem *w, size_t i, long m, double *x, double *y, double *z) {
    double vz;
    ff_flight(w, i, m, x, y, z, &vz);
}

/* Bring free grain i's current state to step m (its flight base stays). */
static void ff_materialize(vb_dem *w, size_t i, long m) {
    ff_flight(w, i, m, &w->x[i], &w->y[i], &w->z[i], &w->vz[i]);
}

void dem_ff_state(const vb_dem *w, size_t i, double s[6]) {
    if (!w->ff.on || w->ff.act[i]) {
        s[0] = w->x[i], s[1] = w->y[i], s[2] = w->z[i];
        s[3] = w->vx[i], s[4] = w->vy[i], s[5] = w->vz[i];
        return;
    }
    ff_flight(w, i, w->step, &s[0], &s[1], &s[2], &s[5]);
    s[3] = w->vx[i];
    s[4] = w->vy[i];
}

/* First step from which grain i (on its flight from the base at step sb, free from step m on) must be
 * stepped for the plates: the grid step before the first time its predicted gap to a plate may
 * fall below FF_GAP_TOL, or the horizon. At least m + 1. */
static long ff_plate_wake(const vb_dem *w, size_t i, long m) {
    const double dt = w->dt, gdt = w->g * dt, A = w->A, R = GRAIN_R, h = w->h;
    const double spp = (double)w->spp;
    const double C = w->g + TWO_PI * TWO_PI * A; /* bound on |G''|, sigma / period^2 */
    const double z0 = w->zb[i], vz0 = w->vzb[i], sb = w->sb[i];
    const double limit = (double)m + FF_HORIZON * spp;
    double t = (double)m; /* in steps */
    for (int it = 0; it < FF_MAX_ITER; it++) {
        double u = t - sb;
        double Z = z0 + (u * (vz0 * dt) - (gdt * dt) * (0.5 * u * (u + 1.0)));
        double V = vz0 - gdt * (u + 0.5); /* dZ/dt, sigma per period */
        double ph = TWO_PI * fmod(t, spp) / spp;
        double P = A * sin(ph), PV = TWO_PI * A * cos(ph);
        double G[2] = {Z - R - P, P + h - R - Z}, Gp[2] = {V - PV, PV - V};
        double tau = INFINITY; /* periods */
        for (int c = 0; c < 2; c++) {
            double e = G[c] - FF_GAP_TOL;
            if (!(e > 0)) return t - 1.0 > (double)m ? (long)ceil(t) - 1 : m + 1;
            double r = C > 0 ? (Gp[c] + sqrt(Gp[c] * Gp[c] + 2.0 * C * e)) / C : (Gp[c] < 0 ? e / -Gp[c] : INFINITY);
            if (r < tau) tau = r;
        }
        double ds = tau / dt;
        if (!(ds >= 1.0)) break; /* the next grid step may be in contact */
        t += ds;
        if (t >= limit) {
            t = limit;
            break;
        }
    }
    long wk = (long)ceil(t) - 1;
    return wk > m ? wk : m + 1;
}

/* Pair k, both grains free (or at their base at step m): the step before the first grid step at
 * which they may be within 1 + FF_GAP_TOL, LONG_MAX when they separate. At least m + 1. */
static long ff_pair_wake(const vb_dem *w, size_t k, long m) {
    const dem_pairs *P = &w->pairs;
    size_t i = (size_t)P->i[k], j = (size_t)P->j[k];
    double xi, yi, zi, xj, yj, zj, xi1, yi1, zi1, xj1, yj1, zj1;
    ff_pos(w, i, m, &xi, &yi, &zi);
    ff_pos(w, j, m, &xj, &yj, &zj);
    ff_pos(w, i, m + 1, &xi1, &yi1, &zi1);
    ff_pos(w, j, m + 1, &xj1, &yj1, &zj1);
    double dx = xi - xj + P->sx[k], dy = yi - yj + P->sy[k], dz = zi - zj;
    double vx = (xi1 - xj1 + P->sx[k]) - dx, vy = (yi1 - yj1 + P->sy[k]) - dy, vz = (zi1 - zj1) - dz; /* per step */
    const double Rc = 1.0 + FF_GAP_TOL;
    double a = vx * vx + vy * vy + vz * vz, b = dx * vx + dy * vy + dz * vz, c = dx * dx + dy * dy + dz * dz - Rc * Rc;
    if (!(c > 0)) return m + 1;
    if (!(b < 0) || !(a > 0)) return LONG_MAX;
    double disc = b * b - a * c;
    if (disc < 0) return LONG_MAX;
    double u = c / (-b + sqrt(disc)); /* the smaller root, steps from m */
    if (!(u < 1e15)) return LONG_MAX;
    long wk = m + (long)ceil(u) - 1;
    return wk > m ? wk : m + 1;
}

/* Grain i has moved skin / 2 from its list position at step s (the test of the stepped drift). */
static int ff_moved(const vb_dem *w, size_t i, long s) {
    double x, y, z;
    ff_pos(w, i, s, &x, &y, &z);
    double ddx = x - w->x0[i], ddy = y - w->y0[i];
    return !(ddx * ddx + ddy * ddy <= 0.25 * w->p.skin * w->p.skin);
}

/* A lower bound of the first step after m at which free grain i has moved skin / 2. */
static long ff_move_step(const vb_dem *w, size_t i, long m) {
    double x, y, z;
    ff_pos(w, i, m, &x, &y, &z);
    double dx = x - w->x0[i], dy = y - w->y0[i];
    double vx = w->vx[i] * w->dt, vy = w->vy[i] * w->dt;
    double lim2 = 0.25 * w->p.skin * w->p.skin;
    double a = vx * vx + vy * vy, b = dx * vx + dy * vy, c = dx * dx + dy * dy - lim2;
    if (!(a > 0)) return LONG_MAX;
    if (!(c < 0)) return m + 1;
    double u = (-b + sqrt(b * b - a * c)) / a; /* the exit from the disc */
    if (!(u < 1e15)) return LONG_MAX;
    long s = m + (long)floor(u) - 2;
    return s > m ? s : m + 1;
}

/* ---------------------------------------------------------------- wake-up heaps */

/* The half of the cell grain i belongs to (its heap, and its thread in a split interval). */
static inline int ff_owner(const vb_dem *w, size_t i) { return i >= w->n / 2; }

static inline int heap_less(const ff_heap *H, size_t a, size_t b) {
    return H->hk[a] < H->hk[b] || (H->hk[a] == H->hk[b] && H->hg[a] < H->hg[b]);
}

static inline void heap_swap(ff_heap *H, size_t a, size_t b) {
    long k = H->hk[a];
    int g = H->hg[a];
    H->hk[a] = H->hk[b];
    H->hg[a] = H->hg[b];
    H->hk[b] = k;
    H->hg[b] = g;
}

/* Room for cap entries in the heap's key and grain arrays (at least 256). -1 when out of memory. */
static int heap_reserve(ff_heap *H, size_t cap) {
    if (cap < 256) cap = 256;
    long *hk = realloc(H->hk, cap * sizeof *hk);
    if (!hk) return -1;
    H->hk = hk;
    int *hg = realloc(H->hg, cap * sizeof *hg);
    if (!hg) return -1;
    H->hg = hg;
    H->hcap = cap;
    return 0;
}

/* Grain g's wake-up at step key, into the heap of its half. */
static int heap_push(vb_dem *w, long key, int g) {
    ff_heap *H = &w->ff.heap[ff_owner(w, (size_t)g)];
    if (H->hn == H->hcap && heap_reserve(H, 2 * H->hcap) != 0) return -1;
    size_t q = H->hn++;
    H->hk[q] = key;
    H->hg[q] = g;
    while (q > 0 && heap_less(H, q, (q - 1) / 2)) {
        heap_swap(H, q, (q - 1) / 2);
        q = (q - 1) / 2;
    }
    return 0;
}

static void heap_down(ff_heap *H, size_t q) {
    for (;;) {
        size_t l = 2 * q + 1, r = l + 1, s = q;
        if (l < H->hn && heap_less(H, l, s)) s = l;
        if (r < H->hn && heap_less(H, r, s)) s = r;
        if (s == q) break;
        heap_swap(H, q, s);
        q = s;
    }
}

static void heap_pop(ff_heap *H) {
    H->hn--;
    if (H->hn == 0) return;
    H->hk[0] = H->hk[H->hn];
    H->hg[0] = H->hg[H->hn];
    heap_down(H, 0);
}

/* The heap of half h: every free grain of it at its wake time, built in linear time (the order
 * in which grains leave it depends only on the keys and grain indices, not on the layout). -1
 * when out of memory. */
static int heap_build_half(vb_dem *w, int h) {
    dem_ff *F = &w->ff;
    ff_heap *H = &F->heap[h];
    size_t n = w->n, g0 = h ? n / 2 : 0, g1 = h ? n : n / 2;
    if ((H->hcap < g1 - g0 || !H->hk) && heap_reserve(H, g1 - g0) != 0) return -1;
    H->hn = 0;
    for (size_t i = g0; i < g1; i++)
        if (!F->act[i]) {
            H->hk[H->hn] = F->wake[i];
            H->hg[H->hn++] = (int)i;
        }
    for (size_t q = H->hn / 2; q-- > 0;) heap_down(H, q);
    return 0;
}

static int heap_build(vb_dem *w) { return heap_build_half(w, 0) != 0 || heap_build_half(w, 1) != 0 ? -1 : 0; }

/* The border grains: those with a pair across the halves (after every list build). */
static void ff_border(vb_dem *w) {
    dem_ff *F = &w->ff;
    const dem_pairs *P = &w->pairs;
    memset(F->bord, 0, w->n);
    for (size_t k = 0; k < P->n; k++)
        if (ff_owner(w, (size_t)P->i[k]) != ff_owner(w, (size_t)P->j[k])) F->bord[P->i[k]] = F->bord[P->j[k]] = 1;
    F->nb = 0;
    for (size_t i = 0; i < w->n; i++)
        if (F->bord[i]) F->blist[F->nb++] = (int)i;
}

/* ---------------------------------------------------------------- derived structures */

/* The pairs of each grain (CSR over the pair list) and the per-pair stamps. -1 when out of memory. */
static int ff_adjacency(vb_dem *w) {
    dem_ff *F = &w->ff;
    const dem_pairs *P = &w->pairs;
    size_t n = w->n, np = P->n;
    if (F->adj_cap < 2 * np || !F->adj) {
        size_t cap = 2 * P->cap + 1;
        int *a = realloc(F->adj, cap * sizeof *a);
        if (!a) return -1;
        F->adj = a;
        F->adj_cap = cap;
    }
    if (F->pcap < P->cap || !F->pstamp) {
        size_t cap = P->cap + 1;
        long *s = realloc(F->pstamp, cap * sizeof *s);
        if (!s) return -1;
        F->pstamp = s;
        F->pcap = cap;
    }
    for (size_t k = 0; k < np; k++) F->pstamp[k] = -1;
    memset(F->adj_off, 0, (n + 1) * sizeof(int));
    for (size_t k = 0; k < np; k++) {
        F->adj_off[P->i[k] + 1]++;
        F->adj_off[P->j[k] + 1]++;
    }
    for (size_t i = 0; i < n; i++) F->adj_off[i + 1] += F->adj_off[i];
    int *fill = F->cand; /* scratch */
    memcpy(fill, F->adj_off, n * sizeof(int));
    for (size_t k = 0; k < np; k++) {
        F->adj[fill[P->i[k]]++] = (int)k;
        F->adj[fill[P->j[k]]++] = (int)k;
    }
    return 0;
}

/* Rebuild the active list, adjacency and heap from the arrays (after creation, restore, a
 * rollback or a flush). */
static int ff_derive(vb_dem *w) {
    dem_ff *F = &w->ff;
    F->na = 0;
    for (size_t i = 0; i < w->n; i++)
        if (F->act[i]) F->al[F->na++] = (int)i;
    if (ff_adjacency(w) != 0) return -1;
    ff_border(w);
    /* the heaps from the stored wake times (pair times are already in them) */
    if (heap_build(w) != 0) return -1;
    F->next_move = LONG_MAX;
    for (size_t i = 0; i < w->n; i++)
        if (!F->act[i] && F->mstep[i] < F->next_move) F->next_move = F->mstep[i];
    F->dirty = 0;
    return 0;
}

void dem_ff_flush(vb_dem *w) {
    dem_ff *F = &w->ff;
    if (!F->on) return;
    for (size_t i = 0; i < w->n; i++) {
        if (!F->act[i]) ff_materialize(w, i, w->step);
        F->act[i] = 1;
        F->wake[i] = w->step;
        F->mstep[i] = LONG_MAX;
    }
    F->dirty = 1;
}

/* What one stepper works on: the whole cell (h = -1: both heaps, the cell's active list, slot 0)
 * or one half of it during a split interval (h = 0, 1: its heap, its own active list and
 * candidates, slot h; end: the interval's end; the wake-time updates its freed border grains
 * owe the other half's grains, applied when the halves join). */
typedef struct ff_ctx {
    int h;
    int *al;
    size_t na;
    int *cand;
    dem_slot *ts;
    long next_move;
    long grain_steps, flights;
    long end, done;
    int *xj;
    long *xt;
    size_t nx, xcap;
} ff_ctx;

/* ---------------------------------------------------------------- freeing */

static int cmp_int(const void *a, const void *b) {
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

/* Active grain i after step m: free it when it has no contact, no plate contact, no pending
 * velocity prediction and a predicted flight of at least FF_MIN_FLIGHT steps. 1 when freed, -1
 * when out of memory, -2 (a half) when a grain of the other half would wake inside the
 * interval. */
static int ff_try_free(vb_dem *w, size_t i, long m, ff_ctx *C) {
    dem_ff *F = &w->ff;
    const dem_pairs *P = &w->pairs;
    if (w->wall[i] || w->pvx[i] != 0 || w->pvy[i] != 0 || w->pvz[i] != 0 || w->pwx[i] != 0 || w->pwy[i] != 0 ||
        w->pwz[i] != 0)
        return 0;
    for (int q = F->adj_off[i]; q < F->adj_off[i + 1]; q++)
        if (P->c[F->adj[q]]) return 0;
    long pw = ff_plate_wake(w, i, m), wk = pw;
    if (wk - m < FF_MIN_FLIGHT) {
        F->wake[i] = m + FF_RETRY;
        return 0;
    }
    for (int q = F->adj_off[i]; q < F->adj_off[i + 1]; q++) {
        size_t k = (size_t)F->adj[q];
        size_t j = (size_t)(P->i[k] == (int)i ? P->j[k] : P->i[k]);
        if (F->act[j]) continue;
        long t = ff_pair_wake(w, k, m);
        if (t < wk) wk = t;
        if (wk - m < FF_MIN_FLIGHT) {
            F->wake[i] = m + FF_RETRY;
            return 0;
        }
    }
    F->act[i] = 0;
    F->pwake[i] = pw;
    F->wake[i] = wk;
    if (heap_push(w, wk, (int)i) != 0) return -1;
    F->mstep[i] = ff_move_step(w, i, m);
    if (F->mstep[i] < C->next_move) C->next_move = F->mstep[i];
    /* free neighbours now have a free partner: their wake times may come earlier (a grain of the
     * other half: at the join, as its half does not look at it before the interval's end) */
    for (int q = F->adj_off[i]; q < F->adj_off[i + 1]; q++) {
        size_t k = (size_t)F->adj[q];
        size_t j = (size_t)(P->i[k] == (int)i ? P->j[k] : P->i[k]);
        if (F->act[j]) continue;
        long t = ff_pair_wake(w, k, m);
        if (C->h >= 0 && ff_owner(w, j) != C->h) {
            if (t < C->end) return -2;
            if (C->nx == C->xcap) {
                size_t cap = C->xcap ? 2 * C->xcap : 64;
                int *xj = realloc(C->xj, cap * sizeof *xj);
                if (!xj) return -1;
                C->xj = xj;
                long *xt = realloc(C->xt, cap * sizeof *xt);
                if (!xt) return -1;
                C->xt = xt;
                C->xcap = cap;
            }
            C->xj[C->nx] = (int)j;
            C->xt[C->nx++] = t;
            continue;
        }
        if (t < F->wake[j]) {
            F->wake[j] = t;
            if (heap_push(w, t, (int)j) != 0) return -1;
        }
    }
    C->flights++;
    return 1;
}

/* ---------------------------------------------------------------- the step loop */


/* Contact kicks of the busy grains, keeping half of each as the damping's velocity prediction
 * (the stepped grain phase's kick, on the same lists). Returns nonzero on a runaway spin. */
static int ff_kick(vb_dem *w, dem_slot *ts, long m) {
    const double dt = w->dt;
    const double hk = w->lmp ? 0.0 : 0.5;
    const double wlim = w->vlim / GRAIN_R;
    int rot = w->rot, spin_bad = 0;
    for (size_t q = 0; q < ts->npl; q++) {
        size_t i = (size_t)ts->pl[q];
        w->pvx[i] = w->pvy[i] = w->pvz[i] = 0;
        w->pwx[i] = w->pwy[i] = w->pwz[i] = 0;
    }
    for (size_t q = 0; q < ts->nbl; q++) {
        size_t i = (size_t)ts->bl[q];
        double kx = w->awx[i] * dt, ky = w->awy[i] * dt, kz = w->awz[i] * dt;
        w->vx[i] += kx;
        w->vy[i] += ky;
        w->vz[i] += kz;
        w->pvx[i] = hk * kx;
        w->pvy[i] = hk * ky;
        w->pvz[i] = hk * kz;
        w->awx[i] = w->awy[i] = w->awz[i] = 0;
        if (rot) {
            double qx = w->twx[i] * dt, qy = w->twy[i] * dt, qz = w->twz[i] * dt;
            w->wx[i] += qx;
            w->wy[i] += qy;
            w->wz[i] += qz;
            w->pwx[i] = hk * qx;
            w->pwy[i] = hk * qy;
            w->pwz[i] = hk * qz;
            w->twx[i] = w->twy[i] = w->twz[i] = 0;
            spin_bad |= !(fabs(w->wx[i]) < wlim) | !(fabs(w->wy[i]) < wlim) | !(fabs(w->wz[i]) < wlim);
        }
        w->busy[i] = 0;
        dem_rebase(w, i, m - 1); /* a new flight from the kicked state */
    }
    int *tmp = ts->pl;
    ts->pl = ts->bl;
    ts->npl = ts->nbl;
    ts->bl = tmp;
    ts->nbl = 0;
    return spin_bad;
}

/* The neighbour-list build at step m by thread tid of a team of nt (bar: the team's barrier, NULL
 * for one): every free grain is brought to m first (the build wraps and may re-sort the
 * positions), the scheduler's arrays follow the re-sort, and the free grains' pair times and
 * rebuild checks are taken again for the new list. The team shares the list build itself
 * (dem_rebuild_team), the flights, the rebuild checks and the pair times (each a function of
 * one grain or one pair, reduced by minima): the result is the same for any nt. -1 (on
 * every thread) when out of memory. */
static int ff_rebuild_team(vb_dem *w, int tid, int nt, dem_barrier *bar, long m) {
    dem_ff *F = &w->ff;
    const size_t n = w->n, g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
    for (size_t i = g0; i < g1; i++)
        if (!F->act[i]) ff_materialize(w, i, m);
    team_barrier(bar);
    int rc = dem_rebuild_team(w, tid, nt, bar, m);
    if (tid == 0) {
        F->rb_fail = rc != 0 || dem_slots_reserve(w) != 0;
        size_t np = w->pairs.n;
        if (!F->rb_fail && (F->ptcap < np || !F->pt)) {
            size_t cap = w->pairs.cap + 1;
            long *pt = realloc(F->pt, cap * sizeof *pt);
            if (pt) {
                F->pt = pt;
                F->ptcap = cap;
            } else {
                F->rb_fail = 1;
            }
        }
        if (!F->rb_fail && w->rb.sort) {
            const int *perm = w->cell_list; /* new q holds old perm[q] */
            long *sd = (long *)w->sort_d;
            long *arr[] = {F->wake, F->pwake};
            for (size_t a = 0; a < sizeof arr / sizeof arr[0]; a++) {
                for (size_t q = 0; q < n; q++) sd[q] = arr[a][perm[q]];
                memcpy(arr[a], sd, n * sizeof(long));
            }
            unsigned char *bs = (unsigned char *)sd;
            for (size_t q = 0; q < n; q++) bs[q] = F->act[perm[q]];
            memcpy(F->act, bs, n);
            dem_chunk_lists(w, 0, 1); /* the grains were renumbered */
        }
    }
    team_barrier_serial(bar);
    if (F->rb_fail) return -1;
    /* rebuild checks of the free grains; active grains may be freed at once */
    long nm = LONG_MAX;
    for (size_t i = g0; i < g1; i++) {
        if (F->act[i]) {
            F->wake[i] = m;
        } else {
            F->mstep[i] = ff_move_step(w, i, m);
            if (F->mstep[i] < nm) nm = F->mstep[i];
        }
    }
    w->slots[tid].ff_nm = nm;
    /* pair times of two free grains (a share of the list each); thread 0 also the adjacency */
    const dem_pairs *P = &w->pairs;
    const size_t np = P->n, k0 = np * (size_t)tid / (size_t)nt, k1 = np * (size_t)(tid + 1) / (size_t)nt;
    for (size_t k = k0; k < k1; k++)
        F->pt[k] = F->act[P->i[k]] || F->act[P->j[k]] ? LONG_MAX : ff_pair_wake(w, k, m);
    if (tid == 0) {
        F->na = 0;
        for (size_t i = 0; i < n; i++)
            if (F->act[i]) F->al[F->na++] = (int)i;
        if (ff_adjacency(w) != 0) F->rb_fail = 1;
        else ff_border(w);
    }
    team_barrier_serial(bar);
    if (F->rb_fail) return -1;
    /* wake times of the free grains: their plates' and the earliest of their pairs' */
    for (size_t i = g0; i < g1; i++) {
        if (F->act[i]) continue;
        long wk = F->pwake[i];
        for (int q = F->adj_off[i]; q < F->adj_off[i + 1]; q++) {
            long t = F->pt[F->adj[q]];
            if (t < wk) wk = t;
        }
        F->wake[i] = wk;
    }
    team_barrier(bar);
    /* the halves' heaps (thread 0 and 1, or thread 0 both) */
    if (tid == 0) {
        F->next_move = LONG_MAX;
        for (int t = 0; t < nt; t++)
            if (w->slots[t].ff_nm < F->next_move) F->next_move = w->slots[t].ff_nm;
    }
    if (tid < 2) {
        for (int h = tid; h < 2; h += nt < 2 ? 1 : 2)
            if (heap_build_half(w, h) != 0) F->hfail[h] = 1;
    }
    team_barrier(bar);
    if (tid == 0 && (F->hfail[0] || F->hfail[1])) {
        F->rb_fail = 1;
        F->hfail[0] = F->hfail[1] = 0;
    }
    /* (the helpers wait at the next command; thread 0 reads rb_fail itself) */
    return tid == 0 && F->rb_fail ? -1 : 0;
}

/* ---------------------------------------------------------------- steps, whole and split */

/* The rebuild checks of the free grains in [g0, g1) due at step m: has one really moved skin / 2?
 * Resets the checks of those that have not to the next step's; *nm: their lowest. */
static int ff_moved_due(vb_dem *w, size_t g0, size_t g1, long m, long *nm) {
    dem_ff *F = &w->ff;
    int moved = 0;
    *nm = LONG_MAX;
    for (size_t i = g0; i < g1; i++) {
        if (F->act[i]) continue;
        if (F->mstep[i] <= m) {
            if (ff_moved(w, i, m)) moved = 1;
            else F->mstep[i] = m + 1;
        }
        if (F->mstep[i] < *nm) *nm = F->mstep[i];
    }
    return moved;
}

static int ff_rebuild(vb_dem *w, long m);

/* Outcomes of a step. */
enum { FF_OK, FF_STOP, FF_MEET, FF_EDGE };

/* Step m for C (the stepped engine's step, on the active grains). The whole cell: FF_STOP when
 * the chunk ends here (an error, filled into the job, or a plate overlap to resolve). A half:
 * FF_EDGE when a border grain is due to wake at m (the half is still as after step m - 1, but
 * for grains woken at m before it, which the whole step would wake alike: the interval can end
 * there); FF_MEET when the step would otherwise reach beyond the half (touch a border grain,
 * owe the other half an earlier wake), rebuild the list, or fail: the chunk is then redone
 * whole (dem_ff_body). */
static int ff_step(vb_dem *w, ff_ctx *C, long m) {
    dem_job *J = &w->job;
    dem_ff *F = &w->ff;
    dem_pairs *P = &w->pairs;
    dem_slot *ts = C->ts;
    const int half = C->h >= 0;
    const double dt = w->dt, zlim = J->zlim;
    double zb, vw;
    plate_at(w, m, &zb, &vw);
    /* wake the grains whose flight ends here: their state at m - 1, then a normal step */
    for (int h = 0; h < 2; h++) {
        if (half && h != C->h) continue;
        ff_heap *H = &F->heap[h];
        while (H->hn > 0 && H->hk[0] <= m) {
            long key = H->hk[0];
            int g = H->hg[0];
            if (F->act[g] || F->wake[g] != key) { /* stale */
                heap_pop(H);
                continue;
            }
            if (half && F->bord[g]) return FF_EDGE;
            heap_pop(H);
            ff_materialize(w, (size_t)g, m - 1);
            F->act[g] = 1;
            F->wake[g] = m + FF_RETRY;
            C->al[C->na++] = g;
        }
    }
    /* pair terms of the last step's contacts (pair order), kicks */
    for (size_t q = 0; q < ts->nact; q++) {
        int k = ts->act[q];
        dem_pair_term(w, P, k, (size_t)P->i[k], 1, ts);
        dem_pair_term(w, P, k, (size_t)P->j[k], -1, ts);
    }
    int esc = ff_kick(w, ts, m);
    if (ts->spin_all) {
        const double wlim = w->vlim / GRAIN_R;
        for (size_t q = 0; q < C->na; q++) {
            size_t i = (size_t)C->al[q];
            esc |= !(fabs(w->wx[i]) < wlim) | !(fabs(w->wy[i]) < wlim) | !(fabs(w->wz[i]) < wlim);
        }
        ts->spin_all = 0;
    }
    /* gravity kick, drift and plate forces of the active grains */
    int moved = 0;
    {
        const double gdt = w->g * dt, lim2 = 0.25 * w->p.skin * w->p.skin, zmid = zb + 0.5 * w->h;
        const double zlo = zb + GRAIN_R, zhi = zb + w->h - GRAIN_R, vlim = w->vlim;
        for (size_t q = 0; q < C->na; q++) {
            size_t i = (size_t)C->al[q];
            double xn, yn, zn, v;
            dem_flight(w->xb[i], w->yb[i], w->zb[i], w->vzb[i], w->vx[i], w->vy[i], (double)m - w->sb[i], dt, gdt,
                       &xn, &yn, &zn, &v);
            w->vz[i] = v;
            w->x[i] = xn;
            w->y[i] = yn;
            w->z[i] = zn;
            double ddx = xn - w->x0[i], ddy = yn - w->y0[i];
            moved |= !(ddx * ddx + ddy * ddy <= lim2);
            esc |= !(fabs(zn - zmid) < zlim) | !(fabs(w->vx[i]) < vlim) | !(fabs(w->vy[i]) < vlim) |
                   !(fabs(v) < vlim);
            if ((zn < zlo) | (zn > zhi) | (w->wall[i] != 0)) plate_grain(w, i, zb, vw, ts);
        }
        C->grain_steps += (long)C->na;
    }
    if (esc || ts->bad != LONG_MAX) {
        if (half) return FF_MEET;
        if (esc) {
            /* the lowest index among the active grains (free ones fly between the plates) */
            long bad = LONG_MAX;
            int kind = BAD_NONE;
            double val = 0;
            for (size_t q = 0; q < C->na; q++) {
                size_t i = (size_t)C->al[q];
                int kd = BAD_NONE;
                double vv = 0;
                if (!isfinite(w->x[i]) || !isfinite(w->y[i]) || !(fabs(w->z[i] - zb - 0.5 * w->h) < zlim)) {
                    kd = BAD_NAN;
                    vv = w->z[i];
                } else if ((vv = dem_runaway_speed(w, i)) != 0) {
                    kd = BAD_VEL;
                }
                if (kd != BAD_NONE && (long)i < bad) {
                    bad = (long)i;
                    kind = kd;
                    val = vv;
                }
            }
            if (kind != BAD_NONE) {
                J->fail = 1;
                J->fail_kind = kind;
                J->fail_idx = bad;
                J->fail_step = m;
                J->fail_val = val;
            }
        }
        return FF_STOP; /* plate overlaps are resolved after the chunk */
    }
    if (!moved && m >= C->next_move) {
        size_t n = w->n;
        moved = half ? ff_moved_due(w, C->h ? n / 2 : 0, C->h ? n : n / 2, m, &C->next_move)
                     : ff_moved_due(w, 0, n, m, &C->next_move);
    }
    if (moved) {
        if (half) return FF_MEET;
        F->na = C->na;
        if (ff_rebuild(w, m) != 0) {
            J->fail = 1;
            J->rebuild_fail = 1;
            return FF_STOP;
        }
        C->na = F->na; /* the build rebuilt the active list (and renumbered, after a re-sort) */
        C->next_move = F->next_move;
    }
    /* pair phase: the pairs of the active grains; a free partner's position is evaluated
     * analytically and the partner woken when the pair overlaps */
    ts->nact = ts->nxact = 0;
    for (size_t q = 0; q < C->na; q++) {
        size_t a = (size_t)C->al[q];
        for (int e = F->adj_off[a]; e < F->adj_off[a + 1]; e++) {
            size_t k = (size_t)F->adj[e];
            if (F->pstamp[k] == m) continue;
            F->pstamp[k] = m;
            size_t i = (size_t)P->i[k], j = (size_t)P->j[k];
            size_t o = i == a ? j : i;
            double xo, yo, zo;
            if (F->act[o]) {
                xo = w->x[o], yo = w->y[o], zo = w->z[o];
            } else {
                ff_pos(w, o, m, &xo, &yo, &zo);
            }
            double xi = i == a ? w->x[a] : xo, yi = i == a ? w->y[a] : yo, zi = i == a ? w->z[a] : zo;
            double xj = i == a ? xo : w->x[a], yj = i == a ? yo : w->y[a], zj = i == a ? zo : w->z[a];
            double dx = xi - xj + P->sx[k], dy = yi - yj + P->sy[k], dz = zi - zj;
            int ov = dx * dx + dy * dy + dz * dz < 1.0;
            if (!ov && !P->c[k]) continue;
            if (!F->act[o]) {
                if (half && F->bord[o]) return FF_MEET;
                ff_materialize(w, o, m);
                F->act[o] = 1;
                F->wake[o] = m + FF_RETRY;
                C->al[C->na++] = (int)o;
            }
            if (pair_force(w, k, ts)) ts->act[ts->nact++] = (int)k;
        }
    }
    if (ts->nact > 1) qsort(ts->act, ts->nact, sizeof *ts->act, cmp_int);
    if (ts->bad != LONG_MAX) return half ? FF_MEET : FF_STOP;
    /* free the grains that fly freely from here, in index order */
    size_t nc = 0, na = 0;
    for (size_t q = 0; q < C->na; q++) {
        int i = C->al[q];
        if (F->wake[i] <= m && !w->wall[i]) C->cand[nc++] = i;
    }
    if (nc > 1) qsort(C->cand, nc, sizeof *C->cand, cmp_int);
    int oom = 0;
    for (size_t q = 0; q < nc; q++) {
        int rc = ff_try_free(w, (size_t)C->cand[q], m, C);
        if (rc == -2) return FF_MEET;
        if (rc < 0) oom = 1;
    }
    for (size_t q = 0; q < C->na; q++)
        if (F->act[C->al[q]]) C->al[na++] = C->al[q];
    C->na = na;
    if (oom) {
        if (half) return FF_MEET;
        J->fail = 1;
        J->rebuild_fail = 1;
        return FF_STOP;
    }
    return FF_OK;
}

/* Steps [m0, m1) of half h (its context in the cell's scratch); 0, or FF_MEET. */
/* The steps of half H from m0 until the interval's end (F->split_end, which either half may
 * bring forward to a border grain's wake); H->done: the last step completed. FF_OK or FF_MEET. */
static int ff_run_half(vb_dem *w, ff_ctx *H, long m0) {
    dem_ff *F = &w->ff;
    for (long m = m0;; m++) {
        long end = atomic_load(&F->split_end);
        if (m >= end) {
            H->done = m - 1;
            return FF_OK;
        }
        int rc = ff_step(w, H, m);
        if (rc == FF_EDGE) {
            while (m < end && !atomic_compare_exchange_weak(&F->split_end, &end, m)) {
            }
            H->done = m - 1;
            return FF_OK;
        }
        if (rc != FF_OK) return FF_MEET;
    }
}

/* Thread tid >= 1 of the team during a chunk of free-flight skipping: sleep until thread 0 sends
 * a command, join the list build it names or run half 1 of a split interval, until it says the
 * chunk is done. */
void dem_ff_helper(vb_dem *w, int tid) {
    dem_ff *F = &w->ff;
    dem_barrier *bar = &w->pool.bar;
    for (;;) {
        /* polls first: on two threads the next command (a split interval, a list build) is
         * usually a few hundred microseconds away, less than a futex wake-up costs here */
        dem_barrier_wait(bar);
        int cmd = F->cmd;
        long m = F->cmd_step;
        if (!cmd) break;
        if (cmd == 2) {
            ff_ctx *H = (ff_ctx *)F->cmd_ctx;
            if (tid == 1) F->hstat[1] = ff_run_half(w, H, m);
            team_barrier(bar);
        } else {
            ff_rebuild_team(w, tid, w->nthreads, bar, m);
        }
    }
    team_barrier(bar); /* thread 0 continues once every helper has read the command */
}

/* Thread 0: the list build at step m with the team of the chunk. */
static int ff_rebuild(vb_dem *w, long m) {
    int nt = w->nthreads;
    dem_barrier *bar = nt > 1 ? &w->pool.bar : NULL;
    if (bar) {
        w->ff.cmd = 1;
        w->ff.cmd_step = m;
        dem_barrier_wait_idle(bar);
    }
    return ff_rebuild_team(w, 0, nt, bar, m);
}

/* Thread 0: release the helpers at the end of a chunk. */
static void ff_helpers_done(vb_dem *w) {
    if (w->nthreads <= 1) return;
    w->ff.cmd = 0;
    dem_barrier_wait_idle(&w->pool.bar);
    team_barrier(&w->pool.bar);
}

/* Split intervals shorter than this (steps) are stepped whole. */
#define FF_MIN_SPLIT 16

/* After step m - 1: the first step at which the two halves may interact or need each other,
 * bounded by the chunk's end `last` + 1, or 0 when they may already. Active border grains are
 * allowed when every pair of theirs across the halves has a free partner: the step before such
 * a pair could close its gap at the closing speed bound below sets the end too (a bound in
 * practice, not a proof: a half that meets the other one anyway stops, and the chunk is redone
 * whole). Otherwise the end is the earliest wake of a free border grain or the next possible
 * list build (the lowest rebuild check). */
static long ff_split_end(const vb_dem *w, const ff_ctx *C, long m, long last) {
    const dem_ff *F = &w->ff;
    const dem_pairs *P = &w->pairs;
    long e = last + 1;
    if (C->next_move < e) e = C->next_move;
    for (size_t q = 0; q < F->nb; q++) {
        int i = F->blist[q];
        if (!F->act[i] && F->wake[i] < e) e = F->wake[i];
    }
    /* closing speed bound of a pair across: both speeds, the active grain's once more (a kick may
     * reverse it), twice the plate's top speed and 1 sigma f */
    const double vplate = 2.0 * TWO_PI * w->A + 1.0;
    for (size_t q = 0; q < C->na; q++) {
        size_t a = (size_t)C->al[q];
        if (!F->bord[a]) continue;
        double va = sqrt(w->vx[a] * w->vx[a] + w->vy[a] * w->vy[a] + w->vz[a] * w->vz[a]);
        for (int r = F->adj_off[a]; r < F->adj_off[a + 1]; r++) {
            size_t k = (size_t)F->adj[r];
            size_t o = (size_t)(P->i[k] == (int)a ? P->j[k] : P->i[k]);
            if (ff_owner(w, o) == ff_owner(w, a)) continue;
            if (F->act[o]) return 0;
            double xo, yo, zo, vzo;
            ff_flight(w, o, m - 1, &xo, &yo, &zo, &vzo);
            double sg = (size_t)P->i[k] == a ? 1.0 : -1.0;
            double dx = sg * (w->x[a] - xo) + P->sx[k], dy = sg * (w->y[a] - yo) + P->sy[k], dz = w->z[a] - zo;
            double gap = sqrt(dx * dx + dy * dy + dz * dz) - 1.0 - FF_GAP_TOL;
            double vo = sqrt(w->vx[o] * w->vx[o] + w->vy[o] * w->vy[o] + vzo * vzo);
            double steps = 0.5 * gap / ((2.0 * va + vo + vplate) * w->dt) - 2.0; /* (a wake comes a step early) */
            if (!(steps > 1.0)) return 0;
            if (steps < (double)(e - m)) e = m + (long)steps;
        }
    }
    return e;
}

/* Move the entries of list a (grains, or pairs when pairs: by their grain i) that belong to
 * half 1 to the end of list b, keeping the order of both. */
static void split_list(const vb_dem *w, int *a, size_t *na, int *b, size_t *nb, int pairs) {
    size_t k = 0;
    for (size_t q = 0; q < *na; q++) {
        int e = a[q];
        if (ff_owner(w, (size_t)(pairs ? w->pairs.i[e] : e))) b[(*nb)++] = e;
        else a[k++] = e;
    }
    *na = k;
}

/* Split the whole context C (slot 0) into the halves' contexts H[0], H[1] (slots 0 and 1) for
 * an interval that ends at step e. */
static void ff_split(vb_dem *w, const ff_ctx *C, ff_ctx H[2], long e) {
    dem_ff *F = &w->ff;
    dem_slot *s0 = &w->slots[0], *s1 = &w->slots[1];
    for (int h = 0; h < 2; h++) {
        H[h].h = h;
        H[h].al = F->hal[h];
        H[h].na = 0;
        H[h].cand = F->hcand[h];
        H[h].ts = &w->slots[h];
        H[h].next_move = C->next_move;
        H[h].grain_steps = H[h].flights = 0;
        H[h].end = e;
        H[h].xj = F->xj[h];
        H[h].xt = F->xt[h];
        H[h].xcap = F->xcap[h];
        H[h].nx = 0;
    }
    for (size_t q = 0; q < C->na; q++) {
        int i = C->al[q];
        ff_ctx *D = &H[ff_owner(w, (size_t)i)];
        D->al[D->na++] = i;
    }
    s1->nact = s1->nbl = s1->npl = 0;
    split_list(w, s0->act, &s0->nact, s1->act, &s1->nact, 1);
    split_list(w, s0->bl, &s0->nbl, s1->bl, &s1->nbl, 0);
    split_list(w, s0->pl, &s0->npl, s1->pl, &s1->npl, 0);
    s1->spin_all = s0->spin_all;
    s1->bad = LONG_MAX;
}

/* Join the halves back into the whole context C (slot 0): contacts in pair order, and the wake
 * times the halves' freed border grains owe the other half (all at or after the interval's end,
 * so the same heap pops as if applied at once). -1 when out of memory. */
static int ff_join(vb_dem *w, ff_ctx *C, ff_ctx H[2]) {
    dem_ff *F = &w->ff;
    dem_slot *s0 = &w->slots[0], *s1 = &w->slots[1];
    for (int h = 0; h < 2; h++)
        for (size_t q = 0; q < H[h].nx; q++) {
            int j = H[h].xj[q];
            long t = H[h].xt[q];
            if (t < F->wake[j]) {
                F->wake[j] = t;
                if (heap_push(w, t, j) != 0) return -1;
            }
        }
    C->na = 0;
    for (int h = 0; h < 2; h++) {
        for (size_t q = 0; q < H[h].na; q++) C->al[C->na++] = H[h].al[q];
        if (H[h].next_move < C->next_move) C->next_move = H[h].next_move;
        C->grain_steps += H[h].grain_steps;
        C->flights += H[h].flights;
    }
    for (size_t q = 0; q < s1->nact; q++) s0->act[s0->nact++] = s1->act[q];
    if (s0->nact > 1) qsort(s0->act, s0->nact, sizeof *s0->act, cmp_int);
    for (size_t q = 0; q < s1->nbl; q++) s0->bl[s0->nbl++] = s1->bl[q];
    for (size_t q = 0; q < s1->npl; q++) s0->pl[s0->npl++] = s1->pl[q];
    s0->spin_all |= s1->spin_all;
    s0->ncoll += s1->ncoll;
    s0->nimp_floor += s1->nimp_floor;
    s0->nimp_ceil += s1->nimp_ceil;
    s1->ncoll = s1->nimp_floor = s1->nimp_ceil = 0;
    s1->nact = s1->nbl = s1->npl = 0;
    return 0;
}

void dem_ff_body(vb_dem *w) {
    dem_job *J = &w->job;
    dem_ff *F = &w->ff;
    const long nsteps = J->nsteps, step0 = w->step, last = step0 + nsteps;
    long s = 0;
    if (F->dirty && ff_derive(w) != 0) {
        ff_helpers_done(w);
        J->fail = 1;
        J->rebuild_fail = 1;
        J->done = 0;
        return;
    }
    dem_chunk_lists(w, 0, 1);
    w->slots[1].nact = w->slots[1].nbl = w->slots[1].npl = 0;
    w->slots[1].ncoll = w->slots[1].nimp_floor = w->slots[1].nimp_ceil = 0;
    w->slots[1].bad = LONG_MAX;
    ff_ctx C = {.h = -1, .al = F->al, .na = F->na, .cand = F->cand, .ts = &w->slots[0], .next_move = F->next_move};
    ff_ctx H[2];
    while (s < nsteps) {
        const long m = step0 + s + 1;
        /* a split interval: the halves step apart until they may meet */
        long e = w->nthreads > 1 && m > F->serial_until ? ff_split_end(w, &C, m, last) : 0;
        if (e - m >= FF_MIN_SPLIT) {
            ff_split(w, &C, H, e);
            if (w->nthreads > 1) {
                F->cmd = 2;
                F->cmd_step = m;
                F->cmd_ctx = &H[1];
                atomic_store(&F->split_end, e);
                dem_barrier_wait_idle(&w->pool.bar);
                F->hstat[0] = ff_run_half(w, &H[0], m);
                team_barrier(&w->pool.bar);
            } else {
                atomic_store(&F->split_end, e);
                F->hstat[0] = ff_run_half(w, &H[0], m);
                F->hstat[1] = ff_run_half(w, &H[1], m);
            }
            for (int h = 0; h < 2; h++) { /* the deferred updates' storage, grown or not */
                F->xj[h] = H[h].xj;
                F->xt[h] = H[h].xt;
                F->xcap[h] = H[h].xcap;
            }
            /* both halves must have stopped at the same step: one that ran past an end brought
             * forward by the other has stepped too far */
            e = atomic_load(&F->split_end);
            if (F->hstat[0] != FF_OK || F->hstat[1] != FF_OK || H[0].done != e - 1 || H[1].done != e - 1) {
                /* they met: the chunk is redone whole from the last checkpoint (dem_step.c) */
                J->redo = 1;
                F->serial_until = last;
                F->redos++;
                break;
            }
            if (ff_join(w, &C, H) != 0) {
                J->fail = 1;
                J->rebuild_fail = 1;
                break;
            }
            F->splits++;
            F->split_steps += e - m;
            s += e - m;
            continue;
        }
        if (ff_step(w, &C, m) != FF_OK) break;
        s++;
    }
    F->na = C.na;
    F->next_move = C.next_move;
    F->grain_steps += C.grain_steps;
    F->flights += C.flights;
    ff_helpers_done(w);
    J->done = s;
}
