/// vibro frames: a snapshot of grains that engines fill and renderers / writers read.
/// A frame owns its arrays, so it can travel through a queue while the engine runs on.
/// Depends only on the C library.
#ifndef VIBRO_FRAME_H
#define VIBRO_FRAME_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum vb_frame_kind {
    VB_FRAME_CG = 0,  ///< 2D disks: z, vz are zero, no plates
    VB_FRAME_DEM = 1  ///< 3D spheres between plates
} vb_frame_kind;

typedef struct vb_frame {
    vb_frame_kind kind;
    size_t n;          ///< number of grains
    size_t cap;        ///< allocated capacity (grains)
    double t;          ///< time in engine units (cg: tau-hat; dem: drive periods 1/f)
    double lx, ly;     ///< periodic box side lengths, in grain diameters
    double h;          ///< plate gap (dem), in grain diameters; 0 for cg
    double z_floor;    ///< bottom plate height at time t (dem), in grain diameters
    double sigma;      ///< grain diameter in length units (1 in both engines' units)
    double phi;        ///< 2D packing fraction
    double T;          ///< instantaneous horizontal temperature (m/2)<vx^2+vy^2>, engine units
    double tau_s;      ///< cg synchronization time (INFINITY allowed); 0 for dem
    long step;         ///< integrator step (dem) or events processed (cg) at time t; set by the caller
    /* Arrays of n entries (structure of arrays). z, vz are 0 for cg. */
    double *x, *y, *z;
    double *vx, *vy, *vz;
    double *phase;     ///< vertical phase in [0, 2 pi) (dem, when asked) or NULL-equivalent (all 0)
    double *since;     ///< time since last collision (cg), engine units; 0 for dem
    int has_phase;     ///< phase[] is meaningful
    int has_since;     ///< since[] is meaningful
    char label[128];   ///< panel label (scene label)
} vb_frame;

/// Allocate a frame for up to n grains (all arrays zeroed). Returns NULL on allocation failure.
vb_frame *vb_frame_create(size_t n);
void vb_frame_destroy(vb_frame *f);
/// Make room for n grains (arrays zeroed when they grow). 0, or -1 on allocation failure.
int vb_frame_reserve(vb_frame *f, size_t n);
/// Copy src into dst (dst grows as needed). Returns 0 on success, -1 on allocation failure.
int vb_frame_copy(vb_frame *dst, const vb_frame *src);

#ifdef __cplusplus
}
#endif
#endif
