/* Benchmark of the coarse-grained event-driven engine (not a test). Prints one CSV:
 *   - collisions per CPU-second at N = 20000, phi = 0.05 / 0.3 / 0.5 / 0.7, for elastic disks and
 *     for the paper's Fig. 3 parameters (Delta = 0.025, gamma = 0.01, alpha = 0.95, tau_s = inf),
 *     with the reference rates of Smallenburg's algorithms ported to 2D on this machine kind
 *     (0.73 / 1.25 / 1.57 / 2.34 M collisions per CPU-second, elastic) and the ratio to them;
 *   - memory per disk;
 *   - cost per collision from N = 1e3 to 1e6 (phi = 0.5, elastic).
 * Usage: bench_cg [--quick]   (--quick: shorter runs, scaling up to N = 1e5) */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "vibro/cg.h"

static double cpu_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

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
        p.alpha = 1;
        p.delta = 0;
        p.gamma = 0;
        p.T0 = 1;
    }
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_cg: %s\n", err.msg);
        return 1;
    }
    double t = 0;
    while (vb_cg_collisions(w) < (uint64_t)(2.5 * (double)N) && !vb_cg_absorbing(w, NULL)) {
        t += 0.5 / vb_cg_enskog_frequency(phi, vb_cg_temperature(w));
        vb_cg_run_until(w, t, &err);
    }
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

static const char *mode_name(int m) { return m == VB_CG_NEIGHBOUR_NLIST ? "nlist" : "cells"; }

int main(int argc, char **argv) {
    int quick = argc > 1 && strcmp(argv[1], "--quick") == 0;
    const double phis[4] = {0.05, 0.3, 0.5, 0.7};
    const double ref[4] = {0.73e6, 1.25e6, 1.57e6, 2.34e6};
    const double target = quick ? 1e6 : 4e6;
    time_t now = time(NULL);
    char date[32];
    strftime(date, sizeof date, "%Y-%m-%d", gmtime(&now));
    printf("# bench_cg %s (vibro %s); rates in collisions per CPU-second\n", date, VB_VERSION_STRING);
    printf("section,N,phi,model,neighbour,collisions,cpu_s,mcoll_per_s,ref_mcoll_per_s,ratio_to_ref,"
           "active_over_elastic,bytes_per_disk,ns_per_collision\n");
    for (int k = 0; k < 4; k++) {
        result el, ac;
        if (measure(20000, phis[k], 0, VB_CG_NEIGHBOUR_AUTO, target, &el)) return 1;
        if (measure(20000, phis[k], 1, VB_CG_NEIGHBOUR_AUTO, target, &ac)) return 1;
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
            if (measure(20000, phis[k], 0, other, target, &o)) return 1;
            printf("rate,20000,%.2f,elastic,%s,%.0f,%.3f,%.4f,%.4f,%.4f,,%.1f,%.1f\n", phis[k], mode_name(o.mode), o.coll,
                   o.cpu, o.rate / 1e6, ref[k] / 1e6, o.rate / ref[k], o.bytes, 1e9 / o.rate);
        }
    }
    const long Ns[4] = {1000, 10000, 100000, 1000000};
    int nscale = quick ? 3 : 4;
    for (int k = 0; k < nscale; k++) {
        result r;
        if (measure(Ns[k], 0.5, 0, VB_CG_NEIGHBOUR_AUTO, quick ? 1e6 : 5e6, &r)) return 1;
        printf("scaling,%ld,0.50,elastic,%s,%.0f,%.3f,%.4f,,,,%.1f,%.1f\n", Ns[k], mode_name(r.mode), r.coll, r.cpu,
               r.rate / 1e6, r.bytes, 1e9 / r.rate);
        fflush(stdout);
    }
    return 0;
}
