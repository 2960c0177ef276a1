/* Colour maps, themes and sRGB transfer functions.
 * - viridis (van der Walt & Smith 2015, CC0): its 10 published sRGB samples at t = k/9
 *   (viridisLite), interpolated in OKLab (Ottosson 2020), which is close to perceptually uniform,
 *   so the interpolation keeps viridis' even lightness ramp.
 * - energy map of a theme: the part of viridis whose every colour has at least
 *   VB_MIN_CONTRAST (WCAG 2.1 contrast ratio, SC 1.4.11 asks 3:1 for graphics) against the
 *   theme's floor, stretched over [0, 1]: viridis' lightness rises monotonically, so that part
 *   is one interval, found by bisection (dark theme: from t = 0.31 up; light: up to t = 0.56).
 * - cyclic phase map of a theme, built as Kovesi's colour-blind-safe cyclic maps (CET-CBC1,
 *   "Colour maps for the colour blind", 2017): a loop in the plane of lightness and the
 *   blue-yellow axis, the one colour axis that protanopes and deuteranopes keep. Phase 0 is the
 *   light end, pi/2 yellow, pi the dark end, 3 pi/2 blue: phases pi apart differ in lightness or
 *   in blue-yellow (or both) for normal and dichromat vision alike, and 0 and 2 pi meet without a
 *   seam. Lightness range, chroma and the two hues (OKLab h = 110 deg yellow, 265 deg blue) were
 *   chosen to maximise the smallest OKLab distance between opposite phases under the Machado et
 *   al. (2009) deuteranopia and protanopia simulations while keeping the sRGB gamut and 3:1
 *   contrast against the theme's floor (the unit test measures both).
 * All are tabulated once (LUT_N entries) and looked up by nearest entry. */
#include <math.h>
#include <pthread.h>
#include <string.h>

#include "render_internal.h"

enum { LUT_N = 1024 };

static unsigned char viridis_lut[LUT_N][3];
static unsigned char energy_lut[2][LUT_N][3];
static unsigned char cyclic_lut[2][LUT_N][3];
static float srgb_decode_lut[256];
static pthread_once_t lut_once = PTHREAD_ONCE_INIT;

static const unsigned char viridis_samples[10][3] = {
    {0x44, 0x01, 0x54}, {0x48, 0x28, 0x78}, {0x3E, 0x4A, 0x89}, {0x31, 0x68, 0x8E}, {0x26, 0x82, 0x8E},
    {0x1F, 0x9E, 0x89}, {0x35, 0xB7, 0x79}, {0x6D, 0xCD, 0x59}, {0xB4, 0xDE, 0x2C}, {0xFD, 0xE7, 0x25}};

/* The themes' colours (sRGB). Floors: the cell behind the grains, what every grain colour is
 * measured against. */
static const vb_theme_colours themes[2] = {
    /* dark: bg, floor, plate, text, plain, no_phase, kicked, synced */
    {{0x24, 0x24, 0x2a}, {0x10, 0x10, 0x14}, {0x9a, 0x9c, 0xa3}, {0xe8, 0xe8, 0xe8},
     {0xc8, 0x9b, 0x5a}, {0x80, 0x80, 0x80}, {0xf0, 0x8a, 0x24}, {0x3d, 0x7e, 0xc9}},
    /* light (print, slides) */
    {{0xff, 0xff, 0xff}, {0xf4, 0xf4, 0xf6}, {0x5a, 0x5c, 0x63}, {0x18, 0x18, 0x1c},
     {0x8a, 0x62, 0x24}, {0x70, 0x70, 0x70}, {0xb8, 0x52, 0x00}, {0x25, 0x5c, 0xa8}}};

/* Cyclic maps (see the top of the file): OKLab lightness centre and half-range, chroma. */
typedef struct cyclic_def { double L0, dL, C; } cyclic_def;
static const cyclic_def cyclic_defs[2] = {{0.70, 0.155, 0.125}, {0.52, 0.12, 0.11}};
#define CYCLIC_HUE_YELLOW (110.0 * M_PI / 180.0)
#define CYCLIC_HUE_BLUE (265.0 * M_PI / 180.0)

double vb_srgb_to_linear(double c) {
    return c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4);
}

double vb_linear_to_srgb(double c) {
    if (c <= 0.0) return 0.0;
    if (c >= 1.0) return 1.0;
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1.0 / 2.4) - 0.055;
}

unsigned char vb_linear_to_srgb8(double c) {
    return (unsigned char)lrint(255.0 * vb_linear_to_srgb(c));
}

/* Encoding table for compositing (text): ENC_N steps of linear light. The step 1/16383 is below
 * the smallest linear difference between two sRGB codes (about 3e-4, between codes 0 and 1). */
enum { ENC_N = 16384 };
static unsigned char srgb_encode_lut[ENC_N];

static void linear_to_oklab(const double rgb[3], double lab[3]) {
    double l = 0.4122214708 * rgb[0] + 0.5363325363 * rgb[1] + 0.0514459929 * rgb[2];
    double m = 0.2119034982 * rgb[0] + 0.6806995451 * rgb[1] + 0.1073969566 * rgb[2];
    double s = 0.0883024619 * rgb[0] + 0.2817188376 * rgb[1] + 0.6299787005 * rgb[2];
    l = cbrt(l); m = cbrt(m); s = cbrt(s);
    lab[0] = 0.2104542553 * l + 0.7936177850 * m - 0.0040720468 * s;
    lab[1] = 1.9779984951 * l - 2.4285922050 * m + 0.4505937099 * s;
    lab[2] = 0.0259040371 * l + 0.7827717662 * m - 0.8086757660 * s;
}

static void oklab_to_linear(const double lab[3], double rgb[3]) {
    double l = lab[0] + 0.3963377774 * lab[1] + 0.2158037573 * lab[2];
    double m = lab[0] - 0.1055613458 * lab[1] - 0.0638541728 * lab[2];
    double s = lab[0] - 0.0894841775 * lab[1] - 1.2914855480 * lab[2];
    l = l * l * l; m = m * m * m; s = s * s * s;
    rgb[0] = 4.0767416621 * l - 3.3077115913 * m + 0.2309699292 * s;
    rgb[1] = -1.2684380046 * l + 2.6097574011 * m - 0.3413193965 * s;
    rgb[2] = -0.0041960863 * l - 0.7034186147 * m + 1.7076147010 * s;
}

/* Viridis at t in [0, 1], OKLab-interpolated between its samples (lab). */
static void viridis_at(double lab[10][3], double t, unsigned char rgb[3]) {
    double u = 9.0 * t;
    int k = (int)u;
    if (k > 8) k = 8;
    if (k < 0) k = 0;
    double w = u - k, mix[3], lin[3];
    for (int c = 0; c < 3; c++) mix[c] = (1 - w) * lab[k][c] + w * lab[k + 1][c];
    oklab_to_linear(mix, lin);
    for (int c = 0; c < 3; c++) rgb[c] = vb_linear_to_srgb8(lin[c]);
}

/* The cyclic map of theme th at phase h (radians), in OKLab. */
static void cyclic_oklab(int th, double h, double lab[3]) {
    const cyclic_def *d = &cyclic_defs[th];
    double s = sin(h), hue = s >= 0.0 ? CYCLIC_HUE_YELLOW : CYCLIC_HUE_BLUE;
    lab[0] = d->L0 + d->dL * cos(h);
    lab[1] = d->C * fabs(s) * cos(hue);
    lab[2] = d->C * fabs(s) * sin(hue);
}

/* Bisection target: a little above the required ratio, so that rounding to sRGB bytes keeps it. */
#define CONTRAST_MARGIN 0.02
static double energy_range[2][2];

static void build_luts(void) {
    for (int i = 0; i < 256; i++) srgb_decode_lut[i] = (float)vb_srgb_to_linear(i / 255.0);
    for (int i = 0; i < ENC_N; i++) srgb_encode_lut[i] = vb_linear_to_srgb8((double)i / (ENC_N - 1));
    double lab[10][3];
    for (int k = 0; k < 10; k++) {
        double lin[3];
        for (int c = 0; c < 3; c++) lin[c] = vb_srgb_to_linear(viridis_samples[k][c] / 255.0);
        linear_to_oklab(lin, lab[k]);
    }
    for (int i = 0; i < LUT_N; i++) {
        unsigned char *v = viridis_lut[i];
        viridis_at(lab, (double)i / (LUT_N - 1), v);
    }
    for (int th = 0; th < 2; th++) {
        /* energy: the viridis interval [t0, t1] with enough contrast against the floor and against
         * the background around the panels (where the colour bar is): the brighter of the two
         * for the dark theme, the darker for the light one */
        double yf = vb_relative_luminance(themes[th].floor), yb = vb_relative_luminance(themes[th].bg);
        double ybg = th == VB_THEME_DARK ? fmax(yf, yb) : fmin(yf, yb), t0 = 0.0, t1 = 1.0;
        double lo = 0.0, hi = 1.0;
        unsigned char c[3];
        for (int it = 0; it < 40; it++) { /* contrast with the floor rises with t (dark) / falls (light) */
            double mid = 0.5 * (lo + hi);
            viridis_at(lab, mid, c);
            int ok = vb_contrast_ratio(vb_relative_luminance(c), ybg) >= VB_MIN_CONTRAST + CONTRAST_MARGIN;
            if (th == VB_THEME_DARK ? ok : !ok) hi = mid;
            else lo = mid;
        }
        if (th == VB_THEME_DARK) t0 = hi;
        else t1 = lo;
        energy_range[th][0] = t0;
        energy_range[th][1] = t1;
        for (int i = 0; i < LUT_N; i++) viridis_at(lab, t0 + (t1 - t0) * i / (LUT_N - 1), energy_lut[th][i]);
        for (int i = 0; i < LUT_N; i++) {
            double lin[3], ok[3];
            cyclic_oklab(th, 2.0 * M_PI * i / LUT_N, ok);
            oklab_to_linear(ok, lin);
            for (int k = 0; k < 3; k++) cyclic_lut[th][i][k] = vb_linear_to_srgb8(lin[k]);
        }
    }
}

static void luts(void) { pthread_once(&lut_once, build_luts); }

const unsigned char *vb_srgb_encode_table(int *n) {
    luts();
    *n = ENC_N;
    return srgb_encode_lut;
}

const float *vb_srgb_decode_table(void) {
    luts();
    return srgb_decode_lut;
}

void vb_colour_viridis(double t, unsigned char rgb[3]) {
    luts();
    if (!(t > 0.0)) t = 0.0; /* NaN -> 0 */
    if (t > 1.0) t = 1.0;
    int i = (int)lrint(t * (LUT_N - 1));
    rgb[0] = viridis_lut[i][0];
    rgb[1] = viridis_lut[i][1];
    rgb[2] = viridis_lut[i][2];
}

static int theme_index(vb_theme th) { return th == VB_THEME_LIGHT ? 1 : 0; }

void vb_colour_energy(vb_theme th, double t, unsigned char rgb[3]) {
    luts();
    if (!(t > 0.0)) t = 0.0; /* NaN -> 0 */
    if (t > 1.0) t = 1.0;
    int i = (int)lrint(t * (LUT_N - 1));
    memcpy(rgb, energy_lut[theme_index(th)][i], 3);
}

void vb_colour_energy_range(vb_theme th, double *t0, double *t1) {
    luts();
    *t0 = energy_range[theme_index(th)][0];
    *t1 = energy_range[theme_index(th)][1];
}

void vb_colour_phase(vb_theme th, double phase, unsigned char rgb[3]) {
    luts();
    double u = phase / (2.0 * M_PI);
    if (!isfinite(u)) u = 0.0;
    u -= floor(u);
    int i = (int)lrint(u * LUT_N) % LUT_N;
    memcpy(rgb, cyclic_lut[theme_index(th)][i], 3);
}

const vb_theme_colours *vb_theme_get(vb_theme th) { return &themes[theme_index(th)]; }

double vb_relative_luminance(const unsigned char rgb[3]) {
    return 0.2126 * vb_srgb_to_linear(rgb[0] / 255.0) + 0.7152 * vb_srgb_to_linear(rgb[1] / 255.0) +
           0.0722 * vb_srgb_to_linear(rgb[2] / 255.0);
}

double vb_contrast_ratio(double y1, double y2) {
    double hi = y1 > y2 ? y1 : y2, lo = y1 > y2 ? y2 : y1;
    return (hi + 0.05) / (lo + 0.05);
}

void vb_srgb_to_oklab(const unsigned char rgb[3], double lab[3]) {
    double lin[3];
    for (int c = 0; c < 3; c++) lin[c] = vb_srgb_to_linear(rgb[c] / 255.0);
    linear_to_oklab(lin, lab);
}

double vb_cyclic_gamut_excess(vb_theme th) {
    double worst = 0.0;
    for (int i = 0; i < 360; i++) {
        double h = 2.0 * M_PI * i / 360.0, lin[3], cyc[3];
        cyclic_oklab(theme_index(th), h, cyc);
        oklab_to_linear(cyc, lin);
        for (int c = 0; c < 3; c++) {
            if (-lin[c] > worst) worst = -lin[c];
            if (lin[c] - 1.0 > worst) worst = lin[c] - 1.0;
        }
    }
    return worst;
}
