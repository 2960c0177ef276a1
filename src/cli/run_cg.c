/* Driver of the "cg" engine (coarse-grained event-driven disks, vibro/cg.h) for `vibro run`.
 *
 * Samples every run.sample_dt: T(t), the synchronized fraction, the collision count and the
 * running integrals of T dt and of the virial, from which the steady-state averages over the
 * window after the transient are exact differences. Frames, trajectories, the sink and panels
 * are handled by the common loop (drive.c) through the runner interface (runner.h).
 *
 * HDF5: /timeseries/{t, T, sync_fraction, collisions, collision_rate}, /results attributes.
 * JSON summary keys (besides those of every engine): T_ss, T_ss_err, T_ss_t_start, T_final,
 * T_ss_err_converged, T_ss_drift, absorbing, t_absorbing (null if not absorbing), collisions, events, collisions_per_s,
 * collision_rate, enskog_rate, enskog_ratio, pressure, Z, henderson_Z, sync_fraction,
 * neighbour, bytes_per_disk, box, frames. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "runner.h"
#include "vibro/init.h"
#include "vibro/cg.h"
#include "vibro/scene_params.h"
#include "vibro/stats.h"

/* Time comparisons on the sample / frame grid: times within this fraction of a step coincide. */
#define GRID_EPS 1e-9

/* Measured peak memory of a cg run beyond the process itself: 285 bytes per disk at N = 1e5 to
 * 3e5, phi = 0.3 (232 at phi = 0.001; the engine reports its own count as bytes_per_disk). */
#define CG_BYTES_PER_DISK 300.0

int vb_cg_scene_check(const vb_scene *sc, double *bytes, vb_err *err) {
    vb_cg_params p = vb_scene_cg_params(sc);
    if (vb_cg_params_validate(&p, err) != VB_OK) return err->code;
    if (sc->run.init[0]) { /* a bad initial file is an input error before any output exists */
        vb_init in;
        int rc = vb_init_read(sc, &in, err);
        vb_init_free(&in);
        if (rc != VB_OK) return rc;
    }
    *bytes += CG_BYTES_PER_DISK * (double)p.N;
    return VB_OK;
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

/* Runner state of one cg run. */
typedef struct cg_run {
    const vb_scene *sc;
    vb_cg_params p;
    vb_cg *w;
    cg_samples smp;
    long ks;           /* index of the next sample time */
    double wall0, run_s;
    uint64_t coll0;    /* collisions at the start of this process's part of the run */
} cg_run;

static int cg_open(const vb_scene *sc, void **state, vb_err *err) {
    cg_run *r = calloc(1, sizeof *r);
    if (!r) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
    *state = r;
    r->sc = sc;
    r->p = vb_scene_cg_params(sc);
    r->wall0 = vb_wall_time();
    if (sc->run.init[0]) r->p.melt = 0; /* the lattice is replaced at once */
    r->w = vb_cg_create(&r->p, err);
    if (!r->w) return err->code ? err->code : VB_ERR_RUNTIME;
    if (sc->run.init[0]) {
        vb_init in;
        int rc = vb_init_read(sc, &in, err);
        if (rc != VB_OK) return rc;
        rc = vb_cg_set_state(r->w, in.x, in.y, in.vx, in.vy, in.since, err);
        if (rc == VB_OK) vb_log(VB_LOG_INFO, "%s: started from %s", sc->run.label, in.what);
        vb_init_free(&in);
        if (rc != VB_OK) return rc;
    }
    if (samples_push(&r->smp, r->w) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
    r->ks = 1;
    return VB_OK;
}

/* Advance to t through every sample time on the way (samples at k * run.sample_dt and at the end). */
static int cg_advance(void *state, double t, vb_err *err) {
    cg_run *r = state;
    const double dts = r->sc->run.sample_dt, T_dur = r->sc->run.duration;
    double run0 = vb_wall_time();
    int rc = VB_OK;
    for (;;) {
        double ts = fmin((double)r->ks * dts, T_dur);
        double target = fmin(ts, t);
        rc = vb_cg_run_until(r->w, target, err);
        if (rc != VB_OK) break;
        if (target >= ts - GRID_EPS * dts) {
            if (samples_push(&r->smp, r->w) != 0) {
                rc = vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
                break;
            }
            r->ks++;
            if (ts >= T_dur) break;
        }
        if (target >= t) break;
    }
    r->run_s += vb_wall_time() - run0;
    return rc;
}

static int cg_frame(void *state, vb_frame *f, vb_err *err) {
    cg_run *r = state;
    if (vb_frame_reserve(f, (size_t)r->p.N) != 0 || vb_cg_fill_frame(r->w, f) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory for a frame");
    f->step = (long)vb_cg_events(r->w);
    return VB_OK;
}

static double cg_rate(void *state, const char **label) {
    cg_run *r = state;
    *label = "coll/s";
    return r->run_s > 0 ? (double)(vb_cg_collisions(r->w) - r->coll0) / r->run_s : 0.0;
}

/* /state: every disk (caller's order) at the end of the run or where Ctrl-C stopped it
 * (positions, real velocities, time since the last collision). */
static int write_state(vb_h5 *h5, const vb_cg *w, int status) {
    vb_frame *f = vb_frame_create((size_t)vb_cg_n(w));
    int fail = !f || vb_cg_fill_frame(w, f) != 0;
    if (!fail) {
        size_t n = f->n;
        fail |= vb_h5_write_1d(h5, "state/x", f->x, n, "sigma") | vb_h5_write_1d(h5, "state/y", f->y, n, "sigma");
        fail |= vb_h5_write_1d(h5, "state/vx", f->vx, n, "sigma/tau-hat") | vb_h5_write_1d(h5, "state/vy", f->vy, n, "sigma/tau-hat");
        fail |= vb_h5_write_1d(h5, "state/since", f->since, n, "tau-hat");
        fail |= vb_h5_attr_double(h5, "/state", "t", vb_cg_time(w), "tau-hat");
        fail |= vb_h5_attr_string(h5, "/state", "at",
                                  status == VB_OK ? "end of run" : status == VB_ERR_CANCEL ? "interruption" : "failure");
    }
    vb_frame_destroy(f);
    return fail;
}

static int cg_finish(void *state, int status, vb_h5 *h5, cJSON *summary, vb_err *err) {
    cg_run *r = state;
    if (!r->w) return VB_OK;
    vb_cg *w = r->w;
    const vb_scene *sc = r->sc;
    cg_samples *smp = &r->smp;
    int rc = VB_OK;
    /* steady state over the window after the transient */
    vb_steady st;
    memset(&st, 0, sizeof st);
    size_t n = smp->T.n;
    double ta = NAN;
    int absorbing = vb_cg_absorbing(w, &ta);
    if (n > 0) vb_steady_state(smp->T.t, smp->T.y, n, sc->run.transient, &st);
    double T_ss = st.mean, T_ss_err = st.err;
    size_t k0 = 0;
    while (k0 + 1 < n && smp->T.t[k0] < st.t_start) k0++;
    double N = (double)r->p.N, L = vb_cg_box(w);
    double span = n ? smp->T.t[n - 1] - smp->T.t[k0] : 0.0;
    double Tw = NAN, rate = NAN, P = NAN;
    if (span > 0) {
        Tw = (smp->cum_t[n - 1] - smp->cum_t[k0]) / span;
        rate = 2.0 * (smp->coll[n - 1] - smp->coll[k0]) / (N * span);
        P = (N * Tw + 0.5 * (smp->cum_vir[n - 1] - smp->cum_vir[k0]) / span) / (L * L);
    }
    if (absorbing) {
        /* T decays as exp(-2 gamma t) to zero: the steady state is T = 0 exactly */
        T_ss = 0;
        T_ss_err = 0;
    }
    double enskog = Tw > 0 ? vb_cg_enskog_frequency(r->p.phi, Tw) : NAN;
    double Z = Tw > 0 ? P * L * L / (N * Tw) : NAN;
    double colls = (double)vb_cg_collisions(w);
    double cps = r->run_s > 0 ? (colls - (double)r->coll0) / r->run_s : 0.0;
    const char *nb = vb_cg_neighbour_used(w) == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells";

    if (h5) {
        int fail = write_h5(h5, smp) | write_rate(h5, smp, N);
        fail |= vb_h5_attr_double(h5, "/results", "T_ss", T_ss, "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_double(h5, "/results", "T_ss_err", T_ss_err, "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_double(h5, "/results", "T_ss_t_start", st.t_start, "tau-hat");
        fail |= vb_h5_attr_double(h5, "/results", "T_ss_drift", absorbing ? 0.0 : st.drift, "sigma");
        /* converged: absorbing, or an error over >= 50 correlation times and halves that agree */
        fail |= vb_h5_attr_long(h5, "/results", "T_ss_converged", absorbing || (st.converged && fabs(st.drift) < 3.0));
        fail |= vb_h5_attr_double(h5, "/results", "T_final", vb_cg_temperature(w), "m sigma^2/tau-hat^2");
        fail |= vb_h5_attr_long(h5, "/results", "absorbing", absorbing);
        fail |= vb_h5_attr_double(h5, "/results", "t_absorbing", absorbing ? ta : NAN, "tau-hat");
        fail |= vb_h5_attr_double(h5, "/results", "t_end", vb_cg_time(w), "tau-hat");
        fail |= write_state(h5, w, status);
        fail |= vb_h5_attr_double(h5, "/results", "collisions", colls, "-");
        fail |= vb_h5_attr_double(h5, "/results", "collisions_per_s", cps, "1/s");
        fail |= vb_h5_attr_double(h5, "/results", "collision_rate", rate, "1/tau-hat");
        fail |= vb_h5_attr_double(h5, "/results", "enskog_rate", enskog, "1/tau-hat");
        fail |= vb_h5_attr_double(h5, "/results", "pressure", P, "m/tau-hat^2");
        fail |= vb_h5_attr_double(h5, "/results", "Z", Z, "-");
        fail |= vb_h5_attr_double(h5, "/results", "box", L, "sigma");
        fail |= vb_h5_attr_string(h5, "/results", "neighbour", nb);
        if (fail) rc = vb_err_set(err, VB_ERR_RUNTIME, "cg: cannot write results to the HDF5 file");
    }
    if (summary) {
        cJSON *s = summary;
        cJSON_AddNumberToObject(s, "T_ss", T_ss);
        cJSON_AddNumberToObject(s, "T_ss_err", T_ss_err);
        cJSON_AddNumberToObject(s, "T_ss_t_start", st.t_start);
        /* false: the run after the transient spans fewer than 50 correlation times, so T_ss_err is
         * a lower bound (use a longer run or seeds) */
        cJSON_AddBoolToObject(s, "T_ss_err_converged", absorbing || st.converged);
        cJSON_AddNumberToObject(s, "T_tau_int", st.tau_int * r->sc->run.sample_dt);
        cJSON_AddNumberToObject(s, "T_ss_drift", absorbing ? 0.0 : st.drift);
        cJSON_AddNumberToObject(s, "T_final", vb_cg_temperature(w));
        cJSON_AddBoolToObject(s, "absorbing", absorbing);
        if (absorbing)
            cJSON_AddNumberToObject(s, "t_absorbing", ta);
        else
            cJSON_AddNullToObject(s, "t_absorbing");
        cJSON_AddNumberToObject(s, "t_end", vb_cg_time(w));
        cJSON_AddNumberToObject(s, "collisions", colls);
        cJSON_AddNumberToObject(s, "events", (double)vb_cg_events(w));
        cJSON_AddNumberToObject(s, "collisions_per_s", cps);
        cJSON_AddNumberToObject(s, "collision_rate", rate);
        cJSON_AddNumberToObject(s, "enskog_rate", enskog);
        cJSON_AddNumberToObject(s, "enskog_ratio", rate / enskog);
        cJSON_AddNumberToObject(s, "pressure", P);
        cJSON_AddNumberToObject(s, "Z", Z);
        cJSON_AddNumberToObject(s, "henderson_Z", vb_cg_henderson_z(r->p.phi));
        cJSON_AddNumberToObject(s, "sync_fraction", vb_cg_sync_fraction(w));
        cJSON_AddStringToObject(s, "neighbour", nb);
        cJSON_AddNumberToObject(s, "bytes_per_disk", (double)vb_cg_memory_bytes(w) / N);
        cJSON_AddNumberToObject(s, "box", L);
        cJSON_AddNumberToObject(s, "wall_s", vb_wall_time() - r->wall0);
    }
    vb_log(VB_LOG_INFO, "cg %s: t = %.6g, %.0f collisions (%.3g M/s), T_ss = %.6g +- %.2g%s", sc->run.label, vb_cg_time(w),
           colls, cps / 1e6, T_ss, T_ss_err, absorbing ? " (absorbing)" : "");
    return rc;
}

static void cg_close(void *state) {
    cg_run *r = state;
    samples_free(&r->smp);
    vb_cg_destroy(r->w);
    free(r);
}

/* The record as snapshot fields: the sample counter (ks), the (t, T) series (T.t, T.y), then the
 * other sample columns, one value per sample. */
static const char *const CG_REC_COLS[4] = {"sync", "coll", "cum_t", "cum_vir"};

static int cg_save(void *state, vb_bytes *eng, vb_bytes *rec, double *t, vb_err *err) {
    cg_run *r = state;
    *t = vb_cg_time(r->w);
    if (vb_cg_snapshot(r->w, eng, err) != VB_OK) return err->code;
    const cg_samples *s = &r->smp;
    vb_snap_put(rec, "ks", VB_C_LONG, &r->ks, sizeof r->ks, 1);
    vb_series_save(&s->T, rec, "T");
    const double *cols[4] = {s->sync, s->coll, s->cum_t, s->cum_vir};
    for (int k = 0; k < 4; k++) vb_snap_put(rec, CG_REC_COLS[k], VB_C_DOUBLE, cols[k], sizeof(double), s->T.n);
    return rec->fail ? vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory for the checkpoint") : VB_OK;
}

static int cg_resume(const vb_scene *sc, vb_bytes *eng, vb_bytes *rec, void **state, double *t, vb_err *err) {
    cg_run *r = calloc(1, sizeof *r);
    if (!r) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
    *state = r;
    r->sc = sc;
    r->p = vb_scene_cg_params(sc);
    r->wall0 = vb_wall_time();
    r->w = vb_cg_restore(eng, err);
    if (!r->w) return err->code ? err->code : VB_ERR_RUNTIME;
    cg_samples *s = &r->smp;
    int bad = vb_snap_get(rec, "ks", VB_C_LONG, &r->ks, sizeof r->ks, 1) || vb_series_load(&s->T, rec, "T") != 0;
    size_t n = s->T.n;
    if (!bad && n) {
        double **cols[4] = {&s->sync, &s->coll, &s->cum_t, &s->cum_vir};
        for (int k = 0; k < 4 && !bad; k++) {
            *cols[k] = malloc(n * sizeof(double));
            bad = !*cols[k] || vb_snap_get(rec, CG_REC_COLS[k], VB_C_DOUBLE, *cols[k], sizeof(double), n);
        }
        s->cap = n;
    }
    if (bad) return vb_err_set(err, VB_ERR_INPUT, "cg: the checkpoint's record of samples is truncated");
    r->coll0 = vb_cg_collisions(r->w);
    *t = vb_cg_time(r->w);
    return VB_OK;
}

/* The snapshot's own parameters against the scene's: a scene edited after the checkpoint (or a
 * snapshot from another run) would resume physics that /scene no longer describes. */
static int cg_check(const vb_scene *sc, const vb_bytes *eng, const vb_bytes *rec, vb_err *err) {
    vb_cg_params s, want = vb_scene_cg_params(sc);
    if (vb_cg_snapshot_params(eng, &s, err) != VB_OK) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine: %s, but the scene in /scene/text has engine = \"cg\"", why);
    }
    static const char *tail = "the scene in /scene/text does not describe the snapshot (edited after the checkpoint?)";
    if (s.N != want.N)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine holds N = %ld disks, /scene/text has cg.N = %ld: %s", s.N,
                          want.N, tail);
    if (s.phi != want.phi)
        return vb_err_set(err, VB_ERR_INPUT,
                          "/checkpoint/engine holds a box of side %.17g sigma (cg.phi = %.17g), /scene/text gives %.17g "
                          "sigma (cg.phi = %.17g): %s",
                          sqrt(M_PI * (double)s.N / (4.0 * s.phi)), s.phi, sqrt(M_PI * (double)want.N / (4.0 * want.phi)),
                          want.phi, tail);
    const struct {
        const char *key;
        double a, b;
    } d[] = {{"cg.alpha", s.alpha, want.alpha}, {"cg.delta", s.delta, want.delta},          {"cg.gamma", s.gamma, want.gamma},
             {"cg.tau_s", s.tau_s, want.tau_s}, {"cg.T0", s.T0, want.T0},                   {"cg.last_coll", s.last_coll, want.last_coll},
             {"cg.tc", s.tc, want.tc},          {"(melt collisions per disk)", s.melt, want.melt}};
    for (size_t k = 0; k < sizeof d / sizeof d[0]; k++)
        if (!(d[k].a == d[k].b))
            return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with %s = %.17g, /scene/text has %.17g: %s",
                              d[k].key, d[k].a, d[k].b, tail);
    if (s.seed != want.seed)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with run.seed = %lu, /scene/text has %lu: %s",
                          s.seed, want.seed, tail);
    if (s.neighbour != want.neighbour || s.fast_forward != want.fast_forward)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with another %s: %s",
                          s.neighbour != want.neighbour ? "cg.neighbour" : "fast-forward setting", tail);
    /* every field the restore reads, of its type and size */
    if (vb_cg_snapshot_check(eng, err) != VB_OK) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        return vb_err_set(err, err->code, "/checkpoint/engine: %s", why);
    }
    uint64_t n = 0;
    int ok = vb_snap_has(rec, "ks", VB_C_LONG, 1) && vb_series_has(rec, "T", &n);
    for (int k = 0; k < 4 && ok; k++) ok = vb_snap_has(rec, CG_REC_COLS[k], VB_C_DOUBLE, n);
    if (!ok)
        return vb_err_set(err, VB_ERR_INPUT,
                          "/checkpoint/record: the fields ks, T.t, T.y, sync, coll, cum_t, cum_vir (one value per sample) "
                          "are not all there, of their types and sizes");
    return VB_OK;
}

const vb_runner_ops vb_runner_cg = {"cg",      cg_open,  cg_advance, cg_frame,  cg_rate,
                                    cg_finish, cg_close, cg_save,    cg_resume, cg_check, NULL};

int vb_run_cg(const vb_scene *sc, vb_run_ctx *ctx) { return vb_drive(sc, ctx); }
