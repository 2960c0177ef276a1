/* DEM engine: the threads of a cell, a pool of workers that live as long as the cell and the
 * barrier of the step loop.
 * Each thread owns a fixed range of grains and the pairs whose first grain is in it
 * (the list is sorted by i, j > i). Pair terms are computed once per pair into per-pair
 * buffers; every thread then adds, to the grains of its range, the terms of their contacts in
 * pair order (plate terms first): the contacts of lower threads that reach into its range, then
 * its own. Each grain's sum is the same for any thread count, so results do not depend on
 * it. The neighbour-list build is shared by the threads too (dem_rebuild_team). The threads are
 * the caller's plus a pool of workers owned by the cell, synchronized by a barrier that polls
 * for an adaptive time and then sleeps (see dem_barrier_wait; OpenMP's spinning barriers and idle workers collapse on a
 * machine with more runnable threads than cores, and a futex wake-up per step costs more than
 * a small cell's step). */
#include "dem_internal.h"

#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

/* ---------------------------------------------------------------- barrier */

/* Barrier of the step loop. OpenMP's own barrier spins (libgomp: up to GOMP_SPINCOUNT, 3e5
 * polls by default unless OMP_WAIT_POLICY=passive) before it sleeps; on a machine with more
 * runnable threads than cores the spinning thread holds a core its partner needs, and a step
 * of a few tens of microseconds then costs a scheduler time slice (measured: 2 threads at
 * N = 1000 ran 20-40x slower than 1). A sleeping thread is no better when the cores are free:
 * a futex wake-up costs ~10-50 us on a virtual machine, longer than a whole step of a small
 * cell. So this one polls for an adaptive time budget (time-stamp-counter ticks, within
 * [BARRIER_SPIN_MIN, BARRIER_SPIN_MAX]: ~0.3 us to ~1 ms) and then sleeps on a futex (Linux;
 * elsewhere it yields). The budget follows the waits it sees: a wait that ended in the second
 * half of the polling, or a sleep shorter than twice the budget (more polling would have caught
 * it), doubles it; a longer sleep (the partner had no core) halves it. Waits for a serial stage
 * use barrier_wait_serial instead.
 * With idle cores the barrier therefore never sleeps; with more threads than cores it polls only
 * briefly. Generation counting: the last thread to arrive resets the count and bumps the
 * generation; sequentially consistent atomics order the sleeper count against the generation
 * (no lost wake-up), and the generation's release / acquire publishes every write made before
 * the barrier. The budget is a heuristic only: it changes timing, never results. */
#define BARRIER_SPIN_MIN 1000LL
#define BARRIER_SPIN_START 200000LL
#define BARRIER_SPIN_MAX 4000000LL

static inline long long spin_clock(void) {
#if defined(__x86_64__) || defined(__i386__)
    return (long long)__builtin_ia32_rdtsc();
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
#endif
}

void dem_barrier_init(dem_barrier *b, int n) {
    atomic_init(&b->count, 0);
    atomic_init(&b->gen, 0u);
    atomic_init(&b->sleepers, 0);
    atomic_init(&b->spin, BARRIER_SPIN_START);
    b->n = n;
}

static inline void cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static inline void spin_budget_set(dem_barrier *b, long long v) {
    if (v < BARRIER_SPIN_MIN) v = BARRIER_SPIN_MIN;
    if (v > BARRIER_SPIN_MAX) v = BARRIER_SPIN_MAX;
    atomic_store_explicit(&b->spin, v, memory_order_relaxed);
}

/* Arrive at the barrier: 1 for the last thread (it has released the others), else 0 with the
 * generation to wait for the end of in *g. */
static inline int barrier_arrive(dem_barrier *b, unsigned *g) {
    *g = atomic_load(&b->gen);
    if (atomic_fetch_add(&b->count, 1) != b->n - 1) return 0;
    atomic_store(&b->count, 0);
    atomic_fetch_add(&b->gen, 1u);
    if (atomic_load(&b->sleepers) > 0) {
#ifdef __linux__
        syscall(SYS_futex, (unsigned *)&b->gen, FUTEX_WAKE_PRIVATE, INT_MAX, NULL, NULL, 0);
#endif
    }
    return 1;
}

/* Sleep until generation g ends. */
static void barrier_sleep(dem_barrier *b, unsigned g) {
    atomic_fetch_add(&b->sleepers, 1);
    while (atomic_load(&b->gen) == g) {
#ifdef __linux__
        syscall(SYS_futex, (unsigned *)&b->gen, FUTEX_WAIT_PRIVATE, g, NULL, NULL, 0);
#else
        sched_yield();
#endif
    }
    atomic_fetch_sub(&b->sleepers, 1);
}

void dem_barrier_wait(dem_barrier *b) {
    unsigned g;
    if (b->n <= 1 || barrier_arrive(b, &g)) return;
    long long budget = atomic_load_explicit(&b->spin, memory_order_relaxed);
    long long t0 = spin_clock(), el = 0;
    for (unsigned k = 0;; k++) {
        if (atomic_load_explicit(&b->gen, memory_order_acquire) != g) {
            if (2 * el > budget) spin_budget_set(b, 2 * budget);
            return;
        }
        cpu_relax();
        if ((k & 7) == 7) {
            el = spin_clock() - t0;
            if (el > budget) break;
        }
    }
    barrier_sleep(b, g);
    spin_budget_set(b, spin_clock() - t0 < 2 * budget ? 2 * budget : budget / 2);
}

/* The barrier around a serial stage (thread 0 alone builds part of the neighbour list, tens of
 * microseconds): its waits are long but not a sign of a missing core, so they neither train the
 * budget nor start with a futex sleep (whose wake-up costs as much as the wait). The waiters
 * poll and yield the processor between polls (a thread that shares a core with its partner then
 * lets it run), up to BARRIER_SPIN_MAX ticks, then sleep. */
void dem_barrier_wait_serial(dem_barrier *b) {
    unsigned g;
    if (b->n <= 1 || barrier_arrive(b, &g)) return;
    long long t0 = spin_clock();
    for (unsigned k = 0;; k++) {
        if (atomic_load_explicit(&b->gen, memory_order_acquire) != g) return;
        if (k < 64) {
            cpu_relax();
        } else {
            sched_yield();
            if (spin_clock() - t0 > BARRIER_SPIN_MAX) break;
        }
    }
    barrier_sleep(b, g);
}

/* The barrier of a thread that waits for work that may be milliseconds away (the helpers of
 * free-flight skipping between neighbour-list builds): it sleeps at once (no polling, which
 * would take a core from the stepping thread and the machine's other jobs) and leaves the
 * polling budget alone. */
void dem_barrier_wait_idle(dem_barrier *b) {
    unsigned g;
    if (b->n <= 1 || barrier_arrive(b, &g)) return;
    barrier_sleep(b, g);
}

/* ---------------------------------------------------------------- thread pool */

/* Worker threads 1 .. nthreads-1 live as long as the cell and sleep on a futex between chunks.
 * (An OpenMP parallel region per chunk made libgomp's idle workers spin for up to
 * GOMP_SPINCOUNT between regions, milliseconds of a core per region; with the observables
 * stopping the run 32 times a period that doubled the CPU time of a 2-thread run.) */
static void futex_wait_u(_Atomic unsigned *a, unsigned v) {
#ifdef __linux__
    syscall(SYS_futex, (unsigned *)a, FUTEX_WAIT_PRIVATE, v, NULL, NULL, 0);
#else
    (void)a;
    (void)v;
    sched_yield();
#endif
}

static void futex_wake_u(_Atomic unsigned *a) {
#ifdef __linux__
    syscall(SYS_futex, (unsigned *)a, FUTEX_WAKE_PRIVATE, INT_MAX, NULL, NULL, 0);
#else
    (void)a;
#endif
}

typedef struct dem_worker_arg {
    vb_dem *w;
    int tid;
} dem_worker_arg;

static void *worker_main(void *arg) {
    dem_worker_arg *a = arg;
    vb_dem *w = a->w;
    int tid = a->tid;
    dem_pool *pl = &w->pool;
    unsigned seen = 0;
    for (;;) {
        unsigned j;
        int budget = atomic_load_explicit(&pl->bar.spin, memory_order_relaxed), k = 0;
        while ((j = atomic_load(&pl->job)) == seen) {
            if (k < budget) {
                k++;
                cpu_relax();
            } else {
                futex_wait_u(&pl->job, seen);
            }
        }
        seen = j;
        if (atomic_load(&pl->quit)) return NULL;
        if (w->ff.on) dem_ff_helper(w, tid);
        else dem_team_body(w, tid);
    }
}

/* Start the workers (nthreads - 1). On failure the cell runs with the threads started so far
 * plus the calling thread. */
void dem_pool_start(vb_dem *w) {
    dem_pool *pl = &w->pool;
    atomic_init(&pl->job, 0u);
    atomic_init(&pl->quit, 0);
    int want = w->nthreads - 1;
    pl->th = calloc((size_t)(want > 0 ? want : 1), sizeof *pl->th);
    pl->args = calloc((size_t)(want > 0 ? want : 1), sizeof(dem_worker_arg));
    pl->nworkers = 0;
    if (!pl->th || !pl->args) want = 0;
    for (int t = 0; t < want; t++) {
        dem_worker_arg *a = &((dem_worker_arg *)pl->args)[t];
        a->w = w;
        a->tid = t + 1;
        if (pthread_create(&pl->th[t], NULL, worker_main, a) != 0) break;
        pl->nworkers++;
    }
    if (pl->nworkers < want)
        vb_log(VB_LOG_WARN, "DEM: started %d of %d worker threads; running with %d threads", pl->nworkers, want,
               pl->nworkers + 1);
    w->nthreads = pl->nworkers + 1;
    dem_barrier_init(&pl->bar, w->nthreads);
}

void dem_pool_stop(vb_dem *w) {
    dem_pool *pl = &w->pool;
    if (pl->nworkers > 0) {
        atomic_store(&pl->quit, 1);
        atomic_fetch_add(&pl->job, 1u);
        futex_wake_u(&pl->job);
        for (int t = 0; t < pl->nworkers; t++) pthread_join(pl->th[t], NULL);
    }
    free(pl->th);
    free(pl->args);
    memset(pl, 0, sizeof *pl);
}

/* Start a chunk on the workers (the job in w->job is written): publish it (seq_cst increment
 * after the plain writes) and wake them. */
void dem_pool_wake(vb_dem *w) {
    atomic_fetch_add(&w->pool.job, 1u);
    futex_wake_u(&w->pool.job);
}
