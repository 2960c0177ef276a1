/* Synthetic frames (see synth.h). */
#include "synth.h"

#include <math.h>
#include <stdio.h>

vb_frame *synth_frame(vb_frame_kind kind, size_t n, double phi, double v0, uint64_t seed) {
    vb_frame *f = vb_frame_create(n);
    if (!f) return NULL;
    const double L = sqrt(M_PI * (double)n / (4.0 * phi));
    size_t nx = (size_t)ceil(sqrt((double)n));
    const double cell = L / (double)nx;
    const double jitter = 0.5 * (cell - 1.0) * 0.9; /* keeps neighbours apart */
    const double shift = 0.5 * cell + 0.13;         /* puts rows and columns across the box edges */
    f->kind = kind;
    f->n = n;
    f->lx = f->ly = L;
    f->sigma = 1.0;
    f->phi = phi;
    f->t = kind == VB_FRAME_CG ? 1234.5 : 48.25;
    f->h = kind == VB_FRAME_DEM ? 1.75 : 0.0;
    f->z_floor = kind == VB_FRAME_DEM ? 0.085 : 0.0;
    f->tau_s = kind == VB_FRAME_CG ? 7.5 : 0.0;
    f->has_phase = kind == VB_FRAME_DEM;
    f->has_since = kind == VB_FRAME_CG;
    double sum = 0.0;
    for (size_t i = 0; i < n; i++) {
        size_t cx = i % nx, cy = i / nx;
        double x = (cx + 0.5) * cell + jitter * (2.0 * synth_u(seed, i, 0) - 1.0) + shift;
        double y = (cy + 0.5) * cell + jitter * (2.0 * synth_u(seed, i, 1) - 1.0) + shift;
        f->x[i] = fmod(x, L);
        f->y[i] = fmod(y, L);
        /* A smooth large-scale velocity field plus noise, so energy maps show structure. */
        double amp = v0 * (0.35 + 0.65 * (0.5 + 0.5 * cos(2.0 * M_PI * f->x[i] / L)));
        f->vx[i] = amp * synth_g(seed, i, 2);
        f->vy[i] = amp * synth_g(seed, i, 3);
        sum += f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i];
        if (kind == VB_FRAME_DEM) {
            f->z[i] = f->z_floor + 0.5 + (f->h - 1.0) * synth_u(seed, i, 4);
            f->vz[i] = v0 * synth_g(seed, i, 5);
            /* Phase: a wave along y plus noise, wrapped to [0, 2 pi). */
            double ph = 2.0 * M_PI * (f->y[i] / L + 0.15 * synth_u(seed, i, 6));
            f->phase[i] = fmod(ph, 2.0 * M_PI);
        } else {
            f->since[i] = 2.0 * f->tau_s * synth_u(seed, i, 7) * (0.5 + 0.5 * f->x[i] / L) * 1.4;
        }
    }
    f->T = 0.5 * sum / (double)n;
    snprintf(f->label, sizeof f->label, "%s N=%zu", kind == VB_FRAME_CG ? "cg" : "dem", n);
    return f;
}
