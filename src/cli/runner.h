/* Engine runners: the steps every particle engine driver shares, behind one interface, so that
 * one loop (drive.c) handles frames, trajectories, the frame sink, progress, Ctrl-C and
 * side-by-side panels advancing in lockstep for every engine. Only src/cli includes this. */
#ifndef VIBRO_RUNNER_H
#define VIBRO_RUNNER_H

#include <cjson/cJSON.h>
#include "vibro/common.h"
#include "vibro/frame.h"
#include "vibro/h5out.h"
#include "vibro/scene.h"
#include "cli.h"

typedef struct vb_runner_ops {
    const char *name;
    /* Build the engine from a validated scene at t = 0 and record the first sample. */
    int (*open)(const vb_scene *sc, void **state, vb_err *err);
    /* Advance to time t (engine units, >= now), recording a sample every run.sample_dt on the way. */
    int (*advance)(void *state, double t, vb_err *err);
    /* Fill f with the grains at the current time. */
    int (*frame)(void *state, vb_frame *f, vb_err *err);
    /* Work rate so far for the progress line (e.g. collisions per second), and its label. */
    double (*rate)(void *state, const char **label);
    /* Steady-state analysis; write /timeseries and /results into h5 (may be NULL) and the
     * engine's keys into summary. status: VB_OK, VB_ERR_CANCEL or a runtime failure. */
    int (*finish)(void *state, int status, vb_h5 *h5, cJSON *summary, vb_err *err);
    void (*close)(void *state);
    /* Checkpoint: append the engine's snapshot to eng and the runner's own record (the samples
     * so far and their counters) to rec; *t gets the engine's time. */
    int (*save)(void *state, vb_bytes *eng, vb_bytes *rec, double *t, vb_err *err);
    /* Like open, from a checkpoint of a run of the same scene (eng, rec as save wrote them);
     * *t gets the time the run continues from. */
    int (*resume)(const vb_scene *sc, vb_bytes *eng, vb_bytes *rec, void **state, double *t, vb_err *err);
    /* Before anything is created for a resume: does the snapshot eng belong to the scene sc (its
     * engine, N, box and every parameter that shapes the dynamics), and do eng and rec hold every
     * field resume reads, of its type and size? VB_OK or VB_ERR_INPUT. */
    int (*check)(const vb_scene *sc, const vb_bytes *eng, const vb_bytes *rec, vb_err *err);
    /* Is the run absorbing now, so that run.stop_absorbed may end it? NULL: the engine needs no
     * early stop (cg jumps an absorbed layer to the end exactly). */
    int (*absorbed)(void *state);
} vb_runner_ops;

extern const vb_runner_ops vb_runner_cg;
extern const vb_runner_ops vb_runner_dem;

/* The runner of a scene's engine (NULL for engines without particles). */
const vb_runner_ops *vb_runner_for(vb_engine_kind k);

/* Run one scene (no panels) through its runner: samples, frames to the H5MD trajectory and the
 * sink, progress; used by vb_run_cg / vb_run_dem. */
int vb_drive(const vb_scene *sc, vb_run_ctx *ctx);

/* Run a scene with panels: every panel is its own run with its own HDF5 file; all advance in
 * lockstep, frame by frame, into one side-by-side movie. Fills ctx->summary with "panels": [...]. */
int vb_drive_panels(const vb_scene *sc, vb_run_ctx *ctx);

#endif
