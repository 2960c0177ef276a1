/* Driver of the "dem" engine (soft frictional spheres between vibrating plates, vibro/dem.h)
 * for `vibro run`.
 *
 * Samples T(t) every run.sample_dt (drive periods) and, per period, the fractions of grains that
 * touched the floor / ceiling and the grain-grain collision rate; with dem.phase the
 * synchronization measures s, c (vibro/sync.h, 32 samples per period over 16-period windows).
 * Frames, trajectories, the sink and panels are handled by the common loop (drive.c).
 *
 * HDF5: /timeseries/{t, T, period_t, floor_frac, ceil_frac, coll_rate[, sync_t, s, c]},
 * /results attributes. JSON summary keys (besides those of every engine): T_ss, T_ss_err,
 * T_ss_t_start, T_ss_drift, T_final, absorbing, t_absorbing (null if not absorbing), s, s_floor,
 * s_shuffled, c, c_period (null without dem.phase), floor_frac, ceil_frac, coll_rate,
 * grain_steps_per_s, steps, steps_per_period, dt_s, threads, e_gg_meas, e_gw_meas, box, wall_s. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "runner.h"
#include "vibro/init.h"
#include "vibro/dem.h"
#include "vibro/scene_params.h"

/* Measured peak memory of a DEM run beyond the process itself (one thread): 665 bytes per grain
 * at N = 1e5 to 2e5, phi = 0.3; 1095 at phi = 0.01, the neighbour cell grid growing as N / phi;
 * each further thread adds a sort buffer of 8 bytes per grain. */
#define DEM_BYTES_PER_GRAIN (672.0 + 40.0) /* + the five flight-base fields added since (dem_flight) */
#define DEM_BYTES_PER_GRAIN_OVER_PHI 4.5
#define DEM_BYTES_PER_GRAIN_THREAD 8.0
/* dem.skip: the scheduler's arrays (act, wake, pwake, mstep, lists, adjacency, pair stamps, heap
 * and the rollback copy); measured peak resident set at N = 1e5, phi = 0.3: 160.2 MB with
 * skipping, 151.9 MB without (83 bytes per grain); since then the pair times of the shared list
 * build, 8 bytes per pair (0.7 pairs per grain at phi = 0.3, skin 0.1; allowed 1.5), and the
 * border marks and list of the two halves (5 bytes per grain); on 2 or more threads the halves'
 * active and candidate lists (16 bytes per grain, counted). */
#define DEM_BYTES_PER_GRAIN_SKIP (84.0 + 12.0 + 5.0)
#define DEM_BYTES_PER_GRAIN_SKIP_TEAM 16.0
/* With dem.phase (the default) the phase tracker keeps 16 periods x 32 samples of z and vz per
 * grain (8192 bytes), and a checkpoint (Ctrl-C, output.checkpoint) copies it once more: measured
 * 15.7 kB per grain more than without, peak RSS of an 18-period run of N = 5000 with a final
 * checkpoint (171 MB against 92 MB). */
#define DEM_BYTES_PER_GRAIN_PHASE 16000.0

int vb_dem_scene_check(const vb_scene *sc, double *bytes, vb_err *err) {
    vb_dem_params p = vb_scene_dem_params(sc);
    if (vb_dem_params_validate(&p, err) != VB_OK) return err->code;
    if (sc->run.init[0]) { /* a bad initial file is an input error before any output exists */
        vb_init in;
        int rc = vb_init_read(sc, &in, err);
        vb_init_free(&in);
        if (rc != VB_OK) return rc;
    }
    double threads = p.threads > 0 ? p.threads : 1;
    double skip = p.skip ? DEM_BYTES_PER_GRAIN_SKIP + (threads > 1 ? DEM_BYTES_PER_GRAIN_SKIP_TEAM : 0) : 0;
    *bytes += (double)p.N * (DEM_BYTES_PER_GRAIN + DEM_BYTES_PER_GRAIN_OVER_PHI / p.phi +
                             DEM_BYTES_PER_GRAIN_THREAD * threads + skip +
                             (sc->dem.phase ? DEM_BYTES_PER_GRAIN_PHASE : 0.0));
    return VB_OK;
}

typedef struct dem_run {
    const vb_scene *sc;
    vb_dem_params p;
    vb_dem *w;
    vb_dem_obs *obs;
    double wall0, run_s;
    long steps0;
} dem_run;

/* The recorder's parameters of a scene (open, resume and the check of a checkpoint's record). */
static vb_dem_obs_params dem_obs_params(const vb_scene *sc) {
    vb_dem_obs_params op = vb_dem_obs_params_default();
    op.sample_dt = sc->run.sample_dt;
    op.sync = sc->dem.phase;
    return op;
}

static int dem_open(const vb_scene *sc, void **state, vb_err *err) {
    dem_run *r = calloc(1, sizeof *r);
    if (!r) return vb_err_set(err, VB_ERR_RUNTIME, "dem: out of memory");
    *state = r;
    r->sc = sc;
    r->p = vb_scene_dem_params(sc);
    r->wall0 = vb_wall_time();
    vb_log(VB_LOG_INFO, "dem %s: start-up: placing %ld grains and calibrating the damping", sc->run.label, r->p.N);
    r->w = vb_dem_create(&r->p, err);
    if (!r->w) return err->code ? err->code : VB_ERR_RUNTIME;
    if (sc->run.init[0]) {
        vb_init in;
        int rc = vb_init_read(sc, &in, err);
        if (rc != VB_OK) return rc;
        vb_dem_grain *g = malloc(in.n * sizeof *g);
        if (!g) rc = vb_err_set(err, VB_ERR_RUNTIME, "dem: out of memory");
        const double zf = vb_dem_floor(r->w);
        for (size_t i = 0; g && i < in.n; i++)
            g[i] = (vb_dem_grain){in.x[i], in.y[i], in.z[i] + zf, in.vx[i], in.vy[i], in.vz[i], in.wx[i], in.wy[i], in.wz[i]};
        if (g) rc = vb_dem_set_grains(r->w, g, err);
        if (rc == VB_OK) vb_log(VB_LOG_INFO, "%s: started from %s", sc->run.label, in.what);
        free(g);
        vb_init_free(&in);
        if (rc != VB_OK) return rc;
    }
    vb_dem_obs_params op = dem_obs_params(sc);
    r->obs = vb_dem_obs_create(r->w, &op, err);
    if (!r->obs) return err->code ? err->code : VB_ERR_RUNTIME;
    r->steps0 = vb_dem_steps(r->w);
    /* the t = 0 sample */
    return vb_dem_obs_advance(r->obs, r->w, 0.0, err);
}

static int dem_advance(void *state, double t, vb_err *err) {
    dem_run *r = state;
    double t0 = vb_wall_time();
    int rc = vb_dem_obs_advance(r->obs, r->w, fmin(t, r->sc->run.duration), err);
    r->run_s += vb_wall_time() - t0;
    return rc;
}

static int dem_frame(void *state, vb_frame *f, vb_err *err) {
    dem_run *r = state;
    if (vb_frame_reserve(f, (size_t)r->p.N) != 0 || vb_dem_fill_frame(r->w, f) != 0)
        return vb_err_set(err, VB_ERR_RUNTIME, "dem: out of memory for a frame");
    const double *ph = vb_dem_obs_phases(r->obs);
    if (ph) {
        memcpy(f->phase, ph, (size_t)r->p.N * sizeof(double));
        f->has_phase = 1;
    }
    f->step = vb_dem_steps(r->w);
    return VB_OK;
}

static double grain_steps_per_s(const dem_run *r) {
    double steps = (double)(vb_dem_steps(r->w) - r->steps0);
    return r->run_s > 0 ? steps * (double)r->p.N / r->run_s : 0.0;
}

static double dem_rate(void *state, const char **label) {
    *label = "grain-steps/s";
    return grain_steps_per_s(state);
}

static int write_series(vb_h5 *h, const char *tname, const char *yname, const vb_series *s, const char *unit) {
    if (!s) return 0;
    return vb_h5_write_1d(h, tname, s->t, s->n, "drive periods") | vb_h5_write_1d(h, yname, s->y, s->n, unit);
}

static void add_number_or_null(cJSON *s, const char *key, double v) {
    if (isfinite(v))
        cJSON_AddNumberToObject(s, key, v);
    else
        cJSON_AddNullToObject(s, key);
}

/* /state: every grain (caller's order) at the end of the run; after a failed step, the last
 * good checkpoint the engine rolled back to; after Ctrl-C, where the run stopped. */
static int write_state(vb_h5 *h5, const vb_dem *w, int status) {
    size_t n = vb_dem_n(w);
    vb_dem_grain *g = malloc(n * sizeof *g);
    double *col = malloc(n * sizeof *col);
    int fail = !g || !col || vb_dem_get_grains(w, g) != 0;
    static const char *names[9] = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"};
    static const char *units[9] = {"sigma", "sigma", "sigma", "sigma f", "sigma f", "sigma f", "rad f", "rad f", "rad f"};
    for (int c = 0; c < 9 && !fail; c++) {
        for (size_t i = 0; i < n; i++) col[i] = (&g[i].x)[c];
        char path[32];
        snprintf(path, sizeof path, "state/%s", names[c]);
        fail |= vb_h5_write_1d(h5, path, col, n, units[c]);
    }
    if (!fail) {
        fail |= vb_h5_attr_double(h5, "/state", "t", vb_dem_time(w), "drive periods");
        fail |= vb_h5_attr_double(h5, "/state", "z_floor", vb_dem_floor(w), "sigma");
        fail |= vb_h5_attr_string(h5, "/state", "at",
                                  status == VB_OK ? "end of run"
                                  : status == VB_ERR_CANCEL ? "interruption"
                                                            : "last good checkpoint before the failure");
    }
    free(g);
    free(col);
    return fail;
}

static int dem_finish(void *state, int status, vb_h5 *h5, cJSON *summary, vb_err *err) {
    dem_run *r = state;
    if (!r->w || !r->obs) return VB_OK;
    const vb_scene *sc = r->sc;
    vb_dem_result res;
    vb_dem_obs_result(r->obs, sc->run.transient, r->p.T_absorb, &res);
    vb_dem_info info;
    vb_dem_get_info(r->w, &info);
    double gsps = grain_steps_per_s(r);
    int rc = VB_OK;
    if (h5) {
        const vb_series *T = vb_dem_obs_series(r->obs, "T");
        int fail = write_series(h5, "timeseries/t", "timeseries/T", T, "m (sigma f)^2");
        fail |= write_series(h5, "timeseries/period_t", "timeseries/floor_frac", vb_dem_obs_series(r->obs, "floor_frac"), "-");
        const vb_series *cf = vb_dem_obs_series(r->obs, "ceil_frac"), *cr = vb_dem_obs_series(r->obs, "coll_rate");
        fail |= vb_h5_write_1d(h5, "timeseries/ceil_frac", cf->y, cf->n, "-");
        fail |= vb_h5_write_1d(h5, "timeseries/coll_rate", cr->y, cr->n, "collisions per grain per period");
        if (res.has_sync) {
            const vb_series *s = vb_dem_obs_series(r->obs, "s"), *c = vb_dem_obs_series(r->obs, "c");
            fail |= write_series(h5, "timeseries/sync_t", "timeseries/s", s, "-");
            fail |= vb_h5_write_1d(h5, "timeseries/c", c->y, c->n, "-");
        }
        const char *R = "/results", *E = "m (sigma f)^2";
        fail |= vb_h5_attr_double(h5, R, "T_ss", res.T.mean, E);
        fail |= vb_h5_attr_double(h5, R, "T_ss_err", res.T.err, E);
        fail |= vb_h5_attr_double(h5, R, "T_ss_t_start", res.T.t_start, "drive periods");
        fail |= vb_h5_attr_double(h5, R, "T_ss_drift", res.absorbing ? 0.0 : res.T.drift, "sigma");
        fail |= vb_h5_attr_long(h5, R, "T_ss_converged", res.absorbing || (res.T.converged && fabs(res.T.drift) < 3.0));
        fail |= vb_h5_attr_double(h5, R, "T_final", res.T_final, E);
        fail |= vb_h5_attr_long(h5, R, "absorbing", res.absorbing);
        fail |= vb_h5_attr_double(h5, R, "t_absorbing", res.t_absorbing, "drive periods");
        fail |= vb_h5_attr_double(h5, R, "s", res.s, "-");
        fail |= vb_h5_attr_double(h5, R, "s_floor", res.s_floor, "-");
        fail |= vb_h5_attr_double(h5, R, "s_shuffled", res.s_shuffled, "-");
        fail |= vb_h5_attr_double(h5, R, "c", res.c, "-");
        fail |= vb_h5_attr_long(h5, R, "c_period", res.c_period);
        fail |= vb_h5_attr_double(h5, R, "floor_frac", res.floor_frac, "-");
        fail |= vb_h5_attr_double(h5, R, "ceil_frac", res.ceil_frac, "-");
        fail |= vb_h5_attr_double(h5, R, "coll_rate", res.coll_rate, "collisions per grain per period");
        fail |= vb_h5_attr_double(h5, R, "t_end", vb_dem_time(r->w), "drive periods");
        fail |= vb_h5_attr_double(h5, R, "grain_steps_per_s", gsps, "1/s");
        fail |= vb_h5_attr_double(h5, R, "dt", info.dt_s, "s");
        fail |= vb_h5_attr_long(h5, R, "steps_per_period", info.steps_per_period);
        fail |= vb_h5_attr_double(h5, R, "tc_gg", info.tc_gg, "s");
        fail |= vb_h5_attr_double(h5, R, "e_gg_meas", info.e_gg_meas, "-");
        fail |= vb_h5_attr_double(h5, R, "e_gw_meas", info.e_gw_meas, "-");
        fail |= vb_h5_attr_double(h5, R, "damp_gg", info.damp_gg, "-");
        fail |= vb_h5_attr_double(h5, R, "damp_gw", info.damp_gw, "-");
        fail |= vb_h5_attr_double(h5, R, "box", info.box, "sigma");
        fail |= write_state(h5, r->w, status);
        if (fail) rc = vb_err_set(err, VB_ERR_RUNTIME, "dem: cannot write results to the HDF5 file");
    }
    if (summary) {
        cJSON *s = summary;
        if (!cJSON_GetObjectItem(s, "engine")) cJSON_AddStringToObject(s, "engine", "dem");
        add_number_or_null(s, "T_ss", res.T.mean);
        add_number_or_null(s, "T_ss_err", res.T.err);
        add_number_or_null(s, "T_ss_t_start", res.T.t_start);
        /* false: fewer than 50 correlation times after the transient; T_ss_err is a lower bound */
        cJSON_AddBoolToObject(s, "T_ss_err_converged", res.absorbing || res.T.converged);
        add_number_or_null(s, "T_ss_drift", res.absorbing ? 0.0 : res.T.drift);
        add_number_or_null(s, "T_final", res.T_final);
        cJSON_AddBoolToObject(s, "absorbing", res.absorbing);
        if (res.absorbing)
            cJSON_AddNumberToObject(s, "t_absorbing", res.t_absorbing);
        else
            cJSON_AddNullToObject(s, "t_absorbing");
        add_number_or_null(s, "s", res.s);
        add_number_or_null(s, "s_floor", res.s_floor);
        add_number_or_null(s, "s_shuffled", res.s_shuffled);
        add_number_or_null(s, "c", res.c);
        if (res.has_sync)
            cJSON_AddNumberToObject(s, "c_period", res.c_period);
        else
            cJSON_AddNullToObject(s, "c_period");
        add_number_or_null(s, "floor_frac", res.floor_frac);
        add_number_or_null(s, "ceil_frac", res.ceil_frac);
        add_number_or_null(s, "coll_rate", res.coll_rate);
        cJSON_AddNumberToObject(s, "grain_steps_per_s", gsps);
        cJSON_AddNumberToObject(s, "steps", (double)vb_dem_steps(r->w));
        cJSON_AddNumberToObject(s, "t_end", vb_dem_time(r->w));
        cJSON_AddNumberToObject(s, "steps_per_period", (double)info.steps_per_period);
        cJSON_AddNumberToObject(s, "dt_s", info.dt_s);
        cJSON_AddNumberToObject(s, "threads", vb_dem_threads(r->w));
        cJSON_AddNumberToObject(s, "e_gg_meas", info.e_gg_meas);
        cJSON_AddNumberToObject(s, "e_gw_meas", info.e_gw_meas);
        cJSON_AddNumberToObject(s, "box", info.box);
        cJSON_AddNumberToObject(s, "wall_s", vb_wall_time() - r->wall0);
    }
    vb_log(VB_LOG_INFO, "dem %s: t = %.6g periods, %.3g grain-steps/s, T_ss = %.6g +- %.2g%s", sc->run.label,
           vb_dem_time(r->w), gsps, res.T.mean, res.T.err, res.absorbing ? " (absorbing)" : "");
    return rc;
}

static int dem_save(void *state, vb_bytes *eng, vb_bytes *rec, double *t, vb_err *err) {
    dem_run *r = state;
    *t = vb_dem_time(r->w);
    if (vb_dem_snapshot(r->w, eng, err) != VB_OK) return err->code;
    if (vb_dem_obs_save(r->obs, rec) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "dem: out of memory for the checkpoint");
    return VB_OK;
}

static int dem_resume(const vb_scene *sc, vb_bytes *eng, vb_bytes *rec, void **state, double *t, vb_err *err) {
    dem_run *r = calloc(1, sizeof *r);
    if (!r) return vb_err_set(err, VB_ERR_RUNTIME, "dem: out of memory");
    *state = r;
    r->sc = sc;
    r->p = vb_scene_dem_params(sc);
    r->wall0 = vb_wall_time();
    r->w = vb_dem_restore(eng, r->p.threads, err);
    if (!r->w) return err->code ? err->code : VB_ERR_RUNTIME;
    vb_dem_obs_params op = dem_obs_params(sc);
    r->obs = vb_dem_obs_restore(r->w, &op, rec, err);
    if (!r->obs) return err->code ? err->code : VB_ERR_RUNTIME;
    r->steps0 = vb_dem_steps(r->w);
    *t = vb_dem_time(r->w);
    return VB_OK;
}

static void dem_close(void *state) {
    dem_run *r = state;
    vb_dem_obs_destroy(r->obs);
    vb_dem_destroy(r->w);
    free(r);
}

/* The snapshot's own parameters against the scene's (all but the thread count, which a resumed
 * run may change): see cg_check. */
static int dem_check(const vb_scene *sc, const vb_bytes *eng, const vb_bytes *rec, vb_err *err) {
    vb_dem_params s, want = vb_scene_dem_params(sc);
    if (vb_dem_snapshot_params(eng, &s, err) != VB_OK) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine: %s, but the scene in /scene/text has engine = \"dem\"", why);
    }
    static const char *tail = "the scene in /scene/text does not describe the snapshot (edited after the checkpoint?)";
    if (s.N != want.N)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine holds N = %ld grains, /scene/text has dem.N = %ld: %s", s.N,
                          want.N, tail);
    if (s.phi != want.phi)
        return vb_err_set(err, VB_ERR_INPUT,
                          "/checkpoint/engine holds a box of side %.17g sigma (dem.phi = %.17g), /scene/text gives %.17g "
                          "sigma (dem.phi = %.17g): %s",
                          sqrt(M_PI * (double)s.N / (4.0 * s.phi)), s.phi, sqrt(M_PI * (double)want.N / (4.0 * want.phi)),
                          want.phi, tail);
    if (s.h != want.h)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine holds a plate gap of %.17g sigma, /scene/text has dem.h = %.17g: %s",
                          s.h, want.h, tail);
    const struct {
        const char *key;
        double a, b;
    } d[] = {{"dem.A", s.A, want.A},
             {"dem.f", s.f, want.f},
             {"dem.sigma", s.sigma, want.sigma},
             {"dem.m", s.m, want.m},
             {"dem.E", s.E, want.E},
             {"dem.nu", s.nu, want.nu},
             {"dem.e_gg", s.e_gg, want.e_gg},
             {"dem.e_gw", s.e_gw, want.e_gw},
             {"dem.mu_gg", s.mu_gg, want.mu_gg},
             {"dem.mu_gw", s.mu_gw, want.mu_gw},
             {"dem.g", s.g, want.g},
             {"dem.dt_per_tc", s.dt_per_tc, want.dt_per_tc},
             {"(time step)", s.dt, want.dt},
             {"(contact-time speed)", s.v_tc, want.v_tc},
             {"dem.v0", s.v0, want.v0},
             {"dem.skin", s.skin, want.skin},
             {"dem.max_overlap", s.max_overlap, want.max_overlap},
             {"dem.T_absorb", s.T_absorb, want.T_absorb}};
    for (size_t k = 0; k < sizeof d / sizeof d[0]; k++)
        if (!(d[k].a == d[k].b))
            return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with %s = %.17g, /scene/text has %.17g: %s",
                              d[k].key, d[k].a, d[k].b, tail);
    if (s.seed != want.seed)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with run.seed = %ld, /scene/text has %ld: %s",
                          s.seed, want.seed, tail);
    if (s.phase != want.phase || s.sort != want.sort)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with dem.%s = %d, /scene/text has %d: %s",
                          s.phase != want.phase ? "phase" : "sort", s.phase != want.phase ? s.phase : s.sort,
                          s.phase != want.phase ? want.phase : want.sort, tail);
    if (s.skip != want.skip)
        return vb_err_set(err, VB_ERR_INPUT, "/checkpoint/engine was made with dem.skip = %d, /scene/text has %d: %s",
                          s.skip, want.skip, tail);
    /* every field the restore reads, of its type and size */
    int rc = vb_dem_snapshot_check(eng, err);
    if (rc == VB_OK) {
        vb_dem_obs_params op = dem_obs_params(sc);
        rc = vb_dem_obs_check(rec, (size_t)s.N, &op, err);
    }
    if (rc != VB_OK) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        return vb_err_set(err, rc, "/checkpoint/%s: %s", strncmp(why, "DEM obs", 7) ? "engine" : "record", why);
    }
    return VB_OK;
}

static int dem_absorbed(void *state) {
    const dem_run *r = state;
    double ta;
    return vb_dem_obs_absorbing(r->obs, r->p.T_absorb, &ta);
}

const vb_runner_ops vb_runner_dem = {"dem",      dem_open,  dem_advance, dem_frame,  dem_rate,    dem_finish,
                                     dem_close,  dem_save,  dem_resume,  dem_check,  dem_absorbed};

int vb_run_dem(const vb_scene *sc, vb_run_ctx *ctx) { return vb_drive(sc, ctx); }
