/* DEM initial states: N grains at random non-overlapping x-y positions (any phi up to 0.8),
 * random heights where no grain touches a plate at t = 0, Gaussian velocities; then the grains
 * are renumbered in cell order so that neighbours sit close in memory.
 *
 * Positions: random sequential addition (RSA) while phi <= RSA_PHI_MAX (RSA jams at 0.547 in 2D,
 * Feder 1980); denser states start from a triangular-like lattice of even row count that fits
 * the square periodic box, randomised by hard-disk Monte Carlo sweeps (moves that would overlap
 * are rejected), which keeps every pair apart by at least sigma.
 *
 * Placing 10^5 grains takes a second or more: the loops poll vb_cancel_requested() (Ctrl-C,
 * SIGTERM) and then return VB_ERR_CANCEL, and report their progress at the info level. */
#include "dem_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <gsl/gsl_randist.h>

static const double RSA_PHI_MAX = DEM_RSA_PHI_MAX;
static const int RSA_TRIES_PER_GRAIN = 2000;
static const int MC_SWEEPS = 100;
static const double PLATE_CLEARANCE = 0.02; /* of the free height h - 1: heights keep off the plates */

typedef struct grid {
    int nc;
    double cs, L;
    int *head, *next; /* linked cells */
} grid;

static int grid_init(grid *gd, double L, size_t n) {
    gd->L = L;
    gd->nc = (int)floor(L / 1.0);
    if (gd->nc < 1) gd->nc = 1;
    gd->cs = L / gd->nc;
    gd->head = malloc((size_t)gd->nc * (size_t)gd->nc * sizeof(int));
    gd->next = malloc(n * sizeof(int));
    if (!gd->head || !gd->next) return -1;
    for (int c = 0; c < gd->nc * gd->nc; c++) gd->head[c] = -1;
    return 0;
}

static void grid_free(grid *gd) {
    free(gd->head);
    free(gd->next);
}

static int grid_cell(const grid *gd, double x, double y) {
    int cx = (int)(x / gd->cs), cy = (int)(y / gd->cs);
    if (cx >= gd->nc) cx = gd->nc - 1;
    if (cy >= gd->nc) cy = gd->nc - 1;
    return cy * gd->nc + cx;
}

static void grid_insert(grid *gd, int i, double x, double y) {
    int c = grid_cell(gd, x, y);
    gd->next[i] = gd->head[c];
    gd->head[c] = i;
}

static void grid_remove(grid *gd, int i, double x, double y) {
    int c = grid_cell(gd, x, y);
    int *p = &gd->head[c];
    while (*p != i) p = &gd->next[*p];
    *p = gd->next[i];
}

/* 1 if a disk at (x, y) overlaps any stored disk other than `self` (distance < 1). */
static int grid_overlaps(const grid *gd, const double *xs, const double *ys, double x, double y, int self) {
    int nc = gd->nc;
    int cx = (int)(x / gd->cs), cy = (int)(y / gd->cs);
    if (cx >= nc) cx = nc - 1;
    if (cy >= nc) cy = nc - 1;
    int span = nc >= 3 ? 1 : 0;
    for (int oy = -span; oy <= span; oy++)
        for (int ox = -span; ox <= span; ox++) {
            int c = ((cy + oy + nc) % nc) * nc + (cx + ox + nc) % nc;
            for (int j = gd->head[c]; j >= 0; j = gd->next[j]) {
                if (j == self) continue;
                double dx = x - xs[j], dy = y - ys[j];
                dx -= gd->L * round(dx / gd->L);
                dy -= gd->L * round(dy / gd->L);
                if (dx * dx + dy * dy < 1.0) return 1;
            }
        }
    return 0;
}

static double wrap(double x, double L) {
    x -= L * floor(x / L);
    return x < L ? x : 0;
}

/* Polls of the cancel flag and progress lines: every CANCEL_POLL grains (or moves), a line every
 * tenth of the work. */
enum { CANCEL_POLL = 256, PROGRESS_PARTS = 10 };

static int cancelled(vb_err *err) {
    if (!vb_cancel_requested()) return 0;
    vb_err_set(err, VB_ERR_CANCEL, "DEM: interrupted while placing the initial grains");
    return 1;
}

/* Random sequential addition: 0, -1 if a grain found no place (the lattice start follows), or
 * VB_ERR_CANCEL. */
static int place_rsa(vb_dem *w, gsl_rng *rng, grid *gd, vb_err *err) {
    double L = w->L;
    size_t part = w->n / PROGRESS_PARTS;
    for (size_t i = 0; i < w->n; i++) {
        if (i % CANCEL_POLL == 0 && cancelled(err)) return VB_ERR_CANCEL;
        if (part >= CANCEL_POLL && i > 0 && i % part == 0)
            vb_log(VB_LOG_INFO, "DEM start-up: placed %zu of %zu grains", i, w->n);
        int ok = 0;
        for (int t = 0; t < RSA_TRIES_PER_GRAIN && !ok; t++) {
            double x = wrap(L * gsl_rng_uniform(rng), L), y = wrap(L * gsl_rng_uniform(rng), L);
            if (grid_overlaps(gd, w->x, w->y, x, y, -1)) continue;
            w->x[i] = x;
            w->y[i] = y;
            grid_insert(gd, (int)i, x, y);
            ok = 1;
        }
        if (!ok) return -1;
    }
    return 0;
}

/* The even row count of the lattice start and its nearest-neighbour distance at L = 1 (every
 * distance scales with L): the search of place_lattice, for the limit validation states. */
static long best_rows(size_t n, double *c_best) {
    long best_r = 0;
    double best_d = 0;
    long r0 = (long)floor(sqrt((double)n * 2.0 / sqrt(3.0)));
    for (long r = r0 - 6; r <= r0 + 6; r++) {
        if (r < 2 || r % 2) continue;
        long c = (long)((n + (size_t)r - 1) / (size_t)r);
        double dx = 1.0 / (double)c, dy = 1.0 / (double)r;
        double d = fmin(dx, sqrt(0.25 * dx * dx + dy * dy));
        if (r == 2) d = fmin(d, 2 * dy); /* two rows: also the distance across the boundary */
        if (d > best_d) {
            best_d = d;
            best_r = r;
        }
    }
    *c_best = best_d;
    return best_r;
}

double vb_dem_phi_max(long N) {
    if (N < 1) return 0;
    double c;
    best_rows((size_t)N, &c);
    /* c L >= 1 with L^2 = pi N / (4 phi) */
    double phi = M_PI * (double)N * c * c / 4.0 * (1.0 - 1e-12); /* (rounding of L at the limit) */
    return phi < 0.8 ? phi : 0.8;
}

/* Lattice with an even number of rows (alternate rows shifted by half a spacing), chosen to
 * maximise the nearest-neighbour distance; sites taken in random order. */
static int place_lattice(vb_dem *w, gsl_rng *rng, grid *gd, vb_err *err) {
    size_t n = w->n;
    double L = w->L;
    long best_r = 0;
    double best_d = 0;
    long r0 = (long)floor(sqrt((double)n * 2.0 / sqrt(3.0)));
    for (long r = r0 - 6; r <= r0 + 6; r++) {
        if (r < 2 || r % 2) continue;
        long c = (long)((n + (size_t)r - 1) / (size_t)r);
        double dx = L / (double)c, dy = L / (double)r;
        double d = fmin(dx, sqrt(0.25 * dx * dx + dy * dy));
        if (r == 2) d = fmin(d, 2 * dy); /* two rows: also the distance across the boundary */
        if (d > best_d) {
            best_d = d;
            best_r = r;
        }
    }
    if (best_d < 1.0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.phi = %g with dem.N = %ld: no lattice start keeps grains apart (closest %.4f sigma); "
                          "lower dem.phi or raise dem.N",
                          w->p.phi, w->p.N, best_d);
    long rows = best_r, cols = (long)((n + (size_t)rows - 1) / (size_t)rows);
    size_t nsite = (size_t)(rows * cols);
    size_t *perm = malloc(nsite * sizeof *perm);
    if (!perm) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    for (size_t s = 0; s < nsite; s++) perm[s] = s;
    gsl_ran_shuffle(rng, perm, nsite, sizeof *perm);
    double dx = L / (double)cols, dy = L / (double)rows;
    for (size_t i = 0; i < n; i++) {
        long r = (long)(perm[i] / (size_t)cols), c = (long)(perm[i] % (size_t)cols);
        w->x[i] = wrap(((double)c + 0.5 * (double)(r % 2) + 0.25) * dx, L);
        w->y[i] = wrap(((double)r + 0.5) * dy, L);
        grid_insert(gd, (int)i, w->x[i], w->y[i]);
    }
    free(perm);
    /* hard-disk Monte Carlo: step up to the gap left by the lattice */
    double step = fmax(0.5 * (best_d - 1.0), 0.02);
    for (int sw = 0; sw < MC_SWEEPS; sw++) {
        long acc = 0;
        if (n >= (size_t)CANCEL_POLL * PROGRESS_PARTS && sw > 0 && sw % (MC_SWEEPS / PROGRESS_PARTS) == 0)
            vb_log(VB_LOG_INFO, "DEM start-up: lattice start, %d of %d Monte Carlo sweeps", sw, MC_SWEEPS);
        for (size_t q = 0; q < n; q++) {
            if (q % CANCEL_POLL == 0 && cancelled(err)) return VB_ERR_CANCEL;
            int i = (int)gsl_rng_uniform_int(rng, n);
            double nx = wrap(w->x[i] + step * (2 * gsl_rng_uniform(rng) - 1), L);
            double ny = wrap(w->y[i] + step * (2 * gsl_rng_uniform(rng) - 1), L);
            if (grid_overlaps(gd, w->x, w->y, nx, ny, i)) continue;
            grid_remove(gd, i, w->x[i], w->y[i]);
            w->x[i] = nx;
            w->y[i] = ny;
            grid_insert(gd, i, nx, ny);
            acc++;
        }
        /* keep the acceptance near one half */
        double rate = (double)acc / (double)n;
        step *= rate > 0.5 ? 1.1 : 0.9;
        if (step > 0.5 * L) step = 0.5 * L;
    }
    return VB_OK;
}

int dem_init_state(vb_dem *w, gsl_rng *rng, vb_err *err) {
    size_t n = w->n;
    grid gd;
    if (grid_init(&gd, w->L, n) != 0) {
        grid_free(&gd);
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    }
    int st = w->p.phi > RSA_PHI_MAX ? -1 : place_rsa(w, rng, &gd, err);
    if (st == -1) {
        for (int c = 0; c < gd.nc * gd.nc; c++) gd.head[c] = -1;
        st = place_lattice(w, rng, &gd, err);
    }
    grid_free(&gd);
    if (st != VB_OK) return st;

    double free_h = w->h - 1.0, clear = PLATE_CLEARANCE * free_h;
    double sd = w->p.v0;
    for (size_t i = 0; i < n; i++) {
        w->z[i] = 0.5 + clear + (free_h - 2 * clear) * gsl_rng_uniform(rng);
        w->vx[i] = sd > 0 ? gsl_ran_gaussian_ziggurat(rng, sd) : 0;
        w->vy[i] = sd > 0 ? gsl_ran_gaussian_ziggurat(rng, sd) : 0;
        w->vz[i] = sd > 0 ? gsl_ran_gaussian_ziggurat(rng, sd) : 0;
    }

    /* Renumber in cell order (cells of side ~1 + skin, row major). */
    int nc = w->nc;
    double inv_cs = nc / w->L;
    size_t *key = malloc(n * sizeof *key), *ord = malloc(n * sizeof *ord);
    double *tmp = malloc(n * sizeof *tmp);
    size_t *cnt = calloc((size_t)nc * (size_t)nc + 1, sizeof *cnt);
    if (!key || !ord || !tmp || !cnt) {
        free(key); free(ord); free(tmp); free(cnt);
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    }
    for (size_t i = 0; i < n; i++) {
        int cx = (int)(w->x[i] * inv_cs), cy = (int)(w->y[i] * inv_cs);
        if (cx >= nc) cx = nc - 1;
        if (cy >= nc) cy = nc - 1;
        key[i] = (size_t)cy * (size_t)nc + (size_t)cx;
        cnt[key[i] + 1]++;
    }
    for (size_t c = 0; c < (size_t)nc * (size_t)nc; c++) cnt[c + 1] += cnt[c];
    for (size_t i = 0; i < n; i++) ord[cnt[key[i]]++] = i;
    double *fields[] = {w->x, w->y, w->z, w->vx, w->vy, w->vz};
    for (size_t f = 0; f < sizeof fields / sizeof fields[0]; f++) {
        for (size_t q = 0; q < n; q++) tmp[q] = fields[f][ord[q]];
        memcpy(fields[f], tmp, n * sizeof *tmp);
    }
    free(key); free(ord); free(tmp); free(cnt);
    return VB_OK;
}
