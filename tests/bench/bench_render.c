/* Render benchmark: frames per second of the renderer (including readback) for 20000 grains at
 * 1920x1080 and 1280x720 in the top and side views, PNG write time, MP4 encode rate, and the
 * render + encode pipeline. Prints CSV on stdout:
 *   case,width,height,grains,frames,wall_ms_per_frame,fps,cpu_ms_per_frame
 * Usage: bench_render [frames (default 40)]. Each row is the fastest of REPEAT timed batches of
 * `frames` frames (the machine is shared, and other jobs only ever slow a batch down); compare
 * rows of one run, not runs. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

/* The shared synthetic scenes of the golden tests; tests/bench/CMakeLists.txt builds one source
 * per benchmark, so the scene builder is compiled in here. */
#include "../golden/synth.h"
#include "../golden/synth.c"
#include "vibro/render.h"
#include "vibro/video.h"

enum { GRAINS = 20000, REPEAT = 3 };

/* Fastest batch so far (wall time) with its CPU time. */
typedef struct best { double wall, cpu; } best;

static void keep(best *b, double wall, double cpu) {
    if (b->wall == 0.0 || wall < b->wall) {
        b->wall = wall;
        b->cpu = cpu;
    }
}

static double cpu_time(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void row(const char *name, int w, int h, int n, int frames, double wall, double cpu) {
    printf("%s,%d,%d,%d,%d,%.2f,%.2f,%.2f\n", name, w, h, n, frames, 1e3 * wall / frames, frames / wall,
           1e3 * cpu / frames);
    fflush(stdout);
}

static void die(const vb_err *e) {
    fprintf(stderr, "bench_render: %s\n", e->msg);
    exit(1);
}

/* Advance grains along their velocities (so successive frames differ, as in a movie). */
static void drift(vb_frame *f, double dt) {
    for (size_t i = 0; i < f->n; i++) {
        f->x[i] += f->vx[i] * dt;
        f->y[i] += f->vy[i] * dt;
    }
}

static vb_renderer *make(int w, int h, vb_view view, int tune, vb_err *e) {
    vb_render_params p = vb_render_params_default();
    p.width = w;
    p.height = h;
    p.view = view;
    p.tune_malloc = tune;
    vb_renderer *r = vb_render_create(&p, e);
    if (!r) die(e);
    return r;
}

static void bench_view(const char *name, vb_frame *f, int w, int h, vb_view view, int frames, int tune) {
    vb_err e;
    vb_renderer *r = make(w, h, view, tune, &e);
    vb_image *img = vb_image_create(w, h);
    for (int i = 0; i < 3; i++) /* warm-up: shader compilation and first allocations */
        if (vb_render_frame(r, f, img, &e)) die(&e);
    best b = {0, 0};
    for (int rep = 0; rep < REPEAT; rep++) {
        double t0 = vb_wall_time(), c0 = cpu_time();
        for (int i = 0; i < frames; i++) {
            drift(f, 0.01);
            if (vb_render_frame(r, f, img, &e)) die(&e);
        }
        keep(&b, vb_wall_time() - t0, cpu_time() - c0);
    }
    row(name, w, h, (int)f->n, frames, b.wall, b.cpu);
    vb_image_destroy(img);
    vb_render_destroy(r);
}

/* The same case in a child process without the malloc tuning (it is process-wide). */
static void bench_untuned(vb_frame *f, int frames) {
    pid_t pid = fork();
    if (pid == 0) {
        bench_view("top_dem_no_malloc_tuning", f, 1920, 1080, VB_VIEW_TOP, frames, 0);
        fflush(stdout);
        _exit(0);
    }
    int st;
    waitpid(pid, &st, 0);
}

int main(int argc, char **argv) {
    int frames = argc > 1 && atoi(argv[1]) > 0 ? atoi(argv[1]) : 40;
    vb_err e;
    vb_frame *cg = synth_frame(VB_FRAME_CG, GRAINS, 0.45, 0.8, 5);
    vb_frame *dem = synth_frame(VB_FRAME_DEM, GRAINS, 0.45, 0.8, 6);
    if (!cg || !dem) return 1;
    {
        /* No GL before the fork in bench_untuned: a forked child cannot use llvmpipe's threads. */
        double load[3] = {0, 0, 0};
        getloadavg(load, 3);
        printf("# %ld cpus; load average at start %.2f %.2f %.2f\n", sysconf(_SC_NPROCESSORS_ONLN), load[0], load[1],
               load[2]);
    }
    printf("case,width,height,grains,frames,wall_ms_per_frame,fps,cpu_ms_per_frame\n");
    fflush(stdout); /* before fork: the child must not print the buffered header again */
    bench_untuned(dem, frames);
    const int sizes[2][2] = {{1920, 1080}, {1280, 720}};
    for (int s = 0; s < 2; s++) {
        int w = sizes[s][0], h = sizes[s][1];
        bench_view("top_cg", cg, w, h, VB_VIEW_TOP, frames, 1);
        bench_view("top_dem", dem, w, h, VB_VIEW_TOP, frames, 1);
        bench_view("side_dem", dem, w, h, VB_VIEW_SIDE, frames, 1);
    }
    bench_view("oblique_dem", dem, 1920, 1080, VB_VIEW_OBLIQUE, frames / 2 > 0 ? frames / 2 : 1, 1);

    /* Images to write: a short rendered sequence. */
    const int W = 1920, H = 1080, NSEQ = 8;
    vb_renderer *r = make(W, H, VB_VIEW_TOP, 1, &e);
    vb_image *seq[8];
    for (int i = 0; i < NSEQ; i++) {
        seq[i] = vb_image_create(W, H);
        drift(cg, 0.05);
        if (vb_render_frame(r, cg, seq[i], &e)) die(&e);
    }
    char dir[] = "/tmp/vibro_bench_XXXXXX";
    if (!mkdtemp(dir)) return 1;
    char path[256];
    {
        int n = frames / 2 > 4 ? frames / 2 : 4;
        best b = {0, 0};
        for (int rep = 0; rep < REPEAT; rep++) {
            double t0 = vb_wall_time(), c0 = cpu_time();
            for (int i = 0; i < n; i++) {
                snprintf(path, sizeof path, "%s/f_%06d.png", dir, i);
                if (vb_png_write(path, seq[i % NSEQ], NULL, 0, 1, &e)) die(&e);
            }
            keep(&b, vb_wall_time() - t0, cpu_time() - c0);
        }
        row("png_write_level1", W, H, GRAINS, n, b.wall, b.cpu);
        for (int i = 0; i < n; i++) {
            snprintf(path, sizeof path, "%s/f_%06d.png", dir, i);
            unlink(path);
        }
    }
    static const char *presets[3] = {"veryfast", "superfast", "ultrafast"};
    for (int k = 0; k < 3; k++) {
      best b = {0, 0};
      int n = frames * 2;
      for (int rep = 0; rep < REPEAT; rep++) {
        vb_mp4_params mp = vb_mp4_params_default();
        snprintf(path, sizeof path, "%s/enc.mp4", dir);
        mp.path = path;
        mp.width = W;
        mp.height = H;
        mp.preset = presets[k];
        vb_mp4 *m = vb_mp4_open(&mp, &e);
        if (!m) die(&e);
        double t0 = vb_wall_time(), c0 = cpu_time();
        for (int i = 0; i < n; i++)
            if (vb_mp4_write(m, seq[i % NSEQ], &e)) die(&e);
        if (vb_mp4_close(m, 0, &e)) die(&e);
        keep(&b, vb_wall_time() - t0, cpu_time() - c0);
        unlink(path);
      }
      char name[64];
      snprintf(name, sizeof name, "mp4_encode_%s_crf20", presets[k]);
      row(name, W, H, GRAINS, n, b.wall, b.cpu);
    }
    for (int k = 0; k < 2; k++) {
        /* Render in this thread, encode in the writer's thread (as the frame sink does). */
        best b = {0, 0};
        int n = frames * 2;
        vb_image *img = vb_image_create(W, H);
        for (int rep = 0; rep < REPEAT; rep++) {
            vb_writer_params wp = vb_writer_params_default();
            snprintf(path, sizeof path, "%s/pipe.mp4", dir);
            wp.mp4_path = path;
            wp.mp4.preset = presets[2 * k];
            vb_writer *w = vb_writer_open(&wp, W, H, &e);
            if (!w) die(&e);
            double t0 = vb_wall_time(), c0 = cpu_time();
            for (int i = 0; i < n; i++) {
                drift(cg, 0.05);
                if (vb_render_frame(r, cg, img, &e)) die(&e);
                if (vb_writer_push(w, img, &e)) die(&e);
            }
            if (vb_writer_close(w, 0, &e)) die(&e);
            keep(&b, vb_wall_time() - t0, cpu_time() - c0);
            unlink(path);
        }
        char name[64];
        snprintf(name, sizeof name, "pipeline_top_cg_render_mp4_%s", presets[2 * k]);
        row(name, W, H, GRAINS, n, b.wall, b.cpu);
        vb_image_destroy(img);
    }
    rmdir(dir);
    double load[3] = {0, 0, 0};
    getloadavg(load, 3);
    printf("# %s; load average at end %.2f %.2f %.2f\n", vb_render_gl_info(r), load[0], load[1], load[2]);
    for (int i = 0; i < NSEQ; i++) vb_image_destroy(seq[i]);
    vb_render_destroy(r);
    vb_frame_destroy(cg);
    vb_frame_destroy(dem);
    return 0;
}
