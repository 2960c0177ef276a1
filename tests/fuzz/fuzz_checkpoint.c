/* libFuzzer target for the checkpoint reader of `vibro run --resume`: vb_ck_read (types, shapes,
 * the checksum), the scene in /scene/text, the runner's check of the snapshot against the scene,
 * and the engine's restore of the snapshot and the record (vb_cg_restore, vb_dem_restore and the
 * runners' record readers), on in-memory HDF5 files built from structure-aware recipes
 * (h5recipe.h). With bit 0 of the recipe's flag byte set, the harness first writes the right
 * /checkpoint/crc32, so that mutations reach past the checksum into the snapshot readers (a
 * damaged file fails the checksum; this is what a file edited on purpose looks like).
 * Properties beyond "no crash, no hang, no sanitizer report": every refusal has a message. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "h5recipe.h"
#include "runner.h"
#include "vibro/h5read.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Largest scene the harness restores (grains): keeps an input's work and memory small. */
#define MAX_GRAINS 5000

static void fix_crc(hid_t f) {
    vb_err err;
    vb_bytes eng = {0}, rec = {0};
    char *text = NULL, *at = NULL;
    double t = 0;
    if (vb_h5r_string(f, "/scene/text", &text, &err) == 0 && vb_h5r_snap(f, "/checkpoint/engine", &eng, &err) == 0 &&
        vb_h5r_snap(f, "/checkpoint/record", &rec, &err) == 0 &&
        vb_h5r_attr_double(f, "/checkpoint", "t", &t, &err) == 0 &&
        vb_h5r_attr_string(f, "/checkpoint", "at", &at, &err) == 0) {
        long long crc = vb_ck_crc32(&eng, &rec, text, t, at);
        hid_t g = H5Oopen(f, "/checkpoint", H5P_DEFAULT);
        if (g >= 0) {
            if (H5Aexists(g, "crc32") > 0) H5Adelete(g, "crc32");
            hid_t s = H5Screate(H5S_SCALAR);
            hid_t a = H5Acreate2(g, "crc32", H5T_NATIVE_LLONG, s, H5P_DEFAULT, H5P_DEFAULT);
            if (a >= 0) {
                H5Awrite(a, H5T_NATIVE_LLONG, &crc);
                H5Aclose(a);
            }
            H5Sclose(s);
            H5Oclose(g);
        }
    }
    free(text);
    free(at);
    vb_bytes_free(&eng);
    vb_bytes_free(&rec);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size > 1 << 21) return 0;
    vb_h5r_set_limit((size_t)64 << 20); /* the harness's memory bound (a real run allows 16 GiB) */
    vb_log_set_level(VB_LOG_ERROR);
    unsigned flags;
    hid_t f = recipe_build(data, size, &flags);
    if (f < 0) return 0;
    if (flags & 1) fix_crc(f);
    vb_checkpoint ck;
    vb_err err;
    vb_err_clear(&err);
    int rc = vb_ck_read(f, &ck, &err);
    H5Fclose(f);
    const int verbose = getenv("FUZZ_VERBOSE") != NULL;
    if (verbose && rc != VB_OK) fprintf(stderr, "fuzz_checkpoint: %s\n", err.msg);
    if (rc != VB_OK) {
        if (!err.msg[0]) abort();
        return 0;
    }
    vb_scene sc;
    vb_scene_errors *e = calloc(1, sizeof *e);
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    if (e && vb_scene_load_string(&sc, ck.text, "fuzz.h5", e) == 0) vb_scene_validate(&sc, e);
    const vb_runner_ops *ops = e && e->n == 0 ? vb_runner_for(sc.engine) : NULL;
    long n = sc.engine == VB_ENGINE_CG ? sc.cg.N : sc.dem.N;
    vb_err_clear(&err);
    if (ops && n <= MAX_GRAINS && sc.run.threads <= 2) {
        if (ops->check(&sc, &ck.eng, &ck.rec, &err) == VB_OK) {
            void *st = NULL;
            double t = -1;
            vb_err_clear(&err);
            rc = ops->resume(&sc, &ck.eng, &ck.rec, &st, &t, &err);
            if (verbose) fprintf(stderr, "fuzz_checkpoint: %s\n", rc == VB_OK ? "restored" : err.msg);
            if (rc != VB_OK && !err.msg[0]) abort();
            if (st) ops->close(st);
        } else {
            if (verbose) fprintf(stderr, "fuzz_checkpoint: %s\n", err.msg);
            if (!err.msg[0]) abort();
        }
    } else if (verbose) {
        fprintf(stderr, "fuzz_checkpoint: scene refused or too large (%d errors)\n", e ? e->n : -1);
    }
    free(e);
    vb_ck_free(&ck);
    return 0;
}
