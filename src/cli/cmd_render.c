/* vibro render: draw a saved H5MD trajectory again, as PNG frames and/or an MP4 movie, with the
 * scene stored in the file (render.* and output.png / output.mp4 / fps / crf / preset), changed
 * with --set. The frames go through the same sink as a live run (render and encoder threads). */
#include <getopt.h>
#include <hdf5.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "vibro/h5read.h"
#include "sink.h"

static const char *render_usage =
    "usage: vibro render TRAJ.h5 [--set KEY=VALUE]... [-o DIR] [--force] [--quiet] [--json]\n"
    "\n"
    "Render the H5MD trajectory of TRAJ.h5 (written by a run with output.trajectory = true) again,\n"
    "with the scene stored in the file. --set changes scene keys first, typically the outputs and\n"
    "the drawing: output.mp4, output.png, output.fps, output.crf, output.preset, render.view,\n"
    "render.colour, render.scale, render.cmin, render.cmax, render.width, render.height,\n"
    "render.overlay ('vibro help scene'). At least one of output.png / output.mp4 must be set.\n"
    "\n"
    "  --set KEY=VALUE  change one scene key (repeatable)\n"
    "  -o, --out DIR    directory of the outputs (default .)\n"
    "  -f, --force      overwrite existing outputs\n"
    "  -q, --quiet      no progress on stderr\n"
    "  --json           print {\"frames\", \"mp4\", \"png\", \"wall_s\"} as one JSON line\n"
    "  -h, --help       this help\n"
    "\n"
    "Example: vibro render run.h5 --set output.mp4=side.mp4 --set render.view=side\n"
    "Exit status: 0 success, 1 runtime failure, 2 bad option or file, 130 interrupted (the movie\n"
    "holds the frames drawn so far).\n";

int vb_cmd_render(int argc, char **argv) {
    const char *out_dir = ".";
    int force = 0, quiet = 0, json = 0;
    vb_scene_errors errs;
    errs.n = 0;
    char **sets = calloc((size_t)argc + 1, sizeof *sets);
    int nsets = 0;
    if (!sets) return VB_ERR_RUNTIME;
    static const struct option opts[] = {{"set", required_argument, NULL, 's'}, {"out", required_argument, NULL, 'o'},
                                         {"force", no_argument, NULL, 'f'},     {"quiet", no_argument, NULL, 'q'},
                                         {"json", no_argument, NULL, 'j'},      {"help", no_argument, NULL, 'h'},
                                         {NULL, 0, NULL, 0}};
    int c, bad = 0;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:fqh", opts, NULL)) != -1) {
        switch (c) {
        case 's': sets[nsets++] = optarg; break;
        case 'o': out_dir = optarg; break;
        case 'f': force = 1; break;
        case 'q': quiet = 1; break;
        case 'j': json = 1; break;
        case 'h': fputs(render_usage, stdout); free(sets); return VB_OK;
        default: bad = 1; break;
        }
    }
    if (bad || optind != argc - 1) {
        if (!bad) fprintf(stderr, "vibro render: give exactly one trajectory file\n");
        vb_usage_short(render_usage, "render");
        free(sets);
        return VB_ERR_INPUT;
    }
    const char *path = argv[optind];
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL); /* errors are reported below, not printed by HDF5 */
    hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) {
        fprintf(stderr, "vibro render: %s: cannot open as HDF5\n", path);
        free(sets);
        return VB_ERR_INPUT;
    }
    int rc = VB_OK;
    /* everything in the file is checked before use: it may come from anywhere */
    char *text = NULL;
    vb_traj traj;
    vb_err rerr;
    vb_err_clear(&rerr);
    int tr = vb_h5r_string(file, "/scene/text", &text, &rerr);
    int have_traj = 0;
    vb_scene sc;
    if (tr != 0) {
        if (tr > 0) fprintf(stderr, "vibro render: %s: no /scene/text (not a vibro results file)\n", path);
        else fprintf(stderr, "vibro render: %s: %s\n", path, rerr.msg);
        rc = VB_ERR_INPUT;
    } else if ((rc = vb_traj_open(file, &traj, &rerr)) != VB_OK) {
        fprintf(stderr, "vibro render: %s: %s\n", path, rerr.msg);
    } else {
        have_traj = 1;
        if (vb_scene_load_string(&sc, text, path, &errs) == 0)
            for (int i = 0; i < nsets; i++) vb_scene_set(&sc, sets[i], &errs);
        if (errs.n == 0) vb_scene_validate(&sc, &errs);
        /* the trajectory must be the one the scene describes (the scene sets the colours) */
        long want_n = sc.engine == VB_ENGINE_CG ? sc.cg.N : sc.engine == VB_ENGINE_DEM ? sc.dem.N : -1;
        size_t want_dim = sc.engine == VB_ENGINE_CG && !traj.planar ? 2 : 3;
        if (errs.n == 0 && (want_n < 0 || (size_t)want_n != traj.n || want_dim != traj.dim))
            snprintf(errs.msg[errs.n++], sizeof errs.msg[0],
                     "/particles/all/position/value holds %zu grains in %zu dimensions; the scene in /scene/text is "
                     "engine = \"%s\" with N = %ld (expected %zu dimensions): the file's parts do not belong together",
                     traj.n, traj.dim, vb_engine_name(sc.engine), want_n, want_dim);
        if (errs.n == 0 && !sc.output.mp4[0] && !sc.output.png[0])
            snprintf(errs.msg[errs.n++], sizeof errs.msg[0],
                     "output.mp4 and output.png are empty: set at least one, e.g. --set output.mp4=movie.mp4");
        if (errs.n) {
            for (int i = 0; i < errs.n; i++) fprintf(stderr, "vibro render: %s\n", errs.msg[i]);
            rc = VB_ERR_INPUT;
        }
    }
    free(text);
    if (rc != VB_OK) goto done;

    {
        const size_t nframes = traj.frames, n = traj.n;
        vb_frame *f = vb_frame_create(n);
        vb_err err;
        vb_err_clear(&err);
        if (!f) {
            fprintf(stderr, "vibro render: out of memory for %zu grains\n", n);
            rc = VB_ERR_RUNTIME;
        }
        /* every frame is checked before the outputs are created: a bad file leaves nothing behind */
        for (size_t k = 0; rc == VB_OK && k < nframes; k++) {
            if (vb_traj_read_frame(&traj, k, f, &err) != VB_OK) {
                fprintf(stderr, "vibro render: %s: %s\n", path, err.msg);
                rc = err.code;
            }
        }
        vb_sink *sink = NULL;
        if (rc == VB_OK) {
            sink = vb_sink_open(&sc, out_dir, force, &err);
            if (!sink) {
                fprintf(stderr, "vibro render: %s\n", err.code ? err.msg : "no image output requested");
                rc = err.code ? err.code : VB_ERR_INPUT;
            }
        }
        if (rc == VB_OK) {
            vb_install_signal_handlers();
            f->sigma = 1.0;
            f->phi = M_PI * (double)n / (4.0 * traj.edges[0] * traj.edges[1]); /* 2D packing fraction, sigma = 1 */
            f->tau_s = sc.engine == VB_ENGINE_CG ? sc.cg.tau_s : 0.0;
            snprintf(f->label, sizeof f->label, "%s", sc.run.label);
            vb_progress prog;
            vb_progress_begin(&prog, "render", (double)nframes, quiet);
            double t0 = vb_wall_time();
            size_t k = 0;
            for (; k < nframes && rc == VB_OK; k++) {
                if (vb_cancel_requested()) {
                    rc = VB_ERR_CANCEL;
                    break;
                }
                if (vb_traj_read_frame(&traj, k, f, &err) != VB_OK) {
                    fprintf(stderr, "vibro render: %s: %s\n", path, err.msg);
                    rc = err.code;
                    break;
                }
                double sum = 0.0;
                for (size_t i = 0; i < n; i++) sum += f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i];
                f->T = n ? 0.5 * sum / (double)n : 0.0; /* T = (m/2)<vx^2 + vy^2>, m = 1 (paper eq. 1) */
                if (vb_sink_push(sink, f, &err) != VB_OK) {
                    fprintf(stderr, "vibro render: %s\n", err.msg);
                    rc = err.code ? err.code : VB_ERR_RUNTIME;
                    break;
                }
                vb_progress_update(&prog, (double)(k + 1), "frames/s", (k + 1) / fmax(vb_wall_time() - t0, 1e-9));
            }
            vb_err e2;
            vb_err_clear(&e2);
            int rc2 = vb_sink_close(sink, &e2);
            vb_progress_end(&prog);
            if (rc2 != VB_OK) {
                fprintf(stderr, "vibro render: %s\n", e2.msg);
                if (rc == VB_OK) rc = rc2;
            }
            if (json) {
                cJSON *o = cJSON_CreateObject();
                cJSON_AddNumberToObject(o, "frames", (double)k);
                cJSON_AddStringToObject(o, "mp4", sc.output.mp4);
                cJSON_AddStringToObject(o, "png", sc.output.png);
                cJSON_AddNumberToObject(o, "wall_s", vb_wall_time() - t0);
                /* as vibro run's: "ok", "interrupted" or "failed" (then "error") */
                cJSON_AddStringToObject(o, "status", rc == VB_OK ? "ok" : rc == VB_ERR_CANCEL ? "interrupted" : "failed");
                if (rc != VB_OK && rc != VB_ERR_CANCEL)
                    cJSON_AddStringToObject(o, "error", e2.code ? e2.msg : err.code ? err.msg : "see the messages on stderr");
                vb_json_print(o);
                cJSON_Delete(o);
            }
        }
        vb_frame_destroy(f);
    }
done:
    if (have_traj) vb_traj_close(&traj);
    H5Fclose(file);
    free(sets);
    return rc;
}
