/* Asynchronous image writer: the producer copies each image into a ring of `queue` slots and the
 * writer thread encodes them in order (PNG file and/or MP4 frame). A full ring blocks the producer,
 * so no image is dropped; the first failure is kept, reported by the next push and by close. */
#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vibro/video.h"

struct vb_writer {
    vb_writer_params p;
    char png_prefix[1024];
    char *png_text;
    vb_mp4 *mp4;
    int width, height;
    vb_image **slot;
    int nslot, head, count; /* ring: count images from head */
    int closing, failed;
    long written;
    vb_err err;             /* first failure of the thread */
    pthread_mutex_t mu;
    pthread_cond_t can_push, can_pop;
    pthread_t thread;
    int started;
};

vb_writer_params vb_writer_params_default(void) {
    vb_writer_params p;
    memset(&p, 0, sizeof p);
    p.png_level = 1;
    p.mp4 = vb_mp4_params_default();
    p.queue = 4;
    p.png_replace = 1;
    return p;
}

static int write_one(vb_writer *w, const vb_image *img, long index, vb_err *err) {
    if (w->png_prefix[0]) {
        char path[1100];
        snprintf(path, sizeof path, "%s_%06ld.png", w->png_prefix, index);
        vb_png_text t = {"vibro-scene", w->png_text};
        if (vb_png_write_commit(path, img, &t, w->png_text ? 1 : 0, w->p.png_level, w->p.png_replace, err))
            return err->code;
    }
    if (w->mp4 && vb_mp4_write(w->mp4, img, err)) return err->code;
    return VB_OK;
}

static void *writer_main(void *arg) {
    vb_writer *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (w->count == 0 && !w->closing) pthread_cond_wait(&w->can_pop, &w->mu);
        if (w->count == 0 && w->closing) break;
        vb_image *img = w->slot[w->head];
        long index = w->written;
        int failed = w->failed;
        pthread_mutex_unlock(&w->mu);
        vb_err e;
        vb_err_clear(&e);
        int rc = failed ? VB_OK : write_one(w, img, index, &e);
        pthread_mutex_lock(&w->mu);
        if (rc != VB_OK && !w->failed) {
            w->failed = 1;
            w->err = e;
        }
        if (rc == VB_OK && !failed) w->written++;
        w->head = (w->head + 1) % w->nslot;
        w->count--;
        pthread_cond_signal(&w->can_push);
    }
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

static void free_writer(vb_writer *w) {
    if (w->slot)
        for (int i = 0; i < w->nslot; i++) vb_image_destroy(w->slot[i]);
    free(w->slot);
    free(w->png_text);
    pthread_mutex_destroy(&w->mu);
    pthread_cond_destroy(&w->can_push);
    pthread_cond_destroy(&w->can_pop);
    free(w);
}

vb_writer *vb_writer_open(const vb_writer_params *p, int width, int height, vb_err *err) {
    vb_err_clear(err);
    if (p->queue < 1 || p->queue > 256) {
        vb_err_set(err, VB_ERR_INPUT, "writer queue = %d: must be in [1, 256] (images)", p->queue);
        return NULL;
    }
    if (p->png_level < 0 || p->png_level > 9) {
        vb_err_set(err, VB_ERR_INPUT, "writer png_level = %d: must be in [0, 9]", p->png_level);
        return NULL;
    }
    vb_writer *w = calloc(1, sizeof *w);
    if (!w) {
        vb_err_set(err, VB_ERR_RUNTIME, "writer: out of memory");
        return NULL;
    }
    w->p = *p;
    w->width = width;
    w->height = height;
    pthread_mutex_init(&w->mu, NULL);
    pthread_cond_init(&w->can_push, NULL);
    pthread_cond_init(&w->can_pop, NULL);
    if (p->png_prefix) snprintf(w->png_prefix, sizeof w->png_prefix, "%s", p->png_prefix);
    if (p->png_text && !(w->png_text = strdup(p->png_text))) goto oom;
    w->nslot = p->queue;
    w->slot = calloc((size_t)w->nslot, sizeof *w->slot);
    if (!w->slot) goto oom;
    for (int i = 0; i < w->nslot; i++)
        if (!(w->slot[i] = vb_image_create(width, height))) goto oom;
    if (p->mp4_path && p->mp4_path[0]) {
        vb_mp4_params mp = p->mp4;
        mp.path = p->mp4_path;
        mp.width = width;
        mp.height = height;
        w->mp4 = vb_mp4_open(&mp, err);
        if (!w->mp4) {
            free_writer(w);
            return NULL;
        }
    }
    if (pthread_create(&w->thread, NULL, writer_main, w) != 0) {
        vb_err_set(err, VB_ERR_RUNTIME, "writer: cannot start the encoding thread: %s", strerror(errno));
        vb_mp4_close(w->mp4, 1, NULL);
        free_writer(w);
        return NULL;
    }
    w->started = 1;
    return w;
oom:
    vb_err_set(err, VB_ERR_RUNTIME, "writer: out of memory for %d images of %d x %d", p->queue, width, height);
    free_writer(w);
    return NULL;
}

int vb_writer_push(vb_writer *w, const vb_image *img, vb_err *err) {
    if (img->width != w->width || img->height != w->height)
        return vb_err_set(err, VB_ERR_INPUT, "writer: image %d x %d differs from the output's %d x %d", img->width,
                          img->height, w->width, w->height);
    pthread_mutex_lock(&w->mu);
    while (w->count == w->nslot && !w->failed) pthread_cond_wait(&w->can_push, &w->mu);
    if (w->failed) {
        if (err) *err = w->err;
        pthread_mutex_unlock(&w->mu);
        return w->err.code;
    }
    int tail = (w->head + w->count) % w->nslot;
    vb_image *dst = w->slot[tail];
    pthread_mutex_unlock(&w->mu);
    /* The slot at tail is not visible to the writer thread until count grows, so the copy can
     * run without the lock while the thread encodes earlier slots. */
    memcpy(dst->rgb, img->rgb, (size_t)img->width * img->height * 3);
    pthread_mutex_lock(&w->mu);
    w->count++;
    pthread_cond_signal(&w->can_pop);
    pthread_mutex_unlock(&w->mu);
    return VB_OK;
}

long vb_writer_written(const vb_writer *w) {
    vb_writer *m = (vb_writer *)w;
    pthread_mutex_lock(&m->mu);
    long n = m->written;
    pthread_mutex_unlock(&m->mu);
    return n;
}

int vb_writer_close(vb_writer *w, int abandon, vb_err *err) {
    if (!w) return VB_OK;
    pthread_mutex_lock(&w->mu);
    w->closing = 1;
    pthread_cond_signal(&w->can_pop);
    pthread_mutex_unlock(&w->mu);
    if (w->started) pthread_join(w->thread, NULL);
    int rc = w->failed ? w->err.code : VB_OK;
    if (rc && err) *err = w->err;
    vb_err e2;
    vb_err_clear(&e2);
    int keep = !abandon && w->failed;
    int rc2 = vb_mp4_close(w->mp4, abandon ? 1 : keep ? VB_MP4_KEEP : 0, &e2);
    if (rc == VB_OK && rc2 != VB_OK) {
        rc = rc2;
        if (err) *err = e2;
    } else if (keep && w->mp4 && err) {
        size_t n = strlen(err->msg);
        snprintf(err->msg + n, sizeof err->msg - n, "; %s", e2.msg);
    }
    free_writer(w);
    return rc;
}
