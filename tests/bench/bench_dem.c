/* bench_dem: DEM grain-steps per second of vibro (1 and 2 threads) side by side with LAMMPS
 * (Debian's lmp, GRANULAR package: pair granular hertz/material + mindlin + tsuji, fix wall/gran
 * with wiggle, fix nve/sphere) on the same system: the same initial state (written as a LAMMPS
 * data file), the same time step, N = 1000 and 20000, phi = 0.3, h = 1.88, A = 0.105 sigma,
 * default steel (and a vibro-only row with the soft E = 1e8 Pa). Each measurement is repeated and the median taken; the runs of one size are
 * interleaved so that the ratios compare like with like on a shared machine.
 *
 *   bench_dem [--csv FILE] [--lammps-input FILE] [--lmp PATH] [--reps R] [--quick] [--skip-only]
 *
 * --skip-only runs only the rows of free-flight skipping (below), with their stepped-engine and
 * LAMMPS references.
 *
 * Prints a CSV (engine,N,threads,steps,wall_s,grain_steps_per_s,ratio_vs_lammps,ratio_vs_1thread,
 * cpu_s,grain_steps_per_cpu_s,cpu_ratio_vs_lammps,load_avg) on stdout and into FILE; its last row,
 * engine "core-to-core", is a two-thread cache-line ping-pong: wall_s is one round trip (the
 * steps column counts them), the latency that bounds how much a second thread can save in a
 * small cell (see pingpong_ns). Rates are
 * per wall second; the cpu columns count the CPU time the run received (vibro: the process, all
 * threads; LAMMPS: its "% CPU use" of the loop), which a shared machine's other jobs change far
 * less than the wall time. load_avg is the 1-minute load average after the runs of that size:
 * with other runnable jobs the absolute rates fall, and the 2-thread ones most (a barrier waits
 * whenever one thread lacks a core). */
#include "vibro/dem.h"
#include "dem_lammps.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <sys/resource.h>
#include <unistd.h>

static const char *default_input(void) {
    static char buf[1024];
    const char *src = __FILE__;
    const char *slash = strrchr(src, '/');
    size_t len = slash ? (size_t)(slash - src) : 0;
    snprintf(buf, sizeof buf, "%.*s%slammps/in.vibro_dem", (int)len, src, len ? "/" : "");
    return buf;
}

static double bench_phi = 0.3; /* of the LAMMPS data file (write_data) */

static vb_dem_params bench_params(long N, int threads) {
    vb_dem_params p = vb_dem_params_default();
    p.N = N;
    p.phi = bench_phi;
    p.h = 1.88;
    p.A = 0.105;
    p.threads = threads;
    p.seed = 2385;
    return p;
}

/* CPU time of the process (all threads), s. */
static double cpu_time(void) {
    struct rusage r;
    if (getrusage(RUSAGE_SELF, &r) != 0) return NAN;
    return (double)r.ru_utime.tv_sec + 1e-6 * (double)r.ru_utime.tv_usec + (double)r.ru_stime.tv_sec +
           1e-6 * (double)r.ru_stime.tv_usec;
}

/* Steps to run and time, for the vibro engine: wall time returned, CPU time into *cpu. */
static double time_vibro(long N, int threads, double E, int contact, long warm, long steps, vb_dem_info *info,
                         double *cpu) {
    vb_dem_params p = bench_params(N, threads);
    p.contact = contact;
    if (E > 0) p.E = E;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        exit(1);
    }
    if (info) vb_dem_get_info(w, info);
    if (vb_dem_step(w, warm, &err) != VB_OK) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        exit(1);
    }
    double t0 = vb_wall_time(), c0 = cpu_time();
    if (vb_dem_step(w, steps, &err) != VB_OK) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        exit(1);
    }
    double el = vb_wall_time() - t0;
    *cpu = cpu_time() - c0;
    vb_dem_destroy(w);
    return el;
}

/* Free-flight skipping (dem.skip) at packing fraction phi: warm periods from the start, then
 * periods timed (wall time returned, CPU time into *cpu); *steps_pg: grain-steps actually taken
 * per grain per period in the timed window, *flights_pg: free flights begun per grain per
 * period, *T: T at the end; split_frac (when not NULL): the fraction of the window's steps run
 * as two halves side by side (2 threads) and *redos the chunks redone. */
static double time_skip(long N, int threads, double phi, double warm, double periods, double *steps_pg,
                        double *flights_pg, double *T, double *cpu, double *split_frac, long *redos) {
    vb_dem_params p = bench_params(N, threads);
    p.phi = phi;
    p.skip = 1;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        exit(1);
    }
    long spp = vb_dem_steps_per_period(w);
    if (vb_dem_run_until(w, warm, &err) != VB_OK) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        exit(1);
    }
    vb_dem_counts c0, c1;
    vb_dem_get_counts(w, &c0);
    double t0 = vb_wall_time(), q0 = cpu_time();
    /* in steps of 1/32 period, as the observables of a run stop it */
    for (int k = 1; k <= (int)(32 * periods); k++)
        if (vb_dem_run_until(w, warm + k / 32.0, &err) != VB_OK) {
            fprintf(stderr, "bench_dem: %s\n", err.msg);
            exit(1);
        }
    double el = vb_wall_time() - t0;
    *cpu = cpu_time() - q0;
    vb_dem_get_counts(w, &c1);
    *steps_pg = (double)(c1.grain_steps - c0.grain_steps) / (double)N / periods;
    *flights_pg = (double)(c1.flights - c0.flights) / (double)N / periods;
    *T = vb_dem_temperature(w);
    if (split_frac) *split_frac = (double)(c1.split_steps - c0.split_steps) / ((double)spp * periods);
    if (redos) *redos = c1.redos - c0.redos;
    vb_dem_destroy(w);
    return el;
}

/* Write vibro's initial state of the bench system as a LAMMPS data file (SI). */
static int write_data(const char *path, long N, double *dt_s) {
    vb_dem_params p = bench_params(N, 1);
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_dem: %s\n", err.msg);
        return -1;
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    *dt_s = info.dt_s;
    int rc = dem_lammps_write_data(w, &p, 0.0, path);
    vb_dem_destroy(w);
    return rc;
}

/* Run LAMMPS on one core; returns its "Loop time" in s, or -1; *cpu gets the loop's CPU time
 * (its "% CPU use" line times the loop time). */
static double time_lammps(const char *lmp, const char *input, long N, long steps, double *cpu) {
    char data[256], log[256], cmd[4096];
    snprintf(data, sizeof data, "/tmp/vibro_bench_dem_%d_%ld.data", (int)getpid(), N);
    snprintf(log, sizeof log, "/tmp/vibro_bench_dem_%d_%ld.log", (int)getpid(), N);
    double dt_s;
    if (write_data(data, N, &dt_s) != 0) return -1;
    char model[1024];
    const char *sl = strrchr(input, '/');
    snprintf(model, sizeof model, "%.*s%smodel.lmp", sl ? (int)(sl - input) : 0, input, sl ? "/" : "");
    vb_dem_params p = bench_params(N, 1);
    snprintf(cmd, sizeof cmd,
             "OMP_NUM_THREADS=1 %s -nocite -screen none -log %s -in %s -var model %s -var data %s -var E %.17g -var nu %.17g "
             "-var e %.17g -var mu %.17g -var h %.17g -var A %.17g -var T %.17g -var g %.17g -var dt %.17g "
             "-var skin %.17g -var steps %ld",
             lmp, log, input, model, data, p.E, p.nu, p.e_gg, p.mu_gg, p.h * p.sigma, p.A * p.sigma, 1.0 / p.f, p.g, dt_s,
             p.skin * p.sigma, steps);
    int rc = system(cmd);
    double loop = -1, pct = NAN;
    FILE *in = fopen(log, "r");
    if (rc == 0 && in) {
        char line[1024];
        while (fgets(line, sizeof line, in)) {
            double t;
            if (sscanf(line, "Loop time of %lf", &t) == 1) loop = t;
            if (sscanf(line, "%lf%% CPU use", &t) == 1) pct = t;
        }
    }
    if (in) fclose(in);
    *cpu = loop * pct / 100.0;
    if (loop < 0) fprintf(stderr, "bench_dem: LAMMPS run failed (exit %d), see %s\n", rc, log);
    else {
        remove(log);
    }
    remove(data);
    return loop;
}

/* Core-to-core round trip: two threads hand a counter back and forth through two cache lines,
 * so each hand-over is one cache-line transfer between the cores that run them. Every step of
 * a 2-thread run needs at least one such transfer on its critical path (the forces at the
 * edge of one thread's strip need the other's positions of the same step), and a barrier needs
 * a round trip; this bounds the speed-up of small cells. Returns the mean round trip, ns. */
static _Alignas(64) _Atomic long pp_ping;
static _Alignas(64) _Atomic long pp_pong;
static long pp_rounds;

static void *pp_partner(void *arg) {
    (void)arg;
    for (long i = 1; i <= pp_rounds; i++) {
        while (atomic_load_explicit(&pp_ping, memory_order_acquire) != i) {
        }
        atomic_store_explicit(&pp_pong, i, memory_order_release);
    }
    return NULL;
}

static double pingpong_ns(long rounds) {
    pp_rounds = rounds;
    atomic_store(&pp_ping, 0);
    atomic_store(&pp_pong, 0);
    pthread_t t;
    if (pthread_create(&t, NULL, pp_partner, NULL) != 0) return NAN;
    double t0 = vb_wall_time();
    for (long i = 1; i <= rounds; i++) {
        atomic_store_explicit(&pp_ping, i, memory_order_release);
        while (atomic_load_explicit(&pp_pong, memory_order_acquire) != i) {
        }
    }
    double el = vb_wall_time() - t0;
    pthread_join(t, NULL);
    return el / (double)rounds * 1e9;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char **argv) {
    const char *csv = NULL, *input = default_input(), *lmp = "/usr/bin/lmp";
    int reps = 3, quick = 0, skip_only = 0;
    for (int a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--csv") && a + 1 < argc) csv = argv[++a];
        else if (!strcmp(argv[a], "--lammps-input") && a + 1 < argc) input = argv[++a];
        else if (!strcmp(argv[a], "--lmp") && a + 1 < argc) lmp = argv[++a];
        else if (!strcmp(argv[a], "--reps") && a + 1 < argc) reps = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--quick")) quick = 1;
        else if (!strcmp(argv[a], "--skip-only")) skip_only = 1;
        else {
            fprintf(stderr, "usage: bench_dem [--csv FILE] [--lammps-input FILE] [--lmp PATH] [--reps R] [--quick] "
                            "[--skip-only]\n");
            return 2;
        }
    }
    if (reps < 1 || reps > 20) reps = 3;
    int have_lmp = access(lmp, X_OK) == 0 && access(input, R_OK) == 0;
    if (!have_lmp) fprintf(stderr, "bench_dem: %s or %s not found: LAMMPS reference skipped\n", lmp, input);

    long sizes[2] = {1000, 20000};
    double step_us_1000 = NAN;
    long steps_v[2] = {quick ? 10000 : 60000, quick ? 1000 : 5000};
    long steps_l[2] = {quick ? 5000 : 20000, quick ? 500 : 2000};
    char out[8192];
    size_t len = 0;
    len += (size_t)snprintf(out + len, sizeof out - len,
                            "engine,N,threads,steps,wall_s,grain_steps_per_s,ratio_vs_lammps,ratio_vs_1thread,cpu_s,"
                            "grain_steps_per_cpu_s,cpu_ratio_vs_lammps,load_avg\n");
    for (int s = 0; s < 2 && !skip_only; s++) {
        long N = sizes[s];
        double t1[20], t2[20], tl[20], tm[20], c1[20], c2[20], cl[20], cm[20];
        vb_dem_info info;
        for (int r = 0; r < reps; r++) {
            t1[r] = time_vibro(N, 1, 0, VB_DEM_CONTACT_VIBRO, 2000, steps_v[s], &info, &c1[r]);
            tm[r] = time_vibro(N, 1, 0, VB_DEM_CONTACT_LAMMPS, 2000, steps_v[s], NULL, &cm[r]);
            tl[r] = have_lmp ? time_lammps(lmp, input, N, steps_l[s], &cl[r]) : -1;
            t2[r] = time_vibro(N, 2, 0, VB_DEM_CONTACT_VIBRO, 2000, steps_v[s], NULL, &c2[r]);
        }
        double m1 = median(t1, reps), m2 = median(t2, reps), ml = have_lmp ? median(tl, reps) : -1;
        double mm = median(tm, reps), qm = median(cm, reps);
        double q1 = median(c1, reps), q2 = median(c2, reps), ql = have_lmp ? median(cl, reps) : NAN;
        double gv = (double)N * (double)steps_v[s], gl = (double)N * (double)steps_l[s];
        double r1 = gv / m1, r2 = gv / m2;
        if (N == 1000) step_us_1000 = m1 / (double)steps_v[s] * 1e6;
        double rl = ml > 0 ? gl / ml : NAN;
        double load = NAN;
        if (getloadavg(&load, 1) != 1) load = NAN;
        len += (size_t)snprintf(out + len, sizeof out - len, "lammps,%ld,1,%ld,%.4g,%.4g,1,,%.4g,%.4g,1,%.2f\n", N,
                                steps_l[s], ml, rl, ql, gl / ql, load);
        len += (size_t)snprintf(out + len, sizeof out - len, "vibro,%ld,1,%ld,%.4g,%.4g,%.3f,1,%.4g,%.4g,%.3f,%.2f\n", N,
                                steps_v[s], m1, r1, r1 / rl, q1, gv / q1, (gv / q1) / (gl / ql), load);
        /* the LAMMPS contact mode (dem.contact = "lammps"), one thread; ratio_vs_1thread: its
         * speed over the default mode's, measured interleaved with it */
        len += (size_t)snprintf(out + len, sizeof out - len, "vibro-lammps-mode,%ld,1,%ld,%.4g,%.4g,%.3f,%.3f,%.4g,%.4g,%.3f,%.2f\n",
                                N, steps_v[s], mm, gv / mm, (gv / mm) / rl, m1 / mm, qm, gv / qm, (gv / qm) / (gl / ql), load);
        len += (size_t)snprintf(out + len, sizeof out - len, "vibro,%ld,2,%ld,%.4g,%.4g,%.3f,%.3f,%.4g,%.4g,%.3f,%.2f\n",
                                N, steps_v[s], m2, r2, r2 / rl, r2 / r1, q2, gv / q2, (gv / q2) / (gl / ql), load);
        fprintf(stderr, "bench_dem: N = %ld: dt = %.4g s (%ld steps per period), vibro %.3g (1 thread), %.3g (2 threads), "
                        "LAMMPS %.3g grain-steps/s\n",
                N, info.dt_s, info.steps_per_period, r1, r2, rl);
    }
    /* Free-flight skipping (dem.skip = true) at N = 1000 and 20000, phi = 0.1 / 0.3 / 0.5: effective
     * grain-steps per second (N x the stepped engine's steps over the wall time) beside the
     * stepped engine and LAMMPS on the same cell, interleaved. The skipping run starts from the
     * same state, leaves the hot start for `warm` periods untimed (10, 4 at N = 20000; 50 at
     * phi = 0.1: absorbing), then runs `per` periods
     * stopped every 1/32 period (as a run's observables stop it). Columns reused: steps = the
     * stepped-engine steps of the timed window; ratio_vs_1thread = speed over the stepped engine
     * (one thread). Extra row "skip-cost": steps = grain-steps taken per grain per period (of
     * 45 008), wall_s = flights begun per grain per period, grain_steps_per_s = the scheduler's
     * CPU time per flight, s (the skipping run's CPU time less its grain-steps at the stepped
     * engine's CPU cost per grain-step, over its flights), cpu_s = T at the end. At N = 20000,
     * phi = 0.3 a
     * 2-thread skipping run joins the interleaved runs (the two halves of the cell step side by
     * side while no border grain is active, and the team shares the neighbour-list builds): row
     * "vibro-skip-phi0.3" with threads = 2, ratio_vs_1thread = its speed over the 1-thread
     * skipping run's (both medians of the same repetitions). */
    {
        const double phis[6] = {0.1, 0.3, 0.5, 0.3, 0.1, 0.5};
        const long Ns[6] = {1000, 1000, 1000, 20000, 20000, 20000};
        for (int f = 0; f < 6; f++) {
            const long N = Ns[f];
            const int big = N > 1000;
            /* phi = 0.1 is warmed up into its absorbing state (T < dem.T_absorb = 1e-6 from
             * t ~ 45 periods at seed 2385; no collision after t ~ 40) */
            const double warm = quick ? 2.0 : (phis[f] < 0.2 ? 50.0 : (big ? 4.0 : 10.0));
            const int two = big && phis[f] == 0.3; /* the 2-thread skipping row */
            const double per = quick ? 1.0 : (big ? 1.0 : 4.0);
            const long steps_v1 = quick || big ? 10000 : 40000, steps_l1 = quick ? 5000 / (big ? 5 : 1) : (big ? 2000 : 20000);
            double ts[20], tv[20], tl[20], cs[20], cv[20], cl[20], spg[20], fpg[20], Tend[20];
            double t2[20], c2[20], sf[20], d0, d1, d2;
            long rd[20];
            bench_phi = phis[f];
            long spp = 0;
            for (int r = 0; r < reps; r++) {
                ts[r] = time_skip(N, 1, phis[f], warm, per, &spg[r], &fpg[r], &Tend[r], &cs[r], NULL, NULL);
                if (two) t2[r] = time_skip(N, 2, phis[f], warm, per, &d0, &d1, &d2, &c2[r], &sf[r], &rd[r]);
                vb_dem_info info;
                tv[r] = time_vibro(N, 1, 0, VB_DEM_CONTACT_VIBRO, 2000, steps_v1, &info, &cv[r]);
                spp = info.steps_per_period;
                tl[r] = have_lmp ? time_lammps(lmp, input, N, steps_l1, &cl[r]) : -1;
            }
            double msk = median(ts, reps), mv = median(tv, reps), ml = have_lmp ? median(tl, reps) : -1;
            double qs = median(cs, reps), qv = median(cv, reps), ql = have_lmp ? median(cl, reps) : NAN;
            double ms = median(spg, reps), mf = median(fpg, reps), mT = median(Tend, reps);
            double ge = (double)N * (double)spp * per; /* effective grain-steps of the timed window */
            double gv = (double)N * (double)steps_v1, gl = (double)N * (double)steps_l1;
            double rs = ge / msk, rv = gv / mv, rl = ml > 0 ? gl / ml : NAN;
            double load = NAN;
            if (getloadavg(&load, 1) != 1) load = NAN;
            /* the scheduler's cost per flight: the CPU time the run took beyond its grain-steps at
             * the stepped engine's CPU cost per grain-step (CPU, not wall: the other jobs of a
             * shared machine change it less) */
            double step_cost = qv / gv, sched = (qs - ms * (double)N * per * step_cost) / (mf * (double)N * per);
            len += (size_t)snprintf(out + len, sizeof out - len, "lammps-phi%.1f,%ld,1,%ld,%.4g,%.4g,1,,%.4g,%.4g,1,%.2f\n",
                                    phis[f], N, steps_l1, ml, rl, ql, gl / ql, load);
            len += (size_t)snprintf(out + len, sizeof out - len, "vibro-phi%.1f,%ld,1,%ld,%.4g,%.4g,%.3f,1,%.4g,%.4g,%.3f,%.2f\n",
                                    phis[f], N, steps_v1, mv, rv, rv / rl, qv, gv / qv, (gv / qv) / (gl / ql), load);
            len += (size_t)snprintf(out + len, sizeof out - len,
                                    "vibro-skip-phi%.1f,%ld,1,%ld,%.4g,%.4g,%.3f,%.3f,%.4g,%.4g,%.3f,%.2f\n", phis[f], N,
                                    (long)(spp * per), msk, rs, rs / rl, rs / rv, qs, ge / qs, (ge / qs) / (gl / ql), load);
            len += (size_t)snprintf(out + len, sizeof out - len, "skip-cost-phi%.1f,%ld,1,%.1f,%.4g,%.4g,,,%.4g,,,%.2f\n",
                                    phis[f], N, ms, mf, sched, mT, load);
            if (two) {
                double m2 = median(t2, reps), q2 = median(c2, reps), r2 = ge / m2;
                len += (size_t)snprintf(out + len, sizeof out - len,
                                        "vibro-skip-phi%.1f,%ld,2,%ld,%.4g,%.4g,%.3f,%.3f,%.4g,%.4g,%.3f,%.2f\n", phis[f],
                                        N, (long)(spp * per), m2, r2, r2 / rl, msk / m2, q2, ge / q2, (ge / q2) / (gl / ql),
                                        load);
                long nrd = 0;
                for (int r = 0; r < reps; r++) nrd += rd[r];
                fprintf(stderr, "bench_dem: phi = %.1f, N = %ld: skipping on 2 threads %.3g effective grain-steps/s = %.2fx "
                                "1 thread (CPU %.3g s against %.3g s); %.0f %% of the steps split, %ld chunks redone in %d "
                                "runs\n",
                        phis[f], N, r2, msk / m2, q2, qs, 100 * median(sf, reps), nrd, reps);
            }
            fprintf(stderr,
                    "bench_dem: phi = %.1f, N = %ld: skipping %.3g effective grain-steps/s = %.1fx LAMMPS (%.3g), %.1fx the "
                    "stepped engine (%.3g); %.1f steps and %.2f flights per grain per period, %.2g s per flight; T = %.3g\n",
                    phis[f], N, rs, rs / rl, rl, rs / rv, rv, ms, mf, sched, mT);
        }
        bench_phi = 0.3;
    }
    if (skip_only) {
        fputs(out, stdout);
        if (csv) {
            FILE *o = fopen(csv, "w");
            if (!o) return 1;
            fputs(out, o);
            fclose(o);
        }
        return 0;
    }
    /* The soft material of the run-time-versus-error study (E = 1e8 Pa, a documented speed
     * option): 23x fewer steps per period, so grains cross the skin within ~40 steps and the
     * neighbour-list build, shared by the threads, is a fifth of the work. vibro only. */
    {
        const long N = 20000, steps = quick ? 4000 : 20000;
        double t1[20], t2[20], c1[20], c2[20];
        for (int r = 0; r < reps; r++) {
            t1[r] = time_vibro(N, 1, 1e8, VB_DEM_CONTACT_VIBRO, 2000, steps, NULL, &c1[r]);
            t2[r] = time_vibro(N, 2, 1e8, VB_DEM_CONTACT_VIBRO, 2000, steps, NULL, &c2[r]);
        }
        double m1 = median(t1, reps), m2 = median(t2, reps), q1 = median(c1, reps), q2 = median(c2, reps);
        double gv = (double)N * (double)steps, load = NAN;
        if (getloadavg(&load, 1) != 1) load = NAN;
        len += (size_t)snprintf(out + len, sizeof out - len, "vibro-E1e8,%ld,1,%ld,%.4g,%.4g,,1,%.4g,%.4g,,%.2f\n", N,
                                steps, m1, gv / m1, q1, gv / q1, load);
        len += (size_t)snprintf(out + len, sizeof out - len, "vibro-E1e8,%ld,2,%ld,%.4g,%.4g,,%.3f,%.4g,%.4g,,%.2f\n",
                                N, steps, m2, gv / m2, m1 / m2, q2, gv / q2, load);
    }
    /* the core-to-core round trip, and what it allows at N = 1000: with one step of t1 on one
     * thread, two threads need at least t1 / 2 plus one one-way transfer per step (a perfect
     * pipeline), t1 / 2 + 2 round trips with two barriers per step */
    {
        double rt[20];
        for (int r = 0; r < reps; r++) rt[r] = pingpong_ns(quick ? 200000 : 1000000);
        double m = median(rt, reps), load = NAN;
        if (getloadavg(&load, 1) != 1) load = NAN;
        len += (size_t)snprintf(out + len, sizeof out - len, "core-to-core,,2,%ld,%.4g,,,,,,,%.2f\n",
                                quick ? 200000L : 1000000L, 1e-9 * m, load);
        fprintf(stderr,
                "bench_dem: core-to-core round trip %.0f ns: at N = 1000 (%.2f us per step on one thread) two threads "
                "reach at most %.2fx (one transfer per step) or %.2fx (two barriers per step)\n",
                m, step_us_1000, step_us_1000 / (0.5 * step_us_1000 + 0.5e-3 * m),
                step_us_1000 / (0.5 * step_us_1000 + 2e-3 * m));
    }
    fputs(out, stdout);
    if (csv) {
        FILE *o = fopen(csv, "w");
        if (!o) {
            fprintf(stderr, "bench_dem: cannot write %s\n", csv);
            return 1;
        }
        fputs(out, o);
        fclose(o);
    }
    return 0;
}
