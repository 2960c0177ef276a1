/* Deterministic synthetic frames for the golden-image tests and the render benchmark: grains on a
 * jittered grid (no overlaps), shifted so that rows and columns straddle the periodic box edges,
 * with velocities, heights, phases and collision ages from an integer hash (no libm, no engine),
 * hence identical on every machine. */
#ifndef VB_TEST_SYNTH_H
#define VB_TEST_SYNTH_H

#include <stdint.h>
#include "vibro/frame.h"

/* Uniform in [0, 1) from (seed, i, k): splitmix64 of a combined key. */
static inline double synth_u(uint64_t seed, uint64_t i, uint64_t k) {
    uint64_t z = seed * 0x9E3779B97F4A7C15ULL + i * 0xBF58476D1CE4E5B9ULL + k * 0x94D049BB133111EBULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

/* Approximately Gaussian, unit variance: sum of 4 uniforms (Irwin-Hall), centred and scaled. */
static inline double synth_g(uint64_t seed, uint64_t i, uint64_t k) {
    double s = 0.0;
    for (int j = 0; j < 4; j++) s += synth_u(seed, i, 4 * k + (uint64_t)j);
    return (s - 2.0) * 1.7320508075688772; /* variance of the sum is 4/12 */
}

/* A frame of n grains at packing fraction phi (< 0.7) in a square box.
 * kind VB_FRAME_CG: disks, temperature-like velocity scale v0, since[] in [0, 2 tau_s).
 * kind VB_FRAME_DEM: spheres between plates of gap h with the floor at z_floor, phases set.
 * Returns NULL on allocation failure. */
vb_frame *synth_frame(vb_frame_kind kind, size_t n, double phi, double v0, uint64_t seed);

#endif
