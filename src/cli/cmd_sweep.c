/* vibro sweep: run one scene over a grid of key values, each grid point a child
 * `vibro run SCENE --set ... --json -o <point dir> --quiet` process, JOBS at a time, and gather
 * the points' JSON summaries into one HDF5 table (/tables/sweep).
 *
 * Why child processes: every point is an independent run with its own outputs, signals and
 * exit status; a crash or a runaway point cannot corrupt the others, and the parent only
 * schedules and collects. Children get their own process group (a terminal Ctrl-C reaches only
 * the parent, which then stops them with one SIGTERM so that each saves and exits 130) and die
 * with the parent (PR_SET_PDEATHSIG). */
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
#ifdef VIBRO_HAVE_MPI
#include <mpi.h>
#endif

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
    "\n"
    "Example: vibro sweep scenes/fig3_cg.cfg --vary cg.phi=0.1:0.6:0.05 --vary cg.tau_s=inf,10 -j 2\n"
    "         mpirun -np 8 vibro sweep scenes/fig3_cg.cfg --vary cg.phi=0.1:0.6:0.01 --mpi\n";

#define MAX_VARY 8
#define MAX_VALUES 100000
#define MAX_POINTS 1000000
/* After SIGTERM, children get this long to save before SIGKILL, s. */
#define KILL_GRACE_S 30.0
/* Scheduler poll interval, s. */
#define POLL_S 0.02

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
    pid_t pid;
    int state;       /* 0 pending, 1 running, 2 finished, 3 interrupted */
    int status;      /* child's exit status */
    double t0, wall;
    cJSON *summary;  /* child's JSON summary, or NULL */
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
    char exe[4096];
    int force, keep, json, quiet;
    int mpi, rank, size;   /* --mpi: this rank of size; points i with i % size == rank are ours */
    point *pts;
    long npts, nmine;      /* points, and those this process runs */
} sweep;

/* Point i belongs to this process (always without --mpi). */
static int point_is_mine(const sweep *s, long i) { return !s->mpi || i % s->size == s->rank; }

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

static int mkdir_one(const char *d) { return mkdir(d, 0777) == 0 || errno == EEXIST ? 0 : -1; }

static void point_dir(const sweep *s, long i, char *buf, size_t len) { snprintf(buf, len, "%s/p%05ld", s->runs, i); }

static pid_t launch(const sweep *s, long i) {
    point *p = &s->pts[i];
    char dir[1200], fo[1300], fe[1300];
    point_dir(s, i, dir, sizeof dir);
    if (mkdir_one(dir) != 0) {
        fprintf(stderr, "vibro sweep: cannot create %s: %s\n", dir, strerror(errno));
        return -1;
    }
    snprintf(fo, sizeof fo, "%s/summary.json", dir);
    snprintf(fe, sizeof fe, "%s/stderr.log", dir);
    char **sets;
    int n = point_sets(s, p, &sets);
    if (n < 0) return -1;
    /* vibro run SCENE (--set X)*n --json -o DIR --quiet [--force] */
    char **argv = calloc((size_t)(2 * n + 10), sizeof *argv);
    if (!argv) {
        free_sets(sets, n);
        return -1;
    }
    int k = 0;
    argv[k++] = (char *)"vibro";
    argv[k++] = (char *)"run";
    argv[k++] = (char *)s->scene_path;
    for (int j = 0; j < n; j++) {
        argv[k++] = (char *)"--set";
        argv[k++] = sets[j];
    }
    argv[k++] = (char *)"--json";
    argv[k++] = (char *)"-o";
    argv[k++] = dir;
    argv[k++] = (char *)"--quiet";
    if (s->force) argv[k++] = (char *)"--force";
    argv[k] = NULL;
    fflush(stdout);
    fflush(stderr);
    pid_t pid = fork();
    if (pid == 0) {
        setpgid(0, 0);
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        int o = open(fo, O_WRONLY | O_CREAT | O_TRUNC, 0644), e = open(fe, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (o < 0 || e < 0) _exit(127);
        dup2(o, STDOUT_FILENO);
        dup2(e, STDERR_FILENO);
        close(o);
        close(e);
        execv(s->exe, argv);
        _exit(127);
    }
    free(argv);
    free_sets(sets, n);
    if (pid > 0) {
        p->pid = pid;
        p->state = 1;
        p->t0 = vb_wall_time();
    }
    return pid;
}

static char *slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)(n > 0 ? n : 0) + 1);
    if (b) {
        size_t r = fread(b, 1, (size_t)(n > 0 ? n : 0), f);
        b[r] = '\0';
    }
    fclose(f);
    return b;
}

/* The child's JSON summary: the last non-empty line of its stdout. */
static cJSON *read_summary(const sweep *s, long i) {
    char dir[1200], path[1300];
    point_dir(s, i, dir, sizeof dir);
    snprintf(path, sizeof path, "%s/summary.json", dir);
    char *b = slurp(path);
    if (!b) return NULL;
    char *end = b + strlen(b);
    while (end > b && (end[-1] == '\n' || end[-1] == ' ')) *--end = '\0';
    char *line = strrchr(b, '\n');
    cJSON *j = cJSON_Parse(line ? line + 1 : b);
    free(b);
    return j;
}

static void show_stderr_tail(const sweep *s, long i) {
    char dir[1200], path[1300];
    point_dir(s, i, dir, sizeof dir);
    snprintf(path, sizeof path, "%s/stderr.log", dir);
    char *b = slurp(path);
    if (!b) return;
    size_t n = strlen(b);
    const char *t = n > 600 ? b + n - 600 : b;
    if (*t) fprintf(stderr, "vibro sweep: point %ld said:\n%s%s", i, t, t[strlen(t) - 1] == '\n' ? "" : "\n");
    free(b);
}

/* Remove a point directory and what the child wrote into it (files and sub-directories). */
static void remove_tree(const char *path, int depth) {
    struct stat st;
    if (lstat(path, &st) != 0) return;
    if (S_ISDIR(st.st_mode) && depth < 16) {
        DIR *d = opendir(path);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d))) {
                if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
                char sub[4096];
                snprintf(sub, sizeof sub, "%s/%s", path, e->d_name);
                remove_tree(sub, depth + 1);
            }
            closedir(d);
        }
        rmdir(path);
    } else {
        unlink(path);
    }
}

static void remove_runs(const sweep *s) {
    for (long i = 0; i < s->npts; i++) {
        if (s->pts[i].state == 0) continue;
        char dir[1200];
        point_dir(s, i, dir, sizeof dir);
        remove_tree(dir, 0);
    }
    rmdir(s->runs); /* only if empty */
}

static double num_of(const cJSON *it) {
    if (cJSON_IsBool(it)) return cJSON_IsTrue(it) ? 1.0 : 0.0;
    if (cJSON_IsNumber(it)) return it->valuedouble;
    return NAN;
}

/* Columns: union of the numeric / boolean summary keys, in order of first appearance. */
static int collect_keys(const sweep *s, char ***keys_out) {
    char **keys = NULL;
    int nk = 0, cap = 0;
    for (long i = 0; i < s->npts; i++) {
        const cJSON *sum = s->pts[i].summary, *it;
        if (s->pts[i].state != 2 || !sum) continue;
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
    for (long i = 0; i < s->npts; i++) nrows += s->pts[i].state == 2;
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
            if (s->pts[i].state == 2) lcol[r++] = (expr);                    \
    } while (0)
#define ROWS_D(expr)                                                         \
    do {                                                                     \
        r = 0;                                                               \
        for (long i = 0; i < s->npts; i++)                                   \
            if (s->pts[i].state == 2) col[r++] = (expr);                     \
    } while (0)
    if (!fail) {
        ROWS_L(i);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/point", lcol, nr, "grid point index");
        ROWS_L(s->pts[i].seed);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/seed", lcol, nr, "-");
        ROWS_L(s->pts[i].status);
        fail |= vb_h5_write_1d_long(h, "tables/sweep/status", lcol, nr, "exit status: 0 ok, 1 failed");
        ROWS_D(s->pts[i].wall);
        fail |= vb_h5_write_1d(h, "tables/sweep/wall_s", col, nr, "s");
        for (int v = 0; v < s->nv; v++) {
            snprintf(path, sizeof path, "tables/sweep/%s", s->v[v].key);
            if (s->v[v].numeric) {
                ROWS_D(s->v[v].num[s->pts[i].idx[v]]);
                fail |= vb_h5_write_1d(h, path, col, nr, NULL);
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
            ROWS_D(s->pts[i].summary ? num_of(cJSON_GetObjectItemCaseSensitive(s->pts[i].summary, keys[k])) : NAN);
            snprintf(path, sizeof path, "tables/sweep/%s", keys[k]);
            fail |= vb_h5_write_1d(h, path, col, nr, NULL);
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
        if (p->state != 2) continue;
        cJSON *q = cJSON_CreateObject();
        cJSON_AddNumberToObject(q, "point", (double)i);
        for (int v = 0; v < s->nv; v++) {
            if (s->v[v].numeric && isfinite(s->v[v].num[p->idx[v]]))
                cJSON_AddNumberToObject(q, s->v[v].key, s->v[v].num[p->idx[v]]);
            else
                cJSON_AddStringToObject(q, s->v[v].key, s->v[v].values[p->idx[v]]);
        }
        cJSON_AddNumberToObject(q, "seed", (double)p->seed);
        cJSON_AddNumberToObject(q, "status", p->status);
        if (p->summary) cJSON_AddItemToObject(q, "summary", cJSON_Duplicate(p->summary, 1));
        cJSON_AddItemToArray(arr, q);
    }
    vb_json_print(o);
    cJSON_Delete(o);
}

static void fmt_eta(char *buf, size_t n, double s) {
    if (!isfinite(s) || s < 0)
        snprintf(buf, n, "--:--");
    else if (s >= 3600)
        snprintf(buf, n, "%ld:%02ld:%02ld", (long)s / 3600, ((long)s / 60) % 60, (long)s % 60);
    else
        snprintf(buf, n, "%02ld:%02ld", (long)s / 60, (long)s % 60);
}

/* The usual name of the signals a crashed child dies of. */
static const char *signal_name(int sig) {
    switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGBUS: return "SIGBUS";
    case SIGABRT: return "SIGABRT";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGKILL: return "SIGKILL";
    case SIGTERM: return "SIGTERM";
    case SIGINT: return "SIGINT";
    case SIGXFSZ: return "SIGXFSZ";
    case SIGXCPU: return "SIGXCPU";
    default: return "a signal";
    }
}

/* Run all points; returns 1 when interrupted. */
static int run_all(sweep *s, long *n_done, long *n_failed) {
    long next = 0, running = 0, finished = 0;
    int killed = 0, launch_failed = 0;
    double t_start = vb_wall_time(), t_kill = 0;
    *n_done = *n_failed = 0;
    while (1) {
        if (vb_cancel_requested() && !killed) {
            killed = 1;
            t_kill = vb_wall_time();
            if (running && !s->quiet) fprintf(stderr, "vibro sweep: interrupted; stopping %ld running point%s\n", running, running > 1 ? "s" : "");
            for (long i = 0; i < s->npts; i++)
                if (s->pts[i].state == 1) kill(s->pts[i].pid, SIGTERM);
        }
        while (!killed && !launch_failed && running < s->jobs && next < s->npts) {
            if (!point_is_mine(s, next)) {
                next++;
                continue;
            }
            if (launch(s, next) < 0) {
                fprintf(stderr, "vibro sweep: cannot start point %ld: %s\n", next, strerror(errno));
                launch_failed = 1;
                break;
            }
            next++;
            running++;
        }
        if (running == 0) break;
        int st;
        pid_t pid = waitpid(-1, &st, WNOHANG);
        if (pid < 0 && errno == ECHILD) break;
        if (pid <= 0) {
            if (killed && vb_wall_time() - t_kill > KILL_GRACE_S)
                for (long i = 0; i < s->npts; i++)
                    if (s->pts[i].state == 1) kill(s->pts[i].pid, SIGKILL);
            struct timespec ts = {0, (long)(POLL_S * 1e9)};
            nanosleep(&ts, NULL);
            continue;
        }
        long i = 0;
        while (i < s->npts && !(s->pts[i].state == 1 && s->pts[i].pid == pid)) i++;
        if (i == s->npts) continue;
        point *p = &s->pts[i];
        running--;
        p->wall = vb_wall_time() - p->t0;
        p->status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
        /* interrupted: the child saved what it had (130), or died of the SIGTERM / SIGKILL this
         * sweep sent it; any other death by a signal (SIGSEGV, SIGABRT, ...) is a crash, a failure */
        int sig = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
        if (p->status == VB_ERR_CANCEL || (killed && (sig == SIGTERM || sig == SIGKILL))) {
            p->state = 3; /* interrupted: not part of the table */
            continue;
        }
        p->state = 2;
        p->summary = read_summary(s, i);
        finished++;
        if (p->status == 0)
            (*n_done)++;
        else
            (*n_failed)++;
        if (!s->quiet || p->status != 0) { /* failures are reported even with --quiet */
            char d[512], eta[32], res[160] = "";
            describe_point(s, p, d, sizeof d);
            double el = vb_wall_time() - t_start;
            fmt_eta(eta, sizeof eta, el / (double)finished * (double)(s->nmine - finished));
            const cJSON *T = p->summary ? cJSON_GetObjectItemCaseSensitive(p->summary, "T_ss") : NULL;
            const cJSON *E = p->summary ? cJSON_GetObjectItemCaseSensitive(p->summary, "T_ss_err") : NULL;
            const cJSON *A = p->summary ? cJSON_GetObjectItemCaseSensitive(p->summary, "absorbing") : NULL;
            if (cJSON_IsNumber(T))
                snprintf(res, sizeof res, ": T_ss = %.4g +- %.2g%s", T->valuedouble, cJSON_IsNumber(E) ? E->valuedouble : NAN,
                         cJSON_IsTrue(A) ? " (absorbing)" : "");
            char who[32] = "";
            if (s->mpi) snprintf(who, sizeof who, " (rank %d)", s->rank);
            fprintf(stderr, "vibro sweep%s: %ld/%ld %s%s%s [%.1f s; %ld running, ETA %s]\n", who, finished, s->nmine, d,
                    res, p->status == 0 ? "" : " FAILED", p->wall, running, eta);
            if (sig)
                fprintf(stderr, "vibro sweep%s: point %ld crashed: killed by signal %d (%s)\n", who, i, sig, signal_name(sig));
            if (p->status != 0) show_stderr_tail(s, i);
        }
    }
    return killed || launch_failed ? 1 : 0;
}

#ifdef VIBRO_HAVE_MPI
/* Append n bytes to a growing buffer; -1 when out of memory. */
static int buf_put(char **buf, size_t *len, size_t *cap, const void *src, size_t n) {
    if (*len + n > *cap) {
        size_t c = *cap ? *cap : 4096;
        while (c < *len + n) c *= 2;
        char *b = realloc(*buf, c);
        if (!b) return -1;
        *buf = b;
        *cap = c;
    }
    memcpy(*buf + *len, src, n);
    *len += n;
    return 0;
}

/* --mpi: rank 0 receives the points the other ranks finished (index, state, exit status, wall
 * time and JSON summary of each), as if it had run them. Collective; 0, or -1 when out of memory
 * or too much to send. */
static int gather_points(sweep *s) {
    char *buf = NULL;
    size_t len = 0, cap = 0;
    int bad = 0;
    for (long i = 0; i < s->npts && !bad && s->rank != 0; i++) {
        const point *p = &s->pts[i];
        if (!point_is_mine(s, i) || (p->state != 2 && p->state != 3)) continue;
        char *js = p->summary ? cJSON_PrintUnformatted(p->summary) : NULL;
        long jl = js ? (long)strlen(js) : 0;
        bad |= buf_put(&buf, &len, &cap, &i, sizeof i) | buf_put(&buf, &len, &cap, &p->state, sizeof p->state) |
               buf_put(&buf, &len, &cap, &p->status, sizeof p->status) | buf_put(&buf, &len, &cap, &p->wall, sizeof p->wall) |
               buf_put(&buf, &len, &cap, &jl, sizeof jl) | (jl ? buf_put(&buf, &len, &cap, js, (size_t)jl) : 0);
        free(js);
    }
    if (len > (size_t)INT32_MAX) bad = 1;
    int mylen = bad ? -1 : (int)len;
    int *lens = NULL, *displs = NULL;
    char *all = NULL;
    if (s->rank == 0) {
        lens = calloc((size_t)s->size, sizeof *lens);
        displs = calloc((size_t)s->size, sizeof *displs);
    }
    MPI_Gather(&mylen, 1, MPI_INT, lens, 1, MPI_INT, 0, MPI_COMM_WORLD);
    long total = 0;
    if (s->rank == 0) {
        for (int r = 0; r < s->size; r++) {
            if (lens[r] < 0) bad = 1;
            displs[r] = (int)total;
            total += lens[r] > 0 ? lens[r] : 0;
        }
        if (total > INT32_MAX) bad = 1;
        all = malloc(total > 0 ? (size_t)total : 1);
        if (!all) bad = 1;
        if (bad) /* nothing usable arrives: receive zero bytes from everyone */
            for (int r = 0; r < s->size; r++) lens[r] = displs[r] = 0;
    }
    MPI_Gatherv(buf, bad ? 0 : (mylen > 0 ? mylen : 0), MPI_BYTE, all, lens, displs, MPI_BYTE, 0, MPI_COMM_WORLD);
    if (s->rank == 0 && !bad) {
        size_t q = 0;
        while (q < (size_t)total) {
            long i, jl;
            int state, status;
            double wall;
            memcpy(&i, all + q, sizeof i), q += sizeof i;
            memcpy(&state, all + q, sizeof state), q += sizeof state;
            memcpy(&status, all + q, sizeof status), q += sizeof status;
            memcpy(&wall, all + q, sizeof wall), q += sizeof wall;
            memcpy(&jl, all + q, sizeof jl), q += sizeof jl;
            if (i < 0 || i >= s->npts) break;
            point *p = &s->pts[i];
            p->state = state;
            p->status = status;
            p->wall = wall;
            p->summary = jl > 0 ? cJSON_ParseWithLength(all + q, (size_t)jl) : NULL;
            q += (size_t)jl;
        }
    }
    free(buf);
    free(all);
    free(lens);
    free(displs);
    return bad ? -1 : 0;
}
#endif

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
    long ncores = sysconf(_SC_NPROCESSORS_ONLN);
    if (ncores < 1) ncores = 1;
    s.jobs = (int)ncores;
    s.sets = calloc((size_t)argc + 1, sizeof *s.sets);
    const char *out = NULL;
    int bad = 0, rc = VB_ERR_INPUT, user_threads = 0, jobs_set = 0, mpi_on = 0;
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
        case O_MPI: s.mpi = 1; break;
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
    s.size = 1;
    if (s.mpi) {
#ifdef VIBRO_HAVE_MPI
        if (MPI_Init(&argc, &argv) != MPI_SUCCESS) {
            fprintf(stderr, "vibro sweep: --mpi: MPI_Init failed (run under mpirun)\n");
            rc = VB_ERR_RUNTIME;
            goto done;
        }
        mpi_on = 1;
        MPI_Comm_rank(MPI_COMM_WORLD, &s.rank);
        MPI_Comm_size(MPI_COMM_WORLD, &s.size);
        /* the node's cores are shared by the ranks on it */
        MPI_Comm node;
        int local = 1;
        if (MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) == MPI_SUCCESS) {
            MPI_Comm_size(node, &local);
            MPI_Comm_free(&node);
        }
        ncores = ncores / local > 0 ? ncores / local : 1;
        if (!jobs_set) s.jobs = (int)ncores;
        if (s.rank != 0) s.json = 0; /* rank 0 speaks for the sweep */
#else
        fprintf(stderr, "vibro sweep: --mpi: this vibro was built without MPI (configure with -DVIBRO_MPI=ON; Debian "
                        "packages libopenmpi-dev openmpi-bin); nothing was run or written\n");
        goto done;
#endif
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
    if (!s.pts) {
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
    if (s.rank == 0) { /* with --mpi, rank 0 writes the table: it alone checks the paths */
        struct stat st;
        if (vb_h5_check_path(s.out, s.force, &err) != VB_OK) {
            fprintf(stderr, "vibro sweep: -o %s\n", err.msg);
            out_ok = 0;
        } else if (stat(s.runs, &st) == 0 && !s.force) {
            fprintf(stderr, "vibro sweep: %s exists (outputs of an earlier sweep); use --force to reuse it\n", s.runs);
            out_ok = 0;
        } else if (mkdir_one(s.runs) != 0) {
            fprintf(stderr, "vibro sweep: cannot create %s: %s\n", s.runs, strerror(errno));
            out_ok = 0;
        }
    }
#ifdef VIBRO_HAVE_MPI
    if (mpi_on) MPI_Bcast(&out_ok, 1, MPI_INT, 0, MPI_COMM_WORLD);
#endif
    if (!out_ok) goto done;
    if (s.rank != 0 && mkdir_one(s.runs) != 0) { /* (a node without rank 0's file system) */
        fprintf(stderr, "vibro sweep: rank %d: cannot create %s: %s\n", s.rank, s.runs, strerror(errno));
        rc = VB_ERR_RUNTIME;
#ifdef VIBRO_HAVE_MPI
        MPI_Abort(MPI_COMM_WORLD, VB_ERR_RUNTIME);
#endif
        goto done;
    }
    ssize_t n = readlink("/proc/self/exe", s.exe, sizeof s.exe - 1);
    if (n <= 0) {
        fprintf(stderr, "vibro sweep: cannot find the vibro executable (/proc/self/exe): %s\n", strerror(errno));
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    s.exe[n] = '\0';

    vb_install_signal_handlers();
    for (long i = 0; i < s.npts; i++) s.nmine += point_is_mine(&s, i);
    if (!s.quiet && s.rank == 0) {
        if (s.mpi)
            fprintf(stderr, "vibro sweep: %ld point%s of %s over %d MPI ranks, %d at a time on each\n", s.npts,
                    s.npts > 1 ? "s" : "", s.scene_path, s.size, s.jobs);
        else
            fprintf(stderr, "vibro sweep: %ld point%s of %s, %d at a time\n", s.npts, s.npts > 1 ? "s" : "", s.scene_path, s.jobs);
    }
    double t0 = vb_wall_time();
    long n_done, n_failed;
    int interrupted = run_all(&s, &n_done, &n_failed);
#ifdef VIBRO_HAVE_MPI
    if (mpi_on) {
        int any = interrupted;
        MPI_Allreduce(&interrupted, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
        interrupted = any;
        if (gather_points(&s) != 0 && s.rank == 0) {
            fprintf(stderr, "vibro sweep: out of memory gathering the points' summaries\n");
            interrupted = 1;
        }
        n_done = n_failed = 0;
        for (long i = 0; i < s.npts; i++)
            if (s.pts[i].state == 2) {
                if (s.pts[i].status == 0)
                    n_done++;
                else
                    n_failed++;
            }
    }
#endif
    double wall = vb_wall_time() - t0;
    if (s.rank != 0) { /* rank 0 writes the table and speaks for the sweep */
        if (!s.keep) remove_runs(&s);
#ifdef VIBRO_HAVE_MPI
        MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD);
        MPI_Barrier(MPI_COMM_WORLD);
#endif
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
#ifdef VIBRO_HAVE_MPI
    if (mpi_on) { /* every rank returns the sweep's status; once the others have removed their
                   * points' outputs, rank 0 removes the rest and the runs directory */
        MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD);
        MPI_Barrier(MPI_COMM_WORLD);
    }
#endif
    if (!s.keep) remove_runs(&s);
    goto done;
usage:
    fprintf(stderr, "vibro sweep: nothing was run or written (see vibro sweep --help)\n");
    rc = VB_ERR_INPUT;
done:
#ifdef VIBRO_HAVE_MPI
    if (mpi_on) MPI_Finalize();
#endif
    (void)mpi_on;
    (void)jobs_set;
    for (long i = 0; i < s.npts && s.pts; i++) cJSON_Delete(s.pts[i].summary);
    free(s.pts);
    for (int k = 0; k < s.nv; k++) free_vary(&s.v[k]);
    free(s.sets);
    free(base);
    free(errs);
    return rc;
}
