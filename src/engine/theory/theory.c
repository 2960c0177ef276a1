/* vibro kinetic theory: stationary temperatures of the coarse-grained model and their stability
 * (Maire et al., PRL 132, 238202 (2024), eq. 5-8; DESIGN.md section 5).
 *
 * Working variable. With x = sqrt(T) and omega = omega~ x (Enskog), eq. 7 reads
 *   G = x^2 F(x),   F(x) = (omega~/2) (A(x) + B(x) - c1 x) - 2 gamma,
 *   A(x) = m Dbar^2 / x,   B(x) = alpha sqrt(pi m) Dbar,   c1 = 1 - alpha^2,
 *   Dbar = Delta (1 - exp(-k x)),   k = 2 omega~ tau_s     (Dbar = Delta when tau_s = inf).
 * So T = 0 is always a root of G, the positive roots of G are the roots of F, and at a positive
 * root dG/dT = x F'(x) / 2 has the sign of F'(x): where F rises through zero the root is unstable,
 * where it falls, stable. F(0+) = -2 gamma for finite tau_s (Dbar ~ Delta k x) and +inf for
 * tau_s = inf, and G / T -> F(0+) is the stability of T = 0.
 *
 * Scan range. Dbar <= Delta, so F_tau(x) <= F_inf(x) for every x, and F_inf is non-increasing
 * (m Delta^2 / x and -c1 x both fall). Doubling and halving X until F_inf(X) < 0 <= F_inf(X/2)
 * gives an X beyond which F_tau < 0: no root lies above X (this uses only the sign of F_inf,
 * never the closed form, so the tau_s = inf root found by bracketing is an independent check of
 * eq. 8).
 *
 * Scan that cannot miss a root pair. [0, X] is split recursively. On a cell [a, b] rigorous
 * bounds of F' follow from monotone pieces: r(x) = (1 - e^{-kx}) / x and u(x) = k e^{-kx} both
 * decrease, so with r in [r(b), r(a)] and u in [u(b), u(a)]
 *   A' = m Delta^2 r (2u - r),  B' = alpha sqrt(pi m) Delta u,  F' = (omega~/2)(A' + B' - c1)
 * are enclosed by interval arithmetic. A cell whose F' enclosure excludes zero (with a margin of
 * 1e-12 of the enclosure's magnitude, far above the round-off of its few operations) is strictly
 * monotone, so it holds at most one root, present exactly when F changes sign between its ends:
 * that sign change is the bracket handed to gsl_root_fsolver_brent. Cells that cannot be
 * certified are split until their width reaches cell_rel_width * X; only those tiny cells (around
 * the stationary points of F) are not certified, and in them F is also checked at the midpoint,
 * so a root pair is missed only if both roots lie within cell_rel_width * X of each other,
 * i.e. only at a distance O(cell_rel_width^2) in phi from the saddle-node. The enclosures
 * converge to F' as cells shrink, so every cell away from a stationary point of F is eventually
 * certified and the recursion ends.
 *
 * Saddle-node. Dbar grows with omega~ (through k), so S = A + B - c1 x grows with omega~ at fixed
 * x, and omega~ grows with phi; if F(x) >= 0 at phi1, then at phi2 > phi1
 * F = (omega~2/2) S2 - 2 gamma > (omega~1/2) S1 - 2 gamma >= 0. Hence max_x F(x; phi) changes
 * sign once, at the phi* where the two positive roots are born together; it is bracketed in phi.
 */
#include "vibro/theory.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_roots.h>

/* Relative margin by which an F' enclosure must exclude zero to certify a cell monotone. */
#define CERTIFY_MARGIN 1e-12
/* phi bracket for the saddle-node and phi_c: (PHI_FLOOR, close packing). */
#define PHI_FLOOR 1e-9
/* Doublings/halvings allowed when locating the scan range (2^1100 covers every double). */
#define RANGE_STEPS 1100
/* Grid points are included up to phi_max + GRID_SLACK * phi_step (round-off in the grid). */
#define GRID_SLACK 1e-9
/* |dG/dT| below this fraction of its natural scale omega~ sqrt(T) + 2 gamma counts as marginal. */
#define MARGINAL_REL 1e-12
/* Cap on scan cells per packing fraction (a few hundred are typical). */
#define MAX_CELLS 1000000

struct vb_theory {
    vb_theory_params p;
    gsl_root_fsolver *solver;
    /* scan cells: [a_i, b_i] with direction +1 rising, -1 falling, 0 not certified */
    double *ca, *cb;
    int *cdir;
    size_t ncell, capcell;
    double *stack; /* pairs (a, b) still to examine */
    size_t nstack, capstack;
};

/* F at one packing fraction. */
typedef struct model {
    double wt;    /* omega~ */
    double h;     /* omega~ / 2 */
    double k;     /* 2 omega~ tau_s (finite tau_s) */
    int inf_tau;  /* Dbar = Delta */
    double delta; /* Delta */
    double m;     /* m */
    double mD2;   /* m Delta^2 */
    double P;     /* alpha sqrt(pi m) */
    double aB;    /* alpha sqrt(pi m) Delta */
    double c1;    /* 1 - alpha^2 */
    double g2;    /* 2 gamma */
} model;

vb_theory_params vb_theory_params_default(void) {
    vb_theory_params p;
    p.alpha = 0.95;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.tau_s = INFINITY;
    p.m = 1.0;
    p.sigma = 1.0;
    p.phi_min = 0.02;
    p.phi_max = 0.8;
    p.phi_step = 0.005;
    p.root_rel_tol = 1e-15;
    p.cell_rel_width = 1e-11;
    p.phi_tol = 1e-13;
    p.max_iter = 500;
    return p;
}

const char *vb_theory_stability_name(vb_theory_stability s) {
    switch (s) {
    case VB_THEORY_STABLE: return "stable";
    case VB_THEORY_UNSTABLE: return "unstable";
    default: return "marginal";
    }
}

/* The grid is limited to keep tables (and their HDF5 files) of sane size. */
#define GRID_MAX 1000000

size_t vb_theory_grid_size(const vb_theory_params *p) {
    if (!(p->phi_step > 0) || !(p->phi_max >= p->phi_min)) return 0;
    double n = floor((p->phi_max - p->phi_min) / p->phi_step + GRID_SLACK) + 1.0;
    return n > GRID_MAX + 1.0 ? (size_t)GRID_MAX + 1 : (size_t)n;
}

int vb_theory_params_validate(const vb_theory_params *p, vb_err *err) {
    if (!p) return vb_err_set(err, VB_ERR_INPUT, "theory: no parameters given");
    if (!(p->alpha >= 0 && p->alpha <= 1))
        return vb_err_set(err, VB_ERR_INPUT, "theory.alpha = %g: must be in [0, 1] (dimensionless)", p->alpha);
    if (!(p->delta >= 0 && isfinite(p->delta)))
        return vb_err_set(err, VB_ERR_INPUT, "theory.delta = %g: must be finite and >= 0 (sigma / tau-hat)", p->delta);
    if (!(p->gamma >= 0 && isfinite(p->gamma)))
        return vb_err_set(err, VB_ERR_INPUT, "theory.gamma = %g: must be finite and >= 0 (1 / tau-hat)", p->gamma);
    if (!(p->tau_s >= 0))
        return vb_err_set(err, VB_ERR_INPUT, "theory.tau_s = %g: must be >= 0 or inf (tau-hat)", p->tau_s);
    if (!(p->m > 0 && isfinite(p->m)))
        return vb_err_set(err, VB_ERR_INPUT, "theory.m = %g: must be finite and > 0 (grain mass m)", p->m);
    if (!(p->sigma > 0 && isfinite(p->sigma)))
        return vb_err_set(err, VB_ERR_INPUT, "theory.sigma = %g: must be finite and > 0 (disk diameter sigma)", p->sigma);
    if (!(p->phi_min > 0 && p->phi_min < VB_THEORY_PHI_CP))
        return vb_err_set(err, VB_ERR_INPUT, "theory.phi_min = %g: must be in (0, %.4f) (2D packing fraction, below close packing)",
                          p->phi_min, VB_THEORY_PHI_CP);
    if (!(p->phi_max >= p->phi_min && p->phi_max < VB_THEORY_PHI_CP))
        return vb_err_set(err, VB_ERR_INPUT, "theory.phi_max = %g: must be in [phi_min = %g, %.4f) (2D packing fraction, below close packing)",
                          p->phi_max, p->phi_min, VB_THEORY_PHI_CP);
    if (!(p->phi_step > 0 && isfinite(p->phi_step)))
        return vb_err_set(err, VB_ERR_INPUT, "theory.phi_step = %g: must be finite and > 0 (packing fraction)", p->phi_step);
    if (vb_theory_grid_size(p) > GRID_MAX)
        return vb_err_set(err, VB_ERR_INPUT, "theory.phi_step = %g: gives more than %d grid points over [%g, %g]; must be >= %g (packing fraction)",
                          p->phi_step, GRID_MAX, p->phi_min, p->phi_max, (p->phi_max - p->phi_min) / (GRID_MAX - 1));
    /* below ~2 ulp of sqrt(T) the bracket cannot shrink further: 4e-16 is the tightest tolerance Brent can meet */
    if (!(p->root_rel_tol >= 4e-16 && p->root_rel_tol <= 1e-3))
        return vb_err_set(err, VB_ERR_INPUT, "theory.root_rel_tol = %g: must be in [4e-16, 1e-3] (relative, on sqrt(T))", p->root_rel_tol);
    if (!(p->cell_rel_width >= 1e-15 && p->cell_rel_width <= 1e-4))
        return vb_err_set(err, VB_ERR_INPUT, "theory.cell_rel_width = %g: must be in [1e-15, 1e-4] (relative to the scan range)", p->cell_rel_width);
    if (!(p->phi_tol >= 1e-15 && p->phi_tol <= 1e-3))
        return vb_err_set(err, VB_ERR_INPUT, "theory.phi_tol = %g: must be in [1e-15, 1e-3] (packing fraction)", p->phi_tol);
    if (!(p->max_iter >= 10 && p->max_iter <= 100000))
        return vb_err_set(err, VB_ERR_INPUT, "theory.max_iter = %d: must be in [10, 100000] (iterations)", p->max_iter);
    /* Without kicks (Delta = 0 or tau_s = 0), drag and dissipation, G vanishes for every T. */
    if ((p->delta == 0 || p->tau_s == 0) && p->gamma == 0 && p->alpha == 1)
        return vb_err_set(err, VB_ERR_INPUT,
                          "theory: alpha = 1, gamma = 0 and %s give G = 0 for every T (elastic disks keep any temperature); "
                          "set gamma > 0 (1 / tau-hat), alpha < 1, or Delta > 0 with tau_s > 0",
                          p->delta == 0 ? "delta = 0" : "tau_s = 0");
    return VB_OK;
}

double vb_theory_chi(double phi) { return (1.0 - 7.0 * phi / 16.0) / ((1.0 - phi) * (1.0 - phi)); }

double vb_theory_omega_tilde(const vb_theory_params *p, double phi) {
    return 8.0 * phi * vb_theory_chi(phi) / (p->sigma * sqrt(M_PI * p->m));
}

double vb_theory_mfp(const vb_theory_params *p, double phi) {
    return M_PI * p->sigma / (8.0 * M_SQRT2 * phi * vb_theory_chi(phi));
}

static model model_at(const vb_theory_params *p, double phi) {
    model md;
    md.wt = vb_theory_omega_tilde(p, phi);
    md.h = 0.5 * md.wt;
    md.k = 2.0 * md.wt * p->tau_s;
    md.inf_tau = isinf(md.k);
    md.delta = p->delta;
    md.m = p->m;
    md.mD2 = p->m * p->delta * p->delta;
    md.P = p->alpha * sqrt(M_PI * p->m);
    md.aB = md.P * p->delta;
    md.c1 = 1.0 - p->alpha * p->alpha;
    md.g2 = 2.0 * p->gamma;
    return md;
}

/* 1 - exp(-k x), accurate for small k x. */
static double one_minus_exp(const model *md, double x) { return md->inf_tau ? 1.0 : -expm1(-md->k * x); }

double vb_theory_dbar(const vb_theory_params *p, double phi, double T) {
    model md = model_at(p, phi);
    return p->delta * one_minus_exp(&md, sqrt(T));
}

/* F(x) = G / T, with its limit at x = 0. */
static double F_eval(const model *md, double x) {
    if (x <= 0) {
        if (md->inf_tau && md->mD2 > 0) return INFINITY;
        return md->inf_tau ? md->h * md->aB - md->g2 : -md->g2;
    }
    double e = one_minus_exp(md, x);
    return md->h * (md->mD2 * e * e / x + md->aB * e - md->c1 * x) - md->g2;
}

/* F for tau_s = inf at the same phi (an upper bound of F for every tau_s). */
static double F_inf_eval(const model *md, double x) {
    return md->h * (md->mD2 / x + md->aB - md->c1 * x) - md->g2;
}

static double F_gsl(double x, void *par) { return F_eval((const model *)par, x); }

/* dG/dT at x = sqrt(T) > 0, differentiating eq. 7 with x = sqrt(T):
 *   dG/dT = (omega~/4) (m Dbar^2/x + P Dbar - c1 x) + (omega~/4) (2 m Dbar Dbar' + P Dbar' x + P Dbar - 2 c1 x) - 2 gamma,
 * Dbar' = dDbar/dx = Delta k e^{-kx}; P = alpha sqrt(pi m). At x = 0 the limit F(0+). */
static double dGdT_eval(const model *md, double x) {
    if (x <= 0) {
        if (md->inf_tau && md->mD2 > 0) return INFINITY;
        return md->inf_tau ? md->h * md->aB - md->g2 : -md->g2;
    }
    double D = md->delta * one_minus_exp(md, x);
    double Dp = md->inf_tau ? 0.0 : md->delta * md->k * exp(-md->k * x);
    double q = 0.5 * md->h;
    return q * (md->m * D * D / x + md->P * D - md->c1 * x) +
           q * (2.0 * md->m * D * Dp + md->P * Dp * x + md->P * D - 2.0 * md->c1 * x) - md->g2;
}

double vb_theory_G(const vb_theory_params *p, double phi, double T) {
    if (!(T >= 0)) return NAN;
    double omega = vb_theory_omega_tilde(p, phi) * sqrt(T);
    double D = vb_theory_dbar(p, phi, T);
    return 0.5 * omega * (p->m * D * D + p->alpha * D * sqrt(M_PI * p->m * T) - T * (1.0 - p->alpha * p->alpha)) -
           2.0 * p->gamma * T;
}

double vb_theory_dGdT(const vb_theory_params *p, double phi, double T) {
    if (!(T >= 0)) return NAN;
    model md = model_at(p, phi);
    return dGdT_eval(&md, sqrt(T));
}

/* Eq. 8: the positive root of c1 x^2 - eps x - m Delta^2 = 0, eps = alpha Delta sqrt(pi m) - 4 gamma / omega~.
 * For eps < 0 the textbook form (eps + sqrt(...)) / (2 c1) cancels; the equivalent
 * 2 m Delta^2 / (sqrt(...) - eps) does not, and also covers alpha = 1 (c1 = 0). */
double vb_theory_T_inf(const vb_theory_params *p, double phi) {
    model md = model_at(p, phi);
    double eps = md.aB - 4.0 * p->gamma / md.wt;
    double disc = sqrt(eps * eps + 4.0 * md.mD2 * md.c1);
    double x;
    if (eps < 0)
        x = 2.0 * md.mD2 / (disc - eps);
    else if (md.c1 > 0)
        x = (eps + disc) / (2.0 * md.c1);
    else
        x = INFINITY;
    return x * x;
}

vb_theory *vb_theory_create(const vb_theory_params *p, vb_err *err) {
    if (vb_theory_params_validate(p, err) != VB_OK) return NULL;
    vb_theory *th = calloc(1, sizeof *th);
    if (!th) goto oom;
    th->p = *p;
    th->solver = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
    th->capcell = 256;
    th->capstack = 512;
    th->ca = malloc(th->capcell * sizeof *th->ca);
    th->cb = malloc(th->capcell * sizeof *th->cb);
    th->cdir = malloc(th->capcell * sizeof *th->cdir);
    th->stack = malloc(th->capstack * sizeof *th->stack);
    if (!th->solver || !th->ca || !th->cb || !th->cdir || !th->stack) goto oom;
    return th;
oom:
    vb_theory_destroy(th);
    vb_err_set(err, VB_ERR_RUNTIME, "theory: out of memory");
    return NULL;
}

void vb_theory_destroy(vb_theory *th) {
    if (!th) return;
    if (th->solver) gsl_root_fsolver_free(th->solver);
    free(th->ca);
    free(th->cb);
    free(th->cdir);
    free(th->stack);
    free(th);
}

const vb_theory_params *vb_theory_get_params(const vb_theory *th) { return &th->p; }

/* ---- scan ------------------------------------------------------------------------------ */

/* Enclosure [lo, hi] of F' on [a, b] (0 <= a < b). Returns 1 and the direction in *dir when the
 * enclosure excludes zero by the certification margin, else 0. */
static int certify(const model *md, double a, double b, int *dir) {
    double lo, hi, scale;
    if (md->inf_tau) {
        /* A' = -m Delta^2 / x^2 falls from -inf (x = 0) to -m Delta^2 / b^2; B' = 0. */
        double Ap_hi = md->mD2 > 0 ? -md->mD2 / (b * b) : 0.0;
        double Ap_lo = md->mD2 > 0 ? (a > 0 ? -md->mD2 / (a * a) : -INFINITY) : 0.0;
        lo = md->h * (Ap_lo - md->c1);
        hi = md->h * (Ap_hi - md->c1);
        scale = md->h * (fabs(Ap_hi) + md->c1);
    } else {
        double r_hi = a > 0 ? -expm1(-md->k * a) / a : md->k;
        double r_lo = -expm1(-md->k * b) / b;
        double u_hi = md->k * exp(-md->k * a);
        double u_lo = md->k * exp(-md->k * b);
        double v_lo = 2.0 * u_lo - r_hi, v_hi = 2.0 * u_hi - r_lo;
        double p1 = r_lo * v_lo, p2 = r_lo * v_hi, p3 = r_hi * v_lo, p4 = r_hi * v_hi;
        double pmin = fmin(fmin(p1, p2), fmin(p3, p4)), pmax = fmax(fmax(p1, p2), fmax(p3, p4));
        lo = md->h * (md->mD2 * pmin + md->aB * u_lo - md->c1);
        hi = md->h * (md->mD2 * pmax + md->aB * u_hi - md->c1);
        scale = md->h * (md->mD2 * fmax(fabs(pmin), fabs(pmax)) + md->aB * u_hi + md->c1);
    }
    double margin = CERTIFY_MARGIN * scale;
    if (lo > margin) {
        *dir = 1;
        return 1;
    }
    if (hi < -margin) {
        *dir = -1;
        return 1;
    }
    return 0;
}

static int push_cell(vb_theory *th, double a, double b, int dir) {
    if (th->ncell == th->capcell) {
        size_t cap = 2 * th->capcell;
        double *na = realloc(th->ca, cap * sizeof *na);
        if (!na) return -1;
        th->ca = na;
        double *nb = realloc(th->cb, cap * sizeof *nb);
        if (!nb) return -1;
        th->cb = nb;
        int *nd = realloc(th->cdir, cap * sizeof *nd);
        if (!nd) return -1;
        th->cdir = nd;
        th->capcell = cap;
    }
    th->ca[th->ncell] = a;
    th->cb[th->ncell] = b;
    th->cdir[th->ncell] = dir;
    th->ncell++;
    return 0;
}

static int push_stack(vb_theory *th, double a, double b) {
    if (th->nstack + 2 > th->capstack) {
        size_t cap = 2 * th->capstack;
        double *ns = realloc(th->stack, cap * sizeof *ns);
        if (!ns) return -1;
        th->stack = ns;
        th->capstack = cap;
    }
    th->stack[th->nstack++] = a;
    th->stack[th->nstack++] = b;
    return 0;
}

/* Split [0, X] into certified monotone cells and tiny uncertified ones, left to right. */
static int scan(vb_theory *th, const model *md, double X, vb_err *err) {
    double w_min = th->p.cell_rel_width * X;
    th->ncell = 0;
    th->nstack = 0;
    if (push_stack(th, 0.0, X)) goto oom;
    while (th->nstack) {
        double b = th->stack[--th->nstack];
        double a = th->stack[--th->nstack];
        int dir = 0;
        if (th->ncell >= MAX_CELLS)
            return vb_err_set(err, VB_ERR_RUNTIME, "theory: root scan needed more than %d cells (cell_rel_width = %g too small?)",
                              MAX_CELLS, th->p.cell_rel_width);
        if (certify(md, a, b, &dir) || b - a <= w_min) {
            if (push_cell(th, a, b, dir)) goto oom;
            continue;
        }
        /* Geometric splits where the cell spans decades (roots can sit at very small T). */
        double mid = a == 0 ? 0.25 * b : (b > 4.0 * a ? sqrt(a * b) : 0.5 * (a + b));
        if (!(mid > a && mid < b)) {
            if (push_cell(th, a, b, 0)) goto oom;
            continue;
        }
        /* right half first so that the left half is examined (and emitted) first */
        if (push_stack(th, mid, b) || push_stack(th, a, mid)) goto oom;
    }
    return VB_OK;
oom:
    return vb_err_set(err, VB_ERR_RUNTIME, "theory: out of memory in the root scan");
}

/* Upper end X of the scan and the runaway flag (see the file comment). */
static int scan_range(const model *md, double *X, int *runaway, vb_err *err) {
    *runaway = 0;
    double x0 = md->mD2 > 0 ? sqrt(md->mD2) : 1.0;
    int kicks = md->mD2 > 0 && (md->inf_tau || md->k > 0);
    if (md->c1 == 0 && kicks && md->h * md->aB >= md->g2) {
        /* alpha = 1: F -> (omega~/2) alpha Delta sqrt(pi m) - 2 gamma >= 0 as T -> inf. */
        *runaway = 1;
        if (md->inf_tau) { /* F_inf > 0 for every x: no positive root */
            *X = 0;
            return VB_OK;
        }
        double r = md->g2 / (md->h * md->aB);
        if (r < 1) {
            /* F >= (omega~/2) alpha Delta sqrt(pi m) (1 - e^{-kx}) - 2 gamma > 0 beyond X. */
            *X = -log1p(-r) / md->k;
            if (!(*X > 0)) *X = x0;
            return VB_OK;
        }
        /* r = 1: F = (omega~/2)(m Dbar^2/x - alpha sqrt(pi m) Delta e^{-kx}), positive for good once
         * positive at some x > 1/k (there the log-derivative of e^{-kx}, -k, is below -1/x). */
        double x = 1.0 / md->k;
        for (int i = 0; i < RANGE_STEPS; i++, x *= 2) {
            double e = -expm1(-md->k * x);
            if (md->mD2 * e * e / x > md->aB * exp(-md->k * x)) {
                *X = x;
                return VB_OK;
            }
        }
        return vb_err_set(err, VB_ERR_RUNTIME, "theory: no scan range found (alpha = 1, runaway case)");
    }
    if (!kicks) {
        *X = 0; /* Dbar = 0: F = -(omega~/2) c1 x - 2 gamma < 0 for x > 0 (validation excludes F = 0): no positive root */
        return VB_OK;
    }
    double x = x0;
    int i = 0;
    while (!(F_inf_eval(md, x) < 0) && i++ < RANGE_STEPS) x *= 2;
    if (!(F_inf_eval(md, x) < 0))
        return vb_err_set(err, VB_ERR_RUNTIME, "theory: no scan range found (F stays >= 0 up to sqrt(T) = %g)", x);
    while (F_inf_eval(md, 0.5 * x) < 0 && i++ < 2 * RANGE_STEPS) x *= 0.5;
    *X = x;
    return VB_OK;
}

/* Brent on [lo, hi] with F(lo), F(hi) of opposite signs. */
static int bracket_root(vb_theory *th, const model *md, double lo, double hi, double *root, vb_err *err) {
    gsl_function fn = {F_gsl, (void *)md};
    gsl_error_handler_t *old = gsl_set_error_handler_off();
    int st = gsl_root_fsolver_set(th->solver, &fn, lo, hi);
    int iter = 0;
    double x = 0.5 * (lo + hi);
    while (st == GSL_SUCCESS && iter++ < th->p.max_iter) {
        st = gsl_root_fsolver_iterate(th->solver);
        if (st != GSL_SUCCESS) break;
        x = gsl_root_fsolver_root(th->solver);
        double a = gsl_root_fsolver_x_lower(th->solver), b = gsl_root_fsolver_x_upper(th->solver);
        if (F_eval(md, x) == 0) break;
        st = gsl_root_test_interval(a, b, 0.0, th->p.root_rel_tol);
        if (st == GSL_SUCCESS) break;
        if (st == GSL_CONTINUE) st = GSL_SUCCESS;
    }
    gsl_set_error_handler(old);
    if (st != GSL_SUCCESS || iter > th->p.max_iter)
        return vb_err_set(err, VB_ERR_RUNTIME, "theory: root bracketing in sqrt(T) = [%.17g, %.17g] did not converge in %d iterations (%s)",
                          lo, hi, th->p.max_iter, gsl_strerror(st));
    *root = x;
    return VB_OK;
}

static int sgn(double v) { return (v > 0) - (v < 0); }

static void fill_root(const vb_theory_params *p, const model *md, double x, int dir, vb_theory_root *r) {
    r->T = x * x;
    r->dGdT = dGdT_eval(md, x);
    r->omega = md->wt * x;
    r->dbar = p->delta * one_minus_exp(md, x);
    double scale = md->wt * x + md->g2;
    if (dir > 0)
        r->stability = VB_THEORY_UNSTABLE; /* certified F' > 0 on the cell */
    else if (dir < 0)
        r->stability = VB_THEORY_STABLE;
    else if (fabs(r->dGdT) <= MARGINAL_REL * scale)
        r->stability = VB_THEORY_MARGINAL;
    else
        r->stability = r->dGdT < 0 ? VB_THEORY_STABLE : VB_THEORY_UNSTABLE;
}

static int add_root(vb_theory_point *out, double phi, vb_err *err) {
    if (out->n >= VB_THEORY_MAX_ROOTS)
        return vb_err_set(err, VB_ERR_RUNTIME, "theory: more than %d stationary temperatures at phi = %g", VB_THEORY_MAX_ROOTS, phi);
    out->n++;
    return VB_OK;
}

/* Positive roots of F in the part [a, b] of a scan cell, F(a) = fa, F(b) = fb (a root exactly at
 * a is the caller's). dir: the cell's certified direction (0: not certified). */
static int cell_roots(vb_theory *th, const model *md, double phi, double a, double b, double fa, double fb, int dir,
                      vb_theory_point *out, vb_err *err) {
    double x;
    int rc;
    if (sgn(fa) * sgn(fb) < 0) {
        double lo = a;
        if (isinf(fa)) { /* tau_s = inf: F(0+) = +inf; move the left end to where F is finite and positive */
            lo = b;
            do lo *= 0.5;
            while (!(F_eval(md, lo) > 0) && lo > 0);
        }
        if ((rc = bracket_root(th, md, lo, b, &x, err)) || (rc = add_root(out, phi, err))) return rc;
        fill_root(&th->p, md, x, dir, &out->roots[out->n - 1]);
        return VB_OK;
    }
    if (dir == 0 && sgn(fa) == sgn(fb) && fa != 0) {
        /* Uncertified tiny cell: a root pair inside shows up as a sign change at the midpoint. */
        double mid = 0.5 * (a + b), fm = F_eval(md, mid);
        if (fm == 0) {
            if ((rc = add_root(out, phi, err))) return rc;
            fill_root(&th->p, md, mid, 0, &out->roots[out->n - 1]);
        } else if (sgn(fm) != sgn(fa)) {
            if ((rc = bracket_root(th, md, a, mid, &x, err)) || (rc = add_root(out, phi, err))) return rc;
            fill_root(&th->p, md, x, 0, &out->roots[out->n - 1]);
            if ((rc = bracket_root(th, md, mid, b, &x, err)) || (rc = add_root(out, phi, err))) return rc;
            fill_root(&th->p, md, x, 0, &out->roots[out->n - 1]);
        }
    }
    return VB_OK;
}

int vb_theory_roots(vb_theory *th, double phi, vb_theory_point *out, vb_err *err) {
    int rc;
    memset(out, 0, sizeof *out);
    out->phi = phi;
    if (!(phi > 0 && phi < VB_THEORY_PHI_CP))
        return vb_err_set(err, VB_ERR_INPUT, "theory: phi = %g: must be in (0, %.4f) (2D packing fraction)", phi, VB_THEORY_PHI_CP);
    model md = model_at(&th->p, phi);

    /* T = 0: G / T -> F(0+); with F(0+) = 0 (gamma = 0, finite tau_s) the sign of F'(0+) decides. */
    vb_theory_root *r0 = &out->roots[0];
    out->n = 1;
    r0->T = 0;
    r0->dGdT = F_eval(&md, 0);
    r0->omega = 0;
    r0->dbar = md.inf_tau ? th->p.delta : 0;
    double s0 = r0->dGdT;
    if (s0 == 0 && !md.inf_tau) s0 = md.h * (md.mD2 * md.k * md.k + md.aB * md.k - md.c1);
    r0->stability = s0 < 0 ? VB_THEORY_STABLE : (s0 > 0 ? VB_THEORY_UNSTABLE : VB_THEORY_MARGINAL);

    double X;
    if ((rc = scan_range(&md, &X, &out->runaway, err))) return rc;
    if (!(X > 0)) return VB_OK;
    if ((rc = scan(th, &md, X, err))) return rc;
    out->n_cells = (int)th->ncell;

    /* Walk the cells left to right with the current left point (xl, fl). */
    double xl = 0, fl = F_eval(&md, 0);
    if (fl == 0) fl = s0; /* only the sign of F just above 0 matters */
    for (size_t i = 0; i < th->ncell; i++) {
        double b = th->cb[i], fb = F_eval(&md, b);
        if ((rc = cell_roots(th, &md, phi, xl, b, fl, fb, th->cdir[i], out, err))) return rc;
        xl = b;
        if (fb == 0 && i + 1 < th->ncell) { /* a root exactly on a cell boundary */
            if ((rc = add_root(out, phi, err))) return rc;
            int dir = th->cdir[i] == th->cdir[i + 1] ? th->cdir[i] : 0;
            fill_root(&th->p, &md, b, dir, &out->roots[out->n - 1]);
            xl = 0.5 * (b + th->cb[i + 1]); /* go on from just right of the root */
            fb = F_eval(&md, xl);
        }
        fl = fb;
    }
    return VB_OK;
}

double vb_theory_gain_max(vb_theory *th, double phi, double *T_at_max) {
    model md = model_at(&th->p, phi);
    double X;
    int runaway;
    vb_err e;
    double best = F_eval(&md, 0), xbest = 0;
    if (T_at_max) *T_at_max = 0;
    if (isinf(best)) return best;
    if (scan_range(&md, &X, &runaway, &e)) return NAN;
    /* runaway (alpha = 1): F tends to (omega~/2) alpha Delta sqrt(pi m) - 2 gamma >= 0 as T -> inf */
    if (runaway) best = fmax(best, md.h * md.aB - md.g2);
    if (!(X > 0)) return best;
    if (scan(th, &md, X, &e)) return NAN;
    /* A certified cell has its maximum at an end; an uncertified one is tiny, its midpoint is
     * within (width/2)^2 |F''| / 2 of its maximum. */
    for (size_t i = 0; i < th->ncell; i++) {
        double xs[2] = {th->cb[i], 0.5 * (th->ca[i] + th->cb[i])};
        for (int j = 0; j < (th->cdir[i] ? 1 : 2); j++) {
            double f = F_eval(&md, xs[j]);
            if (f > best) {
                best = f;
                xbest = xs[j];
            }
        }
    }
    if (T_at_max) *T_at_max = xbest * xbest;
    return best;
}

typedef struct phi_fn_ctx {
    vb_theory *th;
} phi_fn_ctx;

static double gain_gsl(double phi, void *par) {
    phi_fn_ctx *c = par;
    return vb_theory_gain_max(c->th, phi, NULL);
}

static double phichi_gsl(double phi, void *par) {
    return phi * vb_theory_chi(phi) - *(const double *)par;
}

/* Brent on phi in [lo, hi] (values of opposite sign), absolute tolerance phi_tol. */
static int bracket_phi(vb_theory *th, gsl_function *fn, double lo, double hi, double *root, const char *what, vb_err *err) {
    gsl_root_fsolver *s = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
    if (!s) return vb_err_set(err, VB_ERR_RUNTIME, "theory: out of memory");
    gsl_error_handler_t *old = gsl_set_error_handler_off();
    int st = gsl_root_fsolver_set(s, fn, lo, hi), iter = 0;
    double x = 0.5 * (lo + hi);
    while (st == GSL_SUCCESS && iter++ < th->p.max_iter) {
        st = gsl_root_fsolver_iterate(s);
        if (st != GSL_SUCCESS) break;
        x = gsl_root_fsolver_root(s);
        st = gsl_root_test_interval(gsl_root_fsolver_x_lower(s), gsl_root_fsolver_x_upper(s), th->p.phi_tol, 0.0);
        if (st == GSL_SUCCESS) break;
        if (st == GSL_CONTINUE) st = GSL_SUCCESS;
    }
    gsl_set_error_handler(old);
    gsl_root_fsolver_free(s);
    if (st != GSL_SUCCESS || iter > th->p.max_iter)
        return vb_err_set(err, VB_ERR_RUNTIME, "theory: bracketing %s in phi = [%g, %g] did not converge (%s)", what, lo, hi, gsl_strerror(st));
    *root = x;
    return VB_OK;
}

int vb_theory_phi_star(vb_theory *th, double *phi_star, double *T_star, vb_err *err) {
    *phi_star = NAN;
    if (T_star) *T_star = NAN;
    double lo = PHI_FLOOR, hi = VB_THEORY_PHI_CP * (1.0 - 1e-9);
    double glo = vb_theory_gain_max(th, lo, NULL), ghi = vb_theory_gain_max(th, hi, NULL);
    if (isnan(glo) || isnan(ghi)) return vb_err_set(err, VB_ERR_RUNTIME, "theory: root scan failed while bracketing phi*");
    if (!(glo < 0 && ghi > 0)) return VB_OK; /* active branch at every phi, or at none */
    phi_fn_ctx c = {th};
    gsl_function fn = {gain_gsl, &c};
    double x;
    int rc = bracket_phi(th, &fn, lo, hi, &x, "the saddle-node phi*", err);
    if (rc) return rc;
    *phi_star = x;
    if (T_star) vb_theory_gain_max(th, x, T_star);
    return VB_OK;
}

int vb_theory_phi_c(vb_theory *th, double *phi_c, vb_err *err) {
    const vb_theory_params *p = &th->p;
    *phi_c = NAN;
    if (p->gamma == 0) {
        *phi_c = 0;
        return VB_OK;
    }
    if (p->delta == 0) return VB_OK;
    /* l(phi) = Delta / gamma  <=>  phi chi(phi) = pi sigma gamma / (8 sqrt 2 Delta); phi chi rises. */
    double target = M_PI * p->sigma * p->gamma / (8.0 * M_SQRT2 * p->delta);
    double hi = VB_THEORY_PHI_CP;
    if (!(hi * vb_theory_chi(hi) > target)) return VB_OK;
    gsl_function fn = {phichi_gsl, &target};
    return bracket_phi(th, &fn, 0.0, hi, phi_c, "phi_c", err);
}

/* ---- table ----------------------------------------------------------------------------- */

static int table_alloc(vb_theory_table *t, size_t cap) {
    t->phi = malloc(cap * sizeof *t->phi);
    t->T = malloc(cap * sizeof *t->T);
    t->dGdT = malloc(cap * sizeof *t->dGdT);
    t->omega = malloc(cap * sizeof *t->omega);
    t->dbar = malloc(cap * sizeof *t->dbar);
    t->stable = malloc(cap * sizeof *t->stable);
    t->branch = malloc(cap * sizeof *t->branch);
    t->runaway = malloc(cap * sizeof *t->runaway);
    return t->phi && t->T && t->dGdT && t->omega && t->dbar && t->stable && t->branch && t->runaway ? 0 : -1;
}

void vb_theory_table_free(vb_theory_table *t) {
    if (!t) return;
    free(t->phi);
    free(t->T);
    free(t->dGdT);
    free(t->omega);
    free(t->dbar);
    free(t->stable);
    free(t->branch);
    free(t->runaway);
    memset(t, 0, sizeof *t);
}

static int table_push_point(vb_theory_table *t, size_t *cap, const vb_theory_point *pt) {
    if (t->n_rows + (size_t)pt->n > *cap) {
        vb_theory_table grown = *t;
        size_t ncap = 2 * *cap + (size_t)pt->n;
#define GROW(f)                                                        \
    do {                                                               \
        void *q = realloc(grown.f, ncap * sizeof *grown.f);            \
        if (!q) return -1;                                             \
        grown.f = q;                                                   \
        t->f = q;                                                      \
    } while (0)
        GROW(phi);
        GROW(T);
        GROW(dGdT);
        GROW(omega);
        GROW(dbar);
        GROW(stable);
        GROW(branch);
        GROW(runaway);
#undef GROW
        *cap = ncap;
    }
    for (int j = 0; j < pt->n; j++) {
        size_t r = t->n_rows++;
        const vb_theory_root *q = &pt->roots[j];
        t->phi[r] = pt->phi;
        t->T[r] = q->T;
        t->dGdT[r] = q->dGdT;
        t->omega[r] = q->omega;
        t->dbar[r] = q->dbar;
        t->stable[r] = q->stability == VB_THEORY_STABLE ? 1 : (q->stability == VB_THEORY_UNSTABLE ? 0 : -1);
        t->branch[r] = j;
        t->runaway[r] = pt->runaway;
    }
    t->n_phi++;
    return 0;
}

int vb_theory_table_compute(vb_theory *th, vb_theory_table *tab, vb_err *err) {
    const vb_theory_params *p = &th->p;
    vb_err local;
    if (!err) err = &local;
    vb_err_clear(err);
    double t0 = vb_wall_time();
    memset(tab, 0, sizeof *tab);
    size_t n = vb_theory_grid_size(p), cap = 3 * n + 8;
    if (table_alloc(tab, cap)) goto oom;
    tab->T_inf_closed_max_rel = NAN;
    if (vb_theory_phi_star(th, &tab->phi_star, &tab->T_star, err)) goto fail;
    if (vb_theory_phi_c(th, &tab->phi_c, err)) goto fail;
    int star_done = !(tab->phi_star >= p->phi_min && tab->phi_star <= p->phi_max);
    double worst = 0;
    vb_theory_point pt;
    for (size_t i = 0; i < n; i++) {
        if (vb_cancel_requested()) {
            vb_err_set(err, VB_ERR_CANCEL, "theory: interrupted after %zu of %zu packing fractions", i, n);
            goto fail;
        }
        double phi = fmin(p->phi_min + (double)i * p->phi_step, p->phi_max);
        if (!star_done && tab->phi_star < phi) {
            /* the saddle-node itself: the absorbing root and the double root */
            model md = model_at(p, tab->phi_star);
            memset(&pt, 0, sizeof pt);
            pt.phi = tab->phi_star;
            pt.n = 2;
            pt.roots[0].T = 0;
            pt.roots[0].dGdT = F_eval(&md, 0);
            pt.roots[0].stability = pt.roots[0].dGdT < 0 ? VB_THEORY_STABLE : VB_THEORY_UNSTABLE;
            double xs = sqrt(tab->T_star);
            fill_root(p, &md, xs, 0, &pt.roots[1]);
            pt.roots[1].stability = VB_THEORY_MARGINAL;
            if (table_push_point(tab, &cap, &pt)) goto oom;
            star_done = 1;
        }
        if (vb_theory_roots(th, phi, &pt, err)) goto fail;
        if (table_push_point(tab, &cap, &pt)) goto oom;
        if (isinf(p->tau_s) && pt.n >= 2) {
            double Tc = vb_theory_T_inf(p, phi), Tb = pt.roots[pt.n - 1].T;
            worst = fmax(worst, fabs(Tb - Tc) / Tc);
            tab->T_inf_closed_max_rel = worst;
        }
    }
    tab->wall_s = vb_wall_time() - t0;
    return VB_OK;
oom:
    vb_err_set(err, VB_ERR_RUNTIME, "theory: out of memory for the table");
fail:
    vb_theory_table_free(tab);
    return err->code ? err->code : VB_ERR_RUNTIME;
}
