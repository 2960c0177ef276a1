/* vibro run: load a scene, apply --set overrides, validate everything, then run it. */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include "outpath.h"
#include "runner.h"
#include "vibro/h5read.h"

static const char *run_usage =
    "usage: vibro run SCENE [--set KEY=VALUE]... [-o DIR] [--json] [--force] [--quiet] [--verbose] [--print-scene]\n"
    "       vibro run --resume RUN.h5 [--set run.duration=T]... [-o DIR] [--json] [--force] [--quiet]\n"
    "\n"
    "Run one scene file (libconfig syntax; see 'vibro help scene' for every key).\n"
    "\n"
    "With --resume, continue the run whose results file RUN.h5 holds a /checkpoint: a run\n"
    "interrupted by Ctrl-C or SIGTERM writes one, and so does any run with output.checkpoint =\n"
    "true (to extend it: --set run.duration=LONGER). RUN.h5 may also be the\n"
    "<results>.checkpoint.h5 file that run.checkpoint_every writes during a run (for a run that\n"
    "was killed outright). The scene is the one stored in RUN.h5; only run.duration,\n"
    "run.transient, run.threads, run.label, run.checkpoint_every, output.hdf5 and\n"
    "output.checkpoint may be changed. The new results file holds the whole run from t = 0: the\n"
    "same time series and results, sample for sample, as a run that was never stopped. Without\n"
    "-o it is written beside RUN.h5 (for X.checkpoint.h5: as X), replacing the file it continues\n"
    "(other existing files need --force).\n"
    "Trajectories and images are not continued: scenes that write them cannot be resumed.\n"
    "\n"
    "  -s, --set KEY=VALUE  override a scene key, e.g. --set cg.phi=0.35 (repeatable)\n"
    "  -o, --out DIR        directory for the outputs (created if missing; default .)\n"
    "      --json           print a one-line JSON summary on stdout at the end ('vibro help json')\n"
    "  -f, --force          overwrite existing output files\n"
    "  -q, --quiet          no progress output and no summary line (errors and warnings stay)\n"
    "  -v, --verbose        the summary line even with --quiet\n"
    "      --print-scene    print the resolved scene (defaults and overrides applied) and exit\n"
    "      --resume RUN.h5  continue the run of RUN.h5 from its checkpoint (see above)\n"
    "  -h, --help           this help\n"
    "\n"
    "Exit status: 0 success, 1 runtime failure, 2 bad usage or bad input (nothing written),\n"
    "130 interrupted (the outputs hold what was produced).\n";

/* Check a path's parent relative to a directory that may not exist yet (it will be created). */
static int check_one(const char *path, const vb_run_opts *o, vb_err *err) {
    struct stat st;
    if (stat(o->out_dir, &st) != 0) return VB_OK; /* fresh directory: nothing can be overwritten */
    return vb_h5_check_path(path, o->force, err);
}

int vb_check_outputs(const vb_scene *sc, const vb_run_opts *o, vb_err *err) {
    char p[1200];
    struct stat st;
    if (stat(o->out_dir, &st) == 0 && !S_ISDIR(st.st_mode))
        return vb_err_set(err, VB_ERR_INPUT, "-o %s: exists and is not a directory", o->out_dir);
    if (vb_scene_h5_path(sc, o->out_dir, p, sizeof p) && check_one(p, o, err)) return err->code;
    const char *files[2] = {sc->output.mp4, sc->output.still};
    for (int k = 0; k < 2; k++) {
        if (!files[k][0]) continue;
        vb_join_path(p, sizeof p, o->out_dir, files[k]);
        if (check_one(p, o, err)) return err->code;
    }
    for (int k = 0; k < sc->npanels; k++) {
        vb_scene *ps = malloc(sizeof *ps);
        vb_scene_errors *e = calloc(1, sizeof *e);
        int bad = !ps || !e;
        if (!bad && vb_scene_panel_resolve(sc, k, ps, e) == 0 && vb_scene_h5_path(ps, o->out_dir, p, sizeof p))
            bad = check_one(p, o, err) != VB_OK;
        free(ps);
        free(e);
        if (bad) return err->code ? err->code : vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
    }
    if (sc->output.png[0]) {
        /* any existing frame of the sequence (not only the first): the frames would mix */
        char found[1300];
        vb_join_path(p, sizeof p, o->out_dir, sc->output.png);
        if (!o->force && vb_png_sequence_exists(p, found, sizeof found))
            return vb_err_set(err, VB_ERR_INPUT, "output.png = \"%s\": %s exists; use --force to overwrite the sequence",
                              sc->output.png, found);
    }
    return VB_OK;
}

/* Bytes of memory on this machine, and available now (MemAvailable; -1 if unknown). */
static double machine_memory(double *available) {
    *available = -1;
    FILE *f = fopen("/proc/meminfo", "r");
    if (f) {
        char line[256];
        while (fgets(line, sizeof line, f)) {
            long long kb;
            if (sscanf(line, "MemAvailable: %lld kB", &kb) == 1) *available = 1024.0 * (double)kb;
        }
        fclose(f);
    }
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0 ? (double)pages * (double)page : -1;
}

static int engine_check(const vb_scene *sc, double *bytes, vb_err *err) {
    switch (sc->engine) {
#ifdef VIBRO_HAVE_RUN_CG
    case VB_ENGINE_CG: return vb_cg_scene_check(sc, bytes, err);
#endif
#ifdef VIBRO_HAVE_RUN_DEM
    case VB_ENGINE_DEM: return vb_dem_scene_check(sc, bytes, err);
#endif
    default: return VB_OK;
    }
}

int vb_run_precheck(const vb_scene *sc, vb_err *err) {
    double bytes = 0;
    if (sc->npanels) {
        vb_scene *ps = malloc(sizeof *ps);
        vb_scene_errors *e = calloc(1, sizeof *e);
        if (!ps || !e) {
            free(ps);
            free(e);
            return vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
        }
        int rc = VB_OK;
        for (int k = 0; k < sc->npanels && rc == VB_OK; k++) {
            e->n = 0;
            if (vb_scene_panel_resolve(sc, k, ps, e) != 0) continue; /* validation reported it */
            rc = engine_check(ps, &bytes, err);
            if (rc != VB_OK) {
                char m[sizeof err->msg];
                snprintf(m, sizeof m, "%s", err->msg);
                vb_err_set(err, rc, "panels[%d]: %s", k, m);
            }
        }
        free(ps);
        free(e);
        if (rc != VB_OK) return rc;
    } else if (engine_check(sc, &bytes, err) != VB_OK) {
        return err->code;
    }
    /* memory: refuse what cannot fit in the machine at all (the run would swap or be killed
     * hours in); warn when it exceeds what is available now */
    double avail, total = machine_memory(&avail);
    if (total > 0 && bytes > total)
        return vb_err_set(err, VB_ERR_INPUT,
                          "the run needs about %.3g GB of memory (estimated from the measured bytes per grain), more "
                          "than this machine's %.3g GB: fewer grains (dem.N / cg.N)",
                          bytes / 1e9, total / 1e9);
    if (avail > 0 && bytes > avail)
        vb_log(VB_LOG_WARN, "the run needs about %.3g GB of memory, more than the %.3g GB available now", bytes / 1e9,
               avail / 1e9);
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    if (sc->engine == VB_ENGINE_DEM && cores > 0 && sc->run.threads > cores)
        vb_log(VB_LOG_WARN,
               "run.threads = %d: more than the %ld cores of this machine; the run uses %ld (threads without a core "
               "wait for time slices at the two barriers of every step: 1024 threads on 200 grains ran 10^4 times "
               "slower; the results do not depend on the count)",
               sc->run.threads, cores, cores);
    return VB_OK;
}

/* /results holds every scalar of the JSON summary: what an engine driver did not write itself
 * (e.g. T_ss_err_converged, engine, seed, frames) is added here; booleans as 0/1 integers, null
 * as NaN, arrays and objects (theory rows, panels) stay in their own datasets and files. */
static void results_from_summary(vb_h5 *h5, const cJSON *summary, const vb_scene *sc) {
    hid_t file = vb_h5_file(h5);
    for (const cJSON *it = summary->child; it; it = it->next) {
        if (!it->string || !strcmp(it->string, "hdf5")) continue; /* the file itself */
        if (H5Aexists_by_name(file, "/results", it->string, H5P_DEFAULT) > 0) continue;
        if (cJSON_IsBool(it))
            vb_h5_attr_long(h5, "/results", it->string, cJSON_IsTrue(it) ? 1 : 0);
        else if (cJSON_IsNumber(it))
            vb_h5_attr_double(h5, "/results", it->string, it->valuedouble, vb_summary_unit(sc->engine, it->string));
        else if (cJSON_IsNull(it))
            vb_h5_attr_double(h5, "/results", it->string, NAN, NULL);
        else if (cJSON_IsString(it))
            vb_h5_attr_string(h5, "/results", it->string, it->valuestring);
    }
}

static int dispatch(const vb_scene *sc, vb_run_ctx *ctx) {
    if (sc->npanels) return vb_drive_panels(sc, ctx);
    switch (sc->engine) {
#ifdef VIBRO_HAVE_RUN_CG
    case VB_ENGINE_CG: return vb_run_cg(sc, ctx);
#endif
#ifdef VIBRO_HAVE_RUN_DEM
    case VB_ENGINE_DEM: return vb_run_dem(sc, ctx);
#endif
#ifdef VIBRO_HAVE_RUN_THEORY
    case VB_ENGINE_THEORY: return vb_run_theory(sc, ctx);
#endif
    default:
        return vb_err_set(&ctx->err, VB_ERR_RUNTIME, "engine '%s' is not part of this build", vb_engine_name(sc->engine));
    }
}

int vb_run_scene(const vb_scene *sc, const vb_run_opts *o, cJSON **summary) {
    vb_run_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.out_dir = o->out_dir;
    ctx.force = o->force;
    ctx.json = o->json;
    ctx.quiet = o->quiet;
    ctx.resume_eng = o->resume_eng;
    ctx.resume_rec = o->resume_rec;
    if (summary) *summary = NULL;
    if (vb_run_precheck(sc, &ctx.err) != VB_OK || vb_check_outputs(sc, o, &ctx.err) != VB_OK) {
        fprintf(stderr, "vibro: %s\n", ctx.err.msg);
        return ctx.err.code;
    }
    if (vb_mkdir_p(o->out_dir) != 0) {
        fprintf(stderr, "vibro: -o %s: cannot create directory: %s\n", o->out_dir, strerror(errno));
        return VB_ERR_INPUT;
    }
    char h5path[1200];
    if (vb_scene_h5_path(sc, o->out_dir, h5path, sizeof h5path)) {
        ctx.h5 = vb_h5_create(h5path, o->force, sc, &ctx.err);
        if (!ctx.h5) {
            fprintf(stderr, "vibro: %s\n", ctx.err.msg);
            return ctx.err.code ? ctx.err.code : VB_ERR_RUNTIME;
        }
    } else {
        h5path[0] = '\0';
    }
    ctx.summary = cJSON_CreateObject();
    cJSON_AddStringToObject(ctx.summary, "engine", vb_engine_name(sc->engine));
    cJSON_AddStringToObject(ctx.summary, "label", sc->run.label);
    cJSON_AddNumberToObject(ctx.summary, "seed", (double)vb_scene_seed(sc));
    if (o->resume_from) {
        cJSON_AddStringToObject(ctx.summary, "resumed_from", o->resume_from);
        if (ctx.h5) vb_h5_attr_string(ctx.h5, "/results", "resumed_from", o->resume_from);
    }
    double t0 = vb_wall_time();
    int rc = dispatch(sc, &ctx);
    double wall = vb_wall_time() - t0;
    const char *status = rc == VB_OK ? "ok" : rc == VB_ERR_CANCEL ? "interrupted" : "failed";
    if (!cJSON_GetObjectItem(ctx.summary, "wall_s")) cJSON_AddNumberToObject(ctx.summary, "wall_s", wall);
    if (rc != VB_OK && rc != VB_ERR_CANCEL) {
        if (!ctx.err.msg[0]) snprintf(ctx.err.msg, sizeof ctx.err.msg, "run failed");
        fprintf(stderr, "vibro: %s\n", ctx.err.msg);
    } else if (rc == VB_ERR_CANCEL && !(ctx.no_state && o->resume_from)) {
        fprintf(stderr, "vibro: interrupted; saving what was produced\n");
    }
    if (ctx.h5 && rc != VB_OK && ctx.no_state && o->resume_from) {
        /* interrupted while the engine was restored, or the restore refused the snapshot: a
         * continuation without a state would replace the checkpoint it was resumed from;
         * nothing is written (the driver said so) */
        vb_h5_abort(ctx.h5);
        ctx.h5 = NULL;
    }
    if (ctx.h5) {
        vb_h5_attr_string(ctx.h5, "/results", "status", status);
        if (rc != VB_OK && rc != VB_ERR_CANCEL) vb_h5_attr_string(ctx.h5, "/results", "error", ctx.err.msg);
        vb_h5_attr_double(ctx.h5, "/results", "wall_s", wall, "s");
        results_from_summary(ctx.h5, ctx.summary, sc);
        vb_err e2;
        vb_err_clear(&e2);
        if (vb_h5_commit(ctx.h5, &e2) != VB_OK) {
            /* the results are not where they belong: a failed run, whatever the engine did */
            fprintf(stderr, "vibro: %s\n", e2.msg);
            if (rc == VB_OK || rc == VB_ERR_CANCEL) {
                rc = VB_ERR_RUNTIME;
                ctx.err = e2;
            }
        } else {
            cJSON_AddStringToObject(ctx.summary, "hdf5", h5path);
            /* the results file now holds what the periodic checkpoint file held (and /checkpoint
             * itself when the run was interrupted) */
            char ck[1300];
            if (sc->run.checkpoint_every > 0 && !sc->npanels && vb_scene_checkpoint_path(sc, o->out_dir, ck, sizeof ck))
                remove(ck);
        }
    }
    /* the status after the commit: "ok" only when the results are in place */
    status = rc == VB_OK ? "ok" : rc == VB_ERR_CANCEL ? "interrupted" : "failed";
    cJSON_AddStringToObject(ctx.summary, "status", status);
    if (rc != VB_OK && rc != VB_ERR_CANCEL) cJSON_AddStringToObject(ctx.summary, "error", ctx.err.msg);
    if (o->json) vb_json_print(ctx.summary);
    if (summary)
        *summary = ctx.summary;
    else
        cJSON_Delete(ctx.summary);
    return rc;
}

static void print_errors(const vb_scene_errors *e) {
    int shown = e->n < 64 ? e->n : 64;
    for (int i = 0; i < shown; i++) fprintf(stderr, "vibro: %s\n", e->msg[i]);
    if (e->n > shown) fprintf(stderr, "vibro: ... and %d more errors\n", e->n - shown);
}

/* The keys a resumed run may change: the engine's state comes from the checkpoint, so every
 * key that shapes it stays as the checkpoint's scene has it. */
static int resume_key_ok(const char *assignment) {
    static const char *ok[] = {"run.duration", "run.transient", "run.threads", "run.label", "run.checkpoint_every",
                               "output.hdf5", "output.checkpoint"};
    size_t len = strcspn(assignment, "=");
    for (size_t k = 0; k < sizeof ok / sizeof ok[0]; k++)
        if (strlen(ok[k]) == len && !strncmp(assignment, ok[k], len)) return 1;
    return 0;
}

/* Remove the temporary files "<path>.tmp-<pid>" that runs killed outright left behind (their
 * process no longer exists): the run about to write path continues theirs. */
static void remove_stale_tmp(const char *path) {
    char dir[1200];
    snprintf(dir, sizeof dir, "%s", path);
    char *slash = strrchr(dir, '/');
    const char *base = slash ? slash + 1 : path;
    if (slash)
        *slash = '\0';
    else
        snprintf(dir, sizeof dir, ".");
    char prefix[1300];
    snprintf(prefix, sizeof prefix, "%s.tmp-", base);
    size_t np = strlen(prefix);
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (strncmp(e->d_name, prefix, np) != 0) continue;
        char *end;
        long pid = strtol(e->d_name + np, &end, 10);
        if (pid <= 0 || *end || pid == (long)getpid() || kill((pid_t)pid, 0) == 0 || errno != ESRCH) continue;
        char stale[2600];
        snprintf(stale, sizeof stale, "%s/%s", dir, e->d_name);
        if (remove(stale) == 0) vb_log(VB_LOG_INFO, "removed %s, left by a run that was killed", stale);
    }
    closedir(d);
}

/* vibro run --resume FILE: the scene and the checkpoint from FILE, the allowed overrides, then
 * the run from the checkpoint on. Everything is read before any output is created. */
/* Without -o, the directory that puts the continuation of the run resumed from path where that
 * run's results file is: path itself, or X for the periodic checkpoint file X.checkpoint.h5
 * (out gets the directory; a results file renamed since keeps its directory, not its name). */
static void resume_out_dir(const vb_scene *sc, const char *path, char *out, size_t len) {
    char target[1200], rel[1200];
    snprintf(target, sizeof target, "%s", path);
    size_t nt = strlen(target);
    const char *ck = ".checkpoint.h5";
    if (nt > strlen(ck) && !strcmp(target + nt - strlen(ck), ck)) target[nt -= strlen(ck)] = '\0';
    snprintf(out, len, ".");
    if (!vb_scene_h5_path(sc, ".", rel, sizeof rel) || rel[0] == '/') return;
    size_t nr = strlen(rel);
    if (nt > nr && target[nt - nr - 1] == '/' && !strcmp(target + nt - nr, rel)) {
        snprintf(out, len, "%.*s", (int)(nt - nr - 1), target);
        if (!out[0]) snprintf(out, len, "/");
        return;
    }
    char *slash = strrchr(target, '/');
    if (slash) snprintf(out, len, "%.*s", slash == target ? 1 : (int)(slash - target), target);
}

static int run_resume(const char *path, const char **sets, int nsets, vb_run_opts *o, int print_scene, int out_given) {
    struct stat sst;
    if (stat(path, &sst) != 0) {
        fprintf(stderr, "vibro run: --resume %s: %s\n", path, strerror(errno));
        return VB_ERR_INPUT;
    }
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) {
        fprintf(stderr, "vibro run: --resume %s: cannot open as HDF5\n", path);
        return VB_ERR_INPUT;
    }
    /* the scene, the snapshot, the record, t and at, verified against their checksum */
    vb_checkpoint ck;
    vb_err rerr;
    vb_err_clear(&rerr);
    int rc = vb_ck_read(file, &ck, &rerr);
    H5Fclose(file);
    if (rc != VB_OK) fprintf(stderr, "vibro run: --resume %s: %s\n", path, rerr.msg);
    char *text = ck.text;
    double t_ck = ck.t;
    vb_scene sc;
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    vb_scene_errors *errs = calloc(1, sizeof *errs);
    if (rc == VB_OK && !errs) rc = VB_ERR_RUNTIME;
    if (rc == VB_OK) {
        vb_scene_load_string(&sc, text, path, errs);
        for (int i = 0; i < nsets; i++) {
            if (resume_key_ok(sets[i]))
                vb_scene_set(&sc, sets[i], errs);
            else if (errs->n < (int)(sizeof errs->msg / sizeof errs->msg[0]))
                snprintf(errs->msg[errs->n++], sizeof errs->msg[0],
                         "--set %.*s: a resumed run keeps the scene of its checkpoint; only run.duration, "
                         "run.transient, run.threads, run.label, run.checkpoint_every, output.hdf5 and "
                         "output.checkpoint may change",
                         (int)strcspn(sets[i], "="), sets[i]);
        }
        vb_scene_validate(&sc, errs);
        int nerr = errs->n;
        if (!nerr && (sc.npanels || sc.output.trajectory || sc.output.png[0] || sc.output.mp4[0] || sc.output.still[0])) {
            fprintf(stderr,
                    "vibro: --resume %s: its scene writes %s, which a resumed run cannot continue (run the scene again, "
                    "or without those outputs)\n",
                    path,
                    sc.npanels ? "panels" : sc.output.trajectory ? "a trajectory (output.trajectory)" : "images (output.png / output.mp4 / output.still)");
            rc = VB_ERR_INPUT;
        } else if (!nerr && !(sc.run.duration > t_ck)) {
            fprintf(stderr,
                    "vibro: run.duration = %g: the checkpoint of %s is at t = %g; a resumed run must end later (--set "
                    "run.duration=T)\n",
                    sc.run.duration, path, t_ck);
            rc = VB_ERR_INPUT;
        } else if (nerr) {
            print_errors(errs);
            fprintf(stderr, "vibro: %d error%s resuming %s; nothing was run or written\n", nerr, nerr > 1 ? "s" : "", path);
            rc = VB_ERR_INPUT;
        }
    }
    free(errs);
    /* the snapshot must be the one the scene describes, checked before any output exists */
    if (rc == VB_OK) {
        const vb_runner_ops *ops = vb_runner_for(sc.engine);
        if (!ops) {
            fprintf(stderr, "vibro run: --resume %s: engine \"%s\" (in /scene/text) has no checkpoints in this build\n", path,
                    vb_engine_name(sc.engine));
            rc = VB_ERR_INPUT;
        } else if (ops->check(&sc, &ck.eng, &ck.rec, &rerr) != VB_OK) {
            fprintf(stderr, "vibro run: --resume %s: %s\n", path, rerr.msg);
            rc = rerr.code == VB_ERR_RUNTIME ? VB_ERR_RUNTIME : VB_ERR_INPUT;
        }
    }
    if (rc == VB_OK && print_scene) vb_scene_write(&sc, stdout);
    if (rc == VB_OK && !print_scene) {
        /* the continuation goes where the run's results are (unless -o says otherwise) and
         * replaces the file it continues; other existing files need --force */
        char out[1200], a[PATH_MAX], b[PATH_MAX], dir[1200];
        if (!out_given) {
            resume_out_dir(&sc, path, dir, sizeof dir);
            o->out_dir = dir;
        }
        if (vb_scene_h5_path(&sc, o->out_dir, out, sizeof out)) {
            if (realpath(path, a) && realpath(out, b) && !strcmp(a, b)) o->force = 1;
            remove_stale_tmp(out);
        }
        o->resume_eng = &ck.eng;
        o->resume_rec = &ck.rec;
        o->resume_from = path;
        vb_install_signal_handlers();
        rc = vb_run_scene(&sc, o, NULL);
    }
    vb_ck_free(&ck);
    return rc;
}

int vb_cmd_run(int argc, char **argv) {
    static const struct option longopts[] = {{"set", required_argument, 0, 's'},  {"out", required_argument, 0, 'o'},
                                             {"json", no_argument, 0, 'j'},        {"force", no_argument, 0, 'f'},
                                             {"quiet", no_argument, 0, 'q'},       {"print-scene", no_argument, 0, 'P'},
                                             {"help", no_argument, 0, 'h'},        {"resume", required_argument, 0, 'R'},
                                             {"verbose", no_argument, 0, 'v'},     {0, 0, 0, 0}};
    vb_run_opts o = {".", 0, 0, 0, NULL, NULL, NULL};
    const char *resume = NULL;
    int print_scene = 0, out_given = 0, verbose = 0;
    const char **sets = calloc((size_t)argc + 1, sizeof *sets);
    int nsets = 0, usage_errors = 0;
    optind = 1;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "s:o:fqvh", longopts, NULL)) != -1) {
        switch (c) {
        case 's': sets[nsets++] = optarg; break;
        case 'o':
            o.out_dir = optarg;
            out_given = 1;
            break;
        case 'j': o.json = 1; break;
        case 'f': o.force = 1; break;
        case 'q': o.quiet = 1; break;
        case 'v': verbose = 1; break;
        case 'P': print_scene = 1; break;
        case 'R': resume = optarg; break;
        case 'h':
            fputs(run_usage, stdout);
            free(sets);
            return 0;
        default:
            if (optopt)
                fprintf(stderr, "vibro run: option -%c: unknown or missing its value\n", optopt);
            else
                fprintf(stderr, "vibro run: %s: unknown option or missing value\n", argv[optind - 1]);
            usage_errors++;
        }
    }
    int npos = argc - optind;
    if (resume && npos != 0) {
        fprintf(stderr, "vibro run: --resume %s takes no SCENE file (the scene is the one stored in it)\n", resume);
        usage_errors++;
    } else if (!resume && npos != 1) {
        fprintf(stderr, "vibro run: %s\n", npos == 0 ? "missing SCENE file" : "exactly one SCENE file expected");
        usage_errors++;
    }
    if (usage_errors) {
        vb_usage_short(run_usage, "run");
        free(sets);
        return VB_ERR_INPUT;
    }
    /* --quiet: no progress and no summary line (warnings and errors stay); --verbose: the
     * summary line again */
    vb_log_set_level(o.quiet && !verbose ? VB_LOG_WARN : VB_LOG_INFO);
    if (resume) {
        int rc = run_resume(resume, sets, nsets, &o, print_scene, out_given);
        free(sets);
        return rc;
    }
    vb_scene sc;
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    vb_scene_errors *errs = calloc(1, sizeof *errs);
    /* every problem at once: the file, the overrides, then the combinations */
    vb_scene_load(&sc, argv[optind], errs);
    for (int i = 0; i < nsets; i++) vb_scene_set(&sc, sets[i], errs);
    vb_scene_validate(&sc, errs);
    free(sets);
    if (errs->n) {
        print_errors(errs);
        fprintf(stderr, "vibro: %d error%s in scene %s; nothing was run or written\n", errs->n, errs->n > 1 ? "s" : "",
                argv[optind]);
        free(errs);
        return VB_ERR_INPUT;
    }
    free(errs);
    if (print_scene) {
        vb_scene_write(&sc, stdout);
        return 0;
    }
    vb_install_signal_handlers();
    return vb_run_scene(&sc, &o, NULL);
}
