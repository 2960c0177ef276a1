/* Frame sink: engine thread -> [frame queue] -> render thread -> [image queue] -> writer thread.
 * The render thread owns the GL context (contexts are per thread); the writer (vb_writer) owns
 * the PNG / MP4 files. Both queues are bounded and block when full, so no frame is dropped and the
 * memory stays fixed. Outputs are written under temporary names and renamed when complete. */
#include "sink.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"

int vb_png_sequence_exists(const char *prefix, char *found, size_t len) {
    char dir[1024];
    snprintf(dir, sizeof dir, "%s", prefix);
    char *slash = strrchr(dir, '/');
    const char *base = slash ? prefix + (slash - dir) + 1 : prefix;
    if (slash)
        *slash = slash == dir ? (slash[1] = 0, '/') : 0;
    else
        snprintf(dir, sizeof dir, ".");
    DIR *d = opendir(dir);
    if (!d) return 0;
    size_t nb = strlen(base);
    struct dirent *e;
    int hit = 0;
    while (!hit && (e = readdir(d))) {
        const char *n = e->d_name;
        if (strncmp(n, base, nb) != 0 || n[nb] != '_') continue;
        int k = 0;
        while (k < 6 && n[nb + 1 + k] >= '0' && n[nb + 1 + k] <= '9') k++;
        if (k == 6 && !strcmp(n + nb + 7, ".png")) {
            hit = 1;
            snprintf(found, len, "%s%s%s", slash ? dir : "", slash && strcmp(dir, "/") ? "/" : "", n);
        }
    }
    closedir(d);
    return hit;
}


#if defined(__has_include)
#if __has_include("vibro/render.h")
#define SINK_HAVE_RENDER 1
#endif
#endif

#ifndef SINK_HAVE_RENDER
/* Built without the renderer (VIBRO_RENDER=OFF): a scene that asks for images is an error. */
struct vb_sink { long frames; };

vb_sink *vb_sink_open(const vb_scene *sc, const char *out_dir, int force, vb_err *err) {
    (void)out_dir;
    (void)force;
    vb_err_clear(err);
    if (sc->output.mp4[0] || sc->output.png[0])
        vb_err_set(err, VB_ERR_INPUT, "output.png / output.mp4: this vibro was built without the renderer (VIBRO_RENDER=OFF)");
    return NULL;
}
int vb_sink_push(vb_sink *s, const vb_frame *f, vb_err *err) { (void)s; (void)f; return vb_err_set(err, VB_ERR_RUNTIME, "no renderer"); }
int vb_sink_push_panels(vb_sink *s, const vb_frame *const *f, int n, vb_err *err) { (void)s; (void)f; (void)n; return vb_err_set(err, VB_ERR_RUNTIME, "no renderer"); }
int vb_sink_close(vb_sink *s, vb_err *err) { (void)s; (void)err; return VB_OK; }
long vb_sink_frames(const vb_sink *s) { return s ? s->frames : 0; }
#else

#include "vibro/render.h"
#include "vibro/video.h"

enum { FRAME_QUEUE = 3 }; /* frame sets waiting for the render thread */

struct vb_sink {
    vb_render_params rp;
    int npanels;
    vb_writer *writer;
    vb_frame *slot[FRAME_QUEUE][VB_MAX_PANELS];
    int head, count, closing, failed;
    int ready;          /* render thread: 1 = renderer created, -1 = creation failed */
    long frames;
    vb_err err;         /* first failure of the render thread (or the writer, seen by it) */
    char still[1024];   /* PNG still path ("" = none) */
    int force;          /* outputs may replace existing files (--force) */
    double still_t;     /* its time; < 0 = the last frame */
    char *scene_text;   /* stored in the still */
    pthread_mutex_t mu;
    pthread_cond_t can_push, can_pop, ready_cv;
    pthread_t thread;
};

static int parse_view(const char *s) {
    return !strcmp(s, "side") ? VB_VIEW_SIDE : !strcmp(s, "oblique") ? VB_VIEW_OBLIQUE : VB_VIEW_TOP;
}

static int parse_colour(const char *s) {
    return !strcmp(s, "phase") ? VB_COLOUR_PHASE : !strcmp(s, "sync") ? VB_COLOUR_SYNC
         : !strcmp(s, "plain") ? VB_COLOUR_PLAIN : VB_COLOUR_ENERGY;
}

/* mkdir -p of the directory part of path. */
static int make_parent(const char *path, vb_err *err) {
    char buf[1024];
    snprintf(buf, sizeof buf, "%s", path);
    char *slash = strrchr(buf, '/');
    if (!slash || slash == buf) return VB_OK;
    *slash = 0;
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(buf, 0777) != 0 && errno != EEXIST)
            return vb_err_set(err, VB_ERR_RUNTIME, "cannot create directory %s: %s", buf, strerror(errno));
        *p = '/';
    }
    if (mkdir(buf, 0777) != 0 && errno != EEXIST)
        return vb_err_set(err, VB_ERR_RUNTIME, "cannot create directory %s: %s", buf, strerror(errno));
    return VB_OK;
}

static void *render_main(void *arg) {
    vb_sink *s = arg;
    vb_err e;
    vb_renderer *r = vb_render_create(&s->rp, &e);
    vb_image *img = r ? vb_image_create(s->rp.width, s->rp.height) : NULL;
    pthread_mutex_lock(&s->mu);
    if (!r || !img) {
        if (r) vb_err_set(&e, VB_ERR_RUNTIME, "render: out of memory for a %d x %d image", s->rp.width, s->rp.height);
        s->err = e;
        s->ready = -1;
        pthread_cond_signal(&s->ready_cv);
        pthread_mutex_unlock(&s->mu);
        vb_render_destroy(r);
        return NULL;
    }
    vb_log(VB_LOG_DEBUG, "render: %s", vb_render_gl_info(r));
    vb_image *still = s->still[0] && s->still_t < 0 ? vb_image_create(s->rp.width, s->rp.height) : NULL;
    int have_still = 0, still_done = 0;
    s->ready = 1;
    pthread_cond_signal(&s->ready_cv);
    for (;;) {
        while (s->count == 0 && !s->closing) pthread_cond_wait(&s->can_pop, &s->mu);
        if (s->count == 0) break;
        vb_frame **set = s->slot[s->head];
        int failed = s->failed;
        pthread_mutex_unlock(&s->mu);
        int rc = VB_OK;
        vb_err_clear(&e);
        if (!failed) {
            rc = vb_render_panels(r, (const vb_frame *const *)set, s->npanels, img, &e);
            if (rc == VB_OK && s->writer) rc = vb_writer_push(s->writer, img, &e);
            /* the still: the first frame at or after still_t, or (still_t < 0) the last one */
            if (rc == VB_OK && s->still[0] && !still_done) {
                if (s->still_t < 0) {
                    memcpy(still->rgb, img->rgb, (size_t)3 * (size_t)img->width * (size_t)img->height);
                    have_still = 1;
                } else if (set[0]->t >= s->still_t * (1 - 1e-12)) {
                    vb_png_text txt = {"vibro-scene", s->scene_text ? s->scene_text : ""};
                    rc = vb_png_write_commit(s->still, img, &txt, 1, 6, s->force, &e);
                    still_done = 1;
                }
            }
        }
        pthread_mutex_lock(&s->mu);
        if (rc != VB_OK && !s->failed) {
            s->failed = 1;
            s->err = e;
        }
        s->head = (s->head + 1) % FRAME_QUEUE;
        s->count--;
        pthread_cond_signal(&s->can_push);
    }
    if (have_still && !still_done) {
        vb_png_text txt = {"vibro-scene", s->scene_text ? s->scene_text : ""};
        vb_err_clear(&e);
        if (vb_png_write_commit(s->still, still, &txt, 1, 6, s->force, &e) != VB_OK && !s->failed) {
            s->failed = 1;
            s->err = e;
        }
    }
    pthread_mutex_unlock(&s->mu);
    vb_image_destroy(still);
    vb_image_destroy(img);
    vb_render_destroy(r);
    return NULL;
}

static void free_sink(vb_sink *s) {
    free(s->scene_text);
    for (int q = 0; q < FRAME_QUEUE; q++)
        for (int k = 0; k < VB_MAX_PANELS; k++) vb_frame_destroy(s->slot[q][k]);
    pthread_mutex_destroy(&s->mu);
    pthread_cond_destroy(&s->can_push);
    pthread_cond_destroy(&s->can_pop);
    pthread_cond_destroy(&s->ready_cv);
    free(s);
}

/* Lab-frame vertical window of the side / oblique views: the plates' full stroke, so that their
 * motion shows (z_floor = A sin(2 pi f t) spans [-A, A]), over every panel. */
static void z_window(const vb_scene *sc, vb_render_params *rp) {
    int n = sc->npanels > 0 ? sc->npanels : 1;
    double lo = 1e300, hi = -1e300;
    for (int k = 0; k < n; k++) {
        vb_scene one;
        const vb_scene *p = sc;
        if (sc->npanels > 0) {
            vb_scene_errors errs;
            errs.n = 0;
            if (vb_scene_panel_resolve(sc, k, &one, &errs) != 0) continue;
            p = &one;
        }
        if (p->engine != VB_ENGINE_DEM) continue;
        lo = fmin(lo, -p->dem.A - 0.25);
        hi = fmax(hi, p->dem.A + p->dem.h + 0.25);
    }
    if (lo < hi) {
        rp->zmin = lo;
        rp->zmax = hi;
    }
}

vb_sink *vb_sink_open(const vb_scene *sc, const char *out_dir, int force, vb_err *err) {
    vb_err_clear(err);
    const vb_scene_output *o = &sc->output;
    if (!o->mp4[0] && !o->png[0] && !o->still[0]) return NULL;
    char mp4[1024] = "", png[1024] = "", first[1100], still[1024] = "", found[1300];
    struct stat pst;
    if (o->still[0]) vb_join_path(still, sizeof still, out_dir, o->still);
    if (o->mp4[0]) vb_join_path(mp4, sizeof mp4, out_dir, o->mp4);
    const char *paths[2] = {still, mp4};
    for (int k = 0; k < 2; k++)
        if (paths[k][0] && stat(paths[k], &pst) == 0 && S_ISDIR(pst.st_mode)) {
            vb_err_set(err, VB_ERR_INPUT, "%s: is a directory; an output must be a file name (also with --force)", paths[k]);
            return NULL;
        }
    if (!force && still[0] && access(still, F_OK) == 0) {
        vb_err_set(err, VB_ERR_INPUT, "output.still = \"%s\": %s exists; use --force to overwrite", o->still, still);
        return NULL;
    }
    if (still[0] && make_parent(still, err)) return NULL;
    if (o->png[0]) vb_join_path(png, sizeof png, out_dir, o->png);
    snprintf(first, sizeof first, "%s_000000.png", png);
    if (!force && mp4[0] && access(mp4, F_OK) == 0) {
        vb_err_set(err, VB_ERR_INPUT, "output.mp4 = \"%s\": %s exists; use --force to overwrite", o->mp4, mp4);
        return NULL;
    }
    if (!force && png[0] && vb_png_sequence_exists(png, found, sizeof found)) {
        vb_err_set(err, VB_ERR_INPUT, "output.png = \"%s\": %s exists; use --force to overwrite the sequence", o->png, found);
        return NULL;
    }
    if ((mp4[0] && make_parent(mp4, err)) || (png[0] && make_parent(first, err))) return NULL;

    vb_sink *s = calloc(1, sizeof *s);
    if (!s) {
        vb_err_set(err, VB_ERR_RUNTIME, "sink: out of memory");
        return NULL;
    }
    pthread_mutex_init(&s->mu, NULL);
    pthread_cond_init(&s->can_push, NULL);
    pthread_cond_init(&s->can_pop, NULL);
    pthread_cond_init(&s->ready_cv, NULL);
    s->npanels = sc->npanels > 0 ? sc->npanels : 1;
    vb_render_params rp = vb_render_params_default();
    const vb_scene_render *rd = &sc->render;
    rp.width = rd->width;
    rp.height = rd->height;
    rp.view = parse_view(rd->view);
    rp.colour = parse_colour(rd->colour);
    rp.scale = !strcmp(rd->scale, "linear") ? VB_SCALE_LINEAR : VB_SCALE_LOG;
    rp.theme = !strcmp(rd->theme, "light") ? VB_THEME_LIGHT : VB_THEME_DARK;
    rp.cmin = rd->cmin;
    rp.cmax = rd->cmax;
    rp.overlay = rd->overlay;
    z_window(sc, &rp);
    if (vb_render_params_check(&rp, err)) {
        free_sink(s);
        return NULL;
    }
    s->rp = rp;

    snprintf(s->still, sizeof s->still, "%s", still);
    s->force = force;
    s->still_t = o->still_t;
    s->scene_text = vb_scene_to_string(sc);
    if (mp4[0] || png[0]) {
        vb_writer_params wp = vb_writer_params_default();
        wp.png_prefix = png;
        wp.png_text = s->scene_text;
        wp.mp4_path = mp4;
        wp.mp4.fps = o->fps;
        wp.mp4.crf = o->crf;
        wp.mp4.preset = o->preset;
        wp.mp4.replace = force;
        wp.png_replace = force;
        s->writer = vb_writer_open(&wp, rp.width, rp.height, err);
        if (!s->writer) {
            free_sink(s);
            return NULL;
        }
    }
    if (pthread_create(&s->thread, NULL, render_main, s) != 0) {
        vb_err_set(err, VB_ERR_RUNTIME, "sink: cannot start the render thread: %s", strerror(errno));
        if (s->writer) vb_writer_close(s->writer, 1, NULL);
        free_sink(s);
        return NULL;
    }
    pthread_mutex_lock(&s->mu);
    while (s->ready == 0) pthread_cond_wait(&s->ready_cv, &s->mu);
    int ok = s->ready > 0;
    pthread_mutex_unlock(&s->mu);
    if (!ok) {
        pthread_join(s->thread, NULL);
        if (err) *err = s->err;
        if (s->writer) vb_writer_close(s->writer, 1, NULL);
        free_sink(s);
        return NULL;
    }
    return s;
}

int vb_sink_push_panels(vb_sink *s, const vb_frame *const *frames, int n, vb_err *err) {
    if (n != s->npanels)
        return vb_err_set(err, VB_ERR_INPUT, "sink: %d frames pushed, the sink draws %d panels", n, s->npanels);
    pthread_mutex_lock(&s->mu);
    while (s->count == FRAME_QUEUE && !s->failed) pthread_cond_wait(&s->can_push, &s->mu);
    if (s->failed) {
        if (err) *err = s->err;
        pthread_mutex_unlock(&s->mu);
        return s->err.code;
    }
    int tail = (s->head + s->count) % FRAME_QUEUE;
    pthread_mutex_unlock(&s->mu);
    /* Slot tail is invisible to the render thread until count grows: copy without the lock. */
    for (int k = 0; k < n; k++) {
        if (!s->slot[tail][k] && !(s->slot[tail][k] = vb_frame_create(frames[k]->n)))
            return vb_err_set(err, VB_ERR_RUNTIME, "sink: out of memory copying a frame of %zu grains", frames[k]->n);
        if (vb_frame_copy(s->slot[tail][k], frames[k]) != 0)
            return vb_err_set(err, VB_ERR_RUNTIME, "sink: out of memory copying a frame of %zu grains", frames[k]->n);
    }
    pthread_mutex_lock(&s->mu);
    s->count++;
    s->frames++;
    pthread_cond_signal(&s->can_pop);
    pthread_mutex_unlock(&s->mu);
    return VB_OK;
}

int vb_sink_push(vb_sink *s, const vb_frame *f, vb_err *err) {
    const vb_frame *one[1] = {f};
    return vb_sink_push_panels(s, one, 1, err);
}

long vb_sink_frames(const vb_sink *s) { return s ? s->frames : 0; }

int vb_sink_close(vb_sink *s, vb_err *err) {
    if (!s) return VB_OK;
    pthread_mutex_lock(&s->mu);
    s->closing = 1;
    pthread_cond_signal(&s->can_pop);
    pthread_mutex_unlock(&s->mu);
    pthread_join(s->thread, NULL);
    int rc = s->failed ? s->err.code : VB_OK;
    if (rc && err) *err = s->err;
    /* A render failure still finishes the movie with the frames written; after a writer failure
     * the writer keeps its partial file (path.part) and its message names it. */
    vb_err e2;
    vb_err_clear(&e2);
    int rc2 = s->writer ? vb_writer_close(s->writer, 0, &e2) : VB_OK;
    if (rc == VB_OK && rc2 != VB_OK) {
        rc = rc2;
        if (err) *err = e2;
    } else if (rc != VB_OK && err) {
        const char *kept = strstr(e2.msg, "the partial movie ");
        size_t n = strlen(err->msg);
        if (kept && !strstr(err->msg, "the partial movie ")) snprintf(err->msg + n, sizeof err->msg - n, "; %s", kept);
    }
    free_sink(s);
    return rc;
}
#endif
