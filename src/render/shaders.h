/* GLSL sources embedded at build time (see embed_shaders.cmake). Internal to vb_render. */
#ifndef VB_RENDER_SHADERS_H
#define VB_RENDER_SHADERS_H

#include <stddef.h>

typedef struct vb_shader_source {
    const char *name; /* file name under shaders/, e.g. "sphere.frag.glsl" */
    const char *text; /* NUL-terminated source */
    size_t len;       /* bytes, without the NUL */
} vb_shader_source;

extern const vb_shader_source vb_shader_sources[];
extern const int vb_shader_count;

#endif
