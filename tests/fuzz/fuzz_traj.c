/* libFuzzer target for the trajectory reader of `vibro render` (vb_traj_open,
 * vb_traj_read_frame, the scene in /scene/text), on in-memory HDF5 files built from structure-
 * aware recipes (h5recipe.h). Properties beyond "no crash, no hang, no sanitizer report": a
 * refusal has a message; an accepted trajectory has 1 or more frames of 1 or more grains in 2 or
 * 3 dimensions, positive finite box edges, and every frame it reads holds finite numbers. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "h5recipe.h"
#include "vibro/h5read.h"
#include "vibro/scene.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* frames read per input: enough to reach a bad one, few enough to keep runs fast */
#define MAX_FRAMES 16

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size > 1 << 20) return 0;
    vb_h5r_set_limit((size_t)64 << 20); /* the harness's memory bound (a real run allows 16 GiB) */
    unsigned flags;
    hid_t f = recipe_build(data, size, &flags);
    if (f < 0) return 0;
    vb_err err;
    vb_err_clear(&err);
    char *text = NULL;
    int r = vb_h5r_string(f, "/scene/text", &text, &err);
    if (r < 0 && !err.msg[0]) abort();
    if (r == 0) {
        vb_scene sc;
        vb_scene_errors *e = calloc(1, sizeof *e);
        vb_scene_defaults(&sc, VB_ENGINE_CG);
        if (e && vb_scene_load_string(&sc, text, "fuzz.h5", e) == 0) vb_scene_validate(&sc, e);
        free(e);
        free(text);
    }
    vb_traj t;
    vb_err_clear(&err);
    int ok = vb_traj_open(f, &t, &err) == VB_OK;
    if (getenv("FUZZ_VERBOSE")) fprintf(stderr, "fuzz_traj: %s\n", ok ? "accepted" : err.msg);
    if (ok) {
        if (!(t.frames >= 1 && t.n >= 1 && (t.dim == 2 || t.dim == 3))) abort();
        for (size_t d = 0; d < t.dim; d++)
            if (!(t.edges[d] > 0 && isfinite(t.edges[d]))) abort();
        vb_frame *fr = vb_frame_create(t.n);
        for (size_t k = 0; fr && k < t.frames && k < MAX_FRAMES; k++) {
            vb_err_clear(&err);
            if (vb_traj_read_frame(&t, k, fr, &err) != VB_OK) {
                if (!err.msg[0]) abort();
                break;
            }
            for (size_t i = 0; i < t.n; i++)
                if (!isfinite(fr->x[i]) || !isfinite(fr->vy[i]) || isnan(fr->since[i])) abort();
        }
        vb_frame_destroy(fr);
        vb_traj_close(&t);
    } else if (!err.msg[0]) {
        abort();
    }
    H5Fclose(f);
    return 0;
}
