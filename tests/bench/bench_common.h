/* Helpers shared by the benchmark programs (header only: each program is one translation unit). */
#ifndef VIBRO_BENCH_COMMON_H
#define VIBRO_BENCH_COMMON_H

#include <stdint.h>
#include <time.h>

#include "vibro/cg.h"

/* CPU time of the whole process, in seconds. */
static inline double cpu_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The elastic hard-disk layer the cost rows time: no restitution loss, kick or drag, T0 = 1. */
static inline void bench_cg_elastic(vb_cg_params *p) {
    p->alpha = 1;
    p->delta = 0;
    p->gamma = 0;
    p->T0 = 1;
}

/* Warms a coarse-grained layer of N disks at packing fraction phi up to 2.5 collisions per disk
 * (or until it is absorbing), in steps of half a mean free time (Enskog) at its current
 * temperature. Returns the time reached; an engine error ends the warm-up early. */
static inline double bench_cg_warm_up(vb_cg *w, long N, double phi, vb_err *err) {
    double t = 0;
    while (vb_cg_collisions(w) < (uint64_t)(2.5 * (double)N) && !vb_cg_absorbing(w, NULL)) {
        t += 0.5 / vb_cg_enskog_frequency(phi, vb_cg_temperature(w));
        if (vb_cg_run_until(w, t, err) != VB_OK) break;
    }
    return t;
}

#endif
