/* The renderer: GL programs and FBO, per-view cameras, instanced sphere impostors, layouts and
 * overlays. Drawing order per image: clear, per panel (GL) grains and plates, one readback of the
 * whole FBO (rows flipped to top-down while packing RGBA to RGB), then text, colour bar and scale
 * bars on the CPU image. */
#include <malloc.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gl_api.h"
#include "render_internal.h"
#include "shaders.h"

/* ---- parameters ------------------------------------------------------------------------- */

vb_render_params vb_render_params_default(void) {
    vb_render_params p;
    memset(&p, 0, sizeof p);
    p.width = 1280;
    p.height = 720;
    p.view = VB_VIEW_TOP;
    p.colour = VB_COLOUR_ENERGY;
    p.scale = VB_SCALE_LOG;
    p.theme = VB_THEME_DARK;
    p.cmin = 0.0;
    p.cmax = 0.0;
    p.overlay = 1;
    p.slab_width = 2.5;
    p.slab_y = -1.0;
    p.side_rows = 0;
    p.zmin = 0.0;
    p.zmax = 0.0;
    p.elevation_deg = 35.0;
    p.azimuth_deg = 25.0;
    p.font_file = NULL;
    p.backend = VB_GL_OSMESA;
    p.tune_malloc = 1;
    return p;
}

int vb_render_params_check(const vb_render_params *p, vb_err *err) {
    if (p->width < 16 || p->width > 8192 || p->width % 2)
        return vb_err_set(err, VB_ERR_INPUT, "render.width = %d: must be even and in [16, 8192] (pixels)", p->width);
    if (p->height < 16 || p->height > 8192 || p->height % 2)
        return vb_err_set(err, VB_ERR_INPUT, "render.height = %d: must be even and in [16, 8192] (pixels)", p->height);
    if ((unsigned)p->view > VB_VIEW_OBLIQUE)
        return vb_err_set(err, VB_ERR_INPUT, "render.view = %d: must be top (0), side (1) or oblique (2)", (int)p->view);
    if ((unsigned)p->colour > VB_COLOUR_PLAIN)
        return vb_err_set(err, VB_ERR_INPUT, "render.colour = %d: must be energy (0), phase (1), sync (2) or plain (3)",
                          (int)p->colour);
    if ((unsigned)p->scale > VB_SCALE_LINEAR)
        return vb_err_set(err, VB_ERR_INPUT, "render.scale = %d: must be log (0) or linear (1)", (int)p->scale);
    if ((unsigned)p->theme > VB_THEME_LIGHT)
        return vb_err_set(err, VB_ERR_INPUT, "render.theme = %d: must be dark (0) or light (1)", (int)p->theme);
    if (!isfinite(p->cmin) || !isfinite(p->cmax))
        return vb_err_set(err, VB_ERR_INPUT, "render.cmin, cmax = %g, %g: must be finite (energy units)", p->cmin, p->cmax);
    if (p->scale == VB_SCALE_LOG && p->cmin < p->cmax && p->cmin <= 0.0)
        return vb_err_set(err, VB_ERR_INPUT, "render.cmin = %g: must be > 0 with a log scale (energy units)", p->cmin);
    if (!(p->slab_width > 0.0) || !isfinite(p->slab_width))
        return vb_err_set(err, VB_ERR_INPUT, "render.slab_width = %g: must be > 0 (grain diameters)", p->slab_width);
    if (p->side_rows < 0 || p->side_rows > 64)
        return vb_err_set(err, VB_ERR_INPUT, "render.side_rows = %d: must be in [0, 64] (0 = best fit)", p->side_rows);
    if (!(p->elevation_deg >= 5.0 && p->elevation_deg <= 90.0))
        return vb_err_set(err, VB_ERR_INPUT, "render.elevation_deg = %g: must be in [5, 90] (degrees)", p->elevation_deg);
    if (!isfinite(p->azimuth_deg))
        return vb_err_set(err, VB_ERR_INPUT, "render.azimuth_deg = %g: must be finite (degrees)", p->azimuth_deg);
    if ((unsigned)p->backend != VB_GL_OSMESA)
        return vb_err_set(err, VB_ERR_INPUT, "render.backend = %d: only osmesa (0) is built", (int)p->backend);
    return VB_OK;
}

/* ---- images ------------------------------------------------------------------------------ */

vb_image *vb_image_create(int width, int height) {
    if (width <= 0 || height <= 0) return NULL;
    vb_image *img = calloc(1, sizeof *img);
    if (!img) return NULL;
    img->rgb = calloc((size_t)width * height, 3);
    if (!img->rgb) {
        free(img);
        return NULL;
    }
    img->width = width;
    img->height = height;
    return img;
}

void vb_image_destroy(vb_image *img) {
    if (!img) return;
    free(img->rgb);
    free(img);
}

uint64_t vb_image_hash(const vb_image *img) {
    int32_t wh[2] = {img->width, img->height};
    uint64_t h = vb_hash_bytes(VB_HASH_INIT, wh, sizeof wh);
    return vb_hash_bytes(h, img->rgb, (size_t)img->width * img->height * 3);
}

void vb_image_fill(vb_image *img, int x, int y, int w, int h, const unsigned char rgb[3]) {
    int x0 = x < 0 ? 0 : x, y0 = y < 0 ? 0 : y;
    int x1 = x + w > img->width ? img->width : x + w, y1 = y + h > img->height ? img->height : y + h;
    for (int j = y0; j < y1; j++)
        for (int i = x0; i < x1; i++) memcpy(img->rgb + 3 * ((size_t)j * img->width + i), rgb, 3);
}

/* ---- malloc tuning ----------------------------------------------------------------------- */

/* llvmpipe allocates and frees its per-frame bins (several MB); with glibc's default trim policy
 * that memory goes back to the kernel after every frame and the next frame page-faults it in
 * again, which costs several times the rasterisation on this machine. A 256 MB trim threshold and
 * a 64 MB top pad keep it. */
static void tune_malloc_once(void) {
    mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024);
    mallopt(M_TOP_PAD, 64 * 1024 * 1024);
}

void vb_render_tune_malloc(void) {
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, tune_malloc_once);
}

/* ---- GL objects -------------------------------------------------------------------------- */

typedef struct sphere_prog {
    GLuint id;
    GLint view, proj, margin, grow, eye_to_world, clip, light, half, edge, px;
} sphere_prog;

typedef struct flat_prog {
    GLuint id;
    GLint mvp, colour;
} flat_prog;

typedef struct inst {
    float x, y, z, r;
    unsigned char rgba[4];
} inst;

struct vb_renderer {
    vb_render_params p;
    char font_path[512];
    char info[256];
    vb_gl_backend *be;
    vb_gl gl;
    GLuint fbo, rb_colour, rb_depth;
    /* Orthographic impostors as point sprites (one vertex per grain, cheapest to set up) or, when
     * a grain is wider than the largest point size, as instanced quads; with the edge ramp faded
     * to the floor colour (flat) or blended (alpha). */
    sphere_prog ortho_flat_pt, ortho_alpha_pt, ortho_flat_quad, ortho_alpha_quad, persp;
    float max_point;  /* largest point size, pixels */
    flat_prog flat;
    GLuint vao_inst, vbo_inst, vao_flat, vbo_flat;
    inst *inst;
    size_t inst_cap;
    unsigned char *rgba;
    double *scratch;
    size_t scratch_cap;
    uint32_t *sort_keys; /* 4 * sort_cap: keys and indices, twice */
    inst *sort_tmp;      /* sort_cap instances */
    size_t sort_cap;
    vb_font *font;
};

/* Look up the embedded source of shaders/<name>. */
static const char *shader_text(const char *name) {
    for (int i = 0; i < vb_shader_count; i++)
        if (!strcmp(vb_shader_sources[i].name, name)) return vb_shader_sources[i].text;
    return NULL;
}

static GLuint compile_text(vb_renderer *r, GLenum type, const char *name, const char *body, const char *defines,
                           vb_err *err);

static GLuint compile(vb_renderer *r, GLenum type, const char *name, const char *defines, vb_err *err) {
    const char *body = shader_text(name);
    if (!body) {
        vb_err_set(err, VB_ERR_RUNTIME, "render: shader %s is not embedded in this build", name);
        return 0;
    }
    return compile_text(r, type, name, body, defines, err);
}

int vb_render_check_fragment_shader(vb_renderer *r, const char *source, vb_err *err) {
    vb_err_clear(err);
    if (r->be->make_current(r->be, err)) return err->code;
    GLuint s = compile_text(r, GL_FRAGMENT_SHADER, "(given source)", source, "", err);
    if (!s) return err->code;
    r->gl.DeleteShader(s);
    return VB_OK;
}

static GLuint compile_text(vb_renderer *r, GLenum type, const char *name, const char *body, const char *defines,
                           vb_err *err) {
    const vb_gl *gl = &r->gl;
    char head[256];
    snprintf(head, sizeof head, "#version 330 core\n%s#line 1\n", defines);
    const char *src[2] = {head, body};
    GLuint s = gl->CreateShader(type);
    gl->ShaderSource(s, 2, src, NULL);
    gl->CompileShader(s);
    GLint ok = 0;
    gl->GetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[768] = "";
        gl->GetShaderInfoLog(s, sizeof log, NULL, log);
        vb_err_set(err, VB_ERR_RUNTIME, "render: shader %s (%s) failed to compile: %s", name,
                   defines[0] ? defines : "no defines", log);
        gl->DeleteShader(s);
        return 0;
    }
    return s;
}

static GLuint link(vb_renderer *r, const char *vs_name, const char *fs_name, const char *defines, vb_err *err) {
    const vb_gl *gl = &r->gl;
    GLuint vs = compile(r, GL_VERTEX_SHADER, vs_name, defines, err);
    if (!vs) return 0;
    GLuint fs = compile(r, GL_FRAGMENT_SHADER, fs_name, defines, err);
    if (!fs) {
        gl->DeleteShader(vs);
        return 0;
    }
    GLuint p = gl->CreateProgram();
    gl->AttachShader(p, vs);
    gl->AttachShader(p, fs);
    gl->LinkProgram(p);
    gl->DeleteShader(vs);
    gl->DeleteShader(fs);
    GLint ok = 0;
    gl->GetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[768] = "";
        gl->GetProgramInfoLog(p, sizeof log, NULL, log);
        vb_err_set(err, VB_ERR_RUNTIME, "render: program %s + %s (%s) failed to link: %s", vs_name, fs_name,
                   defines[0] ? defines : "no defines", log);
        gl->DeleteProgram(p);
        return 0;
    }
    return p;
}

static int make_sphere_prog(vb_renderer *r, sphere_prog *sp, const char *defines, vb_err *err) {
    const vb_gl *gl = &r->gl;
    sp->id = link(r, "sphere.vert.glsl", "sphere.frag.glsl", defines, err);
    if (!sp->id) return err->code;
    sp->view = gl->GetUniformLocation(sp->id, "u_view");
    sp->proj = gl->GetUniformLocation(sp->id, "u_proj");
    sp->margin = gl->GetUniformLocation(sp->id, "u_margin");
    sp->grow = gl->GetUniformLocation(sp->id, "u_grow");
    sp->eye_to_world = gl->GetUniformLocation(sp->id, "u_eye_to_world");
    sp->clip = gl->GetUniformLocation(sp->id, "u_clip");
    sp->light = gl->GetUniformLocation(sp->id, "u_light");
    sp->half = gl->GetUniformLocation(sp->id, "u_half");
    sp->edge = gl->GetUniformLocation(sp->id, "u_edge");
    sp->px = gl->GetUniformLocation(sp->id, "u_px");
    return VB_OK;
}

static int check_gl(vb_renderer *r, const char *where, vb_err *err) {
    GLenum e = r->gl.GetError();
    if (e != GL_NO_ERROR)
        return vb_err_set(err, VB_ERR_RUNTIME, "render: GL error %s (0x%04x) during %s", vb_gl_error_name(e), e, where);
    return VB_OK;
}

static int setup_gl(vb_renderer *r, vb_err *err) {
    const vb_gl *gl = &r->gl;
    const char *ver = (const char *)gl->GetString(GL_VERSION);
    const char *ren = (const char *)gl->GetString(GL_RENDERER);
    snprintf(r->info, sizeof r->info, "OpenGL %s, %s", ver ? ver : "?", ren ? ren : "?");
    GLint major = 0, minor = 0;
    gl->GetIntegerv(GL_MAJOR_VERSION, &major);
    gl->GetIntegerv(GL_MINOR_VERSION, &minor);
    if (major * 10 + minor < 33)
        return vb_err_set(err, VB_ERR_RUNTIME, "render: the GL context is %d.%d (%s); 3.3 core is needed", major,
                          minor, r->info);

    gl->GenRenderbuffers(1, &r->rb_colour);
    gl->BindRenderbuffer(GL_RENDERBUFFER, r->rb_colour);
    gl->RenderbufferStorage(GL_RENDERBUFFER, GL_SRGB8_ALPHA8, r->p.width, r->p.height);
    gl->GenRenderbuffers(1, &r->rb_depth);
    gl->BindRenderbuffer(GL_RENDERBUFFER, r->rb_depth);
    gl->RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, r->p.width, r->p.height);
    gl->GenFramebuffers(1, &r->fbo);
    gl->BindFramebuffer(GL_FRAMEBUFFER, r->fbo);
    gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, r->rb_colour);
    gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, r->rb_depth);
    GLenum st = gl->CheckFramebufferStatus(GL_FRAMEBUFFER);
    if (st != GL_FRAMEBUFFER_COMPLETE)
        return vb_err_set(err, VB_ERR_RUNTIME, "render: framebuffer %d x %d incomplete (status 0x%04x)", r->p.width,
                          r->p.height, st);

    static const char *const FLAT = "#define ORTHO 1\n#define FLAT_DEPTH 1\n";
    static const char *const ALPHA = "#define ORTHO 1\n#define FLAT_DEPTH 1\n#define ALPHA_EDGE 1\n";
    char defs[160];
    snprintf(defs, sizeof defs, "%s#define POINTS 1\n", FLAT);
    if (make_sphere_prog(r, &r->ortho_flat_pt, defs, err)) return err->code;
    snprintf(defs, sizeof defs, "%s#define POINTS 1\n", ALPHA);
    if (make_sphere_prog(r, &r->ortho_alpha_pt, defs, err)) return err->code;
    if (make_sphere_prog(r, &r->ortho_flat_quad, FLAT, err)) return err->code;
    if (make_sphere_prog(r, &r->ortho_alpha_quad, ALPHA, err)) return err->code;
    GLint range[2] = {1, 1};
    gl->GetIntegerv(GL_POINT_SIZE_RANGE, range);
    r->max_point = (float)range[1];
    if (make_sphere_prog(r, &r->persp, "#define BOX_CLIP 1\n#define ALPHA_EDGE 1\n", err)) return err->code;
    r->flat.id = link(r, "flat.vert.glsl", "flat.frag.glsl", "", err);
    if (!r->flat.id) return err->code;
    r->flat.mvp = gl->GetUniformLocation(r->flat.id, "u_mvp");
    r->flat.colour = gl->GetUniformLocation(r->flat.id, "u_colour");

    gl->GenVertexArrays(1, &r->vao_inst);
    gl->GenBuffers(1, &r->vbo_inst);
    gl->BindVertexArray(r->vao_inst);
    gl->BindBuffer(GL_ARRAY_BUFFER, r->vbo_inst);
    gl->EnableVertexAttribArray(0);
    gl->VertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, sizeof(inst), (const void *)0);
    gl->VertexAttribDivisor(0, 1);
    gl->EnableVertexAttribArray(1);
    gl->VertexAttribPointer(1, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(inst), (const void *)offsetof(inst, rgba));
    gl->VertexAttribDivisor(1, 1);

    gl->GenVertexArrays(1, &r->vao_flat);
    gl->GenBuffers(1, &r->vbo_flat);
    gl->BindVertexArray(r->vao_flat);
    gl->BindBuffer(GL_ARRAY_BUFFER, r->vbo_flat);
    gl->EnableVertexAttribArray(0);
    gl->VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), (const void *)0);
    gl->BindVertexArray(0);
    gl->PixelStorei(GL_PACK_ALIGNMENT, 4);
    return check_gl(r, "renderer setup", err);
}

vb_renderer *vb_render_create(const vb_render_params *p, vb_err *err) {
    vb_err_clear(err);
    if (vb_render_params_check(p, err) != VB_OK) return NULL;
    if (p->tune_malloc) vb_render_tune_malloc();
    vb_renderer *r = calloc(1, sizeof *r);
    if (!r) {
        vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory");
        return NULL;
    }
    r->p = *p;
    if (p->font_file)
        snprintf(r->font_path, sizeof r->font_path, "%s", p->font_file);
    else
        vb_font_default_path(r->font_path, sizeof r->font_path);
    r->p.font_file = r->font_path;
    r->rgba = malloc((size_t)p->width * p->height * 4);
    if (!r->rgba) {
        free(r);
        vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory for a %d x %d image", p->width, p->height);
        return NULL;
    }
    r->font = vb_font_open(r->font_path, err);
    if (!r->font) goto fail;
    r->be = vb_gl_osmesa_create(3, 3, err);
    if (!r->be) goto fail;
    if (vb_gl_load(&r->gl, r->be, err) != VB_OK) goto fail;
    if (setup_gl(r, err) != VB_OK) goto fail;
    return r;
fail:
    vb_render_destroy(r);
    return NULL;
}

void vb_render_destroy(vb_renderer *r) {
    if (!r) return;
    if (r->be && r->gl.DeleteProgram) {
        const vb_gl *gl = &r->gl;
        GLuint progs[6] = {r->ortho_flat_pt.id, r->ortho_alpha_pt.id, r->ortho_flat_quad.id,
                           r->ortho_alpha_quad.id, r->persp.id, r->flat.id};
        for (int i = 0; i < 6; i++)
            if (progs[i]) gl->DeleteProgram(progs[i]);
        GLuint bufs[2] = {r->vbo_inst, r->vbo_flat}, vaos[2] = {r->vao_inst, r->vao_flat};
        gl->DeleteBuffers(2, bufs);
        gl->DeleteVertexArrays(2, vaos);
        if (r->fbo) gl->DeleteFramebuffers(1, &r->fbo);
        GLuint rbs[2] = {r->rb_colour, r->rb_depth};
        gl->DeleteRenderbuffers(2, rbs);
    }
    if (r->be) r->be->destroy(r->be);
    vb_font_close(r->font);
    free(r->inst);
    free(r->sort_tmp);
    free(r->sort_keys);
    free(r->rgba);
    free(r->scratch);
    free(r);
}

const char *vb_render_gl_info(const vb_renderer *r) { return r->info; }

/* ---- small matrix helpers (column-major, as GL expects) ----------------------------------- */

typedef struct mat4 { float m[16]; } mat4;

static mat4 mat_identity(void) {
    mat4 a = {{0}};
    a.m[0] = a.m[5] = a.m[10] = a.m[15] = 1.0f;
    return a;
}

static mat4 mat_mul(mat4 a, mat4 b) {
    mat4 c;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double s = 0.0;
            for (int k = 0; k < 4; k++) s += (double)a.m[k * 4 + i] * b.m[j * 4 + k];
            c.m[j * 4 + i] = (float)s;
        }
    return c;
}

static mat4 mat_ortho(double l, double r, double b, double t, double n, double f) {
    mat4 a = {{0}};
    a.m[0] = (float)(2.0 / (r - l));
    a.m[5] = (float)(2.0 / (t - b));
    a.m[10] = (float)(-2.0 / (f - n));
    a.m[12] = (float)(-(r + l) / (r - l));
    a.m[13] = (float)(-(t + b) / (t - b));
    a.m[14] = (float)(-(f + n) / (f - n));
    a.m[15] = 1.0f;
    return a;
}

static mat4 mat_perspective(double fovy, double aspect, double n, double f) {
    mat4 a = {{0}};
    double c = 1.0 / tan(0.5 * fovy);
    a.m[0] = (float)(c / aspect);
    a.m[5] = (float)c;
    a.m[10] = (float)((f + n) / (n - f));
    a.m[11] = -1.0f;
    a.m[14] = (float)(2.0 * f * n / (n - f));
    return a;
}

static void v3_norm(double v[3]) {
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int i = 0; i < 3; i++) v[i] /= l;
}

static mat4 mat_look_at(const double eye[3], const double at[3], const double up[3]) {
    double f[3] = {at[0] - eye[0], at[1] - eye[1], at[2] - eye[2]};
    v3_norm(f);
    double s[3] = {f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]};
    v3_norm(s);
    double u[3] = {s[1] * f[2] - s[2] * f[1], s[2] * f[0] - s[0] * f[2], s[0] * f[1] - s[1] * f[0]};
    mat4 a = mat_identity();
    for (int i = 0; i < 3; i++) {
        a.m[i * 4 + 0] = (float)s[i];
        a.m[i * 4 + 1] = (float)u[i];
        a.m[i * 4 + 2] = (float)-f[i];
    }
    a.m[12] = (float)-(s[0] * eye[0] + s[1] * eye[1] + s[2] * eye[2]);
    a.m[13] = (float)-(u[0] * eye[0] + u[1] * eye[1] + u[2] * eye[2]);
    a.m[14] = (float)(f[0] * eye[0] + f[1] * eye[1] + f[2] * eye[2]);
    return a;
}

/* Rotation part of the inverse of a rigid view matrix, as a column-major mat3. */
static void eye_to_world(const mat4 *v, float e[9]) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) e[j * 3 + i] = v->m[i * 4 + j];
}

/* ---- colours and layout constants --------------------------------------------------------- */

/* The theme's colours (colour.c), for the renderer r or parameters p in scope. */
#define THEME_R (vb_theme_get(r->p.theme))
#define COL_BG (THEME_R->bg)
#define COL_FLOOR (THEME_R->floor)
#define COL_PLATE (THEME_R->plate)
#define COL_TEXT (THEME_R->text)

/* Eye-space direction towards the light: upper left, towards the viewer. */
static const double LIGHT[3] = {-0.38, 0.48, 0.79};

/* Quad half-size beyond the radius, pixels: the anti-aliasing ramp ends half a pixel outside the
 * silhouette; a little more covers rounding. */
#define AA_MARGIN_PX 0.6

#define AUTO_Q_LO 0.01 /* automatic energy range: quantiles of the grains' energies */
#define AUTO_Q_HI 0.99

typedef struct rect { int x, y, w, h; } rect; /* pixels, origin top-left */

typedef struct panel_geom {
    rect cell, header, view;
    double scale;   /* pixels per grain diameter (top, side) */
    int rows;       /* side view strips */
    double zlo, zhi;/* side / oblique vertical window */
} panel_geom;

typedef struct colour_range {
    double lo, hi;  /* energy range in use */
} colour_range;

static int text_size(const vb_render_params *p) {
    int s = (int)lrint(p->height / 36.0);
    return s < 12 ? 12 : s > 64 ? 64 : s;
}

static void set_clear(vb_renderer *r, const unsigned char c[3]) {
    const float *dec = vb_srgb_decode_table();
    r->gl.ClearColor(dec[c[0]], dec[c[1]], dec[c[2]], 1.0f);
}

/* GL viewport / scissor from a top-left-origin rectangle. */
static void gl_rect(vb_renderer *r, rect a) {
    int y = r->p.height - a.y - a.h;
    r->gl.Viewport(a.x, y, a.w, a.h);
    r->gl.Scissor(a.x, y, a.w, a.h);
}

/* Point sprites are dropped whole when their centre leaves the viewport (GL clips points by
 * their centre), which would lose the periodic images centred just outside the box. So the
 * viewport is widened by a guard band of gpx pixels on every side, the projection by the same
 * amount in world units, and the scissor keeps drawing inside rectangle a. */
static void gl_rect_guard(vb_renderer *r, rect a, int gpx) {
    int y = r->p.height - a.y - a.h;
    r->gl.Viewport(a.x - gpx, y - gpx, a.w + 2 * gpx, a.h + 2 * gpx);
    r->gl.Scissor(a.x, y, a.w, a.h);
}

static int guard_px(const vb_frame *f, double px) { return (int)ceil(0.5 * f->sigma * px + AA_MARGIN_PX) + 2; }

static double wrap(double x, double l) {
    double w = fmod(x, l);
    return w < 0 ? w + l : w;
}

/* Vertical window of side and oblique views for frame f. */
static void z_window(const vb_render_params *p, const vb_frame *f, double *lo, double *hi) {
    if (p->zmin < p->zmax) {
        *lo = p->zmin;
        *hi = p->zmax;
    } else if (f->kind == VB_FRAME_DEM) {
        *lo = f->z_floor - 0.25;
        *hi = f->z_floor + f->h + 0.25;
    } else {
        *lo = -0.25;
        *hi = 1.25;
    }
}

/* ---- per-grain colours ------------------------------------------------------------------ */

static double grain_energy(const vb_frame *f, size_t i) {
    return 0.5 * (f->vx[i] * f->vx[i] + f->vy[i] * f->vy[i]);
}

static double quickselect(double *a, size_t n, size_t k) {
    size_t lo = 0, hi = n - 1;
    while (lo < hi) {
        double pivot = a[lo + (hi - lo) / 2];
        size_t i = lo, j = hi;
        while (i <= j) {
            while (a[i] < pivot) i++;
            while (a[j] > pivot) j--;
            if (i <= j) {
                double t = a[i];
                a[i] = a[j];
                a[j] = t;
                i++;
                if (j == 0) break;
                j--;
            }
        }
        if (k <= j) hi = j;
        else if (k >= i) lo = i;
        else return a[k];
    }
    return a[k];
}

static int energy_range(vb_renderer *r, const vb_frame *const *fr, int n, colour_range *cr, vb_err *err) {
    const vb_render_params *p = &r->p;
    if (p->cmin < p->cmax) {
        cr->lo = p->cmin;
        cr->hi = p->cmax;
        return VB_OK;
    }
    size_t total = 0;
    for (int k = 0; k < n; k++) total += fr[k]->n;
    if (total > r->scratch_cap) {
        double *s = realloc(r->scratch, total * sizeof *s);
        if (!s) return vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory (%zu energies)", total);
        r->scratch = s;
        r->scratch_cap = total;
    }
    size_t m = 0;
    for (int k = 0; k < n; k++)
        for (size_t i = 0; i < fr[k]->n; i++) {
            double e = grain_energy(fr[k], i);
            if (p->scale == VB_SCALE_LOG && !(e > 0.0)) continue;
            r->scratch[m++] = e;
        }
    if (m == 0) { /* no moving grain: any range shows them all at the bottom colour */
        cr->lo = p->scale == VB_SCALE_LOG ? 1e-12 : 0.0;
        cr->hi = p->scale == VB_SCALE_LOG ? 1e-11 : 1.0;
        return VB_OK;
    }
    double qhi = quickselect(r->scratch, m, (size_t)floor(AUTO_Q_HI * (m - 1)));
    if (p->scale == VB_SCALE_LOG) {
        double qlo = quickselect(r->scratch, m, (size_t)floor(AUTO_Q_LO * (m - 1)));
        cr->lo = qlo;
        cr->hi = qhi > qlo ? qhi : qlo * 10.0;
    } else {
        cr->lo = 0.0;
        cr->hi = qhi > 0.0 ? qhi : 1.0;
    }
    return VB_OK;
}

static void grain_colour(const vb_render_params *p, const vb_frame *f, size_t i, const colour_range *cr,
                         unsigned char rgb[3]) {
    switch (p->colour) {
    case VB_COLOUR_ENERGY: {
        double e = grain_energy(f, i), t;
        if (p->scale == VB_SCALE_LOG)
            t = e > 0.0 ? log(e / cr->lo) / log(cr->hi / cr->lo) : 0.0;
        else
            t = (e - cr->lo) / (cr->hi - cr->lo);
        vb_colour_energy(p->theme, t, rgb);
        break;
    }
    case VB_COLOUR_PHASE: /* phases need some drive periods of history; grey until then, said in the footer */
        if (f->has_phase) vb_colour_phase(p->theme, f->phase[i], rgb);
        else memcpy(rgb, vb_theme_get(p->theme)->no_phase, 3);
        break;
    case VB_COLOUR_SYNC: memcpy(rgb, f->since[i] < f->tau_s ? vb_theme_get(p->theme)->kicked : vb_theme_get(p->theme)->synced, 3); break;
    case VB_COLOUR_PLAIN: memcpy(rgb, vb_theme_get(p->theme)->plain, 3); break;
    }
}

static int frame_check(const vb_render_params *p, const vb_frame *f, int k, vb_err *err) {
    if (!(f->lx > 0.0) || !(f->ly > 0.0) || !isfinite(f->lx) || !isfinite(f->ly))
        return vb_err_set(err, VB_ERR_INPUT, "render: frame %d box lx, ly = %g, %g: must be > 0 (grain diameters)", k,
                          f->lx, f->ly);
    if (!(f->sigma > 0.0))
        return vb_err_set(err, VB_ERR_INPUT, "render: frame %d sigma = %g: must be > 0 (length units)", k, f->sigma);
    if (p->colour == VB_COLOUR_SYNC && !f->has_since)
        return vb_err_set(err, VB_ERR_INPUT, "render: colour = sync, but frame %d has no times since the last "
                          "collision (cg frames only)", k);
    if (p->view == VB_VIEW_SIDE && f->kind != VB_FRAME_DEM)
        return vb_err_set(err, VB_ERR_INPUT, "render: view = side, but frame %d is a two-dimensional cg frame; use top", k);
    if (f->kind == VB_FRAME_DEM && !(f->h > 0.0))
        return vb_err_set(err, VB_ERR_INPUT, "render: frame %d plate gap h = %g: must be > 0 (grain diameters)", k, f->h);
    return VB_OK;
}

static int reserve_inst(vb_renderer *r, size_t n, vb_err *err) {
    if (n <= r->inst_cap) return VB_OK;
    inst *a = realloc(r->inst, n * sizeof *a);
    if (!a) return vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory (%zu grain instances)", n);
    r->inst = a;
    r->inst_cap = n;
    return VB_OK;
}

static void put(inst *d, double x, double y, double z, double rad, const unsigned char rgb[3]) {
    d->x = (float)x;
    d->y = (float)y;
    d->z = (float)z;
    d->r = (float)rad;
    d->rgba[0] = rgb[0];
    d->rgba[1] = rgb[1];
    d->rgba[2] = rgb[2];
    d->rgba[3] = 255;
}

/* Instances of frame f with periodic images: a grain within a radius of a box edge is also drawn
 * shifted by the box length, so both halves show; the box clip in the fragment shader cuts them.
 * side != 0: keep only grains whose centre lies in the y slab, images in x only. */
static size_t build_instances(vb_renderer *r, const vb_frame *f, const colour_range *cr, int side) {
    const double rad = 0.5 * f->sigma, lx = f->lx, ly = f->ly;
    const int cg = f->kind == VB_FRAME_CG;
    double yc = r->p.slab_y >= 0.0 ? r->p.slab_y : 0.5 * ly, hw = 0.5 * r->p.slab_width;
    size_t m = 0;
    for (size_t i = 0; i < f->n; i++) {
        double x = wrap(f->x[i], lx), y = wrap(f->y[i], ly);
        double z = cg ? rad : f->z[i]; /* 2D disks rest on the floor in the oblique view */
        if (side) {
            double dy = wrap(y - yc + 0.5 * ly, ly) - 0.5 * ly;
            if (fabs(dy) > hw) continue;
            y = yc + dy;
        }
        unsigned char rgb[3] = {0, 0, 0};
        grain_colour(&r->p, f, i, cr, rgb);
        int nx = 0, ny = 0;
        double xs[2] = {x, 0}, ys[2] = {y, 0};
        if (x < rad) xs[nx++ + 1] = x + lx;
        else if (x > lx - rad) xs[nx++ + 1] = x - lx;
        if (!side) {
            if (y < rad) ys[ny++ + 1] = y + ly;
            else if (y > ly - rad) ys[ny++ + 1] = y - ly;
        }
        for (int a = 0; a <= nx; a++)
            for (int b = 0; b <= ny; b++) put(&r->inst[m++], xs[a], ys[b], z, rad, rgb);
    }
    return m;
}

/* Draw orders: instances sorted by ascending key with an LSD radix sort (4 passes of 8 bits over
 * the float keys mapped to order-preserving unsigned integers); a stable O(n) sort, several
 * times cheaper than qsort here. */
typedef enum sort_by { SORT_HEIGHT, SORT_FAR_Y, SORT_FAR_EYE } sort_by;

static uint32_t float_key(float v) {
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    return (u & 0x80000000u) ? ~u : (u | 0x80000000u); /* IEEE order as unsigned order */
}

static int sort_instances(vb_renderer *r, size_t m, sort_by by, const double eye[3], vb_err *err) {
    if (m < 2) return VB_OK;
    if (m > r->sort_cap) {
        uint32_t *k = realloc(r->sort_keys, 4 * m * sizeof *k);
        inst *t = realloc(r->sort_tmp, m * sizeof *t);
        if (k) r->sort_keys = k;
        if (t) r->sort_tmp = t;
        if (!k || !t) return vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory sorting %zu grains", m);
        r->sort_cap = m;
    }
    uint32_t *key = r->sort_keys, *idx = key + m, *key2 = key + 2 * m, *idx2 = key + 3 * m;
    for (size_t i = 0; i < m; i++) {
        const inst *q = &r->inst[i];
        float v;
        if (by == SORT_HEIGHT) v = q->z; /* lowest first */
        else if (by == SORT_FAR_Y) v = -q->y; /* largest y (farthest along +y) first */
        else {
            double dx = q->x - eye[0], dy = q->y - eye[1], dz = q->z - eye[2];
            v = (float)-(dx * dx + dy * dy + dz * dz); /* farthest from the eye first */
        }
        key[i] = float_key(v);
        idx[i] = (uint32_t)i;
    }
    for (int shift = 0; shift < 32; shift += 8) {
        size_t count[257] = {0};
        for (size_t i = 0; i < m; i++) count[((key[i] >> shift) & 0xFF) + 1]++;
        for (int b = 0; b < 256; b++) count[b + 1] += count[b];
        for (size_t i = 0; i < m; i++) {
            size_t d = count[(key[i] >> shift) & 0xFF]++;
            key2[d] = key[i];
            idx2[d] = idx[i];
        }
        uint32_t *t = key; key = key2; key2 = t;
        t = idx; idx = idx2; idx2 = t;
    }
    for (size_t i = 0; i < m; i++) r->sort_tmp[i] = r->inst[idx[i]];
    memcpy(r->inst, r->sort_tmp, m * sizeof *r->inst);
    return VB_OK;
}

static void upload_instances(vb_renderer *r, size_t m) {
    const vb_gl *gl = &r->gl;
    gl->BindBuffer(GL_ARRAY_BUFFER, r->vbo_inst);
    gl->BufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(m * sizeof(inst)), r->inst, GL_STREAM_DRAW);
}

static void lin3(const unsigned char c[3], float out[3]) {
    const float *dec = vb_srgb_decode_table();
    for (int i = 0; i < 3; i++) out[i] = dec[c[i]];
}

static void use_sphere(vb_renderer *r, const sphere_prog *sp, const mat4 *view, const mat4 *proj, double px,
                       double grow, const double clip[4], const unsigned char edge[3]) {
    const vb_gl *gl = &r->gl;
    gl->UseProgram(sp->id);
    gl->UniformMatrix4fv(sp->view, 1, GL_FALSE, view->m);
    gl->UniformMatrix4fv(sp->proj, 1, GL_FALSE, proj->m);
    float e2w[9];
    eye_to_world(view, e2w);
    gl->UniformMatrix3fv(sp->eye_to_world, 1, GL_FALSE, e2w);
    gl->Uniform1f(sp->margin, px > 0 ? (float)(AA_MARGIN_PX / px) : 0.0f);
    gl->Uniform1f(sp->grow, (float)grow);
    gl->Uniform1f(sp->px, (float)px);
    gl->Uniform4f(sp->clip, (float)clip[0], (float)clip[1], (float)clip[2], (float)clip[3]);
    double l[3] = {LIGHT[0], LIGHT[1], LIGHT[2]};
    v3_norm(l);
    gl->Uniform3f(sp->light, (float)l[0], (float)l[1], (float)l[2]);
    double hv[3] = {l[0], l[1], l[2] + 1.0}; /* half vector with the orthographic view (0, 0, 1) */
    v3_norm(hv);
    gl->Uniform3f(sp->half, (float)hv[0], (float)hv[1], (float)hv[2]);
    float e[3];
    lin3(edge, e);
    gl->Uniform3f(sp->edge, e[0], e[1], e[2]);
}

static void draw_instances(vb_renderer *r, size_t m) {
    const vb_gl *gl = &r->gl;
    gl->BindVertexArray(r->vao_inst);
    gl->DrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, (GLsizei)m);
}

/* Orthographic grains of radius rad at scale px (pixels per grain diameter) with the flat or
 * blended edge ramp: point sprites while they fit the largest point size, else quads. */
static void draw_ortho(vb_renderer *r, int alpha, const mat4 *view, const mat4 *proj, double px, const double clip[4],
                       double rad, size_t m);

static void draw_points(vb_renderer *r, size_t m) {
    const vb_gl *gl = &r->gl;
    gl->Enable(GL_PROGRAM_POINT_SIZE);
    gl->BindVertexArray(r->vao_inst);
    gl->DrawArraysInstanced(GL_POINTS, 0, 1, (GLsizei)m);
    gl->Disable(GL_PROGRAM_POINT_SIZE);
}

/* Flat geometry: nv world-space vertices drawn as mode with one colour (linear alpha a). */
static void draw_flat(vb_renderer *r, const mat4 *mvp, GLenum mode, const float *v, int nv, const unsigned char c[3],
                      float a) {
    const vb_gl *gl = &r->gl;
    gl->UseProgram(r->flat.id);
    gl->UniformMatrix4fv(r->flat.mvp, 1, GL_FALSE, mvp->m);
    float l[3];
    lin3(c, l);
    gl->Uniform4f(r->flat.colour, l[0], l[1], l[2], a);
    gl->BindVertexArray(r->vao_flat);
    gl->BindBuffer(GL_ARRAY_BUFFER, r->vbo_flat);
    gl->BufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(nv * 3 * sizeof(float)), v, GL_STREAM_DRAW);
    gl->DrawArrays(mode, 0, nv);
}

static void draw_ortho(vb_renderer *r, int alpha, const mat4 *view, const mat4 *proj, double px, const double clip[4],
                       double rad, size_t m) {
    int points = 2.0 * (rad * px + AA_MARGIN_PX) + 1.0 <= r->max_point;
    const sphere_prog *sp = points ? (alpha ? &r->ortho_alpha_pt : &r->ortho_flat_pt)
                                   : (alpha ? &r->ortho_alpha_quad : &r->ortho_flat_quad);
    use_sphere(r, sp, view, proj, px, 1.0, clip, COL_FLOOR);
    if (points) draw_points(r, m);
    else draw_instances(r, m);
}

/* ---- views -------------------------------------------------------------------------------- */

static int draw_top(vb_renderer *r, const vb_frame *f, const panel_geom *g, const colour_range *cr, vb_err *err) {
    const vb_gl *gl = &r->gl;
    gl_rect(r, g->view);
    set_clear(r, COL_FLOOR);
    gl->Clear(GL_COLOR_BUFFER_BIT); /* orthographic views use no depth buffer */
    if (reserve_inst(r, 4 * f->n + 4, err)) return err->code;
    size_t m = build_instances(r, f, cr, 0);
    /* Looking down -z: eye = world; depth window covers the grains' heights. */
    double zlo = f->kind == VB_FRAME_DEM ? f->z_floor - 1.0 : -1.0;
    double zhi = f->kind == VB_FRAME_DEM ? f->z_floor + f->h + 1.0 : 1.0;
    mat4 view = mat_identity();
    /* [0, lx] x [0, ly] fills the view rectangle; the guard band extends it by gpx pixels. */
    int gpx = guard_px(f, g->scale);
    double gx = gpx * f->lx / g->view.w, gy = gpx * f->ly / g->view.h;
    mat4 proj = mat_ortho(-gx, f->lx + gx, -gy, f->ly + gy, -zhi, -zlo);
    gl_rect_guard(r, g->view, gpx);
    double clip[4] = {0.0, f->lx, 0.0, f->ly};
    /* Orthographic fast path without a depth buffer (per-pixel depth writes disable early depth
     * rejection and cost about a quarter more here). 2D disks never overlap. Spheres of one radius
     * that do not interpenetrate are drawn lowest first: along any vertical ray the sphere on the
     * upper side of the pair's bisector plane, i.e. the one with the higher centre, is in front,
     * so this painter's order is exact (soft contacts overlap by a tiny fraction of sigma). */
    gl->Disable(GL_DEPTH_TEST);
    const int dem = f->kind == VB_FRAME_DEM;
    if (dem) {
        if (sort_instances(r, m, SORT_HEIGHT, NULL, err)) return err->code;
        gl->Enable(GL_BLEND);
        gl->BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    }
    upload_instances(r, m);
    draw_ortho(r, dem, &view, &proj, g->scale, clip, 0.5 * f->sigma, m);
    gl->Disable(GL_BLEND);
    return VB_OK;
}

/* Side view: the x range is cut into g->rows strips stacked top to bottom, each an x-z window
 * [j lx / rows, (j + 1) lx / rows] x [zlo, zhi] of the y slab, seen along +y. */
static int draw_side(vb_renderer *r, const vb_frame *f, const panel_geom *g, const colour_range *cr, vb_err *err) {
    const vb_gl *gl = &r->gl;
    if (reserve_inst(r, 2 * f->n + 2, err)) return err->code;
    size_t m = build_instances(r, f, cr, 1);
    /* Painter's order along the view direction +y (farthest first), exact for equal spheres
     * that do not interpenetrate (see draw_top), with the edge ramp blended. */
    if (sort_instances(r, m, SORT_FAR_Y, NULL, err)) return err->code;
    upload_instances(r, m);
    double yc = r->p.slab_y >= 0.0 ? r->p.slab_y : 0.5 * f->ly, hw = 0.5 * r->p.slab_width + 1.0;
    /* eye x = world x, eye y = world z, eye z = -world y (camera on the -y side). */
    mat4 view = mat_identity();
    view.m[5] = 0.0f;
    view.m[9] = 1.0f;  /* eye y = world z */
    view.m[6] = -1.0f; /* eye z = -world y */
    view.m[10] = 0.0f;
    double sw = f->lx / g->rows;
    int strip_h = (int)lrint((g->zhi - g->zlo) * g->scale);
    int strip_w = (int)lrint(sw * g->scale);
    int gap = g->rows > 1 ? (g->view.h - g->rows * strip_h) / (g->rows - 1) : 0;
    double clip[4] = {0.0, f->lx, -1e30, 1e30};
    double zt = f->z_floor + f->h;
    for (int j = 0; j < g->rows; j++) {
        rect s = {g->view.x + (g->view.w - strip_w) / 2, g->view.y + j * (strip_h + gap), strip_w, strip_h};
        gl_rect(r, s);
        set_clear(r, COL_FLOOR);
        gl->Clear(GL_COLOR_BUFFER_BIT);
        double x0 = j * sw;
        int gpx = guard_px(f, g->scale);
        double gx = gpx * sw / s.w, gz = gpx * (g->zhi - g->zlo) / s.h;
        mat4 proj = mat_ortho(x0 - gx, x0 + sw + gx, g->zlo - gz, g->zhi + gz, yc - hw, yc + hw);
        gl_rect_guard(r, s, gpx);
        mat4 mvp = mat_mul(proj, view);
        /* Plates: bands below the floor and above the ceiling, at the back of the slab. */
        gl->Disable(GL_DEPTH_TEST);
        double yb = yc + hw - 0.01;
        float bot[12] = {(float)x0, (float)yb, (float)(g->zlo - 1), (float)(x0 + sw), (float)yb, (float)(g->zlo - 1),
                         (float)x0, (float)yb, (float)f->z_floor, (float)(x0 + sw), (float)yb, (float)f->z_floor};
        float top[12] = {(float)x0, (float)yb, (float)zt, (float)(x0 + sw), (float)yb, (float)zt,
                         (float)x0, (float)yb, (float)(g->zhi + 1), (float)(x0 + sw), (float)yb, (float)(g->zhi + 1)};
        draw_flat(r, &mvp, GL_TRIANGLE_STRIP, bot, 4, COL_PLATE, 1.0f);
        draw_flat(r, &mvp, GL_TRIANGLE_STRIP, top, 4, COL_PLATE, 1.0f);
        gl->Enable(GL_BLEND);
        gl->BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
        draw_ortho(r, 1, &view, &proj, g->scale, clip, 0.5 * f->sigma, m);
        gl->Disable(GL_BLEND);
    }
    return VB_OK;
}

static int draw_oblique(vb_renderer *r, const vb_frame *f, const panel_geom *g, const colour_range *cr,
                        vb_err *err) {
    const vb_gl *gl = &r->gl;
    gl_rect(r, g->view);
    set_clear(r, COL_BG);
    gl->ClearDepth(1.0);
    gl->Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    if (reserve_inst(r, 4 * f->n + 4, err)) return err->code;
    size_t m = build_instances(r, f, cr, 0);
    const int dem = f->kind == VB_FRAME_DEM;
    double zf = dem ? f->z_floor : 0.0, zt = dem ? f->z_floor + f->h : f->sigma;
    double at[3] = {0.5 * f->lx, 0.5 * f->ly, 0.5 * (g->zlo + g->zhi)};
    double el = g->zlo, eh = g->zhi;
    double corners[8][3];
    for (int c = 0; c < 8; c++) {
        corners[c][0] = (c & 1) ? f->lx : 0.0;
        corners[c][1] = (c & 2) ? f->ly : 0.0;
        corners[c][2] = (c & 4) ? eh : el;
    }
    double R = 0.5 * sqrt(f->lx * f->lx + f->ly * f->ly + (eh - el) * (eh - el));
    double fovy = 30.0 * M_PI / 180.0, aspect = (double)g->view.w / g->view.h;
    double elev = r->p.elevation_deg * M_PI / 180.0, az = r->p.azimuth_deg * M_PI / 180.0;
    double dir[3] = {cos(elev) * sin(az), -cos(elev) * cos(az), sin(elev)};
    double up[3] = {0.0, 0.0, 1.0};
    if (r->p.elevation_deg > 89.0) { /* looking straight down: up is +y */
        up[1] = 1.0;
        up[2] = 0.0;
    }
    /* Fit: the distance from the bounding sphere, then an exact 2D correction after projection:
     * shift and scale clip x, y (x' = s (x - c w)) so that the projected box corners are centred
     * and fill 92% of the view. */
    double D = R / sin(0.5 * fovy * (aspect < 1.0 ? aspect : 1.0));
    double eye[3] = {at[0] + D * dir[0], at[1] + D * dir[1], at[2] + D * dir[2]};
    mat4 view = mat_look_at(eye, at, up);
    mat4 proj = mat_perspective(fovy, aspect, fmax(D - 1.5 * R, 0.05 * D), D + 1.5 * R);
    mat4 pv = mat_mul(proj, view);
    double bb[4] = {1e30, -1e30, 1e30, -1e30};
    for (int c = 0; c < 8; c++) {
        double cl[4];
        for (int i = 0; i < 4; i++)
            cl[i] = pv.m[0 * 4 + i] * corners[c][0] + pv.m[1 * 4 + i] * corners[c][1] + pv.m[2 * 4 + i] * corners[c][2] +
                    pv.m[3 * 4 + i];
        bb[0] = fmin(bb[0], cl[0] / cl[3]);
        bb[1] = fmax(bb[1], cl[0] / cl[3]);
        bb[2] = fmin(bb[2], cl[1] / cl[3]);
        bb[3] = fmax(bb[3], cl[1] / cl[3]);
    }
    double cx = 0.5 * (bb[0] + bb[1]), cy = 0.5 * (bb[2] + bb[3]);
    double sfit = 0.92 / fmax(0.5 * (bb[1] - bb[0]), 0.5 * (bb[3] - bb[2]));
    for (int j = 0; j < 4; j++) {
        proj.m[j * 4 + 0] = (float)(sfit * (proj.m[j * 4 + 0] - cx * proj.m[j * 4 + 3]));
        proj.m[j * 4 + 1] = (float)(sfit * (proj.m[j * 4 + 1] - cy * proj.m[j * 4 + 3]));
    }
    mat4 mvp = mat_mul(proj, view);
    /* Back to front, so that the blended silhouette ramps show what lies behind; the depth test
     * (true sphere depth from the fragment shader) orders grains against the plates. */
    if (sort_instances(r, m, SORT_FAR_EYE, eye, err)) return err->code;
    upload_instances(r, m);
    gl->Enable(GL_DEPTH_TEST);
    gl->DepthFunc(GL_LESS);
    gl->DepthMask(GL_TRUE);
    float lx = (float)f->lx, ly = (float)f->ly;
    float floor_q[12] = {0, 0, (float)zf, lx, 0, (float)zf, 0, ly, (float)zf, lx, ly, (float)zf};
    draw_flat(r, &mvp, GL_TRIANGLE_STRIP, floor_q, 4, COL_FLOOR, 1.0f);
    double clip[4] = {0.0, f->lx, 0.0, f->ly};
    gl->Enable(GL_BLEND);
    gl->BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    use_sphere(r, &r->persp, &view, &proj, 0.0, 1.4, clip, COL_FLOOR);
    draw_instances(r, m);
    gl->Disable(GL_BLEND);
    /* Cell outline (floor and, for dem, the ceiling) and a faint ceiling plate. */
    float zs[2] = {(float)zf, (float)zt};
    int nz = dem ? 2 : 1;
    for (int k = 0; k < nz; k++) {
        float z = zs[k];
        float edges[24] = {0, 0, z, lx, 0, z, lx, 0, z, lx, ly, z, lx, ly, z, 0, ly, z, 0, ly, z, 0, 0, z};
        draw_flat(r, &mvp, GL_LINES, edges, 8, COL_PLATE, 1.0f);
    }
    if (dem) {
        float posts[24] = {0, 0, zs[0], 0, 0, zs[1], lx, 0, zs[0], lx, 0, zs[1],
                           lx, ly, zs[0], lx, ly, zs[1], 0, ly, zs[0], 0, ly, zs[1]};
        draw_flat(r, &mvp, GL_LINES, posts, 8, COL_PLATE, 1.0f);
        float ceil_q[12] = {0, 0, zs[1], lx, 0, zs[1], 0, ly, zs[1], lx, ly, zs[1]};
        gl->Enable(GL_BLEND);
        gl->BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
        gl->DepthMask(GL_FALSE);
        draw_flat(r, &mvp, GL_TRIANGLE_STRIP, ceil_q, 4, COL_PLATE, 0.10f);
        gl->DepthMask(GL_TRUE);
        gl->Disable(GL_BLEND);
    }
    return VB_OK;
}

/* ---- layout ------------------------------------------------------------------------------ */

static void layout(const vb_renderer *r, const vb_frame *const *fr, int n, panel_geom *g, int *footer_h) {
    const vb_render_params *p = &r->p;
    int S = text_size(p);
    /* Panel header: label, scale bar and the t / phi / T line; side by side panels are narrow,
     * so there the t / phi / T line gets a second row. */
    int header = p->overlay ? (int)lrint((n > 1 ? 3.1 : 1.9) * S) : n > 1 ? (int)lrint(1.9 * S) : 0;
    int footer = (p->overlay && p->colour != VB_COLOUR_PLAIN) ? (int)lrint(3.4 * S) : 0;
    int pad = (p->overlay || n > 1) ? S / 2 : 0;
    int cols = n <= 3 ? n : (int)ceil(sqrt((double)n));
    int rows = (n + cols - 1) / cols;
    int cw = p->width / cols, ch = (p->height - footer) / rows;
    *footer_h = footer;
    for (int k = 0; k < n; k++) {
        const vb_frame *f = fr[k];
        panel_geom *q = &g[k];
        memset(q, 0, sizeof *q);
        q->cell = (rect){(k % cols) * cw, (k / cols) * ch, cw, ch};
        q->header = (rect){q->cell.x + pad, q->cell.y, cw - 2 * pad, header};
        rect area = {q->cell.x + pad, q->cell.y + header, cw - 2 * pad, ch - header - pad};
        if (area.w < 2) area.w = 2;
        if (area.h < 2) area.h = 2;
        z_window(p, f, &q->zlo, &q->zhi);
        if (p->view == VB_VIEW_TOP) {
            q->scale = fmin(area.w / f->lx, area.h / f->ly);
            int w = (int)lrint(f->lx * q->scale), h = (int)lrint(f->ly * q->scale);
            q->view = (rect){area.x + (area.w - w) / 2, area.y + (area.h - h) / 2, w, h};
            q->rows = 1;
        } else if (p->view == VB_VIEW_SIDE) {
            /* Strips of height (zhi - zlo) s separated by gaps of a third of it; choose the strip
             * count that gives the largest scale s (or the requested one). */
            double zh = q->zhi - q->zlo, best = 0.0;
            int kbest = 1, k0 = p->side_rows ? p->side_rows : 1, k1 = p->side_rows ? p->side_rows : 64;
            for (int k2 = k0; k2 <= k1; k2++) {
                double s = fmin(area.w / (f->lx / k2), area.h / (k2 * zh + (k2 - 1) * zh / 3.0));
                if (s > best) {
                    best = s;
                    kbest = k2;
                }
            }
            q->scale = best;
            q->rows = kbest;
            int w = (int)lrint(f->lx / kbest * best);
            int h = (int)lrint((kbest * zh + (kbest - 1) * zh / 3.0) * best);
            if (h > area.h) h = area.h;
            q->view = (rect){area.x + (area.w - w) / 2, area.y + (area.h - h) / 2, w, h};
        } else {
            q->view = area;
            q->rows = 1;
        }
    }
}

/* ---- overlays (CPU, on the read-back image) ---------------------------------------------- */

/* "1.23×10⁻³" for |v| outside [0.01, 1000), else fixed notation with 3 significant digits. */
static void fmt_num(char *buf, size_t len, double v) {
    if (v == 0.0 || (fabs(v) >= 0.01 && fabs(v) < 1000.0)) {
        snprintf(buf, len, "%.3g", v);
        return;
    }
    int e = (int)floor(log10(fabs(v)));
    double m = v / pow(10.0, e);
    if (fabs(m) >= 9.995) {
        m /= 10.0;
        e += 1;
    }
    static const char *sup[10] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    char ex[48] = "";
    char digits[16];
    snprintf(digits, sizeof digits, "%d", e < 0 ? -e : e);
    if (e < 0) strcat(ex, "⁻");
    for (char *d = digits; *d; d++) strcat(ex, sup[*d - '0']);
    snprintf(buf, len, "%.2f×10%s", m, ex);
}

/* The energy unit of an engine's frames (DESIGN.md section 2). */
static const char *energy_unit(vb_frame_kind k) { return k == VB_FRAME_CG ? "mσ²/τ̂²" : "m(σf)²"; }

/* "10⁻³" for 10^e. */
static void fmt_decade(char *buf, size_t len, int e) {
    static const char *sup[10] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    char digits[16], ex[64] = "";
    snprintf(digits, sizeof digits, "%d", e < 0 ? -e : e);
    if (e < 0) strcat(ex, "⁻");
    for (char *d = digits; *d; d++) strcat(ex, sup[*d - '0']);
    snprintf(buf, len, "10%s", ex);
}

static double nice_length(double target) {
    double e = pow(10.0, floor(log10(target)));
    double m = target / e;
    return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * e;
}

static void draw_header(vb_renderer *r, vb_image *img, const vb_frame *f, const panel_geom *g, int n) {
    const vb_render_params *p = &r->p;
    int S = text_size(p);
    if (g->header.h <= 0) return;
    int base = g->header.y + (int)lrint(1.3 * S);
    int x = g->header.x;
    if (f->label[0]) x += vb_font_draw(r->font, img, f->label, x, base, S, COL_TEXT) + S;
    if (!p->overlay) return;
    /* Scale bar (orthographic views): a nice length near 12% of the view width. */
    if (p->view != VB_VIEW_OBLIQUE && g->scale > 0.0) {
        double len = nice_length(0.12 * g->view.w / g->scale);
        int px = (int)lrint(len * g->scale);
        int th = S / 5 > 2 ? S / 5 : 2;
        vb_image_fill(img, x, base - S / 3 - th / 2, px, th, COL_TEXT);
        vb_image_fill(img, x, base - S / 3 - S / 3, th, 2 * (S / 3), COL_TEXT);
        vb_image_fill(img, x + px - th, base - S / 3 - S / 3, th, 2 * (S / 3), COL_TEXT);
        char lab[32];
        snprintf(lab, sizeof lab, "%g σ", len);
        x += px + S / 3 + vb_font_draw(r->font, img, lab, x + px + S / 3, base, S, COL_TEXT);
    }
    char tb[48], tt[48], line[224];
    fmt_num(tt, sizeof tt, f->T);
    if (f->kind == VB_FRAME_CG) {
        snprintf(tb, sizeof tb, "%.2f τ̂", f->t);
    } else {
        snprintf(tb, sizeof tb, "%.2f periods", f->t);
    }
    snprintf(line, sizeof line, "t = %s    φ = %.3f    T = %s %s", tb, f->phi, tt, energy_unit(f->kind));
    /* Right-aligned (second row with several panels); a smaller size when it would not fit. */
    if (n > 1) {
        base += (int)lrint(1.2 * S);
        x = g->header.x;
    }
    int avail = g->header.x + g->header.w - x - S;
    int size = S, w = vb_font_width(r->font, line, S);
    if (w > avail && avail > 0) {
        size = S * avail / w;
        if (size < 9) size = 9;
        w = vb_font_width(r->font, line, size);
    }
    vb_font_draw(r->font, img, line, g->header.x + g->header.w - w, base, size, COL_TEXT);
}

/* unit: the energy unit of the panels, NULL when they mix engines. */
static void draw_footer(vb_renderer *r, vb_image *img, int footer_h, const colour_range *cr, int no_phase,
                        const char *unit) {
    const vb_render_params *p = &r->p;
    if (footer_h <= 0) return;
    int S = text_size(p);
    int y0 = p->height - footer_h;
    /* Bar centred, moved right (and shortened) when its label on the left would not fit. */
    int bw = p->width * 2 / 5, bh = S, bx = (p->width - bw) / 2, by = y0 + S / 2;
    char energy_label[128];
    snprintf(energy_label, sizeof energy_label, "kinetic energy ½m(vx² + vy²)%s%s%s%s", unit ? " [" : "",
             unit ? unit : "", unit ? "]" : "", p->scale == VB_SCALE_LOG ? ", log scale" : "");
    const char *label = p->colour == VB_COLOUR_ENERGY
                            ? energy_label
                            : (no_phase ? "vertical phase (grey: not defined yet)" : "vertical phase");
    if (p->colour != VB_COLOUR_SYNC) {
        int need = vb_font_width(r->font, label, S) + 3 * S;
        if (bx < need) {
            bx = need;
            if (bx + bw > p->width - 2 * S) bw = p->width - 2 * S - bx;
        }
    }
    int base = by + bh + (int)lrint(1.2 * S);
    char a[48], b[48];
    if (p->colour == VB_COLOUR_SYNC) {
        int sw = S;
        const char *l1 = "δt < τₛ: collisions kick (Δ)", *l2 = "δt ≥ τₛ: synchronized (no kick)";
        int w1 = vb_font_width(r->font, l1, S), w2 = vb_font_width(r->font, l2, S);
        int total = sw + S / 2 + w1 + 2 * S + sw + S / 2 + w2;
        int x = (p->width - total) / 2, yb = y0 + footer_h / 2 + S / 3;
        vb_image_fill(img, x, yb - sw + S / 8, sw, sw, THEME_R->kicked);
        x += sw + S / 2;
        x += vb_font_draw(r->font, img, l1, x, yb, S, COL_TEXT) + 2 * S;
        vb_image_fill(img, x, yb - sw + S / 8, sw, sw, THEME_R->synced);
        x += sw + S / 2;
        vb_font_draw(r->font, img, l2, x, yb, S, COL_TEXT);
        return;
    }
    for (int i = 0; i < bw; i++) {
        double t = (i + 0.5) / bw;
        unsigned char c[3];
        if (p->colour == VB_COLOUR_ENERGY) vb_colour_energy(p->theme, t, c);
        else vb_colour_phase(p->theme, 2.0 * M_PI * t, c);
        vb_image_fill(img, bx + i, by, 1, bh, c);
    }
    if (p->colour == VB_COLOUR_ENERGY) {
        fmt_num(a, sizeof a, cr->lo);
        fmt_num(b, sizeof b, cr->hi);
    } else {
        snprintf(a, sizeof a, "0");
        snprintf(b, sizeof b, "2π");
        int wm = vb_font_width(r->font, "π", S);
        vb_font_draw(r->font, img, "π", bx + bw / 2 - wm / 2, base, S, COL_TEXT);
    }
    int wa = vb_font_width(r->font, a, S), wb = vb_font_width(r->font, b, S);
    vb_font_draw(r->font, img, a, bx - wa / 2, base, S, COL_TEXT);
    vb_font_draw(r->font, img, b, bx + bw - wb / 2, base, S, COL_TEXT);
    /* Log scale: a tick at every power of ten inside the range, labelled where the label clears
     * the end labels and the previous one (every k-th decade when they are dense). */
    if (p->colour == VB_COLOUR_ENERGY && p->scale == VB_SCALE_LOG && cr->lo > 0.0 && cr->hi > cr->lo) {
        int e0 = (int)ceil(log10(cr->lo) - 1e-9), e1 = (int)floor(log10(cr->hi) + 1e-9);
        int th = S / 8 > 1 ? S / 8 : 1, every = 1;
        double span = log(cr->hi / cr->lo);
        while ((e1 - e0 + 1) / every > 1 && bw / ((double)(e1 - e0 + 1) / every) < 3.0 * S) every++;
        int last_right = bx + wa / 2 + S / 2;
        for (int e = e0; e <= e1; e++) {
            int x = bx + (int)lrint(bw * log(pow(10.0, e) / cr->lo) / span);
            vb_image_fill(img, x - th / 2, by + bh, th, S / 3, COL_TEXT);
            if ((e - e0) % every) continue;
            char d[32];
            fmt_decade(d, sizeof d, e);
            int wd = vb_font_width(r->font, d, S);
            if (x - wd / 2 < last_right || x + wd / 2 > bx + bw - wb / 2 - S / 2) continue;
            vb_font_draw(r->font, img, d, x - wd / 2, base, S, COL_TEXT);
            last_right = x + wd / 2 + S / 2;
        }
    }
    int wl = vb_font_width(r->font, label, S);
    vb_font_draw(r->font, img, label, bx - wl - S * 2, by + bh - S / 8, S, COL_TEXT);
}

/* ---- frame rendering ------------------------------------------------------------------------ */

static void readback(vb_renderer *r, vb_image *out) {
    const vb_gl *gl = &r->gl;
    const int w = r->p.width, h = r->p.height;
    gl->ReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, r->rgba);
    /* GL rows run bottom-up: row j of the FBO is row h - 1 - j of the image. */
    for (int j = 0; j < h; j++) {
        const unsigned char *s = r->rgba + (size_t)j * w * 4;
        unsigned char *d = out->rgb + (size_t)(h - 1 - j) * w * 3;
        for (int i = 0; i < w; i++) {
            d[3 * i] = s[4 * i];
            d[3 * i + 1] = s[4 * i + 1];
            d[3 * i + 2] = s[4 * i + 2];
        }
    }
}

int vb_render_panels(vb_renderer *r, const vb_frame *const *fr, int n, vb_image *out, vb_err *err) {
    vb_err_clear(err);
    if (n < 1 || n > 64) return vb_err_set(err, VB_ERR_INPUT, "render: panel count %d: must be in [1, 64]", n);
    if (!out || out->width != r->p.width || out->height != r->p.height)
        return vb_err_set(err, VB_ERR_INPUT, "render: output image %d x %d does not match the renderer's %d x %d",
                          out ? out->width : 0, out ? out->height : 0, r->p.width, r->p.height);
    for (int k = 0; k < n; k++)
        if (frame_check(&r->p, fr[k], k, err)) return err->code;
    if (r->be->make_current(r->be, err)) return err->code;
    const vb_gl *gl = &r->gl;
    colour_range cr = {0.0, 1.0};
    if (r->p.colour == VB_COLOUR_ENERGY && energy_range(r, fr, n, &cr, err)) return err->code;
    panel_geom g[64];
    int footer_h = 0;
    layout(r, fr, n, g, &footer_h);

    gl->BindFramebuffer(GL_FRAMEBUFFER, r->fbo);
    gl->Enable(GL_FRAMEBUFFER_SRGB);
    gl->Disable(GL_SCISSOR_TEST);
    gl->Viewport(0, 0, r->p.width, r->p.height);
    set_clear(r, COL_BG);
    gl->Clear(GL_COLOR_BUFFER_BIT); /* the oblique view clears its own depth */
    gl->Enable(GL_SCISSOR_TEST);
    for (int k = 0; k < n; k++) {
        int rc = r->p.view == VB_VIEW_TOP    ? draw_top(r, fr[k], &g[k], &cr, err)
                 : r->p.view == VB_VIEW_SIDE ? draw_side(r, fr[k], &g[k], &cr, err)
                                             : draw_oblique(r, fr[k], &g[k], &cr, err);
        if (rc) return rc;
    }
    gl->Disable(GL_SCISSOR_TEST);
    gl->Disable(GL_FRAMEBUFFER_SRGB);
    readback(r, out);
    if (check_gl(r, "drawing and readback", err)) return err->code;
    for (int k = 0; k < n; k++) draw_header(r, out, fr[k], &g[k], n);
    int no_phase = 0;
    for (int k = 0; k < n; k++) no_phase |= !fr[k]->has_phase;
    const char *unit = energy_unit(fr[0]->kind);
    for (int k = 1; k < n; k++)
        if (fr[k]->kind != fr[0]->kind) unit = NULL;
    draw_footer(r, out, footer_h, &cr, r->p.colour == VB_COLOUR_PHASE && no_phase, unit);
    return VB_OK;
}

int vb_render_frame(vb_renderer *r, const vb_frame *f, vb_image *out, vb_err *err) {
    const vb_frame *fr[1] = {f};
    return vb_render_panels(r, fr, 1, out, err);
}
