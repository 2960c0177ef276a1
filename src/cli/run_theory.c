/* Driver of the "theory" engine: the kinetic-theory table of a scene (theory.* keys) into the
 * run's HDF5 file (/tables/theory, /results) and the JSON summary.
 *
 * JSON summary keys (besides those of every engine): phi_c_mfp, phi_star, T_star (null when
 * undefined), n_rows, n_phi, rows = [{phi, T, stability, dGdT, branch, omega, dbar}] and, for
 * tau_s = inf, T_inf_closed_max_rel. When the grid holds a single phi, also T_ss (the largest
 * stable root: the active branch when there is one, else 0), T_ss_err = 0 and absorbing. */
#include <math.h>
#include <string.h>

#include "cli.h"
#include "vibro/theory.h"
#include "vibro/scene_params.h"

static const char *stability_of(long s) { return s == 1 ? "stable" : (s == 0 ? "unstable" : "marginal"); }

static int write_h5(vb_h5 *h, const vb_theory_table *t) {
    static const char *g = "tables/theory";
    char path[64];
    int fail = 0;
#define COL(name, arr, unit)                                              \
    snprintf(path, sizeof path, "%s/%s", g, name);                        \
    fail |= vb_h5_write_1d(h, path, t->arr, t->n_rows, unit)
#define COL_L(name, arr, unit)                                            \
    snprintf(path, sizeof path, "%s/%s", g, name);                        \
    fail |= vb_h5_write_1d_long(h, path, t->arr, t->n_rows, unit)
    COL("phi", phi, "-");
    COL("T", T, "m sigma^2/tau-hat^2");
    COL("dGdT", dGdT, "1/tau-hat");
    COL("omega", omega, "1/tau-hat");
    COL("dbar", dbar, "sigma/tau-hat");
    COL_L("stable", stable, "1 stable, 0 unstable, -1 marginal");
    COL_L("branch", branch, "0 = T = 0, then positive roots in increasing T");
    COL_L("runaway", runaway, "1 = T grows without bound above the largest root");
#undef COL
#undef COL_L
    fail |= vb_h5_attr_string(h, "/tables/theory", "columns", "phi T dGdT omega dbar stable branch runaway");
    fail |= vb_h5_attr_double(h, "/results", "phi_c_mfp", t->phi_c, "-");
    fail |= vb_h5_attr_double(h, "/results", "phi_star", t->phi_star, "-");
    fail |= vb_h5_attr_double(h, "/results", "T_star", t->T_star, "m sigma^2/tau-hat^2");
    fail |= vb_h5_attr_long(h, "/results", "n_rows", (long)t->n_rows);
    fail |= vb_h5_attr_long(h, "/results", "n_phi", (long)t->n_phi);
    fail |= vb_h5_attr_double(h, "/results", "T_inf_closed_max_rel", t->T_inf_closed_max_rel, "-");
    fail |= vb_h5_attr_double(h, "/results", "theory_wall_s", t->wall_s, "s");
    return fail ? -1 : 0;
}

static void fill_summary(cJSON *s, const vb_theory_table *t, const vb_scene_theory *st) {
    cJSON_AddNumberToObject(s, "phi_c_mfp", t->phi_c); /* NaN prints as null */
    cJSON_AddNumberToObject(s, "phi_star", t->phi_star);
    cJSON_AddNumberToObject(s, "T_star", t->T_star);
    cJSON_AddNumberToObject(s, "n_rows", (double)t->n_rows);
    cJSON_AddNumberToObject(s, "n_phi", (double)t->n_phi);
    if (isinf(st->tau_s)) cJSON_AddNumberToObject(s, "T_inf_closed_max_rel", t->T_inf_closed_max_rel);
    cJSON *rows = cJSON_AddArrayToObject(s, "rows");
    for (size_t r = 0; r < t->n_rows; r++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddNumberToObject(o, "phi", t->phi[r]);
        cJSON_AddNumberToObject(o, "T", t->T[r]);
        cJSON_AddStringToObject(o, "stability", stability_of(t->stable[r]));
        cJSON_AddNumberToObject(o, "dGdT", t->dGdT[r]);
        cJSON_AddNumberToObject(o, "branch", (double)t->branch[r]);
        cJSON_AddNumberToObject(o, "omega", t->omega[r]);
        cJSON_AddNumberToObject(o, "dbar", t->dbar[r]);
        if (t->runaway[r]) cJSON_AddTrueToObject(o, "runaway");
        cJSON_AddItemToArray(rows, o);
    }
    if (t->n_phi == 1 && t->n_rows > 0) {
        double T_ss = 0;
        for (size_t r = 0; r < t->n_rows; r++)
            if (t->stable[r] == 1 && t->T[r] > T_ss) T_ss = t->T[r];
        cJSON_AddNumberToObject(s, "phi", t->phi[0]);
        cJSON_AddNumberToObject(s, "T_ss", T_ss);
        cJSON_AddNumberToObject(s, "T_ss_err", 0.0);
        cJSON_AddBoolToObject(s, "absorbing", T_ss == 0);
    }
}

int vb_run_theory(const vb_scene *sc, vb_run_ctx *ctx) {
    vb_theory_params p = vb_scene_theory_params(&sc->theory);
    vb_theory *th = vb_theory_create(&p, &ctx->err);
    if (!th) return ctx->err.code ? ctx->err.code : VB_ERR_RUNTIME;
    vb_theory_table tab;
    int rc = vb_theory_table_compute(th, &tab, &ctx->err);
    vb_theory_destroy(th);
    if (rc != VB_OK) return rc;
    if (ctx->h5 && write_h5(ctx->h5, &tab) != 0) {
        vb_theory_table_free(&tab);
        return vb_err_set(&ctx->err, VB_ERR_RUNTIME, "theory: cannot write /tables/theory to the HDF5 file");
    }
    if (ctx->summary) fill_summary(ctx->summary, &tab, &sc->theory);
    if (!ctx->quiet)
        vb_log(VB_LOG_INFO, "theory: %zu rows over %zu packing fractions in %.3g s; phi_c (mean free path) = %.6g, phi* = %.6g",
               tab.n_rows, tab.n_phi, tab.wall_s, tab.phi_c, tab.phi_star);
    vb_theory_table_free(&tab);
    return VB_OK;
}
