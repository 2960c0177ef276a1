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
    return p;
}

/* ---------------------------------------------------------------- validation */

#define RANGE_CHECK(cond, field, val, range, unit)                                                 \
    do {                                                                                           \
        if (!(cond))                                                                               \
            return vb_err_set(err, VB_ERR_INPUT, "dem.%s = %g: must be %s%s%s", field, (double)(val), \
                              range, (unit)[0] ? " " : "", unit);                                  \
    } while (0)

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
    return VB_OK;
}

int vb_dem_params_validate(const vb_dem_params *p, vb_err *err) {
    vb_err_clear(err);
    return dem_validate(p, err);
}

