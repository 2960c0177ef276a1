/* OSMesa backend: a core-profile context of Mesa's software rasterizer (llvmpipe). The context
 * needs a bound colour buffer to become current; it gets a tiny one, since all drawing goes to the
 * renderer's FBO. OSMesa is removed from recent Mesa releases, hence the backend interface. */
#include <GL/osmesa.h>
#include <stdlib.h>
#include <string.h>

#include "gl_api.h"

enum { DUMMY_SIDE = 4 };

typedef struct osm {
    OSMesaContext ctx;
    unsigned char buf[DUMMY_SIDE * DUMMY_SIDE * 4];
} osm;

static int osm_make_current(vb_gl_backend *b, vb_err *err) {
    osm *o = b->impl;
    if (!OSMesaMakeCurrent(o->ctx, o->buf, GL_UNSIGNED_BYTE, DUMMY_SIDE, DUMMY_SIDE))
        return vb_err_set(err, VB_ERR_RUNTIME, "render: OSMesaMakeCurrent failed");
    return VB_OK;
}

static vb_gl_proc osm_get_proc(vb_gl_backend *b, const char *name) {
    (void)b;
    OSMESAproc p = OSMesaGetProcAddress(name);
    vb_gl_proc q;
    _Static_assert(sizeof p == sizeof q, "function pointer sizes");
    memcpy(&q, &p, sizeof q);
    return q;
}

static void osm_destroy(vb_gl_backend *b) {
    if (!b) return;
    osm *o = b->impl;
    if (o) {
        OSMesaMakeCurrent(NULL, NULL, GL_UNSIGNED_BYTE, 0, 0);
        if (o->ctx) OSMesaDestroyContext(o->ctx);
        free(o);
    }
    free(b);
}

vb_gl_backend *vb_gl_osmesa_create(int major, int minor, vb_err *err) {
    vb_gl_backend *b = calloc(1, sizeof *b);
    osm *o = calloc(1, sizeof *o);
    if (!b || !o) {
        free(b);
        free(o);
        vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory creating the OSMesa context");
        return NULL;
    }
    b->name = "osmesa";
    b->make_current = osm_make_current;
    b->get_proc = osm_get_proc;
    b->destroy = osm_destroy;
    b->impl = o;
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0, OSMESA_STENCIL_BITS, 0,
                           OSMESA_ACCUM_BITS, 0, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, major, OSMESA_CONTEXT_MINOR_VERSION, minor, 0};
    o->ctx = OSMesaCreateContextAttribs(attribs, NULL);
    if (!o->ctx) {
        vb_err_set(err, VB_ERR_RUNTIME,
                   "render: OSMesaCreateContextAttribs failed for a GL %d.%d core profile "
                   "(needs Mesa with llvmpipe: Debian package libosmesa6)", major, minor);
        osm_destroy(b);
        return NULL;
    }
    if (osm_make_current(b, err) != VB_OK) {
        osm_destroy(b);
        return NULL;
    }
    return b;
}
