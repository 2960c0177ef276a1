/* Coarse-grained engine core: event calendar, predictions, collisions, cell crossings,
 * neighbour lists, frame rebasing and the main loop. See cg_internal.h for the scheme. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cg_internal.h"
#ifdef __SSE2__
#include <emmintrin.h>
#endif

/* Events per calendar bucket aimed at (the current bucket is scanned linearly for its minimum). */
#define CAL_EVENTS_PER_BUCKET 1.0
/* The bucket width is re-tuned when the measured event rate drifts by more than this factor. */
#define CAL_RETUNE_FACTOR 2.0
/* The width is checked after every CAL_CHECK_WORK units of calendar work (a pop, a node scanned
 * or walked, a bitmap word skipped), so that a width gone wrong is noticed after a bounded
 * amount of wasted work whatever the event rate, and ... */
#define CAL_CHECK_WORK 256
/* ... judged on at least this many pops (the rate's relative noise is 1/sqrt of it), restarting
 * the measurement after CAL_TUNE_POPS pops so that it follows a drifting rate. */
#define CAL_MIN_POPS 16
#define CAL_TUNE_POPS 4096
/* A rebuild (O(N)) is allowed once the calendar did this many work units per disk since the
 * last one: its cost stays a bounded fraction of the work it saves. */
#define CAL_REBUILD_WORK_PER_DISK 0.25
/* Rebase after this many events per disk even without drag (keeps u small relative to its resolution). */
#define RB_EVENTS_PER_DISK 64

/* cond ? a : b on the bit patterns: a select the compiler cannot turn into a branch (with
 * trapping maths it does not if-convert floating-point selects itself). For unpredictable
 * conditions whose both values are computed anyway. */
static inline double sel(int cond, double a, double b) {
    uint64_t ua, ub, m = (uint64_t)0 - (uint64_t)(cond != 0);
    memcpy(&ua, &a, sizeof ua);
    memcpy(&ub, &b, sizeof ub);
    uint64_t r = (ua & m) | (ub & ~m);
    double d;
    memcpy(&d, &r, sizeof d);
    return d;
}

/* ------------------------------------------------------------------------------------------ */
/* Frame time                                                                                 */

double cg_t_of_w(const vb_cg *w, double u) {
    if (w->gamma > 0) return w->t_ref - log1p(-w->gamma * u) / w->gamma;
    return w->t_ref + u;
}

double cg_w_of_t(const vb_cg *w, double t) {
    if (w->gamma > 0) return -expm1(-w->gamma * (t - w->t_ref)) / w->gamma;
    return t - w->t_ref;
}

void cg_set_gamma(vb_cg *w, double gamma) {
    w->gamma = gamma;
    w->w_inf = gamma > 0 ? 1.0 / gamma : INFINITY;
    /* rebase after one e-fold of the velocities: u in [0, (1 - 1/e)/gamma] */
    w->w_rb = gamma > 0 ? -expm1(-1.0) / gamma : INFINITY;
}

/* ------------------------------------------------------------------------------------------ */
/* Event calendar: nslot buckets of width bw in frame time, a window [cur, cur + nslot) of bucket
 * indices maps one-to-one onto the slots; later events wait in an overflow list that is merged
 * in every nslot/2 bucket advances, before any of them can become due. Buckets are singly
 * linked lists of pooled nodes (time, disk, link: 16 bytes) and removal is lazy: it marks the
 * disk's live node (e->qnode) dead, and dead nodes are unlinked and freed when their bucket is
 * scanned. Inserting thus writes only the bucket head and a recycled node (last freed, still in
 * cache), and removing touches no other disk's node (cache misses at large N); scanning reads
 * nodes only. A bitmap of non-empty slots skips empty buckets. */

static void cal_pool_grow(vb_cg *w) {
    int32_t cap = w->q_cap * 2;
    cg_qnode *q = realloc(w->q, (size_t)cap * sizeof *q);
    VB_ASSERT(q != NULL);
    for (int32_t k = w->q_cap; k < cap; k++) q[k].next = k + 1 < cap ? k + 1 : w->q_free;
    w->q_free = w->q_cap;
    w->bytes += (size_t)(cap - w->q_cap) * sizeof *q;
    w->q = q;
    w->q_cap = cap;
}

static inline int32_t node_alloc(vb_cg *w) {
    if (w->q_free < 0) cal_pool_grow(w);
    int32_t k = w->q_free;
    w->q_free = w->q[k].next;
    return k;
}

static inline void node_free(vb_cg *w, int32_t k) {
    w->q[k].next = w->q_free;
    w->q_free = k;
}

/* Removal marks the node dead (disk -1): scans then need no access to the event records. */
static inline int node_live(const vb_cg *w, int32_t k) { return w->q[k].disk >= 0; }

static inline void cal_insert(vb_cg *w, int32_t i) {
    cg_event *e = &w->e[i];
    if (!(e->w < INFINITY)) {
        e->qslot = -1;
        e->qnode = -1;
        return;
    }
    if (e->apos < 0) {
        e->apos = (int32_t)w->n_aset;
        w->aset[w->n_aset++] = i;
    }
    int32_t k = node_alloc(w);
    cg_qnode *nd = &w->q[k];
    nd->t = e->w;
    nd->disk = i;
    double b = e->w * w->inv_bw;
    if (b < (double)(w->cur + (int64_t)w->nslot)) {
        int64_t kb = (int64_t)b;
        if (kb < w->cur) kb = w->cur;
        int32_t sl = (int32_t)(kb & w->mask);
        nd->next = w->qhead[sl];
        w->qhead[sl] = k;
        w->qbits[sl >> 6] |= (uint64_t)1 << (sl & 63);
        e->qslot = sl;
        w->n_cal++;
    } else {
        nd->next = w->q_ovfh;
        w->q_ovfh = k;
        e->qslot = -2;
        w->n_ovf++;
    }
    e->qnode = k;
}

static inline void cal_remove(vb_cg *w, int32_t i) {
    cg_event *e = &w->e[i];
    if (e->qslot == -1) return;
    if (e->qslot >= 0)
        w->n_cal--;
    else
        w->n_ovf--;
    w->q[e->qnode].disk = -1;
    e->qslot = -1;
    e->qnode = -1;
}

static void cal_migrate(vb_cg *w) {
    double lim = (double)(w->cur + (int64_t)w->nslot);
    int32_t k = w->q_ovfh, prev = -1;
    while (k >= 0) {
        int32_t nx = w->q[k].next;
        int live = node_live(w, k);
        w->cal_work++;
        if (!live || w->q[k].t * w->inv_bw < lim) {
            if (prev >= 0)
                w->q[prev].next = nx;
            else
                w->q_ovfh = nx;
            if (live) {
                int32_t i = w->q[k].disk;
                cal_remove(w, i);
                node_free(w, k);
                cal_insert(w, i);
            } else {
                node_free(w, k);
            }
        } else {
            prev = k;
        }
        k = nx;
    }
    w->next_migrate = w->cur + (int64_t)(w->nslot / 2);
}

static void cal_clear(vb_cg *w) {
    for (uint32_t s = 0; s < w->nslot; s++) w->qhead[s] = -1;
    memset(w->qbits, 0, (w->nslot / 64) * sizeof *w->qbits);
    for (int32_t k = 0; k < w->q_cap; k++) w->q[k].next = k + 1 < w->q_cap ? k + 1 : -1;
    w->q_free = 0;
    w->q_ovfh = -1;
    w->n_cal = w->n_ovf = 0;
    for (long i = 0; i < w->n; i++) {
        w->e[i].qslot = -1;
        w->e[i].qnode = -1;
        w->e[i].apos = -1;
    }
    w->n_aset = 0;
}

/* (Re)build the calendar with bucket width bw around the current frame time. */
static void cal_rebuild(vb_cg *w, double bw) {
    if (!(bw > 0) || !isfinite(bw)) bw = 1.0;
    w->bw = bw;
    w->inv_bw = 1.0 / bw;
    cal_clear(w);
    double c = floor(w->w_now * w->inv_bw);
    w->cur = c > 0 ? (int64_t)c : 0;
    w->next_migrate = w->cur + (int64_t)(w->nslot / 2);
    for (long i = 0; i < w->n; i++) cal_insert(w, (int32_t)i);
    w->tune_pops = 0;
    w->tune_w = w->w_now;
    w->cal_work = 0;
    w->cal_check = CAL_CHECK_WORK;
}

/* The same for the disks of the list aset only (the others have no event), in time proportional
 * to them and to the nslot / 64 bitmap words: every node is freed (buckets marked in the bitmap,
 * the overflow list), the list loses the disks without an event and the others are inserted. */
static void cal_rebuild_active(vb_cg *w, double bw) {
    if (!(bw > 0) || !isfinite(bw)) bw = 1.0;
    w->bw = bw;
    w->inv_bw = 1.0 / bw;
    for (uint32_t wi = 0; wi < w->nslot / 64; wi++) {
        uint64_t word = w->qbits[wi];
        while (word) {
            uint32_t sl = wi * 64 + (uint32_t)__builtin_ctzll(word);
            word &= word - 1;
            for (int32_t k = w->qhead[sl]; k >= 0;) {
                int32_t nx = w->q[k].next;
                node_free(w, k);
                k = nx;
            }
            w->qhead[sl] = -1;
        }
        w->qbits[wi] = 0;
    }
    for (int32_t k = w->q_ovfh; k >= 0;) {
        int32_t nx = w->q[k].next;
        node_free(w, k);
        k = nx;
    }
    w->q_ovfh = -1;
    w->n_cal = w->n_ovf = 0;
    double c = floor(w->w_now * w->inv_bw);
    w->cur = c > 0 ? (int64_t)c : 0;
    w->next_migrate = w->cur + (int64_t)(w->nslot / 2);
    long m = 0;
    for (long k = 0; k < w->n_aset; k++) {
        int32_t i = w->aset[k];
        cg_event *e = &w->e[i];
        e->qslot = -1;
        e->qnode = -1;
        if (e->w < INFINITY) {
            e->apos = (int32_t)m;
            w->aset[m++] = i;
        } else {
            e->apos = -1;
        }
    }
    w->n_aset = m;
    for (long k = 0; k < m; k++) cal_insert(w, w->aset[k]);
    w->tune_pops = 0;
    w->tune_w = w->w_now;
    w->cal_work = 0;
    w->cal_check = CAL_CHECK_WORK;
}

/* Bucket width from the scheduled events: their mean lead time over the number of events. */
static double cal_width_estimate(const vb_cg *w) {
    double sum = 0;
    long k = 0;
    for (long i = 0; i < w->n; i++)
        if (w->e[i].w < INFINITY) {
            sum += w->e[i].w - w->w_now;
            k++;
        }
    if (k == 0 || !(sum > 0)) return 1.0;
    return CAL_EVENTS_PER_BUCKET * (sum / (double)k) / (double)k;
}

/* Software pipeline of prefetches along the calendar (large N only: below it everything is in
 * cache and the extra loads only cost). Each event's work is a chain of dependent loads (bucket
 * node -> disk and event record -> its cells and partner -> the neighbours' disks), each a cache
 * miss once the engine outgrows the caches, and the event order is random in space. But the next
 * few pops are known already: the buckets a few widths ahead (one event per bucket on average)
 * hold them, and an event inserted before them in the meantime is rare (new events lie a mean
 * free time ahead, about N pops). So at every pop: the first node of the bucket CG_PF_NODE
 * widths ahead is fetched, the second node of the one CG_PF_NODE2 ahead, the disk and event
 * record of the one CG_PF_DISK ahead, the cells, the partner and its event record of the one
 * CG_PF_CELL ahead, and the neighbours' disks and the partner's calendar node (written when it
 * is removed at the collision) of the one CG_PF_NBR ahead. (Measured: the live first node of
 * each of the next 30 buckets is popped or re-predicted before the window passes it in 100 % of
 * 38 737 cases at N = 2e5.) Prefetches
 * change no state: the events processed and their order are the same with or without them.
 * (The helpers are always inlined: GCC deems a call that only loads and prefetches free of
 * effects and deletes it before inlining it.) Measured at phi = 0.5, elastic: 9 % less time per
 * collision at N = 2e5 (eight runs side by side, each faster), no change measurable at 1e6. */
#define CG_PF_MIN_N 50000
#define CG_PF_NODE 24u
#define CG_PF_NODE2 16u
#define CG_PF_DISK 12u
#define CG_PF_CELL 5u
#define CG_PF_NBR 2u

/* The disk of the first live node among the first two of bucket slot sl (-1 if none); both
 * nodes were fetched at earlier stages. */
static inline __attribute__((always_inline)) int32_t cal_head_disk(const vb_cg *w, uint32_t sl) {
    int32_t h = w->qhead[sl & w->mask];
    if (h < 0) return -1;
    if (w->q[h].disk >= 0) return w->q[h].disk;
    h = w->q[h].next;
    return h >= 0 ? w->q[h].disk : -1;
}

static inline __attribute__((always_inline)) void prefetch_cells(const vb_cg *w, const cg_disk *di) {
    const int32_t nc = w->nc;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        long i = di - w->d;
        const uint32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
        __builtin_prefetch(l);
        __builtin_prefetch(l + 16);
        __builtin_prefetch(&w->nl_n[i]);
        return;
    }
    if (nc < 3) return;
    const size_t cap = (size_t)w->ccap;
    for (int32_t oy = -1; oy <= 1; oy++) {
        int32_t y = di->cy + oy;
        y = y < 0 ? y + nc : (y >= nc ? y - nc : y);
        for (int32_t ox = -1; ox <= 1; ox++) {
            int32_t x = di->cx + ox;
            x = x < 0 ? x + nc : (x >= nc ? x - nc : x);
            size_t c = (size_t)y * (size_t)nc + (size_t)x;
            __builtin_prefetch(&w->cn[c]);
            __builtin_prefetch(&w->ce[c * cap]);
        }
    }
}

/* The neighbours' disk lines of the 3 x 3 block (cells mode), from cell arrays fetched earlier. */
static inline __attribute__((always_inline)) void prefetch_neighbours(const vb_cg *w, const cg_disk *di) {
    const int32_t nc = w->nc;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        long i = di - w->d;
        const uint32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
        int32_t m = w->nl_n[i];
        for (int32_t k = 0; k < m; k++) __builtin_prefetch(&w->d[l[k] & 0x0FFFFFFFu]);
        return;
    }
    if (nc < 3) return;
    const size_t cap = (size_t)w->ccap;
    for (int32_t oy = -1; oy <= 1; oy++) {
        int32_t y = di->cy + oy;
        y = y < 0 ? y + nc : (y >= nc ? y - nc : y);
        for (int32_t ox = -1; ox <= 1; ox++) {
            int32_t x = di->cx + ox;
            x = x < 0 ? x + nc : (x >= nc ? x - nc : x);
            size_t c = (size_t)y * (size_t)nc + (size_t)x;
            const int32_t *ce = w->ce + c * cap;
            int32_t m = w->cn[c];
            for (int32_t t = 0; t < m; t++) __builtin_prefetch(&w->d[ce[t]]);
        }
    }
}

static inline __attribute__((always_inline)) void cal_prefetch_ahead(const vb_cg *w, uint32_t found) {
    int32_t h = w->qhead[(found + CG_PF_NODE) & w->mask];
    if (h >= 0) __builtin_prefetch(&w->q[h]);
    h = w->qhead[(found + CG_PF_NODE2) & w->mask];
    if (h >= 0 && w->q[h].next >= 0) __builtin_prefetch(&w->q[w->q[h].next]);
    int32_t i = cal_head_disk(w, found + CG_PF_DISK);
    if (i >= 0) {
        __builtin_prefetch(&w->d[i]);
        __builtin_prefetch(&w->e[i]);
        __builtin_prefetch((const char *)&w->e[i] + sizeof(cg_event) - 1);
    }
    i = cal_head_disk(w, found + CG_PF_CELL);
    if (i >= 0) {
        const cg_event *e = &w->e[i];
        prefetch_cells(w, &w->d[i]);
        if (e->type == EV_COLL && e->partner >= 0 && e->partner < w->n) {
            const cg_event *ej = &w->e[e->partner];
            __builtin_prefetch(&w->d[e->partner]);
            __builtin_prefetch(ej);
            __builtin_prefetch((const char *)ej + sizeof(cg_event) - 1);
        }
    }
    i = cal_head_disk(w, found + CG_PF_NBR);
    if (i >= 0) {
        const cg_event *e = &w->e[i];
        prefetch_neighbours(w, &w->d[i]);
        if (e->type == EV_COLL && e->partner >= 0 && e->partner < w->n) {
            int32_t k = w->e[e->partner].qnode;
            if (k >= 0) __builtin_prefetch(&w->q[k], 1);
        }
    }
}

/* Disk with the earliest event, or -1 if none is scheduled. Stale nodes met on the way are
 * unlinked and freed. */
static inline int32_t cal_peek(vb_cg *w) {
    cg_qnode *q = w->q;
    for (;;) {
        if (w->n_cal == 0) {
            if (w->n_ovf == 0) return -1;
            double mn = INFINITY;
            for (int32_t k = w->q_ovfh; k >= 0; k = q[k].next) {
                if (node_live(w, k) && q[k].t < mn) mn = q[k].t;
                w->cal_work++;
            }
            double c = floor(mn * w->inv_bw);
            if (c > (double)w->cur) w->cur = (int64_t)c;
            cal_migrate(w);
            q = w->q;
            continue;
        }
        /* the next non-empty slot from the bitmap (no branch per empty bucket); the overflow
         * list must be merged in before the window passes next_migrate */
        uint32_t sl = (uint32_t)(w->cur & w->mask), wi = sl >> 6;
        uint64_t word = w->qbits[wi] & (~(uint64_t)0 << (sl & 63));
        while (word == 0) {
            wi = (wi + 1) & (w->nslot / 64 - 1);
            word = w->qbits[wi];
            w->cal_work++;
        }
        uint32_t found = wi * 64 + (uint32_t)__builtin_ctzll(word);
        int64_t ahead = (int64_t)((found - sl) & w->mask);
        if (w->cur + ahead >= w->next_migrate) {
            w->cur = w->next_migrate;
            cal_migrate(w);
            q = w->q;
            continue;
        }
        w->cur += ahead;
        int32_t best = -1, prev = -1;
        double bt = INFINITY;
        for (int32_t k = w->qhead[found]; k >= 0;) {
            int32_t nx = q[k].next;
            w->cal_work++;
            if (!node_live(w, k)) {
                if (prev >= 0)
                    q[prev].next = nx;
                else
                    w->qhead[found] = nx;
                node_free(w, k);
            } else {
                if (q[k].t < bt || best < 0) {
                    bt = q[k].t;
                    best = k;
                }
                prev = k;
            }
            k = nx;
        }
        if (best < 0) {
            w->qbits[found >> 6] &= ~((uint64_t)1 << (found & 63));
            continue;
        }
        /* the next pop comes from this bucket or the next non-empty one: fetch that bucket's
         * first node now (its head is almost always in the same cache line as this one's),
         * so that the next scan does not start with a cache miss */
        uint64_t rest = w->qbits[found >> 6] & (~(uint64_t)1 << (found & 63));
        if (rest) {
            int32_t h2 = w->qhead[(found & ~63u) + (uint32_t)__builtin_ctzll(rest)];
            if (h2 >= 0) __builtin_prefetch(&q[h2]);
        }
        if (w->n >= CG_PF_MIN_N) cal_prefetch_ahead(w, found);
        return q[best].disk;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Predictions                                                                                 */

static inline void disk_update(cg_disk *d, double wn) {
    double dt = wn - d->w;
    d->x += d->vx * dt;
    d->y += d->vy * dt;
    d->w = wn;
}

static inline double wrap_d(double dx, double L, double hL) {
    if (dx > hL) return dx - L;
    if (dx < -hL) return dx + L;
    return dx;
}

/* Try disk j as the collision partner of disk i: (dx, dy) = r_i - r_j (periodic image chosen),
 * (dvx, dvy) = V_i - V_j at the current frame time. *best is the frame-time lead to beat; a
 * smaller one replaces it and sets *bp = j. The root is the smaller one of |dr + dv s|^2 = sigma^2
 * in the cancellation-free form c / (-b + sqrt(b^2 - a c)); a pair that overlaps by round-off
 * while approaching collides at once (no overlap can grow, no event lies in the past). Receding
 * pairs (b >= 0), pairs whose root cannot beat *best (s >= c / (-2 b)) and the excluded disk
 * skip are rejected by one test (one branch: these outcomes are unpredictable), before any
 * division or square root. */
static inline void pair_finish(double b, double c, double dvx, double dvy, int32_t j, double *best, int32_t *bp) {
    double s = 0;
    if (c > 0) {
        double a = dvx * dvx + dvy * dvy;
        double disc = b * b - a * c;
        if (!(disc > 0)) return;
        s = c / (-b + sqrt(disc));
    }
    if (s < *best) {
        *best = s;
        *bp = j;
    }
}

static inline void pair_core(double dx, double dy, double dvx, double dvy, int32_t j, int32_t skip, double *best,
                             int32_t *bp) {
    double b = dx * dvx + dy * dvy;
    double c = dx * dx + dy * dy - 1.0;
    if ((b < 0) & (c < (-2.0 * b) * *best) & (j != skip)) pair_finish(b, c, dvx, dvy, j, best, bp);
}

/* Disk j against disk i (updated to wn: xi, yi, vxi, vyi) with the image shift (ox, oy) of i. */
__attribute__((unused)) static inline void pair_try(const cg_disk *dj, int32_t j, int32_t skip, double wn, double xi, double yi, double vxi,
                            double vyi, double ox, double oy, double *best, int32_t *bp) {
    double dtj = wn - dj->w;
    double dx = xi - (dj->x + dj->vx * dtj) + ox;
    double dy = yi - (dj->y + dj->vy * dtj) + oy;
    pair_core(dx, dy, vxi - dj->vx, vyi - dj->vy, j, skip, best, bp);
}

#ifdef __SSE2__
/* Vectorised pair scan (SSE2, two pairs per step). Every root is computed with the scalar
 * formula above, operation for operation (hence the same values), but without any branch: the
 * cheap rejection test of pair_core is a branch that mispredicts about a third of the time,
 * which costs more than computing the square root and the division for every pair. Invalid
 * pairs (receding, no real root, the excluded disk) get INFINITY by masks; each lane keeps its
 * smallest root and that partner, and the lanes are merged at the end. */
typedef struct pair_acc {
    __m128d best; /* smallest root per lane */
    __m128d who;  /* its partner (index as a double, exact) */
} pair_acc;

static inline void pacc_init(pair_acc *acc) {
    acc->best = _mm_set1_pd(INFINITY);
    acc->who = _mm_set1_pd(-1.0);
}

static inline void pair_root2(pair_acc *acc, const cg_disk *d0, const cg_disk *d1, int32_t j0, int32_t j1,
                              __m128d skip, __m128d wn, __m128d xi, __m128d yi, __m128d vxi, __m128d vyi, __m128d ox,
                              __m128d oy) {
    const __m128d zero = _mm_setzero_pd(), inf = _mm_set1_pd(INFINITY);
    __m128d p0 = _mm_load_pd(&d0->x), p1 = _mm_load_pd(&d1->x);
    __m128d v0 = _mm_load_pd(&d0->vx), v1 = _mm_load_pd(&d1->vx);
    __m128d X = _mm_unpacklo_pd(p0, p1), Y = _mm_unpackhi_pd(p0, p1);
    __m128d VX = _mm_unpacklo_pd(v0, v1), VY = _mm_unpackhi_pd(v0, v1);
    __m128d DT = _mm_sub_pd(wn, _mm_set_pd(d1->w, d0->w));
    __m128d DX = _mm_add_pd(_mm_sub_pd(xi, _mm_add_pd(X, _mm_mul_pd(VX, DT))), ox);
    __m128d DY = _mm_add_pd(_mm_sub_pd(yi, _mm_add_pd(Y, _mm_mul_pd(VY, DT))), oy);
    __m128d DVX = _mm_sub_pd(vxi, VX), DVY = _mm_sub_pd(vyi, VY);
    __m128d B = _mm_add_pd(_mm_mul_pd(DX, DVX), _mm_mul_pd(DY, DVY));
    __m128d C = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(DX, DX), _mm_mul_pd(DY, DY)), _mm_set1_pd(1.0));
    __m128d A = _mm_add_pd(_mm_mul_pd(DVX, DVX), _mm_mul_pd(DVY, DVY));
    __m128d DISC = _mm_sub_pd(_mm_mul_pd(B, B), _mm_mul_pd(A, C));
    __m128d SQ = _mm_sqrt_pd(_mm_max_pd(DISC, zero));
    __m128d NB = _mm_xor_pd(B, _mm_set1_pd(-0.0));
    __m128d S = _mm_and_pd(_mm_cmpgt_pd(C, zero), _mm_div_pd(C, _mm_add_pd(NB, SQ)));
    __m128d J = _mm_cvtepi32_pd(_mm_set_epi32(0, 0, j1, j0));
    __m128d ok = _mm_and_pd(_mm_cmplt_pd(B, zero), _mm_or_pd(_mm_cmple_pd(C, zero), _mm_cmpgt_pd(DISC, zero)));
    ok = _mm_andnot_pd(_mm_cmpeq_pd(J, skip), ok);
    S = _mm_or_pd(_mm_and_pd(ok, S), _mm_andnot_pd(ok, inf));
    __m128d lt = _mm_cmplt_pd(S, acc->best);
    acc->best = _mm_or_pd(_mm_and_pd(lt, S), _mm_andnot_pd(lt, acc->best));
    acc->who = _mm_or_pd(_mm_and_pd(lt, J), _mm_andnot_pd(lt, acc->who));
}

/* Merge the lanes into (*best, *bp): the smaller root, lane 0 on ties; only if it beats *best. */
static inline void pacc_merge(const pair_acc *acc, double *best, int32_t *bp) {
    double b[2], j[2];
    _mm_storeu_pd(b, acc->best);
    _mm_storeu_pd(j, acc->who);
    int l = b[1] < b[0];
    double s = l ? b[1] : b[0];
    if (s < *best) {
        *best = s;
        *bp = (int32_t)(l ? j[1] : j[0]);
    }
}
#endif

/* Same with the nearest periodic image found per pair (single-cell boxes). */
__attribute__((unused)) static inline void pair_try_wrap(const vb_cg *w, int32_t j, int32_t skip, double wn, double xi, double yi,
                                 double vxi, double vyi, double *best, int32_t *bp) {
    const cg_disk *dj = &w->d[j];
    double dtj = wn - dj->w;
    double dx = wrap_d(xi - (dj->x + dj->vx * dtj), w->L, w->hL);
    double dy = wrap_d(yi - (dj->y + dj->vy * dtj), w->L, w->hL);
    pair_core(dx, dy, vxi - dj->vx, vyi - dj->vy, j, skip, best, bp);
}

/* Lead until disk i leaves its cell (cells mode); *dir receives the direction (0: +x, 1: -x,
 * 2: +y, 3: -y). The cell walls come from the table w->cb (cb[c] = c lc, cb[nc] = L exactly);
 * written with selects: the signs of the velocity components are unpredictable. */
static inline double cell_lead(const vb_cg *w, const cg_disk *di, int32_t *dir) {
    int px = di->vx > 0, py = di->vy > 0;
    double xb = w->cb[di->cx + px], yb = w->cb[di->cy + py];
    double sx = di->vx != 0 ? (xb - di->x) / di->vx : INFINITY;
    double sy = di->vy != 0 ? (yb - di->y) / di->vy : INFINITY;
    int ux = sx <= sy;
    double s = sel(ux, sx, sy);
    *dir = ux ? 1 - px : 3 - py;
    return s > 0 ? s : 0;
}

/* Lead until disk i leaves its neighbour shell (nlist mode): |r - c + V s| = shell. */
static inline double shell_lead(const vb_cg *w, int32_t i) {
    const cg_disk *di = &w->d[i];
    double a = di->vx * di->vx + di->vy * di->vy;
    if (a == 0) return INFINITY;
    double px = di->x - w->lcx[i], py = di->y - w->lcy[i];
    double b = px * di->vx + py * di->vy;
    double c = px * px + py * py - w->shell * w->shell;
    if (c >= 0) return 0;
    double sq = sqrt(b * b - a * c);
    /* the roots are -q/a and -c/q with q = b + sign(b) sq (both cancellation-free); c < 0 makes
     * one positive: the larger. No branch on the unpredictable sign of b. */
    double q = b + copysign(sq, b);
    double r1 = -q / a, r2 = -c / q;
    return r1 > r2 ? r1 : r2;
}

static inline void schedule(vb_cg *w, int32_t i, double s_move, int32_t move_type, int32_t dir) {
    cg_event *e = &w->e[i];
    double wm = w->w_now + s_move;
    /* collision or move: unpredictable, so selects */
    int coll = e->cw <= wm;
    e->w = sel(coll, e->cw, wm);
    e->type = coll ? EV_COLL : move_type;
    e->partner = coll ? e->cpartner : dir;
    e->pcount = e->cpcount;
    if (!(e->w < w->w_inf)) {
        e->w = INFINITY;
        e->type = EV_NONE;
    }
    cal_insert(w, i);
}

static inline void set_collision(vb_cg *w, int32_t i, double best, int32_t bp) {
    cg_event *e = &w->e[i];
    double cw = w->w_now + best;
    if (bp >= 0 && cw < w->w_inf) {
        e->cw = cw;
        e->cpartner = bp;
        e->cpcount = w->d[bp].ncoll;
    } else {
        e->cw = INFINITY;
        e->cpartner = -1;
    }
}

static inline int32_t wrapc(int32_t c, int32_t nc) { return c < 0 ? c + nc : (c >= nc ? c - nc : c); }

/* Image shift of a disk in neighbour cell c (unwrapped cell coordinate) seen from a disk in the
 * box: cells mode keeps every position inside its own cell, so the cell alone tells the image. */
static inline double cell_shift(int32_t c, int32_t nc, double L) { return c < 0 ? L : (c >= nc ? -L : 0.0); }

/* Cells are arrays of ccap disk indices (a multiple of 4) with a count. The disks of k cells are
 * gathered without a data-dependent branch: every cell copies all its ccap slots (16-byte
 * blocks) and the write position advances by its count only, so unused slots are overwritten by
 * the next cell. With gq, each gathered disk also gets the number q of its cell in the list (for
 * image shifts; only needed where the block touches the box sides). */
static inline int gather(vb_cg *w, const int32_t *cs, int k, uint8_t *gq) {
    const uint32_t cap = (uint32_t)w->ccap;
    int32_t *restrict gj = w->gj;
    const int32_t *restrict ce = w->ce;
    int m = 0;
    if (cap == 4) {
#pragma GCC unroll 9
        for (int q = 0; q < k; q++) {
            memcpy(gj + m, ce + (size_t)cs[q] * 4u, 4 * sizeof *gj);
            if (gq) memset(gq + m, q, 4);
            m += w->cn[cs[q]];
        }
        return m;
    }
    if (cap == 8) {
#pragma GCC unroll 9
        for (int q = 0; q < k; q++) {
            memcpy(gj + m, ce + (size_t)cs[q] * 8u, 8 * sizeof *gj);
            if (gq) memset(gq + m, q, 8);
            m += w->cn[cs[q]];
        }
        return m;
    }
#pragma GCC unroll 9
    for (int q = 0; q < k; q++) {
        const int32_t *src = ce + (size_t)cs[q] * (size_t)cap;
        for (uint32_t t = 0; t < cap; t += 4) memcpy(gj + m + t, src + t, 4 * sizeof *gj);
        if (gq) memset(gq + m, q, cap);
        m += w->cn[cs[q]];
    }
    return m;
}

/* The 3 x 3 block of cells around cell (cx, cy) (nc >= 3), with image shifts; returns whether
 * any shift is non-zero. */
static inline int block_cells(const vb_cg *w, int32_t cx, int32_t cy, int32_t cs[9], double sx[9], double sy[9]) {
    const int32_t nc = w->nc;
    int q = 0;
    for (int32_t oy = -1; oy <= 1; oy++) {
        int32_t y = cy + oy;
        int32_t row = wrapc(y, nc) * nc;
        double shy = cell_shift(y, nc, w->L);
        for (int32_t ox = -1; ox <= 1; ox++, q++) {
            int32_t x = cx + ox;
            cs[q] = row + wrapc(x, nc);
            sx[q] = cell_shift(x, nc, w->L);
            sy[q] = shy;
        }
    }
    return cx == 0 || cy == 0 || cx == nc - 1 || cy == nc - 1;
}

/* Pairs of disk i (updated to now) with the m gathered disks; image shifts by cell number when
 * sx is given, none otherwise. Disk i itself (own cell, no shift) has dr = dv = 0, so b = 0
 * rejects it without a test. */
static inline void scan_gathered(vb_cg *w, const cg_disk *di, int m, const double *sx, const double *sy,
                                 int32_t skip, double *best, int32_t *bp) {
    if (w->n_stale)
        for (int t = 0; t < m; t++) cg_disk_catch_up(w, &w->d[w->gj[t]]);
    const double xi = di->x, yi = di->y, vxi = di->vx, vyi = di->vy, wn = w->w_now;
    const cg_disk *d = w->d;
    const int32_t *gj = w->gj;
#ifdef __SSE2__
    /* pairs of gathered disks; an odd last one is paired with itself (same root twice) */
    const __m128d wn2 = _mm_set1_pd(wn), xi2 = _mm_set1_pd(xi), yi2 = _mm_set1_pd(yi);
    const __m128d vxi2 = _mm_set1_pd(vxi), vyi2 = _mm_set1_pd(vyi), z = _mm_setzero_pd();
    const __m128d sk = _mm_set1_pd((double)skip);
    pair_acc acc;
    pacc_init(&acc);
    if (sx) {
        const uint8_t *gq = w->gq;
        for (int t = 0; t < m; t += 2) {
            int t1 = t + 1 < m ? t + 1 : t;
            int32_t j0 = gj[t], j1 = gj[t1];
            __m128d ox = _mm_set_pd(sx[gq[t1]], sx[gq[t]]), oy = _mm_set_pd(sy[gq[t1]], sy[gq[t]]);
            pair_root2(&acc, &d[j0], &d[j1], j0, j1, sk, wn2, xi2, yi2, vxi2, vyi2, ox, oy);
        }
    } else {
        for (int t = 0; t < m; t += 2) {
            int t1 = t + 1 < m ? t + 1 : t;
            int32_t j0 = gj[t], j1 = gj[t1];
            pair_root2(&acc, &d[j0], &d[j1], j0, j1, sk, wn2, xi2, yi2, vxi2, vyi2, z, z);
        }
    }
    pacc_merge(&acc, best, bp);
#else
    for (int t = 0; t < m; t++) {
        int32_t j = gj[t];
        pair_try(&d[j], j, skip, wn, xi, yi, vxi, vyi, sx ? sx[w->gq[t]] : 0.0, sx ? sy[w->gq[t]] : 0.0, best, bp);
    }
#endif
}

/* Scan the 3 x 3 block of cells around disk i (nc >= 3), or the single cell (nc = 1). */
static inline void scan_block(vb_cg *w, const cg_disk *di, int32_t skip, double *best, int32_t *bp) {
    if (w->nc == 1) {
        /* a box below three cells: positions stay in [0, L) (crossings at the box sides), so
         * r_i - r_j lies in (-L, L)^2 and any of the 9 images of j may be touched before the
         * next crossing, not only the nearest one now (L can be as small as 2 sigma) */
        const double xi = di->x, yi = di->y, vxi = di->vx, vyi = di->vy, wn = w->w_now;
        const int32_t m = w->cn[0];
        if (w->n_stale)
            for (int32_t t = 0; t < m; t++) cg_disk_catch_up(w, &w->d[w->ce[t]]);
        for (int32_t t = 0; t < m; t++) {
            const int32_t j = w->ce[t];
            for (int gy = 0; gy < 3; gy++)
                for (int gx = 0; gx < 3; gx++)
                    pair_try(&w->d[j], j, skip, wn, xi, yi, vxi, vyi, w->img[gx], w->img[gy], best, bp);
        }
        return;
    }
    int32_t cs[9];
    double sx[9], sy[9];
    int edge = block_cells(w, di->cx, di->cy, cs, sx, sy);
    int m = gather(w, cs, 9, edge ? w->gq : NULL);
    scan_gathered(w, di, m, edge ? sx : NULL, sy, skip, best, bp);
}

/* Neighbour-list entries: disk index in the low bits, image code of the partner relative to the
 * list's owner in the top four (two bits per axis: 0 none, 1 +L, 2 -L; see w->img). */
#define NL_IDX_MASK 0x0FFFFFFFu
#define NL_IMG_SHIFT 28

/* Full prediction for disk i (updated to now): every neighbour but skip, plus the next
 * crossing / shell exit; schedules the event. */
static void predict_full(vb_cg *w, int32_t i, int32_t skip) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    /* with drag nothing happens at or after the horizon u = 1/gamma: pairs that cannot collide
     * before it fail the cheap rejection test (most of them when the gas runs down) */
    double best = w->w_inf - w->w_now;
    int32_t bp = -1;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        const double xi = di->x, yi = di->y, vxi = di->vx, vyi = di->vy, wn = w->w_now;
        const uint32_t *lst = w->nl + (size_t)i * (size_t)w->nl_cap;
        const cg_disk *d = w->d;
        int32_t m = w->nl_n[i];
        if (w->n_stale)
            for (int32_t k = 0; k < m; k++) cg_disk_catch_up(w, &w->d[lst[k] & NL_IDX_MASK]);
#ifdef __SSE2__
        const __m128d wn2 = _mm_set1_pd(wn), xi2 = _mm_set1_pd(xi), yi2 = _mm_set1_pd(yi);
        const __m128d vxi2 = _mm_set1_pd(vxi), vyi2 = _mm_set1_pd(vyi), sk = _mm_set1_pd((double)skip);
        pair_acc acc;
        pacc_init(&acc);
        for (int32_t k = 0; k < m; k += 2) {
            uint32_t e0 = lst[k], e1 = lst[k + 1 < m ? k + 1 : k];
            int32_t j0 = (int32_t)(e0 & NL_IDX_MASK), j1 = (int32_t)(e1 & NL_IDX_MASK);
            __m128d ox = _mm_setzero_pd(), oy = _mm_setzero_pd();
            if ((e0 | e1) > NL_IDX_MASK) {
                ox = _mm_set_pd(w->img[(e1 >> NL_IMG_SHIFT) & 3u], w->img[(e0 >> NL_IMG_SHIFT) & 3u]);
                oy = _mm_set_pd(w->img[e1 >> (NL_IMG_SHIFT + 2)], w->img[e0 >> (NL_IMG_SHIFT + 2)]);
            }
            pair_root2(&acc, &d[j0], &d[j1], j0, j1, sk, wn2, xi2, yi2, vxi2, vyi2, ox, oy);
        }
        pacc_merge(&acc, &best, &bp);
#else
        for (int32_t k = 0; k < m; k++) {
            uint32_t en = lst[k];
            int32_t j = (int32_t)(en & NL_IDX_MASK);
            double ox = 0, oy = 0;
            if (en > NL_IDX_MASK) {
                ox = w->img[(en >> NL_IMG_SHIFT) & 3u];
                oy = w->img[en >> (NL_IMG_SHIFT + 2)];
            }
            pair_try(&d[j], j, skip, wn, xi, yi, vxi, vyi, ox, oy, &best, &bp);
        }
#endif
        set_collision(w, i, best, bp);
        schedule(w, i, shell_lead(w, i), EV_SHELL, 0);
        return;
    }
    scan_block(w, di, skip, &best, &bp);
    set_collision(w, i, best, bp);
    int32_t dir;
    double sc = cell_lead(w, di, &dir);
    schedule(w, i, sc, EV_CELL, dir);
}

/* ------------------------------------------------------------------------------------------ */
/* Cells and neighbour lists                                                                   */

/* Room for at least need disks in every cell: larger arrays, same contents. */
static void cell_grow(vb_cg *w, int32_t need) {
    int32_t cap = (need + 3) / 4 * 4;
    if (cap <= w->ccap) return;
    VB_ASSERT(cap <= INT16_MAX); /* slots are 16-bit (cg_disk.cslot) */
    size_t ncell = (size_t)w->nc * (size_t)w->nc;
    int32_t *ce = calloc(ncell * (size_t)cap, sizeof *ce);
    int32_t *gj = malloc((size_t)(10 * cap) * sizeof *gj);
    uint8_t *gq = malloc((size_t)(10 * cap));
    VB_ASSERT(ce && gj && gq);
    for (size_t c = 0; c < ncell; c++)
        memcpy(ce + c * (size_t)cap, w->ce + c * (size_t)w->ccap, (size_t)w->cn[c] * sizeof *ce);
    w->bytes += (ncell * sizeof *ce + 10 * (sizeof *gj + 1)) * (size_t)(cap - w->ccap);
    free(w->ce);
    free(w->gj);
    free(w->gq);
    w->ce = ce;
    w->gj = gj;
    w->gq = gq;
    w->ccap = cap;
}

static inline void cell_remove(vb_cg *w, int32_t i) {
    const cg_disk *di = &w->d[i];
    int32_t c = di->cy * w->nc + di->cx;
    int32_t *e = w->ce + (size_t)c * (size_t)w->ccap;
    int32_t last = e[--w->cn[c]];
    e[di->cslot] = last;
    w->d[last].cslot = di->cslot;
}

static inline void cell_add(vb_cg *w, int32_t i) {
    cg_disk *di = &w->d[i];
    int32_t c = di->cy * w->nc + di->cx;
    if (w->cn[c] == w->ccap) cell_grow(w, w->ccap + 4);
    di->cslot = (int16_t)w->cn[c]++;
    w->ce[(size_t)c * (size_t)w->ccap + (size_t)di->cslot] = i;
}

static inline int32_t cell_coord(const vb_cg *w, double x) {
    int32_t c = (int32_t)floor(x * w->inv_lc);
    if (c < 0) c = 0;
    if (c >= w->nc) c = w->nc - 1;
    return c;
}

static inline double wrap_pos(double x, double L) {
    if (x >= L || x < 0) {
        x -= L * floor(x / L);
        if (x >= L) x = 0;
    }
    return x;
}

/* Cell steps of the crossing directions 0: +x, 1: -x, 2: +y, 3: -y. */
static const int32_t STEP_X[4] = {1, -1, 0, 0}, STEP_Y[4] = {0, 0, 1, -1};

/* Cell crossing of disk i (cells mode): move it, check the three newly adjacent cells. */
static void cross_cell(vb_cg *w, int32_t i, int32_t dir) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    cell_remove(w, i);
    const int32_t nc = w->nc;
    const int32_t stx = STEP_X[dir], sty = STEP_Y[dir];
    di->cx += stx;
    di->cy += sty;
    /* through the box side: the position jumps by L with the cell */
    if ((uint32_t)di->cx >= (uint32_t)nc) {
        if (di->cx == nc) { di->cx = 0; di->x -= w->L; }
        else { di->cx = nc - 1; di->x += w->L; }
    }
    if ((uint32_t)di->cy >= (uint32_t)nc) {
        if (di->cy == nc) { di->cy = 0; di->y -= w->L; }
        else { di->cy = nc - 1; di->y += w->L; }
    }
    cell_add(w, i);
    if (nc == 1) {
        cal_remove(w, i);
        predict_full(w, i, -1);
        return;
    }
    cg_event *e = &w->e[i];
    double best = e->cw - w->w_now; /* the stored prediction stays a candidate */
    int32_t bp = e->cpartner;
    if (!(best < w->w_inf - w->w_now)) {
        best = w->w_inf - w->w_now;
        bp = -1;
    }
    double best0 = best;
    /* the new strip: one cell further along the step, three cells across it */
    int32_t cs[3];
    double sx[3], sy[3];
    for (int32_t q = 0; q < 3; q++) {
        int32_t x = di->cx + stx + (q - 1) * sty * sty, y = di->cy + sty + (q - 1) * stx * stx;
        cs[q] = wrapc(y, nc) * nc + wrapc(x, nc);
        sx[q] = cell_shift(x, nc, w->L);
        sy[q] = cell_shift(y, nc, w->L);
    }
    int edge = di->cx <= 1 || di->cy <= 1 || di->cx >= nc - 2 || di->cy >= nc - 2;
    int m = gather(w, cs, 3, edge ? w->gq : NULL);
    scan_gathered(w, di, m, edge ? sx : NULL, sy, -1, &best, &bp);
    if (best < best0) set_collision(w, i, best, bp);
    int32_t ndir;
    double sc = cell_lead(w, di, &ndir);
    schedule(w, i, sc, EV_CELL, ndir);
}

static int nl_grow(vb_cg *w) {
    int cap = w->nl_cap * 2;
    uint32_t *nl = malloc((size_t)w->n * (size_t)cap * sizeof *nl);
    if (!nl) return -1;
    for (long i = 0; i < w->n; i++)
        memcpy(nl + (size_t)i * (size_t)cap, w->nl + (size_t)i * (size_t)w->nl_cap,
               (size_t)w->nl_n[i] * sizeof *nl);
    free(w->nl);
    w->bytes += (size_t)w->n * (size_t)(cap - w->nl_cap) * sizeof *nl;
    w->nl = nl;
    w->nl_cap = cap;
    return 0;
}

static inline void nl_push(vb_cg *w, int32_t i, uint32_t entry) {
    if (w->nl_n[i] == w->nl_cap) VB_ASSERT(nl_grow(w) == 0);
    w->nl[(size_t)i * (size_t)w->nl_cap + (size_t)w->nl_n[i]++] = entry;
}

/* Remove j from i's list (where it is: the lists are symmetric); a select finds it. */
static inline void nl_erase(vb_cg *w, int32_t i, int32_t j) {
    uint32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
    int32_t m = w->nl_n[i], pos = m - 1;
    for (int32_t k = 0; k < m; k++) pos = (l[k] & NL_IDX_MASK) == (uint32_t)j ? k : pos;
    l[pos] = l[m - 1];
    w->nl_n[i] = m - 1;
}

/* Image code of a centre difference d (in (-L, L)): 1 if the partner's image is at +L, 2 at -L. */
static inline uint32_t img_code(double d, double hL) { return d < -hL ? 1u : (d > hL ? 2u : 0u); }
/* The code of the reverse pair (j seen from i instead of i from j). */
static inline uint32_t img_flip(uint32_t c) { return c == 0 ? 0u : 3u - c; }

/* Append to i's list every disk whose list centre lies within sigma + 2 shell of i's centre,
 * with the image code of the pair; symmetric: also appends i to theirs when both is set. The
 * candidates from the cells are first compacted without branches (write always, advance when
 * selected). */
static void nl_collect(vb_cg *w, int32_t i, int both) {
    const cg_disk *di = &w->d[i];
    const double cxi = w->lcx[i], cyi = w->lcy[i], hL = w->hL, r2 = w->rlist2;
    int m;
    if (w->nc == 1) {
        /* small box: every image of every disk whose centre is within the list range (several
         * images of one disk may be, each gets its own entry; L >= 2 >= sigma + 2 shell keeps
         * a disk's own images out) */
        for (int32_t t = 0; t < w->cn[0]; t++) {
            int32_t j = w->ce[t];
            if (j == i) continue;
            double rx = cxi - w->lcx[j], ry = cyi - w->lcy[j];
            for (uint32_t gy = 0; gy < 3; gy++)
                for (uint32_t gx = 0; gx < 3; gx++) {
                    double dx = rx + w->img[gx], dy = ry + w->img[gy];
                    if (!(dx * dx + dy * dy < r2)) continue;
                    nl_push(w, i, (uint32_t)j | gx << NL_IMG_SHIFT | gy << (NL_IMG_SHIFT + 2));
                    if (both)
                        nl_push(w, j, (uint32_t)i | img_flip(gx) << NL_IMG_SHIFT | img_flip(gy) << (NL_IMG_SHIFT + 2));
                }
        }
        return;
    } else {
        int32_t cs[9];
        double sx[9], sy[9];
        block_cells(w, di->cx, di->cy, cs, sx, sy);
        m = gather(w, cs, 9, NULL);
    }
    int32_t *gj = w->gj;
    int k = 0;
    for (int t = 0; t < m; t++) {
        int32_t j = gj[t];
        double rx = cxi - w->lcx[j], ry = cyi - w->lcy[j];
        double dx = rx + w->img[img_code(rx, hL)], dy = ry + w->img[img_code(ry, hL)];
        gj[k] = j;
        k += (dx * dx + dy * dy < r2) & (j != i);
    }
    for (int t = 0; t < k; t++) {
        int32_t j = gj[t];
        double rx = cxi - w->lcx[j], ry = cyi - w->lcy[j];
        uint32_t gx = img_code(rx, hL), gy = img_code(ry, hL);
        nl_push(w, i, (uint32_t)j | gx << NL_IMG_SHIFT | gy << (NL_IMG_SHIFT + 2));
        if (both) nl_push(w, j, (uint32_t)i | img_flip(gx) << NL_IMG_SHIFT | img_flip(gy) << (NL_IMG_SHIFT + 2));
    }
}

/* Shell exit of disk i: new centre at its position, new list. */
static void rebuild_list(vb_cg *w, int32_t i) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    uint32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
    for (int32_t k = 0; k < w->nl_n[i]; k++) nl_erase(w, (int32_t)(l[k] & NL_IDX_MASK), i);
    w->nl_n[i] = 0;
    di->x = wrap_pos(di->x, w->L);
    di->y = wrap_pos(di->y, w->L);
    cell_remove(w, i);
    di->cx = cell_coord(w, di->x);
    di->cy = cell_coord(w, di->y);
    cell_add(w, i);
    w->lcx[i] = di->x;
    w->lcy[i] = di->y;
    nl_collect(w, i, 1);
    predict_full(w, i, -1);
}

/* ------------------------------------------------------------------------------------------ */
/* Collisions                                                                                  */

static inline void acc_temperature(vb_cg *w, double u) {
    /* integral of S f^2 dt = S (1 - gamma u) du between collisions (f = 1 - gamma u, dt = du / f);
     * T = S f^2 / (2N), the factor 1/(2N) is applied when the mean is read */
    w->acc_tdt += w->S * (u - w->w_acc) * (1.0 - 0.5 * w->gamma * (u + w->w_acc));
    w->w_acc = u;
}

__attribute__((cold, noinline)) static void log_collision(cg_coll_log *l, int32_t i, int32_t j, double t) {
    if (l->n == l->cap) {
        long cap = l->cap ? 2 * l->cap : 1024;
        int32_t *a = realloc(l->i, (size_t)cap * sizeof *a), *b = a ? realloc(l->j, (size_t)cap * sizeof *b) : NULL;
        if (a) l->i = a;
        if (b) l->j = b;
        double *c = b ? realloc(l->t, (size_t)cap * sizeof *c) : NULL;
        if (c) l->t = c;
        VB_ASSERT(a && b && c);
        l->cap = cap;
    }
    l->i[l->n] = i;
    l->j[l->n] = j;
    l->t[l->n] = t;
    l->n++;
}

/* Collide i and j at the current frame time (paper eq. 2-3 with DESIGN.md 4.1). Returns 0 if
 * the pair turned out not to approach (round-off at grazing incidence). */
static int collide(vb_cg *w, int32_t i, int32_t j) {
    cg_disk *di = &w->d[i], *dj = &w->d[j];
    const double wn = w->w_now;
    cg_disk_catch_up(w, di);
    cg_disk_catch_up(w, dj);
    disk_update(di, wn);
    disk_update(dj, wn);
    double dx = wrap_d(di->x - dj->x, w->L, w->hL);
    double dy = wrap_d(di->y - dj->y, w->L, w->hL);
    double r = sqrt(dx * dx + dy * dy);
    double nx = dx / r, ny = dy / r;
    double G = (di->vx - dj->vx) * nx + (di->vy - dj->vy) * ny;
    if (!(G < 0)) return 0;
    /* real velocity = V f with f = exp(-gamma (t - t_ref)) = 1 - gamma u */
    double f = 1.0 - w->gamma * wn;
    double tcoll = cg_t_of_w(w, wn);
    double ti = tcoll - di->t_last, tj = tcoll - dj->t_last;
    double a = w->alpha;
    /* TC model (Luding & McNamara, Granular Matter 1, 113 (1998)): a disk that collided less
     * than tc ago collides elastically, which removes inelastic collapse */
    if (w->tc > 0 && (ti < w->tc || tj < w->tc)) a = 1.0;
    int active = w->always_active || ti < w->tau_s || tj < w->tau_s;
    double Jv = 0.5 * (1.0 + a) * (-G) + (active ? w->delta / f : 0.0);
    acc_temperature(w, wn);
    double s0 = di->vx * di->vx + di->vy * di->vy + dj->vx * dj->vx + dj->vy * dj->vy;
    di->vx += Jv * nx;
    di->vy += Jv * ny;
    dj->vx -= Jv * nx;
    dj->vy -= Jv * ny;
    w->S += di->vx * di->vx + di->vy * di->vy + dj->vx * dj->vx + dj->vy * dj->vy - s0;
    di->ncoll++;
    dj->ncoll++;
    di->t_last = dj->t_last = tcoll;
    w->t_last_coll = tcoll;
    w->vir += Jv * f; /* sigma m J with the real impulse J = Jv f */
    w->ncoll++;
    if (w->clog) log_collision(w->clog, di->id, dj->id, tcoll);
    return 1;
}

/* ------------------------------------------------------------------------------------------ */
/* Main loop                                                                                   */

/* Width check (every CAL_CHECK_WORK units of calendar work): the width that puts
 * CAL_EVENTS_PER_BUCKET pops in a bucket at the measured pop rate; rebuild when the width is off
 * by more than CAL_RETUNE_FACTOR and enough work was done since the last rebuild. Counting work
 * rather than pops makes the check independent of the state: at a collapsing rate (a cooling or
 * near-absorbing layer, a frozen majority) the checks come as often as the waste they catch. */
static void cal_retune(vb_cg *w) {
    w->cal_check = w->cal_work + CAL_CHECK_WORK;
    if (w->tune_pops < CAL_MIN_POPS || w->cal_pinned) return;
    double span = w->w_now - w->tune_w;
    if (span > 0) {
        double target = CAL_EVENTS_PER_BUCKET * span / (double)w->tune_pops;
        if (w->bw > CAL_RETUNE_FACTOR * target || w->bw * CAL_RETUNE_FACTOR < target) {
            if ((double)w->cal_work >= CAL_REBUILD_WORK_PER_DISK * (double)w->n) cal_rebuild(w, target);
            return;
        }
    }
    if (w->tune_pops >= CAL_TUNE_POPS) {
        w->tune_pops = 0;
        w->tune_w = w->w_now;
    }
}

void cg_calendar_pin_width(vb_cg *w, double bw) {
    w->cal_pinned = 1;
    cal_rebuild(w, bw);
}

/* Process events with frame time <= w_stop. */
int cg_process_until(vb_cg *w, double w_stop) {
    for (;;) {
        if (w->cal_work >= w->cal_check) cal_retune(w);
        int32_t i = cal_peek(w);
        if (i < 0) return CG_P_EMPTY;
        cg_event *e = &w->e[i];
        if (e->w > w_stop) return CG_P_REACHED;
        if (w->ev_since_rb >= w->rb_events) return CG_P_REBASE;
        if (w->ncoll >= w->coll_stop) return CG_P_COLLSTOP;
        if ((w->nev & 0xFFFF) == 0 && vb_cancel_requested()) return CG_P_CANCEL;
        cal_remove(w, i);
        w->w_now = e->w;
        w->nev++;
        w->ev_since_rb++;
        w->tune_pops++;
        w->cal_work++;
        switch (e->type) {
        case EV_COLL: {
            int32_t j = e->partner;
            if (w->d[j].ncoll != e->pcount) {
                predict_full(w, i, -1);
                break;
            }
            cal_remove(w, j);
            /* a pair found not to approach (grazing round-off) is simply re-predicted */
            (void)collide(w, i, j);
            predict_full(w, i, j);
            predict_full(w, j, i);
            break;
        }
        case EV_CELL:
            cross_cell(w, i, e->partner);
            break;
        case EV_SHELL:
            rebuild_list(w, i);
            break;
        default:
            e->w = INFINITY;
            break;
        }
    }
}

/* Bring every disk to the current frame time and start a new frame there: positions stay,
 * V becomes the real velocity, local times become 0. */
void cg_sync_all(vb_cg *w) {
    for (long i = 0; i < w->n; i++) cg_disk_catch_up(w, &w->d[i]);
    acc_temperature(w, w->w_now);
    double tn = cg_t_of_w(w, w->w_now);
    double f = 1.0 - w->gamma * w->w_now;
    double S = 0;
    for (long i = 0; i < w->n; i++) {
        cg_disk *di = &w->d[i];
        disk_update(di, w->w_now);
        di->vx *= f;
        di->vy *= f;
        di->w = 0;
        S += di->vx * di->vx + di->vy * di->vy;
    }
    w->S = S;
    w->t_ref = tn;
    w->w_now = 0;
    w->w_acc = 0;
    w->ev_since_rb = 0;
}

/* Rebase without re-predicting: the new frame u' = (u - u0)/f with f = 1 - gamma u0 is an
 * affine image of the old one, so positions stay, V' = V f, and every local time and event time
 * maps as w' = (w - u0)/f (exact up to one rounding each, like any lazy update): x + V'(u' - w')
 * = x + V (u - w). Costs O(N) arithmetic instead of N predictions, which matters when the gas
 * runs down and few collisions happen per frame. */
void cg_rebase_affine(vb_cg *w) {
    acc_temperature(w, w->w_now);
    const double u0 = w->w_now, f = 1.0 - w->gamma * u0;
    const double tn = cg_t_of_w(w, u0);
    /* the disks of the list now, the others when next read (cg_disk_catch_up): the same
     * operations as here, in the same order, from the ring of frame maps */
    double *map = w->emap + 2u * (w->epoch & (CG_EMAP - 1u));
    map[0] = u0;
    map[1] = f;
    const uint16_t ep1 = (uint16_t)(w->epoch + 1u);
    for (long k = 0; k < w->n_aset; k++) {
        int32_t i = w->aset[k];
        cg_disk *di = &w->d[i];
        cg_event *e = &w->e[i];
        di->w = (di->w - u0) / f;
        di->vx *= f;
        di->vy *= f;
        di->ep = ep1;
        if (e->w < INFINITY) e->w = (e->w - u0) / f;
        if (e->cw < INFINITY) e->cw = (e->cw - u0) / f;
    }
    w->epoch++;
    w->n_stale = w->n - w->n_aset;
    double S = w->S * f * f;
    /* the new width from the pop rate measured in real time (the frame time runs at the real
     * time's rate at a frame's start); with too few pops for a rate, the old width scaled */
    double bw = w->cal_pinned ? w->bw : w->bw / f;
    if (w->tune_pops >= CAL_MIN_POPS && !w->cal_pinned) {
        double span = tn - cg_t_of_w(w, w->tune_w);
        if (span > 0) bw = CAL_EVENTS_PER_BUCKET * span / (double)w->tune_pops;
    }
    w->S = S;
    w->t_ref = tn;
    w->w_now = 0;
    w->w_acc = 0;
    cal_rebuild_active(w, bw);
    /* no disk lags by CG_EMAP frames (the ring's length) */
    if ((w->epoch & (CG_EMAP / 2u - 1u)) == 0 || w->eager_rebase)
        for (long i = 0; i < w->n; i++) cg_disk_catch_up(w, &w->d[i]);
}

/* Rank of each cell along a Z-order (Morton) curve: cells close in the plane get close ranks,
 * so disks sorted by it are close in memory in both directions, not only along rows. */
void cg_cell_order(vb_cg *w) {
    const int32_t nc = w->nc;
    const size_t ncell = (size_t)nc * (size_t)nc;
    uint64_t *key = malloc(ncell * sizeof *key);
    if (!key) {
        for (size_t c = 0; c < ncell; c++) w->crank[c] = (int32_t)c;
        return;
    }
    for (int32_t y = 0; y < nc; y++)
        for (int32_t x = 0; x < nc; x++) {
            uint64_t z = 0;
            for (int b = 0; b < 16; b++)
                z |= (uint64_t)((x >> b) & 1) << (2 * b) | (uint64_t)((y >> b) & 1) << (2 * b + 1);
            key[(size_t)y * (size_t)nc + (size_t)x] = z << 32 | (uint64_t)((size_t)y * (size_t)nc + (size_t)x);
        }
    /* radix sort of the keys, 8 bits a pass (the low 32 bits are the cell, unique) */
    uint64_t *tmp = malloc(ncell * sizeof *tmp);
    if (tmp) {
        for (int pass = 4; pass < 8; pass++) {
            size_t cnt[257] = {0};
            for (size_t c = 0; c < ncell; c++) cnt[((key[c] >> (8 * pass)) & 0xFF) + 1]++;
            for (int k = 0; k < 256; k++) cnt[k + 1] += cnt[k];
            for (size_t c = 0; c < ncell; c++) tmp[cnt[(key[c] >> (8 * pass)) & 0xFF]++] = key[c];
            uint64_t *sw = key;
            key = tmp;
            tmp = sw;
        }
        for (size_t r = 0; r < ncell; r++) w->crank[key[r] & 0xFFFFFFFFu] = (int32_t)r;
    } else {
        for (size_t c = 0; c < ncell; c++) w->crank[c] = (int32_t)c;
    }
    free(key);
    free(tmp);
}

/* Reorder disks along the Z-order of their cells (cache locality), rebuild cells / lists from
 * the positions, predict every event and rebuild the calendar. Disks must be synchronized
 * (w = w_now). */
void cg_rebuild_all(vb_cg *w) {
    const long n = w->n;
    const int32_t nc = w->nc;
    for (long i = 0; i < n; i++) {
        cg_disk *di = &w->d[i];
        cg_disk_catch_up(w, di);
        di->x = wrap_pos(di->x, w->L);
        di->y = wrap_pos(di->y, w->L);
        di->cx = cell_coord(w, di->x);
        di->cy = cell_coord(w, di->y);
    }
    /* counting sort by cell rank: disks that are close in space become close in memory */
    size_t ncell = (size_t)nc * (size_t)nc;
    int32_t *cnt = w->cn;
    for (size_t c = 0; c < ncell; c++) cnt[c] = 0;
    for (long i = 0; i < n; i++) cnt[w->crank[w->d[i].cy * nc + w->d[i].cx]]++;
    int32_t acc = 0, most = 0;
    for (size_t r = 0; r < ncell; r++) {
        int32_t k = cnt[r];
        if (k > most) most = k;
        cnt[r] = acc;
        acc += k;
    }
    for (long i = 0; i < n; i++) w->perm[cnt[w->crank[w->d[i].cy * nc + w->d[i].cx]]++] = (int32_t)i;
    cg_disk *tmp = (cg_disk *)aligned_alloc(64, (size_t)n * sizeof(cg_disk));
    if (tmp) {
        for (long k = 0; k < n; k++) tmp[k] = w->d[w->perm[k]];
        memcpy(w->d, tmp, (size_t)n * sizeof(cg_disk));
    }
    free(tmp);
    for (size_t c = 0; c < ncell; c++) w->cn[c] = 0;
    cell_grow(w, most);
    for (long i = 0; i < n; i++) cell_add(w, (int32_t)i);
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        for (long i = 0; i < n; i++) {
            w->lcx[i] = w->d[i].x;
            w->lcy[i] = w->d[i].y;
            w->nl_n[i] = 0;
        }
        for (long i = 0; i < n; i++) nl_collect(w, (int32_t)i, 0);
    }
    cal_clear(w);
    for (long i = 0; i < n; i++) {
        w->e[i].cw = INFINITY;
        predict_full(w, (int32_t)i, -1);
    }
    cal_rebuild(w, w->cal_pinned ? w->bw : cal_width_estimate(w));
    w->rb_events = (uint64_t)RB_EVENTS_PER_DISK * (uint64_t)n + 1000u;
}

/* Largest overlap sigma - r over all pairs of the given positions (cell search, cell >= sigma). */
double cg_max_overlap_pos(const double *x, const double *y, long n, double L) {
    int32_t nc = (int32_t)floor(L / 1.0);
    if (nc < 3) nc = 1;
    double lc = L / nc;
    int32_t *head = malloc((size_t)nc * (size_t)nc * sizeof *head);
    int32_t *next = malloc((size_t)n * sizeof *next);
    int32_t *cx = malloc((size_t)n * 2 * sizeof *cx);
    double worst = -INFINITY;
    if (!head || !next || !cx) {
        free(head);
        free(next);
        free(cx);
        return NAN;
    }
    for (long c = 0; c < (long)nc * nc; c++) head[c] = -1;
    for (long i = 0; i < n; i++) {
        int32_t a = (int32_t)floor(wrap_pos(x[i], L) / lc), b = (int32_t)floor(wrap_pos(y[i], L) / lc);
        if (a >= nc) a = nc - 1;
        if (b >= nc) b = nc - 1;
        cx[2 * i] = a;
        cx[2 * i + 1] = b;
        next[i] = head[b * nc + a];
        head[b * nc + a] = (int32_t)i;
    }
    double hL = 0.5 * L;
    for (long i = 0; i < n; i++) {
        int span = nc == 1 ? 0 : 1;
        for (int oy = -span; oy <= span; oy++)
            for (int ox = -span; ox <= span; ox++) {
                int32_t c = wrapc(cx[2 * i + 1] + oy, nc) * nc + wrapc(cx[2 * i] + ox, nc);
                for (int32_t j = head[c]; j >= 0; j = next[j]) {
                    if (j <= i) continue;
                    double dx = wrap_d(wrap_pos(x[i], L) - wrap_pos(x[j], L), L, hL);
                    double dy = wrap_d(wrap_pos(y[i], L) - wrap_pos(y[j], L), L, hL);
                    double ov = 1.0 - sqrt(dx * dx + dy * dy);
                    if (ov > worst) worst = ov;
                }
            }
    }
    free(head);
    free(next);
    free(cx);
    return worst;
}
