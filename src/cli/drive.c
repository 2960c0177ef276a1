/* The common loop of the particle engines: samples (inside each runner), frames at exact frame
 * times to the H5MD trajectory and to the frame sink, progress, Ctrl-C, and side-by-side panels
 * that advance together frame by frame. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "outpath.h"
#include "runner.h"
#include "vibro/h5read.h"
#ifdef VIBRO_HAVE_SINK
#include "sink.h"
#endif

/* Times within this fraction of the frame interval coincide with a frame time. */
#define FRAME_EPS 1e-9
/* Without frames, advance in this many chunks so that progress lines keep coming. */
#define PROGRESS_CHUNKS 400

const vb_runner_ops *vb_runner_for(vb_engine_kind k) {
    switch (k) {
#ifdef VIBRO_HAVE_RUN_CG
    case VB_ENGINE_CG: return &vb_runner_cg;
#endif
#ifdef VIBRO_HAVE_RUN_DEM
    case VB_ENGINE_DEM: return &vb_runner_dem;
#endif
    default: return NULL;
    }
}

typedef struct lane {
    const vb_scene *sc;
    const vb_runner_ops *ops;
    void *st;
    vb_h5 *h5;
    cJSON *summary;
    vb_frame *f;
    long frames;
    double t;      /* time reached */
    int done;
    int ready;     /* the engine exists (open / resume succeeded): it has a state to save */
    int stopped;   /* ended before run.duration by run.stop_absorbed */
} lane;

static int emit(lane *l, vb_err *err) {
    if (l->ops->frame(l->st, l->f, err) != VB_OK) return err->code ? err->code : VB_ERR_RUNTIME;
    snprintf(l->f->label, sizeof l->f->label, "%s", l->sc->run.label);
    if (l->sc->output.trajectory && l->h5 && vb_h5md_append(l->h5, l->f, l->f->step) != 0)
        return vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot append frame %ld to the H5MD trajectory", l->sc->run.label, l->frames);
    l->frames++;
    return VB_OK;
}

/* /checkpoint/crc32: the CRC-32 over everything --resume trusts, the scene as this file holds it
 * included (vb_ck_read verifies it before anything is used). */
static int write_checksum(vb_h5 *h, const vb_bytes *eng, const vb_bytes *rec, double t, const char *at) {
    char *text = vb_h5_read_string(vb_h5_file(h), "/scene/text");
    if (!text) return -1;
    uint32_t crc = vb_ck_crc32(eng, rec, text, t, at);
    free(text);
    int fail = vb_h5_attr_long(h, "/checkpoint", "crc32", (long)crc);
    fail |= vb_h5_attr_string(h, "/checkpoint", "checksum",
                              "crc32 (zlib) over /scene/text, /checkpoint/engine, /checkpoint/record, t and at");
    return fail;
}

/* /checkpoint: the engine's snapshot and the runner's record, from which `vibro run --resume`
 * goes on as the run would have (see cmd_run.c). */
static int write_checkpoint(lane *l, const char *at, vb_err *err) {
    vb_bytes eng = {0}, rec = {0};
    double t = 0;
    int rc = l->ops->save(l->st, &eng, &rec, &t, err);
    if (rc == VB_OK) {
        int fail = vb_h5_write_snap(l->h5, "checkpoint/engine", &eng);
        fail |= vb_h5_write_snap(l->h5, "checkpoint/record", &rec);
        fail |= vb_h5_attr_double(l->h5, "/checkpoint", "t", t, "engine time");
        fail |= vb_h5_attr_string(l->h5, "/checkpoint", "at", at);
        fail |= vb_h5_attr_string(l->h5, "/checkpoint", "vibro_version", VB_VERSION_STRING);
        fail |= vb_h5_attr_long(l->h5, "/checkpoint", "format_version", VB_CK_FORMAT_VERSION);
        fail |= write_checksum(l->h5, &eng, &rec, t, at);
        if (fail) rc = vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot write /checkpoint to the HDF5 file", l->sc->run.label);
    }
    vb_bytes_free(&eng);
    vb_bytes_free(&rec);
    return rc;
}

/* The periodic checkpoint file of a single run (run.checkpoint_every): /scene and /checkpoint,
 * written atomically (a kill during the write leaves the previous one). */
static int write_checkpoint_file(lane *l, const vb_run_ctx *ctx, vb_err *err) {
    char path[1300];
    if (!l->h5 || !vb_scene_checkpoint_path(l->sc, ctx->out_dir, path, sizeof path)) return VB_OK;
    vb_h5 *h = vb_h5_create(path, 1, l->sc, err);
    if (!h) return err->code ? err->code : VB_ERR_RUNTIME;
    vb_h5 *keep = l->h5;
    l->h5 = h;
    int rc = write_checkpoint(l, "periodic checkpoint during the run", err);
    l->h5 = keep;
    if (rc != VB_OK) {
        vb_h5_abort(h);
        return rc;
    }
    return vb_h5_commit(h, err);
}

/* Run n lanes; movie: the scene whose output.png / output.mp4 / render.* make the images. */
static int drive_lanes(const vb_scene *movie, lane *ln, int n, vb_run_ctx *ctx) {
    int rc = VB_OK;
    double dtf = movie->output.frame_dt;
    int want_frames = dtf > 0;
    if (!want_frames) {
        for (int i = 0; i < n; i++) want_frames |= ln[i].sc->output.trajectory;
    }
    void *sink = NULL;
    for (int i = 0; i < n && rc == VB_OK; i++) {
        ln[i].ops = vb_runner_for(ln[i].sc->engine);
        if (!ln[i].ops) {
            rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "engine '%s' has no particle runner in this build",
                            vb_engine_name(ln[i].sc->engine));
            break;
        }
        if (ctx->resume_eng && n == 1)
            rc = ln[i].ops->resume(ln[i].sc, ctx->resume_eng, ctx->resume_rec, &ln[i].st, &ln[i].t, &ctx->err);
        else
            rc = ln[i].ops->open(ln[i].sc, &ln[i].st, &ctx->err);
        ln[i].ready = rc == VB_OK;
        if (rc == VB_OK && want_frames && !(ln[i].f = vb_frame_create(0)))
            rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "out of memory for frames");
    }
    if (rc == VB_OK && (movie->output.png[0] || movie->output.mp4[0] || movie->output.still[0])) {
#ifdef VIBRO_HAVE_SINK
        sink = vb_sink_open(movie, ctx->out_dir, ctx->force, &ctx->err);
        if (!sink && ctx->err.code != VB_OK) rc = ctx->err.code;
#else
        rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "this build has no renderer: output.png / output.mp4 cannot be written");
#endif
    }
    double total = 0;
    for (int i = 0; i < n; i++) total += ln[i].sc->run.duration;
    vb_progress pr;
    vb_progress_begin(&pr, n > 1 ? "panels" : vb_engine_name(ln[0].sc->engine), total, ctx->quiet);
    const vb_frame **set = calloc((size_t)n, sizeof *set);
    if (!set && rc == VB_OK) rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "out of memory");
    double tmax = 0;
    for (int i = 0; i < n; i++) tmax = fmax(tmax, ln[i].sc->run.duration);
    double step = want_frames ? dtf : tmax / PROGRESS_CHUNKS;
    /* a resumed run goes on from the first grid time after its checkpoint (frames at or before
     * it were made by the run that wrote the checkpoint) */
    long k_first = 0;
    if (n == 1 && ln[0].t > 0) {
        k_first = (long)floor(ln[0].t / step * (1 + FRAME_EPS)) + 1;
        ln[0].frames = want_frames ? k_first : 0;
        if (ln[0].t >= ln[0].sc->run.duration * (1 - FRAME_EPS)) ln[0].done = 1;
    }
    double ck_wall = vb_wall_time();
    for (long k = k_first; rc == VB_OK; k++) {
        double tk = fmin((double)k * step, tmax);
        int frame_now = want_frames;
        for (int i = 0; i < n && rc == VB_OK; i++) {
            lane *l = &ln[i];
            double dur = l->sc->run.duration;
            if (!l->done) {
                double target = fmin(tk, dur);
                if (target > l->t) rc = l->ops->advance(l->st, target, &ctx->err);
                l->t = target;
                if (target >= dur) l->done = 1;
                if (rc == VB_OK && !l->done && l->sc->run.stop_absorbed && l->ops->absorbed && l->ops->absorbed(l->st))
                    l->done = l->stopped = 1;
            }
            /* a panel that has ended shows its final state in the frames that follow */
            if (rc == VB_OK && frame_now && tk <= dur * (1 + FRAME_EPS))
                rc = emit(l, &ctx->err);
            set[i] = l->f;
        }
        if (rc != VB_OK) break;
        if (n == 1 && ln[0].sc->run.checkpoint_every > 0 && vb_wall_time() - ck_wall >= ln[0].sc->run.checkpoint_every &&
            !ln[0].done) {
            rc = write_checkpoint_file(&ln[0], ctx, &ctx->err);
            ck_wall = vb_wall_time();
            if (rc != VB_OK) break;
        }
#ifdef VIBRO_HAVE_SINK
        if (sink && frame_now) {
            rc = n > 1 ? vb_sink_push_panels(sink, set, n, &ctx->err) : vb_sink_push(sink, set[0], &ctx->err);
            if (rc != VB_OK) break;
        }
#endif
        double done = 0, rate = 0;
        const char *label = NULL;
        for (int i = 0; i < n; i++) {
            done += ln[i].t;
            rate += ln[i].ops->rate(ln[i].st, &label);
        }
        vb_progress_update(&pr, done, label, rate);
        if (tk >= tmax * (1 - FRAME_EPS)) break;
        int all_done = 1;
        for (int i = 0; i < n; i++) all_done &= ln[i].done;
        if (all_done) break; /* every lane stopped early (run.stop_absorbed) */
    }
    vb_progress_end(&pr);
    free(set);
    /* results of every lane, also after an error or Ctrl-C: what was produced is kept */
    for (int i = 0; i < n; i++) {
        if (!ln[i].st) continue;
        vb_err e2;
        vb_err_clear(&e2);
        if (!ln[i].ready) {
            /* stopped (Ctrl-C, SIGTERM) or failed while the engine was being built: there is no
             * state to checkpoint or analyse; the results file says so */
            ctx->no_state = 1;
            if (rc == VB_ERR_CANCEL && ctx->resume_eng)
                fprintf(stderr, "vibro: %s: interrupted while the engine was restored from the checkpoint: no "
                                "continuation written; the file resumed from is left as it was (resume it again)\n",
                        ln[i].sc->run.label);
            else if (rc == VB_ERR_CANCEL)
                fprintf(stderr, "vibro: %s: interrupted during start-up, before the engine existed: no state and no "
                                "/checkpoint to resume from (run the scene again)\n", ln[i].sc->run.label);
            if (ln[i].h5)
                vb_h5_attr_string(ln[i].h5, "/results", "stopped_in", "start-up: the engine was never created (no state, no checkpoint)");
            if (ln[i].summary) cJSON_AddStringToObject(ln[i].summary, "stopped_in", "start-up");
            continue;
        }
        if (ln[i].h5 && n == 1 && (rc == VB_ERR_CANCEL || (rc == VB_OK && ln[i].sc->output.checkpoint))) {
            int crc = write_checkpoint(&ln[i], rc == VB_ERR_CANCEL ? "interruption" : "end of run", &e2);
            if (crc != VB_OK && rc == VB_OK) {
                ctx->err = e2;
                rc = crc;
            }
            vb_err_clear(&e2);
        }
        int frc = ln[i].ops->finish(ln[i].st, rc, ln[i].h5, ln[i].summary, &e2);
        if (frc != VB_OK && rc == VB_OK) {
            ctx->err = e2;
            rc = frc;
        }
        if (ln[i].summary) cJSON_AddNumberToObject(ln[i].summary, "frames", (double)ln[i].frames);
        if (ln[i].sc->run.stop_absorbed && ln[i].ops->absorbed) {
            if (ln[i].summary) cJSON_AddBoolToObject(ln[i].summary, "stopped_absorbing", ln[i].stopped);
            if (ln[i].h5) vb_h5_attr_long(ln[i].h5, "/results", "stopped_absorbing", ln[i].stopped);
        }
    }
#ifdef VIBRO_HAVE_SINK
    if (sink) {
        vb_err e2;
        vb_err_clear(&e2);
        int src = vb_sink_close(sink, &e2);
        /* also after Ctrl-C: a movie that could not be put in place is a failure to report */
        if (src != VB_OK && (rc == VB_OK || rc == VB_ERR_CANCEL)) {
            ctx->err = e2;
            rc = src;
        } else if (src != VB_OK) {
            /* the run stopped on the movie's failed write: the close says where its frames are */
            const char *kept = strstr(e2.msg, "the partial movie ");
            size_t k = strlen(ctx->err.msg);
            if (kept && !strstr(ctx->err.msg, "the partial movie "))
                snprintf(ctx->err.msg + k, sizeof ctx->err.msg - k, "; %s", kept);
        }
    }
#endif
    for (int i = 0; i < n; i++) {
        if (ln[i].st) ln[i].ops->close(ln[i].st);
        vb_frame_destroy(ln[i].f);
    }
    return rc;
}

int vb_drive(const vb_scene *sc, vb_run_ctx *ctx) {
    lane l;
    memset(&l, 0, sizeof l);
    l.sc = sc;
    l.h5 = ctx->h5;
    l.summary = ctx->summary;
    return drive_lanes(sc, &l, 1, ctx);
}

int vb_drive_panels(const vb_scene *sc, vb_run_ctx *ctx) {
    int n = sc->npanels;
    vb_scene *ps = calloc((size_t)n, sizeof *ps);
    lane *ln = calloc((size_t)n, sizeof *ln);
    vb_scene_errors *e = calloc(1, sizeof *e);
    int rc = VB_OK;
    if (!ps || !ln || !e) rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "out of memory");
    for (int i = 0; i < n && rc == VB_OK; i++) {
        e->n = 0;
        if (vb_scene_panel_resolve(sc, i, &ps[i], e) != 0) {
            rc = vb_err_set(&ctx->err, VB_ERR_INPUT, "%s", e->msg[0]);
            break;
        }
        ln[i].sc = &ps[i];
        ln[i].summary = cJSON_CreateObject();
        cJSON_AddStringToObject(ln[i].summary, "engine", vb_engine_name(ps[i].engine));
        cJSON_AddStringToObject(ln[i].summary, "label", ps[i].run.label);
        char path[1200];
        if (vb_scene_h5_path(&ps[i], ctx->out_dir, path, sizeof path)) {
            ln[i].h5 = vb_h5_create(path, ctx->force, &ps[i], &ctx->err);
            if (!ln[i].h5) rc = ctx->err.code ? ctx->err.code : VB_ERR_RUNTIME;
            cJSON_AddStringToObject(ln[i].summary, "hdf5", path);
            if (ctx->h5) {
                char key[32];
                snprintf(key, sizeof key, "panel_%d", i + 1);
                vb_h5_attr_string(ctx->h5, "/results", key, path);
            }
        }
    }
    if (rc == VB_OK) rc = drive_lanes(sc, ln, n, ctx);
    const char *status = rc == VB_OK ? "ok" : rc == VB_ERR_CANCEL ? "interrupted" : "failed";
    cJSON *arr = cJSON_AddArrayToObject(ctx->summary, "panels");
    for (int i = 0; i < n && ps && ln; i++) {
        if (ln[i].h5) {
            vb_h5_attr_string(ln[i].h5, "/results", "status", status);
            vb_err e2;
            vb_err_clear(&e2);
            if (vb_h5_commit(ln[i].h5, &e2) != VB_OK) {
                /* also after Ctrl-C: a panel's results not in place is a failure, named */
                if (rc == VB_OK || rc == VB_ERR_CANCEL) {
                    ctx->err = e2;
                    rc = VB_ERR_RUNTIME;
                } else {
                    fprintf(stderr, "vibro: %s\n", e2.msg);
                }
            }
        }
        if (ln[i].summary) cJSON_AddItemToArray(arr, ln[i].summary);
    }
    if (ctx->h5) vb_h5_attr_long(ctx->h5, "/results", "panels", n);
    free(ps);
    free(ln);
    free(e);
    return rc;
}
