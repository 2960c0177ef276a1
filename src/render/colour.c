/* Colour maps and sRGB transfer functions.
 * - viridis (van der Walt & Smith 2015, CC0): its 10 published sRGB samples at t = k/9
 *   (viridisLite), interpolated in OKLab (Ottosson 2020), which is close to perceptually uniform,
 *   so the interpolation keeps viridis' even lightness ramp.
 * - cyclic phase map: a hue circle at constant OKLab lightness and chroma, so that no phase looks
 *   brighter than another and 0 and 2 pi meet without a seam.
 * Both are tabulated once (LUT_N entries) and looked up by nearest entry. */
#include <math.h>
#include <pthread.h>

#include "render_internal.h"

enum { LUT_N = 1024 };

static unsigned char viridis_lut[LUT_N][3];
static unsigned char cyclic_lut[LUT_N][3];
static float srgb_decode_lut[256];
static pthread_once_t lut_once = PTHREAD_ONCE_INIT;

static const unsigned char viridis_samples[10][3] = {
    {0x44, 0x01, 0x54}, {0x48, 0x28, 0x78}, {0x3E, 0x4A, 0x89}, {0x31, 0x68, 0x8E}, {0x26, 0x82, 0x8E},
    {0x1F, 0x9E, 0x89}, {0x35, 0xB7, 0x79}, {0x6D, 0xCD, 0x59}, {0xB4, 0xDE, 0x2C}, {0xFD, 0xE7, 0x25}};

/* Cyclic map: OKLab lightness and chroma; chroma 0.10 at L 0.70 stays inside the sRGB gamut at
 * every hue (checked in the unit test by the round trip). */
#define CYCLIC_L 0.70
#define CYCLIC_C 0.10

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
        double t = 9.0 * i / (LUT_N - 1);
        int k = (int)t;
        if (k > 8) k = 8;
        double w = t - k, mix[3], lin[3];
        for (int c = 0; c < 3; c++) mix[c] = (1 - w) * lab[k][c] + w * lab[k + 1][c];
        oklab_to_linear(mix, lin);
        for (int c = 0; c < 3; c++) viridis_lut[i][c] = vb_linear_to_srgb8(lin[c]);
        double h = 2.0 * M_PI * i / LUT_N;
        double cyc[3] = {CYCLIC_L, CYCLIC_C * cos(h), CYCLIC_C * sin(h)};
        oklab_to_linear(cyc, lin);
        for (int c = 0; c < 3; c++) cyclic_lut[i][c] = vb_linear_to_srgb8(lin[c]);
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

void vb_colour_cyclic(double phase, unsigned char rgb[3]) {
    luts();
    double u = phase / (2.0 * M_PI);
    if (!isfinite(u)) u = 0.0;
    u -= floor(u);
    int i = (int)lrint(u * LUT_N) % LUT_N;
    rgb[0] = cyclic_lut[i][0];
    rgb[1] = cyclic_lut[i][1];
    rgb[2] = cyclic_lut[i][2];
}

double vb_cyclic_gamut_excess(void) {
    double worst = 0.0;
    for (int i = 0; i < 360; i++) {
        double h = 2.0 * M_PI * i / 360.0, lin[3];
        double cyc[3] = {CYCLIC_L, CYCLIC_C * cos(h), CYCLIC_C * sin(h)};
        oklab_to_linear(cyc, lin);
        for (int c = 0; c < 3; c++) {
            if (-lin[c] > worst) worst = -lin[c];
            if (lin[c] - 1.0 > worst) worst = lin[c] - 1.0;
        }
    }
    return worst;
}
