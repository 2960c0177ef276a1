/* DEM engine: the parameters' defaults and their validation (every field, its range and unit,
 * and the combinations that make no usable cell: too small a box, too dense a start, a contact
 * longer than a period, too many steps per period). */
#include "dem_internal.h"

#include <math.h>
#include <string.h>

vb_dem_params vb_dem_params_default(void) {
    vb_dem_params p;
    memset(&p, 0, sizeof p);
    p.N = 1000;
    p.phi = 0.3;
    p.h = 1.88;
    p.A = 0.105;
    p.f = 53.0;
    p.sigma = 2.5e-3;
    p.m = 6.54e-5;
    p.E = 200e9;
    p.nu = 0.3;
    p.e_gg = 0.9;
    p.e_gw = 0.9;
    p.mu_gg = 0.3;
    p.mu_gw = 0.3;
    p.g = 9.81;
    p.dt_per_tc = 30.0;
    p.dt = 0.0;
    p.v_tc = 0.0;
    p.v0 = 0.5;
    p.skin = 0.1;
    p.max_overlap = 0.02;
    p.T_absorb = 1e-6;
    p.seed = 1;
    p.threads = 0;
    p.phase = 0;
    p.sort = 1;
    p.contact = VB_DEM_CONTACT_VIBRO;
    p.skip = 0;
    return p;
}

/* ---------------------------------------------------------------- validation */

#define RANGE_CHECK(cond, field, val, range, unit)                                                 \
    do {                                                                                           \
        if (!(cond))                                                                               \
            return vb_err_set(err, VB_ERR_INPUT, "dem.%s = %g: must be %s%s%s", field, (double)(val), \
                              range, (unit)[0] ? " " : "", unit);                                  \
    } while (0)

/* The fastest impacts of the start, sigma f, and the head-on Hertz overlap and contact-step limit
 * they meet: the run's guards (max_overlap, DEM_MIN_CONTACT_STEPS) would stop a run at its first
 * impacts, so such scenes are refused before any output exists. The start's velocity components
 * are Gaussian of std v0: the fastest of N vertical components is taken as k v0, exceeded with
 * probability START_TAIL (k = 4.06 for 200 grains, 4.42 for 1000, 5.9 for 1e6). Falling across
 * the free height h - 1 under gravity, a grain reaches u = sqrt((k v0)^2 + 2 g (h - 1)) and meets a
 * plate at up to u + 2 pi A (the plate's peak speed). Two grains meet head-on at a relative
 * normal speed of std sqrt(2) v0, taken at the same quantile (gravity moves both alike). Faster
 * starts (the rest of the tail), and grains the plates throw faster later (one launched by a
 * plate meeting the other), remain the guards' to catch (cli.failure_state). Constants as
 * vb_dem_create, in reduced units. */
static const double START_TAIL = 0.01;

/* k with 2 N Q(k) = START_TAIL, Q the standard normal's upper tail */
static double fastest_k(long N) {
    double target = START_TAIL / (2.0 * (double)(N > 0 ? N : 1)), lo = 0, hi = 40;
    for (int i = 0; i < 100; i++) {
        double k = 0.5 * (lo + hi);
        if (0.5 * erfc(k / M_SQRT2) > target) lo = k;
        else hi = k;
    }
    return hi;
}

typedef struct start_impacts {
    double v_gw, v_gg;       /* fastest approach on a plate, between grains */
    double d_gw, d_gg;       /* their head-on Hertz overlaps, sigma */
    double vmax_gw, vmax_gg; /* fastest impacts the step resolves (>= DEM_MIN_CONTACT_STEPS) */
    double nref_gw, nref_gg, v_ref, g, fall2, vp, u_ov, u_st;
    double k; /* fastest start component, in v0 */
} start_impacts;

static void start_impacts_of(const vb_dem_params *p, start_impacts *s) {
    double v_tc = p->v_tc > 0 ? p->v_tc : TWO_PI * p->A;
    double stress = p->m * p->f * p->f / p->sigma;
    double Estar = p->E / (2.0 * (1.0 - p->nu * p->nu)) / stress;
    double Estar_w = p->contact == VB_DEM_CONTACT_LAMMPS ? p->E / (2.0 * (1.0 - p->nu)) / stress : Estar;
    double K_gg = 4.0 / 3.0 * Estar * sqrt(0.25), K_gw = 4.0 / 3.0 * Estar_w * sqrt(0.5);
    double spp = p->dt > 0 ? ceil(1.0 / p->dt - 1e-9) : ceil(p->dt_per_tc / vb_dem_hertz_time(0.5, 0.25, Estar, v_tc));
    double dt = 1.0 / spp;
    s->v_ref = v_tc > 0 ? v_tc : 1.0;
    s->nref_gg = vb_dem_hertz_time(0.5, 0.25, Estar, s->v_ref) / dt;
    s->nref_gw = vb_dem_hertz_time(1.0, 0.5, Estar, s->v_ref) / dt;
    s->vmax_gg = s->v_ref * pow(s->nref_gg / DEM_MIN_CONTACT_STEPS, 5);
    s->vmax_gw = s->v_ref * pow(s->nref_gw / DEM_MIN_CONTACT_STEPS, 5);
    s->g = p->g / (p->sigma * p->f * p->f);
    s->fall2 = 2.0 * s->g * (p->h - 1.0);
    s->vp = TWO_PI * p->A;
    s->k = fastest_k(p->N);
    double c = s->k * p->v0;
    s->v_gw = sqrt(c * c + s->fall2) + s->vp;
    s->v_gg = M_SQRT2 * c;
    /* head-on Hertz: (1/2) m v^2 = (2/5) K d^(5/2) */
    s->d_gw = pow(1.25 * 1.0 * s->v_gw * s->v_gw / K_gw, 0.4);
    s->d_gg = pow(1.25 * 0.5 * s->v_gg * s->v_gg / K_gg, 0.4);
    /* largest start component c the overlap (u_ov) and the step (u_st) allow, with gravity */
    double mo25 = pow(p->max_overlap, 2.5);
    double wall = sqrt(mo25 * K_gw / 1.25) - s->vp, wst = s->vmax_gw - s->vp;
    s->u_ov = fmin(wall > 0 && wall * wall > s->fall2 ? sqrt(wall * wall - s->fall2) : -1.0,
                   sqrt(mo25 * K_gg / (1.25 * 0.5)) / M_SQRT2);
    s->u_st = fmin(wst > 0 && wst * wst > s->fall2 ? sqrt(wst * wst - s->fall2) : -1.0, s->vmax_gg / M_SQRT2);
}

static int start_ok(const start_impacts *s, double max_overlap) {
    return s->d_gw <= max_overlap && s->d_gg <= max_overlap && s->v_gw <= s->vmax_gw && s->v_gg <= s->vmax_gg;
}

static int check_start_impacts(const vb_dem_params *p, vb_err *err) {
    start_impacts s;
    start_impacts_of(p, &s);
    if (start_ok(&s, p->max_overlap)) return VB_OK;
    int ov = !(s.d_gw <= p->max_overlap && s.d_gg <= p->max_overlap);
    int pl = ov ? s.d_gw >= s.d_gg : s.v_gw / s.vmax_gw >= s.v_gg / s.vmax_gg;
    char where[100];
    if (pl) snprintf(where, sizeof where, "a plate moving at up to 2 pi dem.A = %.4g sigma f", s.vp);
    else snprintf(where, sizeof where, "another grain head-on");
    double v = pl ? s.v_gw : s.v_gg;
    char fall[200] = "", what[400];
    if (pl && s.fall2 > 0)
        snprintf(fall, sizeof fall, " and a fall across the gap under dem.g = %g m/s^2 (%.3g sigma f^2 at dem.f = %g Hz)",
                 p->g, s.g, p->f);
    if (ov)
        snprintf(what, sizeof what,
                 "and the Hertz overlap of that impact (dem.E = %g Pa, dem.nu = %g, dem.m = %g kg, dem.sigma = %g m) is "
                 "%.3g sigma > dem.max_overlap = %g sigma",
                 p->E, p->nu, p->m, p->sigma, pl ? s.d_gw : s.d_gg, p->max_overlap);
    else
        snprintf(what, sizeof what,
                 "faster than the %.4g sigma f the time step resolves (a Hertz contact of at least %g steps; t_c / dt = "
                 "%.3g steps at %g sigma f)",
                 pl ? s.vmax_gw : s.vmax_gg, DEM_MIN_CONTACT_STEPS, pl ? s.nref_gw : s.nref_gg, s.v_ref);
    char start[200];
    snprintf(start, sizeof start,
             "the fastest start of %ld grains (a component of %.3g dem.v0 = %.4g sigma f, exceeded with %g %% chance)%s",
             p->N, s.k, s.k * p->v0, 100 * START_TAIL, fall);
    double u_lim = ov ? s.u_ov : s.u_st;
    if (p->v0 > 0 && u_lim > 0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.v0 = %g sigma f: must be in [0, %.4g] sigma f for this scene: %s; it meets %s at %.4g "
                          "sigma f, %s (lower dem.v0, raise %s)",
                          p->v0, floor(u_lim / s.k * 1e4) / 1e4, start, where, v, what,
                          ov ? "dem.max_overlap or dem.E" : "dem.dt_per_tc, or dem.v_tc towards the fastest impact");
    if (pl && s.fall2 > (s.k * p->v0) * (s.k * p->v0) && s.fall2 > s.vp * s.vp) {
        /* gravity is g / (sigma f^2) in drive units: the lowest frequency that passes, by bisection */
        vb_dem_params q = *p;
        double lo = p->f, hi = p->f;
        start_impacts t;
        int found = 0;
        while (!found && hi < 1e5) { /* (too high a frequency fails otherwise: the grains get soft) */
            lo = hi;
            hi = fmin(2.0 * hi, 1e5);
            q.f = hi;
            start_impacts_of(&q, &t);
            found = start_ok(&t, p->max_overlap);
        }
        if (found) {
            for (int k = 0; k < 60; k++) {
                q.f = sqrt(lo * hi);
                start_impacts_of(&q, &t);
                if (start_ok(&t, p->max_overlap)) hi = q.f;
                else lo = q.f;
            }
            return vb_err_set(err, VB_ERR_INPUT,
                              "dem.f = %g Hz: must be at least %.4g Hz for this scene (gravity in drive units is dem.g / "
                              "(dem.sigma f^2)): %s; it meets %s at %.4g sigma f, %s (raise dem.f, or %s)",
                              p->f, ceil(hi * 1e4) / 1e4, start, where, v, what,
                              ov ? "dem.max_overlap or dem.E" : "dem.dt_per_tc, or dem.v_tc towards the fastest impact");
        }
    }
    if (ov)
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.max_overlap = %g sigma: must be at least %.3g sigma for this scene: %s; it meets %s at "
                          "%.4g sigma f, %s (raise dem.max_overlap or dem.E)",
                          p->max_overlap, pl ? s.d_gw : s.d_gg, start, where, v, what);
    return vb_err_set(err, VB_ERR_INPUT,
                      "dem.dt_per_tc = %g with dem.v_tc = %g sigma f and dem.dt = %g periods: the step must resolve "
                      "impacts of at least %.4g sigma f: %s; it meets %s at that speed, %s (raise dem.dt_per_tc, or "
                      "dem.v_tc towards the fastest impact)",
                      p->dt_per_tc, p->v_tc, p->dt, v, start, where, what);
}

int dem_validate(const vb_dem_params *p, vb_err *err) {
    RANGE_CHECK(p->N >= 1 && p->N <= 100000000L, "N", p->N, "in [1, 1e8]", "grains");
    RANGE_CHECK(p->phi >= VB_DEM_PHI_MIN && p->phi <= PHI_MAX, "phi", p->phi, "in [0.01, 0.8] (below close packing)", "");
    RANGE_CHECK(p->h > 1 && p->h < 2, "h", p->h, "in (1, 2) (a monolayer)", "sigma");
    RANGE_CHECK(p->A >= 0 && p->A <= 1, "A", p->A, "in [0, 1]", "sigma");
    RANGE_CHECK(p->f > 0 && p->f <= 1e5, "f", p->f, "in (0, 1e5]", "Hz");
    RANGE_CHECK(p->sigma > 0 && p->sigma <= 1, "sigma", p->sigma, "in (0, 1]", "m");
    RANGE_CHECK(p->m > 0 && p->m <= 1e3, "m", p->m, "in (0, 1e3]", "kg");
    RANGE_CHECK(p->E >= 1e3 && p->E <= 1e13, "E", p->E, "in [1e3, 1e13]", "Pa");
    RANGE_CHECK(p->nu > -1 && p->nu <= 0.5, "nu", p->nu, "in (-1, 0.5]", "");
    RANGE_CHECK(p->e_gg > 0 && p->e_gg <= 1, "e_gg", p->e_gg, "in (0, 1]", "");
    RANGE_CHECK(p->e_gw > 0 && p->e_gw <= 1, "e_gw", p->e_gw, "in (0, 1]", "");
    RANGE_CHECK(p->mu_gg >= 0 && p->mu_gg <= 10, "mu_gg", p->mu_gg, "in [0, 10]", "");
    RANGE_CHECK(p->mu_gw >= 0 && p->mu_gw <= 10, "mu_gw", p->mu_gw, "in [0, 10]", "");
    RANGE_CHECK(p->g >= 0 && p->g <= 1e4, "g", p->g, "in [0, 1e4]", "m/s^2");
    RANGE_CHECK(p->dt_per_tc >= DT_PER_TC_MIN && p->dt_per_tc <= 1e5, "dt_per_tc", p->dt_per_tc,
                "in [10, 1e5] (the leapfrog needs >= 10 steps per contact)", "steps per contact time");
    RANGE_CHECK(p->dt >= 0 && p->dt <= 0.1, "dt", p->dt, "in [0, 0.1] (0 = automatic)", "drive periods");
    RANGE_CHECK(p->v_tc >= 0 && p->v_tc <= 1e3, "v_tc", p->v_tc, "in [0, 1e3] (0 = 2 pi A)", "sigma f");
    RANGE_CHECK(p->v0 >= 0 && p->v0 <= 1e2, "v0", p->v0, "in [0, 100]", "sigma f");
    RANGE_CHECK(p->skin > 0 && p->skin <= 1, "skin", p->skin, "in (0, 1]", "sigma");
    RANGE_CHECK(p->max_overlap > 0 && p->max_overlap <= 0.2, "max_overlap", p->max_overlap, "in (0, 0.2]", "sigma");
    RANGE_CHECK(p->T_absorb >= 0, "T_absorb", p->T_absorb, ">= 0", "m (sigma f)^2");
    RANGE_CHECK(p->contact == VB_DEM_CONTACT_VIBRO || p->contact == VB_DEM_CONTACT_LAMMPS, "contact", p->contact,
                "0 (vibro) or 1 (lammps)", "");
    RANGE_CHECK(p->skip == 0 || p->skip == 1, "skip", p->skip, "0 (every grain stepped) or 1 (free flights skipped)", "");
    RANGE_CHECK(p->threads >= 0 && p->threads <= 1024, "threads", p->threads, "in [0, 1024] (0 = all cores)", "");
    if (p->A == 0 && p->v_tc == 0 && p->dt == 0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.A = 0 with dem.v_tc = 0 and dem.dt = 0: the contact time is taken at the "
                          "peak plate speed 2 pi A, which is 0; set dem.v_tc > 0 (sigma f) or dem.dt > 0 (drive periods)");
    double L = sqrt(M_PI * (double)p->N / (4.0 * p->phi));
    if (L < 3.0 * (1.0 + p->skin))
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.N = %ld with dem.phi = %g gives a box side L = %g sigma: must be >= 3 (1 + dem.skin) "
                          "= %g sigma for the periodic cell grid (raise dem.N or lower dem.phi)",
                          p->N, p->phi, L, 3.0 * (1.0 + p->skin));
    if (p->phi > DEM_RSA_PHI_MAX && p->phi > vb_dem_phi_max(p->N))
        return vb_err_set(err, VB_ERR_INPUT,
                          "dem.phi = %.15g with dem.N = %ld: must be at most %.6f for this N (the densest lattice "
                          "start of N grains in the square periodic box; more grains reach 0.8)",
                          p->phi, p->N, floor(vb_dem_phi_max(p->N) * 1e6) / 1e6);
    /* the time step of vb_dem_create: t_c / dt_per_tc, t_c the Hertz contact time at v_tc */
    double v_tc = p->v_tc > 0 ? p->v_tc : TWO_PI * p->A;
    if (v_tc > 0 && p->dt == 0) {
        /* as vb_dem_create, in reduced units (SI products of tiny sizes and speeds underflow) */
        double Estar = p->E / (2.0 * (1.0 - p->nu * p->nu)) / (p->m * p->f * p->f / p->sigma);
        double tc = vb_dem_hertz_time(0.5, 0.25, Estar, v_tc); /* drive periods */
        double tc_s = tc / p->f;
        if (!(tc <= 1.0))
            return vb_err_set(err, VB_ERR_INPUT,
                              "dem.sigma = %g m, dem.m = %g kg, dem.E = %g Pa, dem.f = %g Hz: a grain-grain contact "
                              "lasts t_c = %.3g s (Hertz, at the peak plate speed 2 pi A f), %.3g drive periods; must "
                              "be at most one period (stiffer or larger grains, or a lower dem.f)",
                              p->sigma, p->m, p->E, p->f, tc_s, tc);
        if (!(p->dt_per_tc / tc <= 2e9))
            return vb_err_set(err, VB_ERR_INPUT,
                              "dem.f = %g Hz with dem.A = %g sigma: the time step t_c / dem.dt_per_tc gives %.3g steps "
                              "per drive period (t_c = %.3g s, the Hertz contact time at the peak plate speed 2 pi A f "
                              "= %.3g m/s; the period 1/f = %.3g s); at most 2e9: raise dem.A or dem.f",
                              p->f, p->A, p->dt_per_tc / tc, tc_s, v_tc * p->sigma * p->f, 1.0 / p->f);
    }
    return check_start_impacts(p, err);
}

int vb_dem_params_validate(const vb_dem_params *p, vb_err *err) {
    vb_err_clear(err);
    return dem_validate(p, err);
}

