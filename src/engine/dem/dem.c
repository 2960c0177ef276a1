/* DEM engine: parameters, validation, contact constants, neighbour list and time stepping.
 *
 * Model (DESIGN.md 3): monodisperse spheres (diameter 1, mass 1 in reduced units) between two
 * flat plates z_floor = A sin(2 pi t), z_ceil = z_floor + h; gravity -g z; periodic in x, y.
 * Contacts (grain-grain and grain-plate; plates are walls of the grains' material):
 *   normal     F_n = K d^(3/2) + c sqrt(m* K) d^(1/4) d'   (Hertz + Tsuji et al. 1992), F_n >= 0
 *   tangential F_t = -k_t xi - eta_t v_t, k_t = 8 G* sqrt(R* d) (Mindlin 1949, no-slip stiffness),
 *              eta_t = eta_n, |F_t| <= mu F_n (Coulomb; at the limit xi is set so that the
 *              spring alone gives the sliding force, as in Cundall & Strack 1979).
 *   xi is the tangential displacement accumulated over the contact, kept in the tangent plane
 *   (projected and rescaled each step) and dropped when the contact ends.
 * E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)), G = E / (2 (1 + nu)); R* = 1/4 (grain-grain),
 * 1/2 (grain-plate); m* = 1/2, 1.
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
 * Neighbours: a 2D cell grid in x-y builds a Verlet list of pairs within 1 + skin; it is rebuilt
 * when a grain has moved skin/2 in x-y. Contact state is per pair and carried across rebuilds.
 * Every DEM_SORT_EVERY builds also re-sort the grains into cell order (as LAMMPS' atom sorting
 * does; dem.sort): the grains of a thread's index range then fill a strip of the box, the
 * threads share the grains of the strip edges only, and neighbours sit close in memory. The
 * caller's grain indices are kept through the id / slot maps; when and how the grains are
 * sorted depends on positions and the build count only, never on the thread count.
 * Threads: each thread owns a fixed range of grains and the pairs whose first grain is in it
 * (the list is sorted by i, j > i). Pair terms are computed once per pair into per-pair
 * buffers; every thread then adds, to the grains of its range, the terms of their contacts in
 * pair order (plate terms first): the contacts of lower threads that reach into its range, then
 * its own. Each grain's sum is the same for any thread count, so results do not depend on it. Grains without contacts take the short path (gravity
 * kick and drift only), which is most of them in a dilute monolayer. The neighbour-list build is
 * shared by the threads too (rebuild_team). The threads are the caller's plus a pool of
 * workers owned by the cell, synchronized by a barrier that polls for an adaptive time and
 * then sleeps (see barrier_wait; OpenMP's spinning barriers and idle workers collapse on a
 * machine with more runnable threads than cores, and a futex wake-up per step costs more than
 * a small cell's step). */
#include "dem_internal.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <gsl/gsl_rng.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif
#ifdef _OPENMP
#include <omp.h>
#endif

static const double TWO_PI = 6.283185307179586;
static const double GRAIN_R = 0.5;          /* sphere radius, sigma */
static const double INV_INERTIA = 10.0;     /* I = (2/5) m (sigma/2)^2 = 0.1 in reduced units */
static const double DT_PER_TC_MIN = 10.0;   /* fewer steps per contact: restitution error above 1 %
                                               and fast impacts near the leapfrog bound dt < 2/omega */
/* Fewest steps a Hertz contact may last: t_c(v) = t_c(v_tc) (v_tc / v)^(1/5), so impacts faster
 * than v_tc (n / DEM_MIN_CONTACT_STEPS)^5 (n = t_c(v_tc) / dt) stop the run. Head-on impacts at
 * e = 0.9 over five positions of the first contact step (tests/stress/stress_robust_dem.c):
 * 4 to 5 steps keep e within 6 % (the documented degradation), 2.9 to 3.2 steps within 8 %,
 * 2.5 steps and fewer give e > 1 (energy created). 3.5 leaves a factor 2.6 in speed before that. */
static const double DEM_MIN_CONTACT_STEPS = 3.5;
static const double PHI_MAX = 0.8;          /* initial states are built up to this packing */
static const long CHUNK_STEPS = 2000;       /* steps between cancellation polls */
static const long DEM_SORT_EVERY = 16;      /* neighbour-list builds between spatial re-sorts */
#ifdef _OPENMP
static const long AUTO_GRAINS_PER_THREAD = 3000;
#endif

vb_dem_params vb_dem_params_default(void) {
    vb_dem_params p;
    memset(&p, 0, sizeof p);
    p.N = 1000;
    p.phi = 0.3;
    p.h = 1.88;
    p.A = 0.105;
    p.f = 53.0;
    p.sigma = 2.5e-3;
    p.m = 6.54e-5;
    p.E = 200e9;
    p.nu = 0.3;
    p.e_gg = 0.9;
    p.e_gw = 0.9;
    p.mu_gg = 0.3;
    p.mu_gw = 0.3;
    p.g = 9.81;
    p.dt_per_tc = 30.0;
    p.dt = 0.0;
    p.v_tc = 0.0;
    p.v0 = 0.5;
    p.skin = 0.1;
    p.max_overlap = 0.02;
    p.T_absorb = 1e-6;
    p.seed = 1;
    p.threads = 0;
    p.phase = 0;
    p.sort = 1;
    p.contact = VB_DEM_CONTACT_VIBRO;
    return p;
}

/* ---------------------------------------------------------------- validation */

#define RANGE_CHECK(cond, field, val, range, unit)                                                 \
    do {                                                                                           \
        if (!(cond))                                                                               \
            return vb_err_set(err, VB_ERR_INPUT, "dem.%s = %g: must be %s%s%s", field, (double)(val), \
                              range, (unit)[0] ? " " : "", unit);                                  \
    } while (0)

static int validate(const vb_dem_params *p, vb_err *err) {
    RANGE_CHECK(p->N >= 1 && p->N <= 100000000L, "N", p->N, "in [1, 1e8]", "grains");
    RANGE_CHECK(p->phi >= VB_DEM_PHI_MIN && p->phi <= PHI_MAX, "phi", p->phi, "in [0.01, 0.8] (below close packing)", "");
    RANGE_CHECK(p->h > 1 && p->h < 2, "h", p->h, "in (1, 2) (a monolayer)", "sigma");
    RANGE_CHECK(p->A >= 0 && p->A <= 1, "A", p->A, "in [0, 1]", "sigma");
    RANGE_CHECK(p->f > 0 && p->f <= 1e5, "f", p->f, "in (0, 1e5]", "Hz");
    RANGE_CHECK(p->sigma > 0 && p->sigma <= 1, "sigma", p->sigma, "in (0, 1]", "m");
    RANGE_CHECK(p->m > 0 && p->m <= 1e3, "m", p->m, "in (0, 1e3]", "kg");
    RANGE_CHECK(p->E >= 1e3 && p->E <= 1e13, "E", p->E, "in [1e3, 1e13]", "Pa");
    RANGE_CHECK(p->nu > -1 && p->nu <= 0.5, "nu", p->nu, "in (-1, 0.5]", "");
    RANGE_CHECK(p->e_gg > 0 && p->e_gg <= 1, "e_gg", p->e_gg, "in (0, 1]", "");
    RANGE_CHECK(p->e_gw > 0 && p->e_gw <= 1, "e_gw", p->e_gw, "in (0, 1]", "");
    RANGE_CHECK(p->mu_gg >= 0 && p->mu_gg <= 10, "mu_gg", p->mu_gg, "in [0, 10]", "");
    RANGE_CHECK(p->mu_gw >= 0 && p->mu_gw <= 10, "mu_gw", p->mu_gw, "in [0, 10]", "");
    RANGE_CHECK(p->g >= 0 && p->g <= 1e4, "g", p->g, "in [0, 1e4]", "m/s^2");
    RANGE_CHECK(p->dt_per_tc >= DT_PER_TC_MIN && p->dt_per_tc <= 1e5, "dt_per_tc", p->dt_per_tc,
                "in [10, 1e5] (the leapfrog needs >= 10 steps per contact)", "steps per contact time");
    RANGE_CHECK(p->dt >= 0 && p->dt <= 0.1, "dt", p->dt, "in [0, 0.1] (0 = automatic)", "drive periods");
    RANGE_CHECK(p->v_tc >= 0 && p->v_tc <= 1e3, "v_tc", p->v_tc, "in [0, 1e3] (0 = 2 pi A)", "sigma f");
    RANGE_CHECK(p->v0 >= 0 && p->v0 <= 1e2, "v0", p->v0, "in [0, 100]", "sigma f");
    RANGE_CHECK(p->skin > 0 && p->skin <= 1, "skin", p->skin, "in (0, 1]", "sigma");
    RANGE_CHECK(p->max_overlap > 0 && p->max_overlap <= 0.2, "max_overlap", p->max_overlap, "in (0, 0.2]", "sigma");
    RANGE_CHECK(p->T_absorb >= 0, "T_absorb", p->T_absorb, ">= 0", "m (sigma f)^2");
    RANGE_CHECK(p->contact == VB_DEM_CONTACT_VIBRO || p->contact == VB_DEM_CONTACT_LAMMPS, "contact", p->contact,
                "0 (vibro) or 1 (lammps)", "");
    RANGE_CHECK(p->threads >= 0 && p->threads <= 1024, "threads", p->threads, "in [0, 1024] (0 = all cores)", "");
    if (p->A == 0 && p->v_tc == 0 && p->dt == 0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.A = 0 with dem.v_tc = 0 and dem.dt = 0: the contact time is taken at the "
                          "peak plate speed 2 pi A, which is 0; set dem.v_tc > 0 (sigma f) or dem.dt > 0 (drive periods)");
    double L = sqrt(M_PI * (double)p->N / (4.0 * p->phi));
    if (L < 3.0 * (1.0 + p->skin))
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.N = %ld with dem.phi = %g gives a box side L = %g sigma: must be >= 3 (1 + dem.skin) "
                          "= %g sigma for the periodic cell grid (raise dem.N or lower dem.phi)",
                          p->N, p->phi, L, 3.0 * (1.0 + p->skin));
    if (p->phi > DEM_RSA_PHI_MAX && p->phi > vb_dem_phi_max(p->N))
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.phi = %.15g with dem.N = %ld: must be at most %.6f for this N (the densest lattice "
                          "start of N grains in the square periodic box; more grains reach 0.8)",
                          p->phi, p->N, floor(vb_dem_phi_max(p->N) * 1e6) / 1e6);
    /* the time step of vb_dem_create: t_c / dt_per_tc, t_c the Hertz contact time at v_tc */
    double v_tc = p->v_tc > 0 ? p->v_tc : TWO_PI * p->A;
    if (v_tc > 0 && p->dt == 0) {
        /* as vb_dem_create, in reduced units (SI products of tiny sizes and speeds underflow) */
        double Estar = p->E / (2.0 * (1.0 - p->nu * p->nu)) / (p->m * p->f * p->f / p->sigma);
        double tc = vb_dem_hertz_time(0.5, 0.25, Estar, v_tc); /* drive periods */
        double tc_s = tc / p->f;
        if (!(tc <= 1.0))
            return vb_err_set(err, VB_ERR_INPUT,
                              "dem.sigma = %g m, dem.m = %g kg, dem.E = %g Pa, dem.f = %g Hz: a grain-grain contact "
                              "lasts t_c = %.3g s (Hertz, at the peak plate speed 2 pi A f), %.3g drive periods; must "
                              "be at most one period (stiffer or larger grains, or a lower dem.f)",
                              p->sigma, p->m, p->E, p->f, tc_s, tc);
        if (!(p->dt_per_tc / tc <= 2e9))
            return vb_err_set(err, VB_ERR_INPUT,
                              "dem.f = %g Hz with dem.A = %g sigma: the time step t_c / dem.dt_per_tc gives %.3g steps "
                              "per drive period (t_c = %.3g s, the Hertz contact time at the peak plate speed 2 pi A f "
                              "= %.3g m/s; the period 1/f = %.3g s); at most 2e9: raise dem.A or dem.f",
                              p->f, p->A, p->dt_per_tc / tc, tc_s, v_tc * p->sigma * p->f, 1.0 / p->f);
    }
    return VB_OK;
}

int vb_dem_params_validate(const vb_dem_params *p, vb_err *err) {
    vb_err_clear(err);
    return validate(p, err);
}

/* ---------------------------------------------------------------- memory */

static int pairs_reserve(dem_pairs *P, size_t cap) {
    if (cap <= P->cap) return 0;
    cap = cap < 64 ? 64 : cap + cap / 2;
    int **ip[] = {&P->i, &P->j};
    for (int k = 0; k < 2; k++) {
        int *q = realloc(*ip[k], cap * sizeof **ip[k]);
        if (!q) return -1;
        *ip[k] = q;
    }
    double **dp[] = {&P->sx, &P->sy, &P->hx, &P->hy, &P->hz, &P->fx, &P->fy, &P->fz, &P->tx, &P->ty, &P->tz};
    for (size_t k = 0; k < sizeof dp / sizeof dp[0]; k++) {
        double *q = realloc(*dp[k], cap * sizeof(double));
        if (!q) return -1;
        *dp[k] = q;
    }
    unsigned char *c = realloc(P->c, cap);
    if (!c) return -1;
    P->c = c;
    c = realloc(P->overlap, cap);
    if (!c) return -1;
    P->overlap = c;
    P->cap = cap;
    return 0;
}

static void pairs_free(dem_pairs *P) {
    free(P->i); free(P->j); free(P->sx); free(P->sy); free(P->hx); free(P->hy); free(P->hz);
    free(P->fx); free(P->fy); free(P->fz); free(P->tx); free(P->ty); free(P->tz); free(P->c);
    free(P->overlap);
    free(P->goff);
    memset(P, 0, sizeof *P);
}

/* Deep copy of the pair list (dst grows as needed). */
static int pairs_copy(dem_pairs *dst, const dem_pairs *src) {
    if (pairs_reserve(dst, src->n) != 0) return -1;
    size_t n = src->n;
    dst->n = n;
    if (n == 0) return 0;
    memcpy(dst->i, src->i, n * sizeof(int));
    memcpy(dst->j, src->j, n * sizeof(int));
    const double *s[] = {src->sx, src->sy, src->hx, src->hy, src->hz, src->fx, src->fy, src->fz, src->tx, src->ty, src->tz};
    double *d[] = {dst->sx, dst->sy, dst->hx, dst->hy, dst->hz, dst->fx, dst->fy, dst->fz, dst->tx, dst->ty, dst->tz};
    for (size_t k = 0; k < sizeof s / sizeof s[0]; k++) memcpy(d[k], s[k], n * sizeof(double));
    memcpy(dst->c, src->c, n);
    dst->n = n;
    return 0;
}

static void bind_fields(vb_dem *w) {
    double *b = w->g_block;
    size_t n = w->fs;
    double **f[G_NFIELDS] = {&w->x, &w->y, &w->z, &w->vx, &w->vy, &w->vz, &w->wx, &w->wy, &w->wz,
                             &w->awx, &w->awy, &w->awz, &w->twx, &w->twy, &w->twz, &w->x0, &w->y0,
                             &w->sfx, &w->sfy, &w->scx, &w->scy, &w->pvx, &w->pvy, &w->pvz,
                             &w->pwx, &w->pwy, &w->pwz};
    for (int k = 0; k < G_NFIELDS; k++) *f[k] = b + (size_t)k * n;
}

/* ---------------------------------------------------------------- neighbour list */

/* A thread's candidate pairs of a build, in grain order. Returns -1 when out of memory. */
static int slot_pair_push(dem_slot *ts, int i, int j, double sx, double sy) {
    if (ts->pn == ts->pcap) {
        size_t cap = ts->pcap < 256 ? 256 : ts->pcap + ts->pcap / 2;
        int *pi = realloc(ts->pi, cap * sizeof *pi);
        if (!pi) return -1;
        ts->pi = pi;
        int *pj = realloc(ts->pj, cap * sizeof *pj);
        if (!pj) return -1;
        ts->pj = pj;
        double *px = realloc(ts->psx, cap * sizeof *px);
        if (!px) return -1;
        ts->psx = px;
        double *py = realloc(ts->psy, cap * sizeof *py);
        if (!py) return -1;
        ts->psy = py;
        ts->pcap = cap;
    }
    ts->pi[ts->pn] = i;
    ts->pj[ts->pn] = j;
    ts->psx[ts->pn] = sx;
    ts->psy[ts->pn] = sy;
    ts->pn++;
    return 0;
}

static inline void team_barrier(dem_barrier *b);
static inline void team_barrier_serial(dem_barrier *b);

/* Pairs (i, j), j > i, of grain i (at xi, yi) with the grains of cell-order positions [q0, q1)
 * within rc2 in x-y, minimum image (positions in [0, L), L >= 3 rc), pushed in position order;
 * sorted: position q holds grain q, so the range starts past i. */
static inline void search_range(const vb_dem *w, dem_slot *ts, size_t i, double xi, double yi, int q0, int q1,
                                int sorted, double rc2) {
    const double L = w->L, hL = 0.5 * L;
    if (sorted && q0 <= (int)i) q0 = (int)i + 1;
    for (int q = q0; q < q1; q++) {
        int j = sorted ? q : w->cell_list[q];
        if ((size_t)j <= i) continue;
        /* nearest image: positions are in [0, L), so dx0 is in (-L, L); at |dx0| = L / 2 exactly
         * the pair is far beyond the cut-off either way */
        double dx0 = xi - w->x[j], dy0 = yi - w->y[j];
        double sx = dx0 > hL ? -L : (dx0 < -hL ? L : 0.0);
        double sy = dy0 > hL ? -L : (dy0 < -hL ? L : 0.0);
        double dx = dx0 + sx, dy = dy0 + sy;
        if (dx * dx + dy * dy >= rc2) continue;
        if (slot_pair_push(ts, (int)i, j, sx, sy) != 0) ts->rb_fail = 1;
    }
}

/* Build the pair list from scratch (positions wrapped into [0, L)), carrying the contact state
 * (history, contact flag) of pairs that are in contact now. Run by every thread of a team
 * (tid of nt, its barrier bar) or by one (0, 1, NULL). Stages: thread 0 saves the contacts,
 * wraps and bins the grains (counting sort) and renumbers them; the threads permute the grain
 * fields (a share of the fields each) and search the pairs of their grain ranges; thread 0
 * joins the ranges' pairs in grain order (the list is the same for any thread count) and
 * restores the contacts. Returns -1 when out of memory (on thread 0; the other threads see it
 * through J->rebuild_fail after the caller's barrier). */
static int rebuild_team(vb_dem *w, int tid, int nt, dem_barrier *bar) {
    const size_t n = w->n;
    const double L = w->L;
    dem_pairs *P = &w->pairs;
    dem_rebuild *R = &w->rb;
    const int nc = w->nc;
    const double inv_cs = nc / L;

    if (tid == 0) {
        R->fail = 0;
        /* re-sort at the first build and then every DEM_SORT_EVERY builds: between two builds a
         * grain moves at most skin / 2, so the order decays slowly and a sort at every build
         * (a gather of every field) would cost more than the locality it restores */
        R->sort = w->p.sort && (w->rebuilds == 0 || w->rebuilds - R->last_sort >= DEM_SORT_EVERY);
        if (R->sort) R->last_sort = w->rebuilds;
        /* Save the contacts of the old list (i < j, grouped by i). */
        size_t nold = 0;
        for (size_t k = 0; k < P->n; k++) nold += P->c[k] != 0;
        if (nold > R->cap) {
            int *oi = realloc(R->oi, 2 * nold * sizeof *oi);
            double *oh = oi ? realloc(R->oh, 3 * nold * sizeof *oh) : NULL;
            if (oi) R->oi = oi;
            if (oh) R->oh = oh;
            if (!oi || !oh) R->fail = 1;
            else R->cap = nold;
        }
        R->nold = R->fail ? 0 : nold;
        int *oi = R->oi;
        double *oh = R->oh;
        size_t q = 0;
        for (size_t k = 0; k < P->n && !R->fail; k++) {
            if (!P->c[k]) continue;
            oi[2 * q] = P->i[k];
            oi[2 * q + 1] = P->j[k];
            oh[3 * q] = P->hx[k];
            oh[3 * q + 1] = P->hy[k];
            oh[3 * q + 2] = P->hz[k];
            q++;
        }

        /* Wrap into the box and bin into cells (counting sort, cell order = grain order within). */
        for (size_t i = 0; i < n; i++) {
            w->x[i] -= L * floor(w->x[i] / L);
            w->y[i] -= L * floor(w->y[i] / L);
            if (w->x[i] >= L) w->x[i] = 0; /* floor() round-off at the upper edge */
            if (w->y[i] >= L) w->y[i] = 0;
            w->x0[i] = w->x[i];
            w->y0[i] = w->y[i];
        }
        int ncell = nc * nc;
        int *fill = w->cell_fill;
        memset(w->cell_start, 0, (size_t)(ncell + 1) * sizeof(int));
        for (size_t i = 0; i < n; i++) {
            int cx = (int)(w->x[i] * inv_cs), cy = (int)(w->y[i] * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            w->cell_start[cy * nc + cx + 1]++;
        }
        for (int c = 0; c < ncell; c++) w->cell_start[c + 1] += w->cell_start[c];
        memcpy(fill, w->cell_start, (size_t)ncell * sizeof *fill);
        for (size_t i = 0; i < n; i++) {
            int cx = (int)(w->x[i] * inv_cs), cy = (int)(w->y[i] * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            w->cell_list[fill[cy * nc + cx]++] = (int)i;
        }

        /* The new numbering (new index q holds old grain cell_list[q]): id / slot maps, and the
         * saved contacts in it, i < j (the history is that of i relative to j: it changes sign
         * when the two swap). The fields follow below. */
        if (R->sort) {
            const int *perm = w->cell_list;
            int *inv = w->sort_i, *nid = w->sort_i + n;
            for (size_t k = 0; k < n; k++) {
                inv[perm[k]] = (int)k;
                nid[k] = w->id[perm[k]];
            }
            memcpy(w->id, nid, n * sizeof(int));
            for (size_t k = 0; k < n; k++) w->slot[w->id[k]] = (int)k;
            for (size_t k = 0; k < R->nold; k++) {
                int a = inv[oi[2 * k]], b = inv[oi[2 * k + 1]];
                if (a > b) {
                    int t = a;
                    a = b;
                    b = t;
                    oh[3 * k] = -oh[3 * k];
                    oh[3 * k + 1] = -oh[3 * k + 1];
                    oh[3 * k + 2] = -oh[3 * k + 2];
                }
                oi[2 * k] = a;
                oi[2 * k + 1] = b;
            }
        }
    }
    team_barrier_serial(bar);
    if (R->fail) return tid == 0 ? -1 : 0;

    /* Re-sort the grain fields (and the byte arrays wall, touch, busy) into cell order: a
     * share of the fields per thread, each with its own scratch. */
    if (R->sort) {
        const int *perm = w->cell_list;
        double *sd = w->sort_d + (size_t)tid * n;
        for (int f = tid; f < G_NFIELDS + 3; f += nt) {
            if (f < G_NFIELDS) {
                double *base = w->g_block + (size_t)f * w->fs;
                for (size_t q = 0; q < n; q++) sd[q] = base[perm[q]];
                memcpy(base, sd, n * sizeof(double));
            } else {
                unsigned char *bytes = f == G_NFIELDS ? w->wall : f == G_NFIELDS + 1 ? w->touch : w->busy;
                unsigned char *bs = (unsigned char *)sd;
                for (size_t q = 0; q < n; q++) bs[q] = bytes[perm[q]];
                memcpy(bytes, bs, n);
            }
        }
        team_barrier(bar);
    }

    /* Pairs i < j within rc in x-y (minimum image: L >= 3 rc) of this thread's grains. */
    {
        dem_slot *ts = &w->slots[tid];
        ts->pn = 0;
        ts->rb_fail = 0;
        const double rc = 1.0 + w->p.skin, rc2 = rc * rc;
        const int sorted = R->sort; /* grain q is the q-th in cell order: j = q, j > i from i + 1 */
        size_t g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
        for (size_t i = g0; i < g1 && !ts->rb_fail; i++) {
            double xi = w->x[i], yi = w->y[i];
            int cx = (int)(xi * inv_cs), cy = (int)(yi * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            for (int oy = -1; oy <= 1; oy++) {
                int ccy = cy + oy;
                ccy = ccy < 0 ? ccy + nc : (ccy >= nc ? ccy - nc : ccy);
                const int *cs = w->cell_start + (size_t)ccy * (size_t)nc;
                if (cx >= 1 && cx <= nc - 2) {
                    /* the three cells of the row are consecutive in cell order: one range */
                    search_range(w, ts, i, xi, yi, cs[cx - 1], cs[cx + 2], sorted, rc2);
                } else {
                    for (int ox = -1; ox <= 1; ox++) {
                        int ccx = cx + ox;
                        ccx = ccx < 0 ? ccx + nc : (ccx >= nc ? ccx - nc : ccx);
                        search_range(w, ts, i, xi, yi, cs[ccx], cs[ccx + 1], sorted, rc2);
                    }
                }
            }
        }
    }
    team_barrier(bar);
    if (tid != 0) return 0;

    /* Join the ranges' pairs in thread (= grain) order. */
    size_t np = 0;
    for (int t = 0; t < nt; t++) {
        if (w->slots[t].rb_fail) return -1;
        np += w->slots[t].pn;
    }
    if (pairs_reserve(P, np) != 0) return -1;
    size_t k0 = 0;
    for (int t = 0; t < nt; t++) {
        const dem_slot *ts = &w->slots[t];
        if (ts->pn == 0) continue; /* (its arrays may not exist yet) */
        memcpy(P->i + k0, ts->pi, ts->pn * sizeof(int));
        memcpy(P->j + k0, ts->pj, ts->pn * sizeof(int));
        memcpy(P->sx + k0, ts->psx, ts->pn * sizeof(double));
        memcpy(P->sy + k0, ts->psy, ts->pn * sizeof(double));
        k0 += ts->pn;
    }
    if (np > 0) {
        double *zero[] = {P->hx, P->hy, P->hz, P->fx, P->fy, P->fz, P->tx, P->ty, P->tz};
        for (size_t f = 0; f < sizeof zero / sizeof zero[0]; f++) memset(zero[f], 0, np * sizeof(double));
        memset(P->c, 0, np);
    }
    P->n = np;

    /* Per-grain start of its i-segment, to find the old contacts. */
    if (!P->goff && !(P->goff = malloc((n + 1) * sizeof *P->goff))) return -1;
    memset(P->goff, 0, (n + 1) * sizeof(int));
    for (size_t k = 0; k < np; k++) P->goff[P->i[k] + 1]++;
    for (size_t i = 0; i < n; i++) P->goff[i + 1] += P->goff[i];
    for (size_t q = 0; q < R->nold; q++) {
        int i = R->oi[2 * q], j = R->oi[2 * q + 1];
        for (int k = P->goff[i]; k < P->goff[i + 1]; k++) {
            if (P->j[k] != j) continue;
            P->c[k] = 1;
            P->hx[k] = R->oh[3 * q];
            P->hy[k] = R->oh[3 * q + 1];
            P->hz[k] = R->oh[3 * q + 2];
            break;
        }
    }
    w->rebuilds++;
    return 0;
}

/* The build outside the team (creation, set_grain). */
static int rebuild(vb_dem *w) { return rebuild_team(w, 0, 1, NULL); }

/* ---------------------------------------------------------------- kernels */

/* Time since the interpolated start of a contact found with overlap d at approach speed v_a:
 * the tangential spring of a fresh contact has only grown for that long (at most dt). */
static inline double contact_age(double d, double v_a, double dt) {
    return v_a > 0 && d < v_a * dt ? d / v_a : dt;
}

/* Plate contact of grain i (s = +1 floor, normal +z; s = -1 ceiling, normal -z) with overlap d,
 * plate velocity vw; adds to the acceleration a and angular acceleration al and updates the
 * spring (hx, hy). Returns the approach speed (predicted full-step), sigma f. */
static inline double plate_contact(const vb_dem *w, size_t i, double s, double d, double vw, int onset,
                                 double *hx, double *hy, double a[3], double al[3]) {
    double sd = sqrt(d);
    /* separation speed along the normal from the predicted full-step velocity */
    double vn = s * (((w->vz[i] + w->pvz[i]) - w->hgdt) - vw);
    int fresh = onset && w->onset && !w->lmp;
    double qd = fresh ? vb_dem_onset_mean(d, -vn, w->dt) : sqrt(sd);
    double Fn = w->K_gw * d * sd - w->G_gw * qd * vn;
    if (Fn < 0 && !w->lmp) Fn = 0; /* LAMMPS (no limit_damping): the damping may pull */
    a[2] += s * Fn;
    if (w->tan_gw) {
        /* contact point at -s R z: its velocity is v + omega x (-s R z); the spring grows with
         * the half-step slip (midpoint rule), the damping sees the predicted full-step slip */
        double vtx = w->vx[i] - s * GRAIN_R * w->wy[i];
        double vty = w->vy[i] + s * GRAIN_R * w->wx[i];
        double ptx = (w->vx[i] + w->pvx[i]) - s * GRAIN_R * (w->wy[i] + w->pwy[i]);
        double pty = (w->vy[i] + w->pvy[i]) + s * GRAIN_R * (w->wx[i] + w->pwx[i]);
        double dt = fresh ? contact_age(d, -vn, w->dt) : w->dt;
        double ex = *hx + vtx * dt, ey = *hy + vty * dt;
        double kt = w->T_gw * sd, et = w->G_gw * qd;
        double Fx = -kt * ex - et * ptx, Fy = -kt * ey - et * pty;
        double F2 = Fx * Fx + Fy * Fy, lim = w->mu_gw * fabs(Fn);
        if (F2 > lim * lim) {
            double sc = lim / sqrt(F2);
            Fx *= sc;
            Fy *= sc;
            ex = -(Fx + et * ptx) / kt;
            ey = -(Fy + et * pty) / kt;
        }
        *hx = ex;
        *hy = ey;
        a[0] += Fx;
        a[1] += Fy;
        /* torque (-s R z) x F */
        al[0] += s * GRAIN_R * Fy * INV_INERTIA;
        al[1] -= s * GRAIN_R * Fx * INV_INERTIA;
    }
    return -vn;
}

static inline void mark_busy(vb_dem *w, size_t i, dem_slot *ts) {
    if (!w->busy[i]) {
        w->busy[i] = 1;
        ts->bl[ts->nbl++] = (int)i;
    }
}

/* Plate forces on grain i at the current position (plate at zb moving at vw): the wall
 * acceleration goes to aw / tw (zero beforehand) and the grain joins the thread's busy list.
 * Records an overlap beyond max_overlap in ts. */
static void plate_grain(vb_dem *w, size_t i, double zb, double vw, dem_slot *ts) {
    double z = w->z[i];
    double a[3] = {0, 0, 0}, al[3] = {0, 0, 0};
    double df = GRAIN_R - (z - zb);
    double dc = GRAIN_R - (zb + w->h - z);
    unsigned char ws = w->wall[i];
    int bad = BAD_NONE;
    double bval = 0;
    if (df > 0) {
        if (df > w->max_ov) {
            bad = BAD_FLOOR;
            bval = df;
        }
        int onset = !(ws & W_FLOOR);
        ts->nimp_floor += onset;
        ws |= W_FLOOR;
        double va = plate_contact(w, i, 1.0, df, vw, onset, &w->sfx[i], &w->sfy[i], a, al);
        /* checked at the onset only: the speed of a contact only drops while it lasts */
        if (onset && w->onset && va > w->vmax_gw && bad == BAD_NONE) {
            bad = BAD_FAST_FLOOR;
            bval = va;
        }
    } else if (ws & W_FLOOR) {
        ws &= (unsigned char)~W_FLOOR;
        w->sfx[i] = w->sfy[i] = 0;
    }
    if (dc > 0) {
        if (dc > w->max_ov) {
            bad = BAD_CEIL;
            bval = dc;
        }
        int onset = !(ws & W_CEIL);
        ts->nimp_ceil += onset;
        ws |= W_CEIL;
        double va = plate_contact(w, i, -1.0, dc, vw, onset, &w->scx[i], &w->scy[i], a, al);
        if (onset && w->onset && va > w->vmax_gw && bad == BAD_NONE) {
            bad = BAD_FAST_CEIL;
            bval = va;
        }
    } else if (ws & W_CEIL) {
        ws &= (unsigned char)~W_CEIL;
        w->scx[i] = w->scy[i] = 0;
    }
    w->wall[i] = ws;
    if (ws) {
        w->touch[i] |= ws;
        w->awx[i] = a[0];
        w->awy[i] = a[1];
        w->awz[i] = a[2];
        if (w->rot) {
            w->twx[i] = al[0];
            w->twy[i] = al[1];
        }
        mark_busy(w, i, ts);
    }
    if (bad != BAD_NONE && (long)i < ts->bad) {
        ts->bad = (long)i;
        ts->bad_kind = bad;
        ts->bad_val = bval;
    }
}

/* Pair k at the current positions, half-step velocities and predicted full-step velocities:
 * contact force into the pair buffers; returns 1 when in contact. */
static inline int pair_force(vb_dem *w, size_t k, dem_slot *ts) {
    dem_pairs *P = &w->pairs;
    int i = P->i[k], j = P->j[k];
    double dx = w->x[i] - w->x[j] + P->sx[k];
    double dy = w->y[i] - w->y[j] + P->sy[k];
    double dz = w->z[i] - w->z[j];
    double r2 = dx * dx + dy * dy + dz * dz;
    if (r2 >= 1.0) {
        if (P->c[k]) {
            P->c[k] = 0;
            P->hx[k] = P->hy[k] = P->hz[k] = 0;
        }
        return 0;
    }
    double r = sqrt(r2);
    double d = 1.0 - r;
    if (!(d <= w->max_ov)) {
        /* the step fails: no force, so that r = 0 (coincident centres) is never divided by */
        if ((long)k < ts->bad) {
            ts->bad = (long)k;
            ts->bad_kind = BAD_PAIR;
            ts->bad_val = d;
        }
        return 0;
    }
    double inv = 1.0 / r; /* r >= 1 - max_overlap >= 0.8 */
    double nx = dx * inv, ny = dy * inv, nz = dz * inv; /* from j to i */
    int onset = !P->c[k];
    if (onset) {
        P->c[k] = 1;
        ts->ncoll++;
    }
    double vrx = w->vx[i] - w->vx[j], vry = w->vy[i] - w->vy[j], vrz = w->vz[i] - w->vz[j];
    /* predicted full-step relative velocity (gravity's share cancels between the grains) */
    double prx = (w->vx[i] + w->pvx[i]) - (w->vx[j] + w->pvx[j]);
    double pry = (w->vy[i] + w->pvy[i]) - (w->vy[j] + w->pvy[j]);
    double prz = (w->vz[i] + w->pvz[i]) - (w->vz[j] + w->pvz[j]);
    double vn = prx * nx + pry * ny + prz * nz;
    double sd = sqrt(d);
    int first = onset && w->onset, fresh = first && !w->lmp;
    if (first && -vn > w->vmax_gg && (long)k < ts->bad) {
        /* checked at the onset only: the speed of a contact only drops while it lasts */
        ts->bad = (long)k;
        ts->bad_kind = BAD_FAST_PAIR;
        ts->bad_val = -vn;
    }
    double qd = fresh ? vb_dem_onset_mean(d, -vn, w->dt) : sqrt(sd);
    double Fn = w->K_gg * d * sd - w->G_gg * qd * vn;
    if (Fn < 0 && !w->lmp) Fn = 0; /* LAMMPS (no limit_damping): the damping may pull */
    double fx = Fn * nx, fy = Fn * ny, fz = Fn * nz;
    double tx = 0, ty = 0, tz = 0;
    if (w->tan_gg) {
        /* contact-point relative velocity: v_i - v_j - R (w_i + w_j) x n, at the half step (the
         * spring increment, midpoint rule) and predicted at the full step (the damping) */
        double sx = w->wx[i] + w->wx[j], sy = w->wy[i] + w->wy[j], sz = w->wz[i] + w->wz[j];
        double cx = sy * nz - sz * ny, cy = sz * nx - sx * nz, cz = sx * ny - sy * nx;
        double ux = vrx - GRAIN_R * cx, uy = vry - GRAIN_R * cy, uz = vrz - GRAIN_R * cz;
        double un = ux * nx + uy * ny + uz * nz;
        double vtx = ux - un * nx, vty = uy - un * ny, vtz = uz - un * nz;
        double qx = (w->wx[i] + w->pwx[i]) + (w->wx[j] + w->pwx[j]);
        double qy = (w->wy[i] + w->pwy[i]) + (w->wy[j] + w->pwy[j]);
        double qz = (w->wz[i] + w->pwz[i]) + (w->wz[j] + w->pwz[j]);
        double qcx = qy * nz - qz * ny, qcy = qz * nx - qx * nz, qcz = qx * ny - qy * nx;
        double px = prx - GRAIN_R * qcx, py = pry - GRAIN_R * qcy, pz = prz - GRAIN_R * qcz;
        double pn = px * nx + py * ny + pz * nz;
        double ptx = px - pn * nx, pty = py - pn * ny, ptz = pz - pn * nz;
        /* spring: rotate into the current tangent plane keeping its length, then accumulate
         * (LAMMPS: only when the normal part's force exceeds 1e-10 of the Coulomb limit) */
        double kt = w->T_gg * sd, et = w->G_gg * qd;
        double ex = P->hx[k], ey = P->hy[k], ez = P->hz[k];
        double e2 = ex * ex + ey * ey + ez * ez;
        double en = e2 > 0 ? ex * nx + ey * ny + ez * nz : 0;
        if (e2 > 0 && (!w->lmp || fabs(en) * kt > 1e-10 * w->mu_gg * fabs(Fn))) {
            ex -= en * nx;
            ey -= en * ny;
            ez -= en * nz;
            double p2 = ex * ex + ey * ey + ez * ez;
            if (p2 > 0) {
                double sc = sqrt(e2 / p2);
                ex *= sc;
                ey *= sc;
                ez *= sc;
            }
        }
        double dt = fresh ? contact_age(d, -vn, w->dt) : w->dt;
        ex += vtx * dt;
        ey += vty * dt;
        ez += vtz * dt;
        double Fx = -kt * ex - et * ptx, Fy = -kt * ey - et * pty, Fz = -kt * ez - et * ptz;
        double F2 = Fx * Fx + Fy * Fy + Fz * Fz, lim = w->mu_gg * fabs(Fn);
        if (F2 > lim * lim) {
            double sc = F2 > 0 ? lim / sqrt(F2) : 0;
            Fx *= sc;
            Fy *= sc;
            Fz *= sc;
            ex = -(Fx + et * ptx) / kt;
            ey = -(Fy + et * pty) / kt;
            ez = -(Fz + et * ptz) / kt;
        }
        P->hx[k] = ex;
        P->hy[k] = ey;
        P->hz[k] = ez;
        fx += Fx;
        fy += Fy;
        fz += Fz;
        /* torque on i: (-R n) x F_t; on j: (R n) x (-F_t), the same (LAMMPS: the lever is the
         * distance to the middle of the overlap, R - d/2) */
        double lev = w->lmp ? GRAIN_R - 0.5 * d : GRAIN_R;
        tx = -lev * (ny * Fz - nz * Fy) * INV_INERTIA;
        ty = -lev * (nz * Fx - nx * Fz) * INV_INERTIA;
        tz = -lev * (nx * Fy - ny * Fx) * INV_INERTIA;
    }
    P->fx[k] = fx;
    P->fy[k] = fy;
    P->fz[k] = fz;
    P->tx[k] = tx;
    P->ty[k] = ty;
    P->tz[k] = tz;
    return 1;
}

static inline void plate_at(const vb_dem *w, long step, double *zb, double *vw) {
    /* exact phase: the argument is reduced with integers, so it stays exact over long runs */
    double ph = TWO_PI * (double)(step % w->spp) / (double)w->spp;
    *zb = w->A * sin(ph);
    *vw = TWO_PI * w->A * cos(ph);
}

/* Full-step accelerations (gravity, plates, pairs in pair order) into a (6 n: ax ay az, then
 * angular accelerations). */
static void total_accel(const vb_dem *w, double *a) {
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
    if (pairs_copy(&c->pairs, &w->pairs) != 0) return -1;
    c->step = w->step;
    c->ncoll = w->ncoll;
    c->nimp_floor = w->nimp_floor;
    c->nimp_ceil = w->nimp_ceil;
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
    if (pairs_copy(&w->pairs, &c->pairs) != 0) return -1;
    w->step = c->step;
    w->ncoll = c->ncoll;
    w->nimp_floor = c->nimp_floor;
    w->nimp_ceil = c->nimp_ceil;
    return 0;
}

/* ---------------------------------------------------------------- stepping */

/* Per-thread buffers: active-contact list (capacity: the pair list's) and busy list (n). */
static int slots_reserve(vb_dem *w) {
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
static void forces_in_place(vb_dem *w) {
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
static int shift_velocities(vb_dem *w, double sign) {
    size_t n = w->n;
    double *a = malloc(6 * n * sizeof *a);
    if (!a) return -1;
    total_accel(w, a);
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
    return 0;
}

/* Runaway or non-finite velocity or spin of grain i (half-step values): its largest component
 * (sigma f; spins as the surface speed R w) when beyond w->vlim, else 0. */
static double runaway_speed(const vb_dem *w, size_t i) {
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
        double v = runaway_speed(w, i);
        if (v != 0) {
            *kind = BAD_VEL;
            *val = v;
            return (long)i;
        }
    }
    return -1;
}

/* Gravity kick and drift of n grains (the arrays start at the first); near[i]: grain i touches a
 * plate (z below zlo or above zhi) or touched one at the last step (wall[i]); *moved: one moved beyond
 * sqrt(lim2) from its list position; *esc: one left the band |z - zmid| < zlim or has a velocity
 * component beyond vlim (or NaN, which fails every comparison: z alone would miss a horizontal
 * overflow, which the periodic wrap hides). A function of its own so that the restrict
 * parameters let the compiler vectorise the loop (block-scope restrict pointers do not: eight
 * arrays need more run-time alias checks than it makes). */
static void drift(double *restrict x, double *restrict y, double *restrict z, const double *restrict vx,
                  const double *restrict vy, double *restrict vz, const double *restrict x0, const double *restrict y0,
                  const unsigned char *restrict wall, unsigned char *restrict near, size_t n, double gdt, double dt,
                  double lim2, double zmid, double zlim, double vlim, double zlo, double zhi, int *moved, int *esc) {
    int mv = 0, es = 0;
    for (size_t i = 0; i < n; i++) {
        double v = vz[i] - gdt;
        vz[i] = v;
        double xn = x[i] + vx[i] * dt, yn = y[i] + vy[i] * dt, zn = z[i] + v * dt;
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

/* Add pair k's terms to grain g, its i (side = 1: + the force) or its j (side = -1: - the force;
 * the torque is the same for both, equal spheres). */
static inline void pair_term(vb_dem *w, const dem_pairs *P, int k, size_t g, int side, dem_slot *ts) {
    if (side > 0) {
        w->awx[g] += P->fx[k];
        w->awy[g] += P->fy[k];
        w->awz[g] += P->fz[k];
    } else {
        w->awx[g] -= P->fx[k];
        w->awy[g] -= P->fy[k];
        w->awz[g] -= P->fz[k];
    }
    w->twx[g] += P->tx[k];
    w->twy[g] += P->ty[k];
    w->twz[g] += P->tz[k];
    mark_busy(w, g, ts);
}

/* One thread's share of the per-grain phase of a step: kicks with the contact accelerations
 * of the previous step (plates first, then pairs in pair order), gravity kick, drift, plate
 * forces at the new positions. Returns DEM_FLAG_* bits. */
static int grain_phase(vb_dem *w, dem_slot *ts, size_t g0, size_t g1, double zb, double vw, double zlim) {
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
            if (j >= g0 && j < g1) pair_term(w, P, k, j, -1, ts);
        }
    }
    for (size_t q = 0; q < ts->nact; q++) {
        int k = ts->act[q];
        size_t j = (size_t)P->j[k];
        pair_term(w, P, k, (size_t)P->i[k], 1, ts);
        if (j < g1) pair_term(w, P, k, j, -1, ts);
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
        drift(w->x + g0, w->y + g0, w->z + g0, w->vx + g0, w->vy + g0, w->vz + g0, w->x0 + g0, w->y0 + g0, w->wall + g0,
              w->near + g0, g1 - g0, gdt, dt, lim2, zmid, zlim, w->vlim, zlo, zhi, &moved, &esc);
        if (w->rot && ts->spin_all) {
            spin_bad |= spin_runaway(w->wx + g0, w->wy + g0, w->wz + g0, g1 - g0, w->vlim / GRAIN_R);
            ts->spin_all = 0;
        }
        esc |= spin_bad;
    }
    /* plate forces where a grain touches a plate or just left one: a few grains in a hundred,
     * found eight flags at a time */
    {
        const unsigned char *near = w->near;
        size_t i = g0;
        for (; i < g1 && (i & 7); i++)
            if (near[i]) plate_grain(w, i, zb, vw, ts);
        for (; i < g1; i += 8) {
            uint64_t m;
            memcpy(&m, near + i, 8);
            if (!m) continue;
            for (size_t q = i; q < i + 8 && q < g1; q++)
                if (near[q]) plate_grain(w, q, zb, vw, ts);
        }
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
static void pair_range(vb_dem *w, int tid) {
    dem_slot *ts = &w->slots[tid];
    const int nt = w->nthreads;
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

static void chunk_lists(vb_dem *w, int tid) {
    int nt = w->nthreads;
    dem_slot *ts = &w->slots[tid];
    size_t n = w->n, g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
    pair_range(w, tid);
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

/* ---------------------------------------------------------------- barrier */

/* Barrier of the step loop. OpenMP's own barrier spins (libgomp: up to GOMP_SPINCOUNT, 3e5
 * polls by default unless OMP_WAIT_POLICY=passive) before it sleeps; on a machine with more
 * runnable threads than cores the spinning thread holds a core its partner needs, and a step
 * of a few tens of microseconds then costs a scheduler time slice (measured: 2 threads at
 * N = 1000 ran 20-40x slower than 1). A sleeping thread is no better when the cores are free:
 * a futex wake-up costs ~10-50 us on a virtual machine, longer than a whole step of a small
 * cell. So this one polls for an adaptive time budget (time-stamp-counter ticks, within
 * [BARRIER_SPIN_MIN, BARRIER_SPIN_MAX]: ~0.3 us to ~1 ms) and then sleeps on a futex (Linux;
 * elsewhere it yields). The budget follows the waits it sees: a wait that ended in the second
 * half of the polling, or a sleep shorter than twice the budget (more polling would have caught
 * it), doubles it; a longer sleep (the partner had no core) halves it. Waits for a serial stage
 * use barrier_wait_serial instead.
 * With idle cores the barrier therefore never sleeps; with more threads than cores it polls only
 * briefly. Generation counting: the last thread to arrive resets the count and bumps the
 * generation; sequentially consistent atomics order the sleeper count against the generation
 * (no lost wake-up), and the generation's release / acquire publishes every write made before
 * the barrier. The budget is a heuristic only: it changes timing, never results. */
#define BARRIER_SPIN_MIN 1000LL
#define BARRIER_SPIN_START 200000LL
#define BARRIER_SPIN_MAX 4000000LL

static inline long long spin_clock(void) {
#if defined(__x86_64__) || defined(__i386__)
    return (long long)__builtin_ia32_rdtsc();
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
#endif
}

static void barrier_init(dem_barrier *b, int n) {
    atomic_init(&b->count, 0);
    atomic_init(&b->gen, 0u);
    atomic_init(&b->sleepers, 0);
    atomic_init(&b->spin, BARRIER_SPIN_START);
    b->n = n;
}

static inline void cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static inline void spin_budget_set(dem_barrier *b, long long v) {
    if (v < BARRIER_SPIN_MIN) v = BARRIER_SPIN_MIN;
    if (v > BARRIER_SPIN_MAX) v = BARRIER_SPIN_MAX;
    atomic_store_explicit(&b->spin, v, memory_order_relaxed);
}

/* Arrive at the barrier: 1 for the last thread (it has released the others), else 0 with the
 * generation to wait for the end of in *g. */
static inline int barrier_arrive(dem_barrier *b, unsigned *g) {
    *g = atomic_load(&b->gen);
    if (atomic_fetch_add(&b->count, 1) != b->n - 1) return 0;
    atomic_store(&b->count, 0);
    atomic_fetch_add(&b->gen, 1u);
    if (atomic_load(&b->sleepers) > 0) {
#ifdef __linux__
        syscall(SYS_futex, (unsigned *)&b->gen, FUTEX_WAKE_PRIVATE, INT_MAX, NULL, NULL, 0);
#endif
    }
    return 1;
}

/* Sleep until generation g ends. */
static void barrier_sleep(dem_barrier *b, unsigned g) {
    atomic_fetch_add(&b->sleepers, 1);
    while (atomic_load(&b->gen) == g) {
#ifdef __linux__
        syscall(SYS_futex, (unsigned *)&b->gen, FUTEX_WAIT_PRIVATE, g, NULL, NULL, 0);
#else
        sched_yield();
#endif
    }
    atomic_fetch_sub(&b->sleepers, 1);
}

static void barrier_wait(dem_barrier *b) {
    unsigned g;
    if (b->n <= 1 || barrier_arrive(b, &g)) return;
    long long budget = atomic_load_explicit(&b->spin, memory_order_relaxed);
    long long t0 = spin_clock(), el = 0;
    for (unsigned k = 0;; k++) {
        if (atomic_load_explicit(&b->gen, memory_order_acquire) != g) {
            if (2 * el > budget) spin_budget_set(b, 2 * budget);
            return;
        }
        cpu_relax();
        if ((k & 7) == 7) {
            el = spin_clock() - t0;
            if (el > budget) break;
        }
    }
    barrier_sleep(b, g);
    spin_budget_set(b, spin_clock() - t0 < 2 * budget ? 2 * budget : budget / 2);
}

/* The barrier around a serial stage (thread 0 alone builds part of the neighbour list, tens of
 * microseconds): its waits are long but not a sign of a missing core, so they neither train the
 * budget nor start with a futex sleep (whose wake-up costs as much as the wait). The waiters
 * poll and yield the processor between polls (a thread that shares a core with its partner then
 * lets it run), up to BARRIER_SPIN_MAX ticks, then sleep. */
static void barrier_wait_serial(dem_barrier *b) {
    unsigned g;
    if (b->n <= 1 || barrier_arrive(b, &g)) return;
    long long t0 = spin_clock();
    for (unsigned k = 0;; k++) {
        if (atomic_load_explicit(&b->gen, memory_order_acquire) != g) return;
        if (k < 64) {
            cpu_relax();
        } else {
            sched_yield();
            if (spin_clock() - t0 > BARRIER_SPIN_MAX) break;
        }
    }
    barrier_sleep(b, g);
}

/* The team's barrier; none for a team of one. */
static inline void team_barrier(dem_barrier *b) {
    if (b) barrier_wait(b);
}

/* The same after a serial stage. */
static inline void team_barrier_serial(dem_barrier *b) {
    if (b) barrier_wait_serial(b);
}

/* The step loop of one chunk, run by thread tid of the team (all w->nthreads threads run it
 * together; the job's inputs and outputs are in w->job). Two barriers per step (positions
 * complete before the pair forces; pair forces complete before the kicks) and one at the end
 * (the job is done when every thread is past it). Every flag read after a barrier is written by
 * its owner only after the next barrier, so all threads take the same branch. */
static void team_body(vb_dem *w, int tid) {
    dem_job *J = &w->job;
    dem_barrier *bar = w->nthreads > 1 ? &w->pool.bar : NULL;
    const int nt = w->nthreads;
    const size_t n = w->n;
    const double zlim = J->zlim;
    dem_slot *ts = &w->slots[tid];
    size_t g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
    chunk_lists(w, tid);
    team_barrier(bar);
    const long nsteps = J->nsteps, step0 = w->step;
    long s = 0;
    for (; s < nsteps; s++) {
        long stepn = step0 + s + 1;
        double zb, vw;
        plate_at(w, stepn, &zb, &vw);
        ts->flag = grain_phase(w, ts, g0, g1, zb, vw, zlim);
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
            int rc = rebuild_team(w, tid, nt, bar);
            if (tid == 0 && (rc != 0 || slots_reserve(w) != 0)) {
                J->fail = 1;
                J->rebuild_fail = 1;
            }
            team_barrier_serial(bar); /* thread 0 joined the pair list alone */
            if (J->rebuild_fail) break;
            if (w->rb.sort) chunk_lists(w, tid); /* the grains were renumbered: the lists again */
            else pair_range(w, tid);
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

/* ---------------------------------------------------------------- thread pool */

/* Worker threads 1 .. nthreads-1 live as long as the cell and sleep on a futex between chunks.
 * (An OpenMP parallel region per chunk made libgomp's idle workers spin for up to
 * GOMP_SPINCOUNT between regions, milliseconds of a core per region; with the observables
 * stopping the run 32 times a period that doubled the CPU time of a 2-thread run.) */
static void futex_wait_u(_Atomic unsigned *a, unsigned v) {
#ifdef __linux__
    syscall(SYS_futex, (unsigned *)a, FUTEX_WAIT_PRIVATE, v, NULL, NULL, 0);
#else
    (void)a;
    (void)v;
    sched_yield();
#endif
}

static void futex_wake_u(_Atomic unsigned *a) {
#ifdef __linux__
    syscall(SYS_futex, (unsigned *)a, FUTEX_WAKE_PRIVATE, INT_MAX, NULL, NULL, 0);
#else
    (void)a;
#endif
}

typedef struct dem_worker_arg {
    vb_dem *w;
    int tid;
} dem_worker_arg;

static void *worker_main(void *arg) {
    dem_worker_arg *a = arg;
    vb_dem *w = a->w;
    int tid = a->tid;
    dem_pool *pl = &w->pool;
    unsigned seen = 0;
    for (;;) {
        unsigned j;
        int budget = atomic_load_explicit(&pl->bar.spin, memory_order_relaxed), k = 0;
        while ((j = atomic_load(&pl->job)) == seen) {
            if (k < budget) {
                k++;
                cpu_relax();
            } else {
                futex_wait_u(&pl->job, seen);
            }
        }
        seen = j;
        if (atomic_load(&pl->quit)) return NULL;
        team_body(w, tid);
    }
}

/* Start the workers (nthreads - 1). On failure the cell runs with the threads started so far
 * plus the calling thread. */
static void pool_start(vb_dem *w) {
    dem_pool *pl = &w->pool;
    atomic_init(&pl->job, 0u);
    atomic_init(&pl->quit, 0);
    int want = w->nthreads - 1;
    pl->th = calloc((size_t)(want > 0 ? want : 1), sizeof *pl->th);
    pl->args = calloc((size_t)(want > 0 ? want : 1), sizeof(dem_worker_arg));
    pl->nworkers = 0;
    if (!pl->th || !pl->args) want = 0;
    for (int t = 0; t < want; t++) {
        dem_worker_arg *a = &((dem_worker_arg *)pl->args)[t];
        a->w = w;
        a->tid = t + 1;
        if (pthread_create(&pl->th[t], NULL, worker_main, a) != 0) break;
        pl->nworkers++;
    }
    if (pl->nworkers < want)
        vb_log(VB_LOG_WARN, "DEM: started %d of %d worker threads; running with %d threads", pl->nworkers, want,
               pl->nworkers + 1);
    w->nthreads = pl->nworkers + 1;
    barrier_init(&pl->bar, w->nthreads);
}

static void pool_stop(vb_dem *w) {
    dem_pool *pl = &w->pool;
    if (pl->nworkers > 0) {
        atomic_store(&pl->quit, 1);
        atomic_fetch_add(&pl->job, 1u);
        futex_wake_u(&pl->job);
        for (int t = 0; t < pl->nworkers; t++) pthread_join(pl->th[t], NULL);
    }
    free(pl->th);
    free(pl->args);
    memset(pl, 0, sizeof *pl);
}

/* Run nsteps steps with the team of w->nthreads threads (the pool's workers and the calling
 * thread). Returns VB_OK or VB_ERR_RUNTIME (err filled). */
static int run_chunk_team(vb_dem *w, long nsteps, vb_err *err) {
    int nt = w->nthreads;
    if (slots_reserve(w) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    for (int t = 0; t < nt; t++) w->slots[t].bad = LONG_MAX;
    dem_job *J = &w->job;
    memset(J, 0, sizeof *J);
    J->nsteps = nsteps;
    J->zlim = 0.5 * w->h + 0.5; /* centre beyond a plate's surface plus a radius: escaped */
    J->fail_kind = BAD_NONE;
    if (nt > 1) {
        /* publish the job (seq_cst increment after the plain writes above) and wake the workers */
        atomic_fetch_add(&w->pool.job, 1u);
        futex_wake_u(&w->pool.job);
    }
    team_body(w, 0);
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
    long since_ck = 0;
    while (nsteps > 0) {
        if (vb_cancel_requested())
            return vb_err_set(err, VB_ERR_CANCEL, "DEM run interrupted at step %ld (t = %.6f periods)", w->step,
                              vb_dem_time(w));
        long c = nsteps < CHUNK_STEPS ? nsteps : CHUNK_STEPS;
        int st = run_chunk(w, c, err);
        if (st != VB_OK) return st;
        nsteps -= c;
        since_ck += c;
        if (since_ck >= w->spp && nsteps > 0) {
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

/* ---------------------------------------------------------------- create / destroy */

vb_dem *vb_dem_create(const vb_dem_params *p, vb_err *err) {
    vb_err_clear(err);
    if (validate(p, err) != VB_OK) return NULL;

    /* Reduced units: length sigma, time 1/f, mass m. Stress unit m f^2 / sigma. */
    double stress = p->m * p->f * p->f / p->sigma;
    double Estar = p->E / (2.0 * (1.0 - p->nu * p->nu)) / stress;
    double Gmod = p->E / (2.0 * (1.0 + p->nu)) / stress;
    double Gstar = Gmod / (2.0 * (2.0 - p->nu));
    double R_gg = 0.25, R_gw = 0.5, m_gg = 0.5, m_gw = 1.0;
    double K_gg = 4.0 / 3.0 * Estar * sqrt(R_gg), K_gw = 4.0 / 3.0 * Estar * sqrt(R_gw);
    int lmp = p->contact == VB_DEM_CONTACT_LAMMPS;
    /* LAMMPS' fix wall/gran granular (29Sep2021): E* of the wall E / (2 (1 - nu)) and Mindlin
     * stiffness coefficient E (2 - nu) (1 + nu) / 4 (its own formulas, not the grain-grain ones,
     * which match the material values; measured from lmp's forces, docs/dem_lammps.md) */
    double Estar_w = lmp ? p->E / (2.0 * (1.0 - p->nu)) / stress : Estar;
    double kt_w = lmp ? p->E * (2.0 - p->nu) * (1.0 + p->nu) / 4.0 / stress : 8.0 * Gstar;
    if (lmp) K_gw = 4.0 / 3.0 * Estar_w * sqrt(R_gw);

    double v_tc = p->v_tc > 0 ? p->v_tc : TWO_PI * p->A;
    long spp;
    double tc_gg = 0, tc_gw = 0;
    if (v_tc > 0) {
        tc_gg = vb_dem_hertz_time(m_gg, R_gg, Estar, v_tc); /* periods (reduced units) */
        tc_gw = vb_dem_hertz_time(m_gw, R_gw, Estar, v_tc);
    }
    if (p->dt > 0) {
        spp = (long)ceil(1.0 / p->dt - 1e-9);
        if (v_tc > 0 && 1.0 / (double)spp > tc_gg / DT_PER_TC_MIN) {
            vb_err_set(err, VB_ERR_INPUT,
                       "dem.dt = %g periods: must be <= t_c / 10 = %g periods (t_c = %g s, the Hertz contact time at "
                       "%g sigma f; the leapfrog needs >= 10 steps per contact)",
                       p->dt, tc_gg / DT_PER_TC_MIN, tc_gg / p->f, v_tc);
            return NULL;
        }
    } else {
        spp = (long)ceil(p->dt_per_tc / tc_gg);
    }
    if (spp < 1 || spp > 2000000000L) {
        vb_err_set(err, VB_ERR_INPUT, "dem: %ld steps per period: must be in [1, 2e9] (check dem.E, dem.dt_per_tc)", spp);
        return NULL;
    }

    vb_dem *w = aligned_alloc(64, (sizeof *w + 63) / 64 * 64);
    if (w) memset(w, 0, sizeof *w);
    if (!w) {
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    w->p = *p;
    w->n = (size_t)p->N;
    w->L = sqrt(M_PI * (double)p->N / (4.0 * p->phi));
    w->h = p->h;
    w->A = p->A;
    w->g = p->g / (p->sigma * p->f * p->f);
    w->spp = spp;
    w->dt = 1.0 / (double)spp;
    w->lmp = lmp;
    w->hgdt = lmp ? 0.0 : 0.5 * w->g * w->dt;
    w->onset = 1;
    w->K_gg = K_gg;
    w->K_gw = K_gw;
    w->T_gg = 8.0 * Gstar * sqrt(R_gg);
    w->T_gw = kt_w * sqrt(R_gw);
    w->mu_gg = p->mu_gg;
    w->mu_gw = p->mu_gw;
    w->inv_I = INV_INERTIA;
    w->max_ov = p->max_overlap;
    /* Hertz contact time in steps at v_ref and the impact speeds that make it
     * DEM_MIN_CONTACT_STEPS: t_c(v) = t_c(v_ref) (v_ref / v)^(1/5); v_ref = v_tc, or any speed
     * when v_tc is 0 (the limit does not depend on it). */
    w->v_ref = v_tc > 0 ? v_tc : 1.0;
    w->nref_gg = vb_dem_hertz_time(m_gg, R_gg, Estar, w->v_ref) / w->dt;
    w->nref_gw = vb_dem_hertz_time(m_gw, R_gw, Estar, w->v_ref) / w->dt;
    w->vmax_gg = w->v_ref * pow(w->nref_gg / DEM_MIN_CONTACT_STEPS, 5);
    w->vmax_gw = w->v_ref * pow(w->nref_gw / DEM_MIN_CONTACT_STEPS, 5);
    /* a grain moving a radius per step passes contacts unseen: no physical state gets there
     * (the impact limit above stops contacts long before) */
    w->vlim = GRAIN_R / w->dt;
    w->tan_gg = p->mu_gg > 0;
    w->tan_gw = p->mu_gw > 0;
    w->rot = w->tan_gg || w->tan_gw;
#ifdef _OPENMP
    if (p->threads > 0) {
        w->nthreads = p->threads;
    } else {
        /* automatic: the cores other processes leave idle (1-minute load average), but at least
         * AUTO_GRAINS_PER_THREAD grains each: a step of a small cell is not much longer than the
         * two barriers and the cache-line transfers at the strip edges that a second thread
         * costs per step, and those depend on where the machine places the two cores. Measured
         * on the 2-core test machine at a core-to-core round trip of 150 ns: 2 threads give
         * 1.05x / 1.15x / 1.96x one thread at N = 2000 / 4000 / 8000; at 590 ns, 0.84x / 0.93x /
         * 1.07x / 1.31x at N = 3000 / 5000 / 6000 / 8000. So cells under 6000 grains get one
         * thread (threads beyond the idle cores wait for time slices at every barrier; results
         * do not depend on the count, only the speed does) */
        long by_size = p->N / AUTO_GRAINS_PER_THREAD;
        if (by_size < 1) by_size = 1;
        int maxt = omp_get_max_threads();
        double load;
        if (getloadavg(&load, 1) == 1 && load >= 0) {
            double idle = floor((double)omp_get_num_procs() - load + 0.5);
            if (idle < (double)maxt) maxt = idle < 1 ? 1 : (int)idle;
        }
        w->nthreads = by_size < maxt ? (int)by_size : maxt;
    }
#else
    w->nthreads = 1;
#endif

    /* Damping calibrated at the engine's dimensionless step dtau = dt / t0 (dem_contact.c). */
    double e_meas_gg = 1, e_meas_gw = 1, c_gg = 0, c_gw = 0;
    if (lmp) {
        e_meas_gg = e_meas_gw = -1; /* not calibrated: LAMMPS' own fit (below) */
    } else if (v_tc > 0) {
        double t0_gg = pow(m_gg * v_tc * v_tc / K_gg, 0.4) / v_tc;
        double t0_gw = pow(m_gw * v_tc * v_tc / K_gw, 0.4) / v_tc;
        c_gg = vb_dem_damping_for_restitution(p->e_gg, w->dt / t0_gg, &e_meas_gg);
        c_gw = vb_dem_damping_for_restitution(p->e_gw, w->dt / t0_gw, &e_meas_gw);
    } else {
        c_gg = vb_dem_damping_for_restitution(p->e_gg, 0, &e_meas_gg);
        c_gw = vb_dem_damping_for_restitution(p->e_gw, 0, &e_meas_gw);
    }
    if (lmp) {
        /* LAMMPS' fit of the damping to e; the restitution it gives is LAMMPS' (not e) */
        c_gg = vb_dem_tsuji_lammps(p->e_gg);
        c_gw = vb_dem_tsuji_lammps(p->e_gw);
    }
    w->G_gg = c_gg * sqrt(m_gg * K_gg);
    w->G_gw = c_gw * sqrt(m_gw * K_gw);

    w->info.dt = w->dt;
    w->info.dt_s = w->dt / p->f;
    w->info.tc_gg = tc_gg / p->f;
    w->info.tc_gw = tc_gw / p->f;
    w->info.v_tc = v_tc;
    w->info.damp_gg = c_gg;
    w->info.damp_gw = c_gw;
    w->info.K_gw = K_gw;
    w->info.e_gg_meas = e_meas_gg;
    w->info.e_gw_meas = e_meas_gw;
    w->info.box = w->L;
    w->info.steps_per_period = spp;
    w->info.rotation = w->rot;

    w->nc = (int)floor(w->L / (1.0 + p->skin));
    /* field stride: whole cache lines, and a same-index pair of neighbouring fields not a
     * multiple of 4 KiB apart (loads that alias earlier stores in the low 12 address bits wait
     * for them: measured 1.5x slower drift loops at such strides) */
    w->fs = (w->n + 7) / 8 * 8;
    if ((w->fs * 8) % 4096 < 512 || (w->fs * 8) % 4096 > 4096 - 512) w->fs += 64;
    w->g_block = calloc((size_t)G_NFIELDS * w->fs, sizeof(double));
    w->wall = calloc(w->n, 1);
    w->touch = calloc(w->n, 1);
    w->busy = calloc(w->n, 1);
    w->near = calloc(w->n + 8, 1); /* (+8: whole words at the end of the scan) */
    w->cell_start = malloc(((size_t)w->nc * (size_t)w->nc + 1) * sizeof(int));
    w->cell_list = malloc(w->n * sizeof(int));
    w->slots = aligned_alloc(64, (size_t)w->nthreads * sizeof(dem_slot)); /* sizeof is a multiple of 64 */
    if (w->slots) memset(w->slots, 0, (size_t)w->nthreads * sizeof(dem_slot));
    w->id = malloc(w->n * sizeof(int));
    w->slot = malloc(w->n * sizeof(int));
    w->sort_d = malloc((size_t)w->nthreads * w->n * sizeof(double));
    w->cell_fill = malloc((size_t)w->nc * (size_t)w->nc * sizeof(int));
    w->sort_i = malloc(2 * w->n * sizeof(int));
    if (!w->g_block || !w->wall || !w->touch || !w->busy || !w->cell_start || !w->cell_list || !w->slots ||
        !w->id || !w->slot || !w->sort_d || !w->sort_i || !w->cell_fill) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for %zu grains", (size_t)p->N);
        return NULL;
    }
    bind_fields(w);
    for (size_t q = 0; q < w->n; q++) w->id[q] = w->slot[q] = (int)q;
    if (w->nthreads > 1) pool_start(w);

    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!rng) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    gsl_rng_set(rng, (unsigned long)p->seed);
    int st = dem_init_state(w, rng, err);
    gsl_rng_free(rng);
    if (st != VB_OK) {
        vb_dem_destroy(w);
        return NULL;
    }
    if (rebuild(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the neighbour list");
        return NULL;
    }
    w->rebuilds = 0;
    if (slots_reserve(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    forces_in_place(w);
    if (shift_velocities(w, -1.0) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    return w;
}

void vb_dem_destroy(vb_dem *w) {
    if (!w) return;
    pool_stop(w);
    free(w->g_block);
    free(w->wall);
    free(w->touch);
    free(w->cell_start);
    free(w->cell_list);
    free(w->busy);
    free(w->near);
    free(w->id);
    free(w->slot);
    free(w->sort_d);
    free(w->sort_i);
    free(w->cell_fill);
    free(w->rb.oi);
    free(w->rb.oh);
    if (w->slots)
        for (int t = 0; t < w->nthreads; t++) {
            free(w->slots[t].pi);
            free(w->slots[t].pj);
            free(w->slots[t].psx);
            free(w->slots[t].psy);
            free(w->slots[t].act);
            free(w->slots[t].xact);
            free(w->slots[t].bl);
            free(w->slots[t].pl);
        }
    free(w->slots);
    pairs_free(&w->pairs);
    free(w->ck.g);
    free(w->ck.wall);
    free(w->ck.touch);
    free(w->ck.id);
    pairs_free(&w->ck.pairs);
    free(w);
}

/* ---------------------------------------------------------------- accessors */

double vb_dem_time(const vb_dem *w) { return (double)w->step / (double)w->spp; }
long vb_dem_steps(const vb_dem *w) { return w->step; }
long vb_dem_steps_per_period(const vb_dem *w) { return w->spp; }
size_t vb_dem_n(const vb_dem *w) { return w->n; }
double vb_dem_box(const vb_dem *w) { return w->L; }
int vb_dem_threads(const vb_dem *w) { return w->nthreads; }
double vb_dem_floor(const vb_dem *w) {
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    return zb;
}
void vb_dem_get_info(const vb_dem *w, vb_dem_info *info) { *info = w->info; }

/* Full-step velocities and spins of every grain, v(t) = v(t - dt/2) + a(t) dt / 2, into a
 * malloc'd array of 6 n (vx, vy, vz, wx, wy, wz blocks); NULL when out of memory. */
static double *full_velocities(const vb_dem *w) {
    size_t n = w->n;
    double *a = malloc(6 * n * sizeof *a);
    if (!a) return NULL;
    total_accel(w, a);
    double h = 0.5 * w->dt;
    const double *v[6] = {w->vx, w->vy, w->vz, w->wx, w->wy, w->wz};
    for (int c = 0; c < 6; c++) {
        double *ac = a + (size_t)c * n;
        for (size_t i = 0; i < n; i++) ac[i] = v[c][i] + (c < 3 || w->rot ? h * ac[i] : 0);
    }
    return a;
}

/* Grain stored at i from the full-step velocities v of full_velocities. */
static void grain_at(const vb_dem *w, const double *v, size_t i, vb_dem_grain *gr) {
    size_t n = w->n;
    gr->x = w->x[i];
    gr->y = w->y[i];
    gr->z = w->z[i];
    gr->vx = v[i];
    gr->vy = v[n + i];
    gr->vz = v[2 * n + i];
    gr->wx = v[3 * n + i];
    gr->wy = v[4 * n + i];
    gr->wz = v[5 * n + i];
}

int vb_dem_get_grain(const vb_dem *w, size_t gid, vb_dem_grain *gr) {
    if (gid >= w->n) return -1;
    double *v = full_velocities(w);
    if (!v) return -1;
    grain_at(w, v, (size_t)w->slot[gid], gr);
    free(v);
    return 0;
}

int vb_dem_get_grains(const vb_dem *w, vb_dem_grain *g) {
    double *v = full_velocities(w);
    if (!v) return -1;
    for (size_t i = 0; i < w->n; i++) grain_at(w, v, i, &g[w->id[i]]);
    free(v);
    return 0;
}

int vb_dem_set_grain(vb_dem *w, size_t gid, const vb_dem_grain *gr, vb_err *err) {
    if (gid >= w->n) return vb_err_set(err, VB_ERR_INPUT, "DEM set_grain: index %zu: must be < N = %zu", gid, w->n);
    size_t i = (size_t)w->slot[gid]; /* where the grain is stored */
    double vals[] = {gr->x, gr->y, gr->z, gr->vx, gr->vy, gr->vz, gr->wx, gr->wy, gr->wz};
    for (size_t k = 0; k < sizeof vals / sizeof vals[0]; k++)
        if (!isfinite(vals[k])) return vb_err_set(err, VB_ERR_INPUT, "DEM set_grain: component %zu is not finite", k);
    /* the new position must pass the step's overlap checks (a grain on another's centre has no
     * contact normal); checked before anything changes */
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    double df = GRAIN_R - (gr->z - zb), dc = GRAIN_R - (zb + w->h - gr->z);
    if (df > w->max_ov || dc > w->max_ov)
        return vb_err_set(err, VB_ERR_INPUT,
                          "DEM set_grain: grain %zu at z = %g sigma overlaps the %s plate (at z = %g sigma) by %.4g "
                          "sigma > dem.max_overlap = %g sigma",
                          gid, gr->z, df > w->max_ov ? "bottom" : "top", df > w->max_ov ? zb : zb + w->h,
                          df > w->max_ov ? df : dc, w->max_ov);
    long worst = -1;
    double dworst = w->max_ov;
    for (size_t j = 0; j < w->n; j++) {
        if (j == i) continue;
        double dx = gr->x - w->x[j], dy = gr->y - w->y[j], dz = gr->z - w->z[j];
        dx -= w->L * round(dx / w->L); /* nearest periodic image */
        dy -= w->L * round(dy / w->L);
        double d = 1.0 - sqrt(dx * dx + dy * dy + dz * dz);
        if (d > dworst) {
            dworst = d;
            worst = (long)j;
        }
    }
    if (worst >= 0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "DEM set_grain: grain %zu at (%g, %g, %g) sigma overlaps grain %ld by %.4g sigma > "
                          "dem.max_overlap = %g sigma",
                          gid, gr->x, gr->y, gr->z, (long)w->id[worst], dworst, w->max_ov);
    /* back to full-step velocities, change the grain, rebuild, recompute forces, back to half steps */
    if (shift_velocities(w, 1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    w->x[i] = gr->x;
    w->y[i] = gr->y;
    w->z[i] = gr->z;
    w->vx[i] = gr->vx;
    w->vy[i] = gr->vy;
    w->vz[i] = gr->vz;
    w->wx[i] = w->rot ? gr->wx : 0;
    w->wy[i] = w->rot ? gr->wy : 0;
    w->wz[i] = w->rot ? gr->wz : 0;
    w->sfx[i] = w->sfy[i] = w->scx[i] = w->scy[i] = 0;
    w->wall[i] = 0;
    for (size_t k = 0; k < w->pairs.n; k++)
        if (w->pairs.i[k] == (int)i || w->pairs.j[k] == (int)i) {
            w->pairs.c[k] = 0;
            w->pairs.hx[k] = w->pairs.hy[k] = w->pairs.hz[k] = 0;
        }
    if (rebuild(w) != 0 || slots_reserve(w) != 0)
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the neighbour list");
    forces_in_place(w);
    if (shift_velocities(w, -1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    return VB_OK;
}

int vb_dem_set_step(vb_dem *w, long step, vb_err *err) {
    if (step < 0) return vb_err_set(err, VB_ERR_INPUT, "DEM set_step: step = %ld: must be >= 0", step);
    double zb, vw;
    plate_at(w, step, &zb, &vw);
    for (size_t i = 0; i < w->n; i++) {
        double df = GRAIN_R - (w->z[i] - zb), dc = GRAIN_R - (zb + w->h - w->z[i]);
        if (df > w->max_ov || dc > w->max_ov)
            return vb_err_set(err, VB_ERR_INPUT,
                              "DEM set_step: step = %ld puts the plates at z = %g sigma: grain %d (z = %g sigma) would "
                              "overlap one by %.4g sigma > dem.max_overlap = %g sigma",
                              step, zb, w->id[i], w->z[i], df > dc ? df : dc, w->max_ov);
    }
    if (shift_velocities(w, 1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    w->step = step;
    forces_in_place(w);
    if (shift_velocities(w, -1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    return VB_OK;
}

static double mean_square(const vb_dem *w, int c0, int c1) {
    double *v = full_velocities(w);
    if (!v) return NAN;
    size_t n = w->n;
    double s = 0;
    for (int c = c0; c <= c1; c++)
        for (size_t i = 0; i < n; i++) s += v[(size_t)c * n + i] * v[(size_t)c * n + i];
    free(v);
    return s / (double)n;
}

double vb_dem_temperature(const vb_dem *w) { return 0.5 * mean_square(w, 0, 1); }
double vb_dem_vertical_energy(const vb_dem *w) { return 0.5 * mean_square(w, 2, 2); }

double vb_dem_total_energy(const vb_dem *w) {
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    double *v = full_velocities(w);
    if (!v) return NAN;
    size_t n = w->n;
    double e = 0;
    for (size_t i = 0; i < n; i++) {
        double s = 0, r = 0;
        for (int c = 0; c < 3; c++) s += v[(size_t)c * n + i] * v[(size_t)c * n + i];
        for (int c = 3; c < 6; c++) r += v[(size_t)c * n + i] * v[(size_t)c * n + i];
        e += 0.5 * s + 0.5 / INV_INERTIA * r + w->g * w->z[i];
        double df = GRAIN_R - (w->z[i] - zb), dc = GRAIN_R - (zb + w->h - w->z[i]);
        if (df > 0) e += 0.4 * w->K_gw * df * df * sqrt(df);
        if (dc > 0) e += 0.4 * w->K_gw * dc * dc * sqrt(dc);
    }
    free(v);
    const dem_pairs *P = &w->pairs;
    for (size_t k = 0; k < P->n; k++) {
        int i = P->i[k], j = P->j[k];
        double dx = w->x[i] - w->x[j] + P->sx[k], dy = w->y[i] - w->y[j] + P->sy[k], dz = w->z[i] - w->z[j];
        double r = sqrt(dx * dx + dy * dy + dz * dz);
        if (r < 1.0) {
            double d = 1.0 - r;
            e += 0.4 * w->K_gg * d * d * sqrt(d);
        }
    }
    return e;
}

void vb_dem_get_counts(const vb_dem *w, vb_dem_counts *c) {
    memset(c, 0, sizeof *c);
    for (size_t k = 0; k < w->pairs.n; k++) c->contacts_gg += w->pairs.c[k] != 0;
    for (size_t i = 0; i < w->n; i++) {
        c->contacts_floor += (w->wall[i] & W_FLOOR) != 0;
        c->contacts_ceil += (w->wall[i] & W_CEIL) != 0;
    }
    c->collisions_gg = w->ncoll;
    c->impacts_floor = w->nimp_floor;
    c->impacts_ceil = w->nimp_ceil;
    c->rebuilds = w->rebuilds;
    c->pairs = w->pairs.n;
}

void vb_dem_touch_fractions(vb_dem *w, double *floor_frac, double *ceil_frac) {
    long nf = 0, nc = 0;
    for (size_t i = 0; i < w->n; i++) {
        nf += (w->touch[i] & W_FLOOR) != 0;
        nc += (w->touch[i] & W_CEIL) != 0;
        w->touch[i] = w->wall[i];
    }
    if (floor_frac) *floor_frac = (double)nf / (double)w->n;
    if (ceil_frac) *ceil_frac = (double)nc / (double)w->n;
}

int vb_dem_fill_frame(const vb_dem *w, vb_frame *f) {
    if (f->cap < w->n || !f->x) {
        vb_frame *tmp = vb_frame_create(w->n);
        if (!tmp) return -1;
        tmp->n = w->n;
        if (vb_frame_copy(f, tmp) != 0) {
            vb_frame_destroy(tmp);
            return -1;
        }
        vb_frame_destroy(tmp);
    }
    f->kind = VB_FRAME_DEM;
    f->n = w->n;
    f->t = vb_dem_time(w);
    f->lx = f->ly = w->L;
    f->h = w->h;
    f->z_floor = vb_dem_floor(w);
    f->sigma = 1.0;
    f->phi = w->p.phi;
    f->tau_s = 0;
    double *v = full_velocities(w);
    if (!v) return -1;
    double s = 0, L = w->L;
    size_t n = w->n;
    for (size_t i = 0; i < n; i++) {
        size_t o = (size_t)w->id[i]; /* frames list the grains by the caller's index */
        double x = w->x[i] - L * floor(w->x[i] / L), y = w->y[i] - L * floor(w->y[i] / L);
        f->x[o] = x < L ? x : 0;
        f->y[o] = y < L ? y : 0;
        f->z[o] = w->z[i];
        f->vx[o] = v[i];
        f->vy[o] = v[n + i];
        f->vz[o] = v[2 * n + i];
        f->phase[o] = 0;
        f->since[o] = 0;
        s += v[i] * v[i] + v[n + i] * v[n + i];
    }
    free(v);
    f->T = 0.5 * s / (double)w->n;
    f->has_phase = 0;
    f->has_since = 0;
    return 0;
}

/* ---------------------------------------------------------------- snapshots */

/* Snapshot layout: a tag with the version, sizeof(vb_dem_params) and the parameters, then the
 * dynamical state. Everything else is derived from the parameters by vb_dem_create or rebuilt
 * at the start of every chunk (the per-thread lists, busy marks, scratch; the rollback
 * checkpoint is taken at the start of every vb_dem_step). */
#define DEM_SNAP_TAG "vibro-dem-snapshot " VB_VERSION_STRING

static void snap_longs(vb_bytes *b, const vb_dem *w) {
    long v[6] = {w->step, w->ncoll, w->nimp_floor, w->nimp_ceil, w->rebuilds, w->rb.last_sort};
    vb_bytes_put(b, v, sizeof v);
}

int vb_dem_snapshot(const vb_dem *w, vb_bytes *b, vb_err *err) {
    char tag[64] = {0};
    snprintf(tag, sizeof tag, "%s", DEM_SNAP_TAG);
    uint64_t hdr[3] = {sizeof(vb_dem_params), (uint64_t)w->n, (uint64_t)w->fs};
    vb_bytes_put(b, tag, sizeof tag);
    vb_bytes_put(b, hdr, sizeof hdr);
    vb_bytes_put(b, &w->p, sizeof w->p);
    snap_longs(b, w);
    vb_bytes_put(b, w->g_block, (size_t)G_NFIELDS * w->fs * sizeof(double));
    vb_bytes_put(b, w->wall, w->n);
    vb_bytes_put(b, w->touch, w->n);
    vb_bytes_put(b, w->id, w->n * sizeof(int));
    const dem_pairs *P = &w->pairs;
    uint64_t np = P->n;
    vb_bytes_put(b, &np, sizeof np);
    vb_bytes_put(b, P->i, P->n * sizeof(int));
    vb_bytes_put(b, P->j, P->n * sizeof(int));
    const double *d[] = {P->sx, P->sy, P->hx, P->hy, P->hz, P->fx, P->fy, P->fz, P->tx, P->ty, P->tz};
    for (size_t k = 0; k < sizeof d / sizeof d[0]; k++) vb_bytes_put(b, d[k], P->n * sizeof(double));
    vb_bytes_put(b, P->c, P->n);
    return b->fail ? vb_err_set(err, VB_ERR_RUNTIME, "DEM snapshot: out of memory") : VB_OK;
}

int vb_dem_snapshot_params(const vb_bytes *b, vb_dem_params *p, vb_err *err) {
    vb_bytes v = vb_bytes_view(b->p, b->n);
    char tag[64];
    uint64_t hdr[3];
    if (vb_bytes_get(&v, tag, sizeof tag) || memcmp(tag, DEM_SNAP_TAG, sizeof DEM_SNAP_TAG) != 0 ||
        vb_bytes_get(&v, hdr, sizeof hdr) || hdr[0] != sizeof *p || vb_bytes_get(&v, p, sizeof *p))
        return vb_err_set(err, VB_ERR_INPUT, "DEM restore: not a DEM snapshot of vibro %s", VB_VERSION_STRING);
    return VB_OK;
}

vb_dem *vb_dem_restore(vb_bytes *b, int threads, vb_err *err) {
    vb_err_clear(err);
    char tag[64];
    uint64_t hdr[3];
    vb_dem_params p;
    if (vb_bytes_get(b, tag, sizeof tag) || memcmp(tag, DEM_SNAP_TAG, sizeof DEM_SNAP_TAG) != 0 ||
        vb_bytes_get(b, hdr, sizeof hdr) || hdr[0] != sizeof p || vb_bytes_get(b, &p, sizeof p)) {
        vb_err_set(err, VB_ERR_INPUT, "DEM restore: not a DEM snapshot of vibro %s", VB_VERSION_STRING);
        return NULL;
    }
    p.threads = threads;
    vb_dem *w = vb_dem_create(&p, err);
    if (!w) return NULL;
    long v[6];
    uint64_t np = 0;
    int bad = hdr[1] != (uint64_t)w->n || hdr[2] != (uint64_t)w->fs || vb_bytes_get(b, v, sizeof v) ||
              vb_bytes_get(b, w->g_block, (size_t)G_NFIELDS * w->fs * sizeof(double)) ||
              vb_bytes_get(b, w->wall, w->n) || vb_bytes_get(b, w->touch, w->n) ||
              vb_bytes_get(b, w->id, w->n * sizeof(int)) || vb_bytes_get(b, &np, sizeof np);
    dem_pairs *P = &w->pairs;
    if (!bad && (np > b->n || pairs_reserve(P, (size_t)np) != 0)) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM restore: out of memory for %llu pairs", (unsigned long long)np);
        return NULL;
    }
    if (!bad) {
        P->n = (size_t)np;
        double *d[] = {P->sx, P->sy, P->hx, P->hy, P->hz, P->fx, P->fy, P->fz, P->tx, P->ty, P->tz};
        bad = vb_bytes_get(b, P->i, P->n * sizeof(int)) || vb_bytes_get(b, P->j, P->n * sizeof(int));
        for (size_t k = 0; k < sizeof d / sizeof d[0] && !bad; k++) bad = vb_bytes_get(b, d[k], P->n * sizeof(double));
        bad = bad || vb_bytes_get(b, P->c, P->n);
    }
    if (bad) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "DEM restore: the snapshot is truncated or does not match its parameters");
        return NULL;
    }
    w->step = v[0];
    w->ncoll = v[1];
    w->nimp_floor = v[2];
    w->nimp_ceil = v[3];
    w->rebuilds = v[4];
    w->rb.last_sort = v[5];
    /* the grain ids must be a permutation of 0..n-1 and the pairs' grains in range: a snapshot
     * that passed its checksum but was made up must not send the engine outside its arrays */
    for (size_t q = 0; q < w->n; q++) w->slot[q] = -1;
    for (size_t q = 0; q < w->n && !bad; q++) {
        int id = w->id[q];
        bad = id < 0 || (size_t)id >= w->n || w->slot[id] != -1;
        if (!bad) w->slot[id] = (int)q;
    }
    for (size_t k = 0; k < P->n && !bad; k++)
        bad = P->i[k] < 0 || (size_t)P->i[k] >= w->n || P->j[k] < 0 || (size_t)P->j[k] >= w->n;
    if (bad || w->step < 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "DEM restore: the snapshot's grain indices are out of range or repeated");
        return NULL;
    }
    memset(w->busy, 0, w->n);
    if (slots_reserve(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM restore: out of memory");
        return NULL;
    }
    return w;
}

uint64_t vb_dem_hash(const vb_dem *w) {
    uint64_t h = VB_HASH_INIT;
    for (int f = 0; f < G_NFIELDS; f++) h = vb_hash_bytes(h, w->g_block + (size_t)f * w->fs, w->n * sizeof(double));
    h = vb_hash_bytes(h, w->wall, w->n);
    h = vb_hash_bytes(h, w->id, w->n * sizeof(int));
    const dem_pairs *P = &w->pairs;
    for (size_t k = 0; k < P->n; k++) {
        if (!P->c[k]) continue;
        h = vb_hash_bytes(h, &P->i[k], sizeof(int));
        h = vb_hash_bytes(h, &P->j[k], sizeof(int));
        h = vb_hash_bytes(h, &P->hx[k], sizeof(double));
        h = vb_hash_bytes(h, &P->hy[k], sizeof(double));
        h = vb_hash_bytes(h, &P->hz[k], sizeof(double));
    }
    h = vb_hash_bytes(h, &w->step, sizeof w->step);
    return h;
}
