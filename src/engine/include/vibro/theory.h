/// vibro kinetic theory of the coarse-grained model (Maire et al., PRL 132, 238202 (2024),
/// eq. 5-8; DESIGN.md section 5): the homogeneous temperature balance
///   dT/dt = G(phi, T) = omega/2 (m Dbar^2 + alpha Dbar sqrt(pi m T) - T (1 - alpha^2)) - 2 gamma T
/// with the Enskog collision frequency omega = omega~ sqrt(T), omega~ = 8 phi chi / (sigma sqrt(pi m)),
/// Henderson's chi(phi) = (1 - 7 phi/16) / (1 - phi)^2 and the effective kick
/// Dbar = Delta (1 - exp(-2 omega tau_s)).
/// It gives every stationary temperature (root of G, T = 0 included) with its linear stability,
/// the closed-form T_ss for tau_s = infinity (eq. 8), the saddle-node phi* where the active
/// branch appears, and the mean-free-path estimate phi_c from l(phi_c) = Delta / gamma.
/// Units are the coarse-grained model's (m = sigma = 1 and tau-hat by default).
/// Owned by the engine; depends on vibro/common.h and GSL only (no files, no command line).
#ifndef VIBRO_THEORY_H
#define VIBRO_THEORY_H

#include <stddef.h>
#include "vibro/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/// Highest packing fraction accepted: hexagonal close packing of disks, pi / (2 sqrt 3).
#define VB_THEORY_PHI_CP 0.90689968211710892

/// Parameters of the theory. Fill with vb_theory_params_default() and change what you need.
typedef struct vb_theory_params {
    double alpha;          ///< coefficient of restitution, dimensionless, in [0, 1]. Default 0.95.
    double delta;          ///< velocity kick Delta, sigma / tau-hat, >= 0. Default 0.025.
    double gamma;          ///< viscous drag, 1 / tau-hat, >= 0. Default 0.01.
    double tau_s;          ///< synchronization time, tau-hat, >= 0; INFINITY = no synchronization. Default INFINITY.
    double m;              ///< grain mass, m, > 0. Default 1.
    double sigma;          ///< disk diameter, sigma, > 0. Default 1.
    double phi_min;        ///< first packing fraction of the table grid, in (0, phi_max]. Default 0.02.
    double phi_max;        ///< last packing fraction of the table grid, below 0.9069 (close packing). Default 0.8.
    double phi_step;       ///< grid step of the table, > 0. Default 0.005.
    double root_rel_tol;   ///< relative tolerance on sqrt(T) of each bracketed root, in [4e-16, 1e-3]. Default 1e-15.
    double cell_rel_width; ///< smallest scan cell in sqrt(T), relative to the scan range, in [1e-15, 1e-4]. Default 1e-11.
    double phi_tol;        ///< absolute tolerance on phi* and phi_c, in [1e-15, 1e-3]. Default 1e-13.
    int max_iter;          ///< iteration cap of each GSL bracketing solve, in [10, 100000]. Default 500.
} vb_theory_params;

/// Default parameters: the paper's Fig. 3 values (alpha 0.95, Delta 0.025, gamma 0.01), tau_s = inf.
vb_theory_params vb_theory_params_default(void);
/// Check every field (and the degenerate combination G == 0 for all T); on failure the message
/// names the field, its value, the allowed range and the unit. Returns VB_OK or VB_ERR_INPUT.
int vb_theory_params_validate(const vb_theory_params *p, vb_err *err);

/// Linear stability of a stationary temperature: the sign of dG/dT there.
typedef enum vb_theory_stability {
    VB_THEORY_STABLE = 0,   ///< dG/dT < 0 (for T = 0: G < 0 just above 0)
    VB_THEORY_UNSTABLE = 1, ///< dG/dT > 0 (for T = 0: G > 0 just above 0)
    VB_THEORY_MARGINAL = 2  ///< dG/dT = 0 to round-off (a saddle-node)
} vb_theory_stability;
/// "stable", "unstable" or "marginal".
const char *vb_theory_stability_name(vb_theory_stability s);

/// One stationary temperature at one packing fraction.
typedef struct vb_theory_root {
    double T;        ///< stationary temperature, m sigma^2 / tau-hat^2 (0 for the absorbing root)
    double dGdT;     ///< dG/dT at the root, 1 / tau-hat (+inf for T = 0 when tau_s = inf)
    double omega;    ///< Enskog collision frequency at T, 1 / tau-hat
    double dbar;     ///< effective kick Dbar at T, sigma / tau-hat
    vb_theory_stability stability; ///< sign of dGdT
} vb_theory_root;

/// Most roots reported per packing fraction (T = 0 included); more is an error.
#define VB_THEORY_MAX_ROOTS 16

/// All stationary temperatures at one packing fraction, in increasing T (roots[0].T = 0).
typedef struct vb_theory_point {
    double phi;                              ///< packing fraction
    int n;                                   ///< number of roots
    vb_theory_root roots[VB_THEORY_MAX_ROOTS];
    int runaway;   ///< 1 if G > 0 for all large T (alpha = 1 only): T grows without bound above the largest root
    int n_cells;   ///< scan cells examined (cost figure)
} vb_theory_point;

/// The theory table over the parameter grid: one row per (phi, root).
typedef struct vb_theory_table {
    size_t n_rows;     ///< rows
    size_t n_phi;      ///< packing fractions of the grid (plus phi* when it lies inside the grid range)
    double *phi;       ///< packing fraction of each row
    double *T;         ///< stationary temperature, m sigma^2 / tau-hat^2
    double *dGdT;      ///< dG/dT, 1 / tau-hat
    double *omega;     ///< Enskog collision frequency, 1 / tau-hat
    double *dbar;      ///< effective kick, sigma / tau-hat
    long *stable;      ///< 1 stable, 0 unstable, -1 marginal
    long *branch;      ///< 0 absorbing (T = 0); 1.. the positive roots in increasing T
    long *runaway;     ///< 1 where T grows without bound above the largest root
    double T_inf_closed_max_rel; ///< tau_s = inf only: largest |bracketed - eq. 8| / eq. 8 over the grid (else NaN)
    double phi_star;   ///< saddle-node phi* (NaN if none in (0, close packing), e.g. tau_s = inf)
    double T_star;     ///< double-root temperature at phi* (NaN if none), m sigma^2 / tau-hat^2
    double phi_c;      ///< mean-free-path estimate phi_c (NaN if none below close packing; 0 if gamma = 0)
    double wall_s;     ///< time taken, s
} vb_theory_table;

typedef struct vb_theory vb_theory;

/// Validate p and build a solver (holds the GSL workspace). Returns NULL with err on bad input
/// (nothing allocated) or allocation failure. Not thread-safe: one solver per thread.
vb_theory *vb_theory_create(const vb_theory_params *p, vb_err *err);
void vb_theory_destroy(vb_theory *th);
/// The solver's parameters.
const vb_theory_params *vb_theory_get_params(const vb_theory *th);

/// Henderson's contact value of the hard-disk pair distribution, dimensionless (0 <= phi < 1).
double vb_theory_chi(double phi);
/// omega~ = 8 phi chi / (sigma sqrt(pi m)), 1 / (tau-hat sqrt(T)).
double vb_theory_omega_tilde(const vb_theory_params *p, double phi);
/// Mean free path l = pi sigma / (8 sqrt 2 phi chi), sigma.
double vb_theory_mfp(const vb_theory_params *p, double phi);
/// Effective kick Dbar(phi, T) = Delta (1 - exp(-2 omega tau_s)), sigma / tau-hat.
double vb_theory_dbar(const vb_theory_params *p, double phi, double T);
/// G(phi, T) of eq. 7, m sigma^2 / tau-hat^3 (NaN for T < 0).
double vb_theory_G(const vb_theory_params *p, double phi, double T);
/// dG/dT (analytic), 1 / tau-hat; at T = 0 the limit T -> 0+ (+inf when tau_s = inf and Delta > 0).
double vb_theory_dGdT(const vb_theory_params *p, double phi, double T);
/// Closed-form non-trivial root for tau_s = infinity (eq. 8), evaluated without cancellation;
/// +inf when alpha = 1 and alpha Delta sqrt(pi m) >= 4 gamma / omega~ (no steady state).
/// Ignores p->tau_s. m sigma^2 / tau-hat^2.
double vb_theory_T_inf(const vb_theory_params *p, double phi);

/// Every stationary temperature at phi, in increasing T, with stability. Each positive root is
/// bracketed by a certified scan and solved with gsl_root_fsolver_brent.
int vb_theory_roots(vb_theory *th, double phi, vb_theory_point *out, vb_err *err);
/// max over T > 0 of G / T at phi, 1 / tau-hat: positive iff an active (T > 0) branch exists.
double vb_theory_gain_max(vb_theory *th, double phi, double *T_at_max);
/// Saddle-node phi* where the active branch appears (the lowest phi with a positive root), found
/// by bracketing vb_theory_gain_max = 0 in phi with gsl_root_fsolver_brent. NaN (and VB_OK) if
/// there is none in (0, close packing): e.g. tau_s = inf, where the branch exists at every phi.
int vb_theory_phi_star(vb_theory *th, double *phi_star, double *T_star, vb_err *err);
/// Mean-free-path estimate: l(phi_c) = Delta / gamma. 0 when gamma = 0, NaN when the mean free
/// path never gets as short as Delta/gamma below close packing (or Delta = 0).
int vb_theory_phi_c(vb_theory *th, double *phi_c, vb_err *err);

/// Compute the whole table over the grid phi_min:phi_step:phi_max (the endpoint included when
/// within 1e-9 steps; phi* added as a marginal row when inside the range). Polls
/// vb_cancel_requested() between grid points (returns VB_ERR_CANCEL). Free with vb_theory_table_free.
int vb_theory_table_compute(vb_theory *th, vb_theory_table *tab, vb_err *err);
void vb_theory_table_free(vb_theory_table *tab);
/// Number of grid points of phi_min:phi_step:phi_max.
size_t vb_theory_grid_size(const vb_theory_params *p);

#ifdef __cplusplus
}
#endif
#endif
