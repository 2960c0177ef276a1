/* Synchronization map from isolated-grain dynamics (see vibro/syncmap.h).
 *
 * One point (A, h): `grains` independent grains, each with its own seeded random initial state
 * (the DEM engine's distribution: height uniform between the plates keeping 2 % of the free
 * height h - 1 off each, vz Gaussian of std dem.v0, at t = 0), integrated over `periods`
 * transient periods and then window + average - 1 sampled periods (samples_per_period samples
 * per period, at the engine's sample steps). The samples go through vibro/sync.h; s, c and the
 * periodic fraction are averaged over the measurements at the end of each of the last
 * `average` periods.
 *
 * Threads: grains are distributed over OpenMP threads; each grain's integration and its
 * samples depend only on (seed, grain index), and the measurement runs on one thread after all
 * grains are done, so results do not depend on the thread count.
 *
 * Fast-forward: a grain on a stable periodic orbit contracts onto it; once its state at whole
 * periods repeats after n periods within ff_tol at two consecutive periods, the rest of its
 * trajectory is the copy of its last n periods. The copy differs from the integration by about
 * ff_tol (1e-9 by default), seven orders below the coincidence tolerance tol_z of the measures;
 * aperiodic grains never repeat that closely and are integrated to the end. */
#include "vibro/syncmap.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static const double PLATE_CLEARANCE = 0.02; /* of h - 1, as the engine's initial heights */
static const int BOOTSTRAP = 200;           /* resamples of the error of s: its error ~ 1/sqrt(2 B) = 5 % */

vb_syncmap_params vb_syncmap_params_default(void) {
    vb_syncmap_params p;
    memset(&p, 0, sizeof p);
    p.dem = vb_dem_params_default();
    p.grains = 512;
    p.periods = 200;
    p.window = 16;
    p.average = 8;
    p.samples_per_period = 32;
    p.max_period = 8;
    p.tol_z = 0.02;
    p.ff_tol = 1e-9;
    p.threads = 0;
    return p;
}

long vb_syncmap_sampled_periods(const vb_syncmap_params *p) { return (long)p->window + p->average - 1; }

int vb_syncmap_params_validate(const vb_syncmap_params *p, double A, double h, vb_err *err) {
    if (!(p->grains >= 1 && p->grains <= 1000000))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.grains = %ld: must be in [1, 1e6] (grains per point)", p->grains);
    if (!(p->periods >= 0 && p->periods <= 100000000L))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.periods = %ld: must be in [0, 1e8] (transient, drive periods)", p->periods);
    if (!(p->max_period >= 1 && p->max_period <= VB_SYNCMAP_MAX_PERIOD))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.max_period = %d: must be in [1, %d] (drive periods)", p->max_period,
                          VB_SYNCMAP_MAX_PERIOD);
    if (!(p->window >= 2 * p->max_period && p->window <= 1024))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.window = %d: must be in [2 max_period = %d, 1024] (drive periods)", p->window,
                          2 * p->max_period);
    if (!(p->average >= 1 && p->average <= 1024))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.average = %d: must be in [1, 1024] (measurements, one per period)", p->average);
    if (!(p->samples_per_period >= 4 && p->samples_per_period <= 4096))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.samples_per_period = %d: must be in [4, 4096]", p->samples_per_period);
    if (!(p->tol_z > 0 && p->tol_z <= 0.5))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.tol_z = %g: must be in (0, 0.5] (sigma)", p->tol_z);
    if (!(p->ff_tol >= 0 && p->ff_tol <= 1e-4))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.ff_tol = %g: must be in [0, 1e-4] (sigma; 0 = no fast-forward)", p->ff_tol);
    if (!(p->threads >= 0 && p->threads <= 1024))
        return vb_err_set(err, VB_ERR_INPUT, "syncmap.threads = %d: must be in [0, 1024] (0 = all cores)", p->threads);
    double samples = (double)vb_syncmap_sampled_periods(p) * p->samples_per_period * (double)p->grains;
    if (samples > 2e9)
        return vb_err_set(err, VB_ERR_INPUT,
                          "syncmap: %ld grains x %ld sampled periods x %d samples = %g samples: must be <= 2e9 (memory)",
                          p->grains, vb_syncmap_sampled_periods(p), p->samples_per_period, samples);
    vb_dem_params d = p->dem;
    d.A = A;
    d.h = h;
    vb_iso *m = vb_iso_create(&d, err);
    if (!m) return err ? err->code : VB_ERR_INPUT;
    vb_iso_destroy(m);
    return VB_OK;
}

/* ---------------------------------------------------------------- random initial states */

static uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Uniform in (0, 1) from a splitmix64 stream. */
static double uniform(uint64_t *x) {
    *x += 0x9E3779B97F4A7C15ULL;
    return ((double)(mix64(*x) >> 11) + 0.5) * 0x1.0p-53;
}

/* ---------------------------------------------------------------- one grain */

typedef struct grain_out {
    double *z, *vz;       /* [sample][grain] of the point */
    size_t n;
    long imp_floor, imp_ceil, contact_steps;
    int fast_forwarded;
    vb_err err;
    int status;
} grain_out;

typedef struct boundary { double z, vh; int wall; } boundary;

typedef struct grain_scratch {
    double *rz, *rv;      /* samples of the last max_period periods [period slot][sample] */
    long *rf, *rc;        /* impacts of those periods */
    long *rp;             /* period held by each slot (-1: not sampled) */
    boundary *b;          /* states at the last max_period + 2 whole periods */
} grain_scratch;

static int same_state(const boundary *a, const boundary *b, double tol) {
    return a->wall == b->wall && fabs(a->z - b->z) <= tol && fabs(a->vh - b->vh) <= tol;
}

/* Period in ring slot dst := period in slot src (samples and impacts). */
static void copy_period(grain_scratch *ws, int S, long dst, long src) {
    if (src != dst) {
        memcpy(ws->rz + dst * S, ws->rz + src * S, (size_t)S * sizeof(double));
        memcpy(ws->rv + dst * S, ws->rv + src * S, (size_t)S * sizeof(double));
    }
    ws->rf[dst] = ws->rf[src];
    ws->rc[dst] = ws->rc[src];
}

static void run_grain(const vb_syncmap_params *p, const vb_iso *m, size_t i, grain_scratch *ws, grain_out *o) {
    const int S = p->samples_per_period, R = p->max_period, NB = p->max_period + 2;
    const long P = p->periods, total = P + vb_syncmap_sampled_periods(p);
    const size_t n = o->n;
    vb_iso_info in;
    vb_iso_get_info(m, &in);

    uint64_t rng = mix64((uint64_t)p->dem.seed * 0x9E3779B97F4A7C15ULL ^ mix64((uint64_t)i + 0x632BE59BD9B4E019ULL));
    double clear = PLATE_CLEARANCE * (in.h - 1.0);
    double z0 = 0.5 + clear + (in.h - 1.0 - 2.0 * clear) * uniform(&rng);
    double u1 = uniform(&rng), u2 = uniform(&rng);
    double vz0 = p->dem.v0 * sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);

    vb_iso_state s;
    int st = vb_iso_init(m, &s, 0, z0, vz0, &o->err);
    if (st != VB_OK) {
        o->status = st;
        return;
    }
    /* copy_from: first period copied from the ring (-1: none yet); the ff_period periods
     * after a detection are integrated with samples, so the ring holds one whole orbit */
    long copy_from = -1, ff_period = 0;
    for (int k = 0; k < R; k++) ws->rp[k] = -1;
    for (long per = 0; per < total; per++) {
        long slot = per % R;
        if (copy_from >= 0 && per >= copy_from) {
            copy_period(ws, S, slot, (per - ff_period) % R);
        } else {
            st = vb_iso_advance(m, &s, per * in.steps_per_period, &o->err);
            if (st != VB_OK) {
                o->status = st;
                return;
            }
            ws->rp[slot] = -1;
            boundary *bn = &ws->b[per % NB];
            bn->z = s.z;
            bn->vh = s.vh;
            bn->wall = s.wall;
            if (copy_from < 0 && p->ff_tol > 0 && per >= 2)
                for (int k = 1; k <= R && per - 1 - k >= 0; k++)
                    if (same_state(bn, &ws->b[(per - k) % NB], p->ff_tol) &&
                        same_state(&ws->b[(per - 1) % NB], &ws->b[(per - 1 - k) % NB], p->ff_tol)) {
                        int have = 1; /* the ring already holds periods per - k .. per - 1 */
                        for (long q = per - k; q < per; q++) have &= ws->rp[q % R] == q;
                        copy_from = have ? per : per + k;
                        ff_period = k;
                        o->fast_forwarded = 1;
                        break;
                    }
            /* transient periods are sampled only to fill the ring of a detected orbit, and
             * for grains touching a plate at the whole period (resting grains, whose samples
             * cost nothing next to their contact steps, can then be copied at once) */
            if (copy_from == per) {
                copy_period(ws, S, slot, (per - ff_period) % R);
            } else if (per >= P || copy_from >= 0 || s.wall) {
                ws->rp[slot] = per;
                long f0 = s.impacts_floor, c0 = s.impacts_ceil;
                for (int j = 0; j < S; j++) {
                    long target = vb_iso_step_at(m, (double)per + (double)j / (double)S);
                    st = vb_iso_advance(m, &s, target, &o->err);
                    if (st != VB_OK) {
                        o->status = st;
                        return;
                    }
                    ws->rz[slot * S + j] = s.z;
                    ws->rv[slot * S + j] = vb_iso_velocity(m, &s);
                }
                /* impacts begun before the next whole period count in this one */
                st = vb_iso_advance(m, &s, (per + 1) * in.steps_per_period, &o->err);
                if (st != VB_OK) {
                    o->status = st;
                    return;
                }
                ws->rf[slot] = s.impacts_floor - f0;
                ws->rc[slot] = s.impacts_ceil - c0;
            }
        }
        if (per >= P) {
            size_t q0 = (size_t)(per - P) * (size_t)S;
            for (int j = 0; j < S; j++) {
                o->z[(q0 + (size_t)j) * n + i] = ws->rz[slot * S + j];
                o->vz[(q0 + (size_t)j) * n + i] = ws->rv[slot * S + j];
            }
            o->imp_floor += ws->rf[slot];
            o->imp_ceil += ws->rc[slot];
        }
    }
    o->contact_steps = s.contact_steps;
    o->status = VB_OK;
}

/* ---------------------------------------------------------------- measurement */

int vb_syncmap_measure(const vb_syncmap_params *p, size_t n, const double *z, const double *vz, long nsamples,
                       vb_syncmap_point *r, vb_err *err) {
    const int S = p->samples_per_period;
    if (nsamples != vb_syncmap_sampled_periods(p) * S)
        return vb_err_set(err, VB_ERR_INPUT, "syncmap measure: %ld samples: must be (window + average - 1) x %d = %ld", nsamples, S,
                          vb_syncmap_sampled_periods(p) * S);
    vb_sync_params sp = vb_sync_params_default();
    sp.samples_per_period = S;
    sp.window = p->window;
    sp.max_period = p->max_period;
    sp.tol_z = p->tol_z;
    sp.seed = (uint64_t)p->dem.seed;
    vb_sync *sy = vb_sync_create(n, &sp, err);
    if (!sy) return err ? err->code : VB_ERR_RUNTIME;
    double s_sum = 0, sh_sum = 0, c_sum = 0, per_sum = 0;
    int nm = 0;
    vb_sync_result res;
    memset(&res, 0, sizeof res);
    for (long q = 0; q < nsamples; q++) {
        vb_sync_push(sy, z + (size_t)q * n, vz + (size_t)q * n);
        if ((q + 1) % S == 0 && vb_sync_ready(sy)) {
            if (vb_sync_measure(sy, &res) != VB_OK) {
                vb_sync_destroy(sy);
                return vb_err_set(err, VB_ERR_RUNTIME, "syncmap: synchronization measure failed (out of memory)");
            }
            s_sum += res.s;
            sh_sum += res.s_shuffled;
            c_sum += res.c;
            per_sum += res.periodic;
            nm++;
        }
    }
    r->s = s_sum / nm;
    r->s_shuffled = sh_sum / nm;
    r->c = c_sum / nm;
    r->periodic = per_sum / nm;
    r->s_floor = res.s_floor;
    r->c_period = res.c_period;
    r->jitter = res.jitter;
    r->groups = res.groups;
    for (int k = 0; k <= VB_SYNCMAP_MAX_PERIOD; k++) r->period_count[k] = res.period_count[k];
    r->c_err = sqrt(r->c * (1.0 - r->c) / (double)n);
    /* bootstrap over grains of the last measurement's phases */
    const double *th = vb_sync_phases(sy);
    double *cs = malloc(2 * n * sizeof *cs);
    if (!cs) {
        vb_sync_destroy(sy);
        return vb_err_set(err, VB_ERR_RUNTIME, "syncmap: out of memory");
    }
    for (size_t k = 0; k < n; k++) {
        cs[2 * k] = cos(th[k]);
        cs[2 * k + 1] = sin(th[k]);
    }
    uint64_t rng = mix64((uint64_t)p->dem.seed + 0x5DEECE66DULL);
    double m1 = 0, m2 = 0;
    for (int b = 0; b < BOOTSTRAP; b++) {
        double re = 0, im = 0;
        for (size_t k = 0; k < n; k++) {
            size_t j = (size_t)(uniform(&rng) * (double)n);
            if (j >= n) j = n - 1;
            re += cs[2 * j];
            im += cs[2 * j + 1];
        }
        double sb = hypot(re, im) / (double)n;
        m1 += sb;
        m2 += sb * sb;
    }
    m1 /= BOOTSTRAP;
    m2 /= BOOTSTRAP;
    r->s_err = sqrt(fmax(m2 - m1 * m1, 0.0));
    free(cs);
    vb_sync_destroy(sy);
    return VB_OK;
}

/* ---------------------------------------------------------------- one point */

int vb_syncmap_point_run(const vb_syncmap_params *p, double A, double h, vb_syncmap_point *r, vb_err *err) {
    double t0 = vb_wall_time();
    memset(r, 0, sizeof *r);
    r->A = A;
    r->h = h;
    vb_dem_params d = p->dem;
    d.A = A;
    d.h = h;
    vb_iso *m = vb_iso_create(&d, err);
    if (!m) return err ? err->code : VB_ERR_INPUT;
    vb_iso_info in;
    vb_iso_get_info(m, &in);
    r->dt = in.dt;
    r->e_gw_meas = in.e_gw_meas;

    const size_t n = (size_t)p->grains;
    const int S = p->samples_per_period;
    const long nsamp = vb_syncmap_sampled_periods(p) * S;
    double *z = malloc((size_t)nsamp * n * sizeof(double));
    double *vz = malloc((size_t)nsamp * n * sizeof(double));
    if (!z || !vz) {
        free(z);
        free(vz);
        vb_iso_destroy(m);
        return vb_err_set(err, VB_ERR_RUNTIME, "syncmap: out of memory for %ld x %zu samples", nsamp, n);
    }
    int nt = 1;
#ifdef _OPENMP
    nt = p->threads > 0 ? p->threads : omp_get_max_threads();
#endif
    long bad = -1, imp_f = 0, imp_c = 0, csteps = 0, nff = 0;
    vb_err bad_err;
    vb_err_clear(&bad_err);
    int oom = 0;
#pragma omp parallel num_threads(nt) reduction(+ : imp_f, imp_c, csteps, nff)
    {
        grain_scratch ws;
        const int R = p->max_period;
        ws.rz = malloc((size_t)R * (size_t)S * sizeof(double));
        ws.rv = malloc((size_t)R * (size_t)S * sizeof(double));
        ws.rf = malloc((size_t)R * sizeof(long));
        ws.rc = malloc((size_t)R * sizeof(long));
        ws.rp = malloc((size_t)R * sizeof(long));
        ws.b = malloc((size_t)(R + 2) * sizeof(boundary));
        int ok = ws.rz && ws.rv && ws.rf && ws.rc && ws.rp && ws.b;
        if (!ok) {
#pragma omp atomic write
            oom = 1;
        }
#pragma omp for schedule(dynamic, 4)
        for (long i = 0; i < (long)n; i++) {
            if (!ok) continue;
            grain_out o;
            memset(&o, 0, sizeof o);
            o.z = z;
            o.vz = vz;
            o.n = n;
            run_grain(p, m, (size_t)i, &ws, &o);
            if (o.status != VB_OK) {
#pragma omp critical(syncmap_bad)
                {
                    if (bad < 0 || i < bad) {
                        bad = i;
                        bad_err = o.err;
                    }
                }
                continue;
            }
            imp_f += o.imp_floor;
            imp_c += o.imp_ceil;
            csteps += o.contact_steps;
            nff += o.fast_forwarded;
        }
        free(ws.rz);
        free(ws.rv);
        free(ws.rf);
        free(ws.rc);
        free(ws.rp);
        free(ws.b);
    }
    vb_iso_destroy(m);
    int st = VB_OK;
    if (oom) {
        st = vb_err_set(err, VB_ERR_RUNTIME, "syncmap: out of memory for the per-thread buffers");
    } else if (bad >= 0) {
        st = vb_err_set(err, bad_err.code ? bad_err.code : VB_ERR_RUNTIME, "grain %ld: %s", bad, bad_err.msg);
    } else {
        st = vb_syncmap_measure(p, n, z, vz, nsamp, r, err);
        double np = (double)vb_syncmap_sampled_periods(p) * (double)n;
        r->floor_rate = (double)imp_f / np;
        r->ceil_rate = (double)imp_c / np;
        r->fast_forwarded = (double)nff / (double)n;
        r->contact_steps = csteps;
    }
    free(z);
    free(vz);
    r->wall_s = vb_wall_time() - t0;
    return st;
}

/* ---------------------------------------------------------------- the grid */

int vb_syncmap_run(const vb_syncmap_params *p, const double *A, size_t nA, const double *h, size_t nh,
                   vb_syncmap_point *out, long *done, vb_syncmap_progress_fn fn, void *user, vb_err *err) {
    long total = (long)(nA * nh);
    if (done) *done = 0;
    for (size_t ia = 0; ia < nA; ia++)
        for (size_t ih = 0; ih < nh; ih++) {
            if (vb_cancel_requested())
                return vb_err_set(err, VB_ERR_CANCEL, "syncmap interrupted after %ld of %ld points", done ? *done : 0L, total);
            size_t k = ia * nh + ih;
            int st = vb_syncmap_point_run(p, A[ia], h[ih], &out[k], err);
            if (st != VB_OK) {
                char msg[sizeof err->msg];
                snprintf(msg, sizeof msg, "%s", err->msg);
                return vb_err_set(err, st, "point A = %g, h = %g sigma: %s", A[ia], h[ih], msg);
            }
            if (done) *done = (long)k + 1;
            if (fn) fn(user, (long)k + 1, total);
        }
    return VB_OK;
}
