/* Accuracy study of the coarse-grained event-driven engine (a benchmark program, not a test;
 * driven by tools/accuracy/run.sh). The engine is exact to round-off, so what limits it is:
 *
 *   drift N PHI MAXCOLL SEED
 *       Elastic disks (alpha = 1, Delta = gamma = 0): relative energy drift, total momentum and
 *       the largest overlap at every half decade of collisions up to MAXCOLL. The energy is summed
 *       from the exact velocities of vb_cg_fill_frame (not the engine's running sum, which is
 *       reported separately as "S_drift"). CSV: collisions,t,wall_s,cpu_s,e_drift,S_drift,p_abs,max_overlap
 *
 *   tss N PHI TAU_S DURATION SEED [SAMPLE_DT]
 *       The paper's Fig. 3 model (alpha 0.95, Delta 0.025, gamma 0.01): T(t) sampled as the
 *       mean over each SAMPLE_DT (default 1 tau-hat); the transient is cut by MSER-5 on the whole
 *       run; the rest is cut into non-overlapping windows of length D = 25, 50, 100, ... and the
 *       scatter of the window means gives the true one-run relative error at length D, next to
 *       the mean block-averaging estimate of a single window. Also the kinetic theory's T_ss.
 *       CSV: N,phi,tau_s,D,n_windows,T_ss,rel_err_scatter,rel_err_block,T_theory,coll_per_tau,wall_per_tau
 *
 *   phic N PHI DURATION SEED
 *       tau_s = inf near the mean-free-path phi_c: absorbing or not at DURATION, the time of the
 *       last collision, and the mean T over the second half of the run.
 *       CSV: N,phi,seed,duration,absorbing,t_absorbing,T_late,collisions,wall_s
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vibro/cg.h"
#include "vibro/stats.h"
#include "vibro/theory.h"
#include "bench_common.h"

static void frame_sums(const vb_frame *f, double *e, double *px, double *py) {
    double se = 0, sx = 0, sy = 0;
    for (size_t i = 0; i < f->n; i++) {
        se += 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
        sx += f->vx[i];
        sy += f->vy[i];
    }
    *e = se;
    *px = sx;
    *py = sy;
}

static int mode_drift(long N, double phi, double max_coll, unsigned long seed) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    bench_cg_elastic(&p);
    p.T0 = 1.2385;
    p.seed = seed;
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
        return 1;
    }
    vb_frame *f = vb_frame_create((size_t)N);
    vb_cg_fill_frame(w, f);
    double e0, px, py;
    frame_sums(f, &e0, &px, &py);
    double S0 = vb_cg_temperature(w) * (double)N;
    double v_rms = sqrt(2.0 * e0 / (double)N);
    double om = vb_cg_enskog_frequency(phi, p.T0);
    /* collisions per unit time of the whole system: N omega / 2 */
    double rate = 0.5 * (double)N * om;
    printf("collisions,t,wall_s,cpu_s,e_drift,S_drift,p_abs,max_overlap\n");
    double w0 = vb_wall_time(), c0 = cpu_seconds();
    double t = 0;
    /* checkpoints at 1e5 collisions times every half decade */
    for (int k = 0;; k++) {
        double next = 1e5 * pow(10.0, 0.5 * k);
        if (next > max_coll * (1 + 1e-9)) break;
        while ((double)vb_cg_collisions(w) < next) {
            double need = next - (double)vb_cg_collisions(w);
            t += fmax(need / rate, 1e-3 / om);
            if (vb_cg_run_until(w, t, &err) != VB_OK) {
                fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
                return 1;
            }
        }
        vb_cg_fill_frame(w, f);
        double e;
        frame_sums(f, &e, &px, &py);
        double S = vb_cg_temperature(w) * (double)N;
        printf("%llu,%.10g,%.4f,%.4f,%.6e,%.6e,%.6e,%.6e\n", (unsigned long long)vb_cg_collisions(w), t,
               vb_wall_time() - w0, cpu_seconds() - c0, e / e0 - 1, S / S0 - 1, hypot(px, py) / (v_rms * sqrt((double)N)),
               vb_cg_max_overlap(w));
        fflush(stdout);
    }
    vb_frame_destroy(f);
    vb_cg_destroy(w);
    return 0;
}

static vb_cg_params fig3_params(long N, double phi, double tau_s, unsigned long seed) {
    vb_cg_params p = vb_cg_params_default();
    p.N = N;
    p.phi = phi;
    p.alpha = 0.95;
    p.delta = 0.025;
    p.gamma = 0.01;
    p.tau_s = tau_s;
    p.T0 = 0.01;
    p.last_coll = 0;
    p.seed = seed;
    return p;
}

/* Largest stable positive stationary temperature of the kinetic theory at phi (NaN if none). */
static double theory_T(double phi, double tau_s) {
    vb_theory_params tp = vb_theory_params_default();
    tp.tau_s = tau_s;
    vb_err err;
    vb_theory *th = vb_theory_create(&tp, &err);
    if (!th) return NAN;
    vb_theory_point pt;
    double T = NAN;
    if (vb_theory_roots(th, phi, &pt, &err) == VB_OK)
        for (int k = pt.n - 1; k >= 1; k--)
            if (pt.roots[k].stability == VB_THEORY_STABLE) {
                T = pt.roots[k].T;
                break;
            }
    vb_theory_destroy(th);
    return T;
}

static int mode_tss(long N, double phi, double tau_s, double duration, unsigned long seed, double sdt) {
    vb_cg_params p = fig3_params(N, phi, tau_s, seed);
    vb_err err;
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
        return 1;
    }
    size_t n = (size_t)floor(duration / sdt + 1e-9);
    double *ts = malloc(n * sizeof *ts), *ys = malloc(n * sizeof *ys);
    if (!ts || !ys) return 1;
    double w0 = vb_wall_time();
    for (size_t k = 0; k < n; k++) {
        vb_cg_reset_averages(w);
        if (vb_cg_run_until(w, (double)(k + 1) * sdt, &err) != VB_OK) {
            fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
            return 1;
        }
        ts[k] = (double)k * sdt;
        ys[k] = vb_cg_mean_temperature(w);
    }
    double wall = vb_wall_time() - w0;
    vb_steady all;
    vb_steady_state(ts, ys, n, -1, &all);
    double Tth = theory_T(phi, tau_s);
    size_t k0 = (size_t)ceil(all.t_start / sdt - 1e-9);
    size_t m = n - k0;
    printf("N,phi,tau_s,D,n_windows,T_ss,rel_err_scatter,rel_err_block,T_theory,coll_per_tau,wall_per_tau\n");
    for (double D = 25; D * 4 <= (double)m * sdt + 1e-9; D *= 2) {
        size_t len = (size_t)llround(D / sdt), nw = m / len;
        double s1 = 0, s2 = 0, sb = 0;
        int nb = 0;
        for (size_t j = 0; j < nw; j++) {
            const double *y = ys + k0 + j * len;
            double mu = 0;
            for (size_t i = 0; i < len; i++) mu += y[i];
            mu /= (double)len;
            s1 += mu;
            s2 += mu * mu;
            vb_steady st;
            vb_steady_state(ts + k0 + j * len, y, len, 0, &st);
            if (st.ok && st.mean > 0) {
                sb += st.err / st.mean;
                nb++;
            }
        }
        double mean = s1 / (double)nw;
        double var = (s2 - (double)nw * mean * mean) / (double)(nw - 1);
        printf("%ld,%.4f,%g,%g,%zu,%.8g,%.4e,%.4e,%.8g,%.6g,%.4e\n", N, phi, tau_s, D, nw, all.mean,
               sqrt(fmax(var, 0)) / mean, nb ? sb / nb : NAN, Tth, (double)vb_cg_collisions(w) / duration,
               wall / duration);
    }
    fprintf(stderr, "tss N=%ld phi=%g tau_s=%g: T_ss = %.6g +- %.2g (transient %.0f), theory %.6g, %.3g coll/s\n", N,
            phi, tau_s, all.mean, all.err, all.t_start, Tth, (double)vb_cg_collisions(w) / wall);
    free(ts);
    free(ys);
    vb_cg_destroy(w);
    return 0;
}

static int mode_phic(long N, double phi, double duration, unsigned long seed) {
    vb_cg_params p = fig3_params(N, phi, INFINITY, seed);
    vb_err err;
    double w0 = vb_wall_time();
    vb_cg *w = vb_cg_create(&p, &err);
    if (!w) {
        fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
        return 1;
    }
    int st = vb_cg_run_until(w, 0.5 * duration, &err);
    vb_cg_reset_averages(w);
    if (st == VB_OK) st = vb_cg_run_until(w, duration, &err);
    if (st != VB_OK) {
        fprintf(stderr, "bench_accuracy_cg: %s\n", err.msg);
        return 1;
    }
    double t_abs = NAN;
    int ab = vb_cg_absorbing(w, &t_abs);
    printf("N,phi,seed,duration,absorbing,t_absorbing,T_late,collisions,wall_s\n");
    printf("%ld,%.4f,%lu,%g,%d,%.6g,%.6e,%llu,%.3f\n", N, phi, seed, duration, ab, ab ? t_abs : NAN,
           vb_cg_mean_temperature(w), (unsigned long long)vb_cg_collisions(w), vb_wall_time() - w0);
    vb_cg_destroy(w);
    return 0;
}

static double tau_arg(const char *s) { return strcmp(s, "inf") == 0 ? INFINITY : atof(s); }

int main(int argc, char **argv) {
    if (argc >= 6 && strcmp(argv[1], "drift") == 0)
        return mode_drift(atol(argv[2]), atof(argv[3]), atof(argv[4]), strtoul(argv[5], NULL, 10));
    if (argc >= 7 && strcmp(argv[1], "tss") == 0)
        return mode_tss(atol(argv[2]), atof(argv[3]), tau_arg(argv[4]), atof(argv[5]), strtoul(argv[6], NULL, 10),
                        argc >= 8 ? atof(argv[7]) : 1.0);
    if (argc >= 6 && strcmp(argv[1], "phic") == 0)
        return mode_phic(atol(argv[2]), atof(argv[3]), atof(argv[4]), strtoul(argv[5], NULL, 10));
    fprintf(stderr,
            "usage: bench_accuracy_cg drift N PHI MAXCOLL SEED\n"
            "       bench_accuracy_cg tss N PHI TAU_S DURATION SEED [SAMPLE_DT]\n"
            "       bench_accuracy_cg phic N PHI DURATION SEED\n");
    return 2;
}
