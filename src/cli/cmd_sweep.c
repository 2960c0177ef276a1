/* vibro sweep: run one scene over a grid of key values, each grid point a child
 * `vibro run SCENE --set ... --json -o <point dir> --quiet` process, JOBS at a time (the process
 * pool of pool.h, also over MPI ranks), and gather the points' JSON summaries into one HDF5 table
 * (/tables/sweep). */
#include <errno.h>
#include <fcntl.h>
#include <dirent.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "pool.h"

static const char *sweep_usage =
    "usage: vibro sweep SCENE --vary KEY=A:B:STEP|V1,V2,... [--vary ...] [--set KEY=VALUE]...\n"
    "                   [--seeds K] [-j JOBS] [-o FILE.h5] [--force] [--keep-runs] [--json] [--quiet]\n"
    "                   [--mpi]\n"
    "\n"
    "Run SCENE at every point of the grid spanned by the --vary keys (their Cartesian product,\n"
    "times K seeds), each point as a separate `vibro run` process, JOBS at a time, and collect the\n"
    "points' JSON summaries into one HDF5 table.\n"
    "\n"
    "  --vary KEY=A:B:STEP    values A, A+STEP, ... up to B (inclusive); KEY is any scene key\n"
    "  --vary KEY=V1,V2,...   an explicit list (e.g. cg.tau_s=inf,100,10)\n"
    "  -s, --set KEY=VALUE    a fixed override for every point (repeatable)\n"
    "  --seeds K              K independent seeds per point: <engine>.seed = base + 0..K-1, base =\n"
    "                         the scene's effective seed (default 1)\n"
    "  -j, --jobs JOBS        points run in parallel (default: the number of cores); when > 1 and\n"
    "                         run.threads is not set, each point gets run.threads = cores / JOBS\n"
    "  -o, --out FILE.h5      the sweep table (default <scene label>_sweep.h5)\n"
    "  -f, --force            overwrite FILE.h5 (and reuse FILE.h5.runs/)\n"
    "      --keep-runs        keep each point's outputs in FILE.h5.runs/pNNNNN/ (default: removed)\n"
    "      --json             print one JSON object at the end: the points with their summaries\n"
    "  -q, --quiet            no progress lines\n"
    "      --mpi              under mpirun: point i runs on rank i mod (ranks), JOBS at a time on\n"
    "                         each rank's node, and rank 0 gathers the summaries over MPI and\n"
    "                         writes FILE.h5 (the scene must be readable on every node; the points'\n"
    "                         own outputs stay on their node). -j then counts per rank (default:\n"
    "                         the node's cores / the ranks on it). Same table as without --mpi\n"
    "  -h, --help             this help\n"
    "\n"
    "Table /tables/sweep: one row per finished point; columns point, seed, status (the child's\n"
    "exit status: 0 ok, 1 failed), wall_s, one column per varied key (numeric values; otherwise the\n"
    "index into the attribute '<key>.values'), and one per numeric field of the points' JSON\n"
    "summaries (T_ss, T_ss_err, absorbing as 0/1, collisions_per_s, ...; NaN where a point lacks it).\n"
    "/results: status, n_points, n_done, n_failed, wall_s. The file is written atomically, also after\n"
    "Ctrl-C (then with the points that had finished and status \"interrupted\", exit status 130).\n"
    "Ctrl-Z (SIGTSTP) stops the running points with the sweep; fg or kill -CONT continues them.\n"
    "\n"
    "Example: vibro sweep scenes/fig3_cg.cfg --vary cg.phi=0.1:0.6:0.05 --vary cg.tau_s=inf,10 -j 2\n"
    "         mpirun -np 8 vibro sweep scenes/fig3_cg.cfg --vary cg.phi=0.1:0.6:0.01 --mpi\n";

#define MAX_VARY 8
#define MAX_VALUES 100000
#define MAX_POINTS 1000000

typedef struct vary {
    char key[128];
    int n;
    char **values;   /* as passed to --set */
    double *num;     /* numeric value (NaN if not a number) */
    int numeric;     /* every value is a number */
} vary;

typedef struct point {
    int idx[MAX_VARY];
    long seed;
} point;

typedef struct sweep {
    const char *scene_path;
    const char **sets;
    int nsets;
    vary v[MAX_VARY];
    int nv;
    int seeds;
    int jobs;
    int threads_per_point; /* 0 = leave run.threads alone */
    const char *seed_key;
    char out[1024];
    char runs[1100];
    int force, keep, json, quiet;
    vb_pool pool;          /* the children; under --mpi point i runs on rank i mod ranks */
    point *pts;
    vb_pool_task *tk;      /* the run of each point */
    long npts, nmine;      /* points, and those this process runs */
} sweep;

static int parse_num(const char *s, double *v) {
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && *end == '\0' && errno != ERANGE ? 0 : -1;
}

static void free_vary(vary *v) {
    for (int i = 0; i < v->n; i++) free(v->values[i]);
    free(v->values);
    free(v->num);
}

/* KEY=A:B:STEP or KEY=V1,V2,... */
static int parse_vary(const char *spec, vary *v) {
    memset(v, 0, sizeof *v);
    const char *eq = strchr(spec, '=');
    if (!eq || eq == spec || !eq[1]) {
        fprintf(stderr, "vibro sweep: --vary %s: expected KEY=A:B:STEP or KEY=V1,V2,... (e.g. --vary cg.phi=0.1:0.5:0.05)\n", spec);
        return -1;
    }
    size_t klen = (size_t)(eq - spec);
    if (klen >= sizeof v->key) {
        fprintf(stderr, "vibro sweep: --vary %s: key too long\n", spec);
        return -1;
    }
    memcpy(v->key, spec, klen);
    v->key[klen] = '\0';
    const char *rhs = eq + 1;
    if (strchr(rhs, ':')) {
        char buf[256];
        snprintf(buf, sizeof buf, "%s", rhs);
        char *c1 = strchr(buf, ':'), *c2 = c1 ? strchr(c1 + 1, ':') : NULL;
        double a, b, st;
        if (!c2 || strchr(c2 + 1, ':') || (*c1 = '\0', *c2 = '\0', parse_num(buf, &a) || parse_num(c1 + 1, &b) || parse_num(c2 + 1, &st))) {
            fprintf(stderr, "vibro sweep: --vary %s: the range must be A:B:STEP with three numbers\n", spec);
            return -1;
        }
        if (!(isfinite(a) && isfinite(b) && b >= a && st > 0 && isfinite(st))) {
            fprintf(stderr, "vibro sweep: --vary %s: need finite A <= B and STEP > 0 (got A = %g, B = %g, STEP = %g)\n", spec, a, b, st);
            return -1;
        }
        double nd = floor((b - a) / st + 1e-9) + 1;
        if (nd > MAX_VALUES) {
            fprintf(stderr, "vibro sweep: --vary %s: %.0f values; at most %d allowed\n", spec, nd, MAX_VALUES);
            return -1;
        }
        v->n = (int)nd;
        v->values = calloc((size_t)v->n, sizeof *v->values);
        v->num = calloc((size_t)v->n, sizeof *v->num);
        if (!v->values || !v->num) return -1;
        for (int i = 0; i < v->n; i++) {
            double x = fmin(a + i * st, b);
            char tmp[64];
            snprintf(tmp, sizeof tmp, "%.12g", x);
            v->values[i] = strdup(tmp);
            v->num[i] = strtod(tmp, NULL);
        }
        v->numeric = 1;
        return 0;
    }
    int n = 1;
    for (const char *p = rhs; *p; p++) n += *p == ',';
    if (n > MAX_VALUES) {
        fprintf(stderr, "vibro sweep: --vary %s: more than %d values\n", spec, MAX_VALUES);
        return -1;
    }
    v->values = calloc((size_t)n, sizeof *v->values);
    v->num = calloc((size_t)n, sizeof *v->num);
    if (!v->values || !v->num) return -1;
    v->numeric = 1;
    const char *p = rhs;
    for (int i = 0; i < n; i++) {
        const char *c = strchr(p, ',');
        size_t len = c ? (size_t)(c - p) : strlen(p);
        if (len == 0) {
            fprintf(stderr, "vibro sweep: --vary %s: empty value in the list\n", spec);
            v->n = i;
            return -1;
        }
        v->values[i] = strndup(p, len);
        v->n = i + 1;
        if (parse_num(v->values[i], &v->num[i]) != 0) {
            v->num[i] = NAN;
            v->numeric = 0;
        }
        p = c ? c + 1 : p + len;
    }
    return 0;
}

/* Point p's --set assignments: fixed ones first, then the varied keys, seed, threads. */
static int point_sets(const sweep *s, const point *p, char ***out) {
    int n = s->nsets + s->nv + 2, k = 0;
    char **a = calloc((size_t)n, sizeof *a);
    if (!a) return -1;
    for (int i = 0; i < s->nsets; i++) a[k++] = strdup(s->sets[i]);
    for (int i = 0; i < s->nv; i++) {
        size_t len = strlen(s->v[i].key) + strlen(s->v[i].values[p->idx[i]]) + 2;
        a[k] = malloc(len);
        if (a[k]) snprintf(a[k], len, "%s=%s", s->v[i].key, s->v[i].values[p->idx[i]]);
        k++;
    }
    char buf[256];
    snprintf(buf, sizeof buf, "%s=%ld", s->seed_key, p->seed);
    a[k++] = strdup(buf);
    if (s->threads_per_point > 0) {
        snprintf(buf, sizeof buf, "run.threads=%d", s->threads_per_point);
        a[k++] = strdup(buf);
    }
    for (int i = 0; i < k; i++)
        if (!a[i]) return -1;
    *out = a;
    return k;
}

static void free_sets(char **a, int n) {
    for (int i = 0; i < n; i++) free(a[i]);
    free(a);
}

static void describe_point(const sweep *s, const point *p, char *buf, size_t len) {
    size_t off = 0;
    buf[0] = '\0';
    for (int i = 0; i < s->nv && off < len; i++)
        off += (size_t)snprintf(buf + off, len - off, "%s%s=%s", i ? " " : "", s->v[i].key, s->v[i].values[p->idx[i]]);
    if (off < len) snprintf(buf + off, len - off, " seed=%ld", p->seed);
}

/* Validate every point's scene in this process before running anything. */
static int validate_points(const sweep *s, const vb_scene *base) {
    int bad = 0;
    vb_scene_errors *e = calloc(1, sizeof *e);
    vb_scene *sc = malloc(sizeof *sc);
    if (!e || !sc) {
        free(e);
        free(sc);
        return -1;
    }
    for (long i = 0; i < s->npts && bad < 20; i++) {
        char **a;
        int n = point_sets(s, &s->pts[i], &a);
        if (n < 0) {
            bad++;
            break;
        }
        *sc = *base;
        memset(e, 0, sizeof *e);
        for (int k = s->nsets; k < n; k++) vb_scene_set(sc, a[k], e);
        vb_scene_validate(sc, e);
        if (e->n) {
            char d[512];
            describe_point(s, &s->pts[i], d, sizeof d);
            for (int k = 0; k < e->n && k < 64; k++) fprintf(stderr, "vibro sweep: point %ld (%s): %s\n", i, d, e->msg[k]);
            bad++;
        }
        free_sets(a, n);
    }
    free(e);
    free(sc);
    return bad ? -1 : 0;
}

/* The child's arguments: run SCENE (--set X)* --json -o DIR --quiet [--force]. */
static char **point_argv(void *ctx, long i) {
    const sweep *s = ctx;
    char **sets;
    int n = point_sets(s, &s->pts[i], &sets);
    if (n < 0) return NULL;
    char **a = calloc((size_t)(2 * n + 10), sizeof *a);
    if (!a) {
        free_sets(sets, n);
        return NULL;
    }
    int k = 0;
    a[k++] = strdup("run");
    a[k++] = strdup(s->scene_path);
    for (int j = 0; j < n; j++) {
        a[k++] = strdup("--set");
        a[k++] = sets[j];
    }
    free(sets);
    a[k++] = strdup("--json");
    a[k++] = strdup("-o");
    a[k++] = strdup(s->tk[i].dir);
    a[k++] = strdup("--quiet");
    if (s->force) a[k++] = strdup("--force");
    a[k] = NULL;
    for (int j = 0; j < k; j++)
        if (!a[j]) {
            for (int m = 0; m < k; m++) free(a[m]);
            free(a);
            return NULL;
        }
    return a;
}

static void point_describe(void *ctx, long i, char *buf, size_t len) {
    const sweep *s = ctx;
    describe_point(s, &s->pts[i], buf, len);
}

static void remove_runs(const sweep *s) {
    for (long i = 0; i < s->npts; i++) {
        if (s->tk[i].state == VB_TASK_PENDING) continue;
        vb_pool_remove_tree(s->tk[i].dir);
    }
    rmdir(s->runs); /* only if empty */
}

/* Columns: union of the numeric / boolean summary keys, in order of first appearance. */
static int collect_keys(const sweep *s, char ***keys_out) {
    char **keys = NULL;
    int nk = 0, cap = 0;
    for (long i = 0; i < s->npts; i++) {
        const cJSON *sum = s->tk[i].summary, *it;
        if (s->tk[i].state != VB_TASK_DONE || !sum) continue;
        cJSON_ArrayForEach(it, sum) {
            if (!(cJSON_IsNumber(it) || cJSON_IsBool(it) || cJSON_IsNull(it)) || !it->string) continue;
            if (!strcmp(it->string, "seed") || !strcmp(it->string, "wall_s")) continue; /* own columns */
            int seen = 0;
            for (int k = 0; k < nk && !seen; k++) seen = !strcmp(keys[k], it->string);
            for (int v = 0; v < s->nv && !seen; v++) seen = !strcmp(s->v[v].key, it->string);
            if (seen) continue;
            if (nk == cap) {
                cap = cap ? 2 * cap : 16;
                char **nkeys = realloc(keys, (size_t)cap * sizeof *nkeys);
                if (!nkeys) break;
                keys = nkeys;
            }
            keys[nk++] = strdup(it->string);
        }
    }
    *keys_out = keys;
    return nk;
}

static int write_table(const sweep *s, const vb_scene *base, int interrupted, double wall, long n_done, long n_failed, vb_err *err) {
    vb_h5 *h = vb_h5_create(s->out, s->force, base, err);
    if (!h) return err->code ? err->code : VB_ERR_RUNTIME;
    long nrows = 0;
    for (long i = 0; i < s->npts; i++) nrows += s->tk[i].state == VB_TASK_DONE;
    size_t nr = (size_t)nrows;
    double *col = malloc((nr ? nr : 1) * sizeof *col);
    long *lcol = malloc((nr ? nr : 1) * sizeof *lcol);
    char **keys = NULL;
    int nk = collect_keys(s, &keys);
    int fail = !col || !lcol;
    char path[512];
    long r;
#define ROWS_L(expr)                                                         \
    do {                                                                     \
        r = 0;                                                               \
        for (long i = 0; i < s->npts; i++)                                   \
            if (s->tk[i].state == VB_TASK_DONE) lcol[r++] = (expr);                    \
    } while (0)
#define ROWS_D(expr)                                                         \
    do {                                                                     \
        r = 0;                                                               \
        for (long i = 0; i < s->npts; i++)                                   \
            if (s->tk[i].state == VB_TASK_DONE) col[r++] = (expr);                     \
    } while (0)
    if (!fail) {
        ROWS_L(i);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/point", lcol, nr, "grid point index");
        ROWS_L(s->pts[i].seed);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/seed", lcol, nr, "-");
        ROWS_L(s->tk[i].status);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/status", lcol, nr, "exit status: 0 ok, 1 failed");
        ROWS_D(s->tk[i].wall);
        fail |= vb_h5_write_1d(h, "tables/sweep/wall_s", col, nr, "s");
        for (int v = 0; v < s->nv; v++) {
            snprintf(path, sizeof path, "tables/sweep/%s", s->v[v].key);
            if (s->v[v].numeric) {
                ROWS_D(s->v[v].num[s->pts[i].idx[v]]);
                fail |= vb_h5_write_1d(h, path, col, nr, vb_scene_key_unit(base, s->v[v].key));
            } else {
                ROWS_L(s->pts[i].idx[v]);
                fail |= vb_h5_write_1d_long(h, path, lcol, nr, "index into the attribute <key>.values");
                size_t len = 1;
                for (int k = 0; k < s->v[v].n; k++) len += strlen(s->v[v].values[k]) + 1;
                char *list = calloc(len, 1);
                if (list) {
                    for (int k = 0; k < s->v[v].n; k++) {
                        if (k) strcat(list, ",");
                        strcat(list, s->v[v].values[k]);
                    }
                    char an[200];
                    snprintf(an, sizeof an, "%s.values", s->v[v].key);
                    fail |= vb_h5_attr_string(h, "/tables/sweep", an, list);
                    free(list);
                }
            }
        }
        for (int k = 0; k < nk; k++) {
            ROWS_D(s->tk[i].summary ? vb_pool_num(cJSON_GetObjectItemCaseSensitive(s->tk[i].summary, keys[k])) : NAN);
            snprintf(path, sizeof path, "tables/sweep/%s", keys[k]);
            fail |= vb_h5_write_1d(h, path, col, nr, vb_summary_unit(base->engine, keys[k]));
        }
        /* the grid itself, for readers */
        char vk[1024] = "";
        for (int v = 0; v < s->nv; v++) {
            strncat(vk, v ? " " : "", sizeof vk - strlen(vk) - 1);
            strncat(vk, s->v[v].key, sizeof vk - strlen(vk) - 1);
        }
        fail |= vb_h5_attr_string(h, "/tables/sweep", "varied", vk);
        fail |= vb_h5_attr_string(h, "/tables/sweep", "scene", s->scene_path);
        fail |= vb_h5_attr_long(h, "/tables/sweep", "seeds", s->seeds);
    }
#undef ROWS_L
#undef ROWS_D
    fail |= vb_h5_attr_string(h, "/results", "status", interrupted ? "interrupted" : (n_failed ? "failed" : "ok"));
    fail |= vb_h5_attr_long(h, "/results", "n_points", s->npts);
    fail |= vb_h5_attr_long(h, "/results", "n_done", n_done);
    fail |= vb_h5_attr_long(h, "/results", "n_failed", n_failed);
    fail |= vb_h5_attr_double(h, "/results", "wall_s", wall, "s");
    for (int k = 0; k < nk; k++) free(keys[k]);
    free(keys);
    free(col);
    free(lcol);
    if (fail) {
        vb_h5_abort(h);
        return vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot write the sweep table", s->out);
    }
    return vb_h5_commit(h, err);
}

static void print_json(const sweep *s, int interrupted, double wall, long n_done, long n_failed) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "command", "sweep");
    cJSON_AddStringToObject(o, "scene", s->scene_path);
    cJSON_AddStringToObject(o, "status", interrupted ? "interrupted" : (n_failed ? "failed" : "ok"));
    cJSON_AddNumberToObject(o, "n_points", (double)s->npts);
    cJSON_AddNumberToObject(o, "n_done", (double)n_done);
    cJSON_AddNumberToObject(o, "n_failed", (double)n_failed);
    cJSON_AddNumberToObject(o, "wall_s", wall);
    cJSON_AddStringToObject(o, "hdf5", s->out);
    cJSON *arr = cJSON_AddArrayToObject(o, "points");
    for (long i = 0; i < s->npts; i++) {
        const point *p = &s->pts[i];
        const vb_pool_task *t = &s->tk[i];
        if (t->state != VB_TASK_DONE) continue;
        cJSON *q = cJSON_CreateObject();
        cJSON_AddNumberToObject(q, "point", (double)i);
        for (int v = 0; v < s->nv; v++) {
            if (s->v[v].numeric && isfinite(s->v[v].num[p->idx[v]]))
                cJSON_AddNumberToObject(q, s->v[v].key, s->v[v].num[p->idx[v]]);
            else
                cJSON_AddStringToObject(q, s->v[v].key, s->v[v].values[p->idx[v]]);
        }
        cJSON_AddNumberToObject(q, "seed", (double)p->seed);
        cJSON_AddNumberToObject(q, "status", t->status);
        if (t->summary) cJSON_AddItemToObject(q, "summary", cJSON_Duplicate(t->summary, 1));
        cJSON_AddItemToArray(arr, q);
    }
    vb_json_print(o);
    cJSON_Delete(o);
}

int vb_cmd_sweep(int argc, char **argv) {
    enum { O_VARY = 1000, O_SEEDS, O_JSON, O_KEEP, O_MPI };
    static const struct option longopts[] = {
        {"vary", required_argument, 0, O_VARY}, {"set", required_argument, 0, 's'},
        {"seeds", required_argument, 0, O_SEEDS}, {"jobs", required_argument, 0, 'j'},
        {"out", required_argument, 0, 'o'},     {"force", no_argument, 0, 'f'},
        {"keep-runs", no_argument, 0, O_KEEP},  {"json", no_argument, 0, O_JSON},
        {"quiet", no_argument, 0, 'q'},         {"help", no_argument, 0, 'h'},
        {"mpi", no_argument, 0, O_MPI},         {0, 0, 0, 0}};
    sweep s;
    memset(&s, 0, sizeof s);
    s.seeds = 1;
    int prc = vb_pool_init(&s.pool, "vibro sweep");
    long ncores = s.pool.ncores;
    s.jobs = (int)ncores;
    s.sets = calloc((size_t)argc + 1, sizeof *s.sets);
    const char *out = NULL;
    int bad = 0, rc = VB_ERR_INPUT, user_threads = 0, jobs_set = 0, mpi = 0;
    vb_scene *base = calloc(1, sizeof *base);
    vb_scene_errors *errs = calloc(1, sizeof *errs);
    if (!s.sets || !base || !errs) {
        fprintf(stderr, "vibro sweep: out of memory\n");
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    optind = 1;
    opterr = 0;
    int c;
    double v;
    while ((c = getopt_long(argc, argv, ":s:j:o:fqh", longopts, NULL)) != -1) {
        switch (c) {
        case O_VARY:
            if (s.nv == MAX_VARY) {
                fprintf(stderr, "vibro sweep: --vary %s: at most %d keys can be varied\n", optarg, MAX_VARY);
                bad = 1;
            } else if (parse_vary(optarg, &s.v[s.nv]) != 0) {
                free_vary(&s.v[s.nv]);
                bad = 1;
            } else {
                for (int k = 0; k < s.nv; k++)
                    if (!strcmp(s.v[k].key, s.v[s.nv].key)) {
                        fprintf(stderr, "vibro sweep: --vary %s: key %s is varied twice\n", optarg, s.v[k].key);
                        bad = 1;
                    }
                if (!strcmp(s.v[s.nv].key, "run.threads")) user_threads = 1;
                s.nv++;
            }
            break;
        case 's':
            s.sets[s.nsets++] = optarg;
            if (!strncmp(optarg, "run.threads=", 12)) user_threads = 1;
            break;
        case O_SEEDS:
            if (parse_num(optarg, &v) || !(v >= 1 && v <= 100000 && v == floor(v))) {
                fprintf(stderr, "vibro sweep: --seeds %s: must be an integer in [1, 100000] (seeds per point)\n", optarg);
                bad = 1;
            } else {
                s.seeds = (int)v;
            }
            break;
        case 'j':
            if (parse_num(optarg, &v) || !(v >= 1 && v <= 4096 && v == floor(v))) {
                fprintf(stderr, "vibro sweep: -j %s: must be an integer in [1, 4096] (parallel points; this machine has %ld cores)\n",
                        optarg, ncores);
                bad = 1;
            } else {
                s.jobs = (int)v;
                jobs_set = 1;
            }
            break;
        case 'o': out = optarg; break;
        case 'f': s.force = 1; break;
        case O_KEEP: s.keep = 1; break;
        case O_JSON: s.json = 1; break;
        case O_MPI: mpi = 1; break;
        case 'q': s.quiet = 1; break;
        case 'h':
            fputs(sweep_usage, stdout);
            rc = 0;
            goto done;
        case ':':
            fprintf(stderr, "vibro sweep: option %s needs a value\n", argv[optind - 1]);
            bad = 1;
            break;
        default:
            fprintf(stderr, "vibro sweep: %s: unknown option (see vibro sweep --help)\n", argv[optind - 1]);
            bad = 1;
        }
    }
    if (argc - optind != 1) {
        fprintf(stderr, "vibro sweep: %s\n", argc - optind == 0 ? "missing SCENE file" : "exactly one SCENE file expected");
        bad = 1;
    }
    if (s.nv == 0 && s.seeds == 1 && !bad) {
        fprintf(stderr, "vibro sweep: nothing to sweep: give at least one --vary KEY=... or --seeds K > 1\n");
        bad = 1;
    }
    if (bad) goto usage;
    s.scene_path = argv[optind];
    if (prc != VB_OK) {
        rc = prc;
        goto done;
    }
    s.pool.jobs = s.jobs;
    if (mpi) {
        rc = vb_pool_mpi_begin(&s.pool, &argc, &argv, jobs_set);
        if (rc != VB_OK) goto done;
        rc = VB_ERR_INPUT;
        ncores = s.pool.ncores;
        s.jobs = s.pool.jobs;
        if (s.pool.rank != 0) s.json = 0; /* rank 0 speaks for the sweep */
    }

    /* the base scene: file + fixed overrides; every problem reported at once */
    vb_scene_defaults(base, VB_ENGINE_CG);
    vb_scene_load(base, s.scene_path, errs);
    for (int i = 0; i < s.nsets; i++) vb_scene_set(base, s.sets[i], errs);
    vb_scene_validate(base, errs);
    if (errs->n) {
        for (int i = 0; i < errs->n && i < 64; i++) fprintf(stderr, "vibro sweep: %s\n", errs->msg[i]);
        fprintf(stderr, "vibro sweep: %d error%s in scene %s; nothing was run or written\n", errs->n, errs->n > 1 ? "s" : "", s.scene_path);
        goto done;
    }
    s.seed_key = base->engine == VB_ENGINE_CG ? "cg.seed" : base->engine == VB_ENGINE_DEM ? "dem.seed" : "run.seed";
    for (int k = 0; k < s.nv; k++)
        if (!strcmp(s.v[k].key, s.seed_key) || !strcmp(s.v[k].key, "run.seed")) {
            if (s.seeds > 1) {
                fprintf(stderr, "vibro sweep: --vary %s together with --seeds %d: choose one way to set seeds\n", s.v[k].key, s.seeds);
                bad = 1;
            }
            s.seed_key = s.v[k].key; /* the varied value wins; the seed set below repeats it */
        }
    if (bad) goto usage;
    if (s.jobs > 1 && !user_threads) s.threads_per_point = (int)(ncores / s.jobs > 0 ? ncores / s.jobs : 1);

    /* the grid */
    double np = s.seeds;
    for (int k = 0; k < s.nv; k++) np *= s.v[k].n;
    if (np > MAX_POINTS) {
        fprintf(stderr, "vibro sweep: %.0f grid points; at most %d allowed\n", np, MAX_POINTS);
        goto done;
    }
    s.npts = (long)np;
    s.pts = calloc((size_t)s.npts, sizeof *s.pts);
    s.tk = calloc((size_t)s.npts, sizeof *s.tk);
    if (!s.pts || !s.tk) {
        fprintf(stderr, "vibro sweep: out of memory for %ld points\n", s.npts);
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    long base_seed = vb_scene_seed(base);
    for (long i = 0; i < s.npts; i++) {
        long r = i;
        point *p = &s.pts[i];
        int sd = (int)(r % s.seeds);
        r /= s.seeds;
        for (int k = s.nv - 1; k >= 0; k--) {
            p->idx[k] = (int)(r % s.v[k].n);
            r /= s.v[k].n;
        }
        p->seed = base_seed + sd;
        for (int k = 0; k < s.nv; k++) /* a varied seed key: repeat its value */
            if (!strcmp(s.v[k].key, s.seed_key)) p->seed = (long)s.v[k].num[p->idx[k]];
    }
    if (validate_points(&s, base) != 0) {
        fprintf(stderr, "vibro sweep: invalid grid points; nothing was run or written\n");
        goto done;
    }

    /* outputs */
    if (out)
        snprintf(s.out, sizeof s.out, "%s", out);
    else
        snprintf(s.out, sizeof s.out, "%s_sweep.h5", base->run.label[0] ? base->run.label : "vibro");
    vb_err err;
    vb_err_clear(&err);
    snprintf(s.runs, sizeof s.runs, "%s.runs", s.out);
    int out_ok = 1;
    if (s.pool.rank == 0) { /* with --mpi, rank 0 writes the table: it alone checks the paths */
        struct stat st;
        if (vb_h5_check_path(s.out, s.force, &err) != VB_OK) {
            fprintf(stderr, "vibro sweep: -o %s\n", err.msg);
            out_ok = 0;
        } else if (stat(s.runs, &st) == 0 && !s.force) {
            fprintf(stderr, "vibro sweep: %s exists (outputs of an earlier sweep); use --force to reuse it\n", s.runs);
            out_ok = 0;
        } else if (vb_pool_mkdir(s.runs) != 0) {
            fprintf(stderr, "vibro sweep: cannot create %s: %s\n", s.runs, strerror(errno));
            out_ok = 0;
        }
    }
    vb_pool_bcast_int(&s.pool, &out_ok);
    if (!out_ok) goto done;
    if (s.pool.rank != 0 && vb_pool_mkdir(s.runs) != 0) { /* (a node without rank 0's file system) */
        fprintf(stderr, "vibro sweep: rank %d: cannot create %s: %s\n", s.pool.rank, s.runs, strerror(errno));
        rc = VB_ERR_RUNTIME;
        vb_pool_abort(&s.pool, VB_ERR_RUNTIME);
        goto done;
    }
    for (long i = 0; i < s.npts; i++) snprintf(s.tk[i].dir, sizeof s.tk[i].dir, "%s/p%05ld", s.runs, i);
    s.pool.quiet = s.quiet;
    s.pool.argv_of = point_argv;
    s.pool.describe = point_describe;
    s.pool.ctx = &s;
    vb_install_signal_handlers();
    for (long i = 0; i < s.npts; i++) s.nmine += vb_pool_mine(&s.pool, i);
    if (!s.quiet && s.pool.rank == 0) {
        if (s.pool.mpi)
            fprintf(stderr, "vibro sweep: %ld point%s of %s over %d MPI ranks, %d at a time on each\n", s.npts,
                    s.npts > 1 ? "s" : "", s.scene_path, s.pool.size, s.jobs);
        else
            fprintf(stderr, "vibro sweep: %ld point%s of %s, %d at a time\n", s.npts, s.npts > 1 ? "s" : "", s.scene_path, s.jobs);
    }
    double t0 = vb_wall_time();
    long n_done = 0, n_failed = 0, n_fin = 0;
    int interrupted = vb_pool_run(&s.pool, s.tk, s.npts, &n_fin, s.nmine);
    interrupted = vb_pool_any(&s.pool, interrupted);
    if (vb_pool_gather(&s.pool, s.tk, s.npts, 0) != 0 && s.pool.rank == 0) {
        fprintf(stderr, "vibro sweep: out of memory gathering the points' summaries\n");
        interrupted = 1;
    }
    for (long i = 0; i < s.npts; i++)
        if (s.tk[i].state == VB_TASK_DONE) {
            if (s.tk[i].status == 0)
                n_done++;
            else
                n_failed++;
        }
    double wall = vb_wall_time() - t0;
    if (s.pool.rank != 0) { /* rank 0 writes the table and speaks for the sweep */
        if (!s.keep) remove_runs(&s);
        vb_pool_bcast_int(&s.pool, &rc);
        vb_pool_barrier(&s.pool);
        goto done;
    }
    rc = write_table(&s, base, interrupted, wall, n_done, n_failed, &err);
    if (rc != VB_OK) {
        fprintf(stderr, "vibro sweep: %s\n", err.msg);
    } else {
        if (!s.quiet)
            fprintf(stderr, "vibro sweep: %ld ok, %ld failed%s of %ld points in %.1f s; table in %s%s%s\n", n_done, n_failed,
                    interrupted ? ", interrupted," : "", s.npts, wall, s.out, s.keep ? ", runs in " : "", s.keep ? s.runs : "");
        rc = interrupted ? VB_ERR_CANCEL : (n_failed ? VB_ERR_RUNTIME : VB_OK);
    }
    if (s.json) print_json(&s, interrupted, wall, n_done, n_failed);
    /* every rank returns the sweep's status; once the others have removed their points'
     * outputs, rank 0 removes the rest and the runs directory */
    vb_pool_bcast_int(&s.pool, &rc);
    vb_pool_barrier(&s.pool);
    if (!s.keep) remove_runs(&s);
    goto done;
usage:
    fprintf(stderr, "vibro sweep: nothing was run or written (see vibro sweep --help)\n");
    rc = VB_ERR_INPUT;
done:
    vb_pool_mpi_end(&s.pool);
    vb_pool_tasks_free(s.tk, s.npts);
    free(s.tk);
    free(s.pts);
    for (int k = 0; k < s.nv; k++) free_vary(&s.v[k]);
    free(s.sets);
    free(base);
    free(errs);
    return rc;
}
