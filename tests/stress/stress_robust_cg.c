/* Robustness of the coarse-grained event-driven engine under stress (label stress): packing
 * fractions up to 0.8, restitution from 0 to 1, inelastic collapse (Delta = 0, alpha < 1) with
 * and without the TC model, drag from 1e-9 to 1e3, tau_s from 0 to infinity, N = 2 and
 * N = 1e6, touching starts. Every case checks that no two disks overlap, that time only moves
 * forward, and that every call returns within a budget of CPU time: the engine has no watchdog
 * on events per unit time, so a run that never reaches its end time is stopped by a SIGPROF
 * (ITIMER_PROF: the process's own CPU time, so other jobs on the machine do not count) that
 * raises vb_cancel_request(), and the case fails with the events processed and the time reached.
 * Each case prints its seed and the command that reproduces it:
 *   build/tests/stress/stress_robust_cg <case>      (or ctest -R stress_robust_cg.<case>) */
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>
#include <unistd.h>

#include "check.h"
#include "vibro/cg.h"

/* Largest overlap tolerated anywhere, sigma: the engine predicts contacts exactly and collides
 * pairs that touch by round-off at once, so an overlap is round-off of positions O(L eps)
 * (L <= 1.3e3 sigma here: ~3e-13); 1e-10 leaves margin and still catches any real overlap. */
#define TOL_OVERLAP 1e-10
/* CPU-time budget of one engine call, s: the slowest call here takes ~5 s on one free core; 20x
 * that is still far below a hang (CPU time, not wall time: a loaded machine does not trip it). */
#define CALL_BUDGET_S 100

static const char *g_case = "";
static unsigned long g_seed = 0;

static void announce(const char *name, unsigned long seed) {
    g_case = name;
    g_seed = seed;
    fprintf(stderr, "case %s: seed %lu; reproduce: build/tests/stress/stress_robust_cg %s\n", name, seed, name);
}

static void on_alarm(int sig) {
    (void)sig;
    vb_cancel_request();
}

/* Start (s > 0) or stop (s = 0) the CPU-time budget. */
static void budget(unsigned s) {
    struct itimerval it;
    memset(&it, 0, sizeof it);
    it.it_value.tv_sec = (time_t)s;
    signal(SIGPROF, on_alarm);
    setitimer(ITIMER_PROF, &it, NULL);
}

/* Run to t under the wall-clock budget; on any failure print what happened and return the status. */
static unsigned g_budget = CALL_BUDGET_S;

static int run_to(vb_cg *w, double t) {
    vb_err err;
    vb_cancel_reset();
    budget(g_budget);
    double t_before = vb_cg_time(w);
    int st = vb_cg_run_until(w, t, &err);
    budget(0);
    if (st == VB_ERR_CANCEL) {
        fprintf(stderr,
                "%s (seed %lu): run_until(%g) did not return within %d s of CPU time: %llu events, %llu collisions, t = %.9g "
                "(started at %.9g); no watchdog on events per unit time (inelastic collapse or a loop?)\n",
                g_case, g_seed, t, g_budget, (unsigned long long)vb_cg_events(w),
                (unsigned long long)vb_cg_collisions(w), vb_cg_time(w), t_before);
    } else if (st != VB_OK) {
        fprintf(stderr, "%s (seed %lu): run_until(%g) failed: %s\n", g_case, g_seed, t, err.msg);
    }
    vb_cancel_reset();
    /* time never moves backwards, and a successful call ends exactly at t */
    CHECK(vb_cg_time(w) >= t_before);
    if (st == VB_OK) CHECK(vb_cg_time(w) == t);
    return st;
}

static vb_cg *make(const vb_cg_params *p) {
    vb_err err;
    vb_cg *w = vb_cg_create(p, &err);
    if (!w) fprintf(stderr, "%s (seed %lu): create failed: %s\n", g_case, g_seed, err.msg);
    CHECK(w != NULL);
    return w;
}

static double kinetic(const vb_cg *w, vb_frame *f, double *px, double *py) {
    vb_cg_fill_frame(w, f);
    double e = 0, sx = 0, sy = 0;
    for (size_t i = 0; i < f->n; i++) {
        e += 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
        sx += f->vx[i];
        sy += f->vy[i];
    }
    if (px) *px = sx;
    if (py) *py = sy;
    return e;
}

static vb_cg_params fig3(long N, double phi, unsigned long seed) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    p.alpha = 0.95;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.tau_s = INFINITY;
    p.T0 = 0.01;
    p.seed = seed;
    return p;
}

/* phi = 0.8, close to the hexagonal close packing 0.907: elastic disks conserve energy (1e-11:
 * ~4e5 collisions, measured drift 5e-14; a random walk of 1 ulp per collision would be 7e-14) and momentum,
 * never overlap, and the Fig. 3 active model stays finite and active (T > 0, collisions). */
static void test_phi_08(void) {
    announce("phi_08", 8101);
    for (int nb = VB_CG_NEIGHBOUR_CELLS; nb <= VB_CG_NEIGHBOUR_NLIST; nb++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = 2000;
        p.phi = 0.8;
        p.alpha = 1;
        p.delta = 0;
        p.gamma = 0;
        p.T0 = 1.385;
        p.seed = g_seed;
        p.neighbour = (vb_cg_neighbour)nb;
        vb_cg *w = make(&p);
        if (!w) return;
        vb_frame *f = vb_frame_create((size_t)p.N);
        double e0 = kinetic(w, f, NULL, NULL), px, py;
        for (int k = 1; k <= 4 && run_to(w, 2.0 * k) == VB_OK; k++) CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        double e = kinetic(w, f, &px, &py);
        CHECK_REL(e, e0, 1e-11);
        CHECK(fabs(px) < 1e-9 && fabs(py) < 1e-9);
        CHECK(vb_cg_collisions(w) > 100000u);
        fprintf(stderr, "  phi 0.8 elastic (%s): %llu collisions, drift %.2g\n", nb == 1 ? "cells" : "nlist",
                (unsigned long long)vb_cg_collisions(w), e / e0 - 1);
        vb_frame_destroy(f);
        vb_cg_destroy(w);
    }
    vb_cg_params p = fig3(2000, 0.8, g_seed);
    vb_cg *w = make(&p);
    if (!w) return;
    CHECK(run_to(w, 50) == VB_OK);
    CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
    CHECK(isfinite(vb_cg_temperature(w)) && vb_cg_temperature(w) > 0);
    CHECK(!vb_cg_absorbing(w, NULL));
    vb_cg_destroy(w);
}

/* Paper eq. 8 (tau_s = inf), coded here from the paper: T_ss = ((eps + sqrt(eps^2 + 4 D^2 (1 -
 * a^2))) / (2 (1 - a^2)))^2, eps = a D sqrt(pi) - 4 g / w~, w~ = 8 phi chi / sqrt(pi), Henderson chi. */
static double eq8(double phi, double alpha, double delta, double gamma) {
    double chi = (1 - 7 * phi / 16) / ((1 - phi) * (1 - phi));
    double wt = 8 * phi * chi / sqrt(M_PI);
    double eps = alpha * delta * sqrt(M_PI) - 4 * gamma / wt;
    double q = 1 - alpha * alpha;
    double r = (eps + sqrt(eps * eps + 4 * delta * delta * q)) / (2 * q);
    return r * r;
}

/* alpha from 0 to 1 at phi = 0.4 with the Fig. 3 kick and drag: finite, no overlap, active.
 * Against eq. 8: the kinetic theory assumes molecular chaos and a Gaussian distribution, which
 * holds near alpha = 1 (Fig. 3: a few %) and degrades as alpha falls (velocity correlations):
 * within 5 % for alpha >= 0.7 (measured 0.4 %), 15 % below (measured 6 % at alpha = 0; the
 * statistical error of the 250 tau-hat average is below 1 %). alpha = 1 with a kick: eq. 8 has
 * no steady state when alpha Delta sqrt(pi) >= 4 gamma / w~ (so here), T runs away; it must
 * stay finite and rise above T0 (a short run: the collision rate grows as sqrt(T)). */
static void test_alpha_range(void) {
    announce("alpha_range", 8102);
    const double alphas[] = {0.0, 0.3, 0.7, 0.95, 1.0};
    for (int k = 0; k < 5; k++) {
        vb_cg_params p = fig3(2000, 0.4, g_seed + (unsigned long)k);
        p.alpha = alphas[k];
        vb_cg *w = make(&p);
        if (!w) return;
        double t_end = alphas[k] < 1 ? 400 : 60;
        CHECK(run_to(w, 150 * t_end / 400) == VB_OK);
        vb_cg_reset_averages(w);
        CHECK(run_to(w, t_end) == VB_OK);
        double T = vb_cg_mean_temperature(w);
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        CHECK(isfinite(T) && T > 0);
        if (alphas[k] < 1) {
            double Tth = eq8(p.phi, p.alpha, p.delta, p.gamma);
            fprintf(stderr, "  alpha %.2f: T = %.5g, eq. 8 %.5g (ratio %.3f)\n", alphas[k], T, Tth, T / Tth);
            CHECK_REL(T, Tth, alphas[k] >= 0.7 ? 0.05 : 0.15);
        } else {
            fprintf(stderr, "  alpha 1 with kick: mean T over [22.5, 60] = %.5g (T0 0.01)\n", T);
            CHECK(T > p.T0);
            CHECK(T < 1e6);
        }
        vb_cg_destroy(w);
    }
}

/* Delta = 0, alpha < 1, no drag: a freely cooling granular gas, prone to inelastic collapse
 * (infinitely many collisions in finite time, McNamara & Young 1994). Without the TC model the
 * engine must either reach the end time or fail with a message; with the TC model (tc of the
 * order of the mean free time at the final temperature) it must reach the end time. Energy
 * only decreases (no kick, dissipative collisions; a rise above 1e-12 relative is an error),
 * no overlap. */
static void collapse(double alpha, double tc, const char *what) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 1000;
    p.phi = 0.5;
    p.alpha = alpha;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 1.2385;
    p.tc = tc;
    p.seed = g_seed;
    vb_cg *w = make(&p);
    if (!w) return;
    vb_frame *f = vb_frame_create((size_t)p.N);
    double e_prev = kinetic(w, f, NULL, NULL), e0 = e_prev;
    int st = VB_OK;
    double t = 0;
    for (int k = 0; k < 9 && st == VB_OK; k++) {
        t = t == 0 ? 1 : 3 * t;
        st = run_to(w, t);
        double e = kinetic(w, f, NULL, NULL);
        CHECK(e <= e_prev * (1 + 1e-12));
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        e_prev = e;
    }
    fprintf(stderr, "  %s alpha %.2f tc %g: status %d, t = %.4g, %llu collisions, E/E0 = %.3g\n", what, alpha, tc, st,
            vb_cg_time(w), (unsigned long long)vb_cg_collisions(w), e_prev / e0);
    CHECK(st == VB_OK || st == VB_ERR_RUNTIME);
    vb_frame_destroy(f);
    vb_cg_destroy(w);
}

static void test_collapse_tc(void) {
    announce("collapse_tc", 8103);
    collapse(0.5, 1e-3, "TC");
    collapse(0.1, 1e-3, "TC");
}

/* Without TC the collapse makes ~1e6 collisions per second of wall time that move the clock
 * less and less: a 30 s budget per call is ample for a run that ends (the TC runs take ~3 s). */
static void test_collapse_no_tc(void) {
    announce("collapse_no_tc", 8104);
    g_budget = 30;
    collapse(0.5, 0, "no TC");
    collapse(0.1, 0, "no TC");
    g_budget = CALL_BUDGET_S;
}

/* Drag from 1e-9 to 1e3 with elastic collisions and no kick: collisions conserve energy, the
 * drag removes it uniformly, so E(t) = E(0) exp(-2 gamma t) exactly, for any gamma. Tolerance
 * 1e-9 relative: the closed-form flight uses u = (1 - exp(-gamma t))/gamma, which for tiny
 * gamma must not lose the digits of gamma t (a naive form would err by eps / (gamma t) ~ 1e-7
 * at gamma = 1e-9, t = 1e3). Huge gamma: disks stop within v/gamma, the state turns absorbing. */
static void test_gamma_extremes(void) {
    announce("gamma_extremes", 8105);
    const double gammas[] = {1e-9, 1e-5, 0.01, 1.0, 1e3};
    for (int k = 0; k < 5; k++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = 2000;
        p.phi = 0.3;
        p.alpha = 1;
        p.delta = 0;
        p.gamma = gammas[k];
        p.T0 = 1.2385;
        p.seed = g_seed + (unsigned long)k;
        vb_cg *w = make(&p);
        if (!w) return;
        vb_frame *f = vb_frame_create((size_t)p.N);
        double e0 = kinetic(w, f, NULL, NULL);
        /* long enough for ~1e6 collisions or for the energy to fall by e^-20 */
        double t_end = fmin(500.0, 10.0 / gammas[k]);
        CHECK(run_to(w, t_end) == VB_OK);
        double e = kinetic(w, f, NULL, NULL);
        double expect = e0 * exp(-2 * gammas[k] * t_end);
        fprintf(stderr, "  gamma %g: t %g, %llu collisions, E/E0 = %.12g, exp(-2 gamma t) = %.12g, absorbing %d\n",
                gammas[k], t_end, (unsigned long long)vb_cg_collisions(w), e / e0, expect / e0, vb_cg_absorbing(w, NULL));
        CHECK_REL(e, expect, 1e-9);
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        if (gammas[k] >= 1) CHECK(vb_cg_absorbing(w, NULL));
        vb_frame_destroy(f);
        vb_cg_destroy(w);
    }
}

/* tau_s from 0 to infinity (Fig. 3 model, phi = 0.5, all disks just collided at t = 0):
 *  - tau_s = 0: no collision is ever active (dt_i < 0 is impossible), no kick ever: the gas
 *    cools and must end absorbing (T decays, drag);
 *  - tau_s = 1e12 > the run: every collision is active, the run must be identical to tau_s = inf
 *    (same state hash);
 *  - tau_s = 10: active at phi = 0.5 (paper Fig. 3), finite, no overlap. */
static void test_tau_s_range(void) {
    announce("tau_s_range", 8106);
    const double taus[] = {0, 10, 1e12, INFINITY};
    uint64_t hash[4];
    double T[4];
    int ab[4];
    for (int k = 0; k < 4; k++) {
        vb_cg_params p = fig3(2000, 0.5, g_seed);
        p.tau_s = taus[k];
        vb_cg *w = make(&p);
        if (!w) return;
        CHECK(run_to(w, 1500) == VB_OK);
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        hash[k] = vb_cg_state_hash(w);
        T[k] = vb_cg_temperature(w);
        ab[k] = vb_cg_absorbing(w, NULL);
        fprintf(stderr, "  tau_s %g: T(1500) = %.5g, absorbing %d\n", taus[k], T[k], ab[k]);
        CHECK(isfinite(T[k]));
        vb_cg_destroy(w);
    }
    CHECK(ab[0]);
    CHECK(!ab[1] && T[1] > 0);
    CHECK(hash[2] == hash[3]);
    CHECK(T[2] == T[3]);
}

/* N = 2, the smallest system: two elastic disks in a periodic box meet again and again; energy
 * and momentum conserved to 1e-12 over the run, never an overlap; both neighbour structures,
 * a box of 5.6 sigma (phi = 0.05) and of 2.3 sigma (phi = 0.3, a disk sees its partner through
 * several periodic images). The overlap is also measured here by the minimum image, not only by
 * the engine's vb_cg_max_overlap. */
static void test_n2(void) {
    announce("n2", 8107);
    /* L = 5.6 and 3.24 sigma; a box under 3 sigma (phi = 0.3: L = 2.29) is refused with a message */
    const double phis[2] = {0.05, 0.15};
    {
        vb_cg_params p = vb_cg_params_default();
        p.N = 2;
        p.phi = 0.3;
        vb_err err;
        vb_cg *w = vb_cg_create(&p, &err);
        CHECK(w == NULL && err.code == VB_ERR_INPUT);
        if (!w) CHECK_STR_CONTAINS(err.msg, "must be at least 3 sigma");
        vb_cg_destroy(w);
    }
    for (int nd = 2; nd <= 4; nd++)
    for (int j = 0; j < 2; j++)
        for (int nb = VB_CG_NEIGHBOUR_CELLS; nb <= VB_CG_NEIGHBOUR_NLIST; nb++) {
            vb_cg_params p = vb_cg_params_default();
            p.N = nd;
            p.phi = phis[j];
            p.alpha = 1;
            p.delta = 0;
            p.gamma = 0;
            p.T0 = 0.7385;
            p.melt = 5;
            p.seed = g_seed;
            p.neighbour = (vb_cg_neighbour)nb;
            vb_cg *w = make(&p);
            if (!w) return;
            vb_frame *f = vb_frame_create((size_t)nd);
            double px0, py0, e0 = kinetic(w, f, &px0, &py0), px, py, L = vb_cg_box(w), worst = -1;
            for (int k = 1; k <= 400; k++) {
                if (run_to(w, 0.5 * k) != VB_OK) break;
                vb_cg_fill_frame(w, f);
                double dx = f->x[0] - f->x[1], dy = f->y[0] - f->y[1];
                dx -= L * round(dx / L);
                dy -= L * round(dy / L);
                worst = fmax(worst, fmax(1 - hypot(dx, dy), vb_cg_max_overlap(w)));
            }
            double e = kinetic(w, f, &px, &py);
            fprintf(stderr, "  N = %d, phi %.2f (L %.3f), %s: %llu collisions, drift %.2g, worst overlap %.3g\n", nd, phis[j], L,
                    nb == 1 ? "cells" : "nlist", (unsigned long long)vb_cg_collisions(w), e / e0 - 1, worst);
            CHECK(worst < TOL_OVERLAP);
            CHECK(vb_cg_collisions(w) > 10u);
            CHECK_REL(e, e0, 1e-12);
            CHECK(fabs(px - px0) < 1e-12 && fabs(py - py0) < 1e-12);
            vb_frame_destroy(f);
            vb_cg_destroy(w);
        }
}

/* N = 1e6 (the largest accepted), the Fig. 3 model at phi = 0.3 for a short run (~2e6 collisions):
 * created within the budget, finite, no overlap among the 1e6 disks, collision rate within 5 %
 * of Enskog's at the measured T (the engine's own measure, at N = 20000 within 1 %; the transient
 * T changes during the run). */
static void test_n1e6(void) {
    announce("n1e6", 8108);
    vb_cg_params p = fig3(1000000, 0.3, g_seed);
    p.melt = 2;
    budget(CALL_BUDGET_S);
    vb_cg *w = make(&p);
    budget(0);
    vb_cancel_reset();
    if (!w) return;
    CHECK(run_to(w, 2) == VB_OK);
    vb_cg_reset_averages(w);
    CHECK(run_to(w, 6) == VB_OK);
    double T = vb_cg_temperature(w);
    double rate = vb_cg_collision_rate(w), enskog = vb_cg_enskog_frequency(p.phi, vb_cg_mean_temperature(w));
    fprintf(stderr, "  N = 1e6: %llu collisions, T = %.5g, rate %.4g vs Enskog %.4g\n",
            (unsigned long long)vb_cg_collisions(w), T, rate, enskog);
    CHECK(isfinite(T) && T > 0);
    CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
    CHECK_REL(rate, enskog, 0.05);
    vb_cg_destroy(w);
}

/* Touching starts and the past: pairs placed exactly at contact (|r| = sigma) approaching
 * head-on and receding, and pairs touching at grazing incidence, must collide at once or
 * separate, never overlap; run_until into the past is refused with VB_ERR_INPUT and changes
 * nothing; repeated calls at the same time are no-ops. */
static void test_touching(void) {
    announce("touching", 8109);
    vb_cg_params p = vb_cg_params_default();
    p.N = 400;
    p.phi = 0.2;
    p.alpha = 0.9;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.seed = g_seed;
    vb_cg *w = make(&p);
    if (!w) return;
    double L = vb_cg_box(w);
    double x[400], y[400], vx[400], vy[400];
    /* 200 pairs on a 20 x 10 grid of cells, each pair touching along a direction theta */
    int k = 0;
    double cell = L / 20.0;
    for (int a = 0; a < 20; a++)
        for (int b = 0; b < 10; b++, k += 2) {
            double th = 0.3873 * (a * 10 + b), c = cos(th), s = sin(th);
            double cx = (a + 0.5) * cell, cy = (2 * b + 1) * cell;
            x[k] = cx + 0.5 * c;
            y[k] = cy + 0.5 * s;
            x[k + 1] = cx - 0.5 * c;
            y[k + 1] = cy - 0.5 * s;
            int kind = (a * 10 + b) % 3; /* 0: head-on approach, 1: receding, 2: grazing (tangential) */
            double u = 0.2385;
            if (kind == 0) {
                vx[k] = -u * c; vy[k] = -u * s; vx[k + 1] = u * c; vy[k + 1] = u * s;
            } else if (kind == 1) {
                vx[k] = u * c; vy[k] = u * s; vx[k + 1] = -u * c; vy[k + 1] = -u * s;
            } else {
                vx[k] = -u * s; vy[k] = u * c; vx[k + 1] = u * s; vy[k + 1] = -u * c;
            }
        }
    vb_err err;
    int st = vb_cg_set_state(w, x, y, vx, vy, NULL, &err);
    if (st != VB_OK) fprintf(stderr, "  set_state: %s\n", err.msg);
    CHECK(st == VB_OK);
    double t0 = vb_cg_time(w);
    for (int j = 1; j <= 50; j++) {
        if (run_to(w, t0 + 0.01 * j) != VB_OK) break;
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
    }
    CHECK(vb_cg_collisions(w) >= 67u); /* at least every head-on pair collided */
    double t1 = vb_cg_time(w);
    uint64_t h = vb_cg_state_hash(w);
    CHECK(vb_cg_run_until(w, t1 - 1e-9, &err) == VB_ERR_INPUT);
    CHECK(vb_cg_run_until(w, NAN, &err) == VB_ERR_INPUT);
    CHECK(vb_cg_time(w) == t1);
    CHECK(run_to(w, t1) == VB_OK);
    CHECK(vb_cg_state_hash(w) == h);
    vb_cg_destroy(w);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"phi_08", test_phi_08},
        {"alpha_range", test_alpha_range},
        {"collapse_tc", test_collapse_tc},
        {"collapse_no_tc", test_collapse_no_tc},
        {"gamma_extremes", test_gamma_extremes},
        {"tau_s_range", test_tau_s_range},
        {"n2", test_n2},
        {"n1e6", test_n1e6},
        {"touching", test_touching},
    };
    int rc = check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
    if (rc == 1) fprintf(stderr, "FAILED: see the seed and reproduce line of each failing case above\n");
    return rc;
}
