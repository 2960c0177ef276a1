/* Unit tests of the DEM engine: contact law (restitution, contact time, friction, rolling),
 * integrator (energy conservation order, a grain on a vibrating plate against GSL rk8pd),
 * determinism over thread counts, initial states, validation and failure reports.
 * Reference values come from contact mechanics (Hertz, Mindlin-Coulomb) or from an independent
 * integration, never from the engine itself. */
#include "check.h"
#include "dem_impact.h"
#include "vibro/dem.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>
#include <gsl/gsl_sf_gamma.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double TWO_PI = 6.283185307179586;

/* Tolerances (see each test for the reason). */
static const double TOL_RESTITUTION = 0.005;   /* issue: measured e within 0.5 % of the requested one */
static const double TOL_CONTACT_TIME = 0.02;   /* issue: contact time within 2 % of Hertz */
static const double TOL_CONTACT_TIME_E1 = 0.003; /* e = 1: pure Hertz; interpolated crossings, (dt/t_c)^2 ~ 1e-3 */

/* Material of the tests in reduced units (sigma, 1/f, m): Hertz K of a grain-plate contact. */
static double estar_reduced(const vb_dem_params *p) {
    double stress = p->m * p->f * p->f / p->sigma;
    return p->E / (2.0 * (1.0 - p->nu * p->nu)) / stress;
}

/* Hertz contact time (Johnson 1985, eq. 11.24 with m*, R*, E*) in drive periods. */
static double hertz_tc(double m_eff, double R_eff, double Estar, double v) {
    double dmax = pow(15.0 * m_eff * v * v / (16.0 * Estar * sqrt(R_eff)), 0.4);
    double I = 0.4 * gsl_sf_beta(0.4, 0.5); /* int_0^1 dx / sqrt(1 - x^(5/2)) */
    return 2.0 * I * dmax / v;
}

/* Head-on impacts from the first gaps 0.00317 sigma (floor) and 0.00371 sigma (grain-grain). */
static void head_on(double e, double v, int plate, double *e_meas, double *t_contact) {
    dem_head_on(e, v, plate, plate ? 0.00317 : 0.00371, e_meas, t_contact);
}

/* Head-on impacts at e = 0.9 over speeds spanning a factor 8 around the calibration speed, and
 * at e = 1 (pure Hertz); grain-grain (plate = 0: m* = 1/2, R* = 1/4) or grain-plate (the plate
 * a wall of the grain's material: m* = 1, R* = 1/2). Returns the worst |e/e0 - 1| and
 * |t_c/t_Hertz - 1| at e = 0.9 and the e = 1 contact-time error. */
static void headon_checks(int plate, double *worst_e, double *worst_t, double *err_t1) {
    vb_dem_params p = dem_two_body_params(0.9, 0.66);
    double Es = estar_reduced(&p), ms = plate ? 1.0 : 0.5, Rs = plate ? 0.5 : 0.25;
    const double speeds[] = {0.2385, 0.66, 1.913};
    *worst_e = *worst_t = 0;
    for (int k = 0; k < 3; k++) {
        double e, tc, tc_h = hertz_tc(ms, Rs, Es, speeds[k]);
        head_on(0.9, speeds[k], plate, &e, &tc);
        CHECK_REL(e, 0.9, TOL_RESTITUTION);
        CHECK_REL(tc, tc_h, TOL_CONTACT_TIME);
        *worst_e = fmax(*worst_e, fabs(e / 0.9 - 1));
        *worst_t = fmax(*worst_t, fabs(tc / tc_h - 1));
    }
    double e, tc, tc1 = hertz_tc(ms, Rs, Es, 0.66);
    head_on(1.0, 0.66, plate, &e, &tc);
    CHECK_REL(e, 1.0, TOL_RESTITUTION);
    CHECK_REL(tc, tc1, TOL_CONTACT_TIME_E1);
    *err_t1 = fabs(tc / tc1 - 1);
}

static void test_headon_grain_grain(void) {
    double worst_e, worst_t, err_t1, e, tc;
    headon_checks(0, &worst_e, &worst_t, &err_t1);
    /* strong damping: the same bound (the damping sees predicted full-step velocities and the
     * onset mean of d^(1/4), so the restitution no longer depends on where the first contact
     * step falls) */
    head_on(0.6, 0.66, 0, &e, &tc);
    CHECK_REL(e, 0.6, TOL_RESTITUTION);
    fprintf(stderr, "  worst |e/e0 - 1| = %.2g (e0 = 0.9), %.2g (e0 = 0.6); worst |t_c/t_Hertz - 1| = %.2g (e0 = 0.9), "
            "%.2g (e = 1)\n", worst_e, fabs(e / 0.6 - 1), worst_t, err_t1);
}

static void test_headon_grain_plate(void) {
    double worst_e, worst_t, err_t1;
    headon_checks(1, &worst_e, &worst_t, &err_t1);
    fprintf(stderr, "  worst |e/e0 - 1| = %.2g, worst |t_c/t_Hertz - 1| = %.2g (e0 = 0.9); e = 1: t_c off by %.2g\n",
            worst_e, worst_t, err_t1);
}

/* The continuous-time damping relation against its known limits: e(c = 0) = 1 and the value
 * stays monotone; the calibrated c reproduces e when fed back (bisection converged). */
static void test_damping_relation(void) {
    double em;
    double c9 = vb_dem_damping_for_restitution(0.9, 0, &em);
    CHECK_NEAR(em, 0.9, 1e-6);
    double c5 = vb_dem_damping_for_restitution(0.5, 0, &em);
    CHECK_NEAR(em, 0.5, 1e-6);
    CHECK(c5 > c9 && c9 > 0);
    double c1 = vb_dem_damping_for_restitution(1.0, 0, &em);
    CHECK(c1 == 0);
    /* small damping: e = 1 - O(c); a weakly damped Hertz impact loses energy ~ linearly in c */
    double ca = vb_dem_damping_for_restitution(0.99, 0, NULL), cb = vb_dem_damping_for_restitution(0.98, 0, NULL);
    CHECK_REL(cb / ca, 2.0, 0.03);
}

/* Sphere on the still floor under gravity, launched at v0 without spin. Sliding friction mu m g
 * decelerates it and spins it up (torque mu m g R, I = 2/5 m R^2) until v = omega R, reached at
 * v = 5/7 v0 (the classic result, e.g. Goldstein / billiards); then it rolls on. */
static void test_rolling(void) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 1;
    p.phi = 0.05;
    p.A = 0;
    p.v_tc = 0.66;
    p.v0 = 0;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    double g = p.g / (p.sigma * p.f * p.f);
    double K = 4.0 / 3.0 * estar_reduced(&p) * sqrt(0.5);
    double d_eq = pow(g / K, 2.0 / 3.0); /* static Hertz overlap */
    double v0 = 2.385;
    vb_dem_grain gr = {1.7, 1.3, 0.5 - d_eq, v0, 0, 0, 0, 0, 0};
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    double t_roll = 2.0 * v0 / (7.0 * p.mu_gw * g);
    CHECK(vb_dem_run_until(w, 1.5 * t_roll, &err) == VB_OK);
    /* average over a further period (spring oscillation of the stuck contact averages out) */
    double sv = 0, sw = 0;
    int ns = 50;
    double t1 = vb_dem_time(w);
    for (int k = 0; k < ns; k++) {
        CHECK(vb_dem_run_until(w, t1 + (k + 1) * 0.02, &err) == VB_OK);
        vb_dem_get_grain(w, 0, &gr);
        sv += gr.vx;
        sw += gr.wy * 0.5;
    }
    sv /= ns;
    sw /= ns;
    /* 0.5 %: Coulomb sliding is exact; the residual error is the stick onset and the
     * tangential spring's oscillation amplitude */
    CHECK_REL(sv, 5.0 / 7.0 * v0, 0.005);
    CHECK_REL(sw, sv, 0.005); /* rolling without slipping: omega_y R = v_x */
    vb_dem_destroy(w);
}

/* Oblique impact on the still floor in the gross-sliding regime (v_t > 7/2 mu (1 + e) |v_n|):
 * the friction impulse is mu times the normal impulse, so (Maw, Barber & Fawcett 1976)
 *   v_t' = v_t - mu (1 + e) |v_n|,  omega' R = (5/2) mu (1 + e) |v_n|.
 * In the sticking regime (small v_t) the contact point oscillates on the Mindlin spring and
 * leaves with a positive tangential restitution below 1. */
static void oblique(double vt, double dt_per_tc, double *dvt, double *wr, double *e_n, double *slip_out) {
    vb_dem_params p = dem_two_body_params(0.9, 0.66);
    p.dt_per_tc = dt_per_tc;
    p.mu_gw = 0.3;
    p.N = 1;
    p.phi = 0.05;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    double vn = 0.66;
    vb_dem_grain gr = {1.7, 1.3, 0.5 + 0.00213, vt, 0, -vn, 0, 0, 0};
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    double tc = hertz_tc(1.0, 0.5, estar_reduced(&p), vn);
    CHECK(vb_dem_run_until(w, 3.0 * tc + 0.00213 / vn, &err) == VB_OK);
    vb_dem_get_grain(w, 0, &gr);
    *dvt = vt - gr.vx;
    *wr = gr.wy * 0.5;
    *e_n = gr.vz / vn;
    *slip_out = gr.vx - 0.5 * gr.wy; /* contact point velocity: v_x - R omega_y */
    vb_dem_destroy(w);
}

/* Low-incidence impact on a still plate in continuous time: normal overlap d (Hertz + Tsuji),
 * tangential spring xi and contact-point velocity u, whose effective mass is m / (1 + m R^2 / I)
 * = m / 3.5 for a solid sphere: u' = 3.5 F_t. Stick: F_t = -k_t xi - eta u, k_t = 8 G* sqrt(R* d),
 * xi' = u. Once |F_t| reaches mu F_n (as F_n falls to 0 at the end of the contact) the contact
 * slides: F_t = mu F_n in the direction it had. Returns u_out / u_in and the sliding share of
 * the contact time. */
typedef struct stick_sys {
    double K, G, T, mu;
    int sliding;
    double dir;
} stick_sys;

static void stick_forces(const stick_sys *s, const double y[], double *Fn, double *Ft) {
    double d = y[0] > 0 ? y[0] : 0;
    double fn = s->K * d * sqrt(d) + s->G * sqrt(sqrt(d)) * y[1];
    *Fn = fn > 0 ? fn : 0;
    *Ft = s->sliding ? s->dir * s->mu * *Fn : -s->T * sqrt(d) * y[2] - s->G * sqrt(sqrt(d)) * y[3];
}

static int stick_rhs(double t, const double y[], double dydt[], void *params) {
    (void)t;
    const stick_sys *s = params;
    double Fn, Ft;
    stick_forces(s, y, &Fn, &Ft);
    dydt[0] = y[1];
    dydt[1] = -Fn;
    dydt[2] = s->sliding ? 0 : y[3];
    dydt[3] = 3.5 * Ft;
    return GSL_SUCCESS;
}

static double stick_reference(double vt, double vn, double *slide_share) {
    vb_dem_params p = dem_two_body_params(0.9, 0.66);
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    vb_dem_destroy(w);
    double Es = estar_reduced(&p);
    double Gs = p.E / (2 * (1 + p.nu)) / (p.m * p.f * p.f / p.sigma) / (2 * (2 - p.nu));
    stick_sys s = {4.0 / 3.0 * Es * sqrt(0.5), 0, 8.0 * Gs * sqrt(0.5), 0.3, 0, 0};
    s.G = info.damp_gw * sqrt(s.K);
    gsl_odeiv2_system sys = {stick_rhs, NULL, 4, &s};
    double tc = hertz_tc(1.0, 0.5, Es, vn), h = tc / 20000;
    gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rk8pd, h, 1e-13, 1e-13);
    gsl_odeiv2_driver_set_hmax(d, h);
    double y[4] = {0, vn, 0, vt}, t = 0;
    long k = 0, nslide = 0;
    for (k = 1; k < 100000 && y[0] >= 0; k++) {
        CHECK(gsl_odeiv2_driver_apply(d, &t, k * h, y) == GSL_SUCCESS);
        double Fn, Ft;
        stick_forces(&s, y, &Fn, &Ft);
        if (!s.sliding && fabs(Ft) > s.mu * Fn) {
            s.sliding = 1;
            s.dir = Ft > 0 ? 1 : -1;
            gsl_odeiv2_driver_reset(d);
        }
        nslide += s.sliding;
    }
    gsl_odeiv2_driver_free(d);
    *slide_share = (double)nslide / (double)k;
    return y[3] / vt;
}

static void test_oblique_impact(void) {
    double dvt, wr, en, slip;
    double vn = 0.66, mu = 0.3;
    oblique(3.0 * vn, 30, &dvt, &wr, &en, &slip);
    CHECK_REL(en, 0.9, TOL_RESTITUTION);
    /* 0.5 %: the spring reaches the Coulomb limit within the first steps (k_t xi / mu F_n ~ 12
     * at onset here), after which the impulse ratio is exact */
    CHECK_REL(dvt, mu * (1 + en) * vn, 0.005);
    CHECK_REL(wr, 2.5 * mu * (1 + en) * vn, 0.005);
    /* sticking regime: the Mindlin spring never reaches the Coulomb bound; compare the
     * contact point's tangential restitution with rk8pd on the same stick equations */
    double vt0 = 0.1 * vn;
    oblique(vt0, 30, &dvt, &wr, &en, &slip);
    double share;
    double ref = stick_reference(vt0, vn, &share);
    fprintf(stderr, "  stick regime: u_out/u_in = %.4f (engine), %.4f (rk8pd), sliding %.1f %% of the contact\n",
            slip / vt0, ref, 100 * share);
    CHECK(dvt < mu * (1 + en) * vn);
    CHECK(share < 0.2); /* mostly stuck: this is the Mindlin regime */
    /* The tangential oscillation is 1.7x faster than the normal one (~18 steps of t_c/30 per
     * period). The damping sees predicted full-step velocities and a fresh spring starts from
     * the slip since the contact's onset, so the engine converges at second order: measured
     * 0.6572 (t_c/30), 0.6575 (t_c/120), 0.6574 (t_c/960). The reference keeps sliding once
     * it starts (the engine may re-stick in the last 5 % of the contact), which leaves 1.2e-3
     * between the two as dt -> 0: bound 4e-3. With half-step velocities in the damping and a
     * full-step first spring increment the engine gave 0.687 (t_c/30) and 0.661 (t_c/120). */
    double s30 = slip / vt0;
    CHECK_NEAR(s30, ref, 4e-3);
    oblique(vt0, 120, &dvt, &wr, &en, &slip);
    CHECK_NEAR(slip / vt0, ref, 4e-3);
    /* the step error itself: t_c/30 against t_c/120, measured 2.8e-4 (the first-order scheme: 0.026) */
    CHECK_NEAR(s30, slip / vt0, 1e-3);
    /* and where the contact's steps fall: steps from t_c/30 to t_c/60 all within the same 4e-3
     * of the reference (measured worst 2.3e-3, at t_c/42; a fresh spring grown over a whole step
     * gave errors jumping between 4e-3 and 4e-2 over this range) */
    double worst = 0;
    for (int k = 0; k <= 5; k++) {
        oblique(vt0, 30 + 6 * k, &dvt, &wr, &en, &slip);
        worst = fmax(worst, fabs(slip / vt0 - ref));
    }
    fprintf(stderr, "  stick regime over t_c/30 .. t_c/60: worst |u_out/u_in - rk8pd| = %.2g\n", worst);
    CHECK(worst < 4e-3);
    CHECK(ref > 0.4 && ref < 0.9); /* sanity: a 1.7x faster tangential oscillation, damped */
}

/* Restitution 1, no friction, still plates: the total energy (kinetic + gravity + Hertz) is
 * conserved up to the integrator's error, which for velocity Verlet shrinks as dt^2. The Hertz
 * force is C^1 only at contact onset, so we ask for an observed order above 1.5. */
static double energy_drift(double dt_per_tc) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 120;
    p.phi = 0.55;
    p.A = 0;
    p.v_tc = 2.0;
    p.dt_per_tc = dt_per_tc;
    p.e_gg = p.e_gw = 1.0;
    p.mu_gg = p.mu_gw = 0;
    p.v0 = 1.7;
    p.seed = 2385;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return NAN;
    double e0 = vb_dem_total_energy(w), worst = 0;
    for (int k = 1; k <= 40; k++) {
        CHECK(vb_dem_run_until(w, 0.005 * k, &err) == VB_OK);
        double de = fabs(vb_dem_total_energy(w) - e0) / fabs(e0);
        if (de > worst) worst = de;
    }
    vb_dem_counts c;
    vb_dem_get_counts(w, &c);
    CHECK(c.collisions_gg > 50); /* the test must exercise many contacts */
    vb_dem_destroy(w);
    return worst;
}

static void test_energy_conservation(void) {
    double e1 = energy_drift(12), e2 = energy_drift(24), e3 = energy_drift(48);
    fprintf(stderr, "  energy drift: %.3g %.3g %.3g (dt_per_tc 12, 24, 48)\n", e1, e2, e3);
    CHECK(e2 < 1e-3);
    CHECK(e1 / e2 > pow(2.0, 1.5));
    CHECK(e2 / e3 > pow(2.0, 1.5));
}

/* A single grain between the vibrating plates (no horizontal motion, so no friction), against
 * GSL's rk8pd on the same equations: z'' = -g + F_floor + F_ceil (Hertz + Tsuji). */
typedef struct ref_sys {
    double g, K, G, A, h;
} ref_sys;

static double wall_force(double d, double dd, const ref_sys *s) {
    if (d <= 0) return 0;
    double F = s->K * d * sqrt(d) + s->G * sqrt(sqrt(d)) * dd;
    return F > 0 ? F : 0;
}

static int ref_rhs(double t, const double y[], double dydt[], void *params) {
    const ref_sys *s = params;
    double zb = s->A * sin(TWO_PI * t), vb = TWO_PI * s->A * cos(TWO_PI * t);
    double df = 0.5 - (y[0] - zb), dc = 0.5 - (zb + s->h - y[0]);
    dydt[0] = y[1];
    dydt[1] = -s->g + wall_force(df, -(y[1] - vb), s) - wall_force(dc, y[1] - vb, s);
    return GSL_SUCCESS;
}

static double plate_grain_error(double dt_per_tc, double t_end) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 1;
    p.phi = 0.05;
    p.mu_gw = p.mu_gg = 0;
    p.dt_per_tc = dt_per_tc;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return NAN;
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    vb_dem_grain gr = {1.1, 2.2, 0.9137, 0, 0, 0.4123, 0, 0, 0};
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    ref_sys s;
    s.g = p.g / (p.sigma * p.f * p.f);
    s.K = 4.0 / 3.0 * estar_reduced(&p) * sqrt(0.5);
    s.G = info.damp_gw * sqrt(s.K); /* the damping law's input coefficient, m* = 1 */
    s.A = p.A;
    s.h = p.h;
    gsl_odeiv2_system sys = {ref_rhs, NULL, 2, &s};
    gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rk8pd, 1e-7, 1e-13, 1e-13);
    gsl_odeiv2_driver_set_hmax(d, 2e-5); /* never step over a whole impact (t_c ~ 3e-4 periods) */
    double y[2] = {gr.z, gr.vz}, t = 0;
    double worst = 0;
    int nsamp = 200;
    for (int k = 1; k <= nsamp; k++) {
        double tk = t_end * k / nsamp;
        CHECK(vb_dem_run_until(w, tk, &err) == VB_OK);
        double te = vb_dem_time(w);
        CHECK(gsl_odeiv2_driver_apply(d, &t, te, y) == GSL_SUCCESS);
        vb_dem_get_grain(w, 0, &gr);
        double e = fabs(gr.z - y[0]);
        if (e > worst) worst = e;
    }
    gsl_odeiv2_driver_free(d);
    vb_dem_counts c;
    vb_dem_get_counts(w, &c);
    CHECK(c.impacts_floor >= 3);
    vb_dem_destroy(w);
    return worst;
}

static void test_vibrating_plate_vs_rk8pd(void) {
    double t_end = 3.0;
    double e30 = plate_grain_error(30, t_end), e240 = plate_grain_error(240, t_end);
    fprintf(stderr, "  max |z - z_rk8pd| over 3 periods: %.3g sigma (t_c/30), %.3g sigma (t_c/240)\n", e30, e240);
    /* Dissipative impacts converge at second order in dt (predicted full-step velocities in the
     * damping, onset mean of d^(1/4)): measured 1.9e-3 sigma at t_c/30 after ~6 impacts, bounded
     * here by 3e-3 sigma (7.5 um); an 8x smaller step cut it 45x (5.1e-4, 2.1e-4, 4.2e-5 at
     * t_c/60, 120, 240). Bound 16x: first order gives 8x (the half-step damping law gave 3.4x
     * from t_c/30 to t_c/120). */
    CHECK(e30 < 3e-3);
    CHECK(e240 < e30 / 16);
}

/* Same seed: same final state for 1, 2 and 3 threads, in a dense active cell (soft: a soft
 * material and a thin skin, so that the neighbour list is rebuilt every few steps and the grains
 * are re-sorted many times). */
static uint64_t run_hash_x(int threads, long N, double phi, long steps, int soft) {
    vb_dem_params p = vb_dem_params_default();
    if (soft) {
        p.E = 1e8;
        p.skin = 0.02;
        /* validation allows for the start's fastest head-on impact (4.2 v0 per grain for 400
         * grains: an overlap of 0.022 sigma at this E); the guard's level leaves the trajectory be */
        p.max_overlap = 0.05;
    }
    p.N = N;
    p.phi = phi;
    p.v0 = 1.3;
    p.seed = 77;
    p.threads = threads;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return 0;
    CHECK(vb_dem_step(w, steps, &err) == VB_OK);
    vb_dem_counts c;
    vb_dem_get_counts(w, &c);
    CHECK(c.collisions_gg > 0);
    CHECK(c.impacts_floor > 0);
    if (soft) CHECK(c.rebuilds > 10 * 16); /* ten re-sorts at least */
    uint64_t h = vb_dem_hash(w);
    vb_dem_destroy(w);
    return h;
}

static uint64_t run_hash(int threads, long N, double phi, long steps) { return run_hash_x(threads, N, phi, steps, 0); }

/* The shared neighbour-list build and the re-sorts: the same state for 1, 2 and 3 threads. */
static void test_thread_determinism_sorted(void) {
    uint64_t h1 = run_hash_x(1, 400, 0.6, 3000, 1);
    CHECK(h1 == run_hash_x(2, 400, 0.6, 3000, 1));
    CHECK(h1 == run_hash_x(3, 400, 0.6, 3000, 1));
}

static void test_thread_determinism(void) {
    uint64_t h1 = run_hash(1, 300, 0.62, 4000);
    uint64_t h2 = run_hash(2, 300, 0.62, 4000);
    uint64_t h3 = run_hash(3, 300, 0.62, 4000);
    CHECK(h1 == h2);
    CHECK(h1 == h3);
    CHECK(h1 != run_hash(1, 300, 0.62, 4001)); /* the hash does see the state */
    /* cells stepped from inside a caller's parallel region (a sweep running runs side by side):
     * each cell then runs a team of one, with the same results */
    uint64_t hn[2] = {0, 0};
#ifdef _OPENMP
#pragma omp parallel for num_threads(2)
#endif
    for (int r = 0; r < 2; r++) hn[r] = run_hash(2, 300, 0.62, 4000);
    CHECK(hn[0] == h1);
    CHECK(hn[1] == h1);
}

/* A checkpoint and a resume: a dense frictional soft cell (sustained contacts, a build every
 * few steps, re-sorts) snapshotted at step 1300 and restored with 1 and with 2 threads runs on to
 * the same state, hash for hash, as the cell run straight to step 3000 (the forces of the
 * snapshot step, the contact histories, the build count that schedules the re-sorts all carry
 * over). A truncated snapshot and a foreign buffer are refused with VB_ERR_INPUT. */
static void test_snapshot_resume(void) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 400;
    p.phi = 0.6;
    p.E = 1e8;
    p.skin = 0.02;
    p.max_overlap = 0.05; /* as run_hash_x */
    p.v0 = 1.3;
    p.seed = 2385;
    p.threads = 1;
    vb_err err;
    vb_dem *a = vb_dem_create(&p, &err);
    CHECK(a != NULL);
    if (!a) return;
    CHECK(vb_dem_step(a, 1300, &err) == VB_OK);
    vb_bytes snap = {0};
    CHECK(vb_dem_snapshot(a, &snap, &err) == VB_OK);
    uint64_t h_mid = vb_dem_hash(a);
    CHECK(vb_dem_step(a, 1700, &err) == VB_OK);
    uint64_t h_end = vb_dem_hash(a);
    vb_dem_counts ca;
    vb_dem_get_counts(a, &ca);
    CHECK(ca.rebuilds > 100);
    vb_dem_destroy(a);
    for (int threads = 1; threads <= 2; threads++) {
        vb_bytes view = vb_bytes_view(snap.p, snap.n);
        vb_dem *b = vb_dem_restore(&view, threads, &err);
        CHECK(b != NULL);
        if (!b) continue;
        CHECK(vb_dem_steps(b) == 1300);
        CHECK(vb_dem_hash(b) == h_mid);
        CHECK(vb_dem_step(b, 1700, &err) == VB_OK);
        CHECK(vb_dem_hash(b) == h_end);
        vb_dem_counts cb;
        vb_dem_get_counts(b, &cb);
        CHECK(cb.rebuilds == ca.rebuilds);
        CHECK(cb.collisions_gg == ca.collisions_gg);
        CHECK(cb.impacts_floor == ca.impacts_floor);
        vb_dem_destroy(b);
    }
    vb_bytes cut = vb_bytes_view(snap.p, snap.n - 1);
    CHECK(vb_dem_restore(&cut, 1, &err) == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    unsigned char junk[256] = {1, 2, 3};
    vb_bytes jv = vb_bytes_view(junk, sizeof junk);
    CHECK(vb_dem_restore(&jv, 1, &err) == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "not a DEM snapshot");
    vb_bytes_free(&snap);
}

/* The spatial re-sort at every neighbour-list build renumbers the grains internally; the
 * caller's indices, the contact histories (whose sign flips when a pair's order swaps) and the
 * physics must not see it. A dense frictional cell (sustained contacts, 150+ builds in two
 * periods at a small skin) run with and without the sort: every grain, looked up by the caller's
 * index through get_grain and through a frame, must be where the unsorted run has it. The two
 * runs differ only in the order of force sums (round-off, observed identical to 1e-15 here);
 * the bound 1e-9 sigma leaves room for its growth. Dropping the sign flip of the history moves
 * T by 2e-3 relative in this cell. */
static void test_sort_invariance(void) {
    vb_dem *w[2];
    vb_err err;
    for (int k = 0; k < 2; k++) {
        vb_dem_params p = vb_dem_params_default();
        p.N = 400;
        p.phi = 0.7;
        p.h = 1.3;
        p.A = 0.05;
        p.E = 1e8;
        p.skin = 0.02;
        p.seed = 7;
        p.threads = 1;
        p.sort = k == 0;
        w[k] = vb_dem_create(&p, &err);
        CHECK(w[k] != NULL);
        if (!w[k]) return;
        CHECK(vb_dem_run_until(w[k], 2.0, &err) == VB_OK);
    }
    vb_dem_counts c;
    vb_dem_get_counts(w[0], &c);
    CHECK(c.rebuilds > 100);
    CHECK(c.collisions_gg > 100);
    vb_frame *f = vb_frame_create(400);
    CHECK(vb_dem_fill_frame(w[0], f) == 0);
    double worst = 0, worst_frame = 0, worst_v = 0;
    for (size_t i = 0; i < 400; i++) {
        vb_dem_grain a, b;
        CHECK(vb_dem_get_grain(w[0], i, &a) == 0);
        CHECK(vb_dem_get_grain(w[1], i, &b) == 0);
        worst = fmax(worst, fmax(fabs(a.x - b.x), fmax(fabs(a.y - b.y), fabs(a.z - b.z))));
        worst_v = fmax(worst_v, fmax(fabs(a.vx - b.vx), fmax(fabs(a.wz - b.wz), fabs(a.wx - b.wx))));
        double L = vb_dem_box(w[0]);
        double fx = a.x - L * floor(a.x / L);
        worst_frame = fmax(worst_frame, fmax(fabs(f->x[i] - fx), fabs(f->z[i] - a.z)));
    }
    fprintf(stderr, "  sorted vs unsorted after 2 periods: |dr| <= %.3g sigma, |dv|, |dw| <= %.3g\n", worst, worst_v);
    CHECK(worst < 1e-9);
    CHECK(worst_v < 1e-7);
    CHECK(worst_frame < 1e-9);
    CHECK_REL(vb_dem_temperature(w[0]), vb_dem_temperature(w[1]), 1e-9);
    vb_frame_destroy(f);
    vb_dem_destroy(w[0]);
    vb_dem_destroy(w[1]);
}

/* Initial states: no overlaps, heights off the plates, Gaussian velocities of scale v0. */
static void check_initial(double phi, long N) {
    vb_dem_params p = vb_dem_params_default();
    p.N = N;
    p.phi = phi;
    p.v0 = 0.7;
    p.seed = 12345;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_frame *f = vb_frame_create((size_t)N);
    CHECK(vb_dem_fill_frame(w, f) == 0);
    double L = f->lx, dmin = 1e9;
    for (long i = 0; i < N; i++)
        for (long j = i + 1; j < N; j++) {
            double dx = f->x[i] - f->x[j], dy = f->y[i] - f->y[j];
            dx -= L * round(dx / L);
            dy -= L * round(dy / L);
            double d = sqrt(dx * dx + dy * dy);
            if (d < dmin) dmin = d;
        }
    CHECK(dmin >= 1.0);
    double zlo = 1e9, zhi = -1e9, s2 = 0;
    for (long i = 0; i < N; i++) {
        zlo = fmin(zlo, f->z[i]);
        zhi = fmax(zhi, f->z[i]);
        s2 += f->vz[i] * f->vz[i];
    }
    CHECK(zlo > 0.5 && zhi < p.h - 0.5);
    /* T = (m/2) <vx^2 + vy^2> = v0^2 for Gaussian components; 5 standard errors (var of vx^2 is 2 v0^4) */
    CHECK_NEAR(f->T, p.v0 * p.v0, 5.0 * p.v0 * p.v0 / sqrt((double)N));
    CHECK_NEAR(s2 / N, p.v0 * p.v0, 5.0 * sqrt(2.0) * p.v0 * p.v0 / sqrt((double)N));
    CHECK_REL(f->phi, phi, 1e-12);
    CHECK_REL(M_PI * N / (4.0 * L * L), phi, 1e-12);
    vb_frame_destroy(f);
    vb_dem_destroy(w);
}

static void test_initial_states(void) {
    check_initial(0.3, 800);  /* random sequential addition */
    check_initial(0.8, 800);  /* lattice + hard-disk Monte Carlo */
    check_initial(0.62, 500);
}

/* Every validated field rejects an out-of-range value with a message naming it. */
static void test_validation(void) {
    vb_err err;
    vb_dem_params p;
#define BAD(field, value)                                                                       \
    do {                                                                                        \
        p = vb_dem_params_default();                                                            \
        p.field = value;                                                                        \
        vb_dem *w_ = vb_dem_create(&p, &err);                                                   \
        CHECK(w_ == NULL);                                                                      \
        vb_dem_destroy(w_);                                                                     \
        CHECK(err.code == VB_ERR_INPUT);                                                        \
        CHECK_STR_CONTAINS(err.msg, "dem." #field);                                             \
    } while (0)
    BAD(N, 0);
    BAD(phi, 0.85);
    BAD(phi, -0.1);
    BAD(h, 2.0);
    BAD(h, 1.0);
    BAD(A, -0.1);
    BAD(f, 0);
    BAD(sigma, -1);
    BAD(m, 0);
    BAD(E, 10);
    BAD(nu, 0.6);
    BAD(e_gg, 1.2);
    BAD(e_gw, 0);
    BAD(mu_gg, -0.1);
    BAD(mu_gw, 11);
    BAD(g, -9.81);
    BAD(dt_per_tc, 5);
    BAD(dt, -1);
    BAD(v_tc, -1);
    BAD(v0, -1);
    BAD(skin, 0);
    BAD(max_overlap, 0);
    BAD(T_absorb, -1);
    BAD(threads, -1);
    BAD(phi, NAN);
    BAD(h, NAN);
    /* explicit time step beyond t_c / 10 */
    p = vb_dem_params_default();
    p.dt = 1e-3;
    CHECK(vb_dem_create(&p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "dem.dt");
    CHECK_STR_CONTAINS(err.msg, "t_c");
    /* A = 0 without a speed for t_c */
    p = vb_dem_params_default();
    p.A = 0;
    CHECK(vb_dem_create(&p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "dem.v_tc");
    /* box too small for the cell grid */
    p = vb_dem_params_default();
    p.N = 5;
    p.phi = 0.5;
    CHECK(vb_dem_create(&p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "box side");
    /* message carries value, range and unit */
    p = vb_dem_params_default();
    p.h = 2.385;
    CHECK(vb_dem_create(&p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "dem.h = 2.385");
    CHECK_STR_CONTAINS(err.msg, "(1, 2)");
    CHECK_STR_CONTAINS(err.msg, "sigma");
}

/* Runtime failures: a grain driven into the floor far too fast overlaps beyond max_overlap
 * (error names step and grain; the state goes back to the checkpoint); a grain fast enough to
 * cross the plate in one step is reported as escaped. */
static void test_failures(void) {
    vb_dem_params p = dem_two_body_params(0.9, 0.66);
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_dem_grain gr = {5.3, 5.1, 0.52, 0, 0, -300.0, 0, 0, 0};
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    uint64_t h0 = vb_dem_hash(w);
    int st = vb_dem_step(w, 5000, &err);
    CHECK(st == VB_ERR_RUNTIME);
    CHECK_STR_CONTAINS(err.msg, "step");
    CHECK_STR_CONTAINS(err.msg, "grain 0");
    CHECK_STR_CONTAINS(err.msg, "bottom plate");
    CHECK(vb_dem_steps(w) == 0);
    CHECK(vb_dem_hash(w) == h0); /* last good state kept */
    gr.z = 0.75;
    gr.vz = 2e5;
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    st = vb_dem_step(w, 10, &err);
    CHECK(st == VB_ERR_RUNTIME);
    CHECK_STR_CONTAINS(err.msg, "escaped");
    gr.vz = NAN;
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_ERR_INPUT);
    vb_dem_destroy(w);
}

/* Guards. (1) An impact 1000 times faster than v_tc (dt_per_tc 10: 10 x 1000^(-1/5) = 2.5 steps
 * per contact, below the 3.5-step minimum; unchecked it gives e > 1) stops at its first contact
 * step with a message naming the step, the grain, the speed and the fix; state of the step
 * before. The same impact at 10 v_tc (6.3 steps) runs. (2) set_grain onto another grain's
 * centre or 0.03 sigma into a plate is refused with VB_ERR_INPUT, state unchanged. (3) A
 * horizontal speed of 1e200 sigma f stops the next step. */
static void test_guards(void) {
    const double v = 0.6597;
    vb_err err;
    for (int k = 0; k < 2; k++) {
        vb_dem_params p = dem_two_body_params(0.9, k ? v / 10 : v / 1000);
        p.dt_per_tc = 10;
        vb_dem *w = vb_dem_create(&p, &err);
        CHECK(w != NULL);
        if (!w) return;
        vb_dem_info info;
        vb_dem_get_info(w, &info);
        vb_dem_grain a = {5.3, 5.1, 0.5 + 2.385 * v * info.dt, 0, 0, -v, 0, 0, 0};
        CHECK(vb_dem_set_grain(w, 0, &a, &err) == VB_OK);
        CHECK(vb_dem_step(w, 2, &err) == VB_OK);
        uint64_t h0 = vb_dem_hash(w);
        int st = vb_dem_step(w, 20, &err);
        if (k == 0) {
            CHECK(st == VB_ERR_RUNTIME);
            CHECK_STR_CONTAINS(err.msg, "step 3 ");
            CHECK_STR_CONTAINS(err.msg, "grain 0 hits the bottom plate at 0.6597 sigma f");
            CHECK_STR_CONTAINS(err.msg, "dem.dt_per_tc");
            CHECK(vb_dem_steps(w) == 2);
            CHECK(vb_dem_hash(w) == h0);
        } else {
            CHECK(st == VB_OK);
        }
        vb_dem_destroy(w);
    }
    vb_dem_params p = vb_dem_params_default();
    p.N = 40;
    p.phi = 0.3;
    p.seed = 7319;
    p.threads = 1;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    CHECK(vb_dem_step(w, 50, &err) == VB_OK);
    uint64_t h0 = vb_dem_hash(w);
    vb_dem_grain g, h;
    vb_dem_get_grain(w, 3, &g);
    vb_dem_get_grain(w, 11, &h);
    g.x = h.x;
    g.y = h.y;
    g.z = h.z;
    CHECK(vb_dem_set_grain(w, 3, &g, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "grain 3 ");
    CHECK_STR_CONTAINS(err.msg, "grain 11 by 1 sigma");
    vb_dem_get_grain(w, 3, &g);
    g.z = vb_dem_floor(w) + 0.5 - 0.03;
    CHECK(vb_dem_set_grain(w, 3, &g, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "bottom plate");
    CHECK(vb_dem_hash(w) == h0);
    vb_dem_get_grain(w, 3, &g);
    g.vx = 1e200;
    CHECK(vb_dem_set_grain(w, 3, &g, &err) == VB_OK);
    CHECK(vb_dem_step(w, 5, &err) == VB_ERR_RUNTIME);
    CHECK_STR_CONTAINS(err.msg, "step 51 ");
    CHECK_STR_CONTAINS(err.msg, "grain 3 has a non-finite or runaway velocity");
    CHECK(vb_dem_steps(w) == 50);
    vb_dem_destroy(w);
}

/* Without friction no rotational state is integrated and spins stay zero. */
static void test_no_rotation_without_friction(void) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 200;
    p.phi = 0.5;
    p.mu_gg = p.mu_gw = 0;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    CHECK(info.rotation == 0);
    CHECK(vb_dem_step(w, 3000, &err) == VB_OK);
    vb_dem_grain gr;
    double s = 0;
    for (size_t i = 0; i < vb_dem_n(w); i++) {
        vb_dem_get_grain(w, i, &gr);
        s += fabs(gr.wx) + fabs(gr.wy) + fabs(gr.wz);
    }
    CHECK(s == 0);
    vb_dem_destroy(w);
}

/* Default time step: t_c / 30 at the peak plate speed, rounded to whole steps per period. */
static void test_default_time_step(void) {
    vb_dem_params p = vb_dem_params_default();
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    double stress = p.m * p.f * p.f / p.sigma;
    double Es = p.E / (2 * (1 - p.nu * p.nu)) / stress;
    double tc = hertz_tc(0.5, 0.25, Es, TWO_PI * p.A) / p.f; /* s */
    CHECK_REL(info.tc_gg, tc, 1e-9);
    long spp = (long)ceil(30.0 / (tc * p.f));
    CHECK(info.steps_per_period == spp);
    CHECK_REL(info.dt_s, 1.0 / (p.f * (double)spp), 1e-12);
    CHECK(info.dt_s <= tc / 30.0);
    CHECK_REL(vb_dem_box(w), sqrt(M_PI * 1000 / (4 * 0.3)), 1e-12);
    vb_dem_destroy(w);
}

/* A raised cancel flag (Ctrl-C, SIGTERM) stops the start-up: the damping calibration returns
 * NaN and vb_dem_create VB_ERR_CANCEL, in the calibration or (LAMMPS' contact law, which has
 * none) in the placement by random addition and by the lattice; once reset, the cell built is the
 * one a run that was never interrupted builds. */
static void test_cancel_startup(void) {
    vb_err err;
    vb_dem_params p = vb_dem_params_default();
    p.N = 400;
    vb_dem *ref = vb_dem_create(&p, &err);
    CHECK(ref != NULL);
    vb_cancel_request();
    double em = 0;
    CHECK(isnan(vb_dem_damping_for_restitution(0.9, 0.01, &em)));
    CHECK(isnan(vb_dem_damping_for_restitution(0.9, 0, &em)));
    CHECK(vb_dem_create(&p, &err) == NULL);
    CHECK(err.code == VB_ERR_CANCEL);
    CHECK(strstr(err.msg, "interrupted while calibrating the damping") != NULL);
    vb_dem_params q = p;
    q.contact = VB_DEM_CONTACT_LAMMPS;
    q.N = 800;
    const double phis[] = {0.3, 0.8};
    for (int k = 0; k < 2; k++) {
        q.phi = phis[k];
        vb_err_clear(&err);
        CHECK(vb_dem_create(&q, &err) == NULL);
        CHECK(err.code == VB_ERR_CANCEL);
        CHECK(strstr(err.msg, "interrupted while placing the initial grains") != NULL);
    }
    vb_cancel_reset();
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (w && ref) CHECK(vb_dem_hash(w) == vb_dem_hash(ref));
    vb_dem_destroy(w);
    vb_dem_destroy(ref);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"headon_grain_grain", test_headon_grain_grain},
        {"headon_grain_plate", test_headon_grain_plate},
        {"damping_relation", test_damping_relation},
        {"rolling", test_rolling},
        {"oblique_impact", test_oblique_impact},
        {"energy_conservation", test_energy_conservation},
        {"vibrating_plate_vs_rk8pd", test_vibrating_plate_vs_rk8pd},
        {"thread_determinism", test_thread_determinism},
        {"thread_determinism_sorted", test_thread_determinism_sorted},
        {"snapshot_resume", test_snapshot_resume},
        {"sort_invariance", test_sort_invariance},
        {"initial_states", test_initial_states},
        {"validation", test_validation},
        {"failures", test_failures},
        {"guards", test_guards},
        {"no_rotation_without_friction", test_no_rotation_without_friction},
        {"default_time_step", test_default_time_step},
        {"cancel_startup", test_cancel_startup},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
