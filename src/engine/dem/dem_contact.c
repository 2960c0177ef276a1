/* DEM contact law constants: Hertz contact time and the Tsuji damping that gives a requested
 * restitution.
 *
 * Normal force (Hertz with viscoelastic damping of the Tsuji, Tanaka & Ishida 1992 form):
 *   F = K d^(3/2) + c sqrt(m* K) d^(1/4) d',   K = (4/3) E* sqrt(R*),  F >= 0 (no attraction).
 * With d = d0 u, t = t0 tau, d0 = (m* v^2 / K)^(2/5), t0 = d0 / v (v the impact speed) the
 * impact becomes u'' = -u^(3/2) - c u^(1/4) u', u(0) = 0, u'(0) = 1: the restitution depends on
 * c alone, not on v (the reason for the d^(1/4) factor). No closed form exists, so c(e) is found
 * by bisection on this impact integrated with the engine's own leapfrog (velocity Verlet, the
 * damping fed the predicted full-step speed) at the engine's dimensionless step, averaged over
 * where the first contact step falls; the measured restitution of an engine impact at speed
 * v_tc then equals the requested one up to that averaging. */
#include "dem_internal.h"

#include <math.h>
#include <gsl/gsl_sf_gamma.h>

/* Hertz contact time t_c = 2 I (d_max / v), I = int_0^1 dx / sqrt(1 - x^(5/2))
 * = (2/5) B(2/5, 1/2) (Johnson, Contact Mechanics, 1985, sec. 11.4), d_max = (5 m* v^2/(4K))^(2/5). */
double vb_dem_hertz_time(double m_eff, double R_eff, double E_eff, double v) {
    double K = 4.0 / 3.0 * E_eff * sqrt(R_eff);
    double dmax = pow(1.25 * m_eff * v * v / K, 0.4);
    double I = 0.4 * gsl_sf_beta(0.4, 0.5);
    return 2.0 * I * dmax / v;
}

/* Dimensionless Hertz contact time tau_c = t_c / t0 (same formula, m* = K = v = 1). */
double dem_hertz_tau(void) { return 2.0 * 0.4 * gsl_sf_beta(0.4, 0.5) * pow(1.25, 0.4); }

double vb_dem_onset_mean(double d, double v_a, double dt) {
    if (!(v_a > 0) || !(d < v_a * dt)) return sqrt(sqrt(d));
    double x = d + 0.5 * dt * v_a; /* v_a T */
    return x * sqrt(sqrt(x)) / (1.25 * v_a * dt);
}

enum { CAL_OFFSETS = 16, CAL_BISECT = 60 };
static const double CAL_FINE_STEP = 2e-4; /* dtau for the continuous-time relation: leapfrog error ~ dtau^2 */

/* Restitution of one leapfrog impact: u starts at -frac * dtau with speed 1; the step order is
 * the engine's: kick, drift, force from the new overlap and the predicted full-step speed
 * w + (a dtau) / 2 (half-step speed plus half the last kick), the onset mean of d^(1/4) on the first step. */
static double impact_restitution(double c, double dtau, double frac) {
    double u = -frac * dtau, w = 1.0, a = 0.0;
    int touched = 0;
    for (long k = 0; k < 100000000L; k++) {
        /* (a small dtau makes an impact millions of steps: Ctrl-C must not wait for it) */
        if ((k & 0xFFFF) == 0 && vb_cancel_requested()) return NAN;
        double kick = a * dtau;
        w += kick;
        u += w * dtau;
        if (u > 0) {
            double wp = w + 0.5 * kick;
            double q = touched ? sqrt(sqrt(u)) : vb_dem_onset_mean(u, wp, dtau);
            double F = u * sqrt(u) + c * q * wp;
            a = F > 0 ? -F : 0.0;
            touched = 1;
        } else {
            a = 0.0;
            if (touched) break;
        }
    }
    return -w;
}

static double mean_restitution(double c, double dtau) {
    if (dtau <= 0) return impact_restitution(c, CAL_FINE_STEP, 0.5);
    double s = 0;
    for (int i = 0; i < CAL_OFFSETS; i++) s += impact_restitution(c, dtau, (i + 0.5) / CAL_OFFSETS);
    return s / CAL_OFFSETS;
}

double vb_dem_damping_for_restitution(double e, double dtau, double *e_meas) {
    double lo = 0.0, hi = 0.5;
    double e0 = mean_restitution(0.0, dtau);
    if (isnan(e0)) return NAN; /* interrupted */
    if (e >= e0) { /* e = 1 (or above what the integrator gives undamped): no damping */
        if (e_meas) *e_meas = e0;
        return 0.0;
    }
    while (mean_restitution(hi, dtau) > e && hi < 1e3) hi *= 2;
    for (int it = 0; it < CAL_BISECT; it++) {
        if (vb_cancel_requested()) return NAN;
        double mid = 0.5 * (lo + hi);
        if (mean_restitution(mid, dtau) > e)
            lo = mid;
        else
            hi = mid;
    }
    double c = 0.5 * (lo + hi);
    if (e_meas) *e_meas = mean_restitution(c, dtau);
    return c;
}

double vb_dem_tsuji_lammps(double e) {
    double e2 = e * e, e3 = e2 * e, e4 = e3 * e, e5 = e4 * e, e6 = e5 * e;
    return 1.2728 - 4.2783 * e + 11.087 * e2 - 22.348 * e3 + 27.467 * e4 - 18.022 * e5 + 4.8218 * e6;
}
