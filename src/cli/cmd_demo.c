/* vibro demo: run the built-in demonstration scenes and print a table of what they produced.
 * The scenes are compiled in, so the demo needs nothing but the binary. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

typedef struct demo_scene {
    const char *name;
    const char *what;
    const char *text;
} demo_scene;

/* The demo's scenes. Coarse-grained runs use the paper's Fig. 3 parameters (Delta = 0.025,
 * gamma = 0.01, alpha = 0.95): the mean-free-path estimate puts phi_c at 0.095 for tau_s = inf,
 * and the theory puts the saddle-node of tau_s = 10 at phi* = 0.19. Side-by-side panels share
 * one box size (N proportional to phi), so the two halves of a movie are drawn at one scale. */
static const demo_scene scenes[] = {
    {"theory_fig3", "kinetic theory, Fig. 3 parameters, tau_s = inf",
     "engine = \"theory\"; run = { label = \"theory_fig3\"; };"
     "theory = { phi_min = 0.02; phi_max = 0.8; phi_step = 0.01; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = \"inf\"; };"},
    {"theory_fig3_tau10", "kinetic theory, Fig. 3 parameters, tau_s = 10",
     "engine = \"theory\"; run = { label = \"theory_fig3_tau10\"; };"
     "theory = { phi_min = 0.02; phi_max = 0.8; phi_step = 0.01; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = 10.0; };"},
    {"cg_absorbing_vs_active",
     "movie: cg, same hot start below (phi = 0.04: absorbing at t = 1033) and above (phi = 0.25) phi_c",
     "engine = \"cg\"; run = { label = \"cg_absorbing_vs_active\"; duration = 1200.0; sample_dt = 1.0; seed = 11; };"
     "cg = { N = 800; phi = 0.04; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = \"inf\"; T0 = 0.05; };"
     "output = { mp4 = \"cg_absorbing_vs_active.mp4\"; still = \"cg_absorbing_vs_active.png\"; still_t = 1100.0;"
     "  frame_dt = 8.0; fps = 25.0; crf = 30; };"
     "render = { view = \"top\"; colour = \"energy\"; scale = \"log\"; cmin = 1e-6; cmax = 0.2; width = 960; height = 540; };"
     "panels = ( { name = \"cg_below_phic\"; label = \"φ = 0.04 < φc: absorbing\"; set = (\"cg.phi=0.04\", \"cg.N=800\"); },"
     "           { name = \"cg_above_phic\"; label = \"φ = 0.25 > φc: active\"; set = (\"cg.phi=0.25\", \"cg.N=5000\"); } );"},
    {"cg_continuous_vs_discontinuous",
     "movie: cg at phi = 0.15, tau_s = inf (active) against tau_s = 10 (collapses), sync colouring",
     "engine = \"cg\"; run = { label = \"cg_continuous_vs_discontinuous\"; duration = 600.0; sample_dt = 1.0; seed = 12; };"
     "cg = { N = 3000; phi = 0.15; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = \"inf\"; T0 = 0.004; };"
     "output = { mp4 = \"cg_continuous_vs_discontinuous.mp4\"; still = \"cg_continuous_vs_discontinuous.png\";"
     "  still_t = 300.0; frame_dt = 4.0; fps = 30.0; crf = 28; };"
     "render = { view = \"top\"; colour = \"sync\"; width = 960; height = 540; };"
     "panels = ( { name = \"cg_tau_inf\"; label = \"τₛ = ∞ (no synchronization)\"; set = (\"cg.tau_s=inf\"); },"
     "           { name = \"cg_tau_10\"; label = \"τₛ = 10\"; set = (\"cg.tau_s=10\"); } );"},
    /* DEM at h = 1.88, A = 0.105, real steel (E = 200 GPa, 45008 steps per drive period, free-flight
     * skipping): hot starts at phi = 0.1 reach the absorbing state within ~40 periods, at
     * phi = 0.5 they stay active. */
    {"dem_absorbing_vs_active",
     "movie: DEM, same hot start at phi = 0.1 (absorbing) and phi = 0.5 (active), energy colouring",
     "engine = \"dem\"; run = { label = \"dem_absorbing_vs_active\"; duration = 60.0; sample_dt = 0.25; seed = 13; };"
     "dem = { N = 200; phi = 0.1; h = 1.88; A = 0.105; E = 2e11; v0 = 1.0; phase = true; };"
     "output = { mp4 = \"dem_absorbing_vs_active.mp4\"; still = \"dem_absorbing_vs_active.png\"; still_t = 40.0;"
     "  frame_dt = 0.25; fps = 30.0; crf = 26; };"
     "render = { view = \"top\"; colour = \"energy\"; scale = \"log\"; cmin = 1e-5; cmax = 2.0; width = 960; height = 540; };"
     "panels = ( { name = \"dem_phi010\"; label = \"φ = 0.1: absorbing\"; set = (\"dem.phi=0.1\", \"dem.N=200\"); },"
     "           { name = \"dem_phi050\"; label = \"φ = 0.5: active\"; set = (\"dem.phi=0.5\", \"dem.N=1000\"); } );"},
    /* Synchronization at the real steel (E = 200 GPa, free-flight skipping), from the converged
     * isolated-grain map on the h = 1.63 path (docs/fig2.md): at A = 0.14 every grain locks onto
     * one period-1 orbit (c = s = 1.00), at A = 0.095 the grains bounce aperiodically (c < 0.01,
     * s at its random floor); a dilute cell (phi = 0.05) soon stops meeting (absorbing after
     * ~30-40 periods), so each grain shows its own vertical dynamics. Phases are defined once a
     * 16-period window is recorded; the locking is complete by ~80 periods. */
    {"dem_sync_vs_async_side",
     "movie: DEM side view, vertical phase: h = 1.63, A = 0.14 (synchronized) and A = 0.095 (not)",
     "engine = \"dem\"; run = { label = \"dem_sync_vs_async_side\"; duration = 160.0; sample_dt = 0.25; seed = 14; };"
     "dem = { N = 300; phi = 0.05; h = 1.63; A = 0.14; E = 2e11; v0 = 0.5; phase = true; };"
     "output = { mp4 = \"dem_sync_vs_async_side.mp4\"; still = \"dem_sync_vs_async_side.png\"; still_t = -1.0;"
     "  frame_dt = 0.25; fps = 32.0; crf = 26; };"
     "render = { view = \"side\"; colour = \"phase\"; width = 960; height = 540; };"
     "panels = ( { name = \"dem_sync_A014\"; label = \"A = 0.14: synchronized\"; set = (\"dem.A=0.14\"); },"
     "           { name = \"dem_async_A0095\"; label = \"A = 0.095: asynchronized\"; set = (\"dem.A=0.095\"); } );"},
    {"dem_sync_vs_async_top",
     "movie: the same two cells from above, coloured by vertical phase",
     "engine = \"dem\"; run = { label = \"dem_sync_vs_async_top\"; duration = 160.0; sample_dt = 0.25; seed = 14; };"
     "dem = { N = 300; phi = 0.05; h = 1.63; A = 0.14; E = 2e11; v0 = 0.5; phase = true; };"
     "output = { mp4 = \"dem_sync_vs_async_top.mp4\"; still = \"dem_sync_vs_async_top.png\"; still_t = -1.0;"
     "  frame_dt = 0.25; fps = 32.0; crf = 26; };"
     "render = { view = \"top\"; colour = \"phase\"; width = 960; height = 540; };"
     "panels = ( { name = \"dem_sync_top_A014\"; label = \"A = 0.14: synchronized\"; set = (\"dem.A=0.14\"); },"
     "           { name = \"dem_async_top_A0095\"; label = \"A = 0.095: asynchronized\"; set = (\"dem.A=0.095\"); } );"},
};

static const char *demo_usage =
    "usage: vibro demo [-o DIR] [--quality draft|paper] [--force] [--quiet] [--list]\n"
    "\n"
    "Run the built-in demonstration scenes (theory, coarse-grained and DEM runs) and print a\n"
    "table of their outputs and key numbers.\n"
    "\n"
    "  -o, --out DIR      output directory (default vibro-demo)\n"
    "      --quality Q    draft (default: about a minute on 2 cores) or paper (N x 10 cg / x 5 DEM,\n"
    "                     runs x 5 longer, 1920 x 1080 movies)\n"
    "  -f, --force        overwrite existing outputs\n"
    "  -q, --quiet        no progress output\n"
    "      --list         list the scenes and exit\n"
    "      --scene NAME   run only this scene (repeatable)\n";

/* Paper quality: N x k (in the scene and in every panel override of the N key, so the panels
 * of a movie keep one box size), run x 5 longer, movies at 1920 x 1080 and crf 20. */
static void scale_n(vb_scene *sc, const char *key, long *n, long k) {
    *n *= k;
    size_t kl = strlen(key);
    for (int p = 0; p < sc->npanels; p++)
        for (int q = 0; q < sc->panels[p].nset; q++) {
            char *set = sc->panels[p].set[q];
            if (strncmp(set, key, kl) == 0 && set[kl] == '=')
                snprintf(set + kl + 1, sizeof sc->panels[p].set[q] - kl - 1, "%ld", atol(set + kl + 1) * k);
        }
}

static int scene_for_quality(vb_scene *sc, const demo_scene *d, int paper) {
    vb_scene_errors *e = calloc(1, sizeof *e);
    vb_scene_defaults(sc, VB_ENGINE_CG);
    vb_scene_load_string(sc, d->text, d->name, e);
    if (paper && e->n == 0 && sc->engine != VB_ENGINE_THEORY) {
        if (sc->engine == VB_ENGINE_CG)
            scale_n(sc, "cg.N", &sc->cg.N, 10);
        else
            scale_n(sc, "dem.N", &sc->dem.N, 5);
        sc->run.duration *= 5;
        sc->render.width = 1920;
        sc->render.height = 1080;
        sc->output.crf = 20;
    }
    if (e->n == 0) vb_scene_validate(sc, e);
    int n = e->n;
    for (int i = 0; i < n && i < 64; i++) fprintf(stderr, "vibro demo: built-in scene %s: %s\n", d->name, e->msg[i]);
    free(e);
    return n;
}

/* A number for the table, or "-" where it does not apply (absent or non-finite). */
/* The table's first column: s cut and padded to w characters (UTF-8 code points, so that the
 * panel labels' symbols, phi and tau_s, neither break the alignment nor get cut inside a
 * character), then one space. */
static void put_col(const char *s, int w) {
    int n = 0;
    const char *c = s;
    for (; *c; c++) {
        if (((unsigned char)*c & 0xC0) == 0x80) continue;
        if (n == w) break;
        n++;
    }
    printf("%.*s%*s ", (int)(c - s), s, w - n, "");
}

static const char *cell(char *buf, size_t n, const char *fmt, double v) {
    if (isfinite(v))
        snprintf(buf, n, fmt, v);
    else
        snprintf(buf, n, "-");
    return buf;
}

static double num(cJSON *o, const char *k) {
    cJSON *v = o ? cJSON_GetObjectItem(o, k) : NULL;
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

int vb_cmd_demo(int argc, char **argv) {
    static const struct option longopts[] = {{"out", required_argument, 0, 'o'},   {"quality", required_argument, 0, 'Q'},
                                             {"force", no_argument, 0, 'f'},       {"quiet", no_argument, 0, 'q'},
                                             {"list", no_argument, 0, 'L'},        {"scene", required_argument, 0, 'S'},
                                             {"help", no_argument, 0, 'h'},        {0, 0, 0, 0}};
    vb_run_opts o = {"vibro-demo", 0, 0, 0, NULL, NULL, NULL};
    int paper = 0, list = 0, bad = 0;
    const char *only[16];
    int nonly = 0;
    optind = 1;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "o:fqh", longopts, NULL)) != -1) {
        switch (c) {
        case 'o': o.out_dir = optarg; break;
        case 'f': o.force = 1; break;
        case 'q': o.quiet = 1; break;
        case 'L': list = 1; break;
        case 'S':
            if (nonly < 16) only[nonly++] = optarg;
            break;
        case 'Q':
            if (!strcmp(optarg, "paper")) paper = 1;
            else if (!strcmp(optarg, "draft")) paper = 0;
            else {
                fprintf(stderr, "vibro demo: --quality %s: must be draft or paper\n", optarg);
                bad++;
            }
            break;
        case 'h': fputs(demo_usage, stdout); return 0;
        default:
            fprintf(stderr, "vibro demo: %s: unknown option or missing value\n", argv[optind - 1]);
            bad++;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "vibro demo: unexpected argument '%s'\n", argv[optind]);
        bad++;
    }
    int nsc = (int)(sizeof scenes / sizeof scenes[0]);
    for (int k = 0; k < nonly; k++) {
        int found = 0;
        for (int i = 0; i < nsc; i++) found |= !strcmp(only[k], scenes[i].name);
        if (!found) {
            fprintf(stderr, "vibro demo: --scene %s: no such built-in scene (see --list)\n", only[k]);
            bad++;
        }
    }
    if (bad) {
        vb_usage_short(demo_usage, "demo");
        return VB_ERR_INPUT;
    }
    if (list) {
        for (int i = 0; i < nsc; i++) printf("%-20s %s\n", scenes[i].name, scenes[i].what);
        return 0;
    }
    /* validate every scene and every output before running anything */
    vb_scene *sc = calloc((size_t)nsc, sizeof *sc);
    int *want = calloc((size_t)nsc, sizeof *want);
    for (int i = 0; i < nsc; i++) {
        want[i] = nonly == 0;
        for (int k = 0; k < nonly; k++) want[i] |= !strcmp(only[k], scenes[i].name);
        if (!want[i]) continue;
        if (scene_for_quality(&sc[i], &scenes[i], paper)) bad++;
        vb_err err;
        vb_err_clear(&err);
        if (!bad && vb_check_outputs(&sc[i], &o, &err) != VB_OK) {
            fprintf(stderr, "vibro demo: %s\n", err.msg);
            bad++;
        }
    }
    if (bad) {
        free(sc);
        free(want);
        return VB_ERR_INPUT;
    }
    vb_install_signal_handlers();
    cJSON **res = calloc((size_t)nsc, sizeof *res);
    int rcs[64] = {0}, worst = VB_OK;
    double t0 = vb_wall_time();
    for (int i = 0; i < nsc && !vb_cancel_requested(); i++) {
        if (!want[i]) continue;
        if (!o.quiet) fprintf(stderr, "vibro demo: [%d/%d] %s: %s\n", i + 1, nsc, scenes[i].name, scenes[i].what);
        rcs[i] = vb_run_scene(&sc[i], &o, &res[i]);
        if (rcs[i] != VB_OK && worst == VB_OK) worst = rcs[i];
    }
    printf("\nvibro demo (%s quality) in %s, %.0f s\n\n", paper ? "paper" : "draft", o.out_dir, vb_wall_time() - t0);
    put_col("scene", 32);
    printf("%-7s %-11s %-12s %-10s %-9s %s\n", "engine", "status", "T_ss", "T_ss_err", "absorbing", "other");
    for (int i = 0; i < nsc; i++) {
        if (!want[i]) continue;
        cJSON *panels = res[i] ? cJSON_GetObjectItem(res[i], "panels") : NULL;
        if (cJSON_IsArray(panels)) {
            cJSON *st = cJSON_GetObjectItem(res[i], "status");
            put_col(scenes[i].name, 32);
            printf("%-7s %-11s movie %s/%s.mp4\n", vb_engine_name(sc[i].engine),
                   cJSON_IsString(st) ? st->valuestring : "not run", o.out_dir, sc[i].run.label);
            cJSON *pp;
            cJSON_ArrayForEach(pp, panels) {
                cJSON *ab = cJSON_GetObjectItem(pp, "absorbing"), *lb = cJSON_GetObjectItem(pp, "label");
                char other[160];
                if (sc[i].engine == VB_ENGINE_DEM)
                    snprintf(other, sizeof other, "s=%.3g (floor %.2g) c=%.3g", num(pp, "s"), num(pp, "s_floor"), num(pp, "c"));
                else
                    snprintf(other, sizeof other, "%.3g coll/s", num(pp, "collisions_per_s"));
                printf("  ");
                put_col(cJSON_IsString(lb) ? lb->valuestring : "", 30);
                printf("%-7s %-11s %-12.5g %-10.3g %-9s %s\n", vb_engine_name(sc[i].engine), "", num(pp, "T_ss"), num(pp, "T_ss_err"),
                       cJSON_IsBool(ab) ? (cJSON_IsTrue(ab) ? "yes" : "no") : "-", other);
            }
            cJSON_Delete(res[i]);
            continue;
        }
        cJSON *r = res[i];
        cJSON *st = r ? cJSON_GetObjectItem(r, "status") : NULL;
        cJSON *ab = r ? cJSON_GetObjectItem(r, "absorbing") : NULL;
        char other[160] = "";
        char c1[32], c2[32];
        if (sc[i].engine == VB_ENGINE_THEORY)
            snprintf(other, sizeof other, "phi_c_mfp=%s phi_star=%s", cell(c1, sizeof c1, "%.4g", num(r, "phi_c_mfp")),
                     cell(c2, sizeof c2, "%.4g", num(r, "phi_star")));
        else if (sc[i].engine == VB_ENGINE_CG)
            snprintf(other, sizeof other, "%.3g coll/s", num(r, "collisions_per_s"));
        else
            snprintf(other, sizeof other, "s=%.3g  %.3g grain-steps/s", num(r, "s"), num(r, "grain_steps_per_s"));
        char t1[32], t2[32];
        put_col(scenes[i].name, 32);
        printf("%-7s %-11s %-12s %-10s %-9s %s\n", vb_engine_name(sc[i].engine),
               cJSON_IsString(st) ? st->valuestring : "not run", cell(t1, sizeof t1, "%.5g", num(r, "T_ss")),
               cell(t2, sizeof t2, "%.3g", num(r, "T_ss_err")),
               cJSON_IsBool(ab) ? (cJSON_IsTrue(ab) ? "yes" : "no") : "-", other);
        cJSON_Delete(r);
    }
    free(res);
    free(sc);
    free(want);
    return vb_cancel_requested() ? VB_ERR_CANCEL : worst;
}
