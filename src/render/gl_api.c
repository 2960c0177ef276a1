/* Loading of GL entry points through a context backend. */
#include "gl_api.h"

#include <string.h>

int vb_gl_load(vb_gl *gl, vb_gl_backend *b, vb_err *err) {
    memset(gl, 0, sizeof *gl);
    /* Function pointers are converted through vb_gl_proc, which POSIX (dlsym) guarantees. */
#define VB_GL_LOAD(ret, fn, args)                                                               \
    {                                                                                             \
        vb_gl_proc p = b->get_proc(b, "gl" #fn);                                                \
        if (!p)                                                                                   \
            return vb_err_set(err, VB_ERR_RUNTIME, "render: GL entry point gl%s not provided by the %s backend", \
                              #fn, b->name);                                                    \
        memcpy(&gl->fn, &p, sizeof p);                                                          \
    }
    VB_GL_FUNCS(VB_GL_LOAD)
#undef VB_GL_LOAD
    return VB_OK;
}

const char *vb_gl_error_name(GLenum e) {
    switch (e) {
    case GL_NO_ERROR: return "GL_NO_ERROR";
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
    default: return "unknown GL error";
    }
}
