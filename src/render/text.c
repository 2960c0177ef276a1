/* Text overlays with FreeType: glyphs are rendered once per (size, code point) into a cache and
 * composited with their coverage as alpha, in linear light (sRGB decoded, blended, re-encoded). */
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <ft2build.h>
#include FT_FREETYPE_H
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "render_internal.h"

enum { CACHE_SLOTS = 2048 }; /* open addressing; a frame's text uses well under 200 glyphs */

typedef struct glyph {
    unsigned key;         /* (size << 21) | code point; 0 = empty */
    int w, h, left, top;  /* bitmap size and bearing, pixels */
    int advance;          /* pixels */
    unsigned char *cov;   /* w * h coverage bytes */
} glyph;

struct vb_font {
    FT_Library lib;
    FT_Face face;
    int size;             /* pixel size currently set on face */
    glyph cache[CACHE_SLOTS];
};

/* dir of path (in place): "/a/b/c" -> "/a/b"; returns 0 if there is no slash. */
static int cut_dir(char *path) {
    char *slash = strrchr(path, '/');
    if (!slash) return 0;
    *slash = '\0';
    return 1;
}

/* An object of this file: dladdr of its address names the binary or library holding it. */
static const char font_anchor = 0;

static int readable(const char *path) { return access(path, R_OK) == 0; }

/* The installed copy lies at a fixed path relative to the binary (VIBRO_FONT_REL_BIN, from
 * <prefix>/bin) and to the shared library (VIBRO_FONT_REL_LIB, from <prefix>/lib), so an
 * installed prefix can be moved; a build tree has neither and uses the system font. */
const char *vb_font_default_path(char *buf, size_t len) {
    const char *env = getenv("VIBRO_FONT");
    if (env && env[0]) {
        snprintf(buf, len, "%s", env);
        return buf;
    }
    char dir[PATH_MAX];
    Dl_info info;
    if (dladdr(&font_anchor, &info) && info.dli_fname && info.dli_fname[0] == '/') {
        snprintf(dir, sizeof dir, "%s", info.dli_fname);
        if (cut_dir(dir) && (size_t)snprintf(buf, len, "%s/%s", dir, VIBRO_FONT_REL_LIB) < len && readable(buf))
            return buf;
    }
    ssize_t n = readlink("/proc/self/exe", dir, sizeof dir - 1);
    if (n > 0) {
        dir[n] = '\0';
        if (cut_dir(dir) && (size_t)snprintf(buf, len, "%s/%s", dir, VIBRO_FONT_REL_BIN) < len && readable(buf))
            return buf;
    }
    snprintf(buf, len, "%s", VIBRO_FONT_FILE);
    return buf;
}

vb_font *vb_font_open(const char *path, vb_err *err) {
    vb_font *f = calloc(1, sizeof *f);
    if (!f) {
        vb_err_set(err, VB_ERR_RUNTIME, "render: out of memory opening the font");
        return NULL;
    }
    if (FT_Init_FreeType(&f->lib)) {
        free(f);
        vb_err_set(err, VB_ERR_RUNTIME, "render: FreeType initialisation failed");
        return NULL;
    }
    if (FT_New_Face(f->lib, path, 0, &f->face)) {
        FT_Done_FreeType(f->lib);
        free(f);
        vb_err_set(err, VB_ERR_RUNTIME, "render: cannot open font file '%s' (install fonts-dejavu-core)", path);
        return NULL;
    }
    return f;
}

void vb_font_close(vb_font *f) {
    if (!f) return;
    for (int i = 0; i < CACHE_SLOTS; i++) free(f->cache[i].cov);
    FT_Done_Face(f->face);
    FT_Done_FreeType(f->lib);
    free(f);
}

/* Decode one UTF-8 sequence; invalid bytes map to U+FFFD and advance by one. */
static unsigned next_cp(const unsigned char **s) {
    const unsigned char *p = *s;
    unsigned c = p[0];
    int n = c < 0x80 ? 0 : (c >> 5) == 6 ? 1 : (c >> 4) == 14 ? 2 : (c >> 3) == 30 ? 3 : -1;
    if (n < 0) {
        *s = p + 1;
        return 0xFFFD;
    }
    unsigned cp = n == 0 ? c : c & (0x3F >> n);
    for (int k = 1; k <= n; k++) {
        if ((p[k] & 0xC0) != 0x80) {
            *s = p + 1;
            return 0xFFFD;
        }
        cp = (cp << 6) | (p[k] & 0x3F);
    }
    *s = p + n + 1;
    return cp;
}

static const glyph *get_glyph(vb_font *f, unsigned cp, int size) {
    unsigned key = ((unsigned)size << 21) | (cp & 0x1FFFFF);
    unsigned h = (key * 2654435761u) % CACHE_SLOTS;
    for (int probe = 0; probe < CACHE_SLOTS; probe++, h = (h + 1) % CACHE_SLOTS) {
        glyph *g = &f->cache[h];
        if (g->key == key) return g;
        if (g->key != 0) continue;
        if (f->size != size) {
            if (FT_Set_Pixel_Sizes(f->face, 0, (FT_UInt)size)) return NULL;
            f->size = size;
        }
        if (FT_Load_Char(f->face, cp, FT_LOAD_RENDER)) return NULL;
        FT_GlyphSlot s = f->face->glyph;
        g->w = (int)s->bitmap.width;
        g->h = (int)s->bitmap.rows;
        g->left = s->bitmap_left;
        g->top = s->bitmap_top;
        g->advance = (int)((s->advance.x + 32) >> 6);
        g->cov = malloc((size_t)g->w * g->h + 1);
        if (!g->cov) return NULL;
        for (int y = 0; y < g->h; y++)
            memcpy(g->cov + (size_t)y * g->w, s->bitmap.buffer + (ptrdiff_t)y * s->bitmap.pitch, (size_t)g->w);
        g->key = key;
        return g;
    }
    return NULL;
}

static int text_run(vb_font *f, vb_image *img, const char *utf8, int x, int y, int size, const unsigned char rgb[3]) {
    const float *dec = vb_srgb_decode_table();
    int nenc;
    const unsigned char *enc = vb_srgb_encode_table(&nenc);
    const float top = (float)(nenc - 1);
    const unsigned char *s = (const unsigned char *)utf8;
    int pen = x;
    float fg[3] = {dec[rgb[0]], dec[rgb[1]], dec[rgb[2]]};
    while (*s) {
        unsigned cp = next_cp(&s);
        const glyph *g = get_glyph(f, cp, size);
        if (!g) continue;
        if (img) {
            for (int gy = 0; gy < g->h; gy++) {
                int py = y - g->top + gy;
                if (py < 0 || py >= img->height) continue;
                for (int gx = 0; gx < g->w; gx++) {
                    int px = pen + g->left + gx;
                    if (px < 0 || px >= img->width) continue;
                    unsigned a = g->cov[(size_t)gy * g->w + gx];
                    if (!a) continue;
                    unsigned char *d = img->rgb + 3 * ((size_t)py * img->width + px);
                    float al = a / 255.0f;
                    for (int c = 0; c < 3; c++) d[c] = enc[(int)((dec[d[c]] * (1 - al) + fg[c] * al) * top + 0.5f)];
                }
            }
        }
        pen += g->advance;
    }
    return pen - x;
}

int vb_font_draw(vb_font *f, vb_image *img, const char *utf8, int x, int y, int size, const unsigned char rgb[3]) {
    return text_run(f, img, utf8, x, y, size, rgb);
}

int vb_font_width(vb_font *f, const char *utf8, int size) {
    static const unsigned char none[3] = {0, 0, 0};
    return text_run(f, NULL, utf8, 0, 0, size, none);
}
