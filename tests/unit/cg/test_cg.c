/* Coarse-grained engine tests: the collision rule, collision prediction with drag against
 * brute-force integration of dv/dt = -gamma v, exact coasting, conservation laws of the elastic
 * limit, the Enskog collision rate, the synchronization rule, the TC model, the absorbing-state
 * fast-forward, neighbour structures against each other, determinism and input validation.
 * Reference values are computed here from the equations of motion, never by the engine. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "vibro/cg.h"
/* the calendar's width pin (cg_calendar_pin_width) is internal to the engine */
#include "../../../src/engine/cg/cg_internal.h"

/* Round-off budgets. One collision or coasting step costs a few ulps; chaining 1e5 collisions
 * gives a random walk of ~sqrt(1e5) ulps (3e-14 relative): 1e-11 leaves room yet catches any
 * systematic error (a missed kick or a wrong impulse changes the energy at O(1)). */
#define TOL_EXACT 1e-12
#define TOL_CHAIN 1e-11
/* Overlaps a correct engine produces: contact positions carry ~1e-15 round-off. */
#define TOL_OVERLAP 1e-10
/* RK4 with step 1e-3 over ~30 time units: global error ~1e-11; the contact root is then
 * bisected to 1e-13. */
#define RK_STEP 1e-3
#define TOL_PREDICT 1e-8

static vb_frame *frame_for(const vb_cg *w) { return vb_frame_create((size_t)vb_cg_n(w)); }

/* Largest difference between two runs of the same disks, through frames f and g: periodic x
 * distance, and (with_v) the x velocity too. */
static double frames_max_diff(const vb_cg *a, const vb_cg *b, vb_frame *f, vb_frame *g, int with_v) {
    vb_cg_fill_frame(a, f);
    vb_cg_fill_frame(b, g);
    double worst = 0;
    for (size_t i = 0; i < f->n; i++) {
        double dx = fabs(f->x[i] - g->x[i]);
        if (dx > 0.5 * f->lx) dx = f->lx - dx;
        worst = fmax(worst, dx);
        if (with_v) worst = fmax(worst, fabs(f->vx[i] - g->vx[i]));
    }
    return worst;
}

/* ---- brute-force integration of two disks with drag ------------------------------------ */

typedef struct pair_state {
    double r[4]; /* xi, yi, xj, yj */
    double v[4];
} pair_state;

/* One RK4 step of dr/dt = v, dv/dt = -gamma v. */
static pair_state rk4(pair_state s, double gamma, double h) {
    pair_state k[4], t;
    for (int st = 0; st < 4; st++) {
        double c = st == 0 ? 0 : (st == 3 ? h : 0.5 * h);
        for (int q = 0; q < 4; q++) {
            double vv = st == 0 ? s.v[q] : s.v[q] + c * k[st - 1].v[q];
            t.r[q] = vv;
            t.v[q] = -gamma * vv;
        }
        k[st] = t;
    }
    pair_state o;
    for (int q = 0; q < 4; q++) {
        o.r[q] = s.r[q] + h / 6.0 * (k[0].r[q] + 2 * k[1].r[q] + 2 * k[2].r[q] + k[3].r[q]);
        o.v[q] = s.v[q] + h / 6.0 * (k[0].v[q] + 2 * k[1].v[q] + 2 * k[2].v[q] + k[3].v[q]);
    }
    return o;
}

static double pair_gap(const pair_state *s) {
    double dx = s->r[0] - s->r[2], dy = s->r[1] - s->r[3];
    return sqrt(dx * dx + dy * dy) - 1.0;
}

/* First contact time by integration up to t_max, INFINITY if none. */
static double brute_contact(const double dr[2], const double vi[2], const double vj[2], double gamma, double t_max) {
    pair_state s = {{dr[0], dr[1], 0, 0}, {vi[0], vi[1], vj[0], vj[1]}};
    double t = 0;
    while (t < t_max) {
        pair_state n = rk4(s, gamma, RK_STEP);
        if (pair_gap(&n) <= 0) {
            double lo = 0, hi = RK_STEP;
            while (hi - lo > 1e-13) {
                double mid = 0.5 * (lo + hi);
                pair_state m = rk4(s, gamma, mid);
                if (pair_gap(&m) <= 0)
                    hi = mid;
                else
                    lo = mid;
            }
            return t + 0.5 * (lo + hi);
        }
        s = n;
        t += RK_STEP;
    }
    return INFINITY;
}

/* ---- tests ------------------------------------------------------------------------------- */

static void test_collision_rule(void) {
    const double alpha = 0.83, delta = 0.0413;
    double n[2] = {cos(0.713), sin(0.713)};
    double vi[2] = {-0.2385, 0.1171}, vj[2] = {0.3412, -0.0593};
    double vi0[2] = {vi[0], vi[1]}, vj0[2] = {vj[0], vj[1]};
    double g = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
    CHECK(g < 0);
    vb_cg_collision_rule(alpha, delta, n, vi, vj);
    /* momentum */
    CHECK_NEAR(vi[0] + vj[0], vi0[0] + vj0[0], TOL_EXACT);
    CHECK_NEAR(vi[1] + vj[1], vi0[1] + vj0[1], TOL_EXACT);
    /* outgoing normal speed alpha |g| + 2 Delta; tangential part unchanged */
    double g1 = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
    CHECK_NEAR(g1, alpha * fabs(g) + 2 * delta, TOL_EXACT);
    double t0 = -(vi0[0] - vj0[0]) * n[1] + (vi0[1] - vj0[1]) * n[0];
    double t1 = -(vi[0] - vj[0]) * n[1] + (vi[1] - vj[1]) * n[0];
    CHECK_NEAR(t1, t0, TOL_EXACT);
}

static void test_prediction_drag(void) {
    struct {
        double gamma, dr[2], vi[2], vj[2];
    } cases[] = {
        {0.0237, {3.385, 0.412}, {-0.2385, 0.0171}, {0.0412, -0.0093}},  /* head-on-ish, drag slows it */
        {0.0, {3.385, 0.412}, {-0.2385, 0.0171}, {0.0412, -0.0093}},     /* same without drag */
        {0.0912, {-2.731, 1.913}, {0.1913, -0.1382}, {-0.1026, 0.0517}}, /* strong drag, still hits */
        {0.13, {3.385, 0.412}, {-0.2385, 0.0171}, {0.0412, -0.0093}},    /* drag stops it short */
        {0.0137, {2.11, 1.05}, {-0.31, 0.0}, {0.0, 0.0}},                /* grazing miss (b > sigma) */
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        double t = vb_cg_pair_contact_time(cases[k].gamma, 1.0, cases[k].dr, cases[k].vi, cases[k].vj);
        double tb = brute_contact(cases[k].dr, cases[k].vi, cases[k].vj, cases[k].gamma, 120.0);
        if (isinf(tb)) {
            CHECK(isinf(t));
        } else {
            CHECK_REL(t, tb, TOL_PREDICT);
        }
    }
    /* the drag-stopped case would collide without drag: the test is not vacuous */
    CHECK(isfinite(vb_cg_pair_contact_time(0.0, 1.0, cases[3].dr, cases[3].vi, cases[3].vj)));
}

/* Two disks in a large box, state set by hand. */
static vb_cg *two_disks(double gamma, double alpha, double delta, double tau_s, vb_err *err) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 2;
    p.phi = 0.002;
    p.gamma = gamma;
    p.alpha = alpha;
    p.delta = delta;
    p.tau_s = tau_s;
    p.melt = 0;
    return vb_cg_create(&p, err);
}

/* The engine's collision time and post-collision velocities, with drag, against integration. */
static void test_engine_pair_with_drag(void) {
    const double gamma = 0.0237, alpha = 0.83, delta = 0.0413;
    vb_err err;
    vb_cg *w = two_disks(gamma, alpha, delta, INFINITY, &err);
    CHECK(w != NULL);
    if (!w) return;
    double x[2] = {13.385, 10.0}, y[2] = {10.412, 10.0}, vx[2] = {-0.2385, 0.0412}, vy[2] = {0.0171, -0.0093};
    CHECK(vb_cg_set_state(w, x, y, vx, vy, NULL, &err) == VB_OK);
    double dr[2] = {x[0] - x[1], y[0] - y[1]}, vi[2] = {vx[0], vy[0]}, vj[2] = {vx[1], vy[1]};
    double tc = brute_contact(dr, vi, vj, gamma, 120.0);
    CHECK(isfinite(tc));
    CHECK(vb_cg_run_until(w, tc - 1e-6, &err) == VB_OK);
    CHECK(vb_cg_collisions(w) == 0);
    CHECK(vb_cg_run_until(w, tc + 1e-6, &err) == VB_OK);
    CHECK(vb_cg_collisions(w) == 1);
    /* expected: exact coasting to tc, the rule with real velocities, coasting again */
    double f = exp(-gamma * tc), s = -expm1(-gamma * tc) / gamma;
    double ri[2] = {x[0] + vx[0] * s, y[0] + vy[0] * s}, rj[2] = {x[1] + vx[1] * s, y[1] + vy[1] * s};
    double d = hypot(ri[0] - rj[0], ri[1] - rj[1]);
    CHECK_NEAR(d, 1.0, 1e-9);
    double n[2] = {(ri[0] - rj[0]) / d, (ri[1] - rj[1]) / d};
    double ui[2] = {vx[0] * f, vy[0] * f}, uj[2] = {vx[1] * f, vy[1] * f};
    vb_cg_collision_rule(alpha, delta, n, ui, uj);
    const double later = 4.385;
    CHECK(vb_cg_run_until(w, tc + later, &err) == VB_OK);
    CHECK(vb_cg_collisions(w) == 1);
    vb_frame *fr = frame_for(w);
    CHECK(vb_cg_fill_frame(w, fr) == VB_OK);
    double g2 = exp(-gamma * later), s2 = -expm1(-gamma * later) / gamma;
    CHECK_NEAR(fr->vx[0], ui[0] * g2, 1e-9);
    CHECK_NEAR(fr->vy[0], ui[1] * g2, 1e-9);
    CHECK_NEAR(fr->vx[1], uj[0] * g2, 1e-9);
    CHECK_NEAR(fr->vy[1], uj[1] * g2, 1e-9);
    CHECK_NEAR(fr->x[0], ri[0] + ui[0] * s2, 1e-8);
    CHECK_NEAR(fr->y[1], rj[1] + uj[1] * s2, 1e-8);
    CHECK_NEAR(fr->since[0], later, 1e-6);
    vb_frame_destroy(fr);
    vb_cg_destroy(w);
}

/* An isolated disk stops after |v0|/gamma (crossing the periodic boundary on the way); the
 * engine detects the absorbing state and reports that no collision ever happened. */
static void test_isolated_travel(void) {
    const double gamma = 0.0137, v0 = 0.2385, th = 0.61;
    vb_err err;
    vb_cg *w = two_disks(gamma, 0.95, 0.025, INFINITY, &err);
    CHECK(w != NULL);
    if (!w) return;
    double L = vb_cg_box(w);
    double x[2] = {30.3, 15.0}, y[2] = {35.1, 20.0}, vx[2] = {v0 * cos(th), 0}, vy[2] = {v0 * sin(th), 0};
    CHECK(vb_cg_set_state(w, x, y, vx, vy, NULL, &err) == VB_OK);
    vb_frame *fr = frame_for(w);
    /* mid-flight: r(t) = r0 + v0 (1 - e^{-gamma t}) / gamma */
    const double t1 = 23.85;
    CHECK(vb_cg_run_until(w, t1, &err) == VB_OK);
    vb_cg_fill_frame(w, fr);
    double s1 = -expm1(-gamma * t1) / gamma;
    CHECK_NEAR(fr->x[0], fmod(x[0] + vx[0] * s1, L), 1e-10);
    CHECK_NEAR(fr->y[0], fmod(y[0] + vy[0] * s1, L), 1e-10);
    CHECK_NEAR(fr->vx[0], vx[0] * exp(-gamma * t1), 1e-12);
    CHECK(vb_cg_run_until(w, 6000.0, &err) == VB_OK);
    vb_cg_fill_frame(w, fr);
    double travel = v0 / gamma;
    CHECK(travel > 0.5 * L); /* long enough to wrap */
    double ex = fmod(x[0] + travel * cos(th), L), ey = fmod(y[0] + travel * sin(th), L);
    CHECK_NEAR(fr->x[0], ex, 1e-9);
    CHECK_NEAR(fr->y[0], ey, 1e-9);
    CHECK_NEAR(fr->x[1], x[1], 0);
    double ta = -1;
    CHECK(vb_cg_absorbing(w, &ta) == 1);
    CHECK(ta == 0);
    CHECK(vb_cg_collisions(w) == 0);
    /* T decays as exp(-2 gamma t) */
    double T0 = 0.5 * v0 * v0 / 2.0;
    CHECK_REL(vb_cg_temperature(w), T0 * exp(-2 * gamma * 6000.0), 1e-9);
    vb_frame_destroy(fr);
    vb_cg_destroy(w);
}

/* The synchronization rule: Delta_ij = Delta only if i or j collided less than tau_s ago. */
static void test_sync_rule(void) {
    const double alpha = 0.83, delta = 0.0513, tau_s = 5.17;
    double x[2] = {12.4, 10.0}, y[2] = {10.0, 10.0}, vx[2] = {-0.2385, 0.1412}, vy[2] = {0, 0};
    double g = vx[0] - vx[1];
    for (int active = 0; active <= 1; active++) {
        vb_err err;
        vb_cg *w = two_disks(0.0, alpha, delta, tau_s, &err);
        CHECK(w != NULL);
        if (!w) return;
        double since[2] = {active ? 1.13 : INFINITY, active ? 5.9 : 5.5};
        CHECK(vb_cg_set_state(w, x, y, vx, vy, since, &err) == VB_OK);
        CHECK_NEAR(vb_cg_sync_fraction(w), active ? 0.5 : 1.0, 0);
        /* contact after (|dx| - 1)/|g| = 3.68: disk 0 then collided 4.81 < tau_s ago (active case),
         * disk 1 more than tau_s ago (both cases) */
        double tc = (x[0] - x[1] - 1.0) / fabs(g);
        CHECK(vb_cg_run_until(w, tc + 0.5, &err) == VB_OK);
        CHECK(vb_cg_collisions(w) == 1);
        vb_frame *fr = frame_for(w);
        vb_cg_fill_frame(w, fr);
        double gout = fr->vx[0] - fr->vx[1];
        CHECK_NEAR(gout, alpha * fabs(g) + (active ? 2 * delta : 0), TOL_EXACT);
        CHECK_NEAR(vb_cg_sync_fraction(w), 0.0, 0);
        CHECK_NEAR(fr->since[0], 0.5, 1e-9);
        vb_frame_destroy(fr);
        vb_cg_destroy(w);
    }
}

static double frame_energy(const vb_frame *f, double *px, double *py) {
    double e = 0, mx = 0, my = 0;
    for (size_t i = 0; i < f->n; i++) {
        e += 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
        mx += f->vx[i];
        my += f->vy[i];
    }
    *px = mx;
    *py = my;
    return e;
}

static void elastic_run(vb_cg_neighbour nb) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 1000;
    p.phi = 0.5;
    p.alpha = 1;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 1.385;
    p.seed = 2385;
    p.neighbour = nb;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    CHECK(vb_cg_neighbour_used(w) == nb);
    vb_frame *f = frame_for(w);
    vb_cg_fill_frame(w, f);
    double px0, py0, e0 = frame_energy(f, &px0, &py0);
    CHECK_REL(e0 / (double)p.N, p.T0, TOL_EXACT);
    CHECK(fabs(px0) < 1e-12 && fabs(py0) < 1e-12);
    double t = 0;
    while (vb_cg_collisions(w) < 100000) {
        t += 1.37;
        CHECK(vb_cg_run_until(w, t, &err) == VB_OK);
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
    }
    vb_cg_fill_frame(w, f);
    double px, py, e = frame_energy(f, &px, &py);
    CHECK_REL(e, e0, TOL_CHAIN);
    CHECK(fabs(px) < 1e-10 && fabs(py) < 1e-10);
    CHECK_REL(vb_cg_temperature(w), p.T0, TOL_CHAIN);
    vb_frame_destroy(f);
    vb_cg_destroy(w);
}

static void test_elastic_conservation_cells(void) { elastic_run(VB_CG_NEIGHBOUR_CELLS); }
static void test_elastic_conservation_nlist(void) { elastic_run(VB_CG_NEIGHBOUR_NLIST); }

/* Elastic disks at phi = 0.1: the collision rate per disk equals Enskog's 2 n sigma chi sqrt(pi T/m)
 * with Henderson's chi. Statistical error of 4e5 collisions ~0.2 %, finite-size and chi errors
 * below 0.5 % at this density: the 2 % tolerance is the one of the specification. */
static void test_enskog_rate(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 4000;
    p.phi = 0.1;
    p.alpha = 1;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 0.7385;
    p.seed = 17;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    double om = vb_cg_enskog_frequency(p.phi, p.T0);
    CHECK(vb_cg_run_until(w, 20.0 / om, &err) == VB_OK);
    vb_cg_reset_averages(w);
    CHECK(vb_cg_run_until(w, 220.0 / om, &err) == VB_OK);
    double rate = vb_cg_collision_rate(w);
    CHECK_REL(rate, vb_cg_enskog_frequency(p.phi, vb_cg_mean_temperature(w)), 0.02);
    CHECK_REL(vb_cg_mean_temperature(w), p.T0, TOL_CHAIN);
    vb_cg_destroy(w);
}

/* Cells and neighbour lists, started from the same state, follow the same trajectory until
 * chaos amplifies their different round-off (3 collisions per disk: far below 1e-6). */
static void test_neighbour_modes_agree(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 600;
    p.phi = 0.55;
    p.T0 = 0.05;
    p.seed = 99;
    p.neighbour = VB_CG_NEIGHBOUR_CELLS;
    vb_err err;
    vb_cg *a = vb_cg_create(&p, &err);
    p.neighbour = VB_CG_NEIGHBOUR_NLIST;
    vb_cg *b = vb_cg_create(&p, &err);
    CHECK(a && b);
    if (!a || !b) return;
    vb_frame *f = frame_for(a), *g = frame_for(b);
    vb_cg_fill_frame(a, f);
    CHECK(vb_cg_set_state(b, f->x, f->y, f->vx, f->vy, f->since, &err) == VB_OK);
    CHECK(vb_cg_set_state(a, f->x, f->y, f->vx, f->vy, f->since, &err) == VB_OK);
    double t = 3.0 / vb_cg_enskog_frequency(p.phi, p.T0);
    CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
    CHECK(vb_cg_run_until(b, t, &err) == VB_OK);
    CHECK(vb_cg_collisions(a) == vb_cg_collisions(b));
    CHECK(vb_cg_collisions(a) > 500);
    CHECK(frames_max_diff(a, b, f, g, 1) < 1e-6);
    vb_frame_destroy(f);
    vb_frame_destroy(g);
    vb_cg_destroy(a);
    vb_cg_destroy(b);
}

/* A dense hexagonal cluster (nearest distance 1.02 sigma, local packing 0.87) in a dilute box:
 * the cells, sized for the mean density (about 4 sigma), must grow their arrays far beyond the
 * initial capacity, and the calendar takes the burst of events of the cluster. Cells and
 * neighbour lists follow the same trajectory over 3 collisions per disk (round-off only, far
 * below 1e-6); over 200 collisions per disk energy and momentum stay at round-off
 * (TOL_CHAIN) and no overlap appears. */
static void test_dense_cluster(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 361;
    p.phi = 0.04;
    p.alpha = 1;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 0.7385;
    p.melt = 0;
    p.seed = 2024;
    p.neighbour = VB_CG_NEIGHBOUR_CELLS;
    vb_err err;
    vb_cg *a = vb_cg_create(&p, &err);
    p.neighbour = VB_CG_NEIGHBOUR_NLIST;
    vb_cg *b = vb_cg_create(&p, &err);
    CHECK(a && b);
    if (!a || !b) {
        vb_cg_destroy(a);
        vb_cg_destroy(b);
        return;
    }
    const double L = vb_cg_box(a), sp = 1.02;
    double x[361], y[361], vx[361], vy[361], mx = 0, my = 0;
    for (int k = 0; k < 361; k++) {
        int ix = k % 19, iy = k / 19;
        x[k] = 0.5 * L + (ix - 9 + 0.5 * (iy & 1)) * sp;
        y[k] = 0.5 * L + (iy - 9) * sp * sqrt(3.0) / 2;
        vx[k] = 0.93 * sin(1.37 * k + 0.2);
        vy[k] = 0.81 * cos(2.11 * k);
        mx += vx[k] / 361;
        my += vy[k] / 361;
    }
    for (int k = 0; k < 361; k++) {
        vx[k] -= mx;
        vy[k] -= my;
    }
    CHECK(vb_cg_set_state(a, x, y, vx, vy, NULL, &err) == VB_OK);
    CHECK(vb_cg_set_state(b, x, y, vx, vy, NULL, &err) == VB_OK);
    vb_frame *f = frame_for(a), *g = frame_for(b);
    vb_cg_fill_frame(a, f);
    double px0, py0, e0 = frame_energy(f, &px0, &py0);
    double t = 0;
    while (vb_cg_collisions(a) < 3u * 361u) {
        t += 0.01;
        CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
    }
    CHECK(vb_cg_run_until(b, t, &err) == VB_OK);
    CHECK(vb_cg_collisions(a) == vb_cg_collisions(b));
    vb_cg_fill_frame(a, f);
    vb_cg_fill_frame(b, g);
    double worst = 0;
    for (size_t i = 0; i < f->n; i++) {
        double dx = fabs(f->x[i] - g->x[i]), dy = fabs(f->y[i] - g->y[i]);
        if (dx > 0.5 * f->lx) dx = f->lx - dx;
        if (dy > 0.5 * f->ly) dy = f->ly - dy;
        worst = fmax(worst, fmax(dx, dy));
    }
    CHECK(worst < 1e-6);
    while (vb_cg_collisions(a) < 200u * 361u) {
        t += 0.05;
        CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
        CHECK(vb_cg_max_overlap(a) < TOL_OVERLAP);
    }
    vb_cg_fill_frame(a, f);
    double px, py, e = frame_energy(f, &px, &py);
    CHECK_REL(e, e0, TOL_CHAIN);
    CHECK(fabs(px - px0) < 1e-10 && fabs(py - py0) < 1e-10);
    vb_frame_destroy(f);
    vb_frame_destroy(g);
    vb_cg_destroy(a);
    vb_cg_destroy(b);
}

/* Skipping to the end once the state is absorbing gives the same T(t) and positions as
 * resynchronizing every 1/gamma; after the last collision T decays as exp(-2 gamma t). */
static void test_absorbing_fast_forward(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 400;
    p.phi = 0.05;
    p.T0 = 0.01;
    p.seed = 4242;
    vb_err err;
    vb_cg *a = vb_cg_create(&p, &err);
    p.fast_forward = 0;
    vb_cg *b = vb_cg_create(&p, &err);
    CHECK(a && b);
    if (!a || !b) return;
    const double dt = 37.5, t_end = 3000.0;
    double Tlast = 0, tlast = 0, ta_seen = -1;
    int n_abs = 0;
    for (double t = dt; t <= t_end; t += dt) {
        CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
        CHECK(vb_cg_run_until(b, t, &err) == VB_OK);
        double Ta = vb_cg_temperature(a), Tb = vb_cg_temperature(b);
        CHECK_REL(Ta, Tb, 1e-11);
        double ta;
        if (vb_cg_absorbing(a, &ta)) {
            if (n_abs > 0) CHECK_REL(Ta, Tlast * exp(-2 * p.gamma * (t - tlast)), 1e-11);
            else ta_seen = ta;
            n_abs++;
            Tlast = Ta;
            tlast = t;
        }
    }
    CHECK(n_abs > 10);
    double tb;
    CHECK(vb_cg_absorbing(b, &tb) == 1);
    CHECK_NEAR(ta_seen, tb, 1e-9);
    CHECK(vb_cg_collisions(a) == vb_cg_collisions(b));
    CHECK(vb_cg_collisions(a) > 0);
    vb_frame *f = frame_for(a), *g = frame_for(b);
    CHECK(frames_max_diff(a, b, f, g, 0) < 1e-9);
    vb_frame_destroy(f);
    vb_frame_destroy(g);
    vb_cg_destroy(a);
    vb_cg_destroy(b);
}

/* Same seed: bit-identical state; another seed: a different one. */
static void test_same_seed(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 800;
    p.phi = 0.42;
    p.tau_s = 3.7;
    p.T0 = 0.02;
    p.seed = 31337;
    vb_err err;
    vb_cg *a = vb_cg_create(&p, &err), *b = vb_cg_create(&p, &err);
    p.seed = 31338;
    vb_cg *c = vb_cg_create(&p, &err);
    CHECK(a && b && c);
    if (!a || !b || !c) return;
    CHECK(vb_cg_state_hash(a) == vb_cg_state_hash(b));
    for (double t = 5; t <= 120; t += 5) {
        vb_cg_run_until(a, t, &err);
        vb_cg_run_until(b, t, &err);
        vb_cg_run_until(c, t, &err);
    }
    CHECK(vb_cg_collisions(a) > 10000);
    CHECK(vb_cg_state_hash(a) == vb_cg_state_hash(b));
    CHECK(vb_cg_temperature(a) == vb_cg_temperature(b));
    CHECK(vb_cg_state_hash(a) != vb_cg_state_hash(c));
    vb_cg_destroy(a);
    vb_cg_destroy(b);
    vb_cg_destroy(c);
}

/* The event calendar does not change the dynamics: the same runs with the bucket width left to
 * the engine, pinned so wide that every event shares one bucket (the calendar is then a linear
 * search for the earliest event: the reference queue) and pinned so narrow that nearly every
 * event waits in the overflow list, give bit-identical states, collision and event counts. The
 * runs cover a layer cooling towards the absorbing state below phi_c (the event rate falls by
 * decades: where the width used to go wrong), a dense elastic gas on neighbour lists and a
 * synchronizing layer with tau_s = 10. */
static void test_calendar_width_independent(void) {
    struct {
        double phi, T0, t_end, tau_s;
        int elastic;
    } sc[3] = {{0.1, 1e-2, 1500, INFINITY, 0}, {0.6, 1, 8, INFINITY, 1}, {0.19, 0.05, 600, 10, 0}};
    const double pins[2] = {1e6, 1e-7};
    for (int s = 0; s < 3; s++) {
        uint64_t h[3] = {0}, nc[3] = {0}, ne[3] = {0};
        for (int k = 0; k < 3; k++) {
            vb_cg_params p = vb_cg_params_default();
            p.N = 600;
            p.phi = sc[s].phi;
            p.T0 = sc[s].T0;
            p.tau_s = sc[s].tau_s;
            p.seed = 4242;
            if (sc[s].elastic) {
                p.alpha = 1;
                p.delta = 0;
                p.gamma = 0;
            }
            vb_err err;
            vb_cg *w = vb_cg_create(&p, &err);
            CHECK(w != NULL);
            if (!w) return;
            if (k > 0) cg_calendar_pin_width(w, pins[k - 1]);
            for (int j = 1; j <= 10; j++) CHECK(vb_cg_run_until(w, sc[s].t_end * j / 10, &err) == VB_OK);
            h[k] = vb_cg_state_hash(w);
            nc[k] = vb_cg_collisions(w);
            ne[k] = vb_cg_events(w);
            vb_cg_destroy(w);
        }
        CHECK(ne[0] > 20000);
        for (int k = 1; k < 3; k++) {
            CHECK(h[k] == h[0]);
            CHECK(nc[k] == nc[0]);
            CHECK(ne[k] == ne[0]);
        }
    }
}

/* The engine's collisions against an independent brute-force event-driven reference on a small
 * elastic system: from one state, the reference finds the earliest of all pair collisions
 * (every pair, nearest image: with L ~ 10 sigma the earliest collision is always between near
 * disks), moves every disk there and collides, over and over. The engine (calendar, cells or
 * lists, lazy updates, prefetching, rebases) must give the same pairs in the same order at the
 * same times. Both are exact up to rounding, which chaos amplifies (about 1e-16 growing by a
 * factor of ten every 50 collisions of 64 disks at phi = 0.3), so the run is kept to about 8
 * collisions per disk, where the times still agree to 1e-9 (measured: 2e-11 with cells at
 * phi = 0.3, 2e-13 with lists at 0.6; 2e-8 after 400; at phi = 0.05, where the growth is faster,
 * N = 256 spreads the same 250 collisions over more disks: 2e-11) and no near-tie can swap. */
static void reference_sequence(vb_cg_neighbour nb, double phi, long N, long K) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    p.alpha = 1;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 1;
    p.seed = 777;
    p.neighbour = nb;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_frame *f = vb_frame_create((size_t)N);
    CHECK(vb_cg_fill_frame(w, f) == VB_OK);
    const double L = f->lx, hL = 0.5 * L;
    double *x = malloc((size_t)N * sizeof *x), *y = malloc((size_t)N * sizeof *y);
    double *vx = malloc((size_t)N * sizeof *vx), *vy = malloc((size_t)N * sizeof *vy);
    int32_t *ri = malloc((size_t)K * sizeof *ri), *rj = malloc((size_t)K * sizeof *rj);
    double *rt = malloc((size_t)K * sizeof *rt);
    for (long i = 0; i < N; i++) {
        x[i] = f->x[i];
        y[i] = f->y[i];
        vx[i] = f->vx[i];
        vy[i] = f->vy[i];
    }
    /* the engine restarts from exactly these numbers */
    CHECK(vb_cg_set_state(w, x, y, vx, vy, NULL, &err) == VB_OK);
    double t = vb_cg_time(w);
    for (long i = 0; i < N; i++) { /* (set_state wraps positions into the box the same way) */
        x[i] -= L * floor(x[i] / L);
        y[i] -= L * floor(y[i] / L);
    }
    for (long k = 0; k < K; k++) {
        double best = INFINITY;
        long bi = -1, bj = -1;
        for (long i = 0; i < N; i++)
            for (long j = i + 1; j < N; j++) {
                double dx = x[i] - x[j], dy = y[i] - y[j];
                dx = dx > hL ? dx - L : (dx < -hL ? dx + L : dx);
                dy = dy > hL ? dy - L : (dy < -hL ? dy + L : dy);
                double dvx = vx[i] - vx[j], dvy = vy[i] - vy[j];
                double b = dx * dvx + dy * dvy;
                if (!(b < 0)) continue;
                double a = dvx * dvx + dvy * dvy, c = dx * dx + dy * dy - 1.0;
                double disc = b * b - a * c;
                if (!(disc > 0)) continue;
                double s = c > 0 ? (-b - sqrt(disc)) / a : 0.0;
                if (s < best) {
                    best = s;
                    bi = i;
                    bj = j;
                }
            }
        CHECK(bi >= 0);
        if (bi < 0) break;
        for (long i = 0; i < N; i++) {
            x[i] += vx[i] * best;
            y[i] += vy[i] * best;
            x[i] -= L * floor(x[i] / L);
            y[i] -= L * floor(y[i] / L);
        }
        t += best;
        double dx = x[bi] - x[bj], dy = y[bi] - y[bj];
        dx = dx > hL ? dx - L : (dx < -hL ? dx + L : dx);
        dy = dy > hL ? dy - L : (dy < -hL ? dy + L : dy);
        double r = sqrt(dx * dx + dy * dy), nx = dx / r, ny = dy / r;
        double G = (vx[bi] - vx[bj]) * nx + (vy[bi] - vy[bj]) * ny;
        vx[bi] -= G * nx;
        vy[bi] -= G * ny;
        vx[bj] += G * nx;
        vy[bj] += G * ny;
        ri[k] = (int32_t)bi;
        rj[k] = (int32_t)bj;
        rt[k] = t;
    }
    cg_coll_log log = {0};
    w->clog = &log;
    /* stop between collision K and K + 1 of the reference (the gap is about 1/(N rate)) */
    double t_end = rt[K - 1] + 1e-6;
    for (int s = 1; s <= 8; s++) CHECK(vb_cg_run_until(w, vb_cg_time(w) + (t_end - vb_cg_time(w)) / (9 - s), &err) == VB_OK);
    w->clog = NULL;
    CHECK(log.n == K);
    long same = 0;
    double dt_max = 0;
    for (long k = 0; k < K && k < log.n; k++) {
        int32_t a = log.i[k] < log.j[k] ? log.i[k] : log.j[k], b = log.i[k] < log.j[k] ? log.j[k] : log.i[k];
        int ok = a == ri[k] && b == rj[k];
        same += ok;
        if (!ok && same == k) {
            for (long q = k > 3 ? k - 3 : 0; q < k + 4 && q < K && q < log.n; q++)
                printf("  %ld: ref %d-%d t=%.15g  engine %d-%d t=%.15g\n", q, ri[q], rj[q], rt[q], log.i[q], log.j[q], log.t[q]);
        }
        if (ok) dt_max = fmax(dt_max, fabs(log.t[k] - rt[k]));
    }
    CHECK(same == K);
    CHECK(dt_max < 1e-9);
    printf("reference_sequence(%s, phi = %.2f, N = %ld): %ld of %ld collisions equal, max |dt| = %.2e\n",
           nb == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells", phi, N, same, K, dt_max);
    free(log.i);
    free(log.j);
    free(log.t);
    free(x);
    free(y);
    free(vx);
    free(vy);
    free(ri);
    free(rj);
    free(rt);
    vb_frame_destroy(f);
    vb_cg_destroy(w);
}

static void test_reference_sequence(void) {
    reference_sequence(VB_CG_NEIGHBOUR_CELLS, 0.3, 64, 250);
    reference_sequence(VB_CG_NEIGHBOUR_NLIST, 0.6, 64, 250);
    reference_sequence(VB_CG_NEIGHBOUR_CELLS, 0.05, 256, 250);
}

/* Lazy frames: an affine rebase maps only the disks that had events since the previous one, the
 * others when they are next read. A layer decaying below phi_c (most disks at rest for hundreds
 * of frames, the ring of frame maps wrapping around) gives the same state hash and counts as the
 * same run with every disk mapped at every rebase, also when snapshotted and restored midway
 * while disks lag. */
static void test_lazy_rebase(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 2000;
    p.phi = 0.08;
    p.T0 = 1e-2;
    p.seed = 99;
    p.fast_forward = 0; /* frames go on after the last collision */
    vb_err err;
    vb_cg *a = vb_cg_create(&p, &err), *b = vb_cg_create(&p, &err);
    CHECK(a && b);
    if (!a || !b) return;
    b->eager_rebase = 1;
    int lagging = 0;
    for (double t = 100; t <= 1.2e5; t += 100) {
        CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
        CHECK(vb_cg_run_until(b, t, &err) == VB_OK);
        if (t == 6000) {
            lagging = a->n_stale > 0;
            vb_bytes snap = {0};
            CHECK(vb_cg_snapshot(a, &snap, &err) == VB_OK);
            vb_bytes view = vb_bytes_view(snap.p, snap.n);
            vb_cg *c = vb_cg_restore(&view, &err);
            CHECK(c != NULL);
            vb_bytes_free(&snap);
            if (!c) break;
            CHECK(vb_cg_state_hash(c) == vb_cg_state_hash(a));
            vb_cg_destroy(a);
            a = c;
        }
    }
    CHECK(lagging);
    CHECK(b->n_stale == 0);
    CHECK(a->epoch > CG_EMAP); /* the ring of maps wrapped around */
    CHECK(vb_cg_collisions(a) > 4000);
    CHECK(vb_cg_state_hash(a) == vb_cg_state_hash(b));
    CHECK(vb_cg_collisions(a) == vb_cg_collisions(b));
    CHECK(vb_cg_events(a) == vb_cg_events(b));
    vb_cg_destroy(a);
    vb_cg_destroy(b);
}

/* A checkpoint and a resume: a cell snapshotted at t = 40 and restored continues event for
 * event: at t = 120 the same state hash, collision and event counts and window averages as the
 * cell that ran on. Two cells: the active model with drag (frame rebases, kicks, tau_s) in cells
 * mode at phi = 0.3, and elastic disks at phi = 0.7 in neighbour-list mode (list rebuilds). A
 * truncated snapshot and a foreign buffer are refused with VB_ERR_INPUT. */
static void test_snapshot_resume(void) {
    for (int k = 0; k < 2; k++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = 800;
        p.seed = 2385;
        if (k == 0) {
            p.phi = 0.3;
            p.alpha = 0.95;
            p.delta = 0.025;
            p.gamma = 0.01;
            p.tau_s = 3.7;
            p.T0 = 0.02;
        } else {
            p.phi = 0.7;
            p.alpha = 1;
            p.delta = 0;
            p.gamma = 0;
            p.T0 = 1;
        }
        vb_err err;
        vb_cg *a = vb_cg_create(&p, &err);
        CHECK(a != NULL);
        if (!a) return;
        for (double t = 5; t <= 40; t += 5) CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
        vb_bytes snap = {0};
        CHECK(vb_cg_snapshot(a, &snap, &err) == VB_OK);
        uint64_t h_mid = vb_cg_state_hash(a);
        vb_bytes view = vb_bytes_view(snap.p, snap.n);
        vb_cg *b = vb_cg_restore(&view, &err);
        CHECK(b != NULL);
        if (!b) {
            vb_cg_destroy(a);
            vb_bytes_free(&snap);
            return;
        }
        CHECK(vb_cg_state_hash(b) == h_mid);
        CHECK(vb_cg_neighbour_used(b) == vb_cg_neighbour_used(a));
        for (double t = 45; t <= 120; t += 5) {
            CHECK(vb_cg_run_until(a, t, &err) == VB_OK);
            CHECK(vb_cg_run_until(b, t, &err) == VB_OK);
        }
        CHECK(vb_cg_collisions(a) > 20000);
        CHECK(vb_cg_state_hash(b) == vb_cg_state_hash(a));
        CHECK(vb_cg_collisions(b) == vb_cg_collisions(a));
        CHECK(vb_cg_events(b) == vb_cg_events(a));
        CHECK(vb_cg_pressure(b) == vb_cg_pressure(a));
        CHECK(vb_cg_mean_temperature(b) == vb_cg_mean_temperature(a));
        CHECK(vb_cg_sync_fraction(b) == vb_cg_sync_fraction(a));
        vb_cg_destroy(a);
        vb_cg_destroy(b);
        vb_bytes cut = vb_bytes_view(snap.p, snap.n - 1);
        CHECK(vb_cg_restore(&cut, &err) == NULL);
        CHECK(err.code == VB_ERR_INPUT);
        vb_bytes_free(&snap);
    }
    unsigned char junk[256] = {9, 8, 7};
    vb_bytes jv = vb_bytes_view(junk, sizeof junk);
    vb_err err;
    CHECK(vb_cg_restore(&jv, &err) == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "not a cg snapshot");
}

/* Purely dissipative gas (Delta = 0, alpha = 0.3): the TC model keeps the run going through the
 * clustering regime: T falls by 1e3 and events per collision stay bounded. */
static void test_tc_model(void) {
    vb_cg_params p = vb_cg_params_default();
    p.N = 1000;
    p.phi = 0.35;
    p.alpha = 0.3;
    p.delta = 0;
    p.gamma = 0;
    p.T0 = 1.0;
    p.tc = 1e-4;
    p.seed = 5;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    double t = 0;
    while (vb_cg_temperature(w) > 1e-3 * p.T0 && vb_cg_collisions(w) < 2000u * (uint64_t)p.N) {
        t += 0.5 / sqrt(vb_cg_temperature(w));
        CHECK(vb_cg_run_until(w, t, &err) == VB_OK);
    }
    CHECK(vb_cg_temperature(w) <= 1e-3 * p.T0);
    CHECK((double)vb_cg_events(w) < 10.0 * (double)vb_cg_collisions(w));
    CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
    vb_cg_destroy(w);
}

static void expect_invalid(vb_cg_params p, const char *needle) {
    vb_err err;
    vb_err_clear(&err);
    vb_cg *w = vb_cg_create(&p, &err);
    CHECK(w == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, needle);
    vb_cg_destroy(w);
}

/* Initial lattices for small N at high phi (issue 16, item 9): N = 13, 16, 20, 64, 100 at
 * phi = 0.8 and N = 20 at 0.75 failed after the run's output existed. Every N either builds at
 * vb_cg_phi_max(N) with no overlap, or that limit is 0.8 (and it builds there); N > 170 all
 * reach 0.8. The limit is what the general lattice search finds: e.g. 13 and 20 disks form
 * tilted square lattices (13 = 2^2 + 3^2, 20 = 2^2 + 4^2: phi = pi / 4 exactly). */
static void test_lattice_small_n(void) {
    CHECK_NEAR(vb_cg_phi_max(13), M_PI / 4, 1e-8);
    CHECK_NEAR(vb_cg_phi_max(20), M_PI / 4, 1e-8);
    CHECK(vb_cg_phi_max(64) == 0.8 && vb_cg_phi_max(100) == 0.8 && vb_cg_phi_max(171) == 0.8 &&
          vb_cg_phi_max(20000) == 0.8);
    static const long ns[] = {10, 11, 13, 16, 19, 20, 21, 31, 36, 37, 49, 64, 66, 100, 170};
    for (size_t q = 0; q < sizeof ns / sizeof ns[0]; q++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = ns[q];
        /* at the limit itself the lattice gap is 1e-9 sigma (collisions every ~1e-9 tau-hat):
         * build at the limit, run a little below it */
        p.phi = vb_cg_phi_max(p.N);
        p.melt = 0;
        vb_err err;
        vb_cg *w = vb_cg_create(&p, &err);
        CHECK(w != NULL);
        if (!w) {
            fprintf(stderr, "N = %ld, phi = %.17g: %s\n", p.N, p.phi, err.msg);
            continue;
        }
        CHECK(vb_cg_max_overlap(w) <= 0);
        vb_cg_destroy(w);
        vb_cg_params below = p;
        below.phi = 0.97 * p.phi;
        below.melt = 2;
        w = vb_cg_create(&below, &err);
        CHECK(w != NULL);
        if (w) {
            CHECK(vb_cg_run_until(w, 1.0, &err) == VB_OK);
            CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
            vb_cg_destroy(w);
        }
        /* and just above the limit it is refused, before anything is built */
        if (p.phi < 0.8) {
            p.phi = nextafter(p.phi / (1.0 - 1e-12), 1.0);
            CHECK(vb_cg_params_validate(&p, &err) == VB_ERR_INPUT);
        }
    }
}

static void test_validation(void) {
    vb_cg_params d = vb_cg_params_default(), p;
    CHECK(vb_cg_params_validate(&d, NULL) == VB_OK);
    p = d; p.N = 1; expect_invalid(p, "cg.N = 1");
    p = d; p.N = 2000001; expect_invalid(p, "cg.N");
    p = d; p.phi = 0; expect_invalid(p, "cg.phi = 0: must be in [0.001, 0.8]");
    p = d; p.phi = 1e-11; expect_invalid(p, "cg.phi = 1e-11: must be in [0.001, 0.8]"); /* hung in start-up */
    p = d; p.phi = 0.85; expect_invalid(p, "cg.phi = 0.85");
    p = d; p.alpha = 1.3; expect_invalid(p, "cg.alpha = 1.3: must be in [0, 1]");
    p = d; p.delta = -0.1; expect_invalid(p, "cg.delta = -0.1");
    p = d; p.gamma = NAN; expect_invalid(p, "cg.gamma");
    p = d; p.tau_s = -1; expect_invalid(p, "cg.tau_s = -1");
    p = d; p.T0 = 0; expect_invalid(p, "cg.T0 = 0");
    p = d; p.last_coll = -2; expect_invalid(p, "cg.last_coll = -2");
    p = d; p.tc = -1; expect_invalid(p, "cg.tc = -1");
    p = d; p.melt = -1; expect_invalid(p, "cg.melt = -1");
    p = d; p.neighbour = (vb_cg_neighbour)7; expect_invalid(p, "cg.neighbour = 7");
    p = d; p.fast_forward = 3; expect_invalid(p, "cg.fast_forward = 3");
    p = d; p.N = 2; p.phi = 0.7; expect_invalid(p, "box side L");
    /* the initial lattice of 13 disks fits up to phi = pi / 4 (a square lattice of 13 sites); the
     * hexagonal lattices of earlier versions stopped near 0.72 (and the run failed after its
     * output existed) */
    p = d; p.N = 13; p.phi = 0.8; expect_invalid(p, "cg.phi = 0.8 with cg.N = 13: must be at most 0.785398 for this N");
    /* runtime misuse */
    vb_err err;
    vb_cg *w = two_disks(0.01, 0.9, 0.02, INFINITY, &err);
    CHECK(w != NULL);
    if (!w) return;
    CHECK(vb_cg_run_until(w, 1.0, &err) == VB_OK);
    CHECK(vb_cg_run_until(w, 0.5, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "before the current time");
    CHECK(vb_cg_run_until(w, INFINITY, &err) == VB_ERR_INPUT);
    double x[2] = {3.0, 3.5}, y[2] = {3.0, 3.2}, v[2] = {0, 0};
    CHECK(vb_cg_set_state(w, x, y, v, v, NULL, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "overlap");
    vb_frame *small = vb_frame_create(1);
    CHECK(vb_cg_fill_frame(w, small) == VB_ERR_INPUT);
    vb_frame_destroy(small);
    vb_cg_destroy(w);
}

/* Closed forms against their definitions. */
static void test_closed_forms(void) {
    const double phi = 0.3385;
    CHECK_REL(vb_cg_henderson_chi(phi), (1 - 7 * phi / 16) / ((1 - phi) * (1 - phi)), TOL_EXACT);
    CHECK_REL(vb_cg_henderson_z(phi), (1 + phi * phi / 8) / ((1 - phi) * (1 - phi)), TOL_EXACT);
    CHECK_REL(vb_cg_enskog_frequency(phi, 0.2385), 8 * phi * vb_cg_henderson_chi(phi) / sqrt(M_PI) * sqrt(0.2385),
              TOL_EXACT);
}

/* Memory per disk stays below the 500-byte budget in both neighbour modes and at low density. */
static void test_memory_budget(void) {
    const double phis[3] = {0.05, 0.3, 0.75};
    for (int k = 0; k < 3; k++) {
        vb_cg_params p = vb_cg_params_default();
        p.N = 20000;
        p.phi = phis[k];
        p.melt = 0;
        vb_err err;
        vb_cg *w = vb_cg_create(&p, &err);
        CHECK(w != NULL);
        if (!w) continue;
        CHECK((double)vb_cg_memory_bytes(w) / (double)p.N < 500.0);
        CHECK(vb_cg_max_overlap(w) < TOL_OVERLAP);
        vb_cg_destroy(w);
    }
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"collision_rule", test_collision_rule},
        {"snapshot_resume", test_snapshot_resume},
        {"prediction_drag", test_prediction_drag},
        {"engine_pair_with_drag", test_engine_pair_with_drag},
        {"isolated_travel", test_isolated_travel},
        {"sync_rule", test_sync_rule},
        {"elastic_conservation_cells", test_elastic_conservation_cells},
        {"elastic_conservation_nlist", test_elastic_conservation_nlist},
        {"enskog_rate", test_enskog_rate},
        {"neighbour_modes_agree", test_neighbour_modes_agree},
        {"dense_cluster", test_dense_cluster},
        {"absorbing_fast_forward", test_absorbing_fast_forward},
        {"same_seed", test_same_seed},
        {"tc_model", test_tc_model},
        {"validation", test_validation},
        {"lattice_small_n", test_lattice_small_n},
        {"closed_forms", test_closed_forms},
        {"memory_budget", test_memory_budget},
        {"calendar_width_independent", test_calendar_width_independent},
        {"lazy_rebase", test_lazy_rebase},
        {"reference_sequence", test_reference_sequence},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
