/* Every numeric scene key at the ends of its range (issue 16): the smallest and largest allowed
 * value and the values just outside, taken from the schema that validates scenes
 * (vb_scene_key_get), each run through the vibro executable on a small base scene of the key's
 * engine (run.*, output.* and render.* keys on the cg base). Each case must either run to the
 * end (exit 0) or be refused (exit 2) with nothing in its output directory; a value outside the
 * range must be refused. A run that fails (exit 1), crashes, or outlives the hang guard fails the
 * test. The base scenes are tiny (200 grains, a few hundredths of a time unit), so a case takes
 * about the executable's start-up; the guard is only a guard.
 *
 * usage: stress_scene_keys VIBRO SECTION   (SECTION: run, cg, dem, theory, output, render) */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <dirent.h>

#include "vibro/scene.h"

/* Hang guard per case, seconds (cases take well under a second on an idle machine). */
#define CASE_GUARD_S 120
/* Memory the largest grain count needs: on a machine with more, the 1e8-grain DEM case would
 * really run, for hours; it is then skipped. */
#define DEM_N_MAX_BYTES 1.67e12 /* (with dem.phase, the default: 16.7 kB per grain) */

typedef struct kv {
    const char *key, *value;
} kv;

/* Base scenes: a few collisions' worth of time, 200 grains. */
static const kv base_cg[] = {{"run.duration", "0.002"}, {"run.sample_dt", "0.002"}, {"cg.N", "200"},
                             {"cg.phi", "0.3"},         {"output.hdf5", "\"r.h5\""}, {NULL, NULL}};
static const kv base_dem[] = {{"run.duration", "0.002"}, {"run.sample_dt", "0.002"}, {"run.threads", "1"},
                              {"dem.N", "200"},          {"dem.phi", "0.3"},         {"output.hdf5", "\"r.h5\""},
                              {NULL, NULL}};
static const kv base_theory[] = {{"output.hdf5", "\"r.h5\""}, {NULL, NULL}};

/* Largest values whose runs are long by their nature, not by a fault: the test checks that
 * validation accepts them (vibro run --print-scene) instead of running them.
 * run.duration = 1e12: an active cg state for 1e12 tau-hat; cg.N = 1e6: the start-up melts a
 * million-disk lattice (N = 1e5: 9 s); dem.dt_per_tc = 1e5: about 1e9 steps per drive period. */
static const char *long_by_nature[] = {"run.duration", "cg.N", "dem.dt_per_tc", NULL};

/* Values inside the ranges that once passed validation and then failed at run time (exit 1 in
 * the DEM's guards, after the output existed): they must now run or be refused up front.
 * dem.v0 = 100 (its largest value, probed with the ends): grains that fast overlap the plates by
 * 0.0204 sigma > max_overlap = 0.02 at their first impacts. dem.f = 1e-3 Hz: gravity in drive
 * units is g / (sigma f^2) = 3.9e9 sigma f^2, grains fall onto the plates at 8e4 sigma f, faster
 * than the step resolves (a contact of fewer than 3.5 steps). And their neighbours that run:
 * dem.f = 1.5e-3 Hz, dem.v0 = 50 (60 is refused: a start overlap of 0.022 sigma is likely). */
static const struct {
    const char *key;
    double v;
} inner[] = {{"dem.f", 1e-3}, {"dem.f", 1.5e-3}, {"dem.v0", 60}, {"dem.v0", 50}, {NULL, 0}};

static int fails = 0;
static double guard_s = CASE_GUARD_S;

static void fmt_value(char *b, size_t n, const vb_scene_key *k, double v) {
    if (isinf(v)) {
        snprintf(b, n, "\"inf\"");
    } else if (k->type == VB_KEY_INT) {
        snprintf(b, n, "%.0f", v);
    } else {
        snprintf(b, n, "%.17g", v);
        if (!strpbrk(b, ".eEn")) strncat(b, ".0", n - strlen(b) - 1);
    }
}

static int dir_empty(const char *d) {
    DIR *dp = opendir(d);
    if (!dp) return 1; /* not created */
    struct dirent *e;
    int n = 0;
    while ((e = readdir(dp)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
    closedir(dp);
    return n == 0;
}

static void rm_rf(const char *d) {
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", d);
    if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", d);
}

/* Run vibro on scene, output in outdir; returns the exit status, 128 + signal, or -1 on timeout. */
static int run_vibro(const char *vibro, const char *scene, const char *outdir, const char *errfile, double *secs,
                     int print_only) {
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    fflush(stdout); /* (the child must not repeat what is buffered) */
    pid_t pid = fork();
    if (pid == 0) {
        FILE *ef = freopen(errfile, "w", stderr);
        FILE *of = freopen("/dev/null", "w", stdout);
        (void)ef;
        (void)of;
        if (print_only)
            execl(vibro, vibro, "run", scene, "-o", outdir, "--quiet", "--print-scene", (char *)NULL);
        else
            execl(vibro, vibro, "run", scene, "-o", outdir, "--quiet", (char *)NULL);
        _exit(127);
    }
    int st = 0;
    for (;;) {
        pid_t r = waitpid(pid, &st, WNOHANG);
        if (r == pid) break;
        clock_gettime(CLOCK_MONOTONIC, &t1);
        if ((double)(t1.tv_sec - t0.tv_sec) > guard_s) {
            kill(pid, SIGKILL);
            waitpid(pid, &st, 0);
            *secs = guard_s;
            return -1;
        }
        struct timespec nap = {0, 5000000};
        nanosleep(&nap, NULL);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    if (WIFSIGNALED(st)) return 128 + WTERMSIG(st);
    return WEXITSTATUS(st);
}

static void one_case(const char *vibro, const char *work, const vb_scene_key *k, double v, int allowed, int *ncase) {
    int engine = k->engine >= 0 ? k->engine : VB_ENGINE_CG;
    const kv *base = engine == VB_ENGINE_DEM ? base_dem : engine == VB_ENGINE_THEORY ? base_theory : base_cg;
    char val[64];
    fmt_value(val, sizeof val, k, v);
    if (engine == VB_ENGINE_DEM && !strcmp(k->key, "dem.N") && allowed && v >= 1e8) {
        long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
        if ((double)pages * (double)page > DEM_N_MAX_BYTES) {
            printf("  %-22s = %-26s skipped: this machine has the memory for it (the run would take hours)\n", k->key, val);
            return;
        }
    }
    char scene[600], out[600], errf[600];
    snprintf(scene, sizeof scene, "%s/case%d.cfg", work, *ncase);
    snprintf(out, sizeof out, "%s/out%d", work, *ncase);
    snprintf(errf, sizeof errf, "%s/err%d.txt", work, *ncase);
    (*ncase)++;
    FILE *f = fopen(scene, "w");
    if (!f) {
        perror(scene);
        fails++;
        return;
    }
    fprintf(f, "engine = \"%s\";\n", vb_engine_name((vb_engine_kind)engine));
    /* every section of the base and the key's own, the key replacing its base value */
    const char *secs[] = {"run", "cg", "dem", "theory", "output", "render"};
    size_t klen = strcspn(k->key, ".");
    for (size_t s = 0; s < sizeof secs / sizeof secs[0]; s++) {
        size_t sl = strlen(secs[s]);
        int own = klen == sl && !strncmp(k->key, secs[s], sl);
        int any = own;
        for (const kv *b = base; b->key; b++)
            if (!strncmp(b->key, secs[s], sl) && b->key[sl] == '.') any = 1;
        if (!any) continue;
        fprintf(f, "%s = {\n", secs[s]);
        for (const kv *b = base; b->key; b++) {
            if (strncmp(b->key, secs[s], sl) || b->key[sl] != '.' || !strcmp(b->key, k->key)) continue;
            /* a run as long as run.duration has one sample */
            if (!strcmp(k->key, "run.duration") && !strcmp(b->key, "run.sample_dt") && v > 0 && isfinite(v))
                fprintf(f, "  sample_dt = %s;\n", val);
            else
                fprintf(f, "  %s = %s;\n", b->key + sl + 1, b->value);
        }
        if (own) fprintf(f, "  %s = %s;\n", k->key + klen + 1, val);
        fputs("};\n", f);
    }
    fclose(f);
    double secs_taken = 0;
    int print_only = 0;
    if (allowed && k->type != VB_KEY_STRING && v == (k->hi_open ? nextafter(k->hi, -INFINITY) : k->hi))
        for (const char **q = long_by_nature; *q; q++) print_only |= !strcmp(*q, k->key);
    int st = run_vibro(vibro, scene, out, errf, &secs_taken, print_only);
    const char *verdict = NULL;
    int bad = 0;
    if (st == 0) {
        verdict = print_only ? "accepted (long by nature: validated, not run)" : "ran";
        if (!allowed) verdict = "FAIL: a value outside the range ran", bad = 1;
    } else if (st == 2) {
        verdict = "refused";
        if (!dir_empty(out)) verdict = "FAIL: refused, but files were written", bad = 1;
    } else if (st < 0) {
        verdict = "FAIL: still running at the hang guard", bad = 1;
    } else {
        verdict = st > 128 ? "FAIL: killed by a signal" : "FAIL: the run failed (exit 1)", bad = 1;
    }
    /* the first line of stderr says why it was refused or failed */
    char why[300] = "";
    FILE *ef = fopen(errf, "r");
    if (ef) {
        if (st != 0 && fgets(why, sizeof why, ef)) why[strcspn(why, "\n")] = '\0';
        fclose(ef);
    }
    printf("  %-22s = %-26s %s%s (exit %d, %.2f s)%s%s\n", k->key, val, allowed ? "" : "[outside] ", verdict, st,
           secs_taken, why[0] ? ": " : "", why);
    if (bad) fails++;
    rm_rf(out);
    remove(scene);
    remove(errf);
}

int main(int argc, char **argv) {
    if (argc == 4) guard_s = atof(argv[3]);
    if (argc != 3 && argc != 4) {
        fprintf(stderr, "usage: %s VIBRO SECTION\n", argv[0]);
        return 2;
    }
    const char *vibro = argv[1], *section = argv[2];
    char work[] = "/tmp/vibro-keys-XXXXXX";
    if (!mkdtemp(work)) {
        perror("mkdtemp");
        return 1;
    }
    int ncase = 0, nkeys = 0;
    size_t sl = strlen(section);
    for (int i = 0; i < vb_scene_key_count(); i++) {
        vb_scene_key k;
        vb_scene_key_get(i, &k);
        if (strncmp(k.key, section, sl) || k.key[sl] != '.') continue;
        if (k.type != VB_KEY_INT && k.type != VB_KEY_REAL) continue; /* booleans, strings, enums: no ends */
        nkeys++;
        int is_int = k.type == VB_KEY_INT;
        /* smallest allowed and just below */
        double lo_in = k.lo_open ? (is_int ? k.lo + 1 : nextafter(k.lo, INFINITY)) : k.lo;
        double lo_out = k.lo_open ? k.lo : (is_int ? k.lo - 1 : nextafter(k.lo, -INFINITY));
        one_case(vibro, work, &k, lo_in, 1, &ncase);
        one_case(vibro, work, &k, lo_out, 0, &ncase);
        if (k.allow_inf) { /* every finite value and inf: the largest finite and inf itself */
            one_case(vibro, work, &k, 1.7976931348623157e308, 1, &ncase);
            one_case(vibro, work, &k, INFINITY, 1, &ncase);
        } else {
            double hi_in = k.hi_open ? (is_int ? k.hi - 1 : nextafter(k.hi, -INFINITY)) : k.hi;
            double hi_out = k.hi_open ? k.hi : (is_int ? k.hi + 1 : nextafter(k.hi, INFINITY));
            one_case(vibro, work, &k, hi_in, 1, &ncase);
            one_case(vibro, work, &k, hi_out, 0, &ncase);
        }
        for (int q = 0; inner[q].key; q++)
            if (!strcmp(inner[q].key, k.key)) one_case(vibro, work, &k, inner[q].v, 1, &ncase);
    }
    rmdir(work);
    printf("%s: %d keys, %d cases, %d failed\n", section, nkeys, ncase, fails);
    if (nkeys == 0) {
        fprintf(stderr, "no numeric keys in section '%s'\n", section);
        return 1;
    }
    return fails ? 1 : 0;
}
