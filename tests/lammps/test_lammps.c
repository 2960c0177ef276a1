/* vibro's LAMMPS contact mode (dem.contact = "lammps") against Debian's LAMMPS (lmp 29Sep2021):
 *
 * trajectory     one dense cell (N = 48, phi = 0.55, h = 1.88, A = 0.105 sigma, default steel,
 *                fast random velocities and spins so that grain-grain and grain-plate contacts
 *                stick and slide within the run) written as a LAMMPS data file, run 3000 steps
 *                by both codes; every grain's position, velocity and spin compared every 100
 *                steps. The same data with one coordinate changed in its last digit is run by
 *                LAMMPS too: that separation is what round-off alone does to this trajectory.
 * kept_fraction  one grain hits the still floor obliquely without spin; the fraction of the
 *                contact point's tangential velocity it keeps: the LAMMPS mode against lmp at
 *                t_c/30 and t_c/480, vibro's default mode against its own t_c/480 value.
 * pipeline       tools/lammps_validate.sh's start and LAMMPS input (in.vibro_T) against the LAMMPS
 *                mode, 12000 steps of a 100-grain cell with plate impacts.
 *
 * Exits 77 (ctest: skipped) when lmp is not installed. */
#include "check.h"
#include "dem_lammps.h"
#include "vibro/dem.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef VB_LAMMPS_DIR
#define VB_LAMMPS_DIR "."
#endif
#ifndef VB_LAMMPS_MODEL
#define VB_LAMMPS_MODEL "model.lmp"
#endif

static const char *lmp_path(void) {
    const char *e = getenv("VIBRO_LMP");
    return e && *e ? e : "/usr/bin/lmp";
}

static int have_lmp(void) { return access(lmp_path(), X_OK) == 0; }

static const double GR = 0.5; /* grain radius, sigma */

/* Run lmp on `input` with the cell parameters of p (SI), plates at zlo, zhi (sigma) at wiggle
 * phase 0; extra "-var" arguments appended. Returns the exit status. */
static int run_lmp(const vb_dem_params *p, double dt_s, const char *input, double zlo, double zhi, const char *extra,
                   const char *tag) {
    char cmd[8192], log[256];
    snprintf(log, sizeof log, "/tmp/vibro_test_lammps_%d_%s.log", (int)getpid(), tag);
    snprintf(cmd, sizeof cmd,
             "OMP_NUM_THREADS=1 %s -nocite -screen none -log %s -in %s/%s -var model %s -var E %.17g -var nu %.17g "
             "-var e %.17g -var mu %.17g -var zlo %.17g -var zhi %.17g -var A %.17g -var T %.17g -var g %.17g "
             "-var dt %.17g -var skin %.17g %s",
             lmp_path(), log, VB_LAMMPS_DIR, input, VB_LAMMPS_MODEL, p->E, p->nu, p->e_gw, p->mu_gw, zlo * p->sigma,
             zhi * p->sigma, p->A * p->sigma, 1.0 / p->f, p->g, dt_s, p->skin * p->sigma, extra);
    int rc = system(cmd);
    if (rc != 0) fprintf(stderr, "lmp failed (status %d): %s (log %s)\n", rc, cmd, log);
    else remove(log);
    return rc;
}

/* Read frame after frame of a dump custom file (id x y z vx vy vz omegax omegay omegaz, sorted
 * by id) into g[0 .. n-1] in vibro units. Returns the timestep, or -1 at the end. */
static long read_frame(FILE *in, const vb_dem_params *p, size_t n, vb_dem_grain *g) {
    char line[4096];
    long step = -1;
    size_t got = 0;
    while (fgets(line, sizeof line, in)) {
        if (!strncmp(line, "ITEM: TIMESTEP", 14)) {
            if (!fgets(line, sizeof line, in)) return -1;
            step = atol(line);
        } else if (!strncmp(line, "ITEM: ATOMS", 11)) {
            double s = p->sigma, vs = p->sigma * p->f, ws = p->f;
            for (size_t i = 0; i < n; i++) {
                long id;
                double v[9];
                if (!fgets(line, sizeof line, in) ||
                    sscanf(line, "%ld %lf %lf %lf %lf %lf %lf %lf %lf %lf", &id, &v[0], &v[1], &v[2], &v[3], &v[4],
                           &v[5], &v[6], &v[7], &v[8]) != 10 ||
                    id < 1 || (size_t)id > n)
                    return -1;
                vb_dem_grain *q = &g[id - 1];
                q->x = v[0] / s, q->y = v[1] / s, q->z = v[2] / s;
                q->vx = v[3] / vs, q->vy = v[4] / vs, q->vz = v[5] / vs;
                q->wx = v[6] / ws, q->wy = v[7] / ws, q->wz = v[8] / ws;
                got++;
            }
            return got == n ? step : -1;
        }
    }
    return -1;
}

/* Largest deviations between two states: positions in sigma (periodic in x, y with box L),
 * velocities relative to the largest speed component of b, spins relative to its largest. */
static void deviation(const vb_dem_grain *a, const vb_dem_grain *b, size_t n, double L, double dev[3]) {
    double vmax = 0, wmax = 0;
    for (size_t i = 0; i < n; i++) {
        vmax = fmax(vmax, fmax(fabs(b[i].vx), fmax(fabs(b[i].vy), fabs(b[i].vz))));
        wmax = fmax(wmax, fmax(fabs(b[i].wx), fmax(fabs(b[i].wy), fabs(b[i].wz))));
    }
    dev[0] = dev[1] = dev[2] = 0;
    for (size_t i = 0; i < n; i++) {
        double dx = a[i].x - b[i].x, dy = a[i].y - b[i].y;
        dx -= L * round(dx / L);
        dy -= L * round(dy / L);
        dev[0] = fmax(dev[0], fmax(fabs(dx), fmax(fabs(dy), fabs(a[i].z - b[i].z))));
        dev[1] = fmax(dev[1], fmax(fabs(a[i].vx - b[i].vx), fmax(fabs(a[i].vy - b[i].vy), fabs(a[i].vz - b[i].vz))) / vmax);
        dev[2] = fmax(dev[2], fmax(fabs(a[i].wx - b[i].wx), fmax(fabs(a[i].wy - b[i].wy), fabs(a[i].wz - b[i].wz))) / wmax);
    }
}

/* Copy a data file of dem_lammps_write_data with every coordinate, velocity and spin moved by
 * one unit in the last place (up or down at random). */
static int perturb_data(const char *in_path, const char *out_path) {
    FILE *in = fopen(in_path, "r"), *out = fopen(out_path, "w");
    if (!in || !out) {
        if (in) fclose(in);
        if (out) fclose(out);
        return -1;
    }
    char line[4096];
    int sec = 0; /* 1 atoms, 2 velocities */
    unsigned long long r = 0x9E3779B97F4A7C15ULL;
    while (fgets(line, sizeof line, in)) {
        if (!strncmp(line, "Atoms", 5)) sec = 1;
        else if (!strncmp(line, "Velocities", 10)) sec = 2;
        long id, type;
        double v[6];
        int first = sec == 1 ? 4 : 0, nv = sec == 1 ? 5 : 6;
        int ok = sec == 1 ? sscanf(line, "%ld %ld %lf %lf %lf %lf %lf", &id, &type, &v[0], &v[1], &v[2], &v[3], &v[4]) == 7
                 : sec == 2 ? sscanf(line, "%ld %lf %lf %lf %lf %lf %lf", &id, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) == 7
                            : 0;
        if (!ok) {
            fputs(line, out);
            continue;
        }
        (void)first;
        int k0 = sec == 1 ? 2 : 0; /* atoms: diameter and density stay */
        for (int k = k0; k < nv; k++) {
            r ^= r << 13, r ^= r >> 7, r ^= r << 17;
            v[k] = nextafter(v[k], (r & 1) ? INFINITY : -INFINITY);
        }
        if (sec == 1) fprintf(out, "%ld %ld %.17g %.17g %.17g %.17g %.17g\n", id, type, v[0], v[1], v[2], v[3], v[4]);
        else fprintf(out, "%ld %.17g %.17g %.17g %.17g %.17g %.17g\n", id, v[0], v[1], v[2], v[3], v[4], v[5]);
    }
    fclose(in);
    return fclose(out) == 0 ? 0 : -1;
}

static vb_dem_params traj_params(void) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 48;
    p.phi = 0.55;
    p.contact = VB_DEM_CONTACT_LAMMPS;
    p.threads = 1;
    p.v0 = 20;           /* sigma f: a grain crosses ~1.3 sigma in the run */
    p.seed = 11;
    p.max_overlap = 0.2; /* only while the start is placed at its drive phase (below) */
    return p;
}

enum { TRAJ_STEPS = 3000, TRAJ_EVERY = 100 };

static void test_trajectory(void) {
    vb_dem_params p = traj_params();
    vb_err err;
    /* a whole number of steps per quarter period, so that the start can sit at phase 3/4 */
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    long spp = vb_dem_steps_per_period(w);
    vb_dem_destroy(w);
    spp = (spp + 3) / 4 * 4;
    p.dt = 1.0 / (double)spp;
    w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    CHECK(vb_dem_steps_per_period(w) == spp);
    /* LAMMPS' wiggle puts the plates at lo + A (1 - cos(2 pi n / spp)) at step n; vibro's at
     * A sin(2 pi step / spp): with lo = -A they coincide for step = n + 3 spp / 4 */
    CHECK(vb_dem_set_step(w, 3 * spp / 4, &err) == VB_OK);
    size_t n = vb_dem_n(w);
    vb_dem_grain *g = malloc(n * sizeof *g), *gl = malloc(n * sizeof *gl), *gp = malloc(n * sizeof *gp);
    CHECK(vb_dem_get_grains(w, g) == 0);
    unsigned long long r = 88172645463325252ULL;
    for (size_t i = 0; i < n; i++) {
        /* heights follow the plates down by A; random spins, surface speeds ~ the velocities */
        g[i].z -= p.A;
        double u[3];
        for (int k = 0; k < 3; k++) {
            r ^= r << 13, r ^= r >> 7, r ^= r << 17;
            u[k] = ((double)(r >> 11) / 9007199254740992.0 - 0.5) * 2.0 * 2.0 * p.v0 / GR;
        }
        g[i].wx = u[0], g[i].wy = u[1], g[i].wz = u[2];
        CHECK(vb_dem_set_grain(w, i, &g[i], &err) == VB_OK);
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    char data[256], datap[256], dump[256], dumpp[256], extra[1024];
    snprintf(data, sizeof data, "/tmp/vibro_test_lammps_%d.data", (int)getpid());
    snprintf(datap, sizeof datap, "/tmp/vibro_test_lammps_%d_p.data", (int)getpid());
    snprintf(dump, sizeof dump, "/tmp/vibro_test_lammps_%d.dump", (int)getpid());
    snprintf(dumpp, sizeof dumpp, "/tmp/vibro_test_lammps_%d_p.dump", (int)getpid());
    CHECK(dem_lammps_write_data(w, &p, 0.0, data) == 0);
    /* the perturbed copy: every position, velocity and spin one ulp off */
    CHECK(perturb_data(data, datap) == 0);
    snprintf(extra, sizeof extra, "-var data %s -var dump %s -var every %d -var steps %d", data, dump, TRAJ_EVERY,
             TRAJ_STEPS);
    CHECK(run_lmp(&p, info.dt_s, "in.traj", -p.A, p.h - p.A, extra, "traj") == 0);
    snprintf(extra, sizeof extra, "-var data %s -var dump %s -var every %d -var steps %d", datap, dumpp, TRAJ_EVERY,
             TRAJ_STEPS);
    CHECK(run_lmp(&p, info.dt_s, "in.traj", -p.A, p.h - p.A, extra, "trajp") == 0);
    FILE *fl = fopen(dump, "r"), *fp = fopen(dumpp, "r");
    CHECK(fl && fp);
    double worst[3] = {0, 0, 0}, worst_p[3] = {0, 0, 0};
    int frames = 0;
    if (fl && fp) {
        long st;
        while ((st = read_frame(fl, &p, n, gl)) >= 0) {
            long stp = read_frame(fp, &p, n, gp);
            CHECK(stp == st);
            if (st > 0) CHECK(vb_dem_step(w, TRAJ_EVERY, &err) == VB_OK);
            CHECK(vb_dem_get_grains(w, g) == 0);
            double dv[3], dp[3];
            deviation(g, gl, n, vb_dem_box(w), dv);
            deviation(gp, gl, n, vb_dem_box(w), dp);
            /* the same computation, up to round-off: positions within 1e-9 sigma over the first 2000
             * steps; and at every frame no further from LAMMPS than 100 times what one ulp in the
             * start does to LAMMPS itself (measured: 3 to 30 times; vibro works in other units
             * and orders its sums otherwise, a round-off of every step, not once) */
            if (st <= 2000) CHECK(dv[0] < 1e-9);
            for (int k = 0; k < 3; k++) CHECK(dv[k] <= 100 * dp[k] + 1e-11);
            for (int k = 0; k < 3; k++) {
                worst[k] = fmax(worst[k], dv[k]);
                worst_p[k] = fmax(worst_p[k], dp[k]);
            }
            printf("step %5ld  vibro-LAMMPS: x %.2e sigma  v %.2e  w %.2e   LAMMPS-LAMMPS(last digit): x %.2e  v %.2e  "
                   "w %.2e\n",
                   st, dv[0], dv[1], dv[2], dp[0], dp[1], dp[2]);
            frames++;
        }
    }
    if (fl) fclose(fl);
    if (fp) fclose(fp);
    vb_dem_counts c;
    vb_dem_get_counts(w, &c);
    printf("%d frames over %d steps: %ld grain-grain contacts, %ld floor and %ld ceiling impacts\n", frames, TRAJ_STEPS,
           c.collisions_gg, c.impacts_floor, c.impacts_ceil);
    printf("largest deviation vibro-LAMMPS: x %.3e sigma, v %.3e, w %.3e (relative); LAMMPS against itself with "
           "one digit changed: x %.3e, v %.3e, w %.3e\n",
           worst[0], worst[1], worst[2], worst_p[0], worst_p[1], worst_p[2]);
    CHECK(frames == TRAJ_STEPS / TRAJ_EVERY + 1);
    /* contacts of every kind happened */
    CHECK(c.collisions_gg >= 20 && c.impacts_floor >= 20 && c.impacts_ceil >= 20);
    remove(data);
    remove(datap);
    remove(dump);
    remove(dumpp);
    free(g);
    free(gl);
    free(gp);
    vb_dem_destroy(w);
}

/* The validation pipeline's own start and LAMMPS input (tools/lammps_validate.sh): the cell that
 * tests/bench/dem_lammps_state writes (vb_dem_params_default with N, phi, h, A, seed, v0; here
 * N = 100, phi = 0.3, h = 1.88, A = 0.105, seed 1, v0 = 1 sigma f), run by
 * tests/bench/lammps/in.vibro_T with the variables the script passes (plates at lo = -A, the
 * timestep set to a quarter period) and by vibro's LAMMPS mode from t = 0, as `vibro run` starts.
 * In.vibro_T once ran a frozen quarter period first, and fix wall/gran converted its tsuji
 * restitution again at the second run's init: the first plate contact (step 862) then got 2.86 N
 * instead of 0.175 N. Compared every PIPE_EVERY steps through PIPE_STEPS steps with plate
 * contacts, against LAMMPS' own one-ulp separation as in `trajectory`. */
enum { PIPE_STEPS = 12000, PIPE_EVERY = 388 }; /* 388 divides the quarter period, 11252 steps */

static void test_pipeline(void) {
    vb_dem_params p = vb_dem_params_default();
    p.N = 100, p.phi = 0.3, p.h = 1.88, p.A = 0.105, p.seed = 1, p.v0 = 1.0, p.threads = 1;
    p.contact = VB_DEM_CONTACT_LAMMPS;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return;
    long spp = vb_dem_steps_per_period(w);
    CHECK(spp % 4 == 0 && (spp / 4) % PIPE_EVERY == 0);
    size_t n = vb_dem_n(w);
    vb_dem_grain *g = malloc(n * sizeof *g), *gl = malloc(n * sizeof *gl), *gp = malloc(n * sizeof *gp);
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    char data[256], datap[256], dump[256], dumpp[256], extra[1024];
    snprintf(data, sizeof data, "/tmp/vibro_test_lammps_%d_pipe.data", (int)getpid());
    snprintf(datap, sizeof datap, "/tmp/vibro_test_lammps_%d_pipe_p.data", (int)getpid());
    snprintf(dump, sizeof dump, "/tmp/vibro_test_lammps_%d_pipe.dump", (int)getpid());
    snprintf(dumpp, sizeof dumpp, "/tmp/vibro_test_lammps_%d_pipe_p.dump", (int)getpid());
    CHECK(dem_lammps_write_data(w, &p, 0.0, data) == 0);
    CHECK(perturb_data(data, datap) == 0);
    const char *fmt = "-var data %s -var dump %s -var dumpevery %d -var every %ld -var steps %d -var start %ld";
    snprintf(extra, sizeof extra, fmt, data, dump, PIPE_EVERY, spp / 4, PIPE_STEPS, spp / 4);
    CHECK(run_lmp(&p, info.dt_s, "../bench/lammps/in.vibro_T", -p.A, p.h - p.A, extra, "pipe") == 0);
    snprintf(extra, sizeof extra, fmt, datap, dumpp, PIPE_EVERY, spp / 4, PIPE_STEPS, spp / 4);
    CHECK(run_lmp(&p, info.dt_s, "../bench/lammps/in.vibro_T", -p.A, p.h - p.A, extra, "pipep") == 0);
    FILE *fl = fopen(dump, "r"), *fp = fopen(dumpp, "r");
    CHECK(fl && fp);
    double worst[3] = {0, 0, 0}, worst_p[3] = {0, 0, 0};
    int frames = 0;
    long last = spp / 4;
    if (fl && fp) {
        long st;
        while ((st = read_frame(fl, &p, n, gl)) >= 0) {
            CHECK(read_frame(fp, &p, n, gp) == st);
            CHECK(st >= last);
            if (st > last) CHECK(vb_dem_step(w, st - last, &err) == VB_OK);
            last = st;
            CHECK(vb_dem_get_grains(w, g) == 0);
            double dv[3], dp[3];
            deviation(g, gl, n, vb_dem_box(w), dv);
            deviation(gp, gl, n, vb_dem_box(w), dp);
            /* round-off only. Measured through 12000 steps: x 7.4e-10 sigma, v 3.0e-9, w 1.7e-9
             * (relative). Positions first drift linearly by ~1e-15 sigma per step: a grain at
             * x ~ 8 sigma moving at a constant 2e-5 sigma per step rounds the same way each step,
             * in vibro's units otherwise than in LAMMPS' (LAMMPS against its one-ulp copy has the
             * same rounding, so that drift does not show there); after ~8000 steps a contact
             * sequence amplifies it, as it amplifies LAMMPS' own one-ulp separation (x 3.5e-11
             * -> 7.4e-10 against 1.2e-11 -> 3.5e-11). Bounds 10-30 x the measured values; the
             * doubled plate damping gave 0.065 sigma f at step 862. */
            CHECK(dv[0] < 1e-8);
            CHECK(dv[1] < 1e-7 && dv[2] < 1e-7);
            for (int k = 0; k < 3; k++) {
                worst[k] = fmax(worst[k], dv[k]);
                worst_p[k] = fmax(worst_p[k], dp[k]);
            }
            printf("step %5ld  vibro-LAMMPS: x %.2e sigma  v %.2e  w %.2e   LAMMPS-LAMMPS(last digit): x %.2e  v %.2e  "
                   "w %.2e\n",
                   st - spp / 4, dv[0], dv[1], dv[2], dp[0], dp[1], dp[2]);
            frames++;
        }
    }
    if (fl) fclose(fl);
    if (fp) fclose(fp);
    vb_dem_counts c;
    vb_dem_get_counts(w, &c);
    printf("%d frames over %d steps: %ld grain-grain contacts, %ld floor and %ld ceiling impacts\n", frames, PIPE_STEPS,
           c.collisions_gg, c.impacts_floor, c.impacts_ceil);
    printf("largest deviation vibro-LAMMPS: x %.3e sigma, v %.3e, w %.3e (relative); LAMMPS against itself with "
           "one digit changed: x %.3e, v %.3e, w %.3e\n",
           worst[0], worst[1], worst[2], worst_p[0], worst_p[1], worst_p[2]);
    CHECK(last - spp / 4 >= PIPE_STEPS - PIPE_EVERY);
    CHECK(c.impacts_floor >= 10 && c.impacts_ceil >= 1);
    remove(data);
    remove(datap);
    remove(dump);
    remove(dumpp);
    free(g);
    free(gl);
    free(gp);
    vb_dem_destroy(w);
}

/* One grain on the still floor: approach speed V = 0.66 sigma f (the peak plate speed of the
 * paper's A = 0.105), tangential speed 0.2 V, no spin, no gravity. Returns the kept fraction
 * (vx - R wy)_after / (vx - R wy)_before of vibro in `mode` at dt = t_c / dt_per_tc, and, when
 * lmp_kept is not NULL, LAMMPS' from the same start and step. */
static double kept_fraction(int mode, double dt_per_tc, double *lmp_kept) {
    const double V = 0.66, u0 = 0.2 * V, gap = 1e-3;
    vb_dem_params p = vb_dem_params_default();
    p.N = 1;
    p.phi = 0.05;
    p.h = 1.5;
    p.A = 0;
    p.g = 0;
    p.v_tc = V;
    p.v0 = 0;
    p.threads = 1;
    p.dt_per_tc = dt_per_tc;
    p.contact = mode;
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    CHECK(w != NULL);
    if (!w) return NAN;
    vb_dem_grain g = {1.3, 1.7, 0.5 + gap, u0, 0, -V, 0, 0, 0};
    CHECK(vb_dem_set_grain(w, 0, &g, &err) == VB_OK);
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    /* flight to the floor, contact (a Hertz time ~ dt_per_tc steps), a flight off it */
    long steps = (long)(gap / V / info.dt) + (long)(3 * dt_per_tc) + 10;
    char data[256], dump[256], extra[1024];
    snprintf(data, sizeof data, "/tmp/vibro_test_lammps_%d_k.data", (int)getpid());
    snprintf(dump, sizeof dump, "/tmp/vibro_test_lammps_%d_k.dump", (int)getpid());
    if (lmp_kept) {
        *lmp_kept = NAN;
        CHECK(dem_lammps_write_data(w, &p, 0.0, data) == 0);
        snprintf(extra, sizeof extra, "-var data %s -var dump %s -var every %ld -var steps %ld", data, dump, steps, steps);
        CHECK(run_lmp(&p, info.dt_s, "in.traj", 0.0, p.h, extra, "kept") == 0);
        FILE *in = fopen(dump, "r");
        vb_dem_grain gl = {NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
        CHECK(in && read_frame(in, &p, 1, &gl) == 0 && read_frame(in, &p, 1, &gl) == steps);
        if (in) fclose(in);
        CHECK(gl.vz > 0 && gl.z > 0.5); /* bounced off */
        *lmp_kept = (gl.vx - GR * gl.wy) / u0;
        remove(data);
        remove(dump);
    }
    CHECK(vb_dem_step(w, steps, &err) == VB_OK);
    CHECK(vb_dem_get_grain(w, 0, &g) == 0);
    CHECK(g.vz > 0 && g.z > 0.5);
    vb_dem_destroy(w);
    return (g.vx - GR * g.wy) / u0;
}

static void test_kept_fraction(void) {
    double l30, l480;
    double m30 = kept_fraction(VB_DEM_CONTACT_LAMMPS, 30, &l30);
    double m480 = kept_fraction(VB_DEM_CONTACT_LAMMPS, 480, &l480);
    double v30 = kept_fraction(VB_DEM_CONTACT_VIBRO, 30, NULL);
    double v60 = kept_fraction(VB_DEM_CONTACT_VIBRO, 60, NULL);
    double v120 = kept_fraction(VB_DEM_CONTACT_VIBRO, 120, NULL);
    double v480 = kept_fraction(VB_DEM_CONTACT_VIBRO, 480, NULL);
    double m60 = kept_fraction(VB_DEM_CONTACT_LAMMPS, 60, NULL);
    double m120 = kept_fraction(VB_DEM_CONTACT_LAMMPS, 120, NULL);
    printf("kept fraction of the contact point's tangential velocity, one plate impact (V = 0.66 sigma f, "
           "u = 0.2 V):\n  dt = t_c/30, /60, /120, /480: vibro %.6f %.6f %.6f %.6f; LAMMPS mode %.6f %.6f %.6f %.6f; "
           "lmp %.6f (t_c/30) %.6f (t_c/480)\n",
           v30, v60, v120, v480, m30, m60, m120, m480, l30, l480);
    /* the LAMMPS mode computes what lmp computes: one impact, round-off only */
    CHECK_NEAR(m30, l30, 1e-9);
    CHECK_NEAR(m480, l480, 1e-9);
    /* vibro's default converges faster than first order: t_c/30 within 2e-3 of t_c/480,
     * t_c/60 closer by more than 2.5 (measured 0.00125 and 0.00022); the LAMMPS mode (its
     * damping takes the half-step velocity: first order) moves 15 times more */
    CHECK_NEAR(v30, v480, 2e-3);
    CHECK(fabs(v60 - v480) < fabs(v30 - v480) / 2.5);
    (void)v120;
    CHECK(fabs(v30 - v480) < fabs(m30 - m480));
}

int main(int argc, char **argv) {
    if (!have_lmp()) {
        fprintf(stderr, "SKIPPED: %s not found (Debian package lammps; ./setup.sh test installs it)\n", lmp_path());
        return 77;
    }
    static const check_case cases[] = {
        {"trajectory", test_trajectory},
        {"kept_fraction", test_kept_fraction},
        {"pipeline", test_pipeline},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
