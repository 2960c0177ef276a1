/* Renderer and video tests.
 * golden: fixed synthetic scenes (synth.h) rendered at 640 x 360 for each view, each colouring and
 *   a two-panel layout with text, compared with tests/golden/ref/<case>.png: exact pixel hash
 *   first, then a tolerance comparison; on a mismatch the actual image and a diff image are written
 *   to <build>/tests/golden/out/. Refs change only through `cmake --build <dir> --target
 *   golden_update` (runs `test_golden --update`), in a commit that says why.
 *   Also: an MP4 encoded through the asynchronous writer and decoded back, the frame sink, and the
 *   renderer's input errors.
 * unit: colour maps, PNG round trip with the scene text chunk, parameter validation.
 */
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libswscale/swscale.h>
#include <math.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include "check.h"
#include "render_internal.h"
#include "synth.h"
#include "vibro/render.h"
#include "vibro/scene.h"
#include "vibro/video.h"
#include "../../src/cli/sink.h"

static int update_mode = 0;

enum { GW = 640, GH = 360 };

/* Tolerance for renders on other Mesa / LLVM / FreeType versions (here renders are bit-identical,
 * so the exact hash decides). Shading arithmetic may round differently by a few levels (well
 * under CHANNEL_TOL), and rasterisation and glyph hinting may move anti-aliased edges by a
 * fraction of a pixel: MAX_FRAC allows that on about a tenth of the ~5% of pixels that lie on
 * grain edges. A wrong colour map, view, layout or overlay changes far more pixels. */
#define CHANNEL_TOL 16
#define MAX_FRAC 0.005

static void out_path(char *buf, size_t len, const char *name, const char *suffix) {
    mkdir(VIBRO_GOLDEN_OUT, 0777);
    snprintf(buf, len, "%s/%s%s.png", VIBRO_GOLDEN_OUT, name, suffix);
}

/* Compare img with the stored reference; returns 1 when it matches (exactly or within tolerance). */
static int golden_compare(const char *name, const vb_image *img) {
    char ref[512], path[512];
    snprintf(ref, sizeof ref, "%s/%s.png", VIBRO_GOLDEN_REF, name);
    vb_err err;
    if (update_mode) {
        if (vb_png_write(ref, img, NULL, 0, 9, &err)) {
            fprintf(stderr, "golden %s: cannot write reference: %s\n", name, err.msg);
            return 0;
        }
        fprintf(stderr, "golden %s: reference written to %s (hash %016llx)\n", name, ref,
                (unsigned long long)vb_image_hash(img));
        return 1;
    }
    vb_image *want = vb_png_read(ref, &err);
    if (!want) {
        fprintf(stderr, "golden %s: no reference (%s); create it with the golden_update target\n", name, err.msg);
        out_path(path, sizeof path, name, "_actual");
        vb_png_write(path, img, NULL, 0, 6, &err);
        return 0;
    }
    int ok = 0;
    if (want->width != img->width || want->height != img->height) {
        fprintf(stderr, "golden %s: FAIL: size %d x %d, reference %d x %d\n", name, img->width, img->height,
                want->width, want->height);
    } else if (vb_image_hash(want) == vb_image_hash(img)) {
        ok = 1;
    } else {
        size_t npx = (size_t)img->width * img->height, bad = 0;
        int maxd = 0, mx = 0, my = 0;
        vb_image *diff = vb_image_create(img->width, img->height);
        for (size_t i = 0; i < npx; i++) {
            int d = 0;
            for (int c = 0; c < 3; c++) {
                int e = abs((int)img->rgb[3 * i + c] - (int)want->rgb[3 * i + c]);
                if (e > d) d = e;
            }
            if (d > maxd) {
                maxd = d;
                mx = (int)(i % img->width);
                my = (int)(i / img->width);
            }
            if (d > CHANNEL_TOL) bad++;
            /* Diff image: the actual image dimmed, differing pixels in red (beyond tolerance) or
             * yellow (within). */
            unsigned char grey = (unsigned char)((img->rgb[3 * i] + img->rgb[3 * i + 1] + img->rgb[3 * i + 2]) / 9);
            unsigned char *p = diff->rgb + 3 * i;
            p[0] = d > CHANNEL_TOL ? 255 : d ? 200 : grey;
            p[1] = d > CHANNEL_TOL ? 0 : d ? 200 : grey;
            p[2] = d ? 0 : grey;
        }
        double frac = (double)bad / npx;
        ok = frac <= MAX_FRAC;
        fprintf(stderr,
                "golden %s: hash differs; %zu of %zu pixels (%.3f%%) differ by more than %d levels (allowed "
                "%.3f%%); largest difference %d at (%d, %d): %s\n",
                name, bad, npx, 100.0 * frac, CHANNEL_TOL, 100.0 * MAX_FRAC, maxd, mx, my,
                ok ? "within tolerance" : "FAIL");
        out_path(path, sizeof path, name, "_actual");
        vb_png_write(path, img, NULL, 0, 6, &err);
        fprintf(stderr, "golden %s: actual image %s\n", name, path);
        out_path(path, sizeof path, name, "_diff");
        vb_png_write(path, diff, NULL, 0, 6, &err);
        fprintf(stderr, "golden %s: diff image %s\n", name, path);
        vb_image_destroy(diff);
    }
    vb_image_destroy(want);
    return ok;
}

/* Render frames with parameters p and compare with the reference called name. */
static void golden_case(const char *name, vb_render_params p, vb_frame **frames, int n) {
    vb_err err;
    p.width = GW;
    p.height = GH;
    vb_renderer *r = vb_render_create(&p, &err);
    CHECK(r != NULL);
    if (!r) {
        fprintf(stderr, "%s\n", err.msg);
        return;
    }
    vb_image *img = vb_image_create(GW, GH);
    int rc = vb_render_panels(r, (const vb_frame *const *)frames, n, img, &err);
    CHECK(rc == VB_OK);
    if (rc) fprintf(stderr, "%s\n", err.msg);
    if (rc == VB_OK) CHECK(golden_compare(name, img));
    vb_image_destroy(img);
    vb_render_destroy(r);
}

static vb_frame *cg_frame(void) { return synth_frame(VB_FRAME_CG, 330, 0.45, 0.8, 17); }
static vb_frame *dem_frame(void) { return synth_frame(VB_FRAME_DEM, 330, 0.45, 0.8, 23); }

static void one(const char *name, vb_render_params p, vb_frame *f) {
    golden_case(name, p, &f, 1);
    vb_frame_destroy(f);
}

static void test_top_energy_log_cg(void) { one("top_energy_log_cg", vb_render_params_default(), cg_frame()); }

static void test_top_energy_linear_dem(void) {
    vb_render_params p = vb_render_params_default();
    p.scale = VB_SCALE_LINEAR;
    p.cmin = 0.0;
    p.cmax = 1.385;
    one("top_energy_linear_dem", p, dem_frame());
}

static void test_top_sync_cg(void) {
    vb_render_params p = vb_render_params_default();
    p.colour = VB_COLOUR_SYNC;
    one("top_sync_cg", p, cg_frame());
}

static void test_top_phase_dem(void) {
    vb_render_params p = vb_render_params_default();
    p.colour = VB_COLOUR_PHASE;
    one("top_phase_dem", p, dem_frame());
}

static void test_top_plain_no_overlay(void) {
    vb_render_params p = vb_render_params_default();
    p.colour = VB_COLOUR_PLAIN;
    p.overlay = 0;
    one("top_plain_no_overlay", p, cg_frame());
}

static void test_side_phase_dem(void) {
    vb_render_params p = vb_render_params_default();
    p.view = VB_VIEW_SIDE;
    p.colour = VB_COLOUR_PHASE;
    one("side_phase_dem", p, dem_frame());
}

/* The light theme (render.theme = "light"): side view by phase and top view by energy. */
static void test_side_phase_light(void) {
    vb_render_params p = vb_render_params_default();
    p.view = VB_VIEW_SIDE;
    p.colour = VB_COLOUR_PHASE;
    p.theme = VB_THEME_LIGHT;
    one("side_phase_light", p, dem_frame());
}

static void test_top_energy_light(void) {
    vb_render_params p = vb_render_params_default();
    p.theme = VB_THEME_LIGHT;
    one("top_energy_light", p, cg_frame());
}

static void test_side_energy_lab_window(void) {
    vb_render_params p = vb_render_params_default();
    p.view = VB_VIEW_SIDE;
    p.side_rows = 3;
    p.zmin = -0.64; /* plates' stroke for A = 0.39: the floor sits inside it */
    p.zmax = 2.39 + 0.25;
    p.slab_width = 3.25;
    one("side_energy_lab_window", p, dem_frame());
}

/* One grain straddling a corner of a tiny periodic box: its four periodic images fill the four
 * corners. At about 270 pixels per diameter the grain is wider than llvmpipe's largest point
 * sprite (255), so this also covers the quad path of the orthographic impostors. */
static void test_top_zoom_periodic(void) {
    vb_frame *f = vb_frame_create(1);
    f->kind = VB_FRAME_CG;
    f->lx = f->ly = 1.1;
    f->x[0] = 0.15;
    f->y[0] = 1.02;
    f->vx[0] = 0.3;
    f->vy[0] = -0.2;
    f->phi = M_PI / (4.0 * 1.1 * 1.1);
    f->T = 0.065;
    f->t = 2.5;
    vb_render_params p = vb_render_params_default();
    p.colour = VB_COLOUR_PLAIN;
    one("top_zoom_periodic", p, f);
}

static void test_oblique_energy_dem(void) {
    vb_render_params p = vb_render_params_default();
    p.view = VB_VIEW_OBLIQUE;
    one("oblique_energy_dem", p, dem_frame());
}

static void test_oblique_sync_cg(void) {
    vb_render_params p = vb_render_params_default();
    p.view = VB_VIEW_OBLIQUE;
    p.colour = VB_COLOUR_SYNC;
    p.elevation_deg = 52.5;
    p.azimuth_deg = -35.0;
    one("oblique_sync_cg", p, cg_frame());
}

static void test_two_panel_text(void) {
    vb_frame *f[2] = {cg_frame(), synth_frame(VB_FRAME_CG, 330, 0.45, 0.35, 31)};
    snprintf(f[0]->label, sizeof f[0]->label, "τₛ = 7.5");
    snprintf(f[1]->label, sizeof f[1]->label, "τₛ = ∞");
    f[1]->tau_s = INFINITY;
    f[1]->t = 98765.4;
    f[1]->T = 3.21e-7;
    vb_render_params p = vb_render_params_default();
    p.colour = VB_COLOUR_SYNC;
    golden_case("two_panel_text", p, f, 2);
    vb_frame_destroy(f[0]);
    vb_frame_destroy(f[1]);
}

/* Panels with the energy colouring share one automatic range: a panel alone gets its own range,
 * so the same grain set must look different when shown next to a hotter panel. */
static void test_shared_range(void) {
    vb_err err;
    vb_render_params p = vb_render_params_default();
    p.width = GW;
    p.height = GH;
    p.overlay = 0;
    vb_renderer *r = vb_render_create(&p, &err);
    CHECK(r != NULL);
    if (!r) return;
    vb_frame *cold = synth_frame(VB_FRAME_CG, 330, 0.45, 0.05, 3), *hot = synth_frame(VB_FRAME_CG, 330, 0.45, 5.0, 4);
    vb_image *a = vb_image_create(GW, GH), *b = vb_image_create(GW, GH);
    const vb_frame *pair[2] = {cold, cold}, *mixed[2] = {cold, hot};
    CHECK(vb_render_panels(r, pair, 2, a, &err) == VB_OK);
    CHECK(vb_render_panels(r, mixed, 2, b, &err) == VB_OK);
    /* Left halves: same grains, different colour range -> the cold panel must be darker in b. */
    double la = 0, lb = 0;
    for (int y = 0; y < GH; y++)
        for (int x = 0; x < GW / 2; x++)
            for (int c = 0; c < 3; c++) {
                la += a->rgb[3 * ((size_t)y * GW + x) + c];
                lb += b->rgb[3 * ((size_t)y * GW + x) + c];
            }
    CHECK(lb < 0.9 * la);
    vb_image_destroy(a);
    vb_image_destroy(b);
    vb_frame_destroy(cold);
    vb_frame_destroy(hot);
    vb_render_destroy(r);
}

/* Renderer input errors: each gives a status and a message naming the problem; no fallback. */
static void test_render_errors(void) {
    vb_err err;
    vb_render_params p = vb_render_params_default();
    p.width = GW;
    p.height = GH;
    p.colour = VB_COLOUR_SYNC;
    vb_renderer *r = vb_render_create(&p, &err);
    CHECK(r != NULL);
    if (!r) return;
    vb_frame *d = dem_frame();
    vb_image *img = vb_image_create(GW, GH);
    CHECK(vb_render_frame(r, d, img, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "colour = sync");
    vb_render_destroy(r);
    p.colour = VB_COLOUR_PHASE;
    p.view = VB_VIEW_SIDE;
    r = vb_render_create(&p, &err);
    vb_frame *c = cg_frame();
    c->has_phase = 1;
    CHECK(vb_render_frame(r, c, img, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "view = side");
    c->has_phase = 0;
    p.view = VB_VIEW_TOP;
    vb_render_destroy(r);
    r = vb_render_create(&p, &err);
    /* Phases not defined yet (the first drive periods of a run): drawn grey, said in the footer. */
    CHECK(vb_render_frame(r, c, img, &err) == VB_OK);
    vb_image *small = vb_image_create(GW / 2, GH);
    CHECK(vb_render_frame(r, d, small, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "does not match");
    d->lx = -2.385;
    CHECK(vb_render_frame(r, d, img, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "lx, ly");
    vb_image_destroy(small);
    vb_image_destroy(img);
    vb_frame_destroy(c);
    vb_frame_destroy(d);
    vb_render_destroy(r);
    /* A shader that does not compile is an error carrying the compiler's log. */
    p = vb_render_params_default();
    p.width = 64;
    p.height = 48;
    r = vb_render_create(&p, &err);
    CHECK(r != NULL);
    if (r) {
        CHECK(vb_render_check_fragment_shader(r, "out vec4 o; void main() { o = vec4(1.0); }\n", &err) == VB_OK);
        CHECK(vb_render_check_fragment_shader(r, "out vec4 o; void main() { o = undefined_thing; }\n", &err) ==
              VB_ERR_RUNTIME);
        CHECK_STR_CONTAINS(err.msg, "failed to compile");
        CHECK_STR_CONTAINS(err.msg, "undefined_thing");
        vb_render_destroy(r);
    }
    p = vb_render_params_default();
    p.font_file = "/nonexistent/font.ttf";
    CHECK(vb_render_create(&p, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "/nonexistent/font.ttf");
}

/* ---- MP4 ----------------------------------------------------------------------------------- */

/* Flat colour blocks along the bottom of each movie frame: interiors of flat 64 x 64 blocks are
 * coded almost exactly at crf 20, so their decoded colours test the RGB <-> YUV matrix (BT.709 in,
 * BT.709 tag out). Decoding pure red with a BT.601 matrix instead would move G by about 20 levels. */
static const unsigned char BLOCKS[6][3] = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {128, 128, 128}, {253, 231, 37}, {68, 1, 84}};
enum { BLOCK = 64, MP4_FRAMES = 15 };
#define BLOCK_TOL 4.0 /* levels, mean over a block interior */
/* dB over the whole frame. These frames are small saturated disks on a dark floor: 4:2:0 chroma
 * subsampling alone (RGB -> yuv420p -> RGB) gives 32.7 dB on them, x264 at crf 20 about 3 dB less
 * (29.9 dB measured); 27 dB leaves room for other x264 versions. Frame order is checked apart:
 * each decoded frame must be closer to its own source than to the neighbouring source frames. */
#define MIN_PSNR 27.0

static void paint_blocks(vb_image *img) {
    for (int k = 0; k < 6; k++) vb_image_fill(img, 16 + k * (BLOCK + 16), GH - BLOCK - 8, BLOCK, BLOCK, BLOCKS[k]);
}

static void make_movie_frames(vb_image **seq, int n) {
    vb_err err;
    vb_render_params p = vb_render_params_default();
    p.width = GW;
    p.height = GH;
    vb_renderer *r = vb_render_create(&p, &err);
    CHECK(r != NULL);
    vb_frame *f = cg_frame();
    for (int i = 0; i < n; i++) {
        seq[i] = vb_image_create(GW, GH);
        if (r) CHECK(vb_render_frame(r, f, seq[i], &err) == VB_OK);
        paint_blocks(seq[i]);
        for (size_t g = 0; g < f->n; g++) { /* grains move between frames */
            f->x[g] += 0.2 * f->vx[g];
            f->y[g] += 0.2 * f->vy[g];
        }
        f->t += 0.5;
    }
    vb_frame_destroy(f);
    vb_render_destroy(r);
}

/* Decode path into RGB frames; returns the number decoded (at most cap), checks stream metadata. */
static int decode_movie(const char *path, vb_image **out, int cap, double fps) {
    AVFormatContext *fmt = NULL;
    if (avformat_open_input(&fmt, path, NULL, NULL) < 0) {
        CHECK(!"avformat_open_input");
        return 0;
    }
    CHECK(avformat_find_stream_info(fmt, NULL) >= 0);
    int si = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, NULL, 0);
    CHECK(si >= 0);
    if (si < 0) {
        avformat_close_input(&fmt);
        return 0;
    }
    AVStream *st = fmt->streams[si];
    CHECK(st->codecpar->codec_id == AV_CODEC_ID_H264);
    CHECK(st->codecpar->width == GW && st->codecpar->height == GH);
    CHECK(st->codecpar->format == AV_PIX_FMT_YUV420P);
    CHECK(st->codecpar->color_primaries == AVCOL_PRI_BT709);
    CHECK(st->codecpar->color_trc == AVCOL_TRC_BT709);
    CHECK(st->codecpar->color_space == AVCOL_SPC_BT709);
    CHECK(st->nb_frames == cap);
    CHECK_NEAR(av_q2d(st->avg_frame_rate), fps, 1e-6);
    const AVCodec *dec = avcodec_find_decoder(st->codecpar->codec_id);
    AVCodecContext *dc = avcodec_alloc_context3(dec);
    avcodec_parameters_to_context(dc, st->codecpar);
    CHECK(avcodec_open2(dc, dec, NULL) == 0);
    AVPacket *pkt = av_packet_alloc();
    AVFrame *fr = av_frame_alloc();
    struct SwsContext *sws = NULL;
    int n = 0;
    int eof = 0;
    while (!eof) {
        int e = av_read_frame(fmt, pkt);
        if (e < 0) {
            eof = 1;
            avcodec_send_packet(dc, NULL);
        } else {
            if (pkt->stream_index == si) avcodec_send_packet(dc, pkt);
            av_packet_unref(pkt);
        }
        while (avcodec_receive_frame(dc, fr) == 0) {
            /* Timestamps: frame k at k / fps seconds. */
            double ts = fr->best_effort_timestamp * av_q2d(st->time_base);
            CHECK_NEAR(ts, n / fps, 0.5 / fps);
            if (!sws) {
                sws = sws_getContext(GW, GH, fr->format, GW, GH, AV_PIX_FMT_RGB24, SWS_BILINEAR | SWS_ACCURATE_RND,
                                     NULL, NULL, NULL);
                const int *coef = sws_getCoefficients(SWS_CS_ITU709);
                sws_setColorspaceDetails(sws, coef, 0, coef, 1, 0, 1 << 16, 1 << 16);
            }
            if (n < cap) {
                out[n] = vb_image_create(GW, GH);
                uint8_t *dst[1] = {out[n]->rgb};
                int ls[1] = {3 * GW};
                sws_scale(sws, (const uint8_t *const *)fr->data, fr->linesize, 0, GH, dst, ls);
            }
            n++;
        }
    }
    sws_freeContext(sws);
    av_frame_free(&fr);
    av_packet_free(&pkt);
    avcodec_free_context(&dc);
    avformat_close_input(&fmt);
    return n;
}

static double sq_err(const vb_image *a, const vb_image *b) {
    double se = 0.0;
    size_t np = (size_t)GW * GH * 3;
    for (size_t k = 0; k < np; k++) {
        double d = (double)a->rgb[k] - b->rgb[k];
        se += d * d;
    }
    return se / np;
}

static void check_decoded(vb_image **src, vb_image **dec, int n) {
    for (int i = 0; i < n; i++) {
        double mse = sq_err(src[i], dec[i]);
        double psnr = 10.0 * log10(255.0 * 255.0 / (mse + 1e-12));
        if (i > 0) CHECK(mse < sq_err(src[i - 1], dec[i]));
        if (i + 1 < n) CHECK(mse < sq_err(src[i + 1], dec[i]));
        CHECK(psnr >= MIN_PSNR);
        if (i == 0) fprintf(stderr, "mp4: frame 0 PSNR %.1f dB\n", psnr);
        for (int b = 0; b < 6; b++) {
            double m[3] = {0, 0, 0};
            int cnt = 0;
            for (int y = GH - BLOCK - 8 + 8; y < GH - 8 - 8; y++)
                for (int x = 16 + b * (BLOCK + 16) + 8; x < 16 + b * (BLOCK + 16) + BLOCK - 8; x++, cnt++)
                    for (int c = 0; c < 3; c++) m[c] += dec[i]->rgb[3 * ((size_t)y * GW + x) + c];
            for (int c = 0; c < 3; c++) CHECK_NEAR(m[c] / cnt, BLOCKS[b][c], BLOCK_TOL);
        }
    }
}

static void test_mp4_roundtrip(void) {
    vb_image *seq[MP4_FRAMES], *dec[MP4_FRAMES] = {0};
    make_movie_frames(seq, MP4_FRAMES);
    char path[512];
    snprintf(path, sizeof path, "%s/roundtrip.mp4", VIBRO_GOLDEN_OUT);
    mkdir(VIBRO_GOLDEN_OUT, 0777);
    unlink(path);
    vb_err err;
    vb_writer_params wp = vb_writer_params_default();
    wp.mp4_path = path;
    wp.mp4.fps = 24.0;
    wp.queue = 2; /* smaller than the sequence: the producer must block, never drop */
    vb_writer *w = vb_writer_open(&wp, GW, GH, &err);
    CHECK(w != NULL);
    if (!w) return;
    char part[600];
    snprintf(part, sizeof part, "%s.part", path);
    CHECK(access(part, F_OK) == 0); /* written under the temporary name ... */
    CHECK(access(path, F_OK) != 0);
    for (int i = 0; i < MP4_FRAMES; i++) CHECK(vb_writer_push(w, seq[i], &err) == VB_OK);
    CHECK(vb_writer_close(w, 0, &err) == VB_OK);
    CHECK(access(path, F_OK) == 0); /* ... and renamed when finished */
    CHECK(access(part, F_OK) != 0);
    int n = decode_movie(path, dec, MP4_FRAMES, 24.0);
    CHECK(n == MP4_FRAMES);
    if (n == MP4_FRAMES) check_decoded(seq, dec, n);
    for (int i = 0; i < MP4_FRAMES; i++) {
        vb_image_destroy(seq[i]);
        vb_image_destroy(dec[i]);
    }
}

/* A failing encoder is an error, and its partial file is removed. */
static void test_mp4_errors(void) {
    vb_err err;
    vb_mp4_params mp = vb_mp4_params_default();
    mp.path = "/nonexistent-dir/x.mp4";
    CHECK(vb_mp4_open(&mp, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "/nonexistent-dir/x.mp4");
    mp.path = VIBRO_GOLDEN_OUT "/bad.mp4";
    mp.width = 642 + 1;
    CHECK(vb_mp4_open(&mp, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "even");
    mp.width = 640;
    mp.preset = "warp";
    CHECK(vb_mp4_open(&mp, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "preset");
    mp.preset = "veryfast";
    mp.fps = 0.0;
    CHECK(vb_mp4_open(&mp, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "fps");
    /* A writer whose images do not match the movie size fails on push. */
    mkdir(VIBRO_GOLDEN_OUT, 0777);
    vb_writer_params wp = vb_writer_params_default();
    wp.mp4_path = VIBRO_GOLDEN_OUT "/abandon.mp4";
    vb_writer *w = vb_writer_open(&wp, 64, 48, &err);
    CHECK(w != NULL);
    vb_image *wrong = vb_image_create(32, 48);
    CHECK(vb_writer_push(w, wrong, &err) == VB_ERR_INPUT);
    CHECK(vb_writer_close(w, 1, &err) == VB_OK);
    CHECK(access(VIBRO_GOLDEN_OUT "/abandon.mp4", F_OK) != 0);
    CHECK(access(VIBRO_GOLDEN_OUT "/abandon.mp4.part", F_OK) != 0);
    vb_image_destroy(wrong);
}

/* The sink of the engine drivers: a scene asking for a PNG sequence and an MP4 gets both, with
 * the scene in the PNG text chunk; a scene asking for nothing gets no sink and no error. */
static void test_sink(void) {
    vb_err err;
    vb_scene sc;
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    CHECK(vb_sink_open(&sc, VIBRO_GOLDEN_OUT, 0, &err) == NULL);
    CHECK(err.code == VB_OK);
    char dir[512];
    snprintf(dir, sizeof dir, "%s/sink", VIBRO_GOLDEN_OUT);
    mkdir(VIBRO_GOLDEN_OUT, 0777);
    snprintf(sc.output.mp4, sizeof sc.output.mp4, "movie.mp4");
    snprintf(sc.output.png, sizeof sc.output.png, "frames/run");
    snprintf(sc.run.label, sizeof sc.run.label, "sinktest");
    sc.render.width = 320;
    sc.render.height = 180;
    sc.output.fps = 12.5;
    vb_sink *s = vb_sink_open(&sc, dir, 1, &err);
    CHECK(s != NULL);
    if (!s) {
        fprintf(stderr, "%s\n", err.msg);
        return;
    }
    vb_frame *f = cg_frame();
    for (int i = 0; i < 7; i++) {
        CHECK(vb_sink_push(s, f, &err) == VB_OK);
        f->t += 1.0;
    }
    CHECK(vb_sink_frames(s) == 7);
    CHECK(vb_sink_close(s, &err) == VB_OK);
    char path[700];
    snprintf(path, sizeof path, "%s/frames/run_000006.png", dir);
    CHECK(access(path, F_OK) == 0);
    char *text = vb_png_read_text(path, "vibro-scene", &err);
    CHECK(text != NULL);
    CHECK_STR_CONTAINS(text, "sinktest");
    free(text);
    snprintf(path, sizeof path, "%s/frames/run_000007.png", dir);
    CHECK(access(path, F_OK) != 0);
    /* Existing outputs without force are refused before any work. */
    CHECK(vb_sink_open(&sc, dir, 0, &err) == NULL);
    CHECK(err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "--force");

    /* Side-by-side panels: one movie frame per pair of frames; a wrong count is refused. */
    sc.output.png[0] = 0;
    snprintf(sc.output.mp4, sizeof sc.output.mp4, "panels.mp4");
    sc.npanels = 2;
    memset(sc.panels, 0, sizeof sc.panels);
    sc.panels[0].nset = sc.panels[1].nset = 1;
    snprintf(sc.panels[0].set[0], sizeof sc.panels[0].set[0], "cg.tau_s=7.5");
    snprintf(sc.panels[1].set[0], sizeof sc.panels[1].set[0], "cg.tau_s=inf");
    s = vb_sink_open(&sc, dir, 1, &err);
    CHECK(s != NULL);
    if (s) {
        vb_frame *g = synth_frame(VB_FRAME_CG, 330, 0.45, 0.3, 41);
        const vb_frame *pair[2] = {f, g};
        for (int i = 0; i < 4; i++) CHECK(vb_sink_push_panels(s, pair, 2, &err) == VB_OK);
        CHECK(vb_sink_push(s, f, &err) == VB_ERR_INPUT);
        CHECK_STR_CONTAINS(err.msg, "2 panels");
        CHECK(vb_sink_close(s, &err) == VB_OK);
        snprintf(path, sizeof path, "%s/panels.mp4", dir);
        CHECK(access(path, F_OK) == 0);
        vb_frame_destroy(g);
    }
    vb_frame_destroy(f);
}

/* ---- unit ---------------------------------------------------------------------------------- */

static void test_colour_maps(void) {
    unsigned char c[3];
    /* viridis passes through its published samples at t = 0, 1/9, ..., 1 (within rounding of
     * the OKLab round trip: 1 level). */
    static const unsigned char s0[3] = {0x44, 0x01, 0x54}, s5[3] = {0x1F, 0x9E, 0x89}, s9[3] = {0xFD, 0xE7, 0x25};
    vb_colour_viridis(0.0, c);
    for (int k = 0; k < 3; k++) CHECK_NEAR(c[k], s0[k], 1);
    vb_colour_viridis(5.0 / 9.0, c);
    for (int k = 0; k < 3; k++) CHECK_NEAR(c[k], s5[k], 1);
    vb_colour_viridis(1.0, c);
    for (int k = 0; k < 3; k++) CHECK_NEAR(c[k], s9[k], 1);
    /* Viridis lightness rises monotonically (luma of the sRGB codes, as a proxy). */
    double prev = -1.0;
    for (int i = 0; i <= 64; i++) {
        vb_colour_viridis(i / 64.0, c);
        double y = 0.2126 * vb_srgb_to_linear(c[0] / 255.0) + 0.7152 * vb_srgb_to_linear(c[1] / 255.0) +
                   0.0722 * vb_srgb_to_linear(c[2] / 255.0);
        CHECK(y > prev);
        prev = y;
    }
    /* The cyclic maps are periodic and stay in the sRGB gamut without clamping. */
    for (int th = 0; th < 2; th++) {
        unsigned char a[3], b[3];
        vb_colour_phase((vb_theme)th, 0.7385, a);
        vb_colour_phase((vb_theme)th, 0.7385 + 2.0 * M_PI, b);
        CHECK(!memcmp(a, b, 3));
        vb_colour_phase((vb_theme)th, -2.385, a);
        vb_colour_phase((vb_theme)th, -2.385 + 4.0 * M_PI, b);
        CHECK(!memcmp(a, b, 3));
        CHECK(vb_cyclic_gamut_excess((vb_theme)th) == 0.0);
    }
    /* sRGB transfer: the standard's breakpoints and a round trip. */
    CHECK_NEAR(vb_linear_to_srgb(0.0031308), 0.0031308 * 12.92, 1e-6);
    CHECK_NEAR(vb_srgb_to_linear(vb_linear_to_srgb(0.2385)), 0.2385, 1e-12);
    CHECK(vb_linear_to_srgb8(0.2159) == 128); /* sRGB code 128 is 0.21586 linear */
    CHECK(vb_linear_to_srgb8(0.2140) == 127);
}

/* ---- colour-vision deficiency and contrast ---------------------------------------------------
 * Written here from the published definitions, independently of colour.c. */
static double t_lin(unsigned char c) {
    double v = c / 255.0;
    return v <= 0.04045 ? v / 12.92 : pow((v + 0.055) / 1.055, 2.4);
}

/* OKLab of linear sRGB (Ottosson 2020). */
static void t_oklab(const double rgb[3], double lab[3]) {
    double l = cbrt(0.4122214708 * rgb[0] + 0.5363325363 * rgb[1] + 0.0514459929 * rgb[2]);
    double m = cbrt(0.2119034982 * rgb[0] + 0.6806995451 * rgb[1] + 0.1073969566 * rgb[2]);
    double s = cbrt(0.0883024619 * rgb[0] + 0.2817188376 * rgb[1] + 0.6299787005 * rgb[2]);
    lab[0] = 0.2104542553 * l + 0.7936177850 * m - 0.0040720468 * s;
    lab[1] = 1.9779984951 * l - 2.4285922050 * m + 0.4505937099 * s;
    lab[2] = 0.0259040371 * l + 0.7827717662 * m - 0.8086757660 * s;
}

/* Machado, Oliveira & Fernandes, IEEE TVCG 15, 1291 (2009): dichromacy (severity 1.0) as a
 * matrix on linear RGB; row 0 = normal vision. */
static const double cvd[3][3][3] = {
    {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}},
    {{0.367322, 0.860646, -0.227968}, {0.280085, 0.672501, 0.047413}, {-0.011820, 0.042940, 0.968881}}, /* deutan */
    {{0.152286, 1.052583, -0.204868}, {0.114503, 0.786281, 0.099216}, {-0.003882, -0.048116, 1.051998}}};/* protan */

static void t_seen(const unsigned char c[3], int kind, double lab[3]) {
    double lin[3] = {t_lin(c[0]), t_lin(c[1]), t_lin(c[2])}, out[3];
    for (int i = 0; i < 3; i++) {
        out[i] = cvd[kind][i][0] * lin[0] + cvd[kind][i][1] * lin[1] + cvd[kind][i][2] * lin[2];
        out[i] = out[i] < 0 ? 0 : out[i] > 1 ? 1 : out[i];
    }
    t_oklab(out, lab);
}

/* WCAG 2.1 relative luminance and contrast ratio. */
static double t_lum(const unsigned char c[3]) { return 0.2126 * t_lin(c[0]) + 0.7152 * t_lin(c[1]) + 0.0722 * t_lin(c[2]); }
static double t_contrast(const unsigned char a[3], const unsigned char b[3]) {
    double x = t_lum(a), y = t_lum(b);
    return x > y ? (x + 0.05) / (y + 0.05) : (y + 0.05) / (x + 0.05);
}

/* Grains at phases phi and phi + pi must look different to protanopes and deuteranopes too.
 * Threshold: an OKLab distance of 0.15, about seven just-noticeable differences (OKLab's JND is
 * about 0.02), since grains are small, shaded spheres; the earlier constant-lightness hue circle
 * came down to 0.006 under deuteranopia (at 355 deg), which this test rejects. */
#define OPPOSITE_PHASE_MIN_OKLAB 0.15

static void test_colour_blind_phase(void) {
    static const char *kinds[3] = {"normal", "deuteranopia", "protanopia"};
    for (int th = 0; th < 2; th++) {
        for (int kind = 0; kind < 3; kind++) {
            double dmin = 1e9, at = 0;
            for (int i = 0; i < 720; i++) {
                double ph = 2.0 * M_PI * i / 720.0, la[3], lb[3];
                unsigned char a[3], b[3];
                vb_colour_phase((vb_theme)th, ph, a);
                vb_colour_phase((vb_theme)th, ph + M_PI, b);
                t_seen(a, kind, la);
                t_seen(b, kind, lb);
                double d = sqrt((la[0] - lb[0]) * (la[0] - lb[0]) + (la[1] - lb[1]) * (la[1] - lb[1]) +
                                (la[2] - lb[2]) * (la[2] - lb[2]));
                if (d < dmin) {
                    dmin = d;
                    at = 360.0 * i / 720.0;
                }
            }
            printf("theme %s, %s: smallest OKLab distance between opposite phases %.3f (at %.1f deg)\n",
                   th ? "light" : "dark", kinds[kind], dmin, at);
            CHECK(dmin >= OPPOSITE_PHASE_MIN_OKLAB);
        }
    }
}

/* Every colour a grain can take, and the colour bar, keeps 3:1 against the theme's floor (WCAG
 * 2.1 SC 1.4.11, non-text contrast); overlay text keeps 4.5:1 against the background (SC 1.4.3). */
static void test_contrast(void) {
    for (int th = 0; th < 2; th++) {
        const vb_theme_colours *tc = vb_theme_get((vb_theme)th);
        double emin = 1e9, pmin = 1e9, ebg = 1e9, pbg = 1e9, pworst = 0;
        unsigned char c[3];
        for (int i = 0; i <= 1023; i++) {
            vb_colour_energy((vb_theme)th, i / 1023.0, c);
            emin = fmin(emin, t_contrast(c, tc->floor));
            ebg = fmin(ebg, t_contrast(c, tc->bg));
            vb_colour_phase((vb_theme)th, 2.0 * M_PI * i / 1024.0, c);
            pmin = fmin(pmin, t_contrast(c, tc->floor));
            double cb = t_contrast(c, tc->bg);
            if (cb < pbg) pworst = 360.0 * i / 1024.0;
            pbg = fmin(pbg, cb);
        }
        /* the colour bars are drawn on the background around the panels: there too */
        printf("theme %s: against the background: phase map %.2f:1 (worst at %.0f deg), energy map %.2f:1\n",
               th ? "light" : "dark", pbg, pworst, ebg);
        CHECK(pbg >= 3.0);
        CHECK(ebg >= 3.0);
        double t0, t1, vmin = 1e9;
        vb_colour_energy_range((vb_theme)th, &t0, &t1);
        for (int i = 0; i <= 1023; i++) {
            vb_colour_viridis(i / 1023.0, c);
            vmin = fmin(vmin, t_contrast(c, tc->floor));
        }
        printf("theme %s: energy map = viridis [%.3f, %.3f], smallest contrast %.2f:1 (whole viridis: %.2f:1); "
               "phase map %.2f:1; plain %.2f, no phase %.2f, kicked %.2f, synced %.2f; text %.2f:1\n",
               th ? "light" : "dark", t0, t1, emin, vmin, pmin,
               t_contrast(tc->plain, tc->floor), t_contrast(tc->no_phase, tc->floor), t_contrast(tc->kicked, tc->floor),
               t_contrast(tc->synced, tc->floor), t_contrast(tc->text, tc->bg));
        CHECK(emin >= 3.0);
        CHECK(pmin >= 3.0);
        CHECK(t_contrast(tc->plain, tc->floor) >= 3.0);
        CHECK(t_contrast(tc->no_phase, tc->floor) >= 3.0);
        CHECK(t_contrast(tc->kicked, tc->floor) >= 3.0);
        CHECK(t_contrast(tc->synced, tc->floor) >= 3.0);
        CHECK(t_contrast(tc->text, tc->bg) >= 4.5);
        CHECK(t_contrast(tc->text, tc->floor) >= 4.5);
        /* the map keeps most of viridis and its monotonic lightness */
        CHECK(t1 - t0 >= 0.5);
        double prev = -1;
        for (int i = 0; i <= 64; i++) {
            vb_colour_energy((vb_theme)th, i / 64.0, c);
            CHECK(t_lum(c) > prev);
            prev = t_lum(c);
        }
    }
}

static void test_png_roundtrip(void) {
    vb_err err;
    vb_image *img = vb_image_create(46, 30);
    for (size_t i = 0; i < (size_t)46 * 30 * 3; i++) img->rgb[i] = (unsigned char)(i * 7 + i / 13);
    char path[512];
    mkdir(VIBRO_GOLDEN_OUT, 0777);
    snprintf(path, sizeof path, "%s/roundtrip.png", VIBRO_GOLDEN_OUT);
    const char *scene = "run = { label = \"φ = 0.385\"; };";
    vb_png_text t = {"vibro-scene", scene};
    CHECK(vb_png_write(path, img, &t, 1, 1, &err) == VB_OK);
    vb_image *back = vb_png_read(path, &err);
    CHECK(back != NULL);
    if (back) CHECK(vb_image_hash(back) == vb_image_hash(img));
    char *s = vb_png_read_text(path, "vibro-scene", &err);
    CHECK(s && !strcmp(s, scene));
    free(s);
    CHECK(vb_png_write("/nonexistent-dir/a.png", img, NULL, 0, 1, &err) == VB_ERR_RUNTIME);
    CHECK_STR_CONTAINS(err.msg, "/nonexistent-dir/a.png");
    vb_image_destroy(back);
    vb_image_destroy(img);
}

static void test_params_errors(void) {
    vb_err err;
    vb_render_params p = vb_render_params_default();
    CHECK(vb_render_params_check(&p, &err) == VB_OK);
    p.width = 1281;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "render.width = 1281");
    p = vb_render_params_default();
    p.height = 8;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "render.height = 8");
    p = vb_render_params_default();
    p.cmin = 0.0;
    p.cmax = 2.385;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "log scale");
    p = vb_render_params_default();
    p.slab_width = -1.0;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "slab_width");
    p = vb_render_params_default();
    p.elevation_deg = 2.0;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "elevation");
    p = vb_render_params_default();
    p.view = (vb_view)7;
    CHECK(vb_render_params_check(&p, &err) == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "render.view");
    vb_writer_params wp = vb_writer_params_default();
    wp.queue = 0;
    CHECK(vb_writer_open(&wp, 64, 48, &err) == NULL);
    CHECK_STR_CONTAINS(err.msg, "queue = 0");
}

/* ---- main ------------------------------------------------------------------------------------ */

/* The sink is compiled into this test from src/cli; its path helper lives in the CLI's util.c. */
void vb_join_path(char *buf, size_t len, const char *dir, const char *name) {
    if (name[0] == '/' || !dir || !dir[0] || !strcmp(dir, "."))
        snprintf(buf, len, "%s", name);
    else
        snprintf(buf, len, "%s/%s", dir, name);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"top_energy_log_cg", test_top_energy_log_cg},
        {"top_energy_linear_dem", test_top_energy_linear_dem},
        {"top_sync_cg", test_top_sync_cg},
        {"top_phase_dem", test_top_phase_dem},
        {"top_plain_no_overlay", test_top_plain_no_overlay},
        {"side_phase_dem", test_side_phase_dem},
        {"side_phase_light", test_side_phase_light},
        {"top_energy_light", test_top_energy_light},
        {"side_energy_lab_window", test_side_energy_lab_window},
        {"top_zoom_periodic", test_top_zoom_periodic},
        {"oblique_energy_dem", test_oblique_energy_dem},
        {"oblique_sync_cg", test_oblique_sync_cg},
        {"two_panel_text", test_two_panel_text},
        {"shared_range", test_shared_range},
        {"render_errors", test_render_errors},
        {"mp4_roundtrip", test_mp4_roundtrip},
        {"mp4_errors", test_mp4_errors},
        {"sink", test_sink},
        {"colour_maps", test_colour_maps},
        {"colour_blind_phase", test_colour_blind_phase},
        {"contrast", test_contrast},
        {"png_roundtrip", test_png_roundtrip},
        {"params_errors", test_params_errors},
    };
    if (argc > 1 && !strcmp(argv[1], "--update")) {
        update_mode = 1;
        argv[1] = argv[0];
        argc--;
        argv++;
        /* only the image cases write references */
        static const char *golden[] = {"test_golden", "top_energy_log_cg", "top_energy_linear_dem", "top_sync_cg",
                                       "top_phase_dem", "top_plain_no_overlay", "side_phase_dem",
                                       "side_energy_lab_window", "top_zoom_periodic", "oblique_energy_dem", "oblique_sync_cg",
                                       "two_panel_text", "side_phase_light", "top_energy_light"};
        if (argc < 2) {
            argc = (int)(sizeof golden / sizeof *golden);
            argv = (char **)golden;
        }
    }
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof *cases));
}
