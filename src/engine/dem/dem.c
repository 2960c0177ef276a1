/* DEM engine: the cell object. Creation (reduced units, contact constants, the time step, the
 * damping calibrated to the restitution, the thread count, the initial state), destruction,
 * accessors and observables of the state, snapshots and the state hash.
 * The other files: dem_params.c (defaults, validation), dem_contact.h / dem_contact.c (contact
 * laws), dem_neighbour.c (neighbour list), dem_step.c (stepping), dem_threads.c (thread pool,
 * barrier), dem_init.c (initial positions), dem_obs.c (observables over a run). */
#include "dem_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <gsl/gsl_rng.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static void bind_fields(vb_dem *w) {
    double *b = w->g_block;
    size_t n = w->fs;
    double **f[G_NFIELDS] = {&w->x, &w->y, &w->z, &w->vx, &w->vy, &w->vz, &w->wx, &w->wy, &w->wz,
                             &w->awx, &w->awy, &w->awz, &w->twx, &w->twy, &w->twz, &w->x0, &w->y0,
                             &w->sfx, &w->sfy, &w->scx, &w->scy, &w->pvx, &w->pvy, &w->pvz,
                             &w->pwx, &w->pwy, &w->pwz, &w->xb, &w->yb, &w->zb, &w->vzb, &w->sb};
    for (int k = 0; k < G_NFIELDS; k++) *f[k] = b + (size_t)k * n;
}

/* ---------------------------------------------------------------- create / destroy */

vb_dem *vb_dem_create(const vb_dem_params *p, vb_err *err) {
    vb_err_clear(err);
    if (dem_validate(p, err) != VB_OK) return NULL;

    /* Reduced units: length sigma, time 1/f, mass m. Stress unit m f^2 / sigma. */
    double stress = p->m * p->f * p->f / p->sigma;
    double Estar = p->E / (2.0 * (1.0 - p->nu * p->nu)) / stress;
    double Gmod = p->E / (2.0 * (1.0 + p->nu)) / stress;
    double Gstar = Gmod / (2.0 * (2.0 - p->nu));
    double R_gg = 0.25, R_gw = 0.5, m_gg = 0.5, m_gw = 1.0;
    double K_gg = 4.0 / 3.0 * Estar * sqrt(R_gg), K_gw = 4.0 / 3.0 * Estar * sqrt(R_gw);
    int lmp = p->contact == VB_DEM_CONTACT_LAMMPS;
    /* LAMMPS' fix wall/gran granular (29Sep2021): E* of the wall E / (2 (1 - nu)) and Mindlin
     * stiffness coefficient E (2 - nu) (1 + nu) / 4 (its own formulas, not the grain-grain ones,
     * which match the material values; measured from lmp's forces, docs/dem_lammps.md) */
    double Estar_w = lmp ? p->E / (2.0 * (1.0 - p->nu)) / stress : Estar;
    double kt_w = lmp ? p->E * (2.0 - p->nu) * (1.0 + p->nu) / 4.0 / stress : 8.0 * Gstar;
    if (lmp) K_gw = 4.0 / 3.0 * Estar_w * sqrt(R_gw);

    double v_tc = p->v_tc > 0 ? p->v_tc : TWO_PI * p->A;
    long spp;
    double tc_gg = 0, tc_gw = 0;
    if (v_tc > 0) {
        tc_gg = vb_dem_hertz_time(m_gg, R_gg, Estar, v_tc); /* periods (reduced units) */
        tc_gw = vb_dem_hertz_time(m_gw, R_gw, Estar, v_tc);
    }
    if (p->dt > 0) {
        spp = (long)ceil(1.0 / p->dt - 1e-9);
        if (v_tc > 0 && 1.0 / (double)spp > tc_gg / DT_PER_TC_MIN) {
            vb_err_set(err, VB_ERR_INPUT,
                       "dem.dt = %g periods: must be <= t_c / 10 = %g periods (t_c = %g s, the Hertz contact time at "
                       "%g sigma f; the leapfrog needs >= 10 steps per contact)",
                       p->dt, tc_gg / DT_PER_TC_MIN, tc_gg / p->f, v_tc);
            return NULL;
        }
    } else {
        spp = (long)ceil(p->dt_per_tc / tc_gg);
    }
    if (spp < 1 || spp > 2000000000L) {
        vb_err_set(err, VB_ERR_INPUT, "dem: %ld steps per period: must be in [1, 2e9] (check dem.E, dem.dt_per_tc)", spp);
        return NULL;
    }

    vb_dem *w = aligned_alloc(64, (sizeof *w + 63) / 64 * 64);
    if (w) memset(w, 0, sizeof *w);
    if (!w) {
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    w->p = *p;
    w->n = (size_t)p->N;
    w->L = sqrt(M_PI * (double)p->N / (4.0 * p->phi));
    w->h = p->h;
    w->A = p->A;
    w->g = p->g / (p->sigma * p->f * p->f);
    w->spp = spp;
    w->dt = 1.0 / (double)spp;
    w->lmp = lmp;
    w->hgdt = lmp ? 0.0 : 0.5 * w->g * w->dt;
    w->onset = 1;
    w->K_gg = K_gg;
    w->K_gw = K_gw;
    w->T_gg = 8.0 * Gstar * sqrt(R_gg);
    w->T_gw = kt_w * sqrt(R_gw);
    w->mu_gg = p->mu_gg;
    w->mu_gw = p->mu_gw;
    w->inv_I = INV_INERTIA;
    w->max_ov = p->max_overlap;
    /* Hertz contact time in steps at v_ref and the impact speeds that make it
     * DEM_MIN_CONTACT_STEPS: t_c(v) = t_c(v_ref) (v_ref / v)^(1/5); v_ref = v_tc, or any speed
     * when v_tc is 0 (the limit does not depend on it). */
    w->v_ref = v_tc > 0 ? v_tc : 1.0;
    w->nref_gg = vb_dem_hertz_time(m_gg, R_gg, Estar, w->v_ref) / w->dt;
    w->nref_gw = vb_dem_hertz_time(m_gw, R_gw, Estar, w->v_ref) / w->dt;
    w->vmax_gg = w->v_ref * pow(w->nref_gg / DEM_MIN_CONTACT_STEPS, 5);
    w->vmax_gw = w->v_ref * pow(w->nref_gw / DEM_MIN_CONTACT_STEPS, 5);
    /* a grain moving a radius per step passes contacts unseen: no physical state gets there
     * (the impact limit above stops contacts long before) */
    w->vlim = GRAIN_R / w->dt;
    w->tan_gg = p->mu_gg > 0;
    w->tan_gw = p->mu_gw > 0;
    w->rot = w->tan_gg || w->tan_gw;
#ifdef _OPENMP
    if (p->threads > 0) {
        w->nthreads = p->threads;
    } else {
        /* automatic: the cores other processes leave idle (1-minute load average), but at least
         * AUTO_GRAINS_PER_THREAD grains each: a step of a small cell is not much longer than the
         * two barriers and the cache-line transfers at the strip edges that a second thread
         * costs per step, and those depend on where the machine places the two cores. Measured
         * on the 2-core test machine at a core-to-core round trip of 150 ns: 2 threads give
         * 1.05x / 1.15x / 1.96x one thread at N = 2000 / 4000 / 8000; at 590 ns, 0.84x / 0.93x /
         * 1.07x / 1.31x at N = 3000 / 5000 / 6000 / 8000. So cells under 6000 grains get one
         * thread (threads beyond the idle cores wait for time slices at every barrier; results
         * do not depend on the count, only the speed does) */
        long by_size = p->N / AUTO_GRAINS_PER_THREAD;
        if (by_size < 1) by_size = 1;
        int maxt = omp_get_max_threads();
        double load;
        if (getloadavg(&load, 1) == 1 && load >= 0) {
            double idle = floor((double)omp_get_num_procs() - load + 0.5);
            if (idle < (double)maxt) maxt = idle < 1 ? 1 : (int)idle;
        }
        w->nthreads = by_size < maxt ? (int)by_size : maxt;
    }
#else
    w->nthreads = 1;
#endif
    int skip = p->skip && spp >= VB_DEM_SKIP_MIN_STEPS;
    /* A skipping cell on a team steps its two halves side by side while they cannot meet (95 %
     * of the steps at N = 20000, phi = 0.3) and shares the neighbour-list builds; from its
     * parts' CPU times (halves, builds, the steps taken whole) that gives ~1.5x one thread on two
     * idle cores, not yet measured there, and with the machine's other jobs taking the cores
     * every hand-over waits for a time slice (slower than one thread): the automatic count gives
     * it one thread, an explicit dem.threads / run.threads is honoured. */
    if (skip && p->threads <= 0) w->nthreads = 1;

    /* Damping calibrated at the engine's dimensionless step dtau = dt / t0 (dem_contact.c). */
    double e_meas_gg = 1, e_meas_gw = 1, c_gg = 0, c_gw = 0;
    if (lmp) {
        e_meas_gg = e_meas_gw = -1; /* not calibrated: LAMMPS' own fit (below) */
    } else if (v_tc > 0) {
        double t0_gg = pow(m_gg * v_tc * v_tc / K_gg, 0.4) / v_tc;
        double t0_gw = pow(m_gw * v_tc * v_tc / K_gw, 0.4) / v_tc;
        c_gg = vb_dem_damping_for_restitution(p->e_gg, w->dt / t0_gg, &e_meas_gg);
        c_gw = vb_dem_damping_for_restitution(p->e_gw, w->dt / t0_gw, &e_meas_gw);
    } else {
        c_gg = vb_dem_damping_for_restitution(p->e_gg, 0, &e_meas_gg);
        c_gw = vb_dem_damping_for_restitution(p->e_gw, 0, &e_meas_gw);
    }
    if (isnan(c_gg) || isnan(c_gw)) { /* Ctrl-C or SIGTERM during the calibration */
        free(w);
        vb_err_set(err, VB_ERR_CANCEL, "DEM: interrupted while calibrating the damping");
        return NULL;
    }
    if (lmp) {
        /* LAMMPS' fit of the damping to e; the restitution it gives is LAMMPS' (not e) */
        c_gg = vb_dem_tsuji_lammps(p->e_gg);
        c_gw = vb_dem_tsuji_lammps(p->e_gw);
    }
    w->G_gg = c_gg * sqrt(m_gg * K_gg);
    w->G_gw = c_gw * sqrt(m_gw * K_gw);

    w->info.dt = w->dt;
    w->info.dt_s = w->dt / p->f;
    w->info.tc_gg = tc_gg / p->f;
    w->info.tc_gw = tc_gw / p->f;
    w->info.v_tc = v_tc;
    w->info.damp_gg = c_gg;
    w->info.damp_gw = c_gw;
    w->info.K_gw = K_gw;
    w->info.e_gg_meas = e_meas_gg;
    w->info.e_gw_meas = e_meas_gw;
    w->info.box = w->L;
    w->info.steps_per_period = spp;
    w->info.rotation = w->rot;
    w->info.skip = skip;

    w->nc = (int)floor(w->L / (1.0 + p->skin));
    /* field stride: whole cache lines, and a same-index pair of neighbouring fields not a
     * multiple of 4 KiB apart (loads that alias earlier stores in the low 12 address bits wait
     * for them: measured 1.5x slower drift loops at such strides) */
    w->fs = (w->n + 7) / 8 * 8;
    if ((w->fs * 8) % 4096 < 512 || (w->fs * 8) % 4096 > 4096 - 512) w->fs += 64;
    w->g_block = calloc((size_t)G_NFIELDS * w->fs, sizeof(double));
    w->wall = calloc(w->n, 1);
    w->touch = calloc(w->n, 1);
    w->busy = calloc(w->n, 1);
    w->near = calloc(w->n + 8, 1); /* (+8: whole words at the end of the scan) */
    w->cell_start = malloc(((size_t)w->nc * (size_t)w->nc + 1) * sizeof(int));
    w->cell_list = malloc(w->n * sizeof(int));
    w->nslots = w->nthreads < 2 ? 2 : w->nthreads;
    w->slots = aligned_alloc(64, (size_t)w->nslots * sizeof(dem_slot)); /* sizeof is a multiple of 64 */
    if (w->slots) memset(w->slots, 0, (size_t)w->nslots * sizeof(dem_slot));
    w->id = malloc(w->n * sizeof(int));
    w->slot = malloc(w->n * sizeof(int));
    w->sort_d = malloc((size_t)w->nthreads * w->n * sizeof(double));
    w->cell_fill = malloc((size_t)w->nc * (size_t)w->nc * sizeof(int));
    w->sort_i = malloc(2 * w->n * sizeof(int));
    if (!w->g_block || !w->wall || !w->touch || !w->busy || !w->cell_start || !w->cell_list || !w->slots ||
        !w->id || !w->slot || !w->sort_d || !w->sort_i || !w->cell_fill) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for %zu grains", (size_t)p->N);
        return NULL;
    }
    bind_fields(w);
    for (size_t q = 0; q < w->n; q++) w->id[q] = w->slot[q] = (int)q;
    if (skip && dem_ff_alloc(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for %zu grains", (size_t)p->N);
        return NULL;
    }
    if (w->nthreads > 1) dem_pool_start(w);

    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!rng) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    gsl_rng_set(rng, (unsigned long)p->seed);
    int st = dem_init_state(w, rng, err);
    gsl_rng_free(rng);
    if (st != VB_OK) {
        vb_dem_destroy(w);
        return NULL;
    }
    if (dem_rebuild_alone(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the neighbour list");
        return NULL;
    }
    w->rebuilds = 0;
    if (dem_slots_reserve(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    dem_forces_in_place(w);
    if (dem_shift_velocities(w, -1.0) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
        return NULL;
    }
    return w;
}

void vb_dem_destroy(vb_dem *w) {
    if (!w) return;
    dem_pool_stop(w);
    free(w->g_block);
    free(w->wall);
    free(w->touch);
    free(w->cell_start);
    free(w->cell_list);
    free(w->busy);
    free(w->near);
    free(w->id);
    free(w->slot);
    free(w->sort_d);
    free(w->sort_i);
    free(w->cell_fill);
    free(w->rb.oi);
    free(w->rb.oh);
    if (w->slots)
        for (int t = 0; t < w->nslots; t++) {
            free(w->slots[t].pi);
            free(w->slots[t].pj);
            free(w->slots[t].psx);
            free(w->slots[t].psy);
            free(w->slots[t].act);
            free(w->slots[t].xact);
            free(w->slots[t].bl);
            free(w->slots[t].pl);
        }
    free(w->slots);
    dem_pairs_free(&w->pairs);
    free(w->ck.g);
    free(w->ck.wall);
    free(w->ck.touch);
    free(w->ck.id);
    dem_pairs_free(&w->ck.pairs);
    free(w->ck.ff_act);
    free(w->ck.ff_wake);
    dem_ff_free(w);
    free(w);
}

/* ---------------------------------------------------------------- accessors */

double vb_dem_time(const vb_dem *w) { return (double)w->step / (double)w->spp; }
long vb_dem_steps(const vb_dem *w) { return w->step; }
long vb_dem_steps_per_period(const vb_dem *w) { return w->spp; }
size_t vb_dem_n(const vb_dem *w) { return w->n; }
double vb_dem_box(const vb_dem *w) { return w->L; }
int vb_dem_threads(const vb_dem *w) { return w->nthreads; }
double vb_dem_floor(const vb_dem *w) {
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    return zb;
}
void vb_dem_get_info(const vb_dem *w, vb_dem_info *info) { *info = w->info; }

/* Full-step velocities and spins of every grain, v(t) = v(t - dt/2) + a(t) dt / 2, and the
 * positions at the current step, into a malloc'd array of 9 n (vx, vy, vz, wx, wy, wz, x, y, z
 * blocks; a free grain of dem.skip evaluated on its flight, without stepping it); NULL when out
 * of memory. */
static double *full_velocities(const vb_dem *w) {
    size_t n = w->n;
    double *a = malloc(9 * n * sizeof *a);
    if (!a) return NULL;
    dem_total_accel(w, a);
    double h = 0.5 * w->dt;
    const double *v[6] = {w->vx, w->vy, w->vz, w->wx, w->wy, w->wz};
    for (int c = 0; c < 6; c++) {
        double *ac = a + (size_t)c * n;
        for (size_t i = 0; i < n; i++) ac[i] = v[c][i] + (c < 3 || w->rot ? h * ac[i] : 0);
    }
    memcpy(a + 6 * n, w->x, n * sizeof(double));
    memcpy(a + 7 * n, w->y, n * sizeof(double));
    memcpy(a + 8 * n, w->z, n * sizeof(double));
    if (w->ff.on)
        for (size_t i = 0; i < n; i++) {
            if (w->ff.act[i]) continue;
            double st[6];
            dem_ff_state(w, i, st);
            for (int c = 0; c < 3; c++) a[(size_t)(6 + c) * n + i] = st[c];
            for (int c = 0; c < 3; c++) a[(size_t)c * n + i] = st[3 + c] + h * (c == 2 ? -w->g : 0.0);
        }
    return a;
}

/* Grain stored at i from the full-step velocities v of full_velocities. */
static void grain_at(const vb_dem *w, const double *v, size_t i, vb_dem_grain *gr) {
    size_t n = w->n;
    gr->x = v[6 * n + i];
    gr->y = v[7 * n + i];
    gr->z = v[8 * n + i];
    gr->vx = v[i];
    gr->vy = v[n + i];
    gr->vz = v[2 * n + i];
    gr->wx = v[3 * n + i];
    gr->wy = v[4 * n + i];
    gr->wz = v[5 * n + i];
}

int vb_dem_get_grain(const vb_dem *w, size_t gid, vb_dem_grain *gr) {
    if (gid >= w->n) return -1;
    double *v = full_velocities(w);
    if (!v) return -1;
    grain_at(w, v, (size_t)w->slot[gid], gr);
    free(v);
    return 0;
}

int vb_dem_get_grains(const vb_dem *w, vb_dem_grain *g) {
    double *v = full_velocities(w);
    if (!v) return -1;
    for (size_t i = 0; i < w->n; i++) grain_at(w, v, i, &g[w->id[i]]);
    free(v);
    return 0;
}

int vb_dem_set_grain(vb_dem *w, size_t gid, const vb_dem_grain *gr, vb_err *err) {
    if (gid >= w->n) return vb_err_set(err, VB_ERR_INPUT, "DEM set_grain: index %zu: must be < N = %zu", gid, w->n);
    size_t i = (size_t)w->slot[gid]; /* where the grain is stored */
    double vals[] = {gr->x, gr->y, gr->z, gr->vx, gr->vy, gr->vz, gr->wx, gr->wy, gr->wz};
    for (size_t k = 0; k < sizeof vals / sizeof vals[0]; k++)
        if (!isfinite(vals[k])) return vb_err_set(err, VB_ERR_INPUT, "DEM set_grain: component %zu is not finite", k);
    dem_ff_flush(w); /* every grain stored at the current step (dem.skip) */
    /* the new position must pass the step's overlap checks (a grain on another's centre has no
     * contact normal); checked before anything changes */
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    double df = GRAIN_R - (gr->z - zb), dc = GRAIN_R - (zb + w->h - gr->z);
    if (df > w->max_ov || dc > w->max_ov)
        return vb_err_set(err, VB_ERR_INPUT,
                          "DEM set_grain: grain %zu at z = %g sigma overlaps the %s plate (at z = %g sigma) by %.4g "
                          "sigma > dem.max_overlap = %g sigma",
                          gid, gr->z, df > w->max_ov ? "bottom" : "top", df > w->max_ov ? zb : zb + w->h,
                          df > w->max_ov ? df : dc, w->max_ov);
    long worst = -1;
    double dworst = w->max_ov;
    for (size_t j = 0; j < w->n; j++) {
        if (j == i) continue;
        double dx = gr->x - w->x[j], dy = gr->y - w->y[j], dz = gr->z - w->z[j];
        dx -= w->L * round(dx / w->L); /* nearest periodic image */
        dy -= w->L * round(dy / w->L);
        double d = 1.0 - sqrt(dx * dx + dy * dy + dz * dz);
        if (d > dworst) {
            dworst = d;
            worst = (long)j;
        }
    }
    if (worst >= 0)
        return vb_err_set(err, VB_ERR_INPUT,
                          "DEM set_grain: grain %zu at (%g, %g, %g) sigma overlaps grain %ld by %.4g sigma > "
                          "dem.max_overlap = %g sigma",
                          gid, gr->x, gr->y, gr->z, (long)w->id[worst], dworst, w->max_ov);
    /* back to full-step velocities, change the grain, rebuild, recompute forces, back to half steps */
    if (dem_shift_velocities(w, 1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    w->x[i] = gr->x;
    w->y[i] = gr->y;
    w->z[i] = gr->z;
    w->vx[i] = gr->vx;
    w->vy[i] = gr->vy;
    w->vz[i] = gr->vz;
    w->wx[i] = w->rot ? gr->wx : 0;
    w->wy[i] = w->rot ? gr->wy : 0;
    w->wz[i] = w->rot ? gr->wz : 0;
    w->sfx[i] = w->sfy[i] = w->scx[i] = w->scy[i] = 0;
    w->wall[i] = 0;
    for (size_t k = 0; k < w->pairs.n; k++)
        if (w->pairs.i[k] == (int)i || w->pairs.j[k] == (int)i) {
            w->pairs.c[k] = 0;
            w->pairs.hx[k] = w->pairs.hy[k] = w->pairs.hz[k] = 0;
        }
    if (dem_rebuild_alone(w) != 0 || dem_slots_reserve(w) != 0)
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the neighbour list");
    dem_forces_in_place(w);
    if (dem_shift_velocities(w, -1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    return VB_OK;
}

int vb_dem_set_step(vb_dem *w, long step, vb_err *err) {
    if (step < 0) return vb_err_set(err, VB_ERR_INPUT, "DEM set_step: step = %ld: must be >= 0", step);
    dem_ff_flush(w); /* every grain stored at the current step (dem.skip) */
    double zb, vw;
    plate_at(w, step, &zb, &vw);
    for (size_t i = 0; i < w->n; i++) {
        double df = GRAIN_R - (w->z[i] - zb), dc = GRAIN_R - (zb + w->h - w->z[i]);
        if (df > w->max_ov || dc > w->max_ov)
            return vb_err_set(err, VB_ERR_INPUT,
                              "DEM set_step: step = %ld puts the plates at z = %g sigma: grain %d (z = %g sigma) would "
                              "overlap one by %.4g sigma > dem.max_overlap = %g sigma",
                              step, zb, w->id[i], w->z[i], df > dc ? df : dc, w->max_ov);
    }
    if (dem_shift_velocities(w, 1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    w->step = step;
    dem_forces_in_place(w);
    if (dem_shift_velocities(w, -1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    return VB_OK;
}

static double mean_square(const vb_dem *w, int c0, int c1) {
    double *v = full_velocities(w);
    if (!v) return NAN;
    size_t n = w->n;
    double s = 0;
    for (int c = c0; c <= c1; c++)
        for (size_t i = 0; i < n; i++) s += v[(size_t)c * n + i] * v[(size_t)c * n + i];
    free(v);
    return s / (double)n;
}

double vb_dem_temperature(const vb_dem *w) { return 0.5 * mean_square(w, 0, 1); }
double vb_dem_vertical_energy(const vb_dem *w) { return 0.5 * mean_square(w, 2, 2); }

double vb_dem_total_energy(const vb_dem *w) {
    double zb, vw;
    plate_at(w, w->step, &zb, &vw);
    double *v = full_velocities(w);
    if (!v) return NAN;
    size_t n = w->n;
    double e = 0;
    for (size_t i = 0; i < n; i++) {
        double s = 0, r = 0;
        for (int c = 0; c < 3; c++) s += v[(size_t)c * n + i] * v[(size_t)c * n + i];
        for (int c = 3; c < 6; c++) r += v[(size_t)c * n + i] * v[(size_t)c * n + i];
        double z = v[8 * n + i];
        e += 0.5 * s + 0.5 / INV_INERTIA * r + w->g * z;
        double df = GRAIN_R - (z - zb), dc = GRAIN_R - (zb + w->h - z);
        if (df > 0) e += 0.4 * w->K_gw * df * df * sqrt(df);
        if (dc > 0) e += 0.4 * w->K_gw * dc * dc * sqrt(dc);
    }
    const dem_pairs *P = &w->pairs;
    const double *x = v + 6 * n, *y = v + 7 * n, *z = v + 8 * n;
    for (size_t k = 0; k < P->n; k++) {
        int i = P->i[k], j = P->j[k];
        double dx = x[i] - x[j] + P->sx[k], dy = y[i] - y[j] + P->sy[k], dz = z[i] - z[j];
        double r = sqrt(dx * dx + dy * dy + dz * dz);
        if (r < 1.0) {
            double d = 1.0 - r;
            e += 0.4 * w->K_gg * d * d * sqrt(d);
        }
    }
    free(v);
    return e;
}

void vb_dem_get_counts(const vb_dem *w, vb_dem_counts *c) {
    memset(c, 0, sizeof *c);
    for (size_t k = 0; k < w->pairs.n; k++) c->contacts_gg += w->pairs.c[k] != 0;
    for (size_t i = 0; i < w->n; i++) {
        c->contacts_floor += (w->wall[i] & W_FLOOR) != 0;
        c->contacts_ceil += (w->wall[i] & W_CEIL) != 0;
    }
    c->collisions_gg = w->ncoll;
    c->impacts_floor = w->nimp_floor;
    c->impacts_ceil = w->nimp_ceil;
    c->rebuilds = w->rebuilds;
    c->pairs = w->pairs.n;
    c->grain_steps = w->ff.grain_steps;
    c->flights = w->ff.flights;
    c->split_steps = w->ff.split_steps;
    c->redos = w->ff.redos;
}

void vb_dem_touch_fractions(vb_dem *w, double *floor_frac, double *ceil_frac) {
    long nf = 0, nc = 0;
    for (size_t i = 0; i < w->n; i++) {
        nf += (w->touch[i] & W_FLOOR) != 0;
        nc += (w->touch[i] & W_CEIL) != 0;
        w->touch[i] = w->wall[i];
    }
    if (floor_frac) *floor_frac = (double)nf / (double)w->n;
    if (ceil_frac) *ceil_frac = (double)nc / (double)w->n;
}

int vb_dem_fill_frame(const vb_dem *w, vb_frame *f) {
    if (f->cap < w->n || !f->x) {
        vb_frame *tmp = vb_frame_create(w->n);
        if (!tmp) return -1;
        tmp->n = w->n;
        if (vb_frame_copy(f, tmp) != 0) {
            vb_frame_destroy(tmp);
            return -1;
        }
        vb_frame_destroy(tmp);
    }
    f->kind = VB_FRAME_DEM;
    f->n = w->n;
    f->t = vb_dem_time(w);
    f->lx = f->ly = w->L;
    f->h = w->h;
    f->z_floor = vb_dem_floor(w);
    f->sigma = 1.0;
    f->phi = w->p.phi;
    f->tau_s = 0;
    double *v = full_velocities(w);
    if (!v) return -1;
    double s = 0, L = w->L;
    size_t n = w->n;
    for (size_t i = 0; i < n; i++) {
        size_t o = (size_t)w->id[i]; /* frames list the grains by the caller's index */
        double xi = v[6 * n + i], yi = v[7 * n + i];
        double x = xi - L * floor(xi / L), y = yi - L * floor(yi / L);
        f->x[o] = x < L ? x : 0;
        f->y[o] = y < L ? y : 0;
        f->z[o] = v[8 * n + i];
        f->vx[o] = v[i];
        f->vy[o] = v[n + i];
        f->vz[o] = v[2 * n + i];
        f->phase[o] = 0;
        f->since[o] = 0;
        s += v[i] * v[i] + v[n + i] * v[n + i];
    }
    free(v);
    f->T = 0.5 * s / (double)w->n;
    f->has_phase = 0;
    f->has_since = 0;
    return 0;
}

/* ---------------------------------------------------------------- snapshots */

/* A snapshot is the cell's dynamical state as named fields (vibro/common.h: typed, little-endian,
 * read by any build): the parameters (params.*), the counters (cell.*), every per-grain field
 * (g.*, wall, touch, id), the pair list with its contact state (pair.*) and the free-flight
 * scheduler's arrays (ff.*). Field dem_snapshot holds the layout version. Everything else is
 * derived from the parameters by vb_dem_create or rebuilt at the start of every chunk (the
 * per-thread lists, busy marks, scratch; the rollback checkpoint is taken at the start of every
 * vb_dem_step). */
#define DEM_SNAP_LAYOUT 1

#define PF(name, c) {#name, c, offsetof(vb_dem_params, name), 1}
static const vb_snap_field DEM_PARAMS[] = {
    PF(N, VB_C_LONG),          PF(phi, VB_C_DOUBLE),  PF(h, VB_C_DOUBLE),     PF(A, VB_C_DOUBLE),
    PF(f, VB_C_DOUBLE),        PF(sigma, VB_C_DOUBLE), PF(m, VB_C_DOUBLE),    PF(E, VB_C_DOUBLE),
    PF(nu, VB_C_DOUBLE),       PF(e_gg, VB_C_DOUBLE), PF(e_gw, VB_C_DOUBLE),  PF(mu_gg, VB_C_DOUBLE),
    PF(mu_gw, VB_C_DOUBLE),    PF(g, VB_C_DOUBLE),    PF(dt_per_tc, VB_C_DOUBLE), PF(dt, VB_C_DOUBLE),
    PF(v_tc, VB_C_DOUBLE),     PF(v0, VB_C_DOUBLE),   PF(skin, VB_C_DOUBLE),  PF(max_overlap, VB_C_DOUBLE),
    PF(T_absorb, VB_C_DOUBLE), PF(seed, VB_C_LONG),   PF(threads, VB_C_INT),  PF(phase, VB_C_INT),
    PF(sort, VB_C_INT),        PF(contact, VB_C_INT), PF(skip, VB_C_INT)};
#undef PF
static const vb_snap_field DEM_COUNTS[] = {{"step", VB_C_LONG, offsetof(vb_dem, step), 1},
                                           {"ncoll", VB_C_LONG, offsetof(vb_dem, ncoll), 1},
                                           {"nimp_floor", VB_C_LONG, offsetof(vb_dem, nimp_floor), 1},
                                           {"nimp_ceil", VB_C_LONG, offsetof(vb_dem, nimp_ceil), 1},
                                           {"rebuilds", VB_C_LONG, offsetof(vb_dem, rebuilds), 1},
                                           {"last_sort", VB_C_LONG, offsetof(vb_dem, rb.last_sort), 1}};
static const vb_snap_field DEM_FF_COUNTS[] = {{"grain_steps", VB_C_LONG, offsetof(dem_ff, grain_steps), 1},
                                              {"flights", VB_C_LONG, offsetof(dem_ff, flights), 1}};
#define NF(t) (sizeof t / sizeof t[0])
/* the per-grain fields, in enum order (G_*) */
static const char *const G_NAMES[G_NFIELDS] = {
    "g.x",   "g.y",   "g.z",   "g.vx",  "g.vy",  "g.vz",  "g.wx", "g.wy", "g.wz",  "g.awx", "g.awy", "g.awz",
    "g.twx", "g.twy", "g.twz", "g.x0",  "g.y0",  "g.sfx", "g.sfy", "g.scx", "g.scy", "g.pvx", "g.pvy", "g.pvz",
    "g.pwx", "g.pwy", "g.pwz", "g.xb",  "g.yb",  "g.zb",  "g.vzb", "g.sb"};
static const char *const PAIR_D[] = {"pair.sx", "pair.sy", "pair.hx", "pair.hy", "pair.hz", "pair.fx",
                                     "pair.fy", "pair.fz", "pair.tx", "pair.ty", "pair.tz"};

static void pair_arrays(dem_pairs *P, double *d[11]) {
    double *v[11] = {P->sx, P->sy, P->hx, P->hy, P->hz, P->fx, P->fy, P->fz, P->tx, P->ty, P->tz};
    memcpy(d, v, sizeof v);
}

int vb_dem_snapshot(const vb_dem *w, vb_bytes *b, vb_err *err) {
    uint64_t layout = DEM_SNAP_LAYOUT;
    vb_snap_put(b, "dem_snapshot", VB_C_U64, &layout, sizeof layout, 1);
    vb_snap_put_struct(b, "params", DEM_PARAMS, NF(DEM_PARAMS), &w->p);
    vb_snap_put_struct(b, "cell", DEM_COUNTS, NF(DEM_COUNTS), w);
    for (int f = 0; f < G_NFIELDS; f++)
        vb_snap_put(b, G_NAMES[f], VB_C_DOUBLE, w->g_block + (size_t)f * w->fs, sizeof(double), w->n);
    vb_snap_put(b, "wall", VB_C_U8, w->wall, 1, w->n);
    vb_snap_put(b, "touch", VB_C_U8, w->touch, 1, w->n);
    vb_snap_put(b, "id", VB_C_INT, w->id, sizeof(int), w->n);
    dem_pairs *P = (dem_pairs *)&w->pairs;
    vb_snap_put(b, "pair.i", VB_C_INT, P->i, sizeof(int), P->n);
    vb_snap_put(b, "pair.j", VB_C_INT, P->j, sizeof(int), P->n);
    double *d[11];
    pair_arrays(P, d);
    for (int k = 0; k < 11; k++) vb_snap_put(b, PAIR_D[k], VB_C_DOUBLE, d[k], sizeof(double), P->n);
    vb_snap_put(b, "pair.c", VB_C_U8, P->c, 1, P->n);
    if (w->ff.on) {
        /* the free-flight scheduler's state: which grains fly, from where, until when */
        const dem_ff *F = &w->ff;
        vb_snap_put(b, "ff.act", VB_C_U8, F->act, 1, w->n);
        vb_snap_put(b, "ff.wake", VB_C_LONG, F->wake, sizeof(long), w->n);
        vb_snap_put(b, "ff.pwake", VB_C_LONG, F->pwake, sizeof(long), w->n);
        vb_snap_put(b, "ff.mstep", VB_C_LONG, F->mstep, sizeof(long), w->n);
        vb_snap_put_struct(b, "ff", DEM_FF_COUNTS, NF(DEM_FF_COUNTS), F);
    }
    return b->fail ? vb_err_set(err, VB_ERR_RUNTIME, "DEM snapshot: out of memory") : VB_OK;
}

int vb_dem_snapshot_params(const vb_bytes *b, vb_dem_params *p, vb_err *err) {
    uint64_t layout = 0;
    if (vb_snap_get(b, "dem_snapshot", VB_C_U64, &layout, sizeof layout, 1) != 0)
        return vb_err_set(err, VB_ERR_INPUT, "DEM restore: not a DEM snapshot (no field dem_snapshot of type u64)");
    if (layout != DEM_SNAP_LAYOUT)
        return vb_err_set(err, VB_ERR_INPUT, "DEM restore: a DEM snapshot of layout %llu; this vibro %s reads layout %d only",
                          (unsigned long long)layout, VB_VERSION_STRING, DEM_SNAP_LAYOUT);
    *p = vb_dem_params_default();
    const char *miss = NULL;
    if (vb_snap_get_struct(b, "params", DEM_PARAMS, NF(DEM_PARAMS), p, &miss) != 0)
        return vb_err_set(err, VB_ERR_INPUT, "DEM restore: field params.%s is missing or of another type or size", miss);
    return VB_OK;
}

/* Field name is there with C type c and n elements; else *miss = name. */
static int need(const vb_bytes *b, const char *name, vb_ctype c, uint64_t n, const char **miss) {
    if (vb_snap_has(b, name, c, n)) return 1;
    *miss = name;
    return 0;
}

int vb_dem_snapshot_check(const vb_bytes *b, vb_err *err) {
    vb_dem_params p;
    if (vb_dem_snapshot_params(b, &p, err) != VB_OK) return err->code;
    const uint64_t n = p.N > 0 ? (uint64_t)p.N : 0;
    static const char *const counts[] = {"cell.step",     "cell.ncoll",    "cell.nimp_floor",
                                         "cell.nimp_ceil", "cell.rebuilds", "cell.last_sort"};
    static const char *const ffl[] = {"ff.wake", "ff.pwake", "ff.mstep"};
    const char *miss = "pair.i";
    uint64_t np = 0, na = 0;
    int ok = vb_snap_count(b, "pair.i", &np) == 0;
    for (int k = 0; k < 6 && ok; k++) ok = need(b, counts[k], VB_C_LONG, 1, &miss);
    for (int f = 0; f < G_NFIELDS && ok; f++) ok = need(b, G_NAMES[f], VB_C_DOUBLE, n, &miss);
    ok = ok && need(b, "wall", VB_C_U8, n, &miss) && need(b, "touch", VB_C_U8, n, &miss) &&
         need(b, "id", VB_C_INT, n, &miss) && need(b, "pair.i", VB_C_INT, np, &miss) &&
         need(b, "pair.j", VB_C_INT, np, &miss) && need(b, "pair.c", VB_C_U8, np, &miss);
    for (int k = 0; k < 11 && ok; k++) ok = need(b, PAIR_D[k], VB_C_DOUBLE, np, &miss);
    /* the scheduler's fields, when the snapshot has them (a cell that skips needs them: its
     * restore says so) */
    if (ok && vb_snap_count(b, "ff.act", &na) == 0) {
        ok = need(b, "ff.act", VB_C_U8, n, &miss) && need(b, "ff.grain_steps", VB_C_LONG, 1, &miss) &&
             need(b, "ff.flights", VB_C_LONG, 1, &miss);
        for (int k = 0; k < 3 && ok; k++) ok = need(b, ffl[k], VB_C_LONG, n, &miss);
    }
    if (!ok)
        return vb_err_set(err, VB_ERR_INPUT, "DEM restore: field %s is missing or of another type or size", miss);
    return VB_OK;
}

vb_dem *vb_dem_restore(vb_bytes *b, int threads, vb_err *err) {
    vb_err_clear(err);
    vb_dem_params p;
    if (vb_dem_snapshot_check(b, err) != VB_OK || vb_dem_snapshot_params(b, &p, err) != VB_OK) return NULL;
    p.threads = threads;
    vb_dem *w = vb_dem_create(&p, err);
    if (!w) return NULL;
    vb_dem c = {0}; /* the counters, read apart so that a failed read leaves w as created */
    uint64_t np = 0;
    int bad = vb_snap_get_struct(b, "cell", DEM_COUNTS, NF(DEM_COUNTS), &c, NULL) != 0 ||
              vb_snap_count(b, "pair.i", &np) != 0;
    for (int f = 0; f < G_NFIELDS && !bad; f++)
        bad = vb_snap_get(b, G_NAMES[f], VB_C_DOUBLE, w->g_block + (size_t)f * w->fs, sizeof(double), w->n) != 0;
    bad = bad || vb_snap_get(b, "wall", VB_C_U8, w->wall, 1, w->n) || vb_snap_get(b, "touch", VB_C_U8, w->touch, 1, w->n) ||
          vb_snap_get(b, "id", VB_C_INT, w->id, sizeof(int), w->n);
    dem_pairs *P = &w->pairs;
    /* the pair count is the length of pair.i: in the snapshot at that length, so bounded by it */
    if (!bad && dem_pairs_reserve(P, (size_t)np) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM restore: out of memory for %llu pairs", (unsigned long long)np);
        return NULL;
    }
    if (!bad) {
        P->n = (size_t)np;
        double *d[11];
        pair_arrays(P, d);
        bad = vb_snap_get(b, "pair.i", VB_C_INT, P->i, sizeof(int), P->n) ||
              vb_snap_get(b, "pair.j", VB_C_INT, P->j, sizeof(int), P->n) || vb_snap_get(b, "pair.c", VB_C_U8, P->c, 1, P->n);
        for (int k = 0; k < 11 && !bad; k++) bad = vb_snap_get(b, PAIR_D[k], VB_C_DOUBLE, d[k], sizeof(double), P->n) != 0;
    }
    if (!bad && w->ff.on) {
        dem_ff *F = &w->ff;
        bad = vb_snap_get(b, "ff.act", VB_C_U8, F->act, 1, w->n) ||
              vb_snap_get(b, "ff.wake", VB_C_LONG, F->wake, sizeof(long), w->n) ||
              vb_snap_get(b, "ff.pwake", VB_C_LONG, F->pwake, sizeof(long), w->n) ||
              vb_snap_get(b, "ff.mstep", VB_C_LONG, F->mstep, sizeof(long), w->n) ||
              vb_snap_get_struct(b, "ff", DEM_FF_COUNTS, NF(DEM_FF_COUNTS), F, NULL);
        if (!bad) F->dirty = 1;
    }
    if (bad) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "DEM restore: the snapshot is truncated or does not match its parameters");
        return NULL;
    }
    w->step = c.step;
    w->ncoll = c.ncoll;
    w->nimp_floor = c.nimp_floor;
    w->nimp_ceil = c.nimp_ceil;
    w->rebuilds = c.rebuilds;
    w->rb.last_sort = c.rb.last_sort;
    /* the grain ids must be a permutation of 0..n-1 and the pairs' grains in range: a snapshot
     * that passed its checksum but was made up must not send the engine outside its arrays */
    for (size_t q = 0; q < w->n; q++) w->slot[q] = -1;
    for (size_t q = 0; q < w->n && !bad; q++) {
        int id = w->id[q];
        bad = id < 0 || (size_t)id >= w->n || w->slot[id] != -1;
        if (!bad) w->slot[id] = (int)q;
    }
    for (size_t k = 0; k < P->n && !bad; k++)
        bad = P->i[k] < 0 || (size_t)P->i[k] >= w->n || P->j[k] < 0 || (size_t)P->j[k] >= w->n;
    /* a free grain's flight starts at or before the snapshot's step */
    for (size_t q = 0; q < w->n && !bad && w->ff.on; q++)
        bad = w->ff.act[q] > 1 || (!w->ff.act[q] && (!(w->sb[q] <= (double)c.step) || w->ff.wake[q] <= c.step));
    if (bad || w->step < 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_INPUT, "DEM restore: the snapshot's grain indices are out of range or repeated");
        return NULL;
    }
    memset(w->busy, 0, w->n);
    if (dem_slots_reserve(w) != 0) {
        vb_dem_destroy(w);
        vb_err_set(err, VB_ERR_RUNTIME, "DEM restore: out of memory");
        return NULL;
    }
    return w;
}

uint64_t vb_dem_hash(const vb_dem *w) {
    uint64_t h = VB_HASH_INIT;
    for (int f = 0; f < G_NFIELDS; f++) h = vb_hash_bytes(h, w->g_block + (size_t)f * w->fs, w->n * sizeof(double));
    h = vb_hash_bytes(h, w->wall, w->n);
    h = vb_hash_bytes(h, w->id, w->n * sizeof(int));
    const dem_pairs *P = &w->pairs;
    for (size_t k = 0; k < P->n; k++) {
        if (!P->c[k]) continue;
        h = vb_hash_bytes(h, &P->i[k], sizeof(int));
        h = vb_hash_bytes(h, &P->j[k], sizeof(int));
        h = vb_hash_bytes(h, &P->hx[k], sizeof(double));
        h = vb_hash_bytes(h, &P->hy[k], sizeof(double));
        h = vb_hash_bytes(h, &P->hz[k], sizeof(double));
    }
    h = vb_hash_bytes(h, &w->step, sizeof w->step);
    if (w->ff.on) {
        const dem_ff *F = &w->ff;
        h = vb_hash_bytes(h, F->act, w->n);
        h = vb_hash_bytes(h, F->wake, w->n * sizeof(long));
        h = vb_hash_bytes(h, F->pwake, w->n * sizeof(long));
        h = vb_hash_bytes(h, F->mstep, w->n * sizeof(long));
    }
    return h;
}

