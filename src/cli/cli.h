/* vibro command-line internals shared by the subcommands: run context, progress, JSON summary.
 * Only src/cli includes this. */
#ifndef VIBRO_CLI_H
#define VIBRO_CLI_H

#include <stdio.h>
#include <cjson/cJSON.h>
#include "vibro/common.h"
#include "vibro/scene.h"
#include "vibro/h5out.h"

/* What `vibro run` hands to an engine driver. The driver runs the scene, writes its results into
 * ctx->h5 (already created, with /scene written; NULL when output.hdf5 = "none") and fills
 * ctx->summary with the keys documented in README ("JSON summary"). It returns a vb_status;
 * on VB_ERR_CANCEL it has written what was produced so far. */
typedef struct vb_run_ctx {
    const char *out_dir;   /* output directory ("." by default) */
    int force;             /* overwrite existing outputs */
    int json;              /* --json given */
    int quiet;             /* --quiet: no progress */
    vb_h5 *h5;             /* results file, or NULL */
    vb_bytes *resume_eng;  /* resuming (vibro run --resume): the checkpoint's engine snapshot, */
    vb_bytes *resume_rec;  /* and its record of samples; NULL for a fresh run */
    cJSON *summary;        /* JSON object to fill */
    vb_err err;            /* runtime error message */
    int no_state;          /* set by the driver: the run stopped before its engine existed */
} vb_run_ctx;

/* Options of one scene run (vibro run, vibro demo). */
typedef struct vb_run_opts {
    const char *out_dir;   /* output directory, created if missing ("." default) */
    int force;             /* overwrite existing outputs */
    int json;              /* print the JSON summary on stdout */
    int quiet;             /* no progress output */
    vb_bytes *resume_eng;  /* resuming: the checkpoint (see vb_run_ctx), else NULL */
    vb_bytes *resume_rec;
    const char *resume_from; /* the file it comes from */
} vb_run_opts;

/* Check the outputs of a validated scene (paths writable, nothing overwritten without force)
 * without creating anything. Returns VB_OK or VB_ERR_INPUT with err set. */
int vb_check_outputs(const vb_scene *sc, const vb_run_opts *o, vb_err *err);
/* What the scene's engine would refuse when it is built (the engine's own parameter
 * validation, every panel too) and a run that cannot fit in this machine's memory, checked
 * before any output exists: VB_OK or VB_ERR_INPUT with err set. Warns (vb_log) about a run
 * larger than the memory now available, and about run.threads beyond the machine's cores. */
int vb_run_precheck(const vb_scene *sc, vb_err *err);
/* The engines' parts of it (run_cg.c, run_dem.c): the parameter checks, and *bytes += the
 * estimated memory of the run. */
int vb_cg_scene_check(const vb_scene *sc, double *bytes, vb_err *err);
int vb_dem_scene_check(const vb_scene *sc, double *bytes, vb_err *err);
/* Run a validated scene: create outputs, dispatch to the engine driver, commit outputs (also
 * after a runtime error or Ctrl-C, with the status recorded), fill *summary (caller frees with
 * cJSON_Delete; may be NULL). Returns a vb_status. */
int vb_run_scene(const vb_scene *sc, const vb_run_opts *o, cJSON **summary);

/* Engine drivers (src/cli/run_<engine>.c). */
int vb_run_cg(const vb_scene *sc, vb_run_ctx *ctx);
int vb_run_dem(const vb_scene *sc, vb_run_ctx *ctx);
int vb_run_theory(const vb_scene *sc, vb_run_ctx *ctx);

/* Subcommands (src/cli/cmd_<name>.c): argv[0] is the subcommand name. */
int vb_cmd_run(int argc, char **argv);
int vb_cmd_theory(int argc, char **argv);
int vb_cmd_demo(int argc, char **argv);
int vb_cmd_help(int argc, char **argv);
int vb_cmd_sweep(int argc, char **argv);
int vb_cmd_transition(int argc, char **argv);
int vb_cmd_render(int argc, char **argv);
int vb_cmd_syncmap(int argc, char **argv);
int vb_cmd_export(int argc, char **argv);

/* Progress reporting: a bar with rate and ETA on a terminal, periodic log lines otherwise. */
typedef struct vb_progress {
    const char *what;
    double total;          /* total work units (e.g. simulated time) */
    double t_start, t_last;
    int tty, quiet;
    double last_frac;
} vb_progress;
void vb_progress_begin(vb_progress *p, const char *what, double total, int quiet);
/* done: work done so far; rate_label/rate: an extra rate shown (e.g. "coll/s"), may be NULL. */
void vb_progress_update(vb_progress *p, double done, const char *rate_label, double rate);
void vb_progress_end(vb_progress *p);

/* A usage error's tail on stderr: the usage lines of the command's help (up to its first blank
 * line) and where the whole help is ("see 'vibro CMD --help'"). */
void vb_usage_short(const char *usage, const char *cmd);

/* The unit of a JSON summary key of an engine's run (as its /results attribute states it),
 * "-" for dimensionless numbers and counts, NULL when the key is unknown. */
const char *vb_summary_unit(vb_engine_kind engine, const char *key);
/* The unit of a scene key, as 'vibro help scene' states it (NULL when the key is unknown). */
const char *vb_scene_key_unit(const vb_scene *sc, const char *key);

/* Join out_dir and name into buf (name absolute: used as is). */
/* An existing frame of the PNG sequence prefix ("dir/run" -> dir/run_NNNNNN.png, any NNNNNN):
 * 1 with its path in found, else 0. A run's sequence must not mix with another's. */
int vb_png_sequence_exists(const char *prefix, char *found, size_t len);
void vb_join_path(char *buf, size_t len, const char *dir, const char *name);
/* Print the JSON object to stdout (one line). */
void vb_json_print(cJSON *obj);

/* Install SIGINT/SIGTERM handlers that raise vb_cancel_request(). */
void vb_install_signal_handlers(void);

#endif
