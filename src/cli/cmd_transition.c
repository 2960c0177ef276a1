/* vibro transition: locate the absorbing transition of a scene along one key and classify its
 * order, with the protocol of transition.h; every run is a child `vibro run` of the process pool
 * (pool.h: JOBS at a time, over MPI ranks, Ctrl-C), every run's outputs stay in FILE.h5.runs/
 * (named by start, value and seed), so that the same command continues an interrupted scan. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <hdf5.h>

#include "cli.h"
#include "pool.h"
#include "transition.h"
#include "vibro/h5read.h"

static const char *tr_usage =
    "usage: vibro transition SCENE --vary KEY=A:B [--set KEY=VALUE]... [--seeds K] [--tol X]\n"
    "                        [--coarse N] [--cold KEY=VALUE]... [--max-extend M] [-j JOBS] [--mpi]\n"
    "                        [-o FILE.h5] [--force] [--json] [--quiet]\n"
    "\n"
    "Locate the absorbing transition of SCENE along KEY in [A, B] and classify its order. Every run\n"
    "is a `vibro run` process (JOBS at a time, like vibro sweep):\n"
    "  1. a coarse pass over N values (default 9), each from a hot start (the scene as given) and a\n"
    "     cold start (a small perturbation of the absorbing state), K seeds each;\n"
    "  2. refinement where the outcome (active or absorbing, by majority of the seeds) changes,\n"
    "     until the bracket is at most 2 X wide: phi_c = its midpoint +- X (hot starts), and the\n"
    "     same for cold starts;\n"
    "  3. hot and cold starts near phi_c; bistability where hot seeds survive more often than cold\n"
    "     ones (Fisher's exact test, one-sided, p < 0.05; needs K >= 4);\n"
    "  4. the order: hysteresis -> discontinuous; else the fit T_ss = c (x - x0)^0.583 (2D directed\n"
    "     percolation) to the active values nearest phi_c: x0 inside the absorbing side (below the\n"
    "     bracket by more than max(2 sigma, 2 X)) -> discontinuous (jump), else continuous.\n"
    "A run is converged when it is absorbed, or when its T_ss error is reliable (50 correlation\n"
    "times) and its two halves agree (|drift| < 3 sigma); a run still drifting is extended through\n"
    "`vibro run --resume` to twice its length, up to M times (default 3).\n"
    "\n"
    "  --vary KEY=A:B         the key and its range (e.g. cg.phi=0.05:0.3)\n"
    "  -s, --set KEY=VALUE    a fixed override for every run (repeatable)\n"
    "  --seeds K              seeds per value and start (default 4): <engine>.seed = base + 0..K-1\n"
    "  --tol X                half width of the final bracket (default 0.0025 for cg, 0.0125 for dem)\n"
    "  --coarse N             values of the coarse pass (default 9)\n"
    "  --cold KEY=VALUE       the cold start's overrides (repeatable; default cg: cg.T0 = 1e-4 T0 and\n"
    "                         cg.last_coll = inf; dem: dem.v0 = v0 / 100)\n"
    "  --T-absorb T           a run whose final temperature is below T counts as absorbed (default\n"
    "                         cg: 1e-3 T0 of the scene; dem: 0, its own dem.T_absorb decides)\n"
    "  --max-extend M         doublings of a run that has not converged (default 3)\n"
    "  -j, --jobs JOBS        runs in parallel (default: the number of cores)\n"
    "      --mpi              under mpirun: runs dealt out over the ranks (like vibro sweep --mpi)\n"
    "  -o, --out FILE.h5      the result (default <scene label>_transition.h5); the runs stay in\n"
    "                         FILE.h5.runs/, and the same command continues an interrupted scan\n"
    "  -f, --force            overwrite FILE.h5 and start FILE.h5.runs/ afresh\n"
    "      --json             print one JSON object at the end (the verdict and its evidence)\n"
    "  -q, --quiet            no progress lines\n"
    "  -h, --help             this help\n"
    "\n"
    "FILE.h5: /tables/transition (one row per run: KEY, start 0 hot / 1 cold, seed, round, status,\n"
    "T_ss, T_ss_err, absorbing, converged, t_end, extensions, wall_s), /tables/transition_values\n"
    "(per value and start: KEY, start, n_active, n, T_mean, T_err), /results (order, phi_c,\n"
    "phi_c_err, phi_c_cold, T_below, T_above, fisher_p, x0, evidence, n_runs, wall_s, status).\n"
    "Plot: /usr/bin/python3 tools/transition_plot.py FILE.h5 -o FILE.png\n"
    "Exit status: 0 done, 1 a run failed, 2 bad input (nothing run or written), 130 interrupted.\n";

#define MAX_SETS 256

typedef struct trun {
    int pt, seed_i;  /* point of the protocol and seed index */
    int ext;         /* extensions done */
    int resume;      /* next launch continues DIR/<h5> to `target` */
    double target;   /* run.duration of the next launch */
    int converged;
} trun;

typedef struct tcmd {
    const char *scene_path, *key;
    const char **sets, **cold;
    int nsets, ncold;
    double a, b, tol, duration, T_absorb;
    int seeds, coarse, max_ext, force, json, quiet, threads_per_run;
    const char *seed_key;
    long base_seed;
    char out[1024], runs[1100], h5name[1200];
    vb_pool pool;
    vb_tr tr;
    trun *r;
    vb_pool_task *tk;
    long nr, cap;
} tcmd;

static int parse_num(const char *s, double *v) {
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && *end == '\0' && errno != ERANGE ? 0 : -1;
}

static char *fmt(const char *f, ...) __attribute__((format(printf, 1, 2)));
#include <stdarg.h>
static char *fmt(const char *f, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, f);
    vsnprintf(buf, sizeof buf, f, ap);
    va_end(ap);
    return strdup(buf);
}

static char **run_argv(void *ctx, long i) {
    tcmd *c = ctx;
    const trun *r = &c->r[i];
    const vb_tr_point *p = &c->tr.pts[r->pt];
    int n = 2 * (c->nsets + c->ncold) + 40, k = 0;
    char **a = calloc((size_t)n, sizeof *a);
    if (!a) return NULL;
    a[k++] = strdup("run");
    if (r->resume) {
        a[k++] = strdup("--resume");
        a[k++] = fmt("%s/%s", c->tk[i].dir, c->h5name);
    } else {
        a[k++] = strdup(c->scene_path);
        for (int j = 0; j < c->nsets; j++) a[k++] = strdup("--set"), a[k++] = strdup(c->sets[j]);
        a[k++] = strdup("--set");
        a[k++] = fmt("%s=%.10g", c->key, p->x);
        a[k++] = strdup("--set");
        a[k++] = fmt("%s=%ld", c->seed_key, c->base_seed + r->seed_i);
        if (p->start == VB_TR_COLD)
            for (int j = 0; j < c->ncold; j++) a[k++] = strdup("--set"), a[k++] = strdup(c->cold[j]);
        a[k++] = strdup("--set");
        a[k++] = strdup("output.checkpoint=true");
        a[k++] = strdup("--set");
        a[k++] = strdup("output.trajectory=false");
        a[k++] = strdup("--set");
        a[k++] = strdup("output.hdf5=run.h5");
        /* an absorbed DEM run has its outcome: the rest of run.duration would change nothing */
        a[k++] = strdup("--set");
        a[k++] = strdup("run.stop_absorbed=true");
    }
    a[k++] = strdup("--set");
    a[k++] = fmt("run.duration=%.10g", r->target);
    if (c->threads_per_run > 0) a[k++] = strdup("--set"), a[k++] = fmt("run.threads=%d", c->threads_per_run);
    a[k++] = strdup("--json");
    a[k++] = strdup("-o");
    a[k++] = strdup(c->tk[i].dir);
    a[k++] = strdup("--quiet");
    a[k++] = strdup("--force");
    a[k] = NULL;
    for (int j = 0; j < k; j++)
        if (!a[j]) {
            for (int m = 0; m < k; m++) free(a[m]);
            free(a);
            return NULL;
        }
    /* the target of this launch, for a continuation after an interruption */
    char path[1300];
    snprintf(path, sizeof path, "%s/target.txt", c->tk[i].dir);
    vb_pool_mkdir(c->tk[i].dir);
    FILE *f = fopen(path, "w");
    if (f) {
        fprintf(f, "%.17g %d\n", r->target, r->ext);
        fclose(f);
    }
    return a;
}

static void run_describe(void *ctx, long i, char *buf, size_t len) {
    const tcmd *c = ctx;
    const trun *r = &c->r[i];
    const vb_tr_point *p = &c->tr.pts[r->pt];
    snprintf(buf, len, "%s %s=%.6g seed=%ld%s", p->start == VB_TR_HOT ? "hot" : "cold", c->key, p->x, c->base_seed + r->seed_i,
             r->ext ? " (extended)" : "");
}

static const cJSON *jget(const cJSON *o, const char *k) { return o ? cJSON_GetObjectItemCaseSensitive(o, k) : NULL; }

/* A finished run's outcome: absorbing when the engine says so, or when its final temperature
 * is below T_absorb (cg: the layer is dying, exp(-2 gamma t), but not yet provably frozen). */
static int run_absorbed(const tcmd *c, const cJSON *s) {
    if (cJSON_IsTrue(jget(s, "absorbing"))) return 1;
    double Tf = vb_pool_num(jget(s, "T_final"));
    return c->T_absorb > 0 && Tf < c->T_absorb;
}

/* A finished run's verdict on itself: absorbed, or T_ss reliable and not drifting. */
static int run_converged(const tcmd *c, const cJSON *s) {
    if (run_absorbed(c, s)) return 1;
    const cJSON *d = jget(s, "T_ss_drift");
    return cJSON_IsTrue(jget(s, "T_ss_err_converged")) && (!cJSON_IsNumber(d) || fabs(d->valuedouble) < 3.0);
}

static int add_run(tcmd *c, int pt, int seed_i) {
    if (c->nr == c->cap) {
        long cap = c->cap ? 2 * c->cap : 256;
        trun *r = realloc(c->r, (size_t)cap * sizeof *r);
        if (!r) return -1;
        c->r = r;
        vb_pool_task *t = realloc(c->tk, (size_t)cap * sizeof *t);
        if (!t) return -1;
        c->tk = t;
        c->cap = cap;
    }
    trun *r = &c->r[c->nr];
    vb_pool_task *t = &c->tk[c->nr];
    memset(r, 0, sizeof *r);
    memset(t, 0, sizeof *t);
    r->pt = pt;
    r->seed_i = seed_i;
    r->target = c->duration;
    const vb_tr_point *p = &c->tr.pts[pt];
    snprintf(t->dir, sizeof t->dir, "%s/%s_%.10g_s%ld", c->runs, p->start == VB_TR_HOT ? "hot" : "cold", p->x, c->base_seed + seed_i);
    c->nr++;
    return 0;
}

/* 1 when the results file at path holds a /checkpoint to resume from. A run interrupted in its
 * start-up (the scan's SIGINT reaching a run just launched) commits its results file without
 * one: there was no state to save. */
static int has_checkpoint(const char *path) {
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) return 0;
    int yes = vb_h5r_exists(f, "/checkpoint");
    H5Fclose(f);
    return yes;
}

/* A run found in FILE.h5.runs from an earlier invocation: finished (maybe to be extended), or
 * interrupted with a checkpoint to continue; one interrupted before it had a state (no
 * checkpoint) runs again from its start. */
static void load_earlier(tcmd *c, long i) {
    trun *r = &c->r[i];
    vb_pool_task *t = &c->tk[i];
    char path[2600];
    snprintf(path, sizeof path, "%s/target.txt", t->dir);
    FILE *f = fopen(path, "r");
    double target = NAN;
    int ext = 0;
    if (f) {
        if (fscanf(f, "%lf %d", &target, &ext) != 2) target = NAN;
        fclose(f);
    }
    if (!isfinite(target)) return;
    if (vb_pool_load_done(t)) {
        r->target = target;
        r->ext = ext;
        return;
    }
    snprintf(path, sizeof path, "%s/%s", t->dir, c->h5name);
    struct stat st;
    if (stat(path, &st) == 0 && has_checkpoint(path)) { /* interrupted: continue from its checkpoint */
        r->resume = 1;
        r->target = target;
        r->ext = ext;
    }
}

static int write_result(tcmd *c, const vb_scene *base, const vb_tr_verdict *v, const char *status, double wall, vb_err *err) {
    vb_h5 *h = vb_h5_create(c->out, 1, base, err);
    if (!h) return err->code ? err->code : VB_ERR_RUNTIME;
    size_t n = 0;
    for (long i = 0; i < c->nr; i++) n += c->tk[i].state == VB_TASK_DONE;
    double *d = malloc((n ? n : 1) * sizeof *d);
    long *l = malloc((n ? n : 1) * sizeof *l);
    int fail = !d || !l;
    char path[300];
    size_t k;
#define COL_D(name, unit, expr)                                                 \
    do {                                                                        \
        k = 0;                                                                  \
        for (long i = 0; i < c->nr; i++)                                        \
            if (c->tk[i].state == VB_TASK_DONE) d[k++] = (expr);                \
        snprintf(path, sizeof path, "tables/transition/%s", name);              \
        fail |= vb_h5_write_1d(h, path, d, n, unit);                            \
    } while (0)
#define COL_L(name, unit, expr)                                                 \
    do {                                                                        \
        k = 0;                                                                  \
        for (long i = 0; i < c->nr; i++)                                        \
            if (c->tk[i].state == VB_TASK_DONE) l[k++] = (expr);                \
        snprintf(path, sizeof path, "tables/transition/%s", name);              \
        fail |= vb_h5_write_1d_long(h, path, l, n, unit);                       \
    } while (0)
    if (!fail) {
        COL_D(c->key, NULL, c->tr.pts[c->r[i].pt].x);
        COL_L("start", "0 hot, 1 cold", c->tr.pts[c->r[i].pt].start);
        COL_L("seed", "-", c->base_seed + c->r[i].seed_i);
        COL_L("round", "-", c->tr.pts[c->r[i].pt].round);
        COL_L("status", "exit status: 0 ok", c->tk[i].status);
        COL_D("T_ss", NULL, vb_pool_num(jget(c->tk[i].summary, "T_ss")));
        COL_D("T_ss_err", NULL, vb_pool_num(jget(c->tk[i].summary, "T_ss_err")));
        COL_L("absorbing", "0/1: the engine's flag", cJSON_IsTrue(jget(c->tk[i].summary, "absorbing")));
        COL_L("absorbed", "0/1: the outcome (absorbing, or T_final < T_absorb)", run_absorbed(c, c->tk[i].summary));
        COL_D("T_final", NULL, vb_pool_num(jget(c->tk[i].summary, "T_final")));
        COL_L("converged", "0/1", c->r[i].converged);
        COL_D("T_ss_drift", "sigma", vb_pool_num(jget(c->tk[i].summary, "T_ss_drift")));
        COL_D("t_end", NULL, vb_pool_num(jget(c->tk[i].summary, "t_end")));
        COL_L("extensions", "-", c->r[i].ext);
        COL_D("wall_s", "s", vb_pool_num(jget(c->tk[i].summary, "wall_s")));
        fail |= vb_h5_attr_string(h, "/tables/transition", "key", c->key);
        fail |= vb_h5_attr_string(h, "/tables/transition", "scene", c->scene_path);
    }
#undef COL_D
#undef COL_L
    /* per value and start */
    int np = c->tr.npts;
    double *px = malloc((size_t)(np ? np : 1) * sizeof *px), *pT = malloc((size_t)(np ? np : 1) * sizeof *pT),
           *pe = malloc((size_t)(np ? np : 1) * sizeof *pe);
    long *ps = malloc((size_t)(np ? np : 1) * sizeof *ps), *pa = malloc((size_t)(np ? np : 1) * sizeof *pa),
         *pn = malloc((size_t)(np ? np : 1) * sizeof *pn);
    fail |= !px || !pT || !pe || !ps || !pa || !pn;
    if (!fail) {
        for (int i = 0; i < np; i++) {
            const vb_tr_point *p = &c->tr.pts[i];
            double s = 0, s2 = 0, se2 = 0;
            int ka = 0;
            for (int j = 0; j < p->n_done; j++) s += p->T[j], s2 += p->T[j] * p->T[j], se2 += p->T_err[j] * p->T_err[j], ka += p->active[j];
            int m = p->n_done;
            px[i] = p->x, ps[i] = p->start, pa[i] = ka, pn[i] = m;
            pT[i] = m ? s / m : NAN;
            double var = m > 1 ? fmax(0, (s2 - s * s / m) / (m - 1)) : 0;
            pe[i] = m ? sqrt(var / m + se2 / ((double)m * m)) : NAN;
        }
        snprintf(path, sizeof path, "tables/transition_values/%s", c->key);
        fail |= vb_h5_write_1d(h, path, px, (size_t)np, NULL);
        fail |= vb_h5_write_1d_long(h, "tables/transition_values/start", ps, (size_t)np, "0 hot, 1 cold");
        fail |= vb_h5_write_1d_long(h, "tables/transition_values/n_active", pa, (size_t)np, "-");
        fail |= vb_h5_write_1d_long(h, "tables/transition_values/n", pn, (size_t)np, "-");
        fail |= vb_h5_write_1d(h, "tables/transition_values/T_mean", pT, (size_t)np, NULL);
        fail |= vb_h5_write_1d(h, "tables/transition_values/T_err", pe, (size_t)np, NULL);
        fail |= vb_h5_attr_string(h, "/tables/transition_values", "key", c->key);
    }
    free(px), free(pT), free(pe), free(ps), free(pa), free(pn);
    const char *R = "/results";
    fail |= vb_h5_attr_string(h, R, "status", status);
    fail |= vb_h5_attr_string(h, R, "order", v->order);
    fail |= vb_h5_attr_string(h, R, "key", c->key);
    fail |= vb_h5_attr_double(h, R, "phi_c", v->phi_c, NULL);
    fail |= vb_h5_attr_double(h, R, "phi_c_err", v->phi_c_err, NULL);
    fail |= vb_h5_attr_double(h, R, "phi_c_cold", v->phi_c_cold, NULL);
    fail |= vb_h5_attr_double(h, R, "phi_c_cold_err", v->phi_c_cold_err, NULL);
    fail |= vb_h5_attr_double(h, R, "x_absorbing", v->x_lo, NULL);
    fail |= vb_h5_attr_double(h, R, "x_active", v->x_hi, NULL);
    fail |= vb_h5_attr_double(h, R, "T_below", v->T_below, NULL);
    fail |= vb_h5_attr_double(h, R, "T_below_err", v->T_below_err, NULL);
    fail |= vb_h5_attr_double(h, R, "T_above", v->T_above, NULL);
    fail |= vb_h5_attr_double(h, R, "T_above_err", v->T_above_err, NULL);
    fail |= vb_h5_attr_double(h, R, "fisher_p", v->fisher_p, "-");
    fail |= vb_h5_attr_double(h, R, "x_bistable", v->x_bistable, NULL);
    fail |= vb_h5_attr_long(h, R, "n_bistable", v->n_bistable);
    fail |= vb_h5_attr_double(h, R, "x0", v->x0, NULL);
    fail |= vb_h5_attr_double(h, R, "x0_err", v->x0_err, NULL);
    fail |= vb_h5_attr_double(h, R, "dp_beta", VB_TR_DP_BETA, "-");
    fail |= vb_h5_attr_double(h, R, "tol", c->tol, NULL);
    fail |= vb_h5_attr_double(h, R, "T_absorb", c->T_absorb, NULL);
    fail |= vb_h5_attr_long(h, R, "seeds", c->seeds);
    fail |= vb_h5_attr_string(h, R, "evidence", v->evidence);
    fail |= vb_h5_attr_long(h, R, "n_runs", (long)n);
    fail |= vb_h5_attr_double(h, R, "wall_s", wall, "s");
    free(d);
    free(l);
    if (fail) {
        vb_h5_abort(h);
        return vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot write the transition table", c->out);
    }
    return vb_h5_commit(h, err);
}

/* The fingerprint of a scan: what decides its runs. */
static char *fingerprint(const tcmd *c, const vb_scene *base) {
    char *scene = vb_scene_to_string(base);
    size_t len = (scene ? strlen(scene) : 0) + 4096;
    for (int i = 0; i < c->ncold; i++) len += strlen(c->cold[i]) + 2;
    char *f = malloc(len);
    if (!f) {
        free(scene);
        return NULL;
    }
    int k = snprintf(f, len, "vibro transition\nkey %s\nseed %ld\nduration %.17g\nT_absorb %.17g\nmax_extend %d\ncold", c->key,
                     c->base_seed, c->duration, c->T_absorb, c->max_ext);
    for (int i = 0; i < c->ncold; i++) k += snprintf(f + k, len - (size_t)k, " %s", c->cold[i]);
    snprintf(f + k, len - (size_t)k, "\n%s", scene ? scene : "");
    free(scene);
    return f;
}

int vb_cmd_transition(int argc, char **argv) {
    enum { O_VARY = 1000, O_SEEDS, O_JSON, O_MPI, O_TOL, O_COARSE, O_COLD, O_MAXEXT, O_TABS };
    static const struct option longopts[] = {
        {"vary", required_argument, 0, O_VARY},  {"set", required_argument, 0, 's'},     {"seeds", required_argument, 0, O_SEEDS},
        {"jobs", required_argument, 0, 'j'},     {"out", required_argument, 0, 'o'},     {"force", no_argument, 0, 'f'},
        {"json", no_argument, 0, O_JSON},        {"quiet", no_argument, 0, 'q'},         {"help", no_argument, 0, 'h'},
        {"mpi", no_argument, 0, O_MPI},          {"tol", required_argument, 0, O_TOL},   {"coarse", required_argument, 0, O_COARSE},
        {"cold", required_argument, 0, O_COLD},  {"max-extend", required_argument, 0, O_MAXEXT}, {"T-absorb", required_argument, 0, O_TABS}, {0, 0, 0, 0}};
    tcmd c;
    memset(&c, 0, sizeof c);
    c.seeds = 4;
    c.coarse = 9;
    c.max_ext = 3;
    c.tol = NAN;
    c.T_absorb = NAN;
    int prc = vb_pool_init(&c.pool, "vibro transition");
    c.sets = calloc((size_t)argc + 8, sizeof *c.sets);
    c.cold = calloc((size_t)argc + 8, sizeof *c.cold);
    char *cold_own[4] = {0};
    int bad = 0, rc = VB_ERR_INPUT, jobs_set = 0, mpi = 0, user_threads = 0;
    const char *out = NULL, *vary = NULL;
    char keybuf[128] = "";
    char *fp = NULL;
    vb_scene *base = calloc(1, sizeof *base), *sc = calloc(1, sizeof *sc);
    vb_scene_errors *errs = calloc(1, sizeof *errs);
    if (!c.sets || !c.cold || !base || !sc || !errs) {
        fprintf(stderr, "vibro transition: out of memory\n");
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    optind = 1;
    opterr = 0;
    int ch;
    double v;
    while ((ch = getopt_long(argc, argv, ":s:j:o:fqh", longopts, NULL)) != -1) {
        switch (ch) {
        case O_VARY:
            if (vary) {
                fprintf(stderr, "vibro transition: --vary %s: one key only (already --vary %s)\n", optarg, vary);
                bad = 1;
            }
            vary = optarg;
            break;
        case 's':
            c.sets[c.nsets++] = optarg;
            if (!strncmp(optarg, "run.threads=", 12)) user_threads = 1;
            break;
        case O_COLD: c.cold[c.ncold++] = optarg; break;
        case O_SEEDS:
            if (parse_num(optarg, &v) || !(v >= 1 && v <= VB_TR_MAX_SEEDS && v == floor(v))) {
                fprintf(stderr, "vibro transition: --seeds %s: must be an integer in [1, %d] (seeds per value and start)\n", optarg,
                        VB_TR_MAX_SEEDS);
                bad = 1;
            } else
                c.seeds = (int)v;
            break;
        case O_TOL:
            if (parse_num(optarg, &v) || !(v > 0 && isfinite(v))) {
                fprintf(stderr, "vibro transition: --tol %s: must be a number > 0 (half width of phi_c's bracket, in KEY's unit)\n", optarg);
                bad = 1;
            } else
                c.tol = v;
            break;
        case O_COARSE:
            if (parse_num(optarg, &v) || !(v >= 3 && v <= 1000 && v == floor(v))) {
                fprintf(stderr, "vibro transition: --coarse %s: must be an integer in [3, 1000] (values of the coarse pass)\n", optarg);
                bad = 1;
            } else
                c.coarse = (int)v;
            break;
        case O_MAXEXT:
            if (parse_num(optarg, &v) || !(v >= 0 && v <= 20 && v == floor(v))) {
                fprintf(stderr, "vibro transition: --max-extend %s: must be an integer in [0, 20] (doublings of a run)\n", optarg);
                bad = 1;
            } else
                c.max_ext = (int)v;
            break;
        case O_TABS:
            if (parse_num(optarg, &v) || !(v >= 0 && isfinite(v))) {
                fprintf(stderr, "vibro transition: --T-absorb %s: must be a number >= 0 (a temperature, in the engine's unit)\n", optarg);
                bad = 1;
            } else
                c.T_absorb = v;
            break;
        case 'j':
            if (parse_num(optarg, &v) || !(v >= 1 && v <= 4096 && v == floor(v))) {
                fprintf(stderr, "vibro transition: -j %s: must be an integer in [1, 4096] (parallel runs; this machine has %ld cores)\n", optarg,
                        c.pool.ncores);
                bad = 1;
            } else {
                c.pool.jobs = (int)v;
                jobs_set = 1;
            }
            break;
        case 'o': out = optarg; break;
        case 'f': c.force = 1; break;
        case O_JSON: c.json = 1; break;
        case O_MPI: mpi = 1; break;
        case 'q': c.quiet = 1; break;
        case 'h':
            fputs(tr_usage, stdout);
            rc = 0;
            goto done;
        case ':':
            fprintf(stderr, "vibro transition: option %s needs a value\n", argv[optind - 1]);
            bad = 1;
            break;
        default:
            fprintf(stderr, "vibro transition: %s: unknown option (see vibro transition --help)\n", argv[optind - 1]);
            bad = 1;
        }
    }
    if (argc - optind != 1) {
        fprintf(stderr, "vibro transition: %s\n", argc - optind == 0 ? "missing SCENE file" : "exactly one SCENE file expected");
        bad = 1;
    }
    if (!vary && !bad) {
        fprintf(stderr, "vibro transition: --vary KEY=A:B is required (e.g. --vary cg.phi=0.05:0.3)\n");
        bad = 1;
    }
    if (vary && !bad) {
        const char *eq = strchr(vary, '='), *colon = eq ? strchr(eq, ':') : NULL;
        char A[64] = "", B[64] = "";
        if (!eq || eq == vary || (size_t)(eq - vary) >= sizeof keybuf || !colon || strchr(colon + 1, ':') ||
            (size_t)(colon - eq - 1) >= sizeof A) {
            fprintf(stderr, "vibro transition: --vary %s: expected KEY=A:B (e.g. --vary cg.phi=0.05:0.3)\n", vary);
            bad = 1;
        } else {
            memcpy(keybuf, vary, (size_t)(eq - vary));
            memcpy(A, eq + 1, (size_t)(colon - eq - 1));
            snprintf(B, sizeof B, "%s", colon + 1);
            if (parse_num(A, &c.a) || parse_num(B, &c.b) || !(isfinite(c.a) && isfinite(c.b) && c.a < c.b)) {
                fprintf(stderr, "vibro transition: --vary %s: need two finite numbers A < B\n", vary);
                bad = 1;
            }
            c.key = keybuf;
        }
    }
    if (c.seeds < 4 && !bad && !c.quiet)
        fprintf(stderr, "vibro transition: note: with --seeds %d the bistability test cannot reach p < 0.05 (needs 4 seeds)\n", c.seeds);
    if (bad) goto usage;
    if (prc != VB_OK) {
        rc = prc;
        goto done;
    }
    c.scene_path = argv[optind];
    if (mpi) {
        rc = vb_pool_mpi_begin(&c.pool, &argc, &argv, jobs_set);
        if (rc != VB_OK) goto done;
        rc = VB_ERR_INPUT;
        if (c.pool.rank != 0) c.json = 0, c.quiet = 1;
    }

    /* the base scene, and both ends of the range from both starts: every problem at once */
    vb_scene_defaults(base, VB_ENGINE_CG);
    vb_scene_load(base, c.scene_path, errs);
    for (int i = 0; i < c.nsets; i++) vb_scene_set(base, c.sets[i], errs);
    vb_scene_validate(base, errs);
    if (errs->n) {
        for (int i = 0; i < errs->n && i < 64; i++) fprintf(stderr, "vibro transition: %s\n", errs->msg[i]);
        fprintf(stderr, "vibro transition: %d error%s in scene %s; nothing was run or written\n", errs->n, errs->n > 1 ? "s" : "", c.scene_path);
        goto done;
    }
    if (base->engine != VB_ENGINE_CG && base->engine != VB_ENGINE_DEM) {
        fprintf(stderr, "vibro transition: %s: engine must be cg or dem (a particle engine with an absorbing state)\n", c.scene_path);
        goto usage;
    }
    int is_cg = base->engine == VB_ENGINE_CG;
    c.seed_key = is_cg ? "cg.seed" : "dem.seed";
    if (!strcmp(c.key, c.seed_key) || !strcmp(c.key, "run.seed") || !strcmp(c.key, "run.duration")) {
        fprintf(stderr, "vibro transition: --vary %s: not a key to locate a transition along\n", c.key);
        goto usage;
    }
    if (!isfinite(c.tol)) c.tol = is_cg ? 0.0025 : 0.0125;
    if (!isfinite(c.T_absorb)) c.T_absorb = is_cg ? 1e-3 * base->cg.T0 : 0.0; /* dem: its own dem.T_absorb */
    if (!(2 * c.tol < c.b - c.a)) {
        fprintf(stderr, "vibro transition: --tol %g: must be below half the range (B - A = %g)\n", c.tol, c.b - c.a);
        goto usage;
    }
    if (c.ncold == 0) { /* the default cold start */
        if (is_cg) {
            cold_own[0] = fmt("cg.T0=%.10g", base->cg.T0 * 1e-4);
            cold_own[1] = strdup("cg.last_coll=inf");
        } else {
            cold_own[0] = fmt("dem.v0=%.10g", base->dem.v0 / 100);
        }
        for (int i = 0; cold_own[i]; i++) c.cold[c.ncold++] = cold_own[i];
    }
    for (int st = 0; st < 2; st++)
        for (int e = 0; e < 2; e++) {
            *sc = *base;
            memset(errs, 0, sizeof *errs);
            char as[200];
            snprintf(as, sizeof as, "%s=%.10g", c.key, e ? c.b : c.a);
            vb_scene_set(sc, as, errs);
            for (int i = 0; st && i < c.ncold; i++) vb_scene_set(sc, c.cold[i], errs);
            vb_scene_validate(sc, errs);
            if (errs->n) {
                for (int i = 0; i < errs->n && i < 64; i++)
                    fprintf(stderr, "vibro transition: %s %s: %s\n", st ? "cold start," : "", as, errs->msg[i]);
                bad = 1;
            }
        }
    if (bad) goto usage;
    c.base_seed = vb_scene_seed(base);
    c.duration = base->run.duration;
    if (c.pool.jobs > 1 && !user_threads) c.threads_per_run = (int)(c.pool.ncores / c.pool.jobs > 0 ? c.pool.ncores / c.pool.jobs : 1);
    snprintf(c.h5name, sizeof c.h5name, "run.h5"); /* every run's results file (for its extensions) */
    vb_tr_init(&c.tr, c.a, c.b, c.tol, c.seeds, c.coarse);

    /* outputs: FILE.h5 and FILE.h5.runs (continued when it holds this very scan) */
    if (out)
        snprintf(c.out, sizeof c.out, "%s", out);
    else
        snprintf(c.out, sizeof c.out, "%s_transition.h5", base->run.label[0] ? base->run.label : "vibro");
    snprintf(c.runs, sizeof c.runs, "%s.runs", c.out);
    fp = fingerprint(&c, base);
    vb_err err;
    vb_err_clear(&err);
    int out_ok = 1, continuing = 0;
    if (c.pool.rank == 0) {
        char fpath[1200];
        snprintf(fpath, sizeof fpath, "%s/scan.txt", c.runs);
        char *old = vb_pool_slurp(fpath);
        struct stat st;
        int runs_exist = stat(c.runs, &st) == 0;
        continuing = old && fp && !strcmp(old, fp) && !c.force;
        free(old);
        if (runs_exist && !continuing && !c.force) {
            fprintf(stderr, "vibro transition: %s exists and holds another scan (another scene, key, cold start or run length); use --force to start afresh\n",
                    c.runs);
            out_ok = 0;
        } else if (!continuing && vb_h5_check_path(c.out, c.force, &err) != VB_OK) {
            fprintf(stderr, "vibro transition: -o %s\n", err.msg);
            out_ok = 0;
        } else {
            if (runs_exist && !continuing) vb_pool_remove_tree(c.runs);
            FILE *f = NULL;
            if (vb_pool_mkdir(c.runs) != 0 || !(f = fopen(fpath, "w")) || fputs(fp ? fp : "", f) < 0) {
                fprintf(stderr, "vibro transition: cannot write %s: %s\n", fpath, strerror(errno));
                out_ok = 0;
            }
            if (f) fclose(f);
        }
        if (continuing && !c.quiet) fprintf(stderr, "vibro transition: continuing the scan in %s\n", c.runs);
    }
    vb_pool_bcast_int(&c.pool, &out_ok);
    if (!out_ok) goto done;
    if (c.pool.rank != 0 && vb_pool_mkdir(c.runs) != 0) {
        fprintf(stderr, "vibro transition: rank %d: cannot create %s: %s\n", c.pool.rank, c.runs, strerror(errno));
        rc = VB_ERR_RUNTIME;
        vb_pool_abort(&c.pool, VB_ERR_RUNTIME);
        goto done;
    }
    c.pool.quiet = c.quiet;
    c.pool.argv_of = run_argv;
    c.pool.describe = run_describe;
    c.pool.ctx = &c;
    vb_install_signal_handlers();
    if (!c.quiet)
        fprintf(stderr, "vibro transition: %s along %s in [%g, %g] to +- %g, %d seeds, hot and cold, %d run%s at a time%s\n", c.scene_path,
                c.key, c.a, c.b, c.tol, c.seeds, c.pool.jobs, c.pool.jobs > 1 ? "s" : "", c.pool.mpi ? " on each MPI rank" : "");

    double t0 = vb_wall_time();
    int interrupted = 0, failed = 0, n;
    long finished = 0, launched0 = 0;
    int slots = c.pool.jobs * c.pool.size;
    while (!interrupted && (n = vb_tr_next(&c.tr, slots)) != 0) {
        if (n < 0) {
            fprintf(stderr, "vibro transition: out of memory\n");
            interrupted = 1;
            break;
        }
        long first = c.nr;
        for (int p = c.tr.npts - n; p < c.tr.npts; p++)
            for (int j = 0; j < c.seeds; j++)
                if (add_run(&c, p, j) != 0) {
                    fprintf(stderr, "vibro transition: out of memory\n");
                    interrupted = 1;
                }
        if (interrupted) break;
        for (long i = first; i < c.nr; i++)
            if (vb_pool_mine(&c.pool, i)) load_earlier(&c, i);
        vb_pool_gather(&c.pool, c.tk, c.nr, 1);
        if (!c.quiet) {
            double lo, hi;
            fprintf(stderr, "vibro transition: round %d: %d value%s x %d seeds", c.tr.round, n, n > 1 ? "s" : "", c.seeds);
            (void)lo, (void)hi;
            long have = 0;
            for (long i = first; i < c.nr; i++) have += c.tk[i].state == VB_TASK_DONE;
            if (have) fprintf(stderr, " (%ld from an earlier invocation)", have);
            fputc('\n', stderr);
        }
        /* run, then extend what has not converged, until every run of the round is settled */
        while (1) {
            long pending = 0;
            for (long i = first; i < c.nr; i++) {
                trun *r = &c.r[i];
                vb_pool_task *t = &c.tk[i];
                if (t->state == VB_TASK_DONE && t->status == 0) {
                    r->converged = run_converged(&c, t->summary);
                    if (!r->converged && r->ext < c.max_ext) { /* twice as long, through its checkpoint */
                        const cJSON *te = jget(t->summary, "t_end");
                        double tend = cJSON_IsNumber(te) ? te->valuedouble : r->target;
                        r->target = 2 * (tend > r->target ? tend : r->target);
                        r->ext++;
                        r->resume = 1;
                        t->state = VB_TASK_PENDING;
                    }
                }
                pending += t->state != VB_TASK_DONE;
            }
            if (!pending) break;
            long before = finished;
            int intr = vb_pool_run(&c.pool, c.tk, c.nr, &finished, 0);
            launched0 += finished - before;
            interrupted = vb_pool_any(&c.pool, intr);
            vb_pool_gather(&c.pool, c.tk, c.nr, 1);
            if (interrupted) break;
        }
        if (interrupted) break;
        for (long i = first; i < c.nr; i++) {
            const vb_pool_task *t = &c.tk[i];
            if (t->status != 0) failed = 1;
            const cJSON *s = t->summary;
            double T = vb_pool_num(jget(s, "T_ss")), e = vb_pool_num(jget(s, "T_ss_err"));
            int dead = run_absorbed(&c, s);
            vb_tr_record(&c.tr, c.r[i].pt, c.r[i].seed_i, t->status == 0 && !dead, dead ? 0.0 : T, dead ? 0.0 : e);
        }
        if (failed) {
            fprintf(stderr, "vibro transition: a run failed (see above); the scan stops\n");
            break;
        }
    }
    double wall = vb_wall_time() - t0;
    vb_tr_verdict vd;
    vb_tr_classify(&c.tr, &vd);
    long n_runs = 0, n_unconv = 0;
    for (long i = 0; i < c.nr; i++)
        if (c.tk[i].state == VB_TASK_DONE) n_runs++, n_unconv += !c.r[i].converged;
    const char *status = interrupted ? "interrupted" : failed ? "failed" : "ok";
    if (c.pool.rank == 0) {
        rc = write_result(&c, base, &vd, status, wall, &err);
        if (rc != VB_OK) {
            fprintf(stderr, "vibro transition: %s\n", err.msg);
        } else {
            rc = interrupted ? VB_ERR_CANCEL : failed ? VB_ERR_RUNTIME : VB_OK;
            if (!c.quiet || interrupted) {
                fprintf(stderr, "vibro transition: %s%s: %s\n", status, interrupted ? " (run the same command again to continue)" : "", vd.order);
                fprintf(stderr, "vibro transition: %s\n", vd.evidence);
                if (isfinite(vd.phi_c_cold))
                    fprintf(stderr, "vibro transition: cold starts: phi_c_cold = %.5g +- %.2g\n", vd.phi_c_cold, vd.phi_c_cold_err);
                fprintf(stderr, "vibro transition: %ld runs (%ld launched by this process, %ld not converged after %d extensions) in %.1f s; %s, runs in %s\n", n_runs,
                        launched0, n_unconv, c.max_ext, wall, c.out, c.runs);
            }
        }
        if (c.json) {
            cJSON *o = cJSON_CreateObject();
            cJSON_AddStringToObject(o, "command", "transition");
            cJSON_AddStringToObject(o, "scene", c.scene_path);
            cJSON_AddStringToObject(o, "key", c.key);
            cJSON_AddStringToObject(o, "status", status);
            cJSON_AddStringToObject(o, "order", vd.order);
#define NUM(k, x) (isfinite(x) ? (void)cJSON_AddNumberToObject(o, k, x) : (void)cJSON_AddNullToObject(o, k))
            NUM("phi_c", vd.phi_c);
            NUM("phi_c_err", vd.phi_c_err);
            NUM("phi_c_cold", vd.phi_c_cold);
            NUM("phi_c_cold_err", vd.phi_c_cold_err);
            NUM("x_absorbing", vd.x_lo);
            NUM("x_active", vd.x_hi);
            NUM("T_below", vd.T_below);
            NUM("T_above", vd.T_above);
            NUM("T_above_err", vd.T_above_err);
            NUM("fisher_p", vd.fisher_p);
            NUM("x_bistable", vd.x_bistable);
            cJSON_AddNumberToObject(o, "n_bistable", vd.n_bistable);
            NUM("x0", vd.x0);
            NUM("x0_err", vd.x0_err);
#undef NUM
            cJSON_AddStringToObject(o, "evidence", vd.evidence);
            cJSON_AddNumberToObject(o, "n_runs", (double)n_runs);
            cJSON_AddNumberToObject(o, "n_runs_now", (double)launched0);
            cJSON_AddNumberToObject(o, "n_unconverged", (double)n_unconv);
            cJSON_AddNumberToObject(o, "rounds", c.tr.round);
            cJSON_AddNumberToObject(o, "wall_s", wall);
            cJSON_AddStringToObject(o, "hdf5", c.out);
            vb_json_print(o);
            cJSON_Delete(o);
        }
    }
    vb_pool_bcast_int(&c.pool, &rc);
    vb_pool_barrier(&c.pool);
    goto done;
usage:
    fprintf(stderr, "vibro transition: nothing was run or written (see vibro transition --help)\n");
    rc = VB_ERR_INPUT;
done:
    vb_pool_mpi_end(&c.pool);
    vb_pool_tasks_free(c.tk, c.nr);
    free(c.tk);
    free(c.r);
    vb_tr_free(&c.tr);
    for (int i = 0; i < 4; i++) free(cold_own[i]);
    free(fp);
    free(c.sets);
    free(c.cold);
    free(base);
    free(sc);
    free(errs);
    return rc;
}
