/* Accuracy study of the kinetic theory (a benchmark program, not a test; driven by
 * tools/accuracy/run.sh): run time of the full T_ss(phi) table (the paper's Fig. 3 parameters,
 * phi = 0.02:0.005:0.8) against the root-finding tolerance root_rel_tol and the smallest scan
 * cell cell_rel_width, for tau_s = inf, 100 and 10.
 * Errors: for tau_s = inf, the largest relative distance of every bracketed root from the
 * closed form eq. 8 (an independent reference); for every tau_s, the largest relative distance
 * of each (phi, branch) temperature and of phi* from the tightest setting that converges
 * (root_rel_tol 1e-15, cell_rel_width 1e-15). A setting whose solve fails is printed with
 * wall_ms = NaN and the engine's message on stderr.
 * A setting that finds a different number of roots somewhere is flagged (roots_match = 0).
 * CSV: tau_s,root_rel_tol,cell_rel_width,wall_ms,n_cells,max_rel_err_T,err_phi_star,max_rel_err_closed,roots_match
 * Usage: bench_accuracy_theory */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "vibro/common.h"
#include "vibro/theory.h"

/* Repeat a table until this much wall time has passed, for a stable per-table time. */
#define MIN_TIMING_S 0.3

typedef struct run {
    vb_theory_table tab;
    double wall_ms;
    long cells;
} run;

static int compute(double tau_s, double rtol, double cell, run *r) {
    vb_theory_params p = vb_theory_params_default();
    p.tau_s = tau_s;
    p.root_rel_tol = rtol;
    p.cell_rel_width = cell;
    vb_err err;
    vb_theory *th = vb_theory_create(&p, &err);
    if (!th) {
        fprintf(stderr, "bench_accuracy_theory: %s\n", err.msg);
        return 1;
    }
    int reps = 0;
    double t0 = vb_wall_time(), el;
    do {
        if (reps) vb_theory_table_free(&r->tab);
        if (vb_theory_table_compute(th, &r->tab, &err) != VB_OK) {
            fprintf(stderr, "bench_accuracy_theory: tau_s %g, root_rel_tol %g, cell_rel_width %g: %s\n", tau_s, rtol,
                    cell, err.msg);
            vb_theory_destroy(th);
            return 1;
        }
        reps++;
        el = vb_wall_time() - t0;
    } while (el < MIN_TIMING_S);
    r->wall_ms = 1e3 * el / reps;
    /* scan cells: the cost figure of the root search, summed over the grid */
    r->cells = 0;
    for (size_t k = 0; k < r->tab.n_rows; k++)
        if (r->tab.branch[k] == 0) {
            vb_theory_point pt;
            if (vb_theory_roots(th, r->tab.phi[k], &pt, &err) == VB_OK) r->cells += pt.n_cells;
        }
    vb_theory_destroy(th);
    return 0;
}

int main(void) {
    const double taus[] = {INFINITY, 100, 10};
    const double rtols[] = {1e-16, 1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-3};
    const double cells[] = {1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-4};
    const int nr = (int)(sizeof rtols / sizeof rtols[0]), nc = (int)(sizeof cells / sizeof cells[0]);
    printf("tau_s,root_rel_tol,cell_rel_width,wall_ms,n_cells,max_rel_err_T,err_phi_star,max_rel_err_closed,roots_match\n");
    for (int it = 0; it < 3; it++) {
        run ref;
        if (compute(taus[it], 1e-15, 1e-15, &ref)) return 1;
        for (int ic = 0; ic < nc; ic++)
            for (int ir = 0; ir < nr; ir++) {
                /* the default cell width with every tolerance, every cell width with the default tolerance */
                if (!(cells[ic] == 1e-11 || rtols[ir] == 1e-15)) continue;
                run r;
                if (compute(taus[it], rtols[ir], cells[ic], &r)) {
                    printf("%g,%g,%g,nan,0,nan,nan,nan,0\n", taus[it], rtols[ir], cells[ic]);
                    continue;
                }
                int match = r.tab.n_rows == ref.tab.n_rows;
                double emax = 0;
                for (size_t k = 0; match && k < r.tab.n_rows; k++) {
                    if (r.tab.branch[k] != ref.tab.branch[k] || fabs(r.tab.phi[k] - ref.tab.phi[k]) > 1e-9) {
                        match = 0;
                        break;
                    }
                    if (ref.tab.T[k] > 0 && ref.tab.stable[k] >= 0)
                        emax = fmax(emax, fabs(r.tab.T[k] / ref.tab.T[k] - 1));
                }
                double eps = isnan(ref.tab.phi_star) ? NAN : fabs(r.tab.phi_star - ref.tab.phi_star);
                printf("%g,%g,%g,%.4f,%ld,%.3e,%.3e,%.3e,%d\n", taus[it], rtols[ir], cells[ic], r.wall_ms, r.cells,
                       match ? emax : NAN, eps, r.tab.T_inf_closed_max_rel, match);
                fflush(stdout);
                vb_theory_table_free(&r.tab);
            }
        vb_theory_table_free(&ref.tab);
    }
    return 0;
}
