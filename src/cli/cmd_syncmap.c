/* vibro syncmap: the synchronization map s(A, h), c(A, h) of isolated grains between the
 * vibrating plates (vibro/syncmap.h), over an (A, h) grid, as a table on stdout, JSON and HDF5
 * (/tables/syncmap). Every option is checked before any work; a bad one exits 2 with nothing
 * written. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "vibro/syncmap.h"

static const char *syncmap_usage =
    "usage: vibro syncmap [--A A0:A1:STEP] [--h H0:H1:STEP] [--grains N] [--periods P] [--window W]\n"
    "                     [--average M] [--tol Z] [--seed S] [--set dem.KEY=VALUE]... [-j THREADS]\n"
    "                     [-o FILE.h5 [--force]] [--json] [--quiet]\n"
    "\n"
    "Synchronization map of isolated grains (paper Fig. 2c, DESIGN.md 3.4). In the absorbing state\n"
    "grains no longer meet; each bounces between the plates with the DEM engine's grain-plate\n"
    "contact law and time step. At every (A, h), N grains start from seeded random heights and\n"
    "vertical velocities, run P transient periods, and are sampled 32 times per period over\n"
    "W + M - 1 periods: s (the paper's degree of synchronization, 'vibro help' DEM phase), its\n"
    "random floor sqrt(pi/(4N)) and shuffled control, the fraction c of grains on one common\n"
    "trajectory with its period, the fraction of periodic grains, averaged over M measurements.\n"
    "Grains coincide when their heights agree within Z at every sample of the window; the orbit's\n"
    "jitter (its repeat error, set by the time step and the transient) is printed beside c and must\n"
    "stay well below Z (a warning says when it does not; docs/sync.md).\n"
    "\n"
    "  --A A0:A1:STEP    drive amplitudes, sigma, in [0, 1] (default 0.02:0.2:0.01); or one value\n"
    "  --h H0:H1:STEP    plate gaps, sigma, in (1, 2) (default 1.2:1.95:0.05); or one value\n"
    "  --grains N        grains per point, in [1, 1e6] (default 512)\n"
    "  --periods P       transient, drive periods, in [0, 1e8] (default 200)\n"
    "  --window W        synchronization window, drive periods, in [16, 1024] (default 16)\n"
    "  --average M       measurements averaged (one per period), in [1, 1024] (default 8)\n"
    "  --tol Z           coincidence tolerance on z, sigma, in (0, 0.5] (default 0.02)\n"
    "  --seed S          seed of the initial states, >= 0 (default 1)\n"
    "  --set dem.KEY=V   material of the DEM engine: dem.E (Pa), dem.nu, dem.e_gw, dem.f (Hz),\n"
    "                    dem.sigma (m), dem.m (kg), dem.g (m/s^2), dem.dt_per_tc, dem.v_tc (sigma f;\n"
    "                    0 = 2 pi A), dem.v0 (std of the initial vz, sigma f), dem.max_overlap (sigma);\n"
    "                    dem.contact = vibro (default) or lammps (the DEM's LAMMPS contact mode)\n"
    "  -j, --threads T   OpenMP threads over grains, 0 = all cores (default 0); results do not depend on it\n"
    "  -o FILE.h5        write /tables/syncmap/<column> (one row per point, A outer, h inner),\n"
    "                    /tables/syncmap/period_counts (points x 17), parameters as attributes\n"
    "  -f, --force       overwrite FILE.h5 if it exists\n"
    "  --json            one JSON object on stdout instead of the table\n"
    "  -q, --quiet       no progress on stderr\n"
    "  -h, --help        this help\n"
    "\n"
    "Columns: A, h (sigma); s, s_floor, s_shuffled; c, c_period (the largest group's period, drive\n"
    "periods, 0 = aperiodic), jitter (that group's median repeat error, sigma);\n"
    "periodic (fraction of grains with a period <= 8); floor, ceil (impacts per grain per period).\n"
    "\n"
    "Example: vibro syncmap --A 0.02:0.2:0.01 --h 1.2:1.95:0.05 -o syncmap.h5\n"
    "Exit status: 0 success, 1 runtime failure, 2 bad option (nothing computed or written),\n"
    "130 interrupted (finished points written, /results status = \"interrupted\").\n";

#define MAX_POINTS 1000000L

static int parse_num(const char *s, double *v) {
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(*v)) return -1;
    return 0;
}

static int parse_long(const char *s, long *v) {
    char *end;
    errno = 0;
    *v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno == ERANGE) return -1;
    return 0;
}

/* An integer option in [lo, hi]. */
static int check_long(const char *name, const char *text, long lo, long hi, const char *unit, long *out) {
    long v;
    if (parse_long(text, &v) != 0 || v < lo || v > hi) {
        fprintf(stderr, "vibro syncmap: %s %s: must be an integer in [%ld, %ld] (%s)\n", name, text, lo, hi, unit);
        return -1;
    }
    *out = v;
    return 0;
}

/* A grid "A:B:STEP" or a single value, each value in the range (lo, hi) with open ends as given. */
typedef struct grid_spec {
    const char *name, *unit;
    double lo, hi;
    int lo_open, hi_open;
} grid_spec;

static int in_range(const grid_spec *g, double v) {
    return (g->lo_open ? v > g->lo : v >= g->lo) && (g->hi_open ? v < g->hi : v <= g->hi);
}

static int check_grid(const grid_spec *g, const char *text, double **vals, size_t *n) {
    char range[96];
    snprintf(range, sizeof range, "%s%g, %g%s", g->lo_open ? "(" : "[", g->lo, g->hi, g->hi_open ? ")" : "]");
    char buf[256];
    snprintf(buf, sizeof buf, "%s", text);
    char *parts[4] = {0};
    int np = 0;
    for (char *tok = buf, *next; tok && np < 4; tok = next) {
        next = strchr(tok, ':');
        if (next) *next++ = '\0';
        parts[np++] = tok;
    }
    double v[3] = {0, 0, 1};
    if (!(np == 1 || np == 3)) {
        fprintf(stderr, "vibro syncmap: %s %s: expected FIRST:LAST:STEP or one value, each in %s (%s)\n", g->name, text, range, g->unit);
        return -1;
    }
    for (int i = 0; i < np; i++)
        if (parse_num(parts[i], &v[i]) != 0) {
            fprintf(stderr, "vibro syncmap: %s %s: '%s' is not a number; expected FIRST:LAST:STEP with values in %s (%s)\n", g->name,
                    text, parts[i], range, g->unit);
            return -1;
        }
    if (np == 1) v[1] = v[0];
    int bad = 0;
    if (!in_range(g, v[0])) {
        fprintf(stderr, "vibro syncmap: %s %s: first value %g must be in %s (%s)\n", g->name, text, v[0], range, g->unit);
        bad = 1;
    }
    if (!in_range(g, v[1]) || v[1] < v[0]) {
        fprintf(stderr, "vibro syncmap: %s %s: last value %g must be in %s and >= the first (%s)\n", g->name, text, v[1], range, g->unit);
        bad = 1;
    }
    if (!(v[2] > 0)) {
        fprintf(stderr, "vibro syncmap: %s %s: step %g must be > 0 (%s)\n", g->name, text, v[2], g->unit);
        bad = 1;
    }
    if (bad) return -1;
    double cnt = np == 1 ? 1 : floor((v[1] - v[0]) / v[2] + 1e-9) + 1;
    if (cnt > 10000) {
        fprintf(stderr, "vibro syncmap: %s %s: %g values: at most 10000 (raise the step)\n", g->name, text, cnt);
        return -1;
    }
    double *out = malloc((size_t)cnt * sizeof *out);
    if (!out) {
        fprintf(stderr, "vibro syncmap: out of memory\n");
        return -1;
    }
    for (size_t k = 0; k < (size_t)cnt; k++) {
        double x = v[0] + (double)k * v[2];
        out[k] = round(x * 1e12) / 1e12; /* 0.1 + 3 x 0.01 is 0.13, not 0.13000000000000001 */
    }
    free(*vals);
    *vals = out;
    *n = (size_t)cnt;
    return 0;
}

/* --set dem.KEY=VALUE: material keys only (the grid, grains, seed and threads have options;
 * friction and grain-grain keys do not act on an isolated grain moving only vertically). */
typedef struct set_key {
    const char *key, *unit;
    size_t off;
} set_key;

#define DOFF(f) offsetof(vb_dem_params, f)
static const set_key set_keys[] = {
    {"E", "Pa", DOFF(E)},          {"nu", "-", DOFF(nu)},     {"e_gw", "-", DOFF(e_gw)},
    {"f", "Hz", DOFF(f)},          {"sigma", "m", DOFF(sigma)}, {"m", "kg", DOFF(m)},
    {"g", "m/s^2", DOFF(g)},       {"dt_per_tc", "steps per contact time", DOFF(dt_per_tc)},
    {"v_tc", "sigma f", DOFF(v_tc)}, {"v0", "sigma f", DOFF(v0)}, {"max_overlap", "sigma", DOFF(max_overlap)},
};

static int apply_set(const char *text, vb_dem_params *d) {
    const char *eq = strchr(text, '=');
    if (strncmp(text, "dem.", 4) != 0 || !eq) {
        fprintf(stderr, "vibro syncmap: --set %s: expected dem.KEY=VALUE (see vibro syncmap --help)\n", text);
        return -1;
    }
    char key[64];
    size_t kl = (size_t)(eq - text - 4);
    if (kl >= sizeof key) kl = sizeof key - 1;
    memcpy(key, text + 4, kl);
    key[kl] = '\0';
    static const char *by_option[][2] = {{"A", "--A"}, {"h", "--h"}, {"N", "--grains"}, {"seed", "--seed"}, {"threads", "-j"}};
    for (size_t i = 0; i < sizeof by_option / sizeof by_option[0]; i++)
        if (!strcmp(key, by_option[i][0])) {
            fprintf(stderr, "vibro syncmap: --set %s: dem.%s is set with %s here\n", text, key, by_option[i][1]);
            return -1;
        }
    static const char *no_effect[] = {"phi", "e_gg", "mu_gg", "mu_gw", "skin", "T_absorb", "phase", "dt"};
    for (size_t i = 0; i < sizeof no_effect / sizeof no_effect[0]; i++)
        if (!strcmp(key, no_effect[i])) {
            fprintf(stderr,
                    "vibro syncmap: --set %s: dem.%s has no effect on isolated grains moving vertically (material keys: "
                    "E nu e_gw f sigma m g dt_per_tc v_tc v0 max_overlap)\n",
                    text, key);
            return -1;
        }
    if (!strcmp(key, "contact")) { /* the contact law: the DEM's two modes, as the scene key */
        const char *v = eq + 1;
        if (!strcmp(v, "vibro") || !strcmp(v, "\"vibro\"")) d->contact = VB_DEM_CONTACT_VIBRO;
        else if (!strcmp(v, "lammps") || !strcmp(v, "\"lammps\"")) d->contact = VB_DEM_CONTACT_LAMMPS;
        else {
            fprintf(stderr, "vibro syncmap: --set %s: dem.contact must be vibro or lammps\n", text);
            return -1;
        }
        return 0;
    }
    for (size_t i = 0; i < sizeof set_keys / sizeof set_keys[0]; i++) {
        const set_key *k = &set_keys[i];
        if (strcmp(key, k->key)) continue;
        double v;
        if (parse_num(eq + 1, &v) != 0) {
            fprintf(stderr, "vibro syncmap: --set %s: '%s' is not a number (dem.%s, %s)\n", text, eq + 1, key, k->unit);
            return -1;
        }
        /* the range is checked by the DEM engine's validation at the grid's ends */
        *(double *)((char *)d + k->off) = v;
        return 0;
    }
    fprintf(stderr, "vibro syncmap: --set %s: unknown key dem.%s (material keys: E nu e_gw f sigma m g dt_per_tc v_tc v0 max_overlap contact)\n",
            text, key);
    return -1;
}

typedef struct prog_ctx {
    vb_progress pr;
} prog_ctx;

static void on_progress(void *user, long done, long total) {
    prog_ctx *c = user;
    double el = vb_wall_time() - c->pr.t_start;
    (void)total;
    vb_progress_update(&c->pr, (double)done, "points/s", el > 0 ? (double)done / el : 0);
}

static int write_h5(const char *path, int force, const vb_syncmap_params *p, const vb_syncmap_point *pt, long nd, long total,
                    size_t nA, size_t nh, const char *grid_A, const char *grid_h, const char *status, double wall, vb_err *err) {
    vb_h5 *h = vb_h5_create(path, force, NULL, err);
    if (!h) return VB_ERR_RUNTIME;
    size_t n = (size_t)nd;
    double *col = malloc((n ? n : 1) * 17 * sizeof *col);
    int fail = !col;
    const char *T = "tables/syncmap";
    char dp[128];
#define COL(name, expr, unit)                                                  \
    do {                                                                       \
        for (size_t k = 0; k < n; k++) col[k] = (double)(pt[k].expr);          \
        snprintf(dp, sizeof dp, "%s/%s", T, name);                             \
        fail |= vb_h5_write_1d(h, dp, col, n, unit);                           \
    } while (0)
    if (!fail) {
        COL("A", A, "sigma");
        COL("h", h, "sigma");
        COL("s", s, "-");
        COL("s_err", s_err, "-");
        COL("s_floor", s_floor, "-");
        COL("s_shuffled", s_shuffled, "-");
        COL("c", c, "-");
        COL("c_err", c_err, "-");
        COL("c_period", c_period, "drive periods (0 = aperiodic)");
        COL("jitter", jitter, "sigma");
        COL("groups", groups, "-");
        COL("periodic", periodic, "-");
        COL("floor_rate", floor_rate, "impacts per grain per drive period");
        COL("ceil_rate", ceil_rate, "impacts per grain per drive period");
        COL("fast_forwarded", fast_forwarded, "-");
        COL("dt", dt, "drive periods");
        COL("e_gw_meas", e_gw_meas, "-");
        COL("wall_s", wall_s, "s");
        for (size_t k = 0; k < n; k++)
            for (int j = 0; j <= VB_SYNCMAP_MAX_PERIOD; j++) col[k * 17 + (size_t)j] = pt[k].period_count[j];
        fail |= vb_h5_write_2d(h, "tables/syncmap/period_counts", col, n, 17, "grains with orbit period 0 (aperiodic) .. 16");
    }
#undef COL
    free(col);
    const char *TA = "/tables/syncmap";
    fail |= vb_h5_attr_string(h, TA, "A_grid", grid_A);
    fail |= vb_h5_attr_string(h, TA, "h_grid", grid_h);
    fail |= vb_h5_attr_long(h, TA, "nA", (long)nA);
    fail |= vb_h5_attr_long(h, TA, "nh", (long)nh);
    fail |= vb_h5_attr_string(h, TA, "order", "row k = iA * nh + ih (A outer, h inner)");
    fail |= vb_h5_attr_long(h, TA, "grains", p->grains);
    fail |= vb_h5_attr_long(h, TA, "periods", p->periods);
    fail |= vb_h5_attr_long(h, TA, "window", p->window);
    fail |= vb_h5_attr_long(h, TA, "average", p->average);
    fail |= vb_h5_attr_long(h, TA, "samples_per_period", p->samples_per_period);
    fail |= vb_h5_attr_long(h, TA, "max_period", p->max_period);
    fail |= vb_h5_attr_double(h, TA, "tol_z", p->tol_z, "sigma");
    fail |= vb_h5_attr_double(h, TA, "ff_tol", p->ff_tol, "sigma");
    fail |= vb_h5_attr_long(h, TA, "seed", p->dem.seed);
    for (size_t i = 0; i < sizeof set_keys / sizeof set_keys[0]; i++) {
        char an[64];
        snprintf(an, sizeof an, "dem.%s", set_keys[i].key);
        fail |= vb_h5_attr_double(h, TA, an, *(const double *)((const char *)&p->dem + set_keys[i].off), set_keys[i].unit);
    }
    fail |= vb_h5_attr_double(h, TA, "dem.mu_gw", p->dem.mu_gw, "- (no effect: no horizontal motion)");
    fail |= vb_h5_attr_string(h, TA, "dem.contact", p->dem.contact == VB_DEM_CONTACT_LAMMPS ? "lammps" : "vibro");
    fail |= vb_h5_attr_string(h, TA, "model",
                              "isolated grains, DEM grain-plate Hertz + Tsuji contact law and time step, closed-form flights");
    fail |= vb_h5_attr_string(h, "/results", "status", status);
    fail |= vb_h5_attr_long(h, "/results", "n_points", total);
    fail |= vb_h5_attr_long(h, "/results", "n_done", nd);
    fail |= vb_h5_attr_double(h, "/results", "wall_s", wall, "s");
    if (fail) {
        vb_h5_abort(h);
        return vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot write the syncmap table", path);
    }
    return vb_h5_commit(h, err);
}

int vb_cmd_syncmap(int argc, char **argv) {
    enum { O_A = 1000, O_H, O_GRAINS, O_PERIODS, O_WINDOW, O_AVERAGE, O_SEED, O_SET, O_JSON, O_TOL };
    static const struct option longopts[] = {
        {"A", required_argument, 0, O_A},           {"h", required_argument, 0, O_H},
        {"grains", required_argument, 0, O_GRAINS}, {"periods", required_argument, 0, O_PERIODS},
        {"window", required_argument, 0, O_WINDOW}, {"average", required_argument, 0, O_AVERAGE},
        {"seed", required_argument, 0, O_SEED},     {"set", required_argument, 0, O_SET},
        {"tol", required_argument, 0, O_TOL},
        {"threads", required_argument, 0, 'j'},     {"out", required_argument, 0, 'o'},
        {"force", no_argument, 0, 'f'},             {"json", no_argument, 0, O_JSON},
        {"quiet", no_argument, 0, 'q'},             {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    static const grid_spec gA = {"--A", "drive amplitude, sigma", 0, 1, 0, 0};
    static const grid_spec gh = {"--h", "plate gap, sigma", 1, 2, 1, 1};

    vb_syncmap_params p = vb_syncmap_params_default();
    double *Av = NULL, *hv = NULL;
    size_t nA = 0, nh = 0;
    char grid_A[256] = "0.02:0.2:0.01", grid_h[256] = "1.2:1.95:0.05";
    const char *out = NULL;
    int json = 0, force = 0, quiet = 0, bad = 0;
    long v;
    optind = 1;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, ":j:o:fqh", longopts, NULL)) != -1) {
        switch (c) {
        case O_A:
            if (check_grid(&gA, optarg, &Av, &nA) != 0) bad = 1;
            else snprintf(grid_A, sizeof grid_A, "%s", optarg);
            break;
        case O_H:
            if (check_grid(&gh, optarg, &hv, &nh) != 0) bad = 1;
            else snprintf(grid_h, sizeof grid_h, "%s", optarg);
            break;
        case O_GRAINS:
            if (check_long("--grains", optarg, 1, 1000000, "grains per point", &v) == 0) p.grains = v;
            else bad = 1;
            break;
        case O_PERIODS:
            if (check_long("--periods", optarg, 0, 100000000L, "transient, drive periods", &v) == 0) p.periods = v;
            else bad = 1;
            break;
        case O_WINDOW:
            if (check_long("--window", optarg, 2L * p.max_period, 1024, "drive periods, at least twice the longest period 8", &v) == 0)
                p.window = (int)v;
            else bad = 1;
            break;
        case O_AVERAGE:
            if (check_long("--average", optarg, 1, 1024, "measurements, one per drive period", &v) == 0) p.average = (int)v;
            else bad = 1;
            break;
        case O_SEED:
            if (check_long("--seed", optarg, 0, 2147483647L, "seed of the initial states", &v) == 0) p.dem.seed = v;
            else bad = 1;
            break;
        case O_TOL: {
            double tv;
            if (parse_num(optarg, &tv) != 0 || !(tv > 0 && tv <= 0.5)) {
                fprintf(stderr, "vibro syncmap: --tol %s: must be a number in (0, 0.5] (sigma)\n", optarg);
                bad = 1;
            } else {
                p.tol_z = tv;
            }
            break;
        }
        case O_SET: bad |= apply_set(optarg, &p.dem) != 0; break;
        case 'j':
            if (check_long("-j", optarg, 0, 1024, "threads, 0 = all cores", &v) == 0) p.threads = (int)v;
            else bad = 1;
            break;
        case 'o': out = optarg; break;
        case 'f': force = 1; break;
        case 'q': quiet = 1; break;
        case O_JSON: json = 1; break;
        case 'h':
            fputs(syncmap_usage, stdout);
            free(Av);
            free(hv);
            return 0;
        case ':':
            fprintf(stderr, "vibro syncmap: option %s needs a value\n", argv[optind - 1]);
            bad = 1;
            break;
        default:
            fprintf(stderr, "vibro syncmap: %s: unknown option (see vibro syncmap --help)\n", argv[optind - 1]);
            bad = 1;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "vibro syncmap: unexpected argument '%s' (the map takes options only)\n", argv[optind]);
        bad = 1;
    }
    if (!Av && !bad && check_grid(&gA, grid_A, &Av, &nA) != 0) bad = 1;
    if (!hv && !bad && check_grid(&gh, grid_h, &hv, &nh) != 0) bad = 1;
    if (force && !out) {
        fprintf(stderr, "vibro syncmap: --force: only meaningful with -o FILE.h5\n");
        bad = 1;
    }
    vb_err err;
    vb_err_clear(&err);
    if (!bad && (long)(nA * nh) > MAX_POINTS) {
        fprintf(stderr, "vibro syncmap: %zu x %zu = %zu points: at most %ld\n", nA, nh, nA * nh, MAX_POINTS);
        bad = 1;
    }
    if (!bad) {
        /* the material at the grid's ends (the time step and the damping depend on A) */
        const double Aends[2] = {Av[0], Av[nA - 1]};
        for (int k = 0; k < 2 && !bad; k++)
            if (vb_syncmap_params_validate(&p, Aends[k], hv[0], &err) != VB_OK) {
                fprintf(stderr, "vibro syncmap: at A = %g sigma: %s\n", Aends[k], err.msg);
                bad = 1;
            }
    }
    if (out && vb_h5_check_path(out, force, &err) != VB_OK) {
        fprintf(stderr, "vibro syncmap: -o %s\n", err.msg);
        bad = 1;
    }
    if (bad) {
        fprintf(stderr, "vibro syncmap: nothing was computed or written (see vibro syncmap --help)\n");
        free(Av);
        free(hv);
        return VB_ERR_INPUT;
    }

    vb_install_signal_handlers();
    long total = (long)(nA * nh), done = 0;
    vb_syncmap_point *pt = calloc((size_t)total, sizeof *pt);
    if (!pt) {
        fprintf(stderr, "vibro syncmap: out of memory for %ld points\n", total);
        free(Av);
        free(hv);
        return VB_ERR_RUNTIME;
    }
    prog_ctx pc;
    vb_progress_begin(&pc.pr, "syncmap", (double)total, quiet);
    double t0 = vb_wall_time();
    int st = vb_syncmap_run(&p, Av, nA, hv, nh, pt, &done, on_progress, &pc, &err);
    double wall = vb_wall_time() - t0;
    vb_progress_end(&pc.pr);
    const char *status = st == VB_OK ? "ok" : st == VB_ERR_CANCEL ? "interrupted" : "failed";
    {
        /* the measures group grains within tol_z of one orbit: say where the orbit itself moves
         * by more than a fifth of that (a coarse step or an unfinished transient) */
        long nj = 0, kw = -1;
        for (long k = 0; k < done; k++)
            if (isfinite(pt[k].jitter) && pt[k].jitter > 0.2 * p.tol_z) {
                if (kw < 0 || pt[k].jitter > pt[kw].jitter) kw = k;
                nj++;
            }
        if (nj > 0)
            fprintf(stderr,
                    "vibro syncmap: warning: at %ld of %ld points the largest group's jitter exceeds tol/5 = %g sigma (worst %.3g "
                    "sigma at A = %g, h = %g): c and s there depend on the tolerance; raise --periods (transient) or "
                    "dem.dt_per_tc (step)\n",
                    nj, done, 0.2 * p.tol_z, pt[kw].jitter, pt[kw].A, pt[kw].h);
    }
    if (st != VB_OK) fprintf(stderr, "vibro syncmap: %s\n", err.msg);
    int rc = st;
    if (out) {
        vb_err werr;
        vb_err_clear(&werr);
        if (write_h5(out, force, &p, pt, done, total, nA, nh, grid_A, grid_h, status, wall, &werr) != VB_OK) {
            fprintf(stderr, "vibro syncmap: %s\n", werr.msg);
            if (rc == VB_OK) rc = VB_ERR_RUNTIME;
        }
    }
    if (json) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "engine", "syncmap");
        cJSON_AddStringToObject(o, "status", status);
        cJSON_AddNumberToObject(o, "seed", (double)p.dem.seed);
        cJSON_AddNumberToObject(o, "wall_s", wall);
        cJSON_AddNumberToObject(o, "points_per_s", wall > 0 ? (double)done / wall : 0);
        cJSON_AddNumberToObject(o, "n_points", (double)total);
        cJSON_AddNumberToObject(o, "n_done", (double)done);
        cJSON_AddNumberToObject(o, "grains", (double)p.grains);
        cJSON_AddNumberToObject(o, "periods", (double)p.periods);
        if (out) cJSON_AddStringToObject(o, "hdf5", out);
        else cJSON_AddNullToObject(o, "hdf5");
        cJSON *rows = cJSON_AddArrayToObject(o, "rows");
        for (long k = 0; k < done; k++) {
            cJSON *r = cJSON_CreateObject();
            cJSON_AddNumberToObject(r, "A", pt[k].A);
            cJSON_AddNumberToObject(r, "h", pt[k].h);
            cJSON_AddNumberToObject(r, "s", pt[k].s);
            cJSON_AddNumberToObject(r, "s_err", pt[k].s_err);
            cJSON_AddNumberToObject(r, "s_floor", pt[k].s_floor);
            cJSON_AddNumberToObject(r, "s_shuffled", pt[k].s_shuffled);
            cJSON_AddNumberToObject(r, "c", pt[k].c);
            cJSON_AddNumberToObject(r, "c_period", pt[k].c_period);
            if (isfinite(pt[k].jitter)) cJSON_AddNumberToObject(r, "jitter", pt[k].jitter);
            else cJSON_AddNullToObject(r, "jitter");
            cJSON_AddNumberToObject(r, "periodic", pt[k].periodic);
            cJSON_AddNumberToObject(r, "floor_rate", pt[k].floor_rate);
            cJSON_AddNumberToObject(r, "ceil_rate", pt[k].ceil_rate);
            cJSON_AddItemToArray(rows, r);
        }
        vb_json_print(o);
        cJSON_Delete(o);
    } else {
        printf("# vibro syncmap: %ld grains, %ld transient periods, window %d, %d measurements, seed %ld, dem.E = %g Pa, "
               "dem.e_gw = %g%s; %ld of %ld points in %.2f s\n",
               p.grains, p.periods, p.window, p.average, p.dem.seed, p.dem.E, p.dem.e_gw,
               p.dem.contact == VB_DEM_CONTACT_LAMMPS ? ", dem.contact = lammps" : "", done, total, wall);
        printf("%-7s %-6s %-8s %-8s %-10s %-7s %-8s %-8s %-8s %-6s %-6s\n", "A", "h", "s", "s_floor", "s_shuffled", "c", "c_period",
               "jitter", "periodic", "floor", "ceil");
        for (long k = 0; k < done; k++)
            printf("%-7.4g %-6.4g %-8.4f %-8.4f %-10.4f %-7.4f %-8d %-8.2g %-8.4f %-6.3f %-6.3f\n", pt[k].A, pt[k].h, pt[k].s,
                   pt[k].s_floor, pt[k].s_shuffled, pt[k].c, pt[k].c_period, pt[k].jitter, pt[k].periodic, pt[k].floor_rate,
                   pt[k].ceil_rate);
    }
    free(pt);
    free(Av);
    free(hv);
    return rc;
}
