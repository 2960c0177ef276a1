/* vb_dem_set_grains: a whole configuration at once (run.init), through the internals that
 * vb_dem_set_grain uses for one grain. */
#include <math.h>

#include "dem_internal.h"

/* Every grain at once (a configuration read from a file): the caller has checked the overlaps
 * (vb_dem_set_grain one by one would test each new position against grains not yet moved). */
int vb_dem_set_grains(vb_dem *w, const vb_dem_grain *g, vb_err *err) {
    for (size_t gid = 0; gid < w->n; gid++) {
        const double vals[] = {g[gid].x, g[gid].y, g[gid].z, g[gid].vx, g[gid].vy, g[gid].vz, g[gid].wx, g[gid].wy, g[gid].wz};
        for (size_t k = 0; k < sizeof vals / sizeof vals[0]; k++)
            if (!isfinite(vals[k]))
                return vb_err_set(err, VB_ERR_INPUT, "DEM set_grains: grain %zu, component %zu is not finite", gid, k);
    }
    dem_ff_flush(w); /* every grain stored at the current step (dem.skip), as vb_dem_set_grain */
    if (dem_shift_velocities(w, 1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    for (size_t gid = 0; gid < w->n; gid++) {
        size_t i = (size_t)w->slot[gid];
        w->x[i] = g[gid].x - w->L * floor(g[gid].x / w->L);
        w->y[i] = g[gid].y - w->L * floor(g[gid].y / w->L);
        w->z[i] = g[gid].z;
        w->vx[i] = g[gid].vx;
        w->vy[i] = g[gid].vy;
        w->vz[i] = g[gid].vz;
        w->wx[i] = w->rot ? g[gid].wx : 0;
        w->wy[i] = w->rot ? g[gid].wy : 0;
        w->wz[i] = w->rot ? g[gid].wz : 0;
        w->sfx[i] = w->sfy[i] = w->scx[i] = w->scy[i] = 0;
        w->wall[i] = 0;
    }
    for (size_t k = 0; k < w->pairs.n; k++) {
        w->pairs.c[k] = 0;
        w->pairs.hx[k] = w->pairs.hy[k] = w->pairs.hz[k] = 0;
    }
    if (dem_rebuild_alone(w) != 0 || dem_slots_reserve(w) != 0)
        return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory for the neighbour list");
    dem_forces_in_place(w);
    if (dem_shift_velocities(w, -1.0) != 0) return vb_err_set(err, VB_ERR_RUNTIME, "DEM: out of memory");
    return VB_OK;
}
