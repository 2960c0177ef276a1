/* A vibro DEM cell's state as a LAMMPS data file (atom_style sphere, SI units): shared by
 * bench_dem (the speed reference) and tests/lammps (the trajectory comparison). */
#ifndef VIBRO_TEST_DEM_LAMMPS_H
#define VIBRO_TEST_DEM_LAMMPS_H

#include "vibro/dem.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* Write the current state of w (made from p) to path: box [0, L)^2 periodic in x, y, z from
 * -(A + 1) sigma to (h + A + 1) sigma; every grain (in vibro's index order, LAMMPS id = index + 1)
 * with its diameter, density, position, full-step velocity and spin. `zshift` (sigma) is added
 * to every height (the LAMMPS plates' reference). Returns 0 or -1. */
static inline int dem_lammps_write_data(const vb_dem *w, const vb_dem_params *p, double zshift, const char *path) {
    size_t n = vb_dem_n(w);
    vb_dem_grain *g = malloc(n * sizeof *g);
    if (!g || vb_dem_get_grains(w, g) != 0) {
        free(g);
        return -1;
    }
    FILE *o = fopen(path, "w");
    if (!o) {
        free(g);
        return -1;
    }
    double s = p->sigma, vs = p->sigma * p->f, ws = p->f, L = vb_dem_box(w) * s;
    double rho = p->m / (M_PI / 6.0 * s * s * s);
    fprintf(o, "vibro DEM state (N = %zu, phi = %g)\n\n%zu atoms\n1 atom types\n\n", n, p->phi, n);
    fprintf(o, "0 %.17g xlo xhi\n0 %.17g ylo yhi\n%.17g %.17g zlo zhi\n\nAtoms # sphere\n\n", L, L,
            -(p->A + 1.0) * s, (p->h + p->A + 1.0) * s);
    for (size_t i = 0; i < n; i++)
        fprintf(o, "%zu 1 %.17g %.17g %.17g %.17g %.17g\n", i + 1, s, rho, g[i].x * s, g[i].y * s, (g[i].z + zshift) * s);
    fprintf(o, "\nVelocities\n\n");
    for (size_t i = 0; i < n; i++)
        fprintf(o, "%zu %.17g %.17g %.17g %.17g %.17g %.17g\n", i + 1, g[i].vx * vs, g[i].vy * vs, g[i].vz * vs,
                g[i].wx * ws, g[i].wy * ws, g[i].wz * ws);
    int bad = ferror(o);
    bad |= fclose(o) != 0;
    free(g);
    return bad ? -1 : 0;
}

#endif
