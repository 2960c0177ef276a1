/* Coarse-grained engine core: event calendar, predictions, collisions, cell crossings,
 * neighbour lists, frame rebasing and the main loop. See cg_internal.h for the scheme. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cg_internal.h"

/* Events per calendar bucket aimed at (the current bucket is scanned linearly for its minimum). */
#define CAL_EVENTS_PER_BUCKET 1.0
/* The bucket width is re-tuned when the measured event rate drifts by more than this factor. */
#define CAL_RETUNE_FACTOR 2.0
/* Rebase after this many events per disk even without drag (keeps u small relative to its resolution). */
#define RB_EVENTS_PER_DISK 64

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
 * in every nslot/2 bucket advances, before any of them can become due. */

static inline void cal_link(vb_cg *w, int32_t *headp, int32_t i, int32_t tag) {
    cg_event *e = &w->e[i];
    e->qprev = -1;
    e->qnext = *headp;
    if (*headp >= 0) w->e[*headp].qprev = i;
    *headp = i;
    e->qslot = tag;
}

static inline void cal_insert(vb_cg *w, int32_t i) {
    cg_event *e = &w->e[i];
    if (!(e->w < INFINITY)) {
        e->qslot = -1;
        return;
    }
    double b = e->w * w->inv_bw;
    if (b < (double)(w->cur + (int64_t)w->nslot)) {
        int64_t k = (int64_t)b;
        if (k < w->cur) k = w->cur;
        cal_link(w, &w->slot[k & w->mask], i, (int32_t)(k & w->mask));
        w->n_cal++;
    } else {
        cal_link(w, &w->ovf, i, -2);
        w->n_ovf++;
    }
}

static inline void cal_remove(vb_cg *w, int32_t i) {
    cg_event *e = &w->e[i];
    if (e->qslot == -1) return;
    if (e->qprev >= 0)
        w->e[e->qprev].qnext = e->qnext;
    else if (e->qslot == -2)
        w->ovf = e->qnext;
    else
        w->slot[e->qslot] = e->qnext;
    if (e->qnext >= 0) w->e[e->qnext].qprev = e->qprev;
    if (e->qslot == -2)
        w->n_ovf--;
    else
        w->n_cal--;
    e->qslot = -1;
}

static void cal_migrate(vb_cg *w) {
    int32_t i = w->ovf;
    double lim = (double)(w->cur + (int64_t)w->nslot);
    while (i >= 0) {
        int32_t nx = w->e[i].qnext;
        if (w->e[i].w * w->inv_bw < lim) {
            cal_remove(w, i);
            cal_insert(w, i);
        }
        i = nx;
    }
    w->next_migrate = w->cur + (int64_t)(w->nslot / 2);
}

/* (Re)build the calendar with bucket width bw around the current frame time. */
static void cal_rebuild(vb_cg *w, double bw) {
    if (!(bw > 0) || !isfinite(bw)) bw = 1.0;
    w->bw = bw;
    w->inv_bw = 1.0 / bw;
    for (uint32_t s = 0; s < w->nslot; s++) w->slot[s] = -1;
    w->ovf = -1;
    w->n_cal = w->n_ovf = 0;
    double c = floor(w->w_now * w->inv_bw);
    w->cur = c > 0 ? (int64_t)c : 0;
    w->next_migrate = w->cur + (int64_t)(w->nslot / 2);
    for (long i = 0; i < w->n; i++) {
        w->e[i].qslot = -1;
        cal_insert(w, (int32_t)i);
    }
    w->tune_pops = 0;
    w->tune_w = w->w_now;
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

/* Disk with the earliest event, or -1 if none is scheduled. */
static inline int32_t cal_peek(vb_cg *w) {
    for (;;) {
        if (w->n_cal == 0) {
            if (w->n_ovf == 0) return -1;
            double mn = INFINITY;
            for (int32_t i = w->ovf; i >= 0; i = w->e[i].qnext)
                if (w->e[i].w < mn) mn = w->e[i].w;
            double c = floor(mn * w->inv_bw);
            if (c > (double)w->cur) w->cur = (int64_t)c;
            cal_migrate(w);
            continue;
        }
        int32_t i = w->slot[w->cur & w->mask];
        if (i < 0) {
            w->cur++;
            if (w->cur >= w->next_migrate) cal_migrate(w);
            continue;
        }
        int32_t best = i;
        double bwv = w->e[i].w;
        for (i = w->e[i].qnext; i >= 0; i = w->e[i].qnext)
            if (w->e[i].w < bwv) {
                bwv = w->e[i].w;
                best = i;
            }
        return best;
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

/* Frame-time lead until i (updated to wn, position xi, yi, velocity vxi, vyi) touches j; best is
 * the lead to beat. Returns best or the smaller lead (setting *bp = j). The root is the smaller
 * one of |dr + dv s|^2 = sigma^2 in the cancellation-free form c / (-b + sqrt(b^2 - a c)); a pair
 * that overlaps by round-off while approaching collides at once (no overlap can grow, no event
 * lies in the past). */
static inline double pair_lead(const vb_cg *w, int32_t j, double wn, double xi, double yi, double vxi,
                               double vyi, double best, int32_t *bp) {
    const cg_disk *dj = &w->d[j];
    double dtj = wn - dj->w;
    double dx = wrap_d(xi - (dj->x + dj->vx * dtj), w->L, w->hL);
    double dy = wrap_d(yi - (dj->y + dj->vy * dtj), w->L, w->hL);
    double dvx = vxi - dj->vx, dvy = vyi - dj->vy;
    double b = dx * dvx + dy * dvy;
    if (b >= 0) return best;
    double c = dx * dx + dy * dy - 1.0;
    double s;
    if (c <= 0) {
        s = 0;
    } else {
        /* s >= c / (-2 b): skip the square root when that already loses */
        if (c >= best * (-2.0 * b)) return best;
        double a = dvx * dvx + dvy * dvy;
        double disc = b * b - a * c;
        if (disc <= 0) return best;
        s = c / (-b + sqrt(disc));
    }
    if (s < best) {
        *bp = j;
        return s;
    }
    return best;
}

/* Lead until disk i leaves its cell (cells mode); *dir receives the direction. */
static inline double cell_lead(const vb_cg *w, const cg_disk *di, int32_t *dir) {
    double sx = INFINITY, sy = INFINITY;
    int dx = 0, dy = 2;
    if (di->vx > 0) {
        double xb = (di->cx + 1 == w->nc) ? w->L : (di->cx + 1) * w->lc;
        sx = (xb - di->x) / di->vx;
    } else if (di->vx < 0) {
        sx = (di->cx * w->lc - di->x) / di->vx;
        dx = 1;
    }
    if (di->vy > 0) {
        double yb = (di->cy + 1 == w->nc) ? w->L : (di->cy + 1) * w->lc;
        sy = (yb - di->y) / di->vy;
    } else if (di->vy < 0) {
        sy = (di->cy * w->lc - di->y) / di->vy;
        dy = 3;
    }
    double s;
    if (sx <= sy) {
        s = sx;
        *dir = dx;
    } else {
        s = sy;
        *dir = dy;
    }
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
    return b <= 0 ? (-b + sq) / a : -c / (b + sq);
}

static inline void schedule(vb_cg *w, int32_t i, double s_move, int32_t move_type, int32_t dir) {
    cg_event *e = &w->e[i];
    double wm = w->w_now + s_move;
    if (e->cw <= wm) {
        e->w = e->cw;
        e->type = EV_COLL;
        e->partner = e->cpartner;
        e->pcount = e->cpcount;
    } else if (wm < w->w_inf) {
        e->w = wm;
        e->type = move_type;
        e->partner = dir;
    } else {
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

/* Scan the disks of cell (cx, cy) (coordinates already wrapped). */
static inline double scan_cell(const vb_cg *w, int32_t c, int32_t i, int32_t skip, double xi, double yi,
                               double vxi, double vyi, double best, int32_t *bp) {
    const double wn = w->w_now;
    for (int32_t j = w->head[c]; j >= 0; j = w->d[j].cnext) {
        if (j == i || j == skip) continue;
        best = pair_lead(w, j, wn, xi, yi, vxi, vyi, best, bp);
    }
    return best;
}

static inline int32_t wrapc(int32_t c, int32_t nc) { return c < 0 ? c + nc : (c >= nc ? c - nc : c); }

/* Full prediction for disk i (updated to now): every neighbour but skip, plus the next
 * crossing / shell exit; schedules the event. */
static void predict_full(vb_cg *w, int32_t i, int32_t skip) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    const double xi = di->x, yi = di->y, vxi = di->vx, vyi = di->vy;
    double best = INFINITY;
    int32_t bp = -1;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        const int32_t *lst = w->nl + (size_t)i * (size_t)w->nl_cap;
        int32_t m = w->nl_n[i];
        for (int32_t k = 0; k < m; k++) {
            int32_t j = lst[k];
            if (j == skip) continue;
            best = pair_lead(w, j, w->w_now, xi, yi, vxi, vyi, best, &bp);
        }
        set_collision(w, i, best, bp);
        schedule(w, i, shell_lead(w, i), EV_SHELL, 0);
        return;
    }
    if (w->nc == 1) {
        best = scan_cell(w, 0, i, skip, xi, yi, vxi, vyi, best, &bp);
    } else {
        const int32_t nc = w->nc;
        for (int32_t oy = -1; oy <= 1; oy++) {
            int32_t row = wrapc(di->cy + oy, nc) * nc;
            for (int32_t ox = -1; ox <= 1; ox++)
                best = scan_cell(w, row + wrapc(di->cx + ox, nc), i, skip, xi, yi, vxi, vyi, best, &bp);
        }
    }
    set_collision(w, i, best, bp);
    int32_t dir;
    double sc = cell_lead(w, di, &dir);
    schedule(w, i, sc, EV_CELL, dir);
}

/* ------------------------------------------------------------------------------------------ */
/* Cells and neighbour lists                                                                   */

static inline void cell_unlink(vb_cg *w, int32_t i) {
    cg_disk *di = &w->d[i];
    if (di->cprev >= 0)
        w->d[di->cprev].cnext = di->cnext;
    else
        w->head[di->cy * w->nc + di->cx] = di->cnext;
    if (di->cnext >= 0) w->d[di->cnext].cprev = di->cprev;
}

static inline void cell_link(vb_cg *w, int32_t i) {
    cg_disk *di = &w->d[i];
    int32_t c = di->cy * w->nc + di->cx;
    di->cprev = -1;
    di->cnext = w->head[c];
    if (di->cnext >= 0) w->d[di->cnext].cprev = i;
    w->head[c] = i;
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

/* Cell crossing of disk i (cells mode): move it, check the three newly adjacent cells. */
static void cross_cell(vb_cg *w, int32_t i, int32_t dir) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    cell_unlink(w, i);
    const int32_t nc = w->nc;
    switch (dir) {
    case 0:
        if (++di->cx == nc) { di->cx = 0; di->x -= w->L; }
        break;
    case 1:
        if (--di->cx < 0) { di->cx = nc - 1; di->x += w->L; }
        break;
    case 2:
        if (++di->cy == nc) { di->cy = 0; di->y -= w->L; }
        break;
    default:
        if (--di->cy < 0) { di->cy = nc - 1; di->y += w->L; }
        break;
    }
    cell_link(w, i);
    if (nc == 1) {
        cal_remove(w, i);
        predict_full(w, i, -1);
        return;
    }
    const double xi = di->x, yi = di->y, vxi = di->vx, vyi = di->vy;
    cg_event *e = &w->e[i];
    double best = e->cw - w->w_now; /* the stored prediction stays a candidate */
    int32_t bp = e->cpartner;
    double best0 = best;
    if (dir <= 1) {
        int32_t col = wrapc(di->cx + (dir == 0 ? 1 : -1), nc);
        for (int32_t oy = -1; oy <= 1; oy++)
            best = scan_cell(w, wrapc(di->cy + oy, nc) * nc + col, i, -1, xi, yi, vxi, vyi, best, &bp);
    } else {
        int32_t row = wrapc(di->cy + (dir == 2 ? 1 : -1), nc) * nc;
        for (int32_t ox = -1; ox <= 1; ox++)
            best = scan_cell(w, row + wrapc(di->cx + ox, nc), i, -1, xi, yi, vxi, vyi, best, &bp);
    }
    if (best < best0) set_collision(w, i, best, bp);
    int32_t ndir;
    double sc = cell_lead(w, di, &ndir);
    schedule(w, i, sc, EV_CELL, ndir);
}

static int nl_grow(vb_cg *w) {
    int cap = w->nl_cap * 2;
    int32_t *nl = malloc((size_t)w->n * (size_t)cap * sizeof *nl);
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

static inline void nl_push(vb_cg *w, int32_t i, int32_t j) {
    if (w->nl_n[i] == w->nl_cap) VB_ASSERT(nl_grow(w) == 0);
    w->nl[(size_t)i * (size_t)w->nl_cap + (size_t)w->nl_n[i]++] = j;
}

static inline void nl_erase(vb_cg *w, int32_t i, int32_t j) {
    int32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
    int32_t m = w->nl_n[i];
    for (int32_t k = 0; k < m; k++)
        if (l[k] == j) {
            l[k] = l[m - 1];
            w->nl_n[i] = m - 1;
            return;
        }
}

/* Append to i's list every disk whose list centre lies within sigma + 2 shell of i's centre;
 * symmetric: also appends i to theirs when both is set. */
static void nl_collect(vb_cg *w, int32_t i, int both) {
    const cg_disk *di = &w->d[i];
    const int32_t nc = w->nc;
    const double cxi = w->lcx[i], cyi = w->lcy[i];
    int32_t cells[9];
    int ncell = 0;
    if (nc == 1) {
        cells[ncell++] = 0;
    } else {
        for (int32_t oy = -1; oy <= 1; oy++)
            for (int32_t ox = -1; ox <= 1; ox++)
                cells[ncell++] = wrapc(di->cy + oy, nc) * nc + wrapc(di->cx + ox, nc);
    }
    for (int k = 0; k < ncell; k++)
        for (int32_t j = w->head[cells[k]]; j >= 0; j = w->d[j].cnext) {
            if (j == i) continue;
            double dx = wrap_d(cxi - w->lcx[j], w->L, w->hL);
            double dy = wrap_d(cyi - w->lcy[j], w->L, w->hL);
            if (dx * dx + dy * dy < w->rlist2) {
                nl_push(w, i, j);
                if (both) nl_push(w, j, i);
            }
        }
}

/* Shell exit of disk i: new centre at its position, new list. */
static void rebuild_list(vb_cg *w, int32_t i) {
    cg_disk *di = &w->d[i];
    disk_update(di, w->w_now);
    int32_t *l = w->nl + (size_t)i * (size_t)w->nl_cap;
    for (int32_t k = 0; k < w->nl_n[i]; k++) nl_erase(w, l[k], i);
    w->nl_n[i] = 0;
    di->x = wrap_pos(di->x, w->L);
    di->y = wrap_pos(di->y, w->L);
    cell_unlink(w, i);
    di->cx = cell_coord(w, di->x);
    di->cy = cell_coord(w, di->y);
    cell_link(w, i);
    w->lcx[i] = di->x;
    w->lcy[i] = di->y;
    nl_collect(w, i, 1);
    predict_full(w, i, -1);
}

/* ------------------------------------------------------------------------------------------ */
/* Collisions                                                                                  */

static inline void acc_temperature(vb_cg *w, double u) {
    /* integral of T dt = S/(2N) (1 - gamma u) du between collisions (dt = du / (1 - gamma u)) */
    w->acc_tdt += w->S / (2.0 * (double)w->n) * (u - w->w_acc) * (1.0 - 0.5 * w->gamma * (u + w->w_acc));
    w->w_acc = u;
}

/* Collide i and j at the current frame time (paper eq. 2-3 with DESIGN.md 4.1). Returns 0 if
 * the pair turned out not to approach (round-off at grazing incidence). */
static int collide(vb_cg *w, int32_t i, int32_t j) {
    cg_disk *di = &w->d[i], *dj = &w->d[j];
    const double wn = w->w_now;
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
    double ti = tcoll - w->t_last[i], tj = tcoll - w->t_last[j];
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
    w->t_last[i] = w->t_last[j] = tcoll;
    w->t_last_coll = tcoll;
    w->vir += Jv * f; /* sigma m J with the real impulse J = Jv f */
    w->ncoll++;
    return 1;
}

/* ------------------------------------------------------------------------------------------ */
/* Main loop                                                                                   */

static void cal_retune(vb_cg *w) {
    double span = w->w_now - w->tune_w;
    if (span > 0) {
        double target = CAL_EVENTS_PER_BUCKET * span / (double)w->tune_pops;
        if (w->bw > CAL_RETUNE_FACTOR * target || w->bw * CAL_RETUNE_FACTOR < target) {
            cal_rebuild(w, target);
            return;
        }
    }
    w->tune_pops = 0;
    w->tune_w = w->w_now;
}

/* Process events with frame time <= w_stop. */
int cg_process_until(vb_cg *w, double w_stop) {
    for (;;) {
        if (w->tune_pops >= 4u * w->nslot) cal_retune(w);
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
            e->qslot = -1;
            break;
        }
    }
}

/* Bring every disk to the current frame time and start a new frame there: positions stay,
 * V becomes the real velocity, local times become 0. */
void cg_sync_all(vb_cg *w) {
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

/* Reorder disks along the cells (cache locality), rebuild cells / lists from the positions,
 * predict every event and rebuild the calendar. Disks must be synchronized (w = w_now). */
void cg_rebuild_all(vb_cg *w) {
    const long n = w->n;
    const int32_t nc = w->nc;
    for (long i = 0; i < n; i++) {
        cg_disk *di = &w->d[i];
        di->x = wrap_pos(di->x, w->L);
        di->y = wrap_pos(di->y, w->L);
        di->cx = cell_coord(w, di->x);
        di->cy = cell_coord(w, di->y);
    }
    /* counting sort by cell: disks that are close in space become close in memory */
    size_t ncell = (size_t)nc * (size_t)nc;
    for (size_t c = 0; c < ncell; c++) w->head[c] = 0;
    for (long i = 0; i < n; i++) w->head[w->d[i].cy * nc + w->d[i].cx]++;
    int32_t acc = 0;
    for (size_t c = 0; c < ncell; c++) {
        int32_t k = w->head[c];
        w->head[c] = acc;
        acc += k;
    }
    for (long i = 0; i < n; i++) w->perm[w->head[w->d[i].cy * nc + w->d[i].cx]++] = (int32_t)i;
    /* apply the permutation through the event array as scratch (events are rebuilt below) */
    cg_disk *tmp = (cg_disk *)aligned_alloc(64, (size_t)n * sizeof(cg_disk));
    double *tl = malloc((size_t)n * sizeof(double));
    if (tmp && tl) {
        for (long k = 0; k < n; k++) {
            tmp[k] = w->d[w->perm[k]];
            tl[k] = w->t_last[w->perm[k]];
        }
        memcpy(w->d, tmp, (size_t)n * sizeof(cg_disk));
        memcpy(w->t_last, tl, (size_t)n * sizeof(double));
    }
    free(tmp);
    free(tl);
    for (size_t c = 0; c < ncell; c++) w->head[c] = -1;
    for (long i = 0; i < n; i++) {
        cg_disk *di = &w->d[i];
        di->cnext = di->cprev = -1;
    }
    for (long i = n - 1; i >= 0; i--) cell_link(w, (int32_t)i);
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        for (long i = 0; i < n; i++) {
            w->lcx[i] = w->d[i].x;
            w->lcy[i] = w->d[i].y;
            w->nl_n[i] = 0;
        }
        for (long i = 0; i < n; i++) nl_collect(w, (int32_t)i, 0);
    }
    for (long i = 0; i < n; i++) {
        w->e[i].qslot = -1;
        w->e[i].cw = INFINITY;
        predict_full(w, (int32_t)i, -1);
    }
    cal_rebuild(w, cal_width_estimate(w));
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
