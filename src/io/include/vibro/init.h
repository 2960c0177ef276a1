/// vibro initial configurations from files (run.init): the /state of a vibro results file, a frame
/// of its H5MD trajectory ("FILE@K", default the last), or a LAMMPS data file (atom_style sphere:
/// what `vibro export --format lammps-data` and LAMMPS' write_data write; DEM in units si with
/// heights above the bottom plate, cg in units lj). Everything is returned in the engine's
/// reduced units, heights above the bottom plate; every value, count and the box are checked
/// against the scene, with messages naming the file, the field, the value, the allowed range and
/// the unit. Depends on HDF5, vibro/h5read.h and vibro/scene.h.
#ifndef VIBRO_INIT_H
#define VIBRO_INIT_H

#include <stddef.h>
#include "vibro/common.h"
#include "vibro/scene.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct vb_init {
    size_t n;
    double *x, *y, *z, *vx, *vy, *vz; ///< sigma, engine velocity unit; z above the bottom plate (cg: 0)
    double *wx, *wy, *wz;             ///< spins, rad per engine time (dem; 0 where the file has none)
    double *since;                    ///< cg: time since the last collision (NULL: not in the file)
    int has_spin;
    char what[600];                   ///< e.g. "run.h5 /state (t = 200 tau-hat)"
} vb_init;

/// Read and check run.init of sc (its engine, N, box, plates, overlaps). VB_OK, or VB_ERR_INPUT
/// (nothing kept, err names the problem), VB_ERR_RUNTIME (out of memory).
int vb_init_read(const vb_scene *sc, vb_init *in, vb_err *err);
void vb_init_free(vb_init *in);

/// Largest LAMMPS data file read, bytes (1 GiB: 1e7 grains).
#define VB_INIT_MAX_BYTES (1024L * 1024L * 1024L)

#ifdef __cplusplus
}
#endif
#endif
