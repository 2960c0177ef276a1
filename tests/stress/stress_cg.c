/* Long coarse-grained runs (label stress): the elastic limit over 1e7 collisions (energy and
 * momentum to round-off, never an overlap), the hard-disk equation of state against Henderson's
 * within 1 % up to phi = 0.5 with N = 20000, and the active steady state against the closed
 * form of the kinetic theory (paper eq. 8), coded here independently of the engine. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "check.h"
#include "vibro/cg.h"
#include "vibro/stats.h"

/* 1e7 chained collisions: a random walk of ~3e3 ulps on the energy (7e-13); 1e-10 catches any
 * systematic error. */
#define TOL_ENERGY_1E7 1e-10
#define TOL_OVERLAP 1e-10

static void elastic_1e7(vb_cg_neighbour nb) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 20000;
    p.phi = 0.5;
    p.alpha = 1;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 0.9385;
    p.seed = 77;
    p.neighbour = nb;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_frame *f = vb_frame_create((size_t)p.N);
    vb_cg_fill_frame(w, f);
    double e0 = 0;
    for (size_t i = 0; i < f->n; i++) e0 += 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
    double t = 0, worst = -1;
    double om = vb_cg_enskog_frequency(p.phi, p.T0);
    while (vb_cg_collisions(w) < 10000000u) {
        t += 100.0 / om; /* ~1e6 collisions between overlap checks */
        CHECK(vb_cg_run_until(w, t, &err) == VB_OK);
        double ov = vb_cg_max_overlap(w);
        if (ov > worst) worst = ov;
    }
    CHECK(worst < TOL_OVERLAP);
    vb_cg_fill_frame(w, f);
    double e = 0, px = 0, py = 0;
    for (size_t i = 0; i < f->n; i++) {
        e += 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
        px += f->vx[i];
        py += f->vy[i];
    }
    CHECK_REL(e, e0, TOL_ENERGY_1E7);
    CHECK(fabs(px) < 1e-9 && fabs(py) < 1e-9);
    fprintf(stderr, "elastic 1e7 (%s): %llu collisions, energy drift %.3g, |P| %.3g, worst overlap %.3g\n",
            nb == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells", (unsigned long long)vb_cg_collisions(w), e / e0 - 1,
            hypot(px, py), worst);
    vb_frame_destroy(f);
    vb_cg_destroy(w);
}

static void test_elastic_1e7_cells(void) { elastic_1e7(VB_CG_NEIGHBOUR_CELLS); }
static void test_elastic_1e7_nlist(void) { elastic_1e7(VB_CG_NEIGHBOUR_NLIST); }

/* Henderson, Mol. Phys. 30, 971 (1975): Z = (1 + phi^2/8)/(1 - phi)^2, accurate to a few 1e-3
 * for the hard-disk fluid up to phi = 0.5; with 1.5e6 collisions the virial has a statistical
 * error near 1e-3, so the 1 % tolerance of the specification holds with margin. */
static void test_henderson_eos(void) {
    const double phis[3] = {0.2, 0.35, 0.5};
    for (int k = 0; k < 3; k++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = 20000;
        p.phi = phis[k];
        p.alpha = 1;
        p.delta = 0;
        p.gamma = 0;
        p.T0 = 1.2385;
        p.melt = 50;
        p.seed = 1000 + (unsigned long)k;
        vb_err err;
        vb_cg *w = vb_cg_create(&p, &err);
        CHECK(w != NULL);
        if (!w) continue;
        double om = vb_cg_enskog_frequency(p.phi, p.T0);
        CHECK(vb_cg_run_until(w, 30.0 / om, &err) == VB_OK);
        vb_cg_reset_averages(w);
        CHECK(vb_cg_run_until(w, 180.0 / om, &err) == VB_OK);
        double L = vb_cg_box(w);
        double Z = vb_cg_pressure(w) * L * L / ((double)p.N * vb_cg_mean_temperature(w));
        double Zh = (1 + phis[k] * phis[k] / 8) / ((1 - phis[k]) * (1 - phis[k]));
        fprintf(stderr, "phi %.2f: Z = %.5f, Henderson %.5f, ratio %.5f\n", phis[k], Z, Zh, Z / Zh);
        CHECK_REL(Z, Zh, 0.01);
        vb_cg_destroy(w);
    }
}

/* Active disks without synchronization (Fig. 3 parameters, tau_s = inf) at phi = 0.5, far above
 * the absorbing transition: the paper reports that eq. 8 "works very well" there. The theory
 * assumes Gaussian velocities and molecular chaos; at alpha = 0.95 the non-Gaussian (a2)
 * correction is below 1 %, and the statistical error of T_ss is ~3e-4: 2 % tolerance. */
static void test_active_steady_state(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 5000;
    p.phi = 0.5;
    p.alpha = 0.95;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.tau_s = INFINITY;
    p.T0 = 0.02;
    p.seed = 8;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_series s = {0};
    for (double t = 1; t <= 600; t += 1) {
        CHECK(vb_cg_run_until(w, t, &err) == VB_OK);
        vb_series_push(&s, t, vb_cg_temperature(w));
    }
    vb_steady st;
    vb_steady_state(s.t, s.y, s.n, 200.0, &st);
    /* eq. 8 */
    double phi = p.phi, chi = (1 - 7 * phi / 16) / ((1 - phi) * (1 - phi));
    double wt = 8 * phi * chi / sqrt(M_PI);
    double a = p.alpha, D = p.delta;
    double eps = a * D * sqrt(M_PI) - 4 * p.gamma / wt;
    double x = (eps + sqrt(eps * eps + 4 * D * D * (1 - a * a))) / (2 * (1 - a * a));
    fprintf(stderr, "active phi 0.5: T_ss = %.5f +- %.5f, eq. 8: %.5f, ratio %.4f\n", st.mean, st.err, x * x,
            st.mean / (x * x));
    CHECK(st.ok);
    CHECK_REL(st.mean, x * x, 0.02);
    vb_series_free(&s);
    vb_cg_destroy(w);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"elastic_1e7_cells", test_elastic_1e7_cells},
        {"elastic_1e7_nlist", test_elastic_1e7_nlist},
        {"henderson_eos", test_henderson_eos},
        {"active_steady_state", test_active_steady_state},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
