/* Benchmark of the coarse-grained event-driven engine (not a test). Prints one CSV:
 *   - collisions per CPU-second at N = 20000, phi = 0.05 / 0.3 / 0.5 / 0.7, for elastic disks and
 *     for the paper's Fig. 3 parameters (Delta = 0.025, gamma = 0.01, alpha = 0.95, tau_s = inf),
 *     with the reference rates of Smallenburg's algorithms ported to 2D on this machine kind
 *     (0.73 / 1.25 / 1.57 / 2.34 M collisions per CPU-second, elastic) and the ratio to them;
 *   - memory per disk;
 *   - cost per collision from N = 1e3 to 1e6 (phi = 0.5, elastic), and the machine's memory
 *     latency at each of those working sets (a second CSV block after a comment line);
 *   - cost per event of cold, near-absorbing, collapsing and mostly frozen layers beside a hot
 *     elastic layer of the same N and phi measured just before (a third CSV block), at N = 20000
 *     and (not with --quick) N = 1e6.
 * Usage: bench_cg [--quick] [--repeat K] [--states] [--states-n N] [--interleave] [--scaling] [--scaling-n N]
 *                [--no-states] [--rates]
 *   --quick: shorter runs, scaling up to N = 1e5;
 *   --states: only the third block; --states-n N: only that block, at N only;
 *   --scaling: only the second block (N = 1e3 to 1e6); --scaling-n N: that block's row at N only;
 *   --no-states: the first two blocks only; --rates: the first block only;
 *   --interleave: a hot row after every state row too, and its ratio to both hot rows around it;
 *   --repeat K: measure every row K times in a row and report the run with the median rate (the
 *   machine may be shared: the median of 3 is robust to one disturbed run). Default 1. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vibro/cg.h"
#include "bench_common.h"

typedef struct result {
    double rate;    /* collisions per CPU-second */
    double coll;    /* collisions measured */
    double cpu;     /* CPU seconds measured */
    double bytes;   /* bytes per disk */
    int mode;       /* neighbour structure used */
    int absorbing;
} result;

/* Create, warm up for 5 collisions per disk, then time until `target` collisions (or the state
 * becomes absorbing). */
static int measure(long N, double phi, int active, vb_cg_neighbour nb, double target, result *r) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    p.neighbour = nb;
    p.seed = 12345;
    if (active) {
        p.alpha = 0.95;
        p.delta = 0.025;
        p.gamma = 0.01;
        p.tau_s = INFINITY;
        p.T0 = 1.0; /* cools towards T_ss; at phi = 0.05 towards the absorbing state */
    } else {
        bench_cg_elastic(&p);
    }
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_cg: %s\n", err.msg);
        return 1;
    }
    double t = bench_cg_warm_up(w, N, phi, &err);
    uint64_t c0 = vb_cg_collisions(w);
    double s0 = cpu_seconds();
    while ((double)(vb_cg_collisions(w) - c0) < target && !vb_cg_absorbing(w, NULL)) {
        t += 0.5 * (double)((uint64_t)1 << 20) / ((double)N * vb_cg_enskog_frequency(phi, vb_cg_temperature(w)));
        vb_cg_run_until(w, t, &err);
    }
    r->cpu = cpu_seconds() - s0;
    r->coll = (double)(vb_cg_collisions(w) - c0);
    r->rate = r->coll / r->cpu;
    r->bytes = (double)vb_cg_memory_bytes(w) / (double)N;
    r->mode = (int)vb_cg_neighbour_used(w);
    r->absorbing = vb_cg_absorbing(w, NULL);
    vb_cg_destroy(w);
    return 0;
}

static int cmp_rate(const void *a, const void *b) {
    double x = ((const result *)a)->rate, y = ((const result *)b)->rate;
    return (x > y) - (x < y);
}

/* measure() repeated `repeat` times; *r gets the run with the median rate. */
static int measure_median(long N, double phi, int active, vb_cg_neighbour nb, double target, int repeat, result *r) {
    result runs[16];
    if (repeat < 1) repeat = 1;
    if (repeat > 16) repeat = 16;
    for (int k = 0; k < repeat; k++)
        if (measure(N, phi, active, nb, target, &runs[k])) return 1;
    qsort(runs, (size_t)repeat, sizeof runs[0], cmp_rate);
    *r = runs[repeat / 2];
    return 0;
}

/* Memory latency: mean time of a dependent load from a random line of a `bytes` working set
 * (a pointer chase over a random cyclic permutation of its 64-byte lines). Printed beside the
 * cost per collision: an event touches a few tens of lines of disks, lists and calendar at
 * places set by the event order (random in space), so once the engine outgrows the caches each
 * collision pays several of these latencies. */
static double latency_ns(size_t bytes) {
    size_t n = bytes / 64;
    if (n < 2) n = 2;
    size_t *next = aligned_alloc(64, n * 64), *perm = malloc(n * sizeof *perm);
    if (!next || !perm) {
        free(next);
        free(perm);
        return NAN;
    }
    for (size_t i = 0; i < n; i++) perm[i] = i;
    uint64_t st = 0x9E3779B97F4A7C15ull;
    for (size_t i = n - 1; i > 0; i--) { /* Fisher-Yates with a xorshift generator */
        st ^= st << 13;
        st ^= st >> 7;
        st ^= st << 17;
        size_t j = (size_t)(st % (uint64_t)(i + 1)), t = perm[i];
        perm[i] = perm[j];
        perm[j] = t;
    }
    for (size_t i = 0; i < n; i++) next[perm[i] * 8] = perm[(i + 1) % n] * 8;
    size_t q = 0;
    for (size_t i = 0; i < n; i++) q = next[q]; /* one pass to warm the caches and TLB */
    const long loads = 4000000;
    double t0 = cpu_seconds();
    for (long i = 0; i < loads; i++) q = next[q];
    double el = cpu_seconds() - t0;
    volatile size_t sink = q;
    (void)sink;
    free(next);
    free(perm);
    return el / (double)loads * 1e9;
}

/* ------------------------------------------------------------------------------------------ */
/* State-dependence of the cost per event. Each row times a window of events of one state; the
 * hot row (elastic, T = 1, same N and phi) is measured right before the rows it is compared with,
 * so that the ratio is taken at the same machine speed. */

typedef enum {
    ST_HOT,      /* elastic, T = 1 */
    ST_COLD,     /* elastic at T0 (the same dynamics as ST_HOT, slower by 1/sqrt(T0)) */
    ST_NEARABS,  /* Fig. 3 parameters cooled from T0 = 1e-2 to the steady T ~ 1e-4 just above phi_c */
    ST_DECAY,    /* Fig. 3 parameters below phi_c: the window runs from T = x down to the last collision */
    ST_SYNC,     /* tau_s = 10, near the saddle-node phi* */
    ST_FROZEN    /* Fig. 3 parameters, all disks but a central square patch set at rest */
} state_kind;

typedef struct srow {
    double events, coll, cpu, T0, T1, idle; /* idle: fraction of disks without a collision in the window */
    int mode;
} srow;

static double frame_idle(const vb_cg *w, vb_frame *f, double window) {
    vb_cg_fill_frame(w, f);
    long k = 0;
    for (size_t i = 0; i < f->n; i++) k += !(f->since[i] <= window);
    return (double)k / (double)f->n;
}

static vb_cg *state_create(long N, double phi, state_kind kind, double x, vb_err *err) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    p.seed = 2024;
    p.melt = N > 100000 ? 2 : 20; /* (melting 1e6 disks for 20 collisions each takes ~20 s) */
    if (kind == ST_HOT || kind == ST_COLD) {
        bench_cg_elastic(&p);
        p.T0 = kind == ST_HOT ? 1.0 : x;
    } else {
        p.alpha = 0.95;
        p.delta = 0.025;
        p.gamma = 0.01;
        p.tau_s = kind == ST_SYNC ? 10.0 : INFINITY;
        p.T0 = kind == ST_SYNC ? 0.05 : (kind == ST_FROZEN ? 0.08 : 1e-2);
        /* N = 1e6 starts at the steady temperature instead of cooling to it (too long a run) */
        if (kind == ST_NEARABS && N > 100000) p.T0 = 1.5e-4;
    }
    return vb_cg_create(&p, err);
}

/* One state row: events of `kind` timed over a window of about `target` events. */
static int measure_state(long N, double phi, state_kind kind, double x, double target, srow *r) {
    vb_err err;
    vb_cg *w = state_create(N, phi, kind, x, &err);
    if (!w) {
        fprintf(stderr, "bench_cg: %s\n", err.msg);
        return 1;
    }
    vb_frame *f = vb_frame_create((size_t)N);
    double t = 0, *sx = NULL, *sy = NULL, *svx = NULL, *svy = NULL;
    int nrep = 1;
    /* warm-up */
    if (kind == ST_NEARABS && N <= 100000) {
        t = 1500;
        vb_cg_run_until(w, t, &err);
    } else if (kind == ST_DECAY) {
        while (vb_cg_temperature(w) > x && !vb_cg_absorbing(w, NULL)) vb_cg_run_until(w, t += 50, &err);
    } else {
        while (vb_cg_collisions(w) < (uint64_t)(2.5 * (double)N) && !vb_cg_absorbing(w, NULL))
            vb_cg_run_until(w, t += 0.5 / vb_cg_enskog_frequency(phi, vb_cg_temperature(w)), &err);
    }
    if (kind == ST_FROZEN) {
        /* disks outside a central square holding a fraction 1 - x of them are stopped; the
         * window is short (about 10 events per moving disk, ~2 collisions) so that the moving
         * patch wakes few of the others, and repeated from the same state up to `target` */
        vb_cg_fill_frame(w, f);
        sx = malloc((size_t)N * sizeof *sx);
        sy = malloc((size_t)N * sizeof *sy);
        svx = malloc((size_t)N * sizeof *svx);
        svy = malloc((size_t)N * sizeof *svy);
        double L = f->lx, side = sqrt(1.0 - x) * L, lo = 0.5 * (L - side), hi = 0.5 * (L + side);
        long moving = 0;
        for (long i = 0; i < N; i++) {
            sx[i] = f->x[i];
            sy[i] = f->y[i];
            int in = sx[i] >= lo && sx[i] < hi && sy[i] >= lo && sy[i] < hi;
            svx[i] = in ? f->vx[i] : 0.0;
            svy[i] = in ? f->vy[i] : 0.0;
            moving += in;
        }
        double per = 10.0 * (double)(moving > 0 ? moving : 1);
        nrep = per >= target ? 1 : (int)ceil(target / per);
        target = per < target ? per : target;
    }
    r->events = r->coll = r->cpu = 0;
    r->T0 = vb_cg_temperature(w);
    for (int rep = 0; rep < nrep; rep++) {
        if (sx) vb_cg_set_state(w, sx, sy, svx, svy, NULL, &err);
        double tw0 = vb_cg_time(w);
        uint64_t e0 = vb_cg_events(w), c0 = vb_cg_collisions(w);
        double s0 = cpu_seconds();
        if (kind == ST_DECAY) {
            /* to the absorbing state (or a cap on the run length) */
            while (!vb_cg_absorbing(w, NULL) && t < 2e4) vb_cg_run_until(w, t += 100, &err);
        } else {
            while ((double)(vb_cg_events(w) - e0) < target && !vb_cg_absorbing(w, NULL)) {
                double fr = vb_cg_enskog_frequency(phi, vb_cg_temperature(w));
                double dt = fmin(0.25 * target, 1e5) / ((double)N * fr);
                vb_cg_run_until(w, t = vb_cg_time(w) + dt, &err);
            }
        }
        r->cpu += cpu_seconds() - s0;
        r->events += (double)(vb_cg_events(w) - e0);
        r->coll += (double)(vb_cg_collisions(w) - c0);
        r->idle = frame_idle(w, f, vb_cg_time(w) - tw0);
    }
    r->T1 = vb_cg_temperature(w);
    r->mode = (int)vb_cg_neighbour_used(w);
    free(sx);
    free(sy);
    free(svx);
    free(svy);
    vb_frame_destroy(f);
    vb_cg_destroy(w);
    return 0;
}

static int cmp_srow(const void *a, const void *b) {
    const srow *x = a, *y = b;
    double u = x->cpu / x->events, v = y->cpu / y->events;
    return (u > v) - (u < v);
}

static const char *mode_name(int m);

/* A state row (median of `repeat` runs by cost per event) printed with its ratio to *hot. */
static int state_row(long N, double phi, state_kind kind, double x, double target, int repeat, const char *name,
                     srow *hot, srow *out) {
    srow runs[16];
    if (repeat < 1) repeat = 1;
    if (repeat > 16) repeat = 16;
    for (int k = 0; k < repeat; k++)
        if (measure_state(N, phi, kind, x, target, &runs[k])) return 1;
    qsort(runs, (size_t)repeat, sizeof runs[0], cmp_srow);
    srow r = runs[repeat / 2];
    if (kind == ST_HOT) *hot = r;
    if (out) *out = r;
    double ns = 1e9 * r.cpu / r.events, ns_hot = 1e9 * hot->cpu / hot->events;
    printf("state,%ld,%.2f,%s,%s,%.0f,%.0f,%.3f,%.3g,%.3g,%.3f,%.1f,%.1f,%.2f\n", N, phi, name, mode_name(r.mode), r.events,
           r.coll, r.cpu, r.T0, r.T1, r.idle, ns, r.coll > 0 ? 1e9 * r.cpu / r.coll : 0.0, ns / ns_hot);
    fflush(stdout);
    return 0;
}

/* --interleave: every state row is followed by a new hot row of the same N and phi, and a "pair"
 * line gives its ratio to the hot rows before and after it and to their mean (the host's speed
 * drifts between rows; a ratio bracketed by two hot rows shows how much). */
static int g_interleave = 0;

static int srow_pair(long N, double phi, state_kind kind, double x, double E, int rp, const char *name, srow *hot) {
    srow r, before = *hot;
    if (state_row(N, phi, kind, x, E, rp, name, hot, &r)) return 1;
    if (!g_interleave) return 0;
    srow after;
    if (state_row(N, phi, ST_HOT, 0, E, rp, "hot-elastic-T1", hot, &after)) return 1;
    double ns = r.cpu / r.events, nb = before.cpu / before.events, na = after.cpu / after.events;
    printf("pair,%ld,%.2f,%s,%.2f,%.2f,%.2f\n", N, phi, name, ns / nb, ns / na, ns / (0.5 * (nb + na)));
    fflush(stdout);
    return 0;
}

static int state_block(int quick, int repeat, long only_n) {
    printf("# cost per event by state, beside the hot elastic layer of the same N and phi measured just before "
           "(ratio_to_hot = ns_per_event / the hot row's); idle = fraction of disks without a collision in the window\n");
    printf("section,N,phi,state,neighbour,events,collisions,cpu_s,T_start,T_end,idle,ns_per_event,ns_per_collision,"
           "ratio_to_hot\n");
    if (g_interleave)
        printf("# pair lines: section,N,phi,state,ratio_to_hot_before,ratio_to_hot_after,ratio_to_mean_of_both\n");
    const long Ns[2] = {20000, 1000000};
    for (int k = 0; k < (quick ? 1 : 2); k++) {
        long N = Ns[k];
        if (only_n > 0) {
            if (k > 0) break;
            N = only_n;
        }
        int big = N > 100000;
        double E = big ? 2e6 : 2e6;
        int rp = big ? 1 : repeat;
        srow hot;
        if (state_row(N, 0.10, ST_HOT, 0, E, rp, "hot-elastic-T1", &hot, NULL)) return 1;
        if (srow_pair(N, 0.10, ST_COLD, 1e-4, E, rp, "elastic-T1e-4", &hot)) return 1;
        if (srow_pair(N, 0.10, ST_COLD, 1e-8, E, rp, "elastic-T1e-8", &hot)) return 1;
        if (srow_pair(N, 0.10, ST_NEARABS, 0, E, rp, "fig3-near-absorbing", &hot)) return 1;
        if (!big) {
            if (state_row(N, 0.08, ST_HOT, 0, E, rp, "hot-elastic-T1", &hot, NULL)) return 1;
            if (srow_pair(N, 0.08, ST_DECAY, 1e-3, E, rp, "fig3-decay-from-T1e-3", &hot)) return 1;
            if (srow_pair(N, 0.08, ST_DECAY, 1e-6, E, rp, "fig3-decay-from-T1e-6", &hot)) return 1;
        }
        if (state_row(N, 0.19, ST_HOT, 0, E, rp, "hot-elastic-T1", &hot, NULL)) return 1;
        if (srow_pair(N, 0.19, ST_SYNC, 0, E, rp, "taus10-near-phistar", &hot)) return 1;
        if (state_row(N, 0.30, ST_HOT, 0, E, rp, "hot-elastic-T1", &hot, NULL)) return 1;
        if (srow_pair(N, 0.30, ST_FROZEN, 0.0, E, rp, "fig3-frozen-0pc", &hot)) return 1;
        if (srow_pair(N, 0.30, ST_FROZEN, 0.5, E, rp, "fig3-frozen-50pc", &hot)) return 1;
        if (srow_pair(N, 0.30, ST_FROZEN, 0.99, E, rp, "fig3-frozen-99pc", &hot)) return 1;
    }
    return 0;
}

/* Cost per collision from N = 1e3 to 1e6 (phi = 0.5, elastic), then the memory latency at each
 * row's working set; only the row at N = only_n if given. */
static int scaling_block(int quick, int repeat, long only_n) {
    printf("section,N,phi,model,neighbour,collisions,cpu_s,mcoll_per_s,ref_mcoll_per_s,ratio_to_ref,"
           "active_over_elastic,bytes_per_disk,ns_per_collision\n");
    const long Ns[4] = {1000, 10000, 100000, 1000000};
    int nscale = quick ? 3 : 4;
    double ws[4];
    long Nk[4];
    for (int k = 0; k < 4; k++) Nk[k] = Ns[k];
    if (only_n > 0) {
        Nk[0] = only_n;
        nscale = 1;
    }
    for (int k = 0; k < nscale; k++) {
        result r;
        if (measure_median(Nk[k], 0.5, 0, VB_CG_NEIGHBOUR_AUTO, quick ? 1e6 : 5e6, repeat, &r)) return 1;
        printf("scaling,%ld,0.50,elastic,%s,%.0f,%.3f,%.4f,,,,%.1f,%.1f\n", Nk[k], mode_name(r.mode), r.coll, r.cpu,
               r.rate / 1e6, r.bytes, 1e9 / r.rate);
        ws[k] = r.bytes * (double)Nk[k];
        fflush(stdout);
    }
    /* the machine's memory latency at the engine's working set of each scaling row */
    printf("# memory latency at the working sets of the scaling rows (dependent random loads)\n");
    printf("section,N,working_set_bytes,ns_per_dependent_load\n");
    for (int k = 0; k < nscale; k++) printf("latency,%ld,%.0f,%.1f\n", Nk[k], ws[k], latency_ns((size_t)ws[k]));
    return 0;
}

static const char *mode_name(int m) { return m == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells"; }

int main(int argc, char **argv) {
    int quick = 0, repeat = 1, states_only = 0;
    long only_n = 0, scale_n = 0;
    int scaling_only = 0, no_states = 0, rates_only = 0;
    for (int a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--quick") == 0) {
            quick = 1;
        } else if (strcmp(argv[a], "--states") == 0) {
            states_only = 1;
        } else if (strcmp(argv[a], "--scaling") == 0) {
            scaling_only = 1;
        } else if (strcmp(argv[a], "--scaling-n") == 0 && a + 1 < argc) {
            scaling_only = 1;
            scale_n = atol(argv[++a]);
        } else if (strcmp(argv[a], "--rates") == 0) {
            rates_only = 1;
        } else if (strcmp(argv[a], "--no-states") == 0) {
            no_states = 1;
        } else if (strcmp(argv[a], "--interleave") == 0) {
            g_interleave = 1;
        } else if (strcmp(argv[a], "--states-n") == 0 && a + 1 < argc) {
            states_only = 1;
            only_n = atol(argv[++a]);
        } else if (strcmp(argv[a], "--repeat") == 0 && a + 1 < argc) {
            repeat = atoi(argv[++a]);
        } else {
            fprintf(stderr, "usage: bench_cg [--quick] [--repeat K] [--states] [--states-n N] [--interleave] [--scaling] [--scaling-n N] [--no-states] [--rates]\n");
            return 2;
        }
    }
    const double phis[4] = {0.05, 0.3, 0.5, 0.7};
    const double ref[4] = {0.73e6, 1.25e6, 1.57e6, 2.34e6};
    const double target = quick ? 1e6 : 4e6;
    time_t now = time(NULL);
    char date[32];
    strftime(date, sizeof date, "%Y-%m-%d", gmtime(&now));
    printf("# bench_cg %s (vibro %s); rates in collisions per CPU-second; median of %d run(s) per row\n", date,
           VB_VERSION_STRING, repeat < 1 ? 1 : (repeat > 16 ? 16 : repeat));
    if (states_only) return state_block(quick, repeat, only_n);
    if (scaling_only) return scaling_block(quick, repeat, scale_n);
    printf("section,N,phi,model,neighbour,collisions,cpu_s,mcoll_per_s,ref_mcoll_per_s,ratio_to_ref,"
           "active_over_elastic,bytes_per_disk,ns_per_collision\n");
    for (int k = 0; k < 4; k++) {
        result el, ac;
        if (measure_median(20000, phis[k], 0, VB_CG_NEIGHBOUR_AUTO, target, repeat, &el)) return 1;
        if (measure_median(20000, phis[k], 1, VB_CG_NEIGHBOUR_AUTO, target, repeat, &ac)) return 1;
        printf("rate,20000,%.2f,elastic,%s,%.0f,%.3f,%.4f,%.4f,%.4f,,%.1f,%.1f\n", phis[k], mode_name(el.mode), el.coll,
               el.cpu, el.rate / 1e6, ref[k] / 1e6, el.rate / ref[k], el.bytes, 1e9 / el.rate);
        printf("rate,20000,%.2f,fig3%s,%s,%.0f,%.3f,%.4f,%.4f,%.4f,%.4f,%.1f,%.1f\n", phis[k],
               ac.absorbing ? "-absorbing" : "", mode_name(ac.mode), ac.coll, ac.cpu, ac.rate / 1e6, ref[k] / 1e6,
               ac.rate / ref[k], ac.rate / el.rate, ac.bytes, 1e9 / ac.rate);
        fflush(stdout);
        /* the other neighbour structure, for the record */
        vb_cg_neighbour other = el.mode == VB_CG_NEIGHBOUR_NLIST ? VB_CG_NEIGHBOUR_CELLS : VB_CG_NEIGHBOUR_NLIST;
        if (phis[k] >= 0.3) {
            result o;
            if (measure_median(20000, phis[k], 0, other, target, repeat, &o)) return 1;
            printf("rate,20000,%.2f,elastic,%s,%.0f,%.3f,%.4f,%.4f,%.4f,,%.1f,%.1f\n", phis[k], mode_name(o.mode), o.coll,
                   o.cpu, o.rate / 1e6, ref[k] / 1e6, o.rate / ref[k], o.bytes, 1e9 / o.rate);
        }
    }
    if (rates_only) return 0;
    if (scaling_block(quick, repeat, 0)) return 1;
    return no_states ? 0 : state_block(quick, repeat, 0);
}
