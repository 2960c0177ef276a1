/* Initial state of the coarse-grained engine.
 *
 * Random sequential addition jams near phi = 0.547 in 2D, so disks are placed instead on a
 * (slightly stretched) hexagonal lattice that fits the square periodic box, with random
 * vacancies, and the lattice is melted by p->melt elastic collisions per disk of ordinary
 * hard-disk dynamics (alpha = 1, Delta = 0, gamma = 0). Above phi ~ 0.72 the equilibrium state
 * of hard disks is itself ordered, so the melted state stays (correctly) crystalline there.
 * Then the velocities are drawn from a Gaussian, the mean is removed (zero total momentum) and
 * they are rescaled to exactly T0; every disk's last collision is set p->last_coll before t = 0. */
#include <gsl/gsl_randist.h>
#include <math.h>
#include <stdlib.h>

#include "cg_internal.h"

/* Minimum nearest-neighbour distance of the lattice beyond the disk diameter: leaves room for
 * the first predictions to be well conditioned. */
#define LATTICE_MIN_GAP 1e-9

/* Nearest-neighbour distance of an nx x ny stretched hexagonal lattice (ny even) in an L x L box. */
static double lattice_nn(long nx, long ny, double L) {
    double ax = L / (double)nx, ay = L / (double)ny;
    double d = ax;
    double diag = sqrt(0.25 * ax * ax + ay * ay);
    if (diag < d) d = diag;
    if (2 * ay < d) d = 2 * ay;
    return d;
}

static void draw_velocities(vb_cg *w, double T, double sd) {
    const long n = w->n;
    double mx = 0, my = 0;
    for (long i = 0; i < n; i++) {
        w->d[i].vx = sd * gsl_ran_gaussian_ziggurat(w->rng, 1.0);
        w->d[i].vy = sd * gsl_ran_gaussian_ziggurat(w->rng, 1.0);
        mx += w->d[i].vx;
        my += w->d[i].vy;
    }
    mx /= (double)n;
    my /= (double)n;
    double S = 0;
    for (long i = 0; i < n; i++) {
        w->d[i].vx -= mx;
        w->d[i].vy -= my;
        S += w->d[i].vx * w->d[i].vx + w->d[i].vy * w->d[i].vy;
    }
    /* T = (m/2) <v^2> with m = 1: scale so that S / (2N) = T exactly */
    double s = S > 0 ? sqrt(2.0 * (double)n * T / S) : 0.0;
    S = 0;
    for (long i = 0; i < n; i++) {
        w->d[i].vx *= s;
        w->d[i].vy *= s;
        S += w->d[i].vx * w->d[i].vx + w->d[i].vy * w->d[i].vy;
    }
    w->S = S;
}

int cg_init_state(vb_cg *w, vb_err *err) {
    const long n = w->n;
    const double L = w->L;
    long bx = 0, by = 0;
    double bnn = 0;
    for (long ny = 2; ny <= 2 * (long)ceil(sqrt((double)n)) + 4; ny += 2) {
        long nx = (n + ny - 1) / ny;
        double nn = lattice_nn(nx, ny, L);
        if (nn > bnn) {
            bnn = nn;
            bx = nx;
            by = ny;
        }
    }
    if (!(bnn > 1.0 + LATTICE_MIN_GAP))
        return vb_err_set(err, VB_ERR_INPUT,
                          "cg.N = %ld with cg.phi = %g: no hexagonal lattice of at least N sites fits the %.4g x %.4g box "
                          "without overlap (best nearest-neighbour distance %.6g sigma); lower phi or change N",
                          n, w->p.phi, L, L, bnn);
    long sites = bx * by;
    long *site = malloc((size_t)sites * sizeof *site);
    if (!site) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory for %ld lattice sites", sites);
    for (long s = 0; s < sites; s++) site[s] = s;
    /* random vacancies: a random subset of N sites, kept in lattice order */
    gsl_ran_choose(w->rng, site, (size_t)n, site, (size_t)sites, sizeof *site);
    double ax = L / (double)bx, ay = L / (double)by;
    for (long i = 0; i < n; i++) {
        long ix = site[i] % bx, iy = site[i] / bx;
        cg_disk *di = &w->d[i];
        di->x = ((double)ix + 0.25 + 0.5 * (double)(iy & 1)) * ax;
        di->y = ((double)iy + 0.5) * ay;
        di->w = 0;
        di->ncoll = 0;
        di->id = (int32_t)i;
        di->t_last = -INFINITY;
    }
    free(site);

    /* melt with elastic hard-disk dynamics */
    double alpha = w->alpha, delta = w->delta, tc = w->tc, gamma = w->gamma;
    int act = w->always_active;
    w->alpha = 1.0;
    w->delta = 0.0;
    w->tc = 0.0;
    w->always_active = 0;
    cg_set_gamma(w, 0.0);
    w->t_ref = 0;
    w->w_now = 0;
    draw_velocities(w, 1.0, 1.0);
    cg_rebuild_all(w);
    uint64_t target = (uint64_t)(w->p.melt * (double)n / 2.0);
    w->coll_stop = target;
    while (w->ncoll < target) {
        int st = cg_process_until(w, INFINITY);
        if (st == CG_P_CANCEL) return vb_err_set(err, VB_ERR_CANCEL, "cg: interrupted while melting the initial lattice");
        if (st == CG_P_EMPTY || st == CG_P_COLLSTOP) break;
        if (st == CG_P_REBASE) {
            cg_sync_all(w);
            cg_rebuild_all(w);
        }
    }
    w->coll_stop = UINT64_MAX;
    cg_sync_all(w);

    /* the run proper starts at t = 0 */
    w->alpha = alpha;
    w->delta = delta;
    w->tc = tc;
    w->always_active = act;
    cg_set_gamma(w, gamma);
    w->t_ref = 0;
    w->t_now = 0;
    w->w_now = 0;
    w->ncoll = 0;
    w->nev = 0;
    for (long i = 0; i < n; i++) {
        w->d[i].ncoll = 0;
        w->d[i].t_last = -w->p.last_coll;
    }
    draw_velocities(w, w->p.T0, sqrt(w->p.T0));
    w->t_last_coll = 0;
    cg_rebuild_all(w);
    return VB_OK;
}
