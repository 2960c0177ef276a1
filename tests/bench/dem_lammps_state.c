/* dem_lammps_state: write the initial state of a vibro DEM cell (default steel, the given
 * N, phi, h, A, seed, v0) as a LAMMPS data file and print "dt_s steps_per_period" (for
 * tools/lammps_validate.sh: LAMMPS starts from the state `vibro run` starts from).
 *
 *   dem_lammps_state FILE N PHI H A SEED V0 [DT_PER_TC [E [CONTACT PERIODS [TRAJ EVERY FRAMES]]]]
 *
 * With CONTACT (vibro or lammps) and PERIODS > 0 the cell is first run PERIODS whole drive
 * periods with that contact law (free flights skipped: the same numbers as stepping) and its
 * contact histories are cleared, so the file holds a state inside a run that LAMMPS, which
 * starts without histories, continues exactly as vibro does (the plates stand at the same phase
 * after whole periods). With TRAJ, vibro's own continuation is written there: every grain every
 * EVERY steps, FRAMES + 1 frames from the written state on, each "F step" and then
 * "id x y z vx vy vz wx wy wz" per grain in SI units, as in.vibro_T's dump holds them
 * (tools/lammps_restart.sh). */
#include "dem_lammps.h"
#include "vibro/dem.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int write_traj(vb_dem *w, const vb_dem_params *p, const char *path, long every, long frames) {
    FILE *o = fopen(path, "w");
    size_t n = vb_dem_n(w);
    vb_dem_grain *g = malloc(n * sizeof *g);
    if (!o || !g) {
        if (o) fclose(o);
        free(g);
        return -1;
    }
    double s = p->sigma, vs = p->sigma * p->f, ws = p->f;
    vb_err err;
    int bad = 0;
    for (long k = 0; k <= frames && !bad; k++) {
        if (vb_dem_get_grains(w, g) != 0) {
            bad = 1;
            break;
        }
        fprintf(o, "F %ld\n", k * every);
        for (size_t i = 0; i < n; i++)
            fprintf(o, "%zu %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", i + 1, g[i].x * s, g[i].y * s,
                    g[i].z * s, g[i].vx * vs, g[i].vy * vs, g[i].vz * vs, g[i].wx * ws, g[i].wy * ws, g[i].wz * ws);
        if (k < frames && vb_dem_step(w, every, &err) != VB_OK) {
            fprintf(stderr, "dem_lammps_state: %s\n", err.msg);
            bad = 1;
        }
    }
    bad |= ferror(o);
    bad |= fclose(o) != 0;
    free(g);
    return bad ? -1 : 0;
}

int main(int argc, char **argv) {
    if (argc < 8 || argc > 15 || argc == 11 || argc == 13 || argc == 14) {
        fprintf(stderr, "usage: dem_lammps_state FILE N PHI H A SEED V0 [DT_PER_TC [E [CONTACT PERIODS [TRAJ EVERY FRAMES]]]]\n");
        return 2;
    }
    vb_dem_params p = vb_dem_params_default();
    p.N = atol(argv[2]);
    p.phi = atof(argv[3]);
    p.h = atof(argv[4]);
    p.A = atof(argv[5]);
    p.seed = atol(argv[6]);
    p.v0 = atof(argv[7]);
    p.threads = 1;
    if (argc >= 9) p.dt_per_tc = atof(argv[8]);
    if (argc >= 10) p.E = atof(argv[9]);
    long periods = 0;
    if (argc >= 12) {
        if (strcmp(argv[10], "vibro") && strcmp(argv[10], "lammps")) {
            fprintf(stderr, "dem_lammps_state: CONTACT = %s: must be vibro or lammps\n", argv[10]);
            return 2;
        }
        p.contact = strcmp(argv[10], "lammps") ? VB_DEM_CONTACT_VIBRO : VB_DEM_CONTACT_LAMMPS;
        p.skip = 1;
        periods = atol(argv[11]);
        if (periods < 0) {
            fprintf(stderr, "dem_lammps_state: PERIODS = %ld: must be >= 0 drive periods\n", periods);
            return 2;
        }
    }
    long every = argc == 15 ? atol(argv[13]) : 0, frames = argc == 15 ? atol(argv[14]) : 0;
    if (argc == 15 && (every < 1 || frames < 0)) {
        fprintf(stderr, "dem_lammps_state: EVERY = %ld, FRAMES = %ld: must be >= 1 step and >= 0 frames\n", every, frames);
        return 2;
    }
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "dem_lammps_state: %s\n", err.msg);
        return 2;
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    int rc = 0;
    if (periods > 0) {
        /* whole periods: the plates stand where in.vibro_T starts LAMMPS' (phase 0) */
        size_t n = vb_dem_n(w);
        vb_dem_grain *g = malloc(n * sizeof *g);
        if (!g || vb_dem_step(w, periods * info.steps_per_period, &err) != VB_OK) {
            fprintf(stderr, "dem_lammps_state: cannot advance %ld periods: %s\n", periods, g ? err.msg : "out of memory");
            rc = 1;
        } else if (vb_dem_get_grains(w, g) != 0) {
            fprintf(stderr, "dem_lammps_state: out of memory\n");
            rc = 1;
        } else if (vb_dem_set_grains(w, g, &err) != VB_OK) { /* the same grains, no contact history */
            fprintf(stderr, "dem_lammps_state: %s\n", err.msg);
            rc = 1;
        }
        free(g);
    }
    if (!rc && dem_lammps_write_data(w, &p, 0.0, argv[1]) != 0) {
        fprintf(stderr, "dem_lammps_state: cannot write %s\n", argv[1]);
        rc = 1;
    }
    if (!rc && argc == 15 && write_traj(w, &p, argv[12], every, frames) != 0) {
        fprintf(stderr, "dem_lammps_state: cannot write %s\n", argv[12]);
        rc = 1;
    }
    if (!rc) printf("%.17g %ld\n", info.dt_s, info.steps_per_period);
    vb_dem_destroy(w);
    return rc;
}
