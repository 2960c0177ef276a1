/* DEM observables (DESIGN.md 3.4): T(t), per-period plate contact fractions and grain-grain
 * collision rate, synchronization measures, and the steady-state summary.
 *
 * All sample times are turned into engine steps the way vb_dem_run_until does (first step at or
 * after the time), so samples fall on the engine's exact time grid and per-period quantities
 * cover whole periods. Absorbing: T stays below the threshold from some time to the end, for at
 * least max(ABSORB_MIN_PERIODS, ABSORB_MIN_SHARE of the run): T of a frictional layer decays
 * exponentially once collisions stop but never reaches 0 exactly, so "below and staying" over
 * a stated span is the criterion. */
#include "dem_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double ABSORB_MIN_PERIODS = 2.0;
static const double ABSORB_MIN_SHARE = 0.1;

struct vb_dem_obs {
    vb_dem_obs_params p;
    long spp;
    long kT, kP, kS;      /* index of the next T sample, period mark, sync sample */
    long coll_mark;       /* collisions at the last period mark */
    vb_series T, floor_frac, ceil_frac, coll_rate, s, c, s_shuf, s_floor;
    vb_sync *sync;
    vb_frame *frame;
    double *phases;
    int c_period;
    size_t n;
};

vb_dem_obs_params vb_dem_obs_params_default(void) {
    vb_dem_obs_params p;
    p.sample_dt = 0.25;
    p.sync = 0;
    p.sync_samples_per_period = 32;
    p.sync_window = 16;
    p.sync_average = 8;
    return p;
}

static long step_of(long spp, double t) { return (long)ceil(t * (double)spp - 1e-9); }

/* A recorder for w; fresh: it starts at w's time (the per-period touch marks restart now),
 * else its state comes from a checkpoint (vb_dem_obs_restore). */
static vb_dem_obs *obs_new(const vb_dem *w, const vb_dem_obs_params *p, int fresh, vb_err *err);

vb_dem_obs *vb_dem_obs_create(const vb_dem *w, const vb_dem_obs_params *p, vb_err *err) {
    return obs_new(w, p, 1, err);
}

static vb_series *obs_series(vb_dem_obs *o, int k, const char **name) {
    vb_series *ss[] = {&o->T, &o->floor_frac, &o->ceil_frac, &o->coll_rate, &o->s, &o->c, &o->s_shuf, &o->s_floor};
    static const char *const names[] = {"T", "floor_frac", "ceil_frac", "coll_rate", "s", "c", "s_shuf", "s_floor"};
    if (k >= (int)(sizeof ss / sizeof ss[0])) return NULL;
    *name = names[k];
    return ss[k];
}

/* The record as snapshot fields: the sample counters (obs.*), every series (NAME.t, NAME.y), the
 * synchronization window (sync.*, when measured) and the last phases (phases, when taken). */
int vb_dem_obs_save(const vb_dem_obs *o, vb_bytes *b) {
    long v[5] = {o->kT, o->kP, o->kS, o->coll_mark, o->c_period};
    vb_snap_put(b, "obs.counters", VB_C_LONG, v, sizeof(long), 5);
    const char *name;
    vb_series *s;
    for (int k = 0; (s = obs_series((vb_dem_obs *)o, k, &name)); k++) vb_series_save(s, b, name);
    if (o->sync) vb_sync_save(o->sync, b, "sync");
    if (o->phases) vb_snap_put(b, "phases", VB_C_DOUBLE, o->phases, sizeof(double), o->n);
    return b->fail ? -1 : 0;
}

int vb_dem_obs_check(const vb_bytes *b, size_t n, const vb_dem_obs_params *p, vb_err *err) {
    static const char *const names[] = {"T", "floor_frac", "ceil_frac", "coll_rate", "s", "c", "s_shuf", "s_floor"};
    const char *bad = NULL;
    uint64_t k;
    if (!vb_snap_has(b, "obs.counters", VB_C_LONG, 5)) bad = "obs.counters";
    for (int i = 0; i < 8 && !bad; i++)
        if (!vb_series_has(b, names[i], &k)) bad = names[i];
    if (!bad && (vb_snap_count(b, "sync.n", &k) == 0) != (p->sync != 0)) bad = p->sync ? "sync.n" : "sync.* (not measured)";
    if (!bad && p->sync && !vb_sync_has(b, "sync", n)) bad = "sync.*";
    if (!bad && vb_snap_count(b, "phases", &k) == 0 && !vb_snap_has(b, "phases", VB_C_DOUBLE, n)) bad = "phases";
    if (bad)
        return vb_err_set(err, VB_ERR_INPUT,
                          "DEM observables: field %s of the checkpoint's record is missing, of another type or size, or "
                          "was recorded with other settings",
                          bad);
    return VB_OK;
}

vb_dem_obs *vb_dem_obs_restore(vb_dem *w, const vb_dem_obs_params *p, vb_bytes *b, vb_err *err) {
    vb_dem_obs *o = obs_new(w, p, 0, err);
    if (!o) return NULL;
    long v[5];
    uint64_t np = 0;
    int bad = vb_snap_get(b, "obs.counters", VB_C_LONG, v, sizeof(long), 5);
    const char *name;
    vb_series *s;
    for (int k = 0; !bad && (s = obs_series(o, k, &name)); k++) bad = vb_series_load(s, b, name) != 0;
    /* a window is saved exactly when the recorder measures synchronization */
    bad = bad || (vb_snap_count(b, "sync.n", &np) == 0) != (o->sync != NULL);
    if (!bad && o->sync) bad = vb_sync_load(o->sync, b, "sync") != 0;
    if (!bad && vb_snap_count(b, "phases", &np) == 0) {
        o->phases = malloc(o->n * sizeof *o->phases);
        bad = !o->phases || vb_snap_get(b, "phases", VB_C_DOUBLE, o->phases, sizeof(double), o->n);
    }
    if (bad) {
        vb_dem_obs_destroy(o);
        vb_err_set(err, VB_ERR_INPUT, "DEM observables: the checkpoint is truncated or was recorded with other settings");
        return NULL;
    }
    o->kT = v[0];
    o->kP = v[1];
    o->kS = v[2];
    o->coll_mark = v[3];
    o->c_period = (int)v[4];
    return o;
}

static vb_dem_obs *obs_new(const vb_dem *w, const vb_dem_obs_params *p, int fresh, vb_err *err) {
    if (!(p->sample_dt > 0 && p->sample_dt <= 1)) {
        vb_err_set(err, VB_ERR_INPUT, "run.sample_dt = %g: must be in (0, 1] drive periods for the DEM (T at least once per period)",
                   p->sample_dt);
        return NULL;
    }
    if (p->sync && !(p->sync_average >= 1 && p->sync_average <= 1000)) {
        vb_err_set(err, VB_ERR_INPUT, "sync_average = %d: must be in [1, 1000] measurements", p->sync_average);
        return NULL;
    }
    vb_dem_obs *o = calloc(1, sizeof *o);
    if (!o) {
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    o->p = *p;
    o->spp = vb_dem_steps_per_period(w);
    o->n = vb_dem_n(w);
    double t = vb_dem_time(w);
    o->kT = (long)floor(t / p->sample_dt + 1e-9);
    o->kP = (long)floor(t + 1e-9);
    o->coll_mark = w->ncoll;
    o->frame = vb_frame_create(o->n);
    if (!o->frame) {
        vb_dem_obs_destroy(o);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    if (p->sync) {
        vb_sync_params sp = vb_sync_params_default();
        sp.samples_per_period = p->sync_samples_per_period;
        sp.window = p->sync_window;
        sp.seed = (uint64_t)w->p.seed;
        o->sync = vb_sync_create(o->n, &sp, err);
        if (!o->sync) {
            vb_dem_obs_destroy(o);
            return NULL;
        }
        /* the first sync sample at the next whole period */
        o->kS = (long)ceil(t - 1e-9) * p->sync_samples_per_period;
    }
    if (fresh) {
        double ff, cf;
        vb_dem_touch_fractions((vb_dem *)w, &ff, &cf); /* start the per-period marks now */
    }
    return o;
}

void vb_dem_obs_destroy(vb_dem_obs *o) {
    if (!o) return;
    vb_series *ss[] = {&o->T, &o->floor_frac, &o->ceil_frac, &o->coll_rate, &o->s, &o->c, &o->s_shuf, &o->s_floor};
    for (size_t k = 0; k < sizeof ss / sizeof ss[0]; k++) vb_series_free(ss[k]);
    vb_sync_destroy(o->sync);
    vb_frame_destroy(o->frame);
    free(o->phases);
    free(o);
}

static int oom(vb_err *err) { return vb_err_set(err, VB_ERR_RUNTIME, "DEM observables: out of memory"); }

/* Events due at the current step. */
static int events_now(vb_dem_obs *o, vb_dem *w, vb_err *err) {
    long st = vb_dem_steps(w);
    double t = vb_dem_time(w);
    if (step_of(o->spp, (double)o->kT * o->p.sample_dt) == st) {
        if (vb_series_push(&o->T, t, vb_dem_temperature(w)) != 0) return oom(err);
        o->kT++;
    }
    if (o->sync && step_of(o->spp, (double)o->kS / o->p.sync_samples_per_period) == st) {
        if (vb_dem_fill_frame(w, o->frame) != 0) return oom(err);
        vb_sync_push(o->sync, o->frame->z, o->frame->vz);
        o->kS++;
    }
    if (step_of(o->spp, (double)o->kP) == st) {
        if (st > 0) {
            double ff, cf;
            vb_dem_touch_fractions(w, &ff, &cf);
            double rate = (double)(w->ncoll - o->coll_mark) * 2.0 / (double)o->n;
            o->coll_mark = w->ncoll;
            if (vb_series_push(&o->floor_frac, t, ff) != 0 || vb_series_push(&o->ceil_frac, t, cf) != 0 ||
                vb_series_push(&o->coll_rate, t, rate) != 0)
                return oom(err);
            if (o->sync && vb_sync_ready(o->sync)) {
                vb_sync_result r;
                if (vb_sync_measure(o->sync, &r) != VB_OK) return oom(err);
                if (vb_series_push(&o->s, t, r.s) != 0 || vb_series_push(&o->c, t, r.c) != 0 ||
                    vb_series_push(&o->s_shuf, t, r.s_shuffled) != 0 || vb_series_push(&o->s_floor, t, r.s_floor) != 0)
                    return oom(err);
                o->c_period = r.c_period;
                if (!o->phases && !(o->phases = malloc(o->n * sizeof *o->phases))) return oom(err);
                memcpy(o->phases, vb_sync_phases(o->sync), o->n * sizeof *o->phases);
            }
        }
        o->kP++;
    }
    return VB_OK;
}

int vb_dem_obs_advance(vb_dem_obs *o, vb_dem *w, double t, vb_err *err) {
    long target = step_of(o->spp, t);
    int rc = events_now(o, w, err);
    while (rc == VB_OK && vb_dem_steps(w) < target) {
        long next = step_of(o->spp, (double)o->kT * o->p.sample_dt);
        long np = step_of(o->spp, (double)o->kP);
        if (np < next) next = np;
        if (o->sync) {
            long ns = step_of(o->spp, (double)o->kS / o->p.sync_samples_per_period);
            if (ns < next) next = ns;
        }
        if (next > target) next = target;
        if (next <= vb_dem_steps(w)) next = vb_dem_steps(w) + 1;
        rc = vb_dem_step(w, next - vb_dem_steps(w), err);
        if (rc == VB_OK) rc = events_now(o, w, err);
    }
    return rc;
}

const vb_series *vb_dem_obs_series(const vb_dem_obs *o, const char *name) {
    if (!strcmp(name, "T")) return &o->T;
    if (!strcmp(name, "floor_frac")) return &o->floor_frac;
    if (!strcmp(name, "ceil_frac")) return &o->ceil_frac;
    if (!strcmp(name, "coll_rate")) return &o->coll_rate;
    if (!strcmp(name, "s")) return &o->s;
    if (!strcmp(name, "c")) return &o->c;
    return NULL;
}

const double *vb_dem_obs_phases(const vb_dem_obs *o) { return o->phases; }

static double mean_after(const vb_series *s, double t0) {
    double sum = 0;
    long n = 0;
    for (size_t k = 0; k < s->n; k++)
        if (s->t[k] >= t0) {
            sum += s->y[k];
            n++;
        }
    return n ? sum / (double)n : NAN;
}

static double mean_last(const vb_series *s, int m) {
    if (s->n == 0) return NAN;
    size_t k0 = s->n > (size_t)m ? s->n - (size_t)m : 0;
    double sum = 0;
    for (size_t k = k0; k < s->n; k++) sum += s->y[k];
    return sum / (double)(s->n - k0);
}

int vb_dem_obs_absorbing(const vb_dem_obs *o, double T_absorb, double *t_absorbing) {
    const vb_series *T = &o->T;
    *t_absorbing = NAN;
    if (!T->n) return 0;
    size_t k = T->n;
    while (k > 0 && T->y[k - 1] < T_absorb) k--;
    if (k == T->n) return 0;
    double ta = T->t[k], span = T->t[T->n - 1] - ta, total = T->t[T->n - 1] - T->t[0];
    *t_absorbing = ta;
    return span >= ABSORB_MIN_PERIODS && span >= ABSORB_MIN_SHARE * total;
}

void vb_dem_obs_result(const vb_dem_obs *o, double transient, double T_absorb, vb_dem_result *r) {
    memset(r, 0, sizeof *r);
    const vb_series *T = &o->T;
    vb_steady_state(T->t, T->y, T->n, transient, &r->T);
    r->T_final = T->n ? T->y[T->n - 1] : NAN;
    r->absorbing = vb_dem_obs_absorbing(o, T_absorb, &r->t_absorbing);
    double t0 = r->T.ok ? r->T.t_start : 0;
    r->floor_frac = mean_after(&o->floor_frac, t0);
    r->ceil_frac = mean_after(&o->ceil_frac, t0);
    r->coll_rate = mean_after(&o->coll_rate, t0);
    r->s = r->c = r->s_shuffled = NAN;
    r->s_floor = sqrt(M_PI / (4.0 * (double)o->n));
    if (o->sync && o->s.n) {
        r->has_sync = 1;
        r->s = mean_last(&o->s, o->p.sync_average);
        r->c = mean_last(&o->c, o->p.sync_average);
        r->s_shuffled = mean_last(&o->s_shuf, o->p.sync_average);
        r->c_period = o->c_period;
    }
}
