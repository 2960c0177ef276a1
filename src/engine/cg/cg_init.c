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

/* The lattices tried, as one choice: the stretched hexagonal lattice of even row count
 * (bx x by sites), or, when none of those fits (N <= 170 at phi = 0.8), a general lattice
 * with the periodic box as a supercell. Every lattice that contains L Z^2 with m sites per box is
 * {(i/a, j/d + k i/m) L} for a divisor a of m, d = m / a and a shear 0 <= k < a; its nearest-
 * neighbour distance is the shortest vector of the basis (1/a, k/m) L, (0, 1/d) L. The best
 * distance of every choice scales with L, so "fits" is c L > 1 + gap with c the distance at
 * L = 1, and the densest buildable phi follows from c alone. */
typedef struct lattice {
    int general;
    long bx, by;     /* rectangular-hexagonal: columns, rows */
    long m, a, k;    /* general: sites, columns, shear */
    double c;        /* nearest-neighbour distance at L = 1 */
} lattice;

/* Sites beyond N tried by the general search, and the largest N it runs for (the hexagonal
 * lattices fit every N > 170 at phi = 0.8: checked for every N up to VB_CG_N_MAX). */
#define GENERAL_EXTRA(n) ((n) / 4 + 4)
#define GENERAL_N_MAX 1000

static lattice best_hexagonal(long n) {
    lattice b = {0, 0, 0, 0, 0, 0, 0.0};
    for (long ny = 2; ny <= 2 * (long)ceil(sqrt((double)n)) + 4; ny += 2) {
        long nx = (n + ny - 1) / ny;
        double nn = lattice_nn(nx, ny, 1.0);
        if (nn > b.c) {
            b.c = nn;
            b.bx = nx;
            b.by = ny;
        }
    }
    return b;
}

/* Shortest nonzero vector of the lattice spanned by u and v (Lagrange-Gauss reduction). */
static double shortest_vector(double ux, double uy, double vx, double vy) {
    double nu = ux * ux + uy * uy, nv = vx * vx + vy * vy;
    for (int it = 0; it < 200; it++) {
        if (nu > nv) {
            double tx = ux, ty = uy, tn = nu;
            ux = vx, uy = vy, nu = nv;
            vx = tx, vy = ty, nv = tn;
        }
        double mu = round((ux * vx + uy * vy) / nu);
        if (mu == 0) break;
        vx -= mu * ux;
        vy -= mu * uy;
        nv = vx * vx + vy * vy;
        if (nv >= nu) break;
    }
    return sqrt(nu < nv ? nu : nv);
}

static lattice best_general(long n) {
    lattice b = {1, 0, 0, 0, 0, 0, 0.0};
    if (n > GENERAL_N_MAX) return b;
    for (long m = n; m <= n + GENERAL_EXTRA(n); m++)
        for (long a = 1; a <= m; a++) {
            if (m % a) continue;
            long d = m / a;
            for (long k = 0; k < a; k++) {
                double c = shortest_vector(1.0 / (double)a, (double)k / (double)m, 0.0, 1.0 / (double)d);
                if (c > b.c) {
                    b.c = c;
                    b.m = m;
                    b.a = a;
                    b.k = k;
                }
            }
        }
    return b;
}

/* The lattice the initial state uses at box side L: the hexagonal one when it fits (the
 * states of earlier versions, unchanged), else the best general one. */
static lattice choose_lattice(long n, double L) {
    lattice h = best_hexagonal(n);
    if (h.c * L > 1.0 + LATTICE_MIN_GAP) return h;
    lattice g = best_general(n);
    return g.c > h.c ? g : h;
}

double vb_cg_phi_max(long N) {
    if (N < 2) return 0;
    lattice h = best_hexagonal(N), g = best_general(N);
    double c = g.c > h.c ? g.c : h.c;
    /* c L > 1 + gap with L^2 = pi N / (4 phi) */
    double phi = M_PI * (double)N * c * c / (4.0 * (1.0 + LATTICE_MIN_GAP) * (1.0 + LATTICE_MIN_GAP)) * (1.0 - 1e-12);
    return phi < VB_CG_PHI_MAX ? phi : VB_CG_PHI_MAX;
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
    lattice lat = choose_lattice(n, L);
    double bnn = lat.c * L;
    if (!(bnn > 1.0 + LATTICE_MIN_GAP))
        return vb_err_set(err, VB_ERR_INPUT,
                          "cg.N = %ld with cg.phi = %g: no lattice of at least N sites fits the %.4g x %.4g box "
                          "without overlap (best nearest-neighbour distance %.6g sigma); cg.phi must be below %.4g "
                          "for this N",
                          n, w->p.phi, L, L, bnn, vb_cg_phi_max(n));
    long sites = lat.general ? lat.m : lat.bx * lat.by;
    long *site = malloc((size_t)sites * sizeof *site);
    if (!site) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory for %ld lattice sites", sites);
    for (long s = 0; s < sites; s++) site[s] = s;
    /* random vacancies: a random subset of N sites, kept in lattice order */
    gsl_ran_choose(w->rng, site, (size_t)n, site, (size_t)sites, sizeof *site);
    for (long i = 0; i < n; i++) {
        cg_disk *di = &w->d[i];
        if (lat.general) {
            /* column i of a, row j of d, sheared by k i / m */
            long d = lat.m / lat.a, ci = site[i] / d, rj = site[i] % d;
            double y = (double)rj / (double)d + (double)((ci * lat.k) % lat.m) / (double)lat.m;
            di->x = ((double)ci + 0.5) / (double)lat.a * L;
            di->y = (y - floor(y)) * L;
        } else {
            double ax = L / (double)lat.bx, ay = L / (double)lat.by;
            long ix = site[i] % lat.bx, iy = site[i] / lat.bx;
            di->x = ((double)ix + 0.25 + 0.5 * (double)(iy & 1)) * ax;
            di->y = ((double)iy + 0.5) * ay;
        }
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
