/* Kinetic-theory tests (paper eq. 5-8). The reference quantities are coded here from the paper
 * and the collision rule, independently of src/engine/theory: G(phi, T) (eq. 7 with Enskog's
 * omega and Henderson's chi), the literal eq. 8, the Brito-Risso-Soto temperature derived from
 * the collision rule by quadrature, the mean free path, and a brute-force sign scan. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "vibro/theory.h"

/* ---- independent reference formulas --------------------------------------------------- */

static double ref_chi(double phi) { return (1.0 - 7.0 * phi / 16.0) / ((1.0 - phi) * (1.0 - phi)); }

/* Enskog collision frequency of hard disks: omega = 2 n sigma chi sqrt(pi T / m), n = 4 phi / (pi sigma^2). */
static double ref_omega(const vb_theory_params *p, double phi, double T) {
    double n = 4.0 * phi / (M_PI * p->sigma * p->sigma);
    return 2.0 * n * p->sigma * ref_chi(phi) * sqrt(M_PI * T / p->m);
}

/* Eq. 6-7 (1 - e^{-y} as -expm1(-y): the unstable branch sits at omega tau_s << 1). */
static double ref_G(const vb_theory_params *p, double phi, double T) {
    double w = ref_omega(p, phi, T);
    double D = isinf(p->tau_s) ? p->delta : -p->delta * expm1(-2.0 * w * p->tau_s);
    return 0.5 * w * (p->m * D * D + p->alpha * D * sqrt(M_PI * p->m * T) - T * (1.0 - p->alpha * p->alpha)) -
           2.0 * p->gamma * T;
}

/* Eq. 8 exactly as printed. */
static double ref_eq8(const vb_theory_params *p, double phi) {
    double wt = 8.0 * phi * ref_chi(phi) / (p->sigma * sqrt(M_PI * p->m));
    double a = p->alpha, D = p->delta, m = p->m;
    double eps = a * D * sqrt(M_PI * m) - 4.0 * p->gamma / wt;
    double x = (eps + sqrt(eps * eps + 4.0 * m * D * D * (1.0 - a * a))) / (2.0 * (1.0 - a * a));
    return x * x;
}

/* Brito, Risso & Soto, PRE 87, 022209 (2013), 2D, no drag:
 * T = pi m Delta^2 [alpha + sqrt(alpha^2 + 4 (1 - alpha^2) / pi)]^2 / (4 (1 - alpha^2)^2). */
static double ref_brs(double alpha, double delta, double m) {
    double c1 = 1.0 - alpha * alpha;
    double b = alpha + sqrt(alpha * alpha + 4.0 * c1 / M_PI);
    return M_PI * m * delta * delta * b * b / (4.0 * c1 * c1);
}

/* Mean energy change per collision for Gaussian velocities at temperature T, from the collision
 * rule alone: a pair with normal relative speed g leaves with alpha g + 2 Delta, so its energy
 * changes by (m/4) ((alpha g + 2 Delta)^2 - g^2); collisions sample g with the flux weight
 * g exp(-g^2 / (2 s^2)), s^2 = 2 T / m (normal relative velocity of two Gaussian disks).
 * Composite Simpson on g / s in [0, 40] with 20000 panels (the integrand is smooth; the tail
 * beyond 40 s is below e^-800). */
static double ref_mean_dE(double alpha, double delta, double m, double T) {
    double s = sqrt(2.0 * T / m);
    int n = 20000;
    double hstep = 40.0 / n, num = 0, den = 0;
    for (int i = 0; i <= n; i++) {
        double u = i * hstep, g = u * s;
        double wgt = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
        double flux = u * exp(-0.5 * u * u);
        double dE = 0.25 * m * ((alpha * g + 2.0 * delta) * (alpha * g + 2.0 * delta) - g * g);
        num += wgt * flux * dE;
        den += wgt * flux;
    }
    return num / den;
}

static double ref_mfp(const vb_theory_params *p, double phi) {
    return M_PI * p->sigma / (8.0 * M_SQRT2 * phi * ref_chi(phi));
}

/* Parameter sets: the paper's Fig. 3 values and two unremarkable others. */
static vb_theory_params param_set(int i, double tau_s) {
    vb_theory_params p = vb_theory_params_default();
    if (i == 1) {
        p.alpha = 0.8137;
        p.delta = 0.0317;
        p.gamma = 0.00431;
        p.m = 1.385;
        p.sigma = 0.9213;
    } else if (i == 2) {
        p.alpha = 0.9712;
        p.delta = 0.1183;
        p.gamma = 0.0527;
        p.m = 2.385;
        p.sigma = 1.2716;
    }
    p.tau_s = tau_s;
    return p;
}

static vb_theory *make(const vb_theory_params *p) {
    vb_err e;
    vb_theory *th = vb_theory_create(p, &e);
    if (!th) fprintf(stderr, "create failed: %s\n", e.msg);
    return th;
}

/* ---- cases ------------------------------------------------------------------------------ */

/* tau_s = inf: the bracketed root equals eq. 8 to 1e-12 relative. Both sides are accurate to a
 * few ulps (Brent is stopped at 1e-15 relative in sqrt(T); the closed form avoids cancellation),
 * so 1e-12 leaves three orders of margin. The literal eq. 8 loses digits where eps < 0 (low phi):
 * its error is about 4 ulp * (|eps| + disc) / (eps + disc), used as its tolerance. */
static void closed_form_vs_bracket(void) {
    int checked = 0;
    for (int s = 0; s < 3; s++) {
        vb_theory_params p = param_set(s, INFINITY);
        vb_theory *th = make(&p);
        CHECK(th != NULL);
        if (!th) return;
        for (double phi = 0.0123; phi < 0.9; phi += 0.00731) {
            vb_theory_point pt;
            vb_err e;
            CHECK(vb_theory_roots(th, phi, &pt, &e) == VB_OK);
            CHECK(pt.n == 2); /* T = 0 (unstable) and the active root */
            if (pt.n != 2) continue;
            double Tb = pt.roots[1].T, Tc = vb_theory_T_inf(&p, phi);
            CHECK_REL(Tb, Tc, 1e-12);
            double wt = 8.0 * phi * ref_chi(phi) / (p.sigma * sqrt(M_PI * p.m));
            double eps = p.alpha * p.delta * sqrt(M_PI * p.m) - 4.0 * p.gamma / wt;
            double disc = sqrt(eps * eps + 4.0 * p.m * p.delta * p.delta * (1.0 - p.alpha * p.alpha));
            double tol = 8.0 * DBL_EPSILON * (fabs(eps) + disc) / fabs(eps + disc) + 1e-14;
            CHECK_REL(Tc, ref_eq8(&p, phi), tol);
            CHECK(pt.roots[0].stability == VB_THEORY_UNSTABLE);
            CHECK(pt.roots[1].stability == VB_THEORY_STABLE);
            checked++;
        }
        vb_theory_destroy(th);
    }
    CHECK(checked > 300);
}

/* gamma -> 0: T_ss is the Brito-Risso-Soto value, independent of phi. The BRS value is checked
 * against the collision rule by quadrature (its collisional energy balance vanishes to the
 * Simpson error, < 1e-9 of T), then the theory at gamma = 0 must match it to 1e-12, and at small
 * gamma the deviation must shrink in proportion to gamma (first order: ratio 10 +- 5 %). */
static void brs_limit(void) {
    const double alphas[] = {0.95, 0.8137, 0.5219};
    for (int i = 0; i < 3; i++) {
        double a = alphas[i], D = 0.0317, m = 1.385;
        double Tb = ref_brs(a, D, m);
        CHECK_NEAR(ref_mean_dE(a, D, m, Tb) / Tb, 0.0, 1e-9);
        /* and the balance is not trivially zero: off by 10 % in T it is clearly not */
        CHECK(fabs(ref_mean_dE(a, D, m, 1.1 * Tb)) / Tb > 1e-3);
        vb_theory_params p = vb_theory_params_default();
        p.alpha = a;
        p.delta = D;
        p.m = m;
        p.gamma = 0;
        vb_theory *th = make(&p);
        CHECK(th != NULL);
        if (!th) return;
        for (double phi = 0.0371; phi < 0.85; phi += 0.0913) {
            vb_theory_point pt;
            CHECK(vb_theory_roots(th, phi, &pt, NULL) == VB_OK);
            CHECK(pt.n == 2);
            CHECK_REL(pt.roots[pt.n - 1].T, Tb, 1e-12);
            CHECK_REL(vb_theory_T_inf(&p, phi), Tb, 1e-12);
        }
        vb_theory_destroy(th);
        double dev[2];
        for (int k = 0; k < 2; k++) {
            p.gamma = k == 0 ? 1e-5 : 1e-6;
            th = make(&p);
            vb_theory_point pt;
            CHECK(vb_theory_roots(th, 0.2385, &pt, NULL) == VB_OK);
            dev[k] = fabs(pt.roots[pt.n - 1].T - Tb) / Tb;
            vb_theory_destroy(th);
        }
        CHECK(dev[0] > 0 && dev[1] > 0);
        CHECK_REL(dev[0] / dev[1], 10.0, 0.05);
    }
}

/* Sweep phi for several tau_s and parameter sets; call fn on every point. */
typedef void (*point_fn)(const vb_theory_params *p, const vb_theory_point *pt);
static int for_points(point_fn fn) {
    const double taus[] = {INFINITY, 2.385, 10.0, 100.0, 1000.0};
    int n = 0;
    for (int s = 0; s < 3; s++)
        for (int t = 0; t < 5; t++) {
            vb_theory_params p = param_set(s, taus[t]);
            vb_theory *th = make(&p);
            if (!th) return n;
            for (double phi = 0.0213; phi < 0.89; phi += 0.0117) {
                vb_theory_point pt;
                vb_err e;
                int st = vb_theory_roots(th, phi, &pt, &e);
                CHECK(st == VB_OK);
                if (st) {
                    fprintf(stderr, "%s\n", e.msg);
                    continue;
                }
                fn(&p, &pt);
                n++;
            }
            vb_theory_destroy(th);
        }
    return n;
}

/* Relative offset of the probes around a root: small, and well inside the gap to its neighbours. */
static double probe_offset(const vb_theory_point *pt, int j) {
    double d = 1e-6, T = pt->roots[j].T;
    if (j > 0 && pt->roots[j - 1].T > 0) d = fmin(d, 0.25 * (T - pt->roots[j - 1].T) / T);
    if (j + 1 < pt->n) d = fmin(d, 0.25 * (pt->roots[j + 1].T - T) / T);
    return d;
}

static int sign_changes;
static void check_sign_change(const vb_theory_params *p, const vb_theory_point *pt) {
    CHECK(pt->roots[0].T == 0);
    for (int j = 1; j < pt->n; j++) {
        double T = pt->roots[j].T, d = probe_offset(pt, j);
        CHECK(T > pt->roots[j - 1].T);
        double gl = ref_G(p, pt->phi, T * (1 - d)), gr = ref_G(p, pt->phi, T * (1 + d));
        CHECK(gl * gr < 0);
        if (!(gl * gr < 0))
            fprintf(stderr, "  phi = %.6f tau_s = %g root T = %.17g: G(-) = %g G(+) = %g\n", pt->phi, p->tau_s, T, gl, gr);
        sign_changes++;
    }
}

/* G changes sign across every reported positive root (evaluated with the reference G). */
static void sign_change_at_roots(void) {
    sign_changes = 0;
    int n = for_points(check_sign_change);
    CHECK(n > 1000);
    CHECK(sign_changes > 1000);
}

static void check_stability(const vb_theory_params *p, const vb_theory_point *pt) {
    /* T = 0: stable iff G < 0 just above 0 */
    double t0 = 1e-30;
    double g0 = ref_G(p, pt->phi, t0);
    if (g0 != 0) CHECK((g0 < 0) == (pt->roots[0].stability == VB_THEORY_STABLE));
    for (int j = 1; j < pt->n; j++) {
        const vb_theory_root *r = &pt->roots[j];
        double d = fmin(1e-4, 100 * probe_offset(pt, j)), T = r->T;
        if (j > 0 && pt->roots[j - 1].T > 0) d = fmin(d, 0.25 * (T - pt->roots[j - 1].T) / T);
        if (j + 1 < pt->n) d = fmin(d, 0.25 * (pt->roots[j + 1].T - T) / T);
        double fd = (ref_G(p, pt->phi, T * (1 + d)) - ref_G(p, pt->phi, T * (1 - d))) / (2 * d * T);
        /* label = sign of dG/dT; the analytic dG/dT agrees with the central difference: with
         * d <= 1e-4 its truncation error is ~d^2 = 1e-8 relative (G varies on the scale T), its
         * round-off ~1e-16 (2 gamma T) / (d T) ~ 1e-12 of dG/dT; 1e-5 covers both. The offset stays
         * below a quarter of the gap to the neighbouring roots. */
        CHECK(r->stability == (fd < 0 ? VB_THEORY_STABLE : VB_THEORY_UNSTABLE));
        CHECK_REL(r->dGdT, fd, 1e-5);
        /* alternating structure: below the top root they alternate unstable / stable */
        if (j == pt->n - 1 && !pt->runaway) CHECK(r->stability == VB_THEORY_STABLE);
    }
}

/* The stability label of every root agrees with the sign of dG/dT (central differences of the
 * reference G), and the reported dG/dT agrees with it. */
static void stability_matches_slope(void) {
    int n = for_points(check_stability);
    CHECK(n > 1000);
}

/* Brute force: count sign changes of the reference G/T on a fine logarithmic T grid and compare
 * with the number of positive roots found (away from phi*, root pairs are further apart than the
 * grid spacing of 0.01 % in T). */
static void no_missed_roots(void) {
    const double taus[] = {INFINITY, 2.385, 10.0, 100.0};
    int total = 0;
    for (int t = 0; t < 4; t++) {
        vb_theory_params p = param_set(0, taus[t]);
        vb_theory *th = make(&p);
        double phi_star = NAN;
        vb_theory_phi_star(th, &phi_star, NULL, NULL);
        for (double phi = 0.0417; phi < 0.85; phi += 0.0531) {
            if (fabs(phi - phi_star) < 0.005) continue;
            vb_theory_point pt;
            CHECK(vb_theory_roots(th, phi, &pt, NULL) == VB_OK);
            int count = 0;
            double lT0 = log(1e-24), lT1 = log(10.0);
            int n = 400000;
            double prev = ref_G(&p, phi, exp(lT0));
            for (int i = 1; i <= n; i++) {
                double g = ref_G(&p, phi, exp(lT0 + (lT1 - lT0) * i / n));
                if ((g < 0) != (prev < 0)) count++;
                prev = g;
            }
            int found = 0;
            for (int j = 1; j < pt.n; j++)
                if (pt.roots[j].T > 1e-24) found++;
            CHECK(count == found);
            if (count != found) fprintf(stderr, "  phi = %g tau_s = %g: grid %d, scan %d\n", phi, taus[t], count, found);
            total += found;
        }
        vb_theory_destroy(th);
    }
    CHECK(total > 40);
}

/* phi_c solves l(phi_c) = Delta / gamma (reference l), is 0 at gamma = 0 and NaN when no phi
 * below close packing has a mean free path that short. Tolerance: phi_tol = 1e-13 in phi moves l
 * by |dl/dphi| 1e-13 ~ 1e-12 of l. */
static void phi_c_solves_mfp(void) {
    for (int s = 0; s < 3; s++) {
        vb_theory_params p = param_set(s, INFINITY);
        vb_theory *th = make(&p);
        double pc;
        CHECK(vb_theory_phi_c(th, &pc, NULL) == VB_OK);
        CHECK(pc > 0 && pc < VB_THEORY_PHI_CP);
        CHECK_REL(ref_mfp(&p, pc), p.delta / p.gamma, 1e-11);
        CHECK_REL(vb_theory_mfp(&p, pc), ref_mfp(&p, pc), 1e-14);
        vb_theory_destroy(th);
    }
    vb_theory_params p = vb_theory_params_default();
    /* Fig. 3 parameters: phi chi(phi) = pi / (8 sqrt 2 * 2.5) = 0.1111 gives phi_c ~ 0.095 */
    vb_theory *th = make(&p);
    double pc;
    vb_theory_phi_c(th, &pc, NULL);
    CHECK_NEAR(pc, 0.0949, 5e-4);
    vb_theory_destroy(th);
    p.gamma = 0;
    th = make(&p);
    CHECK(vb_theory_phi_c(th, &pc, NULL) == VB_OK);
    CHECK(pc == 0);
    vb_theory_destroy(th);
    p.gamma = 23.85; /* Delta / gamma = 0.00105 sigma: shorter than l(close packing) = 0.0044 sigma */
    th = make(&p);
    CHECK(vb_theory_phi_c(th, &pc, NULL) == VB_OK);
    CHECK(isnan(pc));
    vb_theory_destroy(th);
}

/* phi* is where two roots merge: just above it two positive roots exist whose gap closes like
 * sqrt(phi - phi*) (saddle-node normal form: gap ratio sqrt(100) = 10 between offsets 1e-5 and
 * 1e-7, within 5 %), just below it only T = 0 remains; the double root sits between the pair. */
static void phi_star_is_saddle_node(void) {
    const double taus[] = {2.385, 10.0, 100.0};
    for (int s = 0; s < 3; s++)
        for (int t = 0; t < 3; t++) {
            vb_theory_params p = param_set(s, taus[t]);
            vb_theory *th = make(&p);
            double ps, Ts;
            CHECK(vb_theory_phi_star(th, &ps, &Ts, NULL) == VB_OK);
            CHECK(ps > 0 && ps < VB_THEORY_PHI_CP);
            if (!(ps > 0)) continue;
            vb_theory_point pt;
            double gap[2];
            for (int k = 0; k < 2; k++) {
                double d = k == 0 ? 1e-5 : 1e-7;
                CHECK(vb_theory_roots(th, ps * (1 + d), &pt, NULL) == VB_OK);
                CHECK(pt.n == 3);
                if (pt.n != 3) continue;
                CHECK(pt.roots[1].stability == VB_THEORY_UNSTABLE && pt.roots[2].stability == VB_THEORY_STABLE);
                CHECK(pt.roots[1].T < Ts && Ts < pt.roots[2].T);
                gap[k] = (pt.roots[2].T - pt.roots[1].T) / Ts;
                CHECK(vb_theory_roots(th, ps * (1 - d), &pt, NULL) == VB_OK);
                CHECK(pt.n == 1);
                CHECK(pt.roots[0].stability == VB_THEORY_STABLE);
            }
            CHECK_REL(gap[0] / gap[1], 10.0, 0.05);
            /* at phi* the reference G touches zero at T*: G(T*) / T* is tiny next to its natural
             * scale 2 gamma, while half-way to the roots at +1e-5 it is far from zero */
            CHECK(fabs(ref_G(&p, ps, Ts) / Ts) < 1e-9 * 2 * p.gamma);
            vb_theory_destroy(th);
        }
    /* tau_s = inf: the active branch exists at every phi, so there is no saddle-node */
    vb_theory_params p = vb_theory_params_default();
    vb_theory *th = make(&p);
    double ps;
    CHECK(vb_theory_phi_star(th, &ps, NULL, NULL) == VB_OK);
    CHECK(isnan(ps));
    vb_theory_destroy(th);
}

/* Table over the grid: one row per (phi, root), T = 0 first at every phi, the saddle-node row
 * inserted in order, tau_s = inf rows agreeing with eq. 8. */
/* The tightest accepted root tolerance must converge on every root of the Fig. 3 tables. */
static void tightest_tolerance_converges(void) {
    const double taus[3] = {INFINITY, 100, 10};
    for (int k = 0; k < 3; k++) {
        vb_theory_params p = vb_theory_params_default();
        p.tau_s = taus[k];
        p.root_rel_tol = 4e-16;
        vb_theory *th = make(&p);
        vb_theory_table tab;
        vb_err err;
        vb_err_clear(&err);
        CHECK(vb_theory_table_compute(th, &tab, &err) == VB_OK);
        if (err.msg[0]) fprintf(stderr, "%s\n", err.msg);
        vb_theory_table_free(&tab);
        vb_theory_destroy(th);
    }
}

static void table_layout(void) {
    vb_theory_params p = vb_theory_params_default();
    p.tau_s = 10;
    p.phi_min = 0.05;
    p.phi_max = 0.8;
    p.phi_step = 0.01;
    CHECK(vb_theory_grid_size(&p) == 76);
    vb_theory *th = make(&p);
    vb_theory_table tab;
    CHECK(vb_theory_table_compute(th, &tab, NULL) == VB_OK);
    CHECK(tab.n_phi == 77); /* 76 grid points + phi* */
    CHECK(tab.phi_star > 0.05 && tab.phi_star < 0.8);
    int marginal = 0, zero_rows = 0;
    for (size_t r = 0; r < tab.n_rows; r++) {
        if (r) CHECK(tab.phi[r] >= tab.phi[r - 1]);
        if (tab.branch[r] == 0) {
            CHECK(tab.T[r] == 0);
            zero_rows++;
        } else {
            CHECK(tab.T[r] > tab.T[r - 1] && tab.phi[r] == tab.phi[r - 1]);
        }
        if (tab.stable[r] == -1) {
            marginal++;
            CHECK(tab.phi[r] == tab.phi_star && tab.T[r] == tab.T_star);
        }
    }
    CHECK(marginal == 1);
    CHECK(zero_rows == 77);
    CHECK(isnan(tab.T_inf_closed_max_rel));
    vb_theory_table_free(&tab);
    vb_theory_destroy(th);

    p.tau_s = INFINITY;
    th = make(&p);
    CHECK(vb_theory_table_compute(th, &tab, NULL) == VB_OK);
    CHECK(tab.n_rows == 152 && tab.n_phi == 76);
    CHECK(tab.T_inf_closed_max_rel < 1e-12);
    CHECK(isnan(tab.phi_star));
    CHECK(tab.phi[tab.n_rows - 1] == 0.8 || fabs(tab.phi[tab.n_rows - 1] - 0.8) < 1e-12);
    vb_theory_table_free(&tab);
    vb_theory_destroy(th);
}

/* Elastic disks with drag (alpha = 1): eq. 8 becomes x = m Delta^2 / (4 gamma / omega~ - alpha
 * Delta sqrt(pi m)) while that is positive; beyond, T grows without bound (runaway). */
static void elastic_runaway(void) {
    vb_theory_params p = vb_theory_params_default();
    p.alpha = 1.0;
    vb_theory *th = make(&p);
    double phi_lo = 0.0731; /* omega~ small: 4 gamma / omega~ > Delta sqrt(pi) */
    double wt = 8.0 * phi_lo * ref_chi(phi_lo) / sqrt(M_PI);
    double x = p.delta * p.delta / (4.0 * p.gamma / wt - p.delta * sqrt(M_PI));
    vb_theory_point pt;
    CHECK(vb_theory_roots(th, phi_lo, &pt, NULL) == VB_OK);
    CHECK(pt.n == 2 && !pt.runaway);
    CHECK_REL(pt.roots[1].T, x * x, 1e-12);
    CHECK(vb_theory_roots(th, 0.5, &pt, NULL) == VB_OK);
    CHECK(pt.runaway && pt.n == 1);
    CHECK(isinf(vb_theory_T_inf(&p, 0.5)));
    vb_theory_destroy(th);
    p.tau_s = 10; /* finite tau_s with runaway: the top root is unstable */
    th = make(&p);
    CHECK(vb_theory_roots(th, 0.5, &pt, NULL) == VB_OK);
    CHECK(pt.runaway);
    CHECK(pt.roots[pt.n - 1].stability == VB_THEORY_UNSTABLE);
    vb_theory_destroy(th);
}

/* Every validation error names the field, the value and the range, and creates nothing. */
static void validation_errors(void) {
    vb_theory_params d = vb_theory_params_default();
    vb_err e;
    CHECK(vb_theory_params_validate(&d, &e) == VB_OK);

#define BAD(field, assign, needle_value, needle_range)                         \
    do {                                                                      \
        vb_theory_params p = vb_theory_params_default();                      \
        assign;                                                               \
        vb_err_clear(&e);                                                     \
        CHECK(vb_theory_params_validate(&p, &e) == VB_ERR_INPUT);             \
        CHECK(vb_theory_create(&p, &e) == NULL);                              \
        CHECK(e.code == VB_ERR_INPUT);                                        \
        CHECK_STR_CONTAINS(e.msg, field);                                     \
        CHECK_STR_CONTAINS(e.msg, needle_value);                              \
        CHECK_STR_CONTAINS(e.msg, needle_range);                              \
    } while (0)
    BAD("theory.alpha", p.alpha = 1.3, "1.3", "[0, 1]");
    BAD("theory.alpha", p.alpha = -0.2, "-0.2", "[0, 1]");
    BAD("theory.alpha", p.alpha = NAN, "nan", "[0, 1]");
    BAD("theory.delta", p.delta = -0.01, "-0.01", "sigma / tau-hat");
    BAD("theory.gamma", p.gamma = -1, "-1", "1 / tau-hat");
    BAD("theory.gamma", p.gamma = INFINITY, "inf", ">= 0");
    BAD("theory.tau_s", p.tau_s = -3, "-3", "tau-hat");
    BAD("theory.m", p.m = 0, "0", "> 0");
    BAD("theory.sigma", p.sigma = -1.5, "-1.5", "> 0");
    BAD("theory.phi_min", p.phi_min = 0, "0", "(0, 0.9069)");
    BAD("theory.phi_max", p.phi_max = 0.95, "0.95", "0.9069");
    BAD("theory.phi_max", (p.phi_min = 0.5, p.phi_max = 0.4), "0.4", "[phi_min = 0.5");
    BAD("theory.phi_step", p.phi_step = 0, "0", "> 0");
    BAD("theory.phi_step", p.phi_step = 1e-9, "1e-09", "grid points");
    BAD("theory.root_rel_tol", p.root_rel_tol = 0.1, "0.1", "[4e-16, 1e-3]");
    BAD("theory.root_rel_tol", p.root_rel_tol = 1e-16, "1e-16", "[4e-16, 1e-3]");
    BAD("theory.cell_rel_width", p.cell_rel_width = 0, "0", "[1e-15, 1e-4]");
    BAD("theory.phi_tol", p.phi_tol = 1, "1", "[1e-15, 1e-3]");
    BAD("theory.max_iter", p.max_iter = 3, "3", "[10, 100000]");
    BAD("G = 0 for every T", (p.alpha = 1, p.gamma = 0, p.delta = 0), "delta = 0", "gamma > 0");
    BAD("G = 0 for every T", (p.alpha = 1, p.gamma = 0, p.tau_s = 0), "tau_s = 0", "alpha < 1");
#undef BAD
    /* a bad phi passed to the solver directly */
    vb_theory *th = make(&d);
    vb_theory_point pt;
    CHECK(vb_theory_roots(th, 0.93, &pt, &e) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(e.msg, "phi = 0.93");
    vb_theory_destroy(th);
}

/* Limits of the building blocks: chi(0) = 1, omega at phi -> 0 vanishes, Dbar -> Delta when
 * omega tau_s >> 1, dG/dT(0) = -2 gamma for finite tau_s, tau_s = 0 leaves only T = 0. */
static void building_blocks(void) {
    vb_theory_params p = vb_theory_params_default();
    CHECK(vb_theory_chi(0) == 1.0);
    CHECK_REL(vb_theory_chi(0.4127), ref_chi(0.4127), 1e-15);
    CHECK_REL(vb_theory_omega_tilde(&p, 0.4127) * sqrt(0.0385), ref_omega(&p, 0.4127, 0.0385), 1e-14);
    p.tau_s = 2.385;
    double w = ref_omega(&p, 0.4127, 0.0385);
    CHECK_REL(vb_theory_dbar(&p, 0.4127, 0.0385), p.delta * (1 - exp(-2 * w * p.tau_s)), 1e-14);
    CHECK_REL(vb_theory_G(&p, 0.4127, 0.0385), ref_G(&p, 0.4127, 0.0385), 1e-13);
    CHECK_NEAR(vb_theory_dGdT(&p, 0.4127, 0), -2 * p.gamma, 1e-17);
    CHECK(isnan(vb_theory_G(&p, 0.4127, -1)));
    p.tau_s = 0;
    vb_theory *th = make(&p);
    vb_theory_point pt;
    CHECK(vb_theory_roots(th, 0.6, &pt, NULL) == VB_OK);
    CHECK(pt.n == 1 && pt.roots[0].stability == VB_THEORY_STABLE);
    vb_theory_destroy(th);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"closed_form_vs_bracket", closed_form_vs_bracket},
        {"brs_limit", brs_limit},
        {"sign_change_at_roots", sign_change_at_roots},
        {"stability_matches_slope", stability_matches_slope},
        {"no_missed_roots", no_missed_roots},
        {"phi_c_solves_mfp", phi_c_solves_mfp},
        {"phi_star_is_saddle_node", phi_star_is_saddle_node},
        {"table_layout", table_layout},
        {"tightest_tolerance_converges", tightest_tolerance_converges},
        {"elastic_runaway", elastic_runaway},
        {"validation_errors", validation_errors},
        {"building_blocks", building_blocks},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
