/* Tests of the isolated-grain model and the synchronization map (vibro/syncmap.h). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "vibro/syncmap.h"

static const double TWO_PI = 6.283185307179586;

/* Reduced gravity of a parameter set, sigma f^2. */
static double reduced_g(const vb_dem_params *p) { return p->g / (p->sigma * p->f * p->f); }

/* Height of the grain on the analytic parabola through (t0, z0) with velocity v0 at t0. */
static double parabola(double z0, double v0, double g, double tau) { return z0 + v0 * tau - 0.5 * g * tau * tau; }

/* The isolated-grain model of p with its info, checked (NULL on failure). */
static vb_iso *iso_open(const vb_dem_params *p, vb_iso_info *in) {
    vb_err err;
    vb_iso *m = vb_iso_create(p, &err);
    CHECK(m != NULL);
    if (m) vb_iso_get_info(m, in);
    return m;
}

/* ------------------------------------------------------------------ single impact */

/* Head-on impact on a still plate without gravity: the outgoing speed over the incoming one is
 * the engine's calibrated restitution, the time with an overlap the Hertz contact time. */
static void impact_restitution_contact_time(void) {
    vb_dem_params p = vb_dem_params_default();
    p.A = 0;
    p.h = 1.77;
    p.g = 0;
    p.e_gw = 0.87;
    p.v_tc = 0.8315; /* the speed of the impact: the damping is calibrated there */
    vb_err err;
    vb_iso_info in;
    vb_iso *m = iso_open(&p, &in);
    if (!m) return;
    const double v = 0.8315, z0 = 0.5 + 0.0123;
    vb_iso_state s;
    CHECK(vb_iso_init(m, &s, 0, z0, -v, &err) == VB_OK);
    long first = -1, last = -1;
    double z_last = 0, z_after = 0;
    for (long k = 1; k < 4 * in.steps_per_period && (first < 0 || s.wall); k++) {
        double zprev = s.z;
        CHECK(vb_iso_advance(m, &s, k, &err) == VB_OK);
        if (s.wall && first < 0) first = k;
        if (!s.wall && first >= 0) {
            last = k - 1;
            z_last = zprev;
            z_after = s.z;
        }
    }
    CHECK(first > 0 && last > first);
    double e = vb_iso_velocity(m, &s) / v;
    /* 0.5 %: the engine's calibration averages over where the first contact step falls; one
     * impact differs from that average by the leapfrog's O(dt^2) phase error, ~0.1 % at 30
     * steps per contact (the DEM's own head-on test uses the same bound) */
    CHECK_REL(e, p.e_gw, 5e-3);
    /* overlap begins on the exact line z0 - v t, ends where the linear interpolation of z
     * between the last overlapping step and the next crosses 1/2 */
    double t_in = (z0 - 0.5) / v;
    double frac = (0.5 - z_last) / (z_after - z_last);
    double t_out = ((double)last + frac) * in.dt;
    /* 2 %: the Tsuji damping at e = 0.87 lengthens the contact by under 1 %, the interpolation
     * error is O(dt^2) */
    CHECK_REL(t_out - t_in, in.tc, 0.02);
    CHECK(s.impacts_floor == 1 && s.impacts_ceil == 0);
    fprintf(stderr, "  impact: e = %.5f (requested %.3f), contact %.6g periods vs Hertz %.6g (%.2f %%), %.1f steps\n", e,
            p.e_gw, t_out - t_in, in.tc, 100 * (t_out - t_in - in.tc) / in.tc, (t_out - t_in) / in.dt);
    vb_iso_destroy(m);
}

/* ------------------------------------------------------------------ resting grain */

/* A = 0: a grain dropped on the still floor comes to rest at the Hertz static overlap
 * K d^(3/2) = g. */
static void resting_static_overlap(void) {
    vb_dem_params p = vb_dem_params_default();
    p.A = 0;
    p.h = 1.63;
    p.v_tc = 0.6;
    vb_err err;
    vb_iso_info in;
    vb_iso *m = iso_open(&p, &in);
    if (!m) return;
    vb_iso_state s;
    CHECK(vb_iso_init(m, &s, 0, 0.5 + 0.0437, 0.0, &err) == VB_OK);
    CHECK(vb_iso_advance(m, &s, 30 * in.steps_per_period, &err) == VB_OK);
    double d_static = pow(in.g / in.K, 2.0 / 3.0);
    CHECK(s.wall == 1);
    /* bounces end within ~6 periods (e = 0.9), the Hertz oscillation then decays at ~45 per
     * period: after 30 periods the residual is round-off */
    CHECK_REL(0.5 - s.z, d_static, 1e-6);
    CHECK_NEAR(vb_iso_velocity(m, &s), 0.0, 1e-9);
    CHECK(s.impacts_floor > 10); /* it bounced before settling */
    vb_iso_destroy(m);
}

/* ------------------------------------------------------------------ flight */

/* Between contacts the model is the exact parabola at every grid step, and its first contact
 * is the first grid step at which that parabola overlaps a plate, found here by brute force
 * over every step (plates moving, random launches including grazing ones). */
static void flight_is_ballistic(void) {
    vb_dem_params p = vb_dem_params_default();
    p.A = 0.0833;
    p.h = 1.77;
    vb_err err;
    vb_iso_info in;
    vb_iso *m = iso_open(&p, &in);
    if (!m) return;
    const double g = reduced_g(&p);
    const long spp = in.steps_per_period;
    uint64_t x = 12345;
    int missed = 0, exact = 0;
    double worst = 0;
    for (int trial = 0; trial < 120; trial++) {
        x = x * 6364136223846793005ULL + 1442695040888963407ULL;
        double u1 = (double)(x >> 11) * 0x1.0p-53;
        x = x * 6364136223846793005ULL + 1442695040888963407ULL;
        double u2 = (double)(x >> 11) * 0x1.0p-53;
        x = x * 6364136223846793005ULL + 1442695040888963407ULL;
        long n0 = (long)((double)(x >> 11) * 0x1.0p-53 * (double)spp);
        double zb0 = vb_iso_floor(m, n0);
        double z0 = zb0 + 0.5 + 0.003 + (p.h - 1.006) * u1;
        double v0 = -2.0 + 4.0 * u2;
        if (trial % 10 == 0) v0 = TWO_PI * p.A * cos(TWO_PI * (double)n0 / (double)spp) + 1e-4; /* grazing */
        vb_iso_state s;
        CHECK(vb_iso_init(m, &s, n0, z0, v0, &err) == VB_OK);
        /* brute force: first step with an overlap on the parabola (plate as the engine computes it) */
        long hit = -1;
        for (long k = 1; k < 3 * spp; k++) {
            double tau = (double)k * in.dt;
            double z = parabola(z0, v0, g, tau);
            double ph = TWO_PI * (double)((n0 + k) % spp) / (double)spp;
            double zb = p.A * sin(ph);
            if (0.5 - (z - zb) > 0 || 0.5 - (zb + p.h - z) > 0) {
                hit = n0 + k;
                break;
            }
        }
        CHECK(hit > 0);
        /* sample the flight at a few steps before the hit */
        for (int q = 1; q <= 4; q++) {
            long k = n0 + (hit - 1 - n0) * q / 4;
            if (k <= s.step) continue;
            CHECK(vb_iso_advance(m, &s, k, &err) == VB_OK);
            double tau = (double)(k - n0) * in.dt;
            double dz = fabs(s.z - parabola(z0, v0, g, tau));
            double dv = fabs(vb_iso_velocity(m, &s) - (v0 - g * tau));
            if (dz > worst) worst = dz;
            if (dv > worst) worst = dv;
            CHECK(s.wall == 0 && s.impacts_floor == 0 && s.impacts_ceil == 0);
        }
        CHECK(vb_iso_advance(m, &s, hit, &err) == VB_OK);
        if (s.wall == 0) missed++;
        if (s.wall && s.contact_steps == 1) exact++;
    }
    /* round-off of the closed form at |z| ~ 1 over ~1e5 steps */
    CHECK(worst < 1e-12);
    CHECK(missed == 0);
    CHECK(exact == 120);
    vb_iso_destroy(m);
}

/* ------------------------------------------------------------------ same as the DEM engine */

/* A one-grain DEM cell and the model, started in the same state, stay together to round-off
 * (amplified by the chaotic bouncing, ~10x per period at this point) through several impacts. */
static void matches_one_grain_dem_mode(int contact) {
    vb_dem_params p = vb_dem_params_default();
    p.contact = contact;
    p.A = 0.105;
    p.h = 1.88;
    p.N = 1;
    p.phi = 0.05;
    p.threads = 1;
    p.E = 2.385e9; /* softer: fewer engine steps; the model takes the same constants */
    vb_err err;
    vb_iso *m = vb_iso_create(&p, &err);
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(m && w);
    if (!m || !w) {
        vb_iso_destroy(m);
        vb_dem_destroy(w);
        return;
    }
    vb_dem_grain gr;
    CHECK(vb_dem_get_grain(w, 0, &gr) == 0);
    gr.z = 0.8731;
    gr.vx = gr.vy = gr.wx = gr.wy = gr.wz = 0;
    gr.vz = 0.2917;
    CHECK(vb_dem_set_grain(w, 0, &gr, &err) == VB_OK);
    vb_iso_state s;
    CHECK(vb_iso_init(m, &s, 0, 0.8731, 0.2917, &err) == VB_OK);
    CHECK(vb_dem_steps_per_period(w) == vb_iso_step_at(m, 1.0));
    double worst = 0;
    vb_dem_counts c;
    for (int q = 1; q <= 64; q++) {
        double t = q / 32.0;
        CHECK(vb_dem_run_until(w, t, &err) == VB_OK);
        CHECK(vb_iso_advance(m, &s, vb_iso_step_at(m, t), &err) == VB_OK);
        CHECK(s.step == vb_dem_steps(w));
        CHECK(vb_dem_get_grain(w, 0, &gr) == 0);
        double d = fmax(fabs(gr.z - s.z), fabs(gr.vz - vb_iso_velocity(m, &s)));
        if (d > worst) worst = d;
    }
    vb_dem_get_counts(w, &c);
    CHECK(c.impacts_floor == s.impacts_floor && c.impacts_ceil == s.impacts_ceil);
    CHECK(s.impacts_floor + s.impacts_ceil >= 3);
    /* the closed-form flight and the engine's repeated additions differ by round-off, 1e-14 per
     * impact, amplified ~10x per period: 1e-9 after two periods is a wide bound */
    CHECK(worst < 1e-9);
    fprintf(stderr, "  one-grain DEM vs model over 2 periods (contact law %d), %ld + %ld impacts: max |dz|, |dvz| = %.2g\n",
            contact, s.impacts_floor, s.impacts_ceil, worst);
    vb_iso_destroy(m);
    vb_dem_destroy(w);
}

/* both contact laws (dem.contact = "vibro", "lammps") */
static void matches_one_grain_dem(void) {
    matches_one_grain_dem_mode(VB_DEM_CONTACT_VIBRO);
    matches_one_grain_dem_mode(VB_DEM_CONTACT_LAMMPS);
}

/* ------------------------------------------------------------------ analytic orbits */

/* Lift-off: a grain resting on the plate follows it while the plate's downward acceleration
 * 4 pi^2 A sin(2 pi t) stays below g (Gamma = 4 pi^2 A / g < 1: it never leaves); above,
 * it leaves where 4 pi^2 A sin(2 pi t) = g, t* = asin(1 / Gamma) / (2 pi). */
static void liftoff_threshold(void) {
    const double gammas[2] = {0.93, 1.27};
    for (int c = 0; c < 2; c++) {
        vb_dem_params p = vb_dem_params_default();
        double g = reduced_g(&p);
        p.A = gammas[c] * g / (TWO_PI * TWO_PI);
        p.h = 1.83;
        vb_err err;
        vb_iso_info in;
        vb_iso *m = iso_open(&p, &in);
        if (!m) return;
        /* at t = 0 the plate is at 0 with speed 2 pi A and no acceleration: static overlap */
        double d0 = pow(g / in.K, 2.0 / 3.0);
        vb_iso_state s;
        CHECK(vb_iso_init(m, &s, 0, 0.5 - d0, TWO_PI * p.A, &err) == VB_OK);
        long leave = -1;
        for (long k = 1; k <= 3 * in.steps_per_period; k++) {
            CHECK(vb_iso_advance(m, &s, k, &err) == VB_OK);
            if (!s.wall) {
                leave = k;
                break;
            }
        }
        if (c == 0) {
            CHECK(leave < 0);
        } else {
            double t_star = asin(1.0 / gammas[c]) / TWO_PI;
            /* 0.005 periods: the grain tracks the plate quasi-statically on the Hertz spring,
             * whose oscillation period here is ~0.004 periods */
            CHECK(leave > 0);
            CHECK_NEAR((double)leave * in.dt, t_star, 0.005);
            fprintf(stderr, "  lift-off at Gamma = %.2f: t = %.5f periods, analytic %.5f\n", gammas[c], (double)leave * in.dt, t_star);
        }
        vb_iso_destroy(m);
    }
}

/* Period-1 orbit on the floor (hard-ball limit of the bouncing ball, e.g. Luck & Mehta 1993):
 * flights of one period leave at u = g/2 and come back at -g/2, so the impact rule
 * u - v_p = e (g/2 + v_p) fixes the plate speed at impact, v_p = (g/2)(1 - e)/(1 + e)
 * = 2 pi A cos(2 pi phi*), with the decelerating-plate root phi* in (0, 1/4) the stable one.
 * A grain started near it converges: one impact per period at phase phi*, leaving at g/2. */
static void period1_orbit(void) {
    vb_dem_params p = vb_dem_params_default();
    const double e = 0.9, g = reduced_g(&p);
    p.e_gw = e;
    p.A = 0.0274; /* Gamma = 0.774: the orbit exists for Gamma >= pi (1-e)/(1+e) = 0.165 (cos <= 1)
                     and is stable here (the test checks the convergence) */
    p.h = 1.85;
    p.v_tc = g / (1 + e); /* impact speed g/2 + v_p: the damping is calibrated at it */
    vb_err err;
    vb_iso_info in;
    vb_iso *m = iso_open(&p, &in);
    if (!m) return;
    double vp = 0.5 * g * (1 - e) / (1 + e);
    double phi = acos(vp / (TWO_PI * p.A)) / TWO_PI;
    /* start 0.03 period off the orbit's flight */
    double tau = 1 - phi + 0.03;
    double z0 = p.A * sin(TWO_PI * phi) + 0.5 + parabola(0, 0.5 * g, g, tau) + 0.002;
    double v0 = 0.5 * g - g * tau;
    vb_iso_state s;
    CHECK(vb_iso_init(m, &s, 0, z0, v0, &err) == VB_OK);
    CHECK(vb_iso_advance(m, &s, 150 * in.steps_per_period, &err) == VB_OK);
    /* follow the next impacts step by step */
    double mid[4], out[4];
    int got = 0;
    long first = -1;
    while (got < 4) {
        CHECK(vb_iso_advance(m, &s, s.step + 1, &err) == VB_OK);
        if (s.wall && first < 0) first = s.step;
        if (!s.wall && first >= 0) {
            double t_mid = 0.5 * (double)(first + s.step - 1) * in.dt;
            mid[got] = t_mid - floor(t_mid);
            out[got] = vb_iso_velocity(m, &s);
            got++;
            first = -1;
        }
        if (s.step > 160 * in.steps_per_period) break;
    }
    CHECK(got == 4);
    CHECK(s.impacts_ceil == 0);
    for (int k = 0; k < got; k++) {
        /* 2 t_c: the mid-contact phase of a soft impact against the instant of the hard one */
        CHECK_NEAR(mid[k], phi, 2 * in.tc);
        /* 1 %: gravity during the contact and the restitution's speed dependence */
        CHECK_REL(out[k], 0.5 * g, 0.01);
    }
    CHECK(s.impacts_floor >= 150 && s.impacts_floor <= 156);
    fprintf(stderr, "  period-1 orbit: impact phase %.5f (analytic %.5f), take-off %.5f (g/2 = %.5f)\n", mid[got - 1], phi,
            out[got - 1], 0.5 * g);
    vb_iso_destroy(m);
}

/* ------------------------------------------------------------------ the map */

static vb_syncmap_params small_params(void) {
    vb_syncmap_params p = vb_syncmap_params_default();
    p.grains = 96;
    p.periods = 60;
    p.window = 16;
    p.average = 3;
    return p;
}

/* Same seed, same results for 1 and 2 threads (bit for bit). */
static void thread_determinism(void) {
    vb_syncmap_params p = small_params();
    vb_syncmap_point r1, r2;
    vb_err err;
    const double A[2] = {0.0213, 0.1137}, h[2] = {1.37, 1.81};
    for (int k = 0; k < 2; k++) {
        p.threads = 1;
        CHECK(vb_syncmap_point_run(&p, A[k], h[k], &r1, &err) == VB_OK);
        p.threads = 2;
        CHECK(vb_syncmap_point_run(&p, A[k], h[k], &r2, &err) == VB_OK);
        CHECK(memcmp(&r1.s, &r2.s, sizeof r1.s) == 0);
        CHECK(memcmp(&r1.c, &r2.c, sizeof r1.c) == 0);
        CHECK(memcmp(&r1.s_shuffled, &r2.s_shuffled, sizeof r1.s) == 0);
        CHECK(memcmp(r1.period_count, r2.period_count, sizeof r1.period_count) == 0);
        CHECK(r1.contact_steps == r2.contact_steps);
        CHECK(r1.floor_rate == r2.floor_rate && r1.ceil_rate == r2.ceil_rate);
    }
}

/* Fast-forwarding grains on periodic orbits changes nothing measurable. At A = 0.0213 part of
 * the grains rest on the floor (Gamma = 0.60) and part bounce on the period-1 orbit. */
static void fast_forward_matches_integration(void) {
    vb_syncmap_params p = small_params();
    vb_syncmap_point ff, full;
    vb_err err;
    CHECK(vb_syncmap_point_run(&p, 0.0213, 1.37, &ff, &err) == VB_OK);
    p.ff_tol = 0;
    CHECK(vb_syncmap_point_run(&p, 0.0213, 1.37, &full, &err) == VB_OK);
    CHECK(ff.fast_forwarded > 0.2);
    CHECK(full.fast_forwarded == 0);
    /* the copies differ from the integration by ~ff_tol = 1e-9 sigma, far below tol_z */
    CHECK_NEAR(ff.s, full.s, 1e-6);
    CHECK_NEAR(ff.c, full.c, 1e-12);
    CHECK(memcmp(ff.period_count, full.period_count, sizeof ff.period_count) == 0);
    CHECK_NEAR(ff.floor_rate, full.floor_rate, 1e-12);
    CHECK(ff.contact_steps < full.contact_steps / 2);
    fprintf(stderr, "  fast-forward: %.0f %% of grains, contact steps %ld vs %ld, s = %.6f vs %.6f\n", 100 * ff.fast_forwarded,
            ff.contact_steps, full.contact_steps, ff.s, full.s);
}

/* The measurement protocol on synthetic samples: identical periodic grains give s = c = 1 with
 * period 1; grains on one period-2 orbit split evenly over its two slots give s at the floor
 * scale and c = 1/2 with period 2. */
static void measure_protocol(void) {
    vb_syncmap_params p = small_params();
    const size_t n = 64;
    const int S = p.samples_per_period;
    long ns = vb_syncmap_sampled_periods(&p) * S;
    double *z = malloc((size_t)ns * n * sizeof *z), *vz = malloc((size_t)ns * n * sizeof *vz);
    CHECK(z && vz);
    if (!z || !vz) {
        free(z);
        free(vz);
        return;
    }
    vb_syncmap_point r;
    vb_err err;
    for (long q = 0; q < ns; q++)
        for (size_t i = 0; i < n; i++) {
            double t = (double)q / S;
            z[q * (long)n + (long)i] = 0.913 + 0.21 * sin(TWO_PI * t + 0.4);
            vz[q * (long)n + (long)i] = 0.21 * TWO_PI * cos(TWO_PI * t + 0.4);
        }
    CHECK(vb_syncmap_measure(&p, n, z, vz, ns, &r, &err) == VB_OK);
    CHECK_NEAR(r.s, 1.0, 1e-12);
    CHECK_NEAR(r.c, 1.0, 1e-12);
    CHECK(r.c_period == 1 && r.period_count[1] == (int)n);
    CHECK_NEAR(r.s_err, 0.0, 1e-12);
    for (long q = 0; q < ns; q++)
        for (size_t i = 0; i < n; i++) {
            double t = (double)q / S + (double)(i % 2); /* slot: shifted by one period */
            z[q * (long)n + (long)i] = 0.913 + 0.21 * sin(M_PI * t + 0.4);
            vz[q * (long)n + (long)i] = 0.21 * M_PI * cos(M_PI * t + 0.4);
        }
    CHECK(vb_syncmap_measure(&p, n, z, vz, ns, &r, &err) == VB_OK);
    CHECK_NEAR(r.s, 0.0, 1e-9); /* two slots exactly opposite in phase */
    CHECK_NEAR(r.c, 0.5, 1e-12);
    CHECK(r.c_period == 2 && r.period_count[2] == (int)n);
    CHECK(vb_syncmap_measure(&p, n, z, vz, ns - 1, &r, &err) == VB_ERR_INPUT);
    free(z);
    free(vz);
}

static void validation_errors(void) {
    vb_err err;
    vb_syncmap_params p = vb_syncmap_params_default();
    CHECK(vb_syncmap_params_validate(&p, 0.105, 1.88, &err) == VB_OK);
    p.grains = 0;
    CHECK(vb_syncmap_params_validate(&p, 0.105, 1.88, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "syncmap.grains = 0");
    p = vb_syncmap_params_default();
    p.window = 9;
    CHECK(vb_syncmap_params_validate(&p, 0.105, 1.88, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "syncmap.window = 9");
    p = vb_syncmap_params_default();
    p.ff_tol = 0.3;
    CHECK(vb_syncmap_params_validate(&p, 0.105, 1.88, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "ff_tol");
    p = vb_syncmap_params_default();
    p.dem.E = 17;
    CHECK(vb_syncmap_params_validate(&p, 0.105, 1.88, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "dem.E = 17");
    p = vb_syncmap_params_default();
    CHECK(vb_syncmap_params_validate(&p, 0.105, 2.3, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "dem.h = 2.3");
    CHECK(vb_syncmap_params_validate(&p, 0, 1.5, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "dem.v_tc");
    /* an overlapping start is refused */
    vb_dem_params d = vb_dem_params_default();
    vb_iso *m = vb_iso_create(&d, &err);
    CHECK(m != NULL);
    if (m) {
        vb_iso_state s;
        CHECK(vb_iso_init(m, &s, 0, 0.43, 0, &err) == VB_ERR_INPUT);
        CHECK_STR_CONTAINS(err.msg, "overlaps");
        CHECK(vb_iso_init(m, &s, 0, NAN, 0, &err) == VB_ERR_INPUT);
        vb_iso_destroy(m);
    }
}

/* ------------------------------------------------------------------ against full DEM runs */

/* A full low-phi DEM run (grains start as the map's do, then meet rarely and lose their
 * horizontal motion to plate friction) sampled with the map's protocol, against the map's
 * point with the same material and number of grains. */
static void dem_against_map(double A, double h, double E, long N, long periods, vb_syncmap_point *rd, vb_syncmap_point *rm,
                            long *collisions, double *T_end) {
    vb_syncmap_params sp = vb_syncmap_params_default();
    sp.grains = N;
    sp.periods = periods;
    sp.dem.E = E;
    vb_err err;
    CHECK(vb_syncmap_point_run(&sp, A, h, rm, &err) == VB_OK);

    vb_dem_params p = sp.dem;
    p.A = A;
    p.h = h;
    p.N = N;
    p.phi = 0.03;
    p.threads = 0;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    const int S = sp.samples_per_period;
    long ns = vb_syncmap_sampled_periods(&sp) * S;
    double *z = malloc((size_t)ns * (size_t)N * sizeof *z), *vz = malloc((size_t)ns * (size_t)N * sizeof *vz);
    vb_frame *f = vb_frame_create((size_t)N);
    CHECK(z && vz && f);
    if (z && vz && f) {
        CHECK(vb_dem_run_until(w, (double)periods, &err) == VB_OK);
        vb_dem_counts c0, c1;
        vb_dem_get_counts(w, &c0);
        for (long q = 0; q < ns; q++) {
            double t = (double)periods + (double)q / S;
            CHECK(vb_dem_run_until(w, t, &err) == VB_OK);
            CHECK(vb_dem_fill_frame(w, f) == 0);
            memcpy(z + q * N, f->z, (size_t)N * sizeof *z);
            memcpy(vz + q * N, f->vz, (size_t)N * sizeof *vz);
        }
        vb_dem_get_counts(w, &c1);
        *collisions = c1.collisions_gg - c0.collisions_gg;
        *T_end = vb_dem_temperature(w);
        memset(rd, 0, sizeof *rd);
        CHECK(vb_syncmap_measure(&sp, (size_t)N, z, vz, ns, rd, &err) == VB_OK);
    }
    free(z);
    free(vz);
    vb_frame_destroy(f);
    vb_dem_destroy(w);
}

static void report_and_check(const char *what, const vb_syncmap_point *rd, const vb_syncmap_point *rm, long coll, double T) {
    fprintf(stderr,
            "  %s A = %g h = %g: DEM s = %.4f +- %.4f c = %.4f +- %.4f (period %d), model s = %.4f +- %.4f c = %.4f +- %.4f "
            "(period %d); floor %.4f; DEM grain-grain contacts in the window %ld, T = %.3g\n",
            what, rm->A, rm->h, rd->s, rd->s_err, rd->c, rd->c_err, rd->c_period, rm->s, rm->s_err, rm->c, rm->c_err, rm->c_period,
            rm->s_floor, coll, T);
    /* same s and c within 3 combined standard errors (+ 0.02 for the error estimates' own
     * uncertainty: a 200-resample bootstrap and a binomial estimate) */
    CHECK_NEAR(rd->s, rm->s, 3 * hypot(rd->s_err, rm->s_err) + 0.02);
    CHECK_NEAR(rd->c, rm->c, 3 * hypot(rd->c_err, rm->c_err) + 0.02);
}

static void dem_validation_sync(void) {
    vb_syncmap_point rd, rm;
    long coll = 0;
    double T = 0;
    dem_against_map(0.02, 1.2, 2.385e9, 256, 150, &rd, &rm, &coll, &T);
    report_and_check("synchronized", &rd, &rm, coll, T);
    CHECK(rm.s > 0.8 && rm.c > 0.8);
}

/* (0.105, 1.88), a point the paper calls asynchronized: isolated grains settle on one period-2
 * orbit in its two slots (c ~ 0.57 in the larger, s ~ 0.14 from the imbalance), in the map and
 * in the DEM alike. (The former 1e-3 sigma tolerance split that orbit at t_c/30 and reported
 * c < 0.05 here.) */
static void dem_validation_async(void) {
    vb_syncmap_point rd, rm;
    long coll = 0;
    double T = 0;
    dem_against_map(0.105, 1.88, 2.385e9, 256, 150, &rd, &rm, &coll, &T);
    report_and_check("period-2", &rd, &rm, coll, T);
    CHECK(rm.c_period == 2 && rd.c_period == 2);
    CHECK(rm.c > 0.4 && rm.c < 0.75 && rm.s < 0.4);
}

/* c and s converge with the time step: at three map points with different orbits (period 1
 * beside minority period-2 attractors, one period-2 orbit in two slots, one period-4 orbit in
 * four slots) they agree within 0.05 at t_c/30 (the default) and t_c/120, with the same
 * c_period. 1024 grains: the binomial error of c is <= 0.016, so 0.05 is >= 2.2 combined
 * errors of a difference (a deterministic run, but not a tolerance that hides a trend: at
 * t_c/30 the former grouping gave c = 0.19 and 0.008 at the first two points, against 0.84 and
 * 0.59 at t_c/120).
 * The orbits' jitter falls with the step (~dt^2) and stays below tol_z / 5 at both steps. */
static void dt_convergence(void) {
    static const struct { double A, h; int period; } pts[] = {{0.095, 1.5, 1}, {0.105, 1.88, 2}, {0.121, 1.88, 4}};
    for (size_t k = 0; k < sizeof pts / sizeof pts[0]; k++) {
        vb_syncmap_point r[2];
        const double steps[2] = {30, 120};
        for (int d = 0; d < 2; d++) {
            vb_syncmap_params sp = vb_syncmap_params_default();
            sp.grains = 1024;
            sp.dem.dt_per_tc = steps[d];
            vb_err err;
            CHECK(vb_syncmap_point_run(&sp, pts[k].A, pts[k].h, &r[d], &err) == VB_OK);
            CHECK(r[d].c_period == pts[k].period);
            CHECK(r[d].jitter < 0.2 * sp.tol_z);
        }
        fprintf(stderr, "  A = %g h = %g: t_c/30 c = %.4f s = %.4f (period %d, jitter %.2g); t_c/120 c = %.4f s = %.4f (period %d, jitter %.2g)\n",
                pts[k].A, pts[k].h, r[0].c, r[0].s, r[0].c_period, r[0].jitter, r[1].c, r[1].s, r[1].c_period, r[1].jitter);
        CHECK_NEAR(r[0].c, r[1].c, 0.05);
        CHECK_NEAR(r[0].s, r[1].s, 0.05);
        CHECK(r[1].jitter < 0.2 * r[0].jitter);
    }
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"impact_restitution_contact_time", impact_restitution_contact_time},
        {"resting_static_overlap", resting_static_overlap},
        {"flight_is_ballistic", flight_is_ballistic},
        {"matches_one_grain_dem", matches_one_grain_dem},
        {"liftoff_threshold", liftoff_threshold},
        {"period1_orbit", period1_orbit},
        {"thread_determinism", thread_determinism},
        {"fast_forward_matches_integration", fast_forward_matches_integration},
        {"measure_protocol", measure_protocol},
        {"validation_errors", validation_errors},
        {"dem_validation_sync", dem_validation_sync},
        {"dem_validation_async", dem_validation_async},
        {"dt_convergence", dt_convergence},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
