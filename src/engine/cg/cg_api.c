/* Coarse-grained engine: parameters, validation, creation, the run loop with frame rebasing and
 * the absorbing-state fast-forward, state access and frames, and the model's closed forms. */
#include <float.h>
#include <stddef.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cg_internal.h"

/* Neighbour-list shell radius (sigma): disks rebuild their list after moving this far from its
 * centre. A thin shell means short lists but frequent rebuilds; the best trade-off grows with
 * the mean free path l: shell = NLIST_SHELL_MIN + l, capped at NLIST_SHELL_MAX (list memory
 * grows as the shell squared). Measured at N = 20000: 0.35 is best at phi = 0.7 (l = 0.05),
 * about 0.5 at phi = 0.5 (l = 0.18). */
#define NLIST_SHELL_MIN 0.3
#define NLIST_SHELL_MAX 0.5
/* Cell side relative to sigma in cells mode (>= 1; a hair above so that round-off in positions
 * can never hide a partner two cells away). */
#define CELL_MIN_SIDE (1.0 + 1e-9)
/* Cells mode: cell side as a fraction of the mean free path when that exceeds sigma. */
#define CELL_MFP_FRACTION 0.6
/* Cells of a side below this hold at most 4 disks (sqrt(2) sigma, with room for round-off). */
#define CELL_CAP4_SIDE 1.414
/* Most cells per side (cell coordinates are int16_t). */
#define CELL_NC_MAX 32767
/* Tolerated overlap of user-supplied positions (vb_cg_set_state), sigma. */
#define SET_STATE_OVERLAP_TOL 1e-12
/* Watchdog on events per unit time. A rebase window holds a fixed number of events (about 64 per
 * disk); inelastic collapse (Delta_ij = 0, alpha < 1, no TC model) packs infinitely many
 * collisions before a finite time, so the windows shrink geometrically until time stops
 * advancing at round-off. WD_STALL_WINDOWS consecutive windows advancing the clock by less than
 * WD_STALL_REL (1 + |t|) stop the run with an error instead of looping forever. */
#define WD_STALL_REL 1e-10
#define WD_STALL_WINDOWS 3

vb_cg_params vb_cg_params_default(void) {
    vb_cg_params p;
    memset(&p, 0, sizeof p);
    p.N = 2000;
    p.phi = 0.3;
    p.alpha = 0.95;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.tau_s = INFINITY;
    p.T0 = 0.01;
    p.seed = 1;
    p.last_coll = 0;
    p.tc = 0;
    p.neighbour = VB_CG_NEIGHBOUR_AUTO;
    p.melt = 20;
    p.fast_forward = 1;
    return p;
}

static int bad_range(vb_err *err, const char *field, double v, const char *range, const char *unit) {
    return vb_err_set(err, VB_ERR_INPUT, "cg.%s = %g: must be in %s (%s)", field, v, range, unit);
}

int vb_cg_params_validate(const vb_cg_params *p, vb_err *err) {
    if (!p) return vb_err_set(err, VB_ERR_INPUT, "cg: no parameters given");
    if (p->N < 2 || p->N > VB_CG_N_MAX)
        return vb_err_set(err, VB_ERR_INPUT, "cg.N = %ld: must be in [2, %ld] (disks)", p->N, VB_CG_N_MAX);
    if (!(p->phi >= VB_CG_PHI_MIN && p->phi <= VB_CG_PHI_MAX))
        return bad_range(err, "phi", p->phi, "[0.001, 0.8]", "dimensionless");
    if (!(p->alpha >= 0 && p->alpha <= 1)) return bad_range(err, "alpha", p->alpha, "[0, 1]", "dimensionless");
    if (!(p->delta >= 0 && p->delta <= 1e6)) return bad_range(err, "delta", p->delta, "[0, 1e6]", "sigma/tau-hat");
    if (!(p->gamma >= 0 && p->gamma <= 1e6)) return bad_range(err, "gamma", p->gamma, "[0, 1e6]", "1/tau-hat");
    if (!(p->tau_s >= 0)) return bad_range(err, "tau_s", p->tau_s, "[0, inf]", "tau-hat");
    if (!(p->T0 > 0 && p->T0 <= 1e12)) return bad_range(err, "T0", p->T0, "(0, 1e12]", "m sigma^2/tau-hat^2");
    if (!(p->last_coll >= 0)) return bad_range(err, "last_coll", p->last_coll, "[0, inf]", "tau-hat");
    if (!(p->tc >= 0 && p->tc <= 1e12)) return bad_range(err, "tc", p->tc, "[0, 1e12]", "tau-hat");
    if (!(p->melt >= 0 && p->melt <= 1e4)) return bad_range(err, "melt", p->melt, "[0, 1e4]", "collisions per disk");
    if (p->neighbour != VB_CG_NEIGHBOUR_AUTO && p->neighbour != VB_CG_NEIGHBOUR_CELLS &&
        p->neighbour != VB_CG_NEIGHBOUR_NLIST)
        return vb_err_set(err, VB_ERR_INPUT, "cg.neighbour = %d: must be auto (0), cells (1) or nlist (2)",
                          (int)p->neighbour);
    if (p->fast_forward != 0 && p->fast_forward != 1)
        return vb_err_set(err, VB_ERR_INPUT, "cg.fast_forward = %d: must be 0 or 1", p->fast_forward);
    double L = sqrt(M_PI * (double)p->N / (4.0 * p->phi));
    if (L < 3.0 * CELL_MIN_SIDE)
        return vb_err_set(err, VB_ERR_INPUT,
                          "cg.N = %ld with cg.phi = %g: box side L = sqrt(pi N / (4 phi)) = %.4g sigma; must be at "
                          "least 3 sigma (three cells of one diameter for the periodic collision search: more disks "
                          "or lower phi)",
                          p->N, p->phi, L);
    /* the initial lattice (cg_init.c) must fit: small N have a lower densest phi */
    double phi_max = vb_cg_phi_max(p->N);
    if (p->phi > phi_max)
        return vb_err_set(err, VB_ERR_INPUT,
                          "cg.phi = %.15g with cg.N = %ld: must be at most %.6f for this N (the densest initial "
                          "lattice of N sites in the square periodic box, every pair more than sigma apart; more "
                          "disks reach 0.8)",
                          p->phi, p->N, floor(phi_max * 1e6) / 1e6);
    return VB_OK;
}

static void *track(vb_cg *w, size_t bytes, int aligned) {
    void *q = aligned ? aligned_alloc(64, (bytes + 63) / 64 * 64) : malloc(bytes ? bytes : 1);
    if (q) w->bytes += bytes;
    return q;
}

vb_cg *vb_cg_create(const vb_cg_params *p, vb_err *err) {
    if (vb_cg_params_validate(p, err) != VB_OK) return NULL;
    vb_cg *w = calloc(1, sizeof *w);
    if (!w) {
        vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
        return NULL;
    }
    w->bytes = sizeof *w;
    w->p = *p;
    const long n = p->N;
    w->n = n;
    w->L = sqrt(M_PI * (double)n / (4.0 * p->phi));
    w->hL = 0.5 * w->L;
    w->img[0] = 0;
    w->img[1] = w->L;
    w->img[2] = -w->L;
    w->img[3] = 0;
    w->alpha = p->alpha;
    w->delta = p->delta;
    w->tau_s = p->tau_s;
    w->tc = p->tc;
    w->always_active = isinf(p->tau_s);
    cg_set_gamma(w, p->gamma);
    w->coll_stop = UINT64_MAX;
    w->mode = p->neighbour;
    if (w->mode == VB_CG_NEIGHBOUR_AUTO)
        w->mode = p->phi > VB_CG_NLIST_PHI ? VB_CG_NEIGHBOUR_NLIST : VB_CG_NEIGHBOUR_CELLS;
    /* cells mode: crossings per collision grow as 2.5 l / side (l the mean free path), the pairs
     * checked per crossing as side^2; side = 0.6 l balances them at low density (measured at
     * phi = 0.05, N = 20000: 0.45 l and 0.8 l are both about 5 % slower) */
    double l_mfp = M_PI / (8.0 * M_SQRT2 * p->phi * vb_cg_henderson_chi(p->phi));
    double side = fmax(CELL_MIN_SIDE, CELL_MFP_FRACTION * l_mfp);
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        w->shell = fmin(NLIST_SHELL_MAX, NLIST_SHELL_MIN + l_mfp);
        w->rlist2 = (1.0 + 2.0 * w->shell) * (1.0 + 2.0 * w->shell);
        side = (1.0 + 2.0 * w->shell) * CELL_MIN_SIDE;
    }
    w->nc = (int)floor(w->L / side);
    if (w->nc < 3) {
        /* Fewer than 3 cells of the preferred side: use 3 cells of at least one diameter, with
         * cell crossings (a 3 x 3 block then holds every image a disk can reach before its next
         * crossing). A single cell would see only each partner's nearest image and miss
         * collisions with the others in small boxes; validation guarantees L >= 3 sigma. */
        w->mode = VB_CG_NEIGHBOUR_CELLS;
        w->nc = 3;
    }
    /* cell coordinates are 16-bit in the disk record; fewer, larger cells are always valid */
    if (w->nc > CELL_NC_MAX) w->nc = CELL_NC_MAX;
    w->lc = w->L / w->nc;
    w->inv_lc = 1.0 / w->lc;
    uint32_t ns = 64;
    while (ns < 2u * (uint32_t)n) ns <<= 1;
    w->nslot = ns;
    w->mask = ns - 1;
    w->bw = 1.0;
    w->inv_bw = 1.0;
    w->d = track(w, (size_t)n * sizeof(cg_disk), 1);
    w->e = track(w, (size_t)n * sizeof(cg_event), 0);
    const size_t ncell = (size_t)w->nc * (size_t)w->nc;
    /* cell capacity: a square of side below sqrt(2) sigma holds at most 4 disk centres at
     * mutual distance >= sigma (5 points need a side of sqrt(2)); larger cells get the mean
     * occupancy plus a Poisson margin, and denser spots grow the arrays (cell_grow) */
    double occ = (double)n / (double)ncell;
    if (w->lc < CELL_CAP4_SIDE)
        w->ccap = 4;
    else
        w->ccap = ((int32_t)ceil(occ + 6.0 * sqrt(occ) + 2.0) + 3) / 4 * 4;
    w->cn = track(w, ncell * sizeof(int32_t), 0);
    w->ce = track(w, ncell * (size_t)w->ccap * sizeof(int32_t), 0);
    w->crank = track(w, ncell * sizeof(int32_t), 0);
    w->cb = track(w, ((size_t)w->nc + 1) * sizeof(double), 0);
    w->gj = track(w, (size_t)(10 * w->ccap) * sizeof(int32_t), 0);
    w->gq = track(w, (size_t)(10 * w->ccap), 0);
    /* node pool: one live node per disk plus stale ones awaiting their bucket; grows if needed */
    w->q_cap = (int32_t)(2 * n + 64);
    w->q = track(w, (size_t)w->q_cap * sizeof(cg_qnode), 0);
    w->qhead = track(w, (size_t)ns * sizeof(int32_t), 0);
    w->qbits = track(w, (ns / 64) * sizeof(uint64_t), 0);
    w->perm = track(w, (size_t)n * sizeof(int32_t), 0);
    w->aset = track(w, (size_t)n * sizeof(int32_t), 0);
    w->emap = track(w, 2 * CG_EMAP * sizeof(double), 0);
    int ok = w->d && w->e && w->cn && w->ce && w->crank && w->cb && w->gj && w->gq && w->q && w->qhead && w->qbits && w->perm &&
             w->aset && w->emap;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        /* disks whose centres lie within sigma + 3 shell of a disk: at most the hexagonal packing
         * count of that disc plus a margin; lists grow if ever needed */
        double R = 1.0 + 3.0 * w->shell + 0.5;
        w->nl_cap = (int)ceil(M_PI * R * R / (sqrt(3.0) / 2.0)) + 2;
        w->nl = track(w, (size_t)n * (size_t)w->nl_cap * sizeof(uint32_t), 0);
        w->nl_n = track(w, (size_t)n * sizeof(int32_t), 0);
        w->lcx = track(w, (size_t)n * sizeof(double), 0);
        w->lcy = track(w, (size_t)n * sizeof(double), 0);
        ok = ok && w->nl && w->nl_n && w->lcx && w->lcy;
    }
    w->rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!ok || !w->rng) {
        vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory for N = %ld disks", n);
        vb_cg_destroy(w);
        return NULL;
    }
    memset(w->e, 0, (size_t)n * sizeof(cg_event));
    memset(w->d, 0, (size_t)n * sizeof(cg_disk));
    memset(w->emap, 0, 2 * CG_EMAP * sizeof(double));
    for (long i = 0; i < n; i++) w->e[i].apos = -1;
    memset(w->cn, 0, ncell * sizeof(int32_t));
    memset(w->ce, 0, ncell * (size_t)w->ccap * sizeof(int32_t));
    memset(w->qbits, 0, (ns / 64) * sizeof(uint64_t));
    for (int32_t c = 0; c < w->nc; c++) w->cb[c] = c * w->lc;
    w->cb[w->nc] = w->L;
    cg_cell_order(w);
    gsl_rng_set(w->rng, p->seed);
    if (cg_init_state(w, err) != VB_OK) {
        vb_cg_destroy(w);
        return NULL;
    }
    vb_cg_reset_averages(w);
    return w;
}

void vb_cg_destroy(vb_cg *w) {
    if (!w) return;
    free(w->d);
    free(w->aset);
    free(w->emap);
    free(w->e);
    free(w->cn);
    free(w->ce);
    free(w->crank);
    free(w->cb);
    free(w->gj);
    free(w->gq);
    free(w->q);
    free(w->qhead);
    free(w->qbits);
    free(w->perm);
    free(w->nl);
    free(w->nl_n);
    free(w->lcx);
    free(w->lcy);
    if (w->rng) gsl_rng_free(w->rng);
    free(w);
}

/* Rebase: new frame at the current frame time. A full rebuild (disks re-sorted in space for
 * cache locality, everything re-predicted) once enough events happened since the last one,
 * otherwise the cheap affine map of the frame. */
static void rebase(vb_cg *w) {
    if (w->ev_since_rb < w->rb_events / 2) {
        cg_rebase_affine(w);
        return;
    }
    cg_sync_all(w);
    cg_rebuild_all(w);
}

/* Jump through an absorbing state to real time t: no event can happen, disks coast (the
 * integral of T dt since the last event is added when it is read, see window_tdt). */
static void coast_to(vb_cg *w, double t) {
    w->w_now = cg_w_of_t(w, t);
    w->t_now = t;
}

int vb_cg_run_until(vb_cg *w, double t, vb_err *err) {
    if (!(t >= w->t_now) || !isfinite(t))
        return vb_err_set(err, VB_ERR_INPUT, "cg: run_until(%.17g): must be finite and not before the current time %.17g (tau-hat)",
                          t, w->t_now);
    for (;;) {
        if (w->absorbing && w->p.fast_forward) {
            coast_to(w, t);
            return VB_OK;
        }
        double w_end = cg_w_of_t(w, t);
        double w_stop = w_end < w->w_rb ? w_end : w->w_rb;
        int st = cg_process_until(w, w_stop);
        if (st == CG_P_CANCEL) {
            w->t_now = cg_t_of_w(w, w->w_now);
            return vb_err_set(err, VB_ERR_CANCEL, "cg: interrupted at t = %.6g (tau-hat)", w->t_now);
        }
        if (st == CG_P_REBASE) {
            double tn = cg_t_of_w(w, w->w_now);
            if (tn - w->wd_t <= WD_STALL_REL * (1.0 + fabs(tn))) {
                if (++w->wd_stalls >= WD_STALL_WINDOWS) {
                    w->t_now = tn;
                    return vb_err_set(err, VB_ERR_RUNTIME,
                                      "cg: inelastic collapse at t = %.9g (tau-hat): after %llu events, %d consecutive windows of "
                                      "~64 events per disk each moved the clock by less than %.1g tau-hat; purely dissipative collisions (cg.delta = 0 or tau_s "
                                      "reached, alpha = %g < 1) need the TC model: set cg.tc > 0 (e.g. 1e-4 tau-hat)",
                                      tn, (unsigned long long)w->nev, WD_STALL_WINDOWS, WD_STALL_REL * (1.0 + fabs(tn)), w->p.alpha);
                }
            } else {
                w->wd_stalls = 0;
            }
            w->wd_t = tn;
            rebase(w);
            continue;
        }
        if (st == CG_P_EMPTY && (w->gamma > 0 || w->S == 0)) {
            if (!w->absorbing) {
                w->absorbing = 1;
                vb_log(VB_LOG_DEBUG, "cg: absorbing state: no collision can happen after t = %.6g", w->t_last_coll);
            }
            if (w->p.fast_forward) continue;
        }
        if (!isfinite(w->S))
            return vb_err_set(err, VB_ERR_RUNTIME, "cg: non-finite kinetic energy at t = %.6g (tau-hat)",
                              cg_t_of_w(w, w->w_now));
        if (w_stop == w_end) {
            /* the requested time: disks stay lazily where they are, the clock moves (the
             * temperature integral is added to at events only, so that how a run is cut into
             * run_until calls changes no bit of it: see window_tdt) */
            w->w_now = w_end;
            w->t_now = t;
            return VB_OK;
        }
        w->w_now = w->w_rb;
        rebase(w);
    }
}

int vb_cg_set_state(vb_cg *w, const double *x, const double *y, const double *vx, const double *vy,
                    const double *since, vb_err *err) {
    const long n = w->n;
    for (long k = 0; k < n; k++)
        if (!isfinite(x[k]) || !isfinite(y[k]) || !isfinite(vx[k]) || !isfinite(vy[k]) ||
            (since && isnan(since[k])))
            return vb_err_set(err, VB_ERR_INPUT, "cg: disk %ld: non-finite position or velocity", k);
    double ov = cg_max_overlap_pos(x, y, n, w->L);
    if (isnan(ov)) return vb_err_set(err, VB_ERR_RUNTIME, "cg: out of memory");
    if (ov > SET_STATE_OVERLAP_TOL)
        return vb_err_set(err, VB_ERR_INPUT, "cg: disks overlap by %.3g sigma; positions must be at least sigma apart", ov);
    cg_sync_all(w);
    w->t_now = w->t_ref;
    for (long i = 0; i < n; i++) {
        cg_disk *di = &w->d[i];
        long k = di->id;
        di->x = x[k];
        di->y = y[k];
        di->vx = vx[k];
        di->vy = vy[k];
        if (since) di->t_last = w->t_now - since[k];
    }
    w->S = 0;
    for (long i = 0; i < n; i++) w->S += w->d[i].vx * w->d[i].vx + w->d[i].vy * w->d[i].vy;
    w->absorbing = 0;
    cg_rebuild_all(w);
    return VB_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Accessors                                                                                   */

double vb_cg_time(const vb_cg *w) { return w->t_now; }
long vb_cg_n(const vb_cg *w) { return w->n; }
double vb_cg_box(const vb_cg *w) { return w->L; }
uint64_t vb_cg_collisions(const vb_cg *w) { return w->ncoll; }
uint64_t vb_cg_events(const vb_cg *w) { return w->nev; }
vb_cg_neighbour vb_cg_neighbour_used(const vb_cg *w) { return (vb_cg_neighbour)w->mode; }

/* Factor from reduced to real velocities at the current time. */
static double vfac(const vb_cg *w) { return w->gamma > 0 ? exp(-w->gamma * (w->t_now - w->t_ref)) : 1.0; }

double vb_cg_temperature(const vb_cg *w) {
    double f = vfac(w);
    return f * f * w->S / (2.0 * (double)w->n);
}

double vb_cg_sync_fraction(const vb_cg *w) {
    if (isinf(w->tau_s)) return 0.0;
    long k = 0;
    for (long i = 0; i < w->n; i++)
        if (w->t_now - w->d[i].t_last > w->tau_s) k++;
    return (double)k / (double)w->n;
}

int vb_cg_absorbing(const vb_cg *w, double *t_abs) {
    if (t_abs) *t_abs = w->absorbing ? (w->t_last_coll > 0 ? w->t_last_coll : 0.0) : NAN;
    return w->absorbing;
}

void vb_cg_reset_averages(vb_cg *w) {
    w->win_t0 = w->t_now;
    w->acc_tdt = 0;
    w->w_acc = w->w_now;
    w->vir = 0;
    w->win_coll0 = w->ncoll;
}

double vb_cg_window(const vb_cg *w) { return w->t_now - w->win_t0; }

/* Integral of S f^2 dt over the window: the part summed at events (and frame changes) up to
 * frame time w_acc, plus the stretch from there to now, S (1 - gamma u) du integrated exactly. */
static double window_tdt(const vb_cg *w) {
    double u = w->w_now, a = w->w_acc;
    return w->acc_tdt + (u > a ? w->S * (u - a) * (1.0 - 0.5 * w->gamma * (u + a)) : 0.0);
}

double vb_cg_mean_temperature(const vb_cg *w) {
    double span = w->t_now - w->win_t0;
    if (!(span > 0)) return vb_cg_temperature(w);
    return window_tdt(w) / (2.0 * (double)w->n) / span;
}

double vb_cg_pressure(const vb_cg *w) {
    double span = w->t_now - w->win_t0;
    if (!(span > 0)) return NAN;
    return ((double)w->n * vb_cg_mean_temperature(w) + 0.5 * w->vir / span) / (w->L * w->L);
}

double vb_cg_collision_rate(const vb_cg *w) {
    double span = w->t_now - w->win_t0;
    if (!(span > 0)) return NAN;
    return 2.0 * (double)(w->ncoll - w->win_coll0) / ((double)w->n * span);
}

static inline double wrapx(double x, double L) {
    if (x >= L || x < 0) {
        x -= L * floor(x / L);
        if (x >= L) x = 0;
    }
    return x;
}

int vb_cg_fill_frame(const vb_cg *w, vb_frame *f) {
    if (!f || f->cap < (size_t)w->n || !f->x)
        return VB_ERR_INPUT;
    const double f_v = vfac(w);
    for (long i = 0; i < w->n; i++) {
        const cg_disk dv = cg_disk_view(w, &w->d[i]), *di = &dv;
        long k = di->id;
        double dt = w->w_now - di->w;
        f->x[k] = wrapx(di->x + di->vx * dt, w->L);
        f->y[k] = wrapx(di->y + di->vy * dt, w->L);
        f->z[k] = 0;
        f->vx[k] = di->vx * f_v;
        f->vy[k] = di->vy * f_v;
        f->vz[k] = 0;
        f->phase[k] = 0;
        f->since[k] = w->t_now - di->t_last;
    }
    f->kind = VB_FRAME_CG;
    f->n = (size_t)w->n;
    f->t = w->t_now;
    f->lx = f->ly = w->L;
    f->h = 0;
    f->z_floor = 0;
    f->sigma = 1.0;
    f->phi = w->p.phi;
    f->T = vb_cg_temperature(w);
    f->tau_s = w->tau_s;
    f->has_phase = 0;
    f->has_since = 1;
    return VB_OK;
}

double vb_cg_max_overlap(const vb_cg *w) {
    const long n = w->n;
    double *x = malloc((size_t)n * sizeof *x), *y = malloc((size_t)n * sizeof *y);
    double r = NAN;
    if (x && y) {
        for (long i = 0; i < n; i++) {
            const cg_disk dv = cg_disk_view(w, &w->d[i]), *di = &dv;
            double dt = w->w_now - di->w;
            x[i] = di->x + di->vx * dt;
            y[i] = di->y + di->vy * dt;
        }
        r = cg_max_overlap_pos(x, y, n, w->L);
    }
    free(x);
    free(y);
    return r;
}

uint64_t vb_cg_state_hash(const vb_cg *w) {
    uint64_t h = VB_HASH_INIT;
    const double f_v = vfac(w);
    for (long i = 0; i < w->n; i++) {
        const cg_disk dv = cg_disk_view(w, &w->d[i]), *di = &dv;
        double dt = w->w_now - di->w;
        double s[6] = {(double)di->id, wrapx(di->x + di->vx * dt, w->L), wrapx(di->y + di->vy * dt, w->L),
                       di->vx * f_v, di->vy * f_v, di->t_last};
        h = vb_hash_bytes(h, s, sizeof s);
    }
    h = vb_hash_bytes(h, &w->t_now, sizeof w->t_now);
    h = vb_hash_bytes(h, &w->ncoll, sizeof w->ncoll);
    return h;
}

size_t vb_cg_memory_bytes(const vb_cg *w) { return w->bytes; }

/* ------------------------------------------------------------------------------------------ */
/* Closed forms                                                                                */

double vb_cg_henderson_chi(double phi) { return (1.0 - 7.0 * phi / 16.0) / ((1.0 - phi) * (1.0 - phi)); }

double vb_cg_henderson_z(double phi) { return 1.0 + 2.0 * phi * vb_cg_henderson_chi(phi); }

double vb_cg_enskog_frequency(double phi, double T) {
    double n = 4.0 * phi / M_PI;
    return 2.0 * n * vb_cg_henderson_chi(phi) * sqrt(M_PI * T);
}

double vb_cg_collision_rule(double alpha, double delta_ij, const double n[2], double vi[2], double vj[2]) {
    double g = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
    double J = 0.5 * (1.0 + alpha) * (-g) + delta_ij;
    vi[0] += J * n[0];
    vi[1] += J * n[1];
    vj[0] -= J * n[0];
    vj[1] -= J * n[1];
    return J;
}

double vb_cg_pair_contact_time(double gamma, double sigma, const double dr[2], const double vi[2],
                               const double vj[2]) {
    double dvx = vi[0] - vj[0], dvy = vi[1] - vj[1];
    double b = dr[0] * dvx + dr[1] * dvy;
    if (b >= 0) return INFINITY;
    double c = dr[0] * dr[0] + dr[1] * dr[1] - sigma * sigma;
    double a = dvx * dvx + dvy * dvy;
    double disc = b * b - a * c;
    if (disc < 0) return INFINITY;
    double u = c <= 0 ? 0 : c / (-b + sqrt(disc));
    if (gamma > 0) {
        /* u = (1 - exp(-gamma tau)) / gamma is reachable only below 1/gamma */
        if (!(gamma * u < 1)) return INFINITY;
        return -log1p(-gamma * u) / gamma;
    }
    return u;
}

/* ---------------------------------------------------------------- snapshots */

/* A snapshot is the engine's state as named fields (vibro/common.h: typed, little-endian, read by
 * any build): the parameters (params.*), every scalar of the cell (cell.*), the disks and their
 * events as columns (disk.*, event.*), the calendar (qnode.*, cal.*), the cells (cells.*), the
 * neighbour lists (nl.*), the lazy-frame ring (emap) and the disks with events since the last
 * rebase (aset). Field cg_snapshot holds the layout version. The random generator is not saved:
 * it only builds the initial state. The scratch arrays (gj, gq, perm) are not saved either. */
#define CG_SNAP_LAYOUT 1

_Static_assert(sizeof(vb_cg_neighbour) == sizeof(int), "the neighbour mode is saved as an int");

#define PF(name, c) {#name, c, offsetof(vb_cg_params, name), 1}
static const vb_snap_field CG_PARAMS[] = {
    PF(N, VB_C_LONG),      PF(phi, VB_C_DOUBLE),  PF(alpha, VB_C_DOUBLE), PF(delta, VB_C_DOUBLE),
    PF(gamma, VB_C_DOUBLE), PF(tau_s, VB_C_DOUBLE), PF(T0, VB_C_DOUBLE),   PF(seed, VB_C_ULONG),
    PF(last_coll, VB_C_DOUBLE), PF(tc, VB_C_DOUBLE), PF(neighbour, VB_C_INT), PF(melt, VB_C_DOUBLE),
    PF(fast_forward, VB_C_INT)};
#undef PF

#define CF(name, c) {#name, c, offsetof(vb_cg, name), 1}
static const vb_snap_field CG_CELL[] = {
    CF(n, VB_C_LONG),           CF(L, VB_C_DOUBLE),          CF(hL, VB_C_DOUBLE),
    CF(alpha, VB_C_DOUBLE),     CF(delta, VB_C_DOUBLE),      CF(gamma, VB_C_DOUBLE),
    CF(tau_s, VB_C_DOUBLE),     CF(tc, VB_C_DOUBLE),         CF(always_active, VB_C_INT),
    CF(t_ref, VB_C_DOUBLE),     CF(t_now, VB_C_DOUBLE),      CF(w_now, VB_C_DOUBLE),
    CF(w_inf, VB_C_DOUBLE),     CF(w_rb, VB_C_DOUBLE),       CF(wd_t, VB_C_DOUBLE),
    CF(wd_stalls, VB_C_INT),    CF(rb_events, VB_C_U64),     CF(ev_since_rb, VB_C_U64),
    CF(epoch, VB_C_U32),        CF(n_stale, VB_C_LONG),      CF(n_aset, VB_C_LONG),
    CF(mode, VB_C_INT),         CF(nc, VB_C_INT),            CF(lc, VB_C_DOUBLE),
    CF(inv_lc, VB_C_DOUBLE),    CF(ccap, VB_C_I32),          CF(shell, VB_C_DOUBLE),
    CF(rlist2, VB_C_DOUBLE),    CF(nl_cap, VB_C_INT),        {"img", VB_C_DOUBLE, offsetof(vb_cg, img), 4},
    CF(q_cap, VB_C_I32),        CF(q_free, VB_C_I32),        CF(q_ovfh, VB_C_I32),
    CF(nslot, VB_C_U32),        CF(mask, VB_C_U32),          CF(cur, VB_C_I64),
    CF(next_migrate, VB_C_I64), CF(bw, VB_C_DOUBLE),         CF(inv_bw, VB_C_DOUBLE),
    CF(n_cal, VB_C_LONG),       CF(n_ovf, VB_C_LONG),        CF(tune_pops, VB_C_U64),
    CF(tune_w, VB_C_DOUBLE),    CF(cal_work, VB_C_U64),      CF(cal_check, VB_C_U64),
    CF(cal_pinned, VB_C_INT),   CF(eager_rebase, VB_C_INT),  CF(ncoll, VB_C_U64),
    CF(nev, VB_C_U64),          CF(coll_stop, VB_C_U64),     CF(S, VB_C_DOUBLE),
    CF(t_last_coll, VB_C_DOUBLE), CF(win_t0, VB_C_DOUBLE),   CF(acc_tdt, VB_C_DOUBLE),
    CF(w_acc, VB_C_DOUBLE),     CF(vir, VB_C_DOUBLE),        CF(win_coll0, VB_C_U64),
    CF(absorbing, VB_C_INT),    CF(bytes, VB_C_SIZE)};
#undef CF

#define DF(name, c) {#name, c, offsetof(cg_disk, name), 1}
static const vb_snap_field CG_DISK[] = {DF(x, VB_C_DOUBLE),  DF(y, VB_C_DOUBLE),   DF(vx, VB_C_DOUBLE), DF(vy, VB_C_DOUBLE),
                                        DF(w, VB_C_DOUBLE),  DF(t_last, VB_C_DOUBLE), DF(cslot, VB_C_I16), DF(ep, VB_C_U16),
                                        DF(ncoll, VB_C_U32), DF(cx, VB_C_I16),    DF(cy, VB_C_I16),    DF(id, VB_C_I32)};
#undef DF
#define EF(name, c) {#name, c, offsetof(cg_event, name), 1}
static const vb_snap_field CG_EVENT[] = {EF(w, VB_C_DOUBLE),     EF(cw, VB_C_DOUBLE),   EF(type, VB_C_I32),
                                         EF(partner, VB_C_I32),  EF(pcount, VB_C_U32),  EF(cpartner, VB_C_I32),
                                         EF(cpcount, VB_C_U32),  EF(qslot, VB_C_I32),   EF(qnode, VB_C_I32),
                                         EF(apos, VB_C_I32)};
#undef EF
#define QF(name, c) {#name, c, offsetof(cg_qnode, name), 1}
static const vb_snap_field CG_QNODE[] = {QF(t, VB_C_DOUBLE), QF(disk, VB_C_I32), QF(next, VB_C_I32)};
#undef QF
#define NF(t) (sizeof t / sizeof t[0])

typedef struct cg_array {
    const char *name;
    vb_ctype c;
    void **ptr;
    size_t n, es;
} cg_array;

/* The saved plain arrays of w and their sizes as w's own fields give them. */
static int cg_arrays(vb_cg *w, cg_array a[12]) {
    const size_t n = (size_t)w->n, ncell = (size_t)w->nc * (size_t)w->nc;
    int k = 0;
    a[k++] = (cg_array){"cells.n", VB_C_I32, (void **)&w->cn, ncell, sizeof(int32_t)};
    a[k++] = (cg_array){"cells.disks", VB_C_I32, (void **)&w->ce, ncell * (size_t)w->ccap, sizeof(int32_t)};
    a[k++] = (cg_array){"cells.rank", VB_C_I32, (void **)&w->crank, ncell, sizeof(int32_t)};
    a[k++] = (cg_array){"cells.walls", VB_C_DOUBLE, (void **)&w->cb, (size_t)w->nc + 1, sizeof(double)};
    a[k++] = (cg_array){"cal.head", VB_C_I32, (void **)&w->qhead, (size_t)w->nslot, sizeof(int32_t)};
    a[k++] = (cg_array){"cal.bits", VB_C_U64, (void **)&w->qbits, (size_t)(w->nslot / 64), sizeof(uint64_t)};
    a[k++] = (cg_array){"aset", VB_C_I32, (void **)&w->aset, (size_t)w->n_aset, sizeof(int32_t)};
    a[k++] = (cg_array){"emap", VB_C_DOUBLE, (void **)&w->emap, 2 * CG_EMAP, sizeof(double)};
    if (w->mode == VB_CG_NEIGHBOUR_NLIST) {
        a[k++] = (cg_array){"nl.list", VB_C_U32, (void **)&w->nl, n * (size_t)w->nl_cap, sizeof(uint32_t)};
        a[k++] = (cg_array){"nl.n", VB_C_I32, (void **)&w->nl_n, n, sizeof(int32_t)};
        a[k++] = (cg_array){"nl.cx", VB_C_DOUBLE, (void **)&w->lcx, n, sizeof(double)};
        a[k++] = (cg_array){"nl.cy", VB_C_DOUBLE, (void **)&w->lcy, n, sizeof(double)};
    }
    return k;
}

int vb_cg_snapshot(const vb_cg *w, vb_bytes *b, vb_err *err) {
    uint64_t layout = CG_SNAP_LAYOUT;
    vb_snap_put(b, "cg_snapshot", VB_C_U64, &layout, sizeof layout, 1);
    vb_snap_put_struct(b, "params", CG_PARAMS, NF(CG_PARAMS), &w->p);
    vb_snap_put_struct(b, "cell", CG_CELL, NF(CG_CELL), w);
    vb_snap_put_columns(b, "disk", CG_DISK, NF(CG_DISK), w->d, sizeof(cg_disk), (size_t)w->n);
    vb_snap_put_columns(b, "event", CG_EVENT, NF(CG_EVENT), w->e, sizeof(cg_event), (size_t)w->n);
    vb_snap_put_columns(b, "qnode", CG_QNODE, NF(CG_QNODE), w->q, sizeof(cg_qnode), (size_t)w->q_cap);
    cg_array a[12];
    int na = cg_arrays((vb_cg *)w, a);
    for (int k = 0; k < na; k++) vb_snap_put(b, a[k].name, a[k].c, *a[k].ptr, a[k].es, a[k].n);
    return b->fail ? vb_err_set(err, VB_ERR_RUNTIME, "cg snapshot: out of memory") : VB_OK;
}

/* The indices a restored state holds are in range (disks, cells, cell slots, partners, calendar
 * nodes and lists), so that a snapshot that passed its checksum but was made up cannot send the
 * engine outside its arrays. */
static int cg_indices_ok(const vb_cg *w) {
    const int32_t n = (int32_t)w->n, nc = w->nc;
    if (w->q_free < -1 || w->q_free >= w->q_cap || w->q_ovfh < -1 || w->q_ovfh >= w->q_cap) return 0;
    if (w->nslot == 0 || (w->nslot & (w->nslot - 1)) || w->mask != w->nslot - 1) return 0;
    for (int32_t i = 0; i < n; i++) {
        const cg_disk *d = &w->d[i];
        const cg_event *e = &w->e[i];
        if (d->id < 0 || d->id >= n || d->cx < 0 || d->cx >= nc || d->cy < 0 || d->cy >= nc || d->cslot < 0 ||
            d->cslot >= w->ccap)
            return 0;
        if (e->partner < -1 || e->partner >= (n > 4 ? n : 4) || e->cpartner < -1 || e->cpartner >= n || e->qnode < -1 ||
            e->qnode >= w->q_cap || e->qslot < -2 || e->qslot >= (int32_t)w->nslot)
            return 0;
    }
    const size_t ncell = (size_t)nc * (size_t)nc;
    for (size_t c = 0; c < ncell; c++) {
        if (w->cn[c] < 0 || w->cn[c] > w->ccap) return 0;
        for (int32_t k = 0; k < w->cn[c]; k++) {
            int32_t j = w->ce[c * (size_t)w->ccap + (size_t)k];
            if (j < 0 || j >= n) return 0;
        }
    }
    /* calendar: every link in range, the lists (buckets and overflow) end within q_cap steps in
     * all (no cycle), and their nodes name a disk or are dead (-1); free nodes hold no disk */
    for (int32_t k = 0; k < w->q_cap; k++)
        if (w->q[k].next < -1 || w->q[k].next >= w->q_cap) return 0;
    int64_t steps = 0;
    for (uint32_t k = 0; k <= w->nslot; k++) {
        int32_t j = k < w->nslot ? w->qhead[k] : w->q_ovfh;
        if (j < -1 || j >= w->q_cap) return 0;
        for (; j >= 0; j = w->q[j].next) {
            if (++steps > w->q_cap || w->q[j].disk < -1 || w->q[j].disk >= n) return 0;
        }
    }
    for (long k = 0; k < w->n_aset; k++)
        if (w->aset[k] < 0 || w->aset[k] >= n) return 0;
    /* the disks' external indices are a permutation of 0..n-1 (frames and /state list by them) */
    unsigned char *seen = calloc((size_t)n, 1);
    if (!seen) return 0;
    int perm = 1;
    for (int32_t i = 0; i < n && perm; i++) {
        perm = !seen[w->d[i].id];
        seen[w->d[i].id] = 1;
    }
    free(seen);
    if (!perm) return 0;
    if (w->mode == VB_CG_NEIGHBOUR_NLIST)
        for (int32_t i = 0; i < n; i++)
            if (w->nl_n[i] < 0 || w->nl_n[i] > w->nl_cap) return 0;
    return 1;
}

int vb_cg_snapshot_params(const vb_bytes *b, vb_cg_params *p, vb_err *err) {
    uint64_t layout = 0;
    if (vb_snap_get(b, "cg_snapshot", VB_C_U64, &layout, sizeof layout, 1) != 0)
        return vb_err_set(err, VB_ERR_INPUT, "cg restore: not a cg snapshot (no field cg_snapshot of type u64)");
    if (layout != CG_SNAP_LAYOUT)
        return vb_err_set(err, VB_ERR_INPUT, "cg restore: a cg snapshot of layout %llu; this vibro %s reads layout %d only",
                          (unsigned long long)layout, VB_VERSION_STRING, CG_SNAP_LAYOUT);
    *p = vb_cg_params_default();
    const char *miss = NULL;
    if (vb_snap_get_struct(b, "params", CG_PARAMS, NF(CG_PARAMS), p, &miss) != 0)
        return vb_err_set(err, VB_ERR_INPUT, "cg restore: field params.%s is missing or of another type or size", miss);
    return VB_OK;
}

/* Every field of a snapshot of parameters p is there, of its type and of the size its scalars
 * (read into *s, whose pointers stay NULL) give it, the capacities in range: VB_OK or
 * VB_ERR_INPUT naming the first that is not. */
static int cg_snapshot_shape(const vb_bytes *b, const vb_cg_params *p, vb_cg *s, vb_err *err) {
    memset(s, 0, sizeof *s);
    const char *miss = NULL;
    if (vb_snap_get_struct(b, "cell", CG_CELL, NF(CG_CELL), s, &miss) != 0)
        return vb_err_set(err, VB_ERR_INPUT, "cg restore: field cell.%s is missing or of another type or size", miss);
    const uint64_t n = (uint64_t)p->N;
    if (s->n != p->N || s->nc < 1 || s->nc > CELL_NC_MAX || s->ccap < 4 || s->ccap > (int32_t)(n + 4) || s->q_cap < 1 ||
        s->n_aset < 0 || s->n_aset > s->n ||
        (s->mode == VB_CG_NEIGHBOUR_NLIST && (s->nl_cap < 1 || (uint64_t)s->nl_cap > n + 2)))
        return vb_err_set(err, VB_ERR_INPUT,
                          "cg restore: the snapshot's sizes are out of range (cell.n = %ld for params.N = %ld, nc = %d, "
                          "ccap = %d, q_cap = %d, n_aset = %ld, nslot = %u, nl_cap = %d)",
                          s->n, p->N, s->nc, (int)s->ccap, (int)s->q_cap, s->n_aset, (unsigned)s->nslot, s->nl_cap);
    const char *pre = "disk";
    int ok = vb_snap_has_columns(b, "disk", CG_DISK, NF(CG_DISK), n, &miss);
    if (ok) ok = vb_snap_has_columns(b, pre = "event", CG_EVENT, NF(CG_EVENT), n, &miss);
    if (ok) ok = vb_snap_has_columns(b, pre = "qnode", CG_QNODE, NF(CG_QNODE), (uint64_t)s->q_cap, &miss);
    if (!ok) return vb_err_set(err, VB_ERR_INPUT, "cg restore: field %s.%s is missing or of another type or size", pre, miss);
    cg_array a[12];
    int na = cg_arrays(s, a);
    for (int k = 0; k < na; k++)
        if (!vb_snap_has(b, a[k].name, a[k].c, a[k].n))
            return vb_err_set(err, VB_ERR_INPUT, "cg restore: field %s is missing or of another type or size (%zu elements)",
                              a[k].name, a[k].n);
    return VB_OK;
}

int vb_cg_snapshot_check(const vb_bytes *b, vb_err *err) {
    vb_cg_params p;
    if (vb_cg_snapshot_params(b, &p, err) != VB_OK) return err->code;
    vb_cg *s = malloc(sizeof *s);
    if (!s) return vb_err_set(err, VB_ERR_RUNTIME, "cg restore: out of memory");
    int rc = cg_snapshot_shape(b, &p, s, err);
    free(s);
    return rc;
}

vb_cg *vb_cg_restore(vb_bytes *b, vb_err *err) {
    vb_err_clear(err);
    vb_cg_params p;
    if (vb_cg_snapshot_check(b, err) != VB_OK || vb_cg_snapshot_params(b, &p, err) != VB_OK) return NULL;
    /* a cell of the same parameters owns arrays of the initial sizes; the saved scalars replace
     * its fields (the pointers are not among them), and the arrays that grew during the run
     * (cell, node pool and list capacities) are reallocated to the saved size */
    const double melt = p.melt;
    p.melt = 0; /* (the initial state is replaced anyway: no need to melt it) */
    vb_cg *w = vb_cg_create(&p, err);
    if (!w) return NULL;
    vb_cg saved = *w;
    const char *miss = NULL;
    int bad = vb_snap_get_struct(b, "cell", CG_CELL, NF(CG_CELL), &saved, &miss) != 0;
    if (bad) {
        vb_cg_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "cg restore: field cell.%s is missing or of another type or size", miss);
        return NULL;
    }
    /* the capacities come from the snapshot, checked with every array's size against the
     * fields (vb_cg_snapshot_check): a damaged one cannot ask for more memory than it holds */
    bad = saved.n != w->n || saved.nc != w->nc || saved.nslot != w->nslot || saved.mode != w->mode;
    if (!bad) {
        vb_cg keep = *w;
        *w = saved;
        w->p = keep.p;
        w->p.melt = melt;
        w->clog = NULL;
        /* capacities that grew: reallocate (contents come from the snapshot) */
        const size_t ncell = (size_t)w->nc * (size_t)w->nc;
        int ok = 1;
        if (w->ccap != keep.ccap) {
            free(w->ce);
            free(w->gj);
            free(w->gq);
            w->ce = malloc(ncell * (size_t)w->ccap * sizeof(int32_t));
            w->gj = malloc((size_t)(10 * w->ccap) * sizeof(int32_t));
            w->gq = malloc((size_t)(10 * w->ccap));
            ok = ok && w->ce && w->gj && w->gq;
        }
        if (w->q_cap != keep.q_cap) {
            free(w->q);
            w->q = malloc((size_t)w->q_cap * sizeof(cg_qnode));
            ok = ok && w->q;
        }
        if (w->mode == VB_CG_NEIGHBOUR_NLIST && w->nl_cap != keep.nl_cap) {
            free(w->nl);
            w->nl = malloc((size_t)w->n * (size_t)w->nl_cap * sizeof(uint32_t));
            ok = ok && w->nl;
        }
        if (!ok) {
            vb_cg_destroy(w);
            vb_err_set(err, VB_ERR_RUNTIME, "cg restore: out of memory");
            return NULL;
        }
        const size_t n = (size_t)w->n;
        bad = vb_snap_get_columns(b, "disk", CG_DISK, NF(CG_DISK), w->d, sizeof(cg_disk), n, &miss) ||
              vb_snap_get_columns(b, "event", CG_EVENT, NF(CG_EVENT), w->e, sizeof(cg_event), n, &miss) ||
              vb_snap_get_columns(b, "qnode", CG_QNODE, NF(CG_QNODE), w->q, sizeof(cg_qnode), (size_t)w->q_cap, &miss);
        cg_array a[12];
        int na = cg_arrays(w, a);
        for (int k = 0; k < na && !bad; k++) bad = vb_snap_get(b, a[k].name, a[k].c, *a[k].ptr, a[k].es, a[k].n) != 0;
        bad = bad || !cg_indices_ok(w);
    }
    if (bad) {
        vb_cg_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "cg restore: the snapshot is truncated, does not match its parameters or holds "
                                      "indices out of range or repeated");
        return NULL;
    }
    return w;
}
