/* Internals shared by vb_render's source files. */
#ifndef VB_RENDER_INTERNAL_H
#define VB_RENDER_INTERNAL_H

#include "vibro/render.h"

/* sRGB transfer functions (IEC 61966-2-1), values in [0, 1]. */
double vb_srgb_to_linear(double c);
double vb_linear_to_srgb(double c);
unsigned char vb_linear_to_srgb8(double c);
/* 256-entry table: sRGB byte -> linear value. */
const float *vb_srgb_decode_table(void);
/* Table of *n entries: index round(linear * (*n - 1)) -> sRGB byte. */
const unsigned char *vb_srgb_encode_table(int *n);
/* Largest excursion of theme th's cyclic map outside [0, 1] in linear RGB before clamping (0 = in gamut). */
double vb_cyclic_gamut_excess(vb_theme th);
/* Contrast every grain colour keeps against its theme's floor: WCAG 2.1 SC 1.4.11 (non-text). */
#define VB_MIN_CONTRAST 3.0
/* WCAG 2.1 relative luminance of an sRGB colour, and the contrast ratio (Y1 + 0.05)/(Y2 + 0.05)
 * of the lighter over the darker. */
double vb_relative_luminance(const unsigned char rgb[3]);
double vb_contrast_ratio(double y1, double y2);
/* OKLab (Ottosson 2020) of an sRGB colour. */
void vb_srgb_to_oklab(const unsigned char rgb[3], double lab[3]);

/* FreeType text, drawn on an RGB image with coverage blended in linear light. */
typedef struct vb_font vb_font;
vb_font *vb_font_open(const char *path, vb_err *err);
/* The font used when vb_render_params.font_file is NULL: $VIBRO_FONT, else the copy an install
 * put in <prefix>/share/vibro/fonts (found from the library's or the executable's location),
 * else the build's VIBRO_FONT_FILE. Returns buf. */
const char *vb_font_default_path(char *buf, size_t len);
void vb_font_close(vb_font *f);
/* Draw UTF-8 text with the baseline's left end at (x, y) pixels; size = pixel height of the em.
 * Returns the advance width in pixels. */
int vb_font_draw(vb_font *f, vb_image *img, const char *utf8, int x, int y, int size, const unsigned char rgb[3]);
int vb_font_width(vb_font *f, const char *utf8, int size);

/* Compile a fragment shader (GLSL 330 core, "#version" line prepended) with the renderer's
 * context; the error carries the GL info log. For tests of the shader error path. */
int vb_render_check_fragment_shader(vb_renderer *r, const char *source, vb_err *err);

/* Filled rectangle (clipped), sRGB colour. */
void vb_image_fill(vb_image *img, int x, int y, int w, int h, const unsigned char rgb[3]);

#endif
