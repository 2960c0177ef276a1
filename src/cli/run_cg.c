/* Driver of the "cg" engine (coarse-grained event-driven disks, vibro/cg.h) for `vibro run`.
 *
 * Samples every run.sample_dt: T(t), the synchronized fraction, the collision count and the
 * running integrals of T dt and of the virial, from which the steady-state averages over the
 * window after the transient are exact differences. Frames every output.frame_dt go to the H5MD
 * trajectory (output.trajectory) and to the frame sink (output.png / output.mp4).
 *
 * HDF5: /timeseries/{t, T, sync_fraction, collisions, collision_rate}, /results attributes.
 * JSON summary keys (besides those of every engine): T_ss, T_ss_err, T_ss_t_start, T_final,
 * absorbing, t_absorbing (null if not absorbing), collisions, events, collisions_per_s,
 * collision_rate, enskog_rate, enskog_ratio, pressure, Z, henderson_Z, sync_fraction,
 * neighbour, bytes_per_disk, box, frames. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "vibro/cg.h"
#include "vibro/stats.h"
#ifdef VIBRO_HAVE_SINK
#include "sink.h"
#endif

/* Time comparisons on the sample / frame grid: times within this fraction of a step coincide. */
#define GRID_EPS 1e-9

static vb_cg_params params_of(const vb_scene *sc) {
    const vb_scene_cg *c = &sc->cg;
    vb_cg_params p = vb_cg_params_default();
    p.N = c->N;
    p.phi = c->phi;
    p.alpha = c->alpha;
    p.delta = c->delta;
    p.gamma = c->gamma;
    p.tau_s = c->tau_s;
    p.T0 = c->T0;
    p.seed = (unsigned long)vb_scene_seed(sc);
    p.last_coll = c->last_coll;
    p.tc = c->tc;
    if (!strcmp(c->neighbour, "cells"))
        p.neighbour = VB_CG_NEIGHBOUR_CELLS;
    else if (!strcmp(c->neighbour, "nlist"))
        p.neighbour = VB_CG_NEIGHBOUR_NLIST;
    else
        p.neighbour = VB_CG_NEIGHBOUR_AUTO;
    return p;
}

/* Samples of one run. */
typedef struct cg_samples {
    vb_series T;        /* (t, T) */
    double *sync, *coll, *cum_t, *cum_vir;
    size_t cap;
} cg_samples;

static int samples_push(cg_samples *s, const vb_cg *w) {
    double t = vb_cg_time(w);
    if (vb_series_push(&s->T, t, vb_cg_temperature(w)) != 0) return -1;
    size_t n = s->T.n;
    if (n > s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 1024;
        double **arr[4] = {&s->sync, &s->coll, &s->cum_t, &s->cum_vir};
        for (int k = 0; k < 4; k++) {
            double *q = realloc(*arr[k], cap * sizeof(double));
            if (!q) return -1;
            *arr[k] = q;
        }
        s->cap = cap;
    }
    double L = vb_cg_box(w), win = vb_cg_window(w), N = (double)vb_cg_n(w);
    s->sync[n - 1] = vb_cg_sync_fraction(w);
    s->coll[n - 1] = (double)vb_cg_collisions(w);
    /* the averaging window runs from t = 0: integrals of T dt and of sigma m J */
    s->cum_t[n - 1] = win > 0 ? vb_cg_mean_temperature(w) * win : 0.0;
    s->cum_vir[n - 1] = win > 0 ? 2.0 * (vb_cg_pressure(w) * L * L * win - N * s->cum_t[n - 1]) : 0.0;
    return 0;
}

static void samples_free(cg_samples *s) {
    vb_series_free(&s->T);
    free(s->sync);
    free(s->coll);
    free(s->cum_t);
    free(s->cum_vir);
}

/* The frame hook: one frame at the current time to the trajectory and to the sink. */
typedef struct frame_out {
    vb_frame *f;
    long step;
#ifdef VIBRO_HAVE_SINK
    vb_sink *sink;
#endif
} frame_out;

static int emit_frame(const vb_scene *sc, vb_run_ctx *ctx, const vb_cg *w, frame_out *fo) {
    vb_cg_fill_frame(w, fo->f);
    snprintf(fo->f->label, sizeof fo->f->label, "%s", sc->run.label);
    if (sc->output.trajectory && ctx->h5 && vb_h5md_append(ctx->h5, fo->f, fo->step) != 0)
        return vb_err_set(&ctx->err, VB_ERR_RUNTIME, "cg: cannot append frame %ld to the H5MD trajectory", fo->step);
#ifdef VIBRO_HAVE_SINK
    if (fo->sink && vb_sink_push(fo->sink, fo->f, &ctx->err) != VB_OK) return ctx->err.code ? ctx->err.code : VB_ERR_RUNTIME;
#endif
    fo->step++;
    return VB_OK;
}

static int write_h5(vb_h5 *h, const cg_samples *s) {
    size_t n = s->T.n;
    int fail = 0;
    fail |= vb_h5_write_1d(h, "timeseries/t", s->T.t, n, "tau-hat");
    fail |= vb_h5_write_1d(h, "timeseries/T", s->T.y, n, "m sigma^2/tau-hat^2");
    fail |= vb_h5_write_1d(h, "timeseries/sync_fraction", s->sync, n, "-");
    fail |= vb_h5_write_1d(h, "timeseries/collisions", s->coll, n, "collisions since t = 0");
    return fail ? -1 : 0;
}

/* Per-disk collision rate between consecutive samples. */
static int write_rate(vb_h5 *h, const cg_samples *s, double N) {
    size_t n = s->T.n;
    double *rate = malloc((n ? n : 1) * sizeof *rate);
    if (!rate) return -1;
    for (size_t k = 0; k < n; k++) {
        double dt = k ? s->T.t[k] - s->T.t[k - 1] : s->T.t[0];
        double dc = k ? s->coll[k] - s->coll[k - 1] : s->coll[0];
        rate[k] = dt > 0 ? 2.0 * dc / (N * dt) : 0.0;
    }
    int fail = vb_h5_write_1d(h, "timeseries/collision_rate", rate, n, "1/tau-hat");
    free(rate);
    return fail;
}

int vb_run_cg(const vb_scene *sc, vb_run_ctx *ctx) {
    vb_cg_params p = params_of(sc);
    double wall0 = vb_wall_time();
    vb_cg *w = vb_cg_create(&p, &ctx->err);
    if (!w) return ctx->err.code ? ctx->err.code : VB_ERR_RUNTIME;
    const double T_dur = sc->run.duration, dts = sc->run.sample_dt;
    const int want_frames = sc->output.frame_dt > 0 &&
                            (sc->output.trajectory || sc->output.png[0] || sc->output.mp4[0]);
    const double dtf = want_frames ? sc->output.frame_dt : INFINITY;
    frame_out fo;
    memset(&fo, 0, sizeof fo);
    int rc = VB_OK;
    if (want_frames) {
        fo.f = vb_frame_create((size_t)p.N);
        if (!fo.f) rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "cg: out of memory for frames");
#ifdef VIBRO_HAVE_SINK
        if (rc == VB_OK && (sc->output.png[0] || sc->output.mp4[0])) {
            fo.sink = vb_sink_open(sc, ctx->out_dir, ctx->force, &ctx->err);
            if (!fo.sink && ctx->err.code != VB_OK) rc = ctx->err.code;
        }
#else
        if (sc->output.png[0] || sc->output.mp4[0])
            vb_log(VB_LOG_WARN, "cg: this build has no renderer; output.png / output.mp4 are ignored");
#endif
    }
    cg_samples smp;
    memset(&smp, 0, sizeof smp);
    vb_progress pr;
    vb_progress_begin(&pr, "cg", T_dur, ctx->quiet);
    double run0 = vb_wall_time();
    long ks = 0, kf = 0;
    if (rc == VB_OK && samples_push(&smp, w) != 0) rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "cg: out of memory");
    if (rc == VB_OK && want_frames) rc = emit_frame(sc, ctx, w, &fo);
    ks = 1;
    kf = 1;
    while (rc == VB_OK) {
        double ts = fmin((double)ks * dts, T_dur), tf = (double)kf * dtf;
        double t = fmin(ts, tf);
        if (t > T_dur) t = T_dur;
        rc = vb_cg_run_until(w, t, &ctx->err);
        if (rc != VB_OK) break;
        int is_sample = t >= ts - GRID_EPS * dts;
        int is_frame = want_frames && t >= tf - GRID_EPS * dtf;
        if (is_sample) {
            if (samples_push(&smp, w) != 0) {
                rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "cg: out of memory");
                break;
            }
            ks++;
        }
        if (is_frame) {
            rc = emit_frame(sc, ctx, w, &fo);
            kf++;
        }
        double el = vb_wall_time() - run0;
        vb_progress_update(&pr, t, "coll/s", el > 0 ? (double)vb_cg_collisions(w) / el : 0.0);
        if (t >= T_dur) break;
    }
    vb_progress_end(&pr);
    double run_s = vb_wall_time() - run0;

    /* steady state over the window after the transient */
    vb_steady st;
    memset(&st, 0, sizeof st);
    size_t n = smp.T.n;
    double ta = NAN;
    int absorbing = vb_cg_absorbing(w, &ta);
    if (n > 0) vb_steady_state(smp.T.t, smp.T.y, n, sc->run.transient, &st);
    double T_ss = st.mean, T_ss_err = st.err;
    size_t k0 = 0;
    while (k0 + 1 < n && smp.T.t[k0] < st.t_start) k0++;
    double N = (double)p.N, L = vb_cg_box(w);
    double span = n ? smp.T.t[n - 1] - smp.T.t[k0] : 0.0;
    double Tw = NAN, rate = NAN, P = NAN;
    if (span > 0) {
        Tw = (smp.cum_t[n - 1] - smp.cum_t[k0]) / span;
        rate = 2.0 * (smp.coll[n - 1] - smp.coll[k0]) / (N * span);
        P = (N * Tw + 0.5 * (smp.cum_vir[n - 1] - smp.cum_vir[k0]) / span) / (L * L);
    }
    if (absorbing) {
        /* T decays as exp(-2 gamma t) to zero: the steady state is T = 0 exactly */
        T_ss = 0;
        T_ss_err = 0;
    }
    double enskog = Tw > 0 ? vb_cg_enskog_frequency(p.phi, Tw) : NAN;
    double Z = Tw > 0 ? P * L * L / (N * Tw) : NAN;
    double colls = (double)vb_cg_collisions(w);
    double cps = run_s > 0 ? colls / run_s : 0.0;
    const char *nb = vb_cg_neighbour_used(w) == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells";

    if (ctx->h5) {
        int fail = write_h5(ctx->h5, &smp) | write_rate(ctx->h5, &smp, N);
        vb_h5 *h = ctx->h5;
        fail |= vb_h5_attr_double(h, "/results", "T_ss", T_ss, "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_double(h, "/results", "T_ss_err", T_ss_err, "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_double(h, "/results", "T_ss_t_start", st.t_start, "tau-hat");
        fail |= vb_h5_attr_double(h, "/results", "T_final", vb_cg_temperature(w), "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_long(h, "/results", "absorbing", absorbing);
        fail |= vb_h5_attr_double(h, "/results", "t_absorbing", absorbing ? ta : NAN, "tau-hat");
        fail |= vb_h5_attr_double(h, "/results", "collisions", colls, "-");
        fail |= vb_h5_attr_double(h, "/results", "collisions_per_s", cps, "1/s");
        fail |= vb_h5_attr_double(h, "/results", "collision_rate", rate, "1/tau-hat");
        fail |= vb_h5_attr_double(h, "/results", "enskog_rate", enskog, "1/tau-hat");
        fail |= vb_h5_attr_double(h, "/results", "pressure", P, "m/tau-hat^2");
        fail |= vb_h5_attr_double(h, "/results", "Z", Z, "-");
        fail |= vb_h5_attr_double(h, "/results", "box", L, "sigma");
        fail |= vb_h5_attr_string(h, "/results", "neighbour", nb);
        if (fail && rc == VB_OK) rc = vb_err_set(&ctx->err, VB_ERR_RUNTIME, "cg: cannot write results to the HDF5 file");
    }
    if (ctx->summary) {
        cJSON *s = ctx->summary;
        cJSON_AddNumberToObject(s, "T_ss", T_ss);
        cJSON_AddNumberToObject(s, "T_ss_err", T_ss_err);
        cJSON_AddNumberToObject(s, "T_ss_t_start", st.t_start);
        cJSON_AddNumberToObject(s, "T_final", vb_cg_temperature(w));
        cJSON_AddBoolToObject(s, "absorbing", absorbing);
        if (absorbing)
            cJSON_AddNumberToObject(s, "t_absorbing", ta);
        else
            cJSON_AddNullToObject(s, "t_absorbing");
        cJSON_AddNumberToObject(s, "collisions", colls);
        cJSON_AddNumberToObject(s, "events", (double)vb_cg_events(w));
        cJSON_AddNumberToObject(s, "collisions_per_s", cps);
        cJSON_AddNumberToObject(s, "collision_rate", rate);
        cJSON_AddNumberToObject(s, "enskog_rate", enskog);
        cJSON_AddNumberToObject(s, "enskog_ratio", rate / enskog);
        cJSON_AddNumberToObject(s, "pressure", P);
        cJSON_AddNumberToObject(s, "Z", Z);
        cJSON_AddNumberToObject(s, "henderson_Z", vb_cg_henderson_z(p.phi));
        cJSON_AddNumberToObject(s, "sync_fraction", vb_cg_sync_fraction(w));
        cJSON_AddStringToObject(s, "neighbour", nb);
        cJSON_AddNumberToObject(s, "bytes_per_disk", (double)vb_cg_memory_bytes(w) / N);
        cJSON_AddNumberToObject(s, "box", L);
        cJSON_AddNumberToObject(s, "frames", (double)fo.step);
        cJSON_AddNumberToObject(s, "wall_s", vb_wall_time() - wall0);
    }
    if (!ctx->quiet)
        vb_log(VB_LOG_INFO, "cg: t = %.6g, %.0f collisions (%.3g M/s), T_ss = %.6g +- %.2g%s", vb_cg_time(w), colls,
               cps / 1e6, T_ss, T_ss_err, absorbing ? " (absorbing)" : "");
#ifdef VIBRO_HAVE_SINK
    if (fo.sink) {
        vb_err e2;
        vb_err_clear(&e2);
        int src = vb_sink_close(fo.sink, &e2);
        if (src != VB_OK && rc == VB_OK) {
            ctx->err = e2;
            rc = src;
        }
    }
#endif
    vb_frame_destroy(fo.f);
    samples_free(&smp);
    vb_cg_destroy(w);
    return rc;
}
