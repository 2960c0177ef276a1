/* One timed window of the coarse-grained engine, for a cache simulator (not a test). Creates an
 * elastic layer (T0 = 1, seed 12345), warms it up for 2.5 collisions per disk as bench_cg does,
 * then runs `window` tau-hat and prints the window's collisions, events, CPU time and the state
 * hash. Under valgrind --tool=callgrind the statistics are zeroed at the window's start and
 * dumped at its end (a second output file), so that the cache misses of the window alone can be
 * read per source line, without those of the start-up (see tests/bench/cg_misses.sh).
 * Usage: bench_cg_window [N window_tau_hat [phi]] (default 100000 0.3 0.5) */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "vibro/cg.h"
#include "bench_common.h"

#if defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#endif
#endif
#ifndef CALLGRIND_ZERO_STATS
#define CALLGRIND_ZERO_STATS
#define CALLGRIND_DUMP_STATS
#endif

int main(int argc, char **argv) {
    if (argc == 2 || argc > 4) {
        fprintf(stderr, "usage: bench_cg_window [N window_tau_hat [phi]] (default 100000 0.3 0.5)\n");
        return 2;
    }
    vb_cg_params p = vb_cg_params_default();
    p.N = argc > 1 ? atol(argv[1]) : 100000;
    double window = argc > 2 ? atof(argv[2]) : 0.3;
    p.phi = argc > 3 ? atof(argv[3]) : 0.5;
    p.seed = 12345;
    bench_cg_elastic(&p);
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_cg_window: %s\n", err.msg);
        return 2;
    }
    double t = bench_cg_warm_up(w, p.N, p.phi, &err); /* an elastic layer never absorbs */
    uint64_t c0 = vb_cg_collisions(w), e0 = vb_cg_events(w);
    CALLGRIND_ZERO_STATS;
    double s0 = cpu_seconds();
    int rc = vb_cg_run_until(w, t + window, &err);
    double s1 = cpu_seconds();
    CALLGRIND_DUMP_STATS;
    if (rc != VB_OK) fprintf(stderr, "bench_cg_window: %s\n", err.msg);
    uint64_t c = vb_cg_collisions(w) - c0, e = vb_cg_events(w) - e0;
    printf("N,phi,window,collisions,events,cpu_s,ns_per_collision,state_hash\n");
    printf("%ld,%.2f,%g,%llu,%llu,%.3f,%.1f,%016llx\n", p.N, p.phi, window, (unsigned long long)c,
           (unsigned long long)e, s1 - s0, c ? 1e9 * (s1 - s0) / (double)c : 0.0,
           (unsigned long long)vb_cg_state_hash(w));
    vb_cg_destroy(w);
    return rc == VB_OK ? 0 : 1;
}
