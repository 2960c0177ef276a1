/* dem_lammps_state: write the initial state of a vibro DEM cell (default steel, the given
 * N, phi, h, A, seed, v0) as a LAMMPS data file and print "dt_s steps_per_period" (for
 * tools/lammps_validate.sh: LAMMPS starts from the state `vibro run` starts from).
 *
 *   dem_lammps_state FILE N PHI H A SEED V0 [DT_PER_TC [E]] */
#include "dem_lammps.h"
#include "vibro/dem.h"

#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv) {
    if (argc < 8 || argc > 10) {
        fprintf(stderr, "usage: dem_lammps_state FILE N PHI H A SEED V0 [DT_PER_TC [E]]\n");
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
    vb_err err;
    vb_dem *w = vb_dem_create(&p, &err);
    if (!w) {
        fprintf(stderr, "dem_lammps_state: %s\n", err.msg);
        return 2;
    }
    vb_dem_info info;
    vb_dem_get_info(w, &info);
    if (dem_lammps_write_data(w, &p, 0.0, argv[1]) != 0) {
        fprintf(stderr, "dem_lammps_state: cannot write %s\n", argv[1]);
        return 1;
    }
    printf("%.17g %ld\n", info.dt_s, info.steps_per_period);
    vb_dem_destroy(w);
    return 0;
}
