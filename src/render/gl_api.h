/* GL context backends and the table of GL entry points vb_render uses. Internal to vb_render.
 * A backend owns one GL >= 3.3 core-profile context; the renderer draws into its own FBO, so the
 * backend's default framebuffer is never read. Entry points are loaded through the backend's
 * get_proc (OSMesaGetProcAddress, eglGetProcAddress, ...), never by linking libGL. */
#ifndef VB_RENDER_GL_API_H
#define VB_RENDER_GL_API_H

#include <GL/glcorearb.h>
#include "vibro/common.h"

typedef void (*vb_gl_proc)(void);

typedef struct vb_gl_backend vb_gl_backend;
struct vb_gl_backend {
    const char *name;                                           /* "osmesa" */
    int (*make_current)(vb_gl_backend *b, vb_err *err);         /* bind to the calling thread */
    vb_gl_proc (*get_proc)(vb_gl_backend *b, const char *name); /* NULL when unknown */
    void (*destroy)(vb_gl_backend *b);
    void *impl;
};

/* OSMesa (Mesa llvmpipe on the CPU), core profile of at least major.minor. */
vb_gl_backend *vb_gl_osmesa_create(int major, int minor, vb_err *err);

/* X(return type, name, parameter list) for every GL function vb_render calls. */
#define VB_GL_FUNCS(X)                                                                            \
    X(void, Viewport, (GLint x, GLint y, GLsizei w, GLsizei h))                                  \
    X(void, Scissor, (GLint x, GLint y, GLsizei w, GLsizei h))                                   \
    X(void, Enable, (GLenum cap))                                                                \
    X(void, Disable, (GLenum cap))                                                               \
    X(void, ClearColor, (GLfloat r, GLfloat g, GLfloat b, GLfloat a))                            \
    X(void, ClearDepth, (GLdouble d))                                                            \
    X(void, Clear, (GLbitfield mask))                                                            \
    X(void, DepthFunc, (GLenum f))                                                               \
    X(void, DepthMask, (GLboolean f))                                                            \
    X(void, BlendFunc, (GLenum s, GLenum d))                                                     \
    X(void, Finish, (void))                                                                      \
    X(GLenum, GetError, (void))                                                                  \
    X(const GLubyte *, GetString, (GLenum name))                                                 \
    X(void, GetIntegerv, (GLenum pname, GLint *v))                                               \
    X(void, PixelStorei, (GLenum pname, GLint v))                                                \
    X(void, ReadPixels, (GLint x, GLint y, GLsizei w, GLsizei h, GLenum f, GLenum t, void *p))   \
    X(void, GenFramebuffers, (GLsizei n, GLuint *ids))                                           \
    X(void, DeleteFramebuffers, (GLsizei n, const GLuint *ids))                                  \
    X(void, BindFramebuffer, (GLenum target, GLuint id))                                         \
    X(void, FramebufferRenderbuffer, (GLenum t, GLenum a, GLenum rt, GLuint rb))                 \
    X(GLenum, CheckFramebufferStatus, (GLenum target))                                           \
    X(void, GenRenderbuffers, (GLsizei n, GLuint *ids))                                          \
    X(void, DeleteRenderbuffers, (GLsizei n, const GLuint *ids))                                 \
    X(void, BindRenderbuffer, (GLenum target, GLuint id))                                        \
    X(void, RenderbufferStorage, (GLenum t, GLenum fmt, GLsizei w, GLsizei h))                   \
    X(GLuint, CreateShader, (GLenum type))                                                       \
    X(void, ShaderSource, (GLuint s, GLsizei n, const GLchar *const *src, const GLint *len))     \
    X(void, CompileShader, (GLuint s))                                                           \
    X(void, GetShaderiv, (GLuint s, GLenum pname, GLint *v))                                     \
    X(void, GetShaderInfoLog, (GLuint s, GLsizei max, GLsizei *len, GLchar *log))                \
    X(void, DeleteShader, (GLuint s))                                                            \
    X(GLuint, CreateProgram, (void))                                                             \
    X(void, AttachShader, (GLuint p, GLuint s))                                                  \
    X(void, LinkProgram, (GLuint p))                                                             \
    X(void, GetProgramiv, (GLuint p, GLenum pname, GLint *v))                                    \
    X(void, GetProgramInfoLog, (GLuint p, GLsizei max, GLsizei *len, GLchar *log))               \
    X(void, DeleteProgram, (GLuint p))                                                           \
    X(void, UseProgram, (GLuint p))                                                              \
    X(GLint, GetUniformLocation, (GLuint p, const GLchar *name))                                 \
    X(void, Uniform1f, (GLint loc, GLfloat v))                                                   \
    X(void, Uniform1i, (GLint loc, GLint v))                                                     \
    X(void, Uniform3f, (GLint loc, GLfloat a, GLfloat b, GLfloat c))                             \
    X(void, Uniform4f, (GLint loc, GLfloat a, GLfloat b, GLfloat c, GLfloat d))                  \
    X(void, UniformMatrix4fv, (GLint loc, GLsizei n, GLboolean tr, const GLfloat *m))            \
    X(void, UniformMatrix3fv, (GLint loc, GLsizei n, GLboolean tr, const GLfloat *m))            \
    X(void, GenVertexArrays, (GLsizei n, GLuint *ids))                                           \
    X(void, DeleteVertexArrays, (GLsizei n, const GLuint *ids))                                  \
    X(void, BindVertexArray, (GLuint id))                                                        \
    X(void, GenBuffers, (GLsizei n, GLuint *ids))                                                \
    X(void, DeleteBuffers, (GLsizei n, const GLuint *ids))                                       \
    X(void, BindBuffer, (GLenum target, GLuint id))                                              \
    X(void, BufferData, (GLenum target, GLsizeiptr size, const void *data, GLenum usage))        \
    X(void, EnableVertexAttribArray, (GLuint i))                                                 \
    X(void, VertexAttribPointer, (GLuint i, GLint n, GLenum t, GLboolean norm, GLsizei stride,   \
                                  const void *off))                                              \
    X(void, VertexAttribDivisor, (GLuint i, GLuint d))                                           \
    X(void, DrawArrays, (GLenum mode, GLint first, GLsizei count))                               \
    X(void, DrawArraysInstanced, (GLenum mode, GLint first, GLsizei count, GLsizei inst))

typedef struct vb_gl {
#define VB_GL_MEMBER(ret, name, args) ret(APIENTRY *name) args;
    VB_GL_FUNCS(VB_GL_MEMBER)
#undef VB_GL_MEMBER
} vb_gl;

/* Fill gl from the backend; fails naming the first missing entry point. */
int vb_gl_load(vb_gl *gl, vb_gl_backend *b, vb_err *err);
/* Name of a GL error code ("GL_INVALID_OPERATION"). */
const char *vb_gl_error_name(GLenum e);

#endif
