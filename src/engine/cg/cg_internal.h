/* Internal state of the coarse-grained event-driven engine, shared by its source files.
 *
 * Time frames. All disks share the drag rate gamma, so between collisions every disk moves on a
 * straight line in the frame time u = (1 - exp(-gamma (t - t_ref)))/gamma with the constant
 * "reduced velocity" V = dr/du = v(t) exp(gamma (t - t_ref)) (DESIGN.md 4.2). The engine is thus
 * an ordinary hard-disk event-driven code in u, whose horizon is u_inf = 1/gamma (t -> infinity).
 * The frame origin t_ref is moved forward ("rebase") every 1/gamma, so that V grows at most by
 * e and u keeps full relative precision; for gamma = 0, u = t - t_ref. A rebase is an affine map
 * of the frame (no re-prediction) unless enough events happened since the last full rebuild,
 * which also re-sorts the disks in space.
 *
 * Event scheme (Smallenburg, EPJE 45, 22 (2022)): each disk has exactly one scheduled event
 * (the earliest of its predicted collision and its cell crossing / neighbour-shell exit); a
 * predicted collision stores the partner's collision counter and is discarded when popped if the
 * partner collided since. The calendar is a bucket queue with O(1) insertion and lazy removal.
 * Disk positions are updated lazily: (x, y) is the position at the disk's own frame time w.
 *
 * Speed (see cg.c): the hot disk data is one 64-byte line per disk, disks are kept in Z-order of
 * their cells, cells are fixed-capacity arrays gathered without data-dependent branches, and
 * pair roots are computed two at a time without branches (a mispredicted branch costs more than
 * a square root); the calendar never touches other disks' nodes. */
#ifndef VB_CG_INTERNAL_H
#define VB_CG_INTERNAL_H

#include <gsl/gsl_rng.h>
#include <stdint.h>
#include "vibro/cg.h"

enum { EV_NONE = 0, EV_COLL = 1, EV_CELL = 2, EV_SHELL = 3 };

/* Hot per-disk data: one 64-byte cache line, read for every pair prediction. */
typedef struct cg_disk {
    _Alignas(64) double x;    /* position at the local frame time w, sigma */
    double y;
    double vx, vy;            /* reduced velocity dr/du, sigma/tau-hat */
    double w;                 /* local frame time of (x, y) */
    double t_last;            /* real time of the last collision (-INFINITY: never) */
    int16_t cslot;            /* slot in its cell's array (cells: current cell; nlist: cell of the list centre) */
    uint16_t ep;              /* frame (mod 2^16) its w, vx, vy are expressed in (see cg_disk_catch_up) */
    uint32_t ncoll;           /* collision counter: invalidates partners' predictions */
    int16_t cx, cy;           /* cell coordinates (nc < 2^15: see vb_cg_create) */
    int32_t id;               /* external index (disks are reordered spatially at rebuilds) */
} cg_disk;
_Static_assert(sizeof(cg_disk) == 64, "hot disk data is one cache line");

/* Calendar node: event time, disk and bucket link (see cg.c). */
typedef struct cg_qnode {
    double t;
    int32_t disk, next;
} cg_qnode;

/* Per-disk event data. */
typedef struct cg_event {
    double w;         /* scheduled event, frame time; INFINITY = none */
    double cw;        /* earliest predicted collision, kept across cell crossings; INFINITY = none */
    int32_t type;     /* EV_* of the scheduled event */
    int32_t partner;  /* EV_COLL: partner; EV_CELL: crossing direction 0:+x 1:-x 2:+y 3:-y */
    uint32_t pcount;  /* partner's ncoll at prediction (EV_COLL) */
    int32_t cpartner; /* partner of cw */
    uint32_t cpcount; /* its ncoll at prediction */
    int32_t qslot;    /* calendar slot, -1 not queued, -2 overflow list */
    int32_t qnode;    /* live calendar node, -1 none */
    int32_t apos;     /* position in the list of disks that had an event since the last rebase, -1 none */
} cg_event;
_Static_assert(sizeof(cg_event) == 48, "event record");

/* Tests: the collisions in the order processed (external indices, real time). */
typedef struct cg_coll_log {
    long n, cap;
    int32_t *i, *j;
    double *t;
} cg_coll_log;

struct vb_cg {
    vb_cg_params p;
    long n;
    double L, hL;           /* box side and half side, sigma */
    cg_disk *d;
    cg_event *e;

    /* model */
    double alpha, delta, gamma, tau_s, tc;
    int always_active;      /* tau_s = INFINITY */

    /* time frame */
    double t_ref;           /* real time of the frame origin */
    double t_now;           /* current real time (exact value requested by run_until) */
    double w_now;           /* current frame time */
    double w_inf;           /* frame horizon 1/gamma (INFINITY for gamma = 0) */
    double w_rb;            /* frame time of the next rebase (INFINITY for gamma = 0) */
    double wd_t;            /* watchdog: time at the previous event-count rebase, tau-hat */
    int wd_stalls;          /* watchdog: consecutive rebase windows in which time did not advance */
    uint64_t rb_events;     /* rebase also after this many events (precision of u for gamma = 0) */
    uint64_t ev_since_rb;
    /* lazy rebase: an affine rebase maps only the disks that had an event scheduled since the
     * previous one (list aset); the others keep their data in an older frame (disk field ep)
     * and are mapped when next read, by the same operations in the same order, from the ring
     * emap of the last CG_EMAP frame maps (u0, f). Every CG_EMAP / 2 frames all are mapped. */
    uint32_t epoch;         /* frames since creation */
    long n_stale;           /* disks with ep != epoch (mod 2^16) */
    double *emap;           /* CG_EMAP x (u0, f): the map from frame k to k + 1 at 2 (k mod CG_EMAP) */
    int32_t *aset;          /* the disks with apos >= 0 */
    long n_aset;

    /* neighbour structure */
    int mode;               /* VB_CG_NEIGHBOUR_CELLS or _NLIST */
    int nc;                 /* cells per side (1 = a single cell, every pair checked) */
    double lc, inv_lc;      /* cell side */
    int32_t ccap;           /* disks a cell can hold (multiple of 4; grows when needed) */
    int32_t *cn;            /* nc * nc cell counts */
    int32_t *ce;            /* nc * nc * ccap cell contents */
    int32_t *crank;         /* nc * nc: rank of each cell along the Z-order curve */
    double *cb;             /* nc + 1 cell walls: cb[c] = c lc, cb[nc] = L */
    int32_t *gj;            /* 10 ccap: disks gathered from cells */
    uint8_t *gq;            /* 10 ccap: the cell number of each gathered disk */
    double shell;           /* nlist: shell radius, sigma */
    double rlist2;          /* nlist: (sigma + 2 shell)^2 */
    int nl_cap;             /* nlist: capacity of each list */
    uint32_t *nl;           /* nlist: n * nl_cap entries (index | image code, see cg.c) */
    double img[4];          /* image shifts by code: 0, +L, -L, 0 */
    int32_t *nl_n;          /* nlist: list lengths */
    double *lcx, *lcy;      /* nlist: list centres */

    /* calendar */
    cg_qnode *q;            /* node pool (q_cap nodes) */
    int32_t q_cap, q_free;  /* pool size, free-list head */
    int32_t *qhead;         /* nslot bucket heads (-1 empty) */
    int32_t q_ovfh;         /* overflow list head */
    uint64_t *qbits;        /* nslot bits: slot non-empty */
    uint32_t nslot, mask;
    int64_t cur, next_migrate;
    double bw, inv_bw;      /* bucket width in frame time */
    long n_cal, n_ovf;
    uint64_t tune_pops;     /* pops since the start of the rate measurement */
    double tune_w;          /* frame time of the start of the rate measurement */
    uint64_t cal_work;      /* calendar work since the last rebuild: pops, nodes scanned, words skipped */
    uint64_t cal_check;     /* cal_work at the next width check */
    int cal_pinned;         /* tests: the width stays as set by cg_calendar_pin_width */
    int eager_rebase;       /* tests: every disk is mapped at every rebase (no lazy frames) */
    cg_coll_log *clog;      /* tests: every collision is appended here when set (not saved) */

    /* counters and observables */
    uint64_t ncoll, nev;    /* since t = 0 */
    uint64_t coll_stop;     /* stop after this many collisions (melting) */
    double S;               /* sum of |V|^2 */
    double t_last_coll;     /* real time of the last collision */
    double win_t0;          /* averaging window start, real time */
    double acc_tdt;         /* integral of 2N T dt (= S f^2 dt) over the window up to frame time w_acc */
    double w_acc;
    double vir;             /* sum of sigma m J over the window's collisions */
    uint64_t win_coll0;

    int absorbing;          /* no collision can happen any more */
    int32_t *perm;          /* scratch for spatial reordering */
    size_t bytes;
    gsl_rng *rng;
};

#define CG_EMAP 1024

/* Bring disk d's frame-dependent data (w, V) to the current frame: the affine maps it missed. */
static inline void cg_disk_catch_up(vb_cg *w, cg_disk *d) {
    while (d->ep != (uint16_t)w->epoch) {
        const double *m = w->emap + 2u * (d->ep & (CG_EMAP - 1u));
        d->w = (d->w - m[0]) / m[1];
        d->vx *= m[1];
        d->vy *= m[1];
        d->ep++;
        if (d->ep == (uint16_t)w->epoch) w->n_stale--;
    }
}

/* A copy of disk d in the current frame (for readers that must not change the state). */
static inline cg_disk cg_disk_view(const vb_cg *w, const cg_disk *d) {
    cg_disk c = *d;
    while (c.ep != (uint16_t)w->epoch) {
        const double *m = w->emap + 2u * (c.ep & (CG_EMAP - 1u));
        c.w = (c.w - m[0]) / m[1];
        c.vx *= m[1];
        c.vy *= m[1];
        c.ep++;
    }
    return c;
}

/* cg.c */
void cg_rebuild_all(vb_cg *w);
void cg_cell_order(vb_cg *w);
int cg_process_until(vb_cg *w, double w_stop);
void cg_sync_all(vb_cg *w);
void cg_rebase_affine(vb_cg *w);
void cg_set_gamma(vb_cg *w, double gamma);
/* Tests: rebuild the calendar with bucket width bw (frame time) and keep that width (no
 * re-tuning, the same width after rebases). Any width gives the same pops in the same order. */
void cg_calendar_pin_width(vb_cg *w, double bw);
double cg_t_of_w(const vb_cg *w, double u);
double cg_w_of_t(const vb_cg *w, double t);
/* Largest overlap among the positions (x[i], y[i]) in a periodic box of side L. */
double cg_max_overlap_pos(const double *x, const double *y, long n, double L);

/* cg_init.c */
int cg_init_state(vb_cg *w, vb_err *err);

#define CG_P_REACHED 0
#define CG_P_EMPTY 1
#define CG_P_REBASE 2
#define CG_P_CANCEL 3
#define CG_P_COLLSTOP 4

#endif
