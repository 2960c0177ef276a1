/* Accuracy study of the DEM engine for one or two grains (a benchmark program, not a test;
 * driven by tools/accuracy/run.sh). For every time step dt = t_c / n (t_c the Hertz contact time
 * at v_tc = 2 pi 0.105 sigma f, the default drive's peak plate speed) and Young's modulus E:
 *
 *   impact
 *       A head-on impact (grain-plate and grain-grain, no friction, no gravity, A = 0) at
 *       several speeds, for e = 1 and e = 0.9: the measured restitution against the requested e
 *       (in continuous time the Tsuji form d^(1/4) makes e independent of the speed) and the
 *       contact time (gap crossings interpolated linearly between steps) against the Hertz
 *       contact time of the continuous model, computed here independently: e = 1 in closed
 *       form, e < 1 by integrating u'' = -u^(3/2) - c u^(1/4) u' (force >= 0) with RK4 at step
 *       1e-5 and bisecting c for e.
 *       CSV: E,n,pair,v,e_target,e_meas,tc_meas_s,tc_ref_s,rel_err_e,rel_err_tc,steps_per_contact
 *
 *   traj A H PERIODS FROM
 *       One grain on the vibrating plates (gap H, amplitude A, the default steel, friction and
 *       gravity), started at mid-gap with vx = 0.2385 sigma f, run for PERIODS periods: the
 *       largest distance of z(t) and vx(t), sampled every 1/32 period from t = FROM on (samples in
 *       flight only: TRAJ_GAP_MIN from either plate), from the
 *       run with the smallest dt at the same E (err_dt) and from the smallest dt at 200 GPa
 *       (err_E). FROM = 0 measures the trajectory from the start (short horizons: a chaotic orbit
 *       amplifies any difference); FROM near PERIODS on a stable periodic orbit measures how far
 *       dt and E move the attractor itself.
 *       CSV: A,h,from,periods,E,n,steps_per_period,max_dz_dt,max_dvx_dt,max_dz_E,max_dvx_E,cpu_s
 *
 *   skip REPS
 *       The run time of free-flight skipping (dem.skip) at every (E, n) of the observables study,
 *       on its T_ss point (N = 1000, phi = 0.5, h = 1.88, A = 0.105, v0 = 1, seed 7, one thread):
 *       the stepped and the skipping engine interleaved, each 1 period untimed then 1 period
 *       stopped every 1/32 period (as a run's observables stop it), CPU seconds, median of REPS.
 *       Skipping gives the stepped engine's numbers bit for bit, so only the time changes; the
 *       ratio skip / stepped scales the study's cost model (tools/accuracy/analyze.py). Settings
 *       under VB_DEM_SKIP_MIN_STEPS steps per period are stepped either way (skip_used = 0).
 *       CSV: E,n,steps_per_period,skip_used,stepped_cpu_s,skip_cpu_s,skip_over_stepped,steps_per_grain_period
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vibro/dem.h"
#include "bench_common.h"

static const double E_LIST[] = {200e9, 20e9, 2e9, 200e6, 20e6};
static const double N_LIST[] = {10, 15, 20, 30, 60, 120, 240}; /* 240: the reference */
enum { NE = 5, NN = 7 };

/* Step of the continuous reference integration, in t0 = d0 / v: RK4 error far below 1e-8. */
#define REF_STEP 1e-5
/* Samples closer than this to a plate (sigma) are left out of the trajectory comparison. */
#define TRAJ_GAP_MIN 0.05
/* The default drive's peak plate speed 2 pi A at A = 0.105 sigma, sigma f. */
#define V_TC (2.0 * M_PI * 0.105)

/* Continuous Tsuji-Hertz impact u'' = -max(0, u^(3/2) + c u^(1/4) u'), u(0) = 0, u'(0) = 1:
 * restitution and dimensionless contact time (RK4, linear interpolation of the exit). */
static void ref_impact(double c, double *e, double *tau) {
    double u = 0, w = 1, t = 0, h = REF_STEP;
#define ACC(uu, ww) ((uu) > 0 ? -fmax(0.0, (uu) * sqrt(uu) + c * sqrt(sqrt(uu)) * (ww)) : 0.0)
    for (;;) {
        double k1u = w, k1w = ACC(u, w);
        double k2u = w + 0.5 * h * k1w, k2w = ACC(u + 0.5 * h * k1u, w + 0.5 * h * k1w);
        double k3u = w + 0.5 * h * k2w, k3w = ACC(u + 0.5 * h * k2u, w + 0.5 * h * k2w);
        double k4u = w + h * k3w, k4w = ACC(u + h * k3u, w + h * k3w);
        double un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u);
        double wn = w + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w);
        if (t > 0 && un <= 0) {
            double f = u / (u - un);
            *tau = t + f * h;
            *e = -(w + f * (wn - w));
            return;
        }
        u = un;
        w = wn;
        t += h;
    }
#undef ACC
}

/* Damping c of the continuous model for restitution e (bisection; e decreases with c). */
static double ref_damping(double e) {
    double lo = 0, hi = 2, er, tau;
    if (e >= 1) return 0;
    for (int it = 0; it < 45; it++) {
        double mid = 0.5 * (lo + hi);
        ref_impact(mid, &er, &tau);
        if (er > e)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

static vb_dem_params base_params(double E, double n) {
    vb_dem_params p = vb_dem_params_default();
    p.E = E;
    p.dt_per_tc = n;
    p.v_tc = V_TC;
    p.threads = 1;
    /* the default guard (0.02 sigma) stops the softest grains at the drive's fastest impacts
     * (the Hertz overlap grows as E^(-2/5)); raise it to its maximum below 2 GPa */
    if (E < 2e9) p.max_overlap = 0.2;
    return p;
}

/* One engine impact; returns 0 on success. */
static int engine_impact(double E, double n, int plate, double v, double e, double *e_meas, double *tc_s,
                         double *steps) {
    vb_dem_params p = base_params(E, n);
    p.N = plate ? 1 : 2;
    p.phi = 0.01;
    p.h = 1.5;
    p.A = 0;
    p.g = 0;
    p.mu_gg = p.mu_gw = 0;
    p.e_gg = p.e_gw = e;
    p.v0 = 0;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
        return 1;
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    double dt = info.dt;
    /* start 2.385 steps of flight from contact, so where the first contact step falls is not special */
    double gap0 = 2.385 * v * dt;
    vb_dem_grain a = {4.31, 4.27, 0.75, 0, 0, 0, 0, 0, 0}, b = a;
    if (plate) {
        a.z = 0.5 + gap0;
        a.vz = -v;
    } else {
        b.x = a.x + 1.0 + gap0;
        a.vx = 0.5 * v;
        b.vx = -0.5 * v;
    }
    if (vb_dem_set_grain(w, 0, &a, &err) != VB_OK || (!plate && vb_dem_set_grain(w, 1, &b, &err) != VB_OK)) {
        fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
        vb_dem_destroy(w);
        return 1;
    }
    double d_prev = -gap0, t_in = NAN, t_out = NAN;
    long in_steps = 0;
    for (long k = 1; k < 100000000L; k++) {
        if (vb_dem_step(w, 1, &err) != VB_OK) {
            fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
            vb_dem_destroy(w);
            return 1;
        }
        vb_dem_get_grain(w, 0, &a);
        double d;
        if (plate) {
            d = 0.5 - a.z;
        } else {
            vb_dem_get_grain(w, 1, &b);
            d = 1.0 - (b.x - a.x);
        }
        if (d > 0) in_steps++;
        if (d > 0 && d_prev <= 0 && isnan(t_in)) t_in = dt * ((double)(k - 1) + (-d_prev) / (d - d_prev));
        if (d <= 0 && d_prev > 0) {
            t_out = dt * ((double)(k - 1) + d_prev / (d_prev - d));
            break;
        }
        d_prev = d;
    }
    *e_meas = plate ? a.vz / v : (b.vx - a.vx) / v;
    *tc_s = (t_out - t_in) / p.f;
    *steps = (double)in_steps;
    vb_dem_destroy(w);
    return 0;
}

static int mode_impact(void) {
    const double vs[] = {0.2385, V_TC, 2.385};
    const double es[] = {1.0, 0.9};
    double ctau[2], cdamp[2];
    for (int ie = 0; ie < 2; ie++) {
        cdamp[ie] = ref_damping(es[ie]);
        double er;
        ref_impact(cdamp[ie], &er, &ctau[ie]);
    }
    vb_dem_params d = vb_dem_params_default();
    printf("E,n,pair,v,e_target,e_meas,tc_meas_s,tc_ref_s,rel_err_e,rel_err_tc,steps_per_contact\n");
    for (int iE = 0; iE < NE; iE++)
        for (int in = 0; in < NN; in++)
            for (int plate = 1; plate >= 0; plate--)
                for (int iv = 0; iv < 3; iv++)
                    for (int ie = 0; ie < 2; ie++) {
                        double E = E_LIST[iE];
                        /* reduced units as the engine's: sigma, 1/f, m */
                        double stress = d.m * d.f * d.f / d.sigma;
                        double Estar = E / (2.0 * (1.0 - d.nu * d.nu)) / stress;
                        double Rs = plate ? 0.5 : 0.25, ms = plate ? 1.0 : 0.5;
                        double K = 4.0 / 3.0 * Estar * sqrt(Rs);
                        double v = vs[iv];
                        double d0 = pow(ms * v * v / K, 0.4);
                        double tc_ref = ctau[ie] * d0 / v / d.f;
                        double em, tc, st;
                        if (engine_impact(E, N_LIST[in], plate, v, es[ie], &em, &tc, &st)) return 1;
                        printf("%g,%g,%s,%.4f,%g,%.10f,%.6e,%.6e,%.3e,%.3e,%g\n", E, N_LIST[in], plate ? "plate" : "grain", v,
                               es[ie], em, tc, tc_ref, em / es[ie] - 1, tc / tc_ref - 1, st);
                    }
    return 0;
}

typedef struct traj {
    double *z, *vx, *gap; /* gap: distance to the nearer plate, sigma */
    long spp;
    double cpu;
} traj;

static int run_traj(double E, double n, double A, double h, int periods, traj *out) {
    vb_dem_params p = base_params(E, n);
    p.N = 1;
    p.phi = 0.01;
    p.A = A;
    p.h = h;
    p.v0 = 0;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
        return 1;
    }
    vb_dem_grain g = {4.31, 4.27, 0.5 * h, 0.2385, 0, 0, 0, 0, 0};
    if (vb_dem_set_grain(w, 0, &g, &err) != VB_OK) {
        fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
        vb_dem_destroy(w);
        return 1;
    }
    int ns = 32 * periods;
    out->z = malloc((size_t)ns * sizeof(double));
    out->vx = malloc((size_t)ns * sizeof(double));
    out->gap = malloc((size_t)ns * sizeof(double));
    out->spp = vb_dem_steps_per_period(w);
    double c0 = cpu_seconds();
    for (int k = 0; k < ns; k++) {
        if (vb_dem_run_until(w, (double)(k + 1) / 32.0, &err) != VB_OK) {
            fprintf(stderr, "bench_accuracy_dem: %s\n", err.msg);
            vb_dem_destroy(w);
            return 1;
        }
        /* run_until stops at the first step at or after the sample time: move the sample back
         * to it along the current velocity (an offset below dt, so the remainder is O(dt^2)) */
        vb_dem_get_grain(w, 0, &g);
        double lag = vb_dem_time(w) - (double)(k + 1) / 32.0;
        out->z[k] = g.z - g.vz * lag;
        out->vx[k] = g.vx;
        double fl = A * sin(2.0 * M_PI * (double)(k + 1) / 32.0);
        out->gap[k] = fmin(out->z[k] - fl - 0.5, fl + h - 0.5 - out->z[k]);
    }
    out->cpu = cpu_seconds() - c0;
    vb_dem_destroy(w);
    return 0;
}

static void traj_diff(const traj *a, const traj *b, int k0, int ns, double *dz, double *dvx) {
    double mz = 0, mv = 0;
    for (int k = k0; k < ns; k++) {
        /* a sample inside or next to a plate contact compares a grain before its impact with
         * one after it (the impact time itself moves with dt): compare flights only */
        if (a->gap[k] < TRAJ_GAP_MIN || b->gap[k] < TRAJ_GAP_MIN) continue;
        mz = fmax(mz, fabs(a->z[k] - b->z[k]));
        mv = fmax(mv, fabs(a->vx[k] - b->vx[k]));
    }
    *dz = mz;
    *dvx = mv;
}

static int mode_traj(double A, double h, int periods, double from) {
    static traj tr[NE][NN];
    for (int iE = 0; iE < NE; iE++)
        for (int in = 0; in < NN; in++)
            if (run_traj(E_LIST[iE], N_LIST[in], A, h, periods, &tr[iE][in])) return 1;
    int ns = 32 * periods, k0 = (int)floor(32 * from);
    printf("A,h,from,periods,E,n,steps_per_period,max_dz_dt,max_dvx_dt,max_dz_E,max_dvx_E,cpu_s\n");
    for (int iE = 0; iE < NE; iE++)
        for (int in = 0; in < NN; in++) {
            double dz, dv, dzE, dvE;
            traj_diff(&tr[iE][in], &tr[iE][NN - 1], k0, ns, &dz, &dv);
            traj_diff(&tr[iE][in], &tr[0][NN - 1], k0, ns, &dzE, &dvE);
            printf("%g,%g,%g,%d,%g,%g,%ld,%.4e,%.4e,%.4e,%.4e,%.4f\n", A, h, from, periods, E_LIST[iE], N_LIST[in],
                   tr[iE][in].spp, dz, dv, dzE,
                   dvE, tr[iE][in].cpu);
        }
    for (int iE = 0; iE < NE; iE++)
        for (int in = 0; in < NN; in++) {
            free(tr[iE][in].z);
            free(tr[iE][in].vx);
            free(tr[iE][in].gap);
        }
    return 0;
}

/* One T_ss-point run of the skip mode: CPU seconds of the timed period; -1 when the engine refuses
 * the setting. */
static double skip_run(double E, double n, int skip, long *spp, int *used, double *steps_pg) {
    vb_dem_params p = base_params(E, n);
    p.N = 1000;
    p.phi = 0.5;
    p.h = 1.88;
    p.A = 0.105;
    p.v0 = 1.0;
    p.seed = 7;
    p.skip = skip;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_dem: E = %g, n = %g: %s\n", E, n, err.msg);
        return -1;
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    *spp = info.steps_per_period;
    *used = info.skip;
    double t = -1;
    if (vb_dem_run_until(w, 1.0, &err) == VB_OK) {
        vb_dem_counts c0, c1;
        vb_dem_get_counts(w, &c0);
        double q0 = cpu_seconds();
        int ok = 1;
        for (int k = 1; k <= 32 && ok; k++) ok = vb_dem_run_until(w, 1.0 + k / 32.0, &err) == VB_OK;
        if (ok) {
            t = cpu_seconds() - q0;
            vb_dem_get_counts(w, &c1);
            *steps_pg = (double)(c1.grain_steps - c0.grain_steps) / 1000.0;
        }
    }
    if (t < 0) fprintf(stderr, "bench_accuracy_dem: E = %g, n = %g: %s\n", E, n, err.msg);
    vb_dem_destroy(w);
    return t;
}

static int cmp_dbl(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int mode_skip(int reps) {
    /* the (E, n) settings of tools/accuracy/dem_obs.sh full */
    static const double stiff_n[] = {10, 15, 20, 30, 60, 120}, soft_n[] = {10, 30, 120};
    if (reps < 1 || reps > 15) reps = 3;
    printf("E,n,steps_per_period,skip_used,stepped_cpu_s,skip_cpu_s,skip_over_stepped,steps_per_grain_period\n");
    for (int iE = 0; iE < NE; iE++) {
        const double E = E_LIST[iE];
        const double *ns = iE == 0 ? stiff_n : soft_n;
        const int nn = iE == 0 ? 6 : 3;
        for (int in = 0; in < nn; in++) {
            double ts[15], tk[15], sg[15], dummy;
            long spp = 0;
            int used = 0, du, bad = 0;
            for (int r = 0; r < reps && !bad; r++) {
                ts[r] = skip_run(E, ns[in], 0, &spp, &du, &dummy);
                tk[r] = skip_run(E, ns[in], 1, &spp, &used, &sg[r]);
                bad = ts[r] < 0 || tk[r] < 0;
            }
            if (bad) continue;
            qsort(ts, (size_t)reps, sizeof *ts, cmp_dbl);
            qsort(tk, (size_t)reps, sizeof *tk, cmp_dbl);
            qsort(sg, (size_t)reps, sizeof *sg, cmp_dbl);
            double ms = ts[reps / 2], mk = tk[reps / 2];
            printf("%g,%g,%ld,%d,%.4g,%.4g,%.4f,%.1f\n", E, ns[in], spp, used, ms, mk, mk / ms, sg[reps / 2]);
            fflush(stdout);
        }
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc >= 2 && strcmp(argv[1], "skip") == 0) return mode_skip(argc >= 3 ? atoi(argv[2]) : 3);
    if (argc >= 2 && strcmp(argv[1], "impact") == 0) return mode_impact();
    if (argc >= 6 && strcmp(argv[1], "traj") == 0)
        return mode_traj(atof(argv[2]), atof(argv[3]), atoi(argv[4]), atof(argv[5]));
    fprintf(stderr, "usage: bench_accuracy_dem impact\n       bench_accuracy_dem traj A H PERIODS FROM\n       "
                    "bench_accuracy_dem skip [REPS]\n");
    return 2;
}
