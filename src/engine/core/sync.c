/* vibro synchronization measures (see vibro/sync.h for the definitions).
 *
 * Storage: a ring of the last window * samples_per_period samples, laid out [sample][grain] so
 * that a push is one contiguous copy. Each sample carries its global index g (samples since
 * the first push); the Fourier phase uses exp(-2 pi i g / (P S)), i.e. absolute time, so that
 * phases of different grains are comparable. */
#include "vibro/sync.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Sort key of the candidate search: the sum of z at KEY_SAMPLES samples spread over the window.
 * Coinciding grains have keys within KEY_SAMPLES tol_z, and a single sample would not do: at
 * some drive phases every grain can sit at the same height (e.g. on the floor). */
enum { KEY_SAMPLES = 8 };
typedef struct { double key; size_t i; } keyed;
static int by_key(const void *a, const void *b) {
    const keyed *x = a, *y = b;
    if (x->key < y->key) return -1;
    if (x->key > y->key) return 1;
    return (x->i > y->i) - (x->i < y->i);
}

/* Leader order: periodic grains first, by their repeat error at their own period (the grain
 * closest to its orbit leads), then aperiodic grains by index. */
typedef struct { double err; size_t i; } ranked;
static int by_rank(const void *a, const void *b) {
    const ranked *x = a, *y = b;
    if (x->err < y->err) return -1;
    if (x->err > y->err) return 1;
    return (x->i > y->i) - (x->i < y->i);
}

static int by_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

struct vb_sync {
    vb_sync_params p;
    size_t n;
    long m;          /* samples in the window: window * S */
    long count;      /* samples pushed */
    double *z, *vz;  /* ring [m][n] */
    int *period;     /* last measurement: period per grain */
    double *phase;   /* last measurement: phase per grain */
    int *group;      /* scratch: group id per grain */
    int *gperiod;    /* scratch: period of each group */
    double *rep;     /* scratch: repeat error per grain and lag [n][max_period] */
    void *order;     /* scratch: grains sorted by key (keyed[]) */
    void *rank;      /* scratch: grains in leader order (ranked[]) */
    double *tmp;     /* scratch: n doubles */
    uint64_t rng;
};

vb_sync_params vb_sync_params_default(void) {
    vb_sync_params p;
    p.samples_per_period = 32;
    p.window = 16;
    p.max_period = 8;
    p.tol_z = 0.02;
    p.seed = 1;
    return p;
}

vb_sync *vb_sync_create(size_t n, const vb_sync_params *p, vb_err *err) {
    if (n == 0) {
        vb_err_set(err, VB_ERR_INPUT, "sync: number of grains = 0: must be at least 1");
        return NULL;
    }
    if (p->samples_per_period < 4 || p->samples_per_period > 4096) {
        vb_err_set(err, VB_ERR_INPUT, "sync.samples_per_period = %d: must be in [4, 4096] (samples per drive period)",
                   p->samples_per_period);
        return NULL;
    }
    if (p->max_period < 1 || p->max_period > 16) {
        vb_err_set(err, VB_ERR_INPUT, "sync.max_period = %d: must be in [1, 16] (drive periods)", p->max_period);
        return NULL;
    }
    if (p->window < 2 * p->max_period || p->window > 1024) {
        vb_err_set(err, VB_ERR_INPUT, "sync.window = %d: must be in [2 max_period = %d, 1024] (drive periods)", p->window,
                   2 * p->max_period);
        return NULL;
    }
    if (!(p->tol_z > 0 && p->tol_z <= 1)) {
        vb_err_set(err, VB_ERR_INPUT, "sync.tol_z = %g: must be in (0, 1] (length unit)", p->tol_z);
        return NULL;
    }
    vb_sync *s = calloc(1, sizeof *s);
    if (!s) goto oom;
    s->p = *p;
    s->n = n;
    s->m = (long)p->window * p->samples_per_period;
    s->z = malloc((size_t)s->m * n * sizeof(double));
    s->vz = malloc((size_t)s->m * n * sizeof(double));
    s->period = calloc(n, sizeof(int));
    s->phase = calloc(n, sizeof(double));
    s->group = malloc(n * sizeof(int));
    s->gperiod = malloc(n * sizeof(int));
    s->rep = malloc(n * (size_t)p->max_period * sizeof(double));
    s->order = malloc(n * sizeof(keyed));
    s->rank = malloc(n * sizeof(ranked));
    s->tmp = malloc(n * sizeof(double));
    if (!s->z || !s->vz || !s->period || !s->phase || !s->group || !s->gperiod || !s->rep || !s->order || !s->rank || !s->tmp)
        goto oom;
    s->rng = p->seed * 0x9E3779B97F4A7C15ULL + 0x632BE59BD9B4E019ULL;
    return s;
oom:
    vb_sync_destroy(s);
    vb_err_set(err, VB_ERR_RUNTIME, "sync: out of memory for %zu grains", n);
    return NULL;
}

/* The saved fields: the sizes (checked against the measurement's own), the sample count and
 * generator, the window ring [m][n] of z and vz, the last measurement. */
int vb_sync_save(const vb_sync *s, vb_bytes *b, const char *prefix) {
    char nm[2 * VB_SNAP_NAME_MAX];
    const size_t ring = (size_t)s->m * s->n;
#define PUT(name, c, p, es, n) (snprintf(nm, sizeof nm, "%s." name, prefix), vb_snap_put(b, nm, c, p, es, n))
    PUT("n", VB_C_SIZE, &s->n, sizeof s->n, 1);
    PUT("m", VB_C_LONG, &s->m, sizeof s->m, 1);
    PUT("count", VB_C_LONG, &s->count, sizeof s->count, 1);
    PUT("rng", VB_C_U64, &s->rng, sizeof s->rng, 1);
    PUT("z", VB_C_DOUBLE, s->z, sizeof(double), ring);
    PUT("vz", VB_C_DOUBLE, s->vz, sizeof(double), ring);
    PUT("period", VB_C_INT, s->period, sizeof(int), s->n);
    PUT("phase", VB_C_DOUBLE, s->phase, sizeof(double), s->n);
#undef PUT
    return b->fail ? -1 : 0;
}

int vb_sync_has(const vb_bytes *b, const char *prefix, size_t n) {
    char nm[2 * VB_SNAP_NAME_MAX];
    uint64_t ring = 0;
#define HAS(name, c, k) (snprintf(nm, sizeof nm, "%s." name, prefix), vb_snap_has(b, nm, c, k))
    int ok = HAS("n", VB_C_SIZE, 1) && HAS("m", VB_C_LONG, 1) && HAS("count", VB_C_LONG, 1) && HAS("rng", VB_C_U64, 1) &&
             HAS("period", VB_C_INT, n) && HAS("phase", VB_C_DOUBLE, n);
    snprintf(nm, sizeof nm, "%s.z", prefix);
    ok = ok && vb_snap_count(b, nm, &ring) == 0 && HAS("z", VB_C_DOUBLE, ring) && HAS("vz", VB_C_DOUBLE, ring);
#undef HAS
    return ok;
}

int vb_sync_load(vb_sync *s, const vb_bytes *b, const char *prefix) {
    char nm[2 * VB_SNAP_NAME_MAX];
    const size_t ring = (size_t)s->m * s->n;
    size_t n = 0;
    long m = 0, count = 0;
    uint64_t rng = 0;
#define GET(name, c, p, es, k) (snprintf(nm, sizeof nm, "%s." name, prefix), vb_snap_get(b, nm, c, p, es, k) != 0)
    if (GET("n", VB_C_SIZE, &n, sizeof n, 1) || GET("m", VB_C_LONG, &m, sizeof m, 1) || n != s->n || m != s->m ||
        GET("count", VB_C_LONG, &count, sizeof count, 1) || count < 0 || GET("rng", VB_C_U64, &rng, sizeof rng, 1) ||
        GET("z", VB_C_DOUBLE, s->z, sizeof(double), ring) || GET("vz", VB_C_DOUBLE, s->vz, sizeof(double), ring) ||
        GET("period", VB_C_INT, s->period, sizeof(int), s->n) || GET("phase", VB_C_DOUBLE, s->phase, sizeof(double), s->n))
        return -1;
#undef GET
    s->count = count;
    s->rng = rng;
    return 0;
}

void vb_sync_destroy(vb_sync *s) {
    if (!s) return;
    free(s->z);
    free(s->vz);
    free(s->period);
    free(s->phase);
    free(s->group);
    free(s->gperiod);
    free(s->rep);
    free(s->order);
    free(s->rank);
    free(s->tmp);
    free(s);
}

void vb_sync_push(vb_sync *s, const double *z, const double *vz) {
    long slot = s->count % s->m;
    memcpy(s->z + (size_t)slot * s->n, z, s->n * sizeof(double));
    memcpy(s->vz + (size_t)slot * s->n, vz, s->n * sizeof(double));
    s->count++;
}

long vb_sync_samples(const vb_sync *s) { return s->count; }
int vb_sync_ready(const vb_sync *s) { return s->count >= s->m; }
const int *vb_sync_periods(const vb_sync *s) { return s->period; }
const double *vb_sync_phases(const vb_sync *s) { return s->phase; }

/* Sample of grain i with global index g (must lie in the window). */
static inline double zs(const vb_sync *s, long g, size_t i) { return s->z[(size_t)(g % s->m) * s->n + i]; }

/* Repeat errors of grain i: rep[n - 1] = max over the window of |z(t) - z(t - n)| (lag n drive
 * periods), n = 1 .. max_period; returns the period, the smallest n with rep[n - 1] <= tol_z,
 * or 0 (aperiodic). */
static int grain_period(const vb_sync *s, size_t i, double *rep) {
    const long S = s->p.samples_per_period, g0 = s->count - s->m, g1 = s->count;
    int per = 0;
    for (int n = 1; n <= s->p.max_period; n++) {
        long lag = n * S;
        double e = 0;
        for (long g = g1 - 1; g >= g0 + lag; g--) {
            double d = fabs(zs(s, g, i) - zs(s, g - lag, i));
            if (d > e) e = d;
        }
        rep[n - 1] = e;
        if (!per && e <= s->p.tol_z) per = n;
    }
    return per;
}

/* Phase of z_i at frequency 1 / (P S) per sample over the last P S samples (absolute time). */
static double grain_phase(const vb_sync *s, size_t i, int P) {
    const long S = s->p.samples_per_period, len = P * S, g1 = s->count;
    double re = 0, im = 0;
    for (long g = g1 - len; g < g1; g++) {
        double a = -2.0 * M_PI * (double)(g % len) / (double)len;
        double v = zs(s, g, i);
        re += v * cos(a);
        im += v * sin(a);
    }
    return atan2(im, re);
}

static uint64_t next_rand(uint64_t *x) {
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Do grains i and j coincide in z at every sample of the window? (Every sample, not only the
 * stroboscopic ones: grains can share z at one drive phase and differ elsewhere. z alone: v_z
 * jumps at an impact, and grains on one orbit whose impacts differ by the step's timing jitter
 * differ in v_z by the whole jump at a sample that falls between them, in z by v_z times the
 * jitter. Heights that agree at 32 samples per period agree in v_z between the impacts.) */
static int coincide(const vb_sync *s, size_t i, size_t j) {
    for (long g = s->count - 1; g >= s->count - s->m; g--)
        if (fabs(zs(s, g, i) - zs(s, g, j)) > s->p.tol_z) return 0;
    return 1;
}

int vb_sync_measure(vb_sync *s, vb_sync_result *r) {
    memset(r, 0, sizeof *r);
    if (!vb_sync_ready(s)) return VB_ERR_RUNTIME;
    const size_t n = s->n;
    const int MP = s->p.max_period;
    const long S = s->p.samples_per_period;
    size_t periodic = 0;
    keyed *ord = s->order;
    ranked *rk = s->rank;
    for (size_t i = 0; i < n; i++) {
        int per = grain_period(s, i, s->rep + i * (size_t)MP);
        s->period[i] = per;
        if (per) periodic++;
        r->period_count[per]++;
        double key = 0;
        for (int k = 0; k < KEY_SAMPLES; k++) key += zs(s, s->count - 1 - (long)k * (s->m / KEY_SAMPLES), i);
        ord[i].key = key;
        ord[i].i = i;
        rk[i].err = per ? s->rep[i * (size_t)MP + (size_t)(per - 1)] : INFINITY;
        rk[i].i = i;
        s->group[i] = -1;
    }
    r->s_floor = sqrt(M_PI / (4.0 * (double)n));
    r->periodic = (double)periodic / (double)n;

    /* groups: each leader, in leader order, takes every ungrouped grain that coincides with it.
     * The candidates lie within KEY_SAMPLES tol_z of the leader's key in key order. */
    qsort(ord, n, sizeof *ord, by_key);
    qsort(rk, n, sizeof *rk, by_rank);
    const double key_tol = KEY_SAMPLES * s->p.tol_z;
    int groups = 0, best_group = -1;
    size_t best = 0;
    int count[17]; /* members per period 0 .. max_period (<= 16) */
    for (size_t a = 0; a < n; a++) {
        size_t i = rk[a].i;
        if (s->group[i] >= 0) continue;
        s->group[i] = groups;
        /* first key >= key_i - key_tol */
        double ki = 0;
        for (int k = 0; k < KEY_SAMPLES; k++) ki += zs(s, s->count - 1 - (long)k * (s->m / KEY_SAMPLES), i);
        size_t lo = 0, hi = n;
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if (ord[mid].key < ki - key_tol) lo = mid + 1;
            else hi = mid;
        }
        size_t members = 1;
        memset(count, 0, sizeof count);
        count[s->period[i]]++;
        for (size_t b = lo; b < n && ord[b].key <= ki + key_tol; b++) {
            size_t j = ord[b].i;
            if (s->group[j] < 0 && coincide(s, i, j)) {
                s->group[j] = groups;
                count[s->period[j]]++;
                members++;
            }
        }
        /* the group's period: the most common among its members (ties: the shorter; aperiodic
         * only when no member has a period) */
        int gp = 0;
        for (int k = 1; k <= MP; k++)
            if (count[k] > count[gp] || (gp == 0 && count[k] > 0)) gp = k;
        s->gperiod[groups] = gp;
        if (members > best) {
            best = members;
            best_group = groups;
        }
        groups++;
    }
    r->groups = groups;
    r->c = (double)best / (double)n;
    r->c_period = best_group >= 0 ? s->gperiod[best_group] : 0;

    /* jitter of the largest group: the median of its members' repeat errors at its period */
    r->jitter = NAN;
    if (r->c_period > 0) {
        size_t m = 0;
        for (size_t i = 0; i < n; i++)
            if (s->group[i] == best_group) s->tmp[m++] = s->rep[i * (size_t)MP + (size_t)(r->c_period - 1)];
        qsort(s->tmp, m, sizeof *s->tmp, by_double);
        r->jitter = m % 2 ? s->tmp[m / 2] : 0.5 * (s->tmp[m / 2 - 1] + s->tmp[m / 2]);
    }

    /* phases at the period of each grain's group (members of one orbit share the frequency) */
    double re = 0, im = 0, rs = 0, is = 0;
    for (size_t i = 0; i < n; i++) {
        int per = s->gperiod[s->group[i]];
        int P = per ? per : s->p.window;
        double th = grain_phase(s, i, P);
        s->phase[i] = th < 0 ? th + 2 * M_PI : th;
        re += cos(th);
        im += sin(th);
        /* shuffled control: the history shifted by a random whole number k of drive periods,
         * o = k S samples, rotates the phase by -2 pi (k mod P) / P. A period-1 orbit keeps its
         * phase (s_shuffled = s: locked to the drive), grains sharing one slot of a period-n orbit
         * are scattered over its n slots and aperiodic grains over the window, so s_shuffled
         * falls to the floor there. (A uniform offset over the window, as before, rotated every
         * phase by an independent uniform angle: the floor for any data, a control that could
         * not fail.) */
        long o = (long)(next_rand(&s->rng) % (uint64_t)s->p.window) * S;
        double ths = th - 2.0 * M_PI * (double)(o % (P * S)) / (double)(P * S);
        rs += cos(ths);
        is += sin(ths);
    }
    r->s = hypot(re, im) / (double)n;
    r->s_shuffled = hypot(rs, is) / (double)n;
    return VB_OK;
}
