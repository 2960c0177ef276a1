/// vibro renderer: draws vb_frame snapshots (grains as lit sphere impostors) into RGB8 images with
/// an off-screen GL context (OSMesa / llvmpipe), with colourings, colour bar, text overlays and
/// multi-panel layouts. Owns the GL context and every GL call of the project; reads frames and
/// never changes them; knows nothing of scenes, engines or files (PNG / MP4: vibro/video.h).
/// A renderer is bound to the thread that created it (GL contexts are per thread).
#ifndef VIBRO_RENDER_H
#define VIBRO_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "vibro/common.h"
#include "vibro/frame.h"

#ifdef __cplusplus
extern "C" {
#endif

/// An 8-bit RGB image, rows top-down, no padding (stride = 3 * width).
typedef struct vb_image {
    int width, height;  ///< pixels
    unsigned char *rgb; ///< 3 * width * height bytes, row 0 = top
} vb_image;

/// Allocate a width x height image (zeroed). NULL on allocation failure.
vb_image *vb_image_create(int width, int height);
void vb_image_destroy(vb_image *img);
/// FNV-1a hash of size and pixels (golden tests).
uint64_t vb_image_hash(const vb_image *img);

typedef enum vb_view {
    VB_VIEW_TOP = 0,    ///< orthographic, looking down -z at the x-y plane
    VB_VIEW_SIDE = 1,   ///< orthographic x-z slab, looking along +y, plates drawn (dem only)
    VB_VIEW_OBLIQUE = 2 ///< perspective view of the whole cell from above and aside
} vb_view;

typedef enum vb_colouring {
    VB_COLOUR_ENERGY = 0, ///< horizontal kinetic energy (m/2)(vx^2+vy^2), viridis
    VB_COLOUR_PHASE = 1,  ///< vertical phase in [0, 2 pi), cyclic map (grey while !frame->has_phase)
    VB_COLOUR_SYNC = 2,   ///< cg: time since last collision below / above tau_s (needs has_since)
    VB_COLOUR_PLAIN = 3   ///< one colour
} vb_colouring;

typedef enum vb_colour_scale { VB_SCALE_LOG = 0, VB_SCALE_LINEAR = 1 } vb_colour_scale;

typedef enum vb_gl_backend_kind { VB_GL_OSMESA = 0 } vb_gl_backend_kind;

/// Colour theme: dark (screens, movies) or light (print, slides). Every grain colour of either
/// has at least a 3:1 contrast against the theme's floor (WCAG 2.1 SC 1.4.11).
typedef enum vb_theme { VB_THEME_DARK = 0, VB_THEME_LIGHT = 1 } vb_theme;

/// The sRGB colours of a theme.
typedef struct vb_theme_colours {
    unsigned char bg[3];       ///< around the panels
    unsigned char floor[3];    ///< the cell behind the grains
    unsigned char plate[3];    ///< side-view plates, oblique-view frame
    unsigned char text[3];     ///< overlays
    unsigned char plain[3];    ///< plain grains
    unsigned char no_phase[3]; ///< phase colouring before phases are defined
    unsigned char kicked[3];   ///< sync colouring: since < tau_s (collisions still kick)
    unsigned char synced[3];   ///< sync colouring: since >= tau_s (synchronized)
} vb_theme_colours;
/// The colours of theme th.
const vb_theme_colours *vb_theme_get(vb_theme th);

/// Renderer parameters; start from vb_render_params_default().
typedef struct vb_render_params {
    int width, height;        ///< output size, pixels, even, in [16, 8192]; default 1280 x 720
    vb_view view;             ///< default VB_VIEW_TOP
    vb_colouring colour;      ///< default VB_COLOUR_ENERGY
    vb_colour_scale scale;    ///< energy scale; default VB_SCALE_LOG
    vb_theme theme;           ///< colours of background, text and maps; default VB_THEME_DARK
    /// Energy range, energy units (m = 1). cmin >= cmax: automatic per image, from all panels'
    /// grains: linear [0, q99], log [q01, q99] with q = quantiles of the per-grain energies
    /// (zeros excluded for log). Default 0, 0 (automatic).
    double cmin, cmax;
    int overlay;              ///< draw time, phi, T, colour bar and scale bar; default 1
    double slab_width;        ///< side view: slab thickness in y, grain diameters; default 2.5
    double slab_y;            ///< side view: slab centre in y, grain diameters; < 0: ly / 2 (default -1)
    int side_rows;            ///< side view: number of stacked strips the x range is cut into; 0 = best fit (default)
    /// Lab-frame vertical window for side and oblique views, grain diameters. zmin >= zmax: follow
    /// the plates of each frame (z_floor - 0.25 to z_floor + h + 0.25). Default 0, 0.
    double zmin, zmax;
    double elevation_deg;     ///< oblique view: camera elevation above the plane, degrees; default 35
    double azimuth_deg;       ///< oblique view: camera azimuth from the -y axis, degrees; default 25
    const char *font_file;    ///< TrueType font; NULL = $VIBRO_FONT, else the installed copy, else the build's DejaVu Sans
    vb_gl_backend_kind backend; ///< default VB_GL_OSMESA
    int tune_malloc;          ///< call vb_render_tune_malloc() when creating; default 1
} vb_render_params;

/// Defaults as documented on each field.
vb_render_params vb_render_params_default(void);
/// Check every field; returns VB_OK or VB_ERR_INPUT with a message naming field, value and range.
int vb_render_params_check(const vb_render_params *p, vb_err *err);

typedef struct vb_renderer vb_renderer;

/// Create a renderer (GL context, FBO, shaders, font) bound to the calling thread. Errors name the
/// failing step (with the GL info log for shaders); there is no fallback path.
vb_renderer *vb_render_create(const vb_render_params *p, vb_err *err);
void vb_render_destroy(vb_renderer *r);
/// "OpenGL 4.5 (Core Profile) Mesa 22.3.6, llvmpipe (LLVM 15.0.6, 256 bits)"
const char *vb_render_gl_info(const vb_renderer *r);

/// Render one frame into out (allocated by the caller at the renderer's size).
int vb_render_frame(vb_renderer *r, const vb_frame *f, vb_image *out, vb_err *err);
/// Render n >= 1 frames side by side (grid of n panels, each labelled with frame->label), with
/// one shared colour range and colour bar.
int vb_render_panels(vb_renderer *r, const vb_frame *const *frames, int n, vb_image *out, vb_err *err);

/// Colour maps (sRGB bytes). t in [0, 1] (clamped). Viridis itself, whole.
void vb_colour_viridis(double t, unsigned char rgb[3]);
/// The energy map of theme th: the part [t0, t1] of viridis with >= 3:1 contrast against the
/// theme's floor, stretched over t in [0, 1] (clamped).
void vb_colour_energy(vb_theme th, double t, unsigned char rgb[3]);
/// The viridis interval [*t0, *t1] the energy map of th uses.
void vb_colour_energy_range(vb_theme th, double *t0, double *t1);
/// Cyclic map of a phase (radians, any value; period 2 pi) for theme th: colour-blind safe
/// (after CET-CBC1), light at 0, yellow at pi/2, dark at pi, blue at 3 pi/2.
void vb_colour_phase(vb_theme th, double phase, unsigned char rgb[3]);

/// Make glibc keep freed memory instead of returning it to the kernel after every frame (llvmpipe
/// frees and re-allocates its bins per frame, and page faults are slow): M_TRIM_THRESHOLD and
/// M_TOP_PAD. Process-wide; vb_render_create calls it; idempotent.
void vb_render_tune_malloc(void);

#ifdef __cplusplus
}
#endif
#endif
