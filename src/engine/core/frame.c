/* vibro frames: allocation and copying of structure-of-arrays grain snapshots. */
#include "vibro/frame.h"

#include <stdlib.h>
#include <string.h>

enum { NARR = 8 };

static void arrays(vb_frame *f, double **out[NARR]) {
    out[0] = &f->x;  out[1] = &f->y;  out[2] = &f->z;
    out[3] = &f->vx; out[4] = &f->vy; out[5] = &f->vz;
    out[6] = &f->phase; out[7] = &f->since;
}

int vb_frame_reserve(vb_frame *f, size_t n) {
    if (n <= f->cap && f->x) return 0;
    double **a[NARR];
    arrays(f, a);
    size_t cap = n ? n : 1;
    for (int k = 0; k < NARR; k++) {
        double *p = calloc(cap, sizeof(double));
        if (!p) return -1;
        free(*a[k]);
        *a[k] = p;
    }
    f->cap = cap;
    return 0;
}

vb_frame *vb_frame_create(size_t n) {
    vb_frame *f = calloc(1, sizeof *f);
    if (!f) return NULL;
    f->sigma = 1.0;
    if (vb_frame_reserve(f, n) != 0) {
        vb_frame_destroy(f);
        return NULL;
    }
    f->n = n;
    return f;
}

void vb_frame_destroy(vb_frame *f) {
    if (!f) return;
    double **a[NARR];
    arrays(f, a);
    for (int k = 0; k < NARR; k++) free(*a[k]);
    free(f);
}

int vb_frame_copy(vb_frame *dst, const vb_frame *src) {
    if (vb_frame_reserve(dst, src->n) != 0) return -1;
    double **d[NARR], **s[NARR];
    arrays(dst, d);
    arrays((vb_frame *)src, s);
    size_t cap = dst->cap;
    double *keep[NARR];
    for (int k = 0; k < NARR; k++) keep[k] = *d[k];
    *dst = *src;
    dst->cap = cap;
    for (int k = 0; k < NARR; k++) {
        *d[k] = keep[k];
        if (*s[k]) memcpy(keep[k], *s[k], src->n * sizeof(double));
    }
    return 0;
}
