/* H.264 MP4 movies with libavcodec / libavformat (libx264). yuv420p with BT.709 primaries,
 * transfer and matrix in limited range, tagged in the stream so players convert back correctly;
 * the RGB -> YUV conversion uses the same BT.709 matrix (libswscale defaults to BT.601). Frame i
 * has pts i in the codec time base 1/fps; packets are rescaled to the stream's time base. The moov
 * atom is moved to the front (+faststart) so the file starts playing before it is fully loaded. */
#include <errno.h>
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vibro/video.h"

struct vb_mp4 {
    char path[1024], part[1040];
    int replace;
    AVFormatContext *fmt;
    AVCodecContext *enc;
    AVStream *st;
    AVFrame *yuv;
    AVPacket *pkt;
    struct SwsContext *sws;
    int width, height;
    long frames;
    int header_written;
};

/* Libraries never print: libav* messages go to vb_log, warnings and errors only (libx264's
 * informational banner is dropped). */
static void av_to_vb_log(void *avcl, int level, const char *fmt, va_list vl) {
    if (level > AV_LOG_WARNING) return;
    char line[1024];
    int prefix = 1;
    av_log_format_line(avcl, level, fmt, vl, line, sizeof line, &prefix);
    size_t n = strlen(line);
    while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = 0;
    vb_log(level <= AV_LOG_ERROR ? VB_LOG_ERROR : VB_LOG_WARN, "libav: %s", line);
}

static void install_av_log(void) { av_log_set_callback(av_to_vb_log); }

vb_mp4_params vb_mp4_params_default(void) {
    vb_mp4_params p;
    memset(&p, 0, sizeof p);
    p.width = 1280;
    p.height = 720;
    p.fps = 30.0;
    p.crf = 20;
    p.preset = "veryfast";
    p.threads = 0;
    p.replace = 1;
    return p;
}

static int av_fail(vb_err *err, const char *what, const char *path, int e) {
    char buf[AV_ERROR_MAX_STRING_SIZE] = "";
    av_strerror(e, buf, sizeof buf);
    return vb_err_set(err, VB_ERR_RUNTIME, "mp4 %s: %s failed: %s", path, what, buf);
}

static void free_all(vb_mp4 *m) {
    if (m->sws) sws_freeContext(m->sws);
    av_frame_free(&m->yuv);
    av_packet_free(&m->pkt);
    avcodec_free_context(&m->enc);
    if (m->fmt) {
        if (m->fmt->pb) avio_closep(&m->fmt->pb);
        avformat_free_context(m->fmt);
    }
    free(m);
}

static const char *const PRESETS[] = {"ultrafast", "superfast", "veryfast", "faster", "fast",
                                      "medium", "slow", "slower", "veryslow", "placebo"};

vb_mp4 *vb_mp4_open(const vb_mp4_params *p, vb_err *err) {
    static pthread_once_t log_once = PTHREAD_ONCE_INIT;
    pthread_once(&log_once, install_av_log);
    vb_err_clear(err);
    if (!p->path || !p->path[0]) {
        vb_err_set(err, VB_ERR_INPUT, "mp4 path is empty");
        return NULL;
    }
    if (p->width < 16 || p->height < 16 || p->width % 2 || p->height % 2 || p->width > 8192 || p->height > 8192) {
        vb_err_set(err, VB_ERR_INPUT, "mp4 %s: size %d x %d: width and height must be even and in [16, 8192] (pixels)",
                   p->path, p->width, p->height);
        return NULL;
    }
    if (!(p->fps > 0.0 && p->fps <= 240.0)) {
        vb_err_set(err, VB_ERR_INPUT, "mp4 %s: fps = %g: must be in (0, 240] (frames/s)", p->path, p->fps);
        return NULL;
    }
    if (p->crf < 0 || p->crf > 51) {
        vb_err_set(err, VB_ERR_INPUT, "mp4 %s: crf = %d: must be in [0, 51]", p->path, p->crf);
        return NULL;
    }
    const char *preset = p->preset ? p->preset : "veryfast";
    int known = 0;
    for (size_t i = 0; i < sizeof PRESETS / sizeof *PRESETS; i++) known |= !strcmp(preset, PRESETS[i]);
    if (!known) {
        vb_err_set(err, VB_ERR_INPUT, "mp4 %s: preset = \"%s\": must be an x264 preset (ultrafast ... veryslow)",
                   p->path, preset);
        return NULL;
    }
    vb_mp4 *m = calloc(1, sizeof *m);
    if (!m) {
        vb_err_set(err, VB_ERR_RUNTIME, "mp4 %s: out of memory", p->path);
        return NULL;
    }
    snprintf(m->path, sizeof m->path, "%s", p->path);
    snprintf(m->part, sizeof m->part, "%s.part", p->path);
    m->replace = p->replace;
    m->width = p->width;
    m->height = p->height;
    int e;
    const AVCodec *codec = avcodec_find_encoder_by_name("libx264");
    if (!codec) {
        vb_err_set(err, VB_ERR_RUNTIME, "mp4 %s: libavcodec has no libx264 encoder (Debian: libavcodec59 with x264)", p->path);
        goto fail;
    }
    const AVOutputFormat *ofmt = av_guess_format("mp4", NULL, NULL);
    if ((e = avformat_alloc_output_context2(&m->fmt, ofmt, NULL, m->part)) < 0) {
        av_fail(err, "creating the MP4 muxer", p->path, e);
        goto fail;
    }
    m->enc = avcodec_alloc_context3(codec);
    m->st = avformat_new_stream(m->fmt, NULL);
    m->pkt = av_packet_alloc();
    m->yuv = av_frame_alloc();
    if (!m->enc || !m->st || !m->pkt || !m->yuv) {
        vb_err_set(err, VB_ERR_RUNTIME, "mp4 %s: out of memory", p->path);
        goto fail;
    }
    AVRational rate = av_d2q(p->fps, 1000000);
    m->enc->width = p->width;
    m->enc->height = p->height;
    m->enc->pix_fmt = AV_PIX_FMT_YUV420P;
    m->enc->time_base = av_inv_q(rate);
    m->enc->framerate = rate;
    m->enc->gop_size = (int)(p->fps * 2.0 + 0.5); /* a keyframe every 2 s keeps seeking quick */
    m->enc->color_primaries = AVCOL_PRI_BT709;
    m->enc->color_trc = AVCOL_TRC_BT709;
    m->enc->colorspace = AVCOL_SPC_BT709;
    m->enc->color_range = AVCOL_RANGE_MPEG;
    m->enc->thread_count = p->threads;
    if (m->fmt->oformat->flags & AVFMT_GLOBALHEADER) m->enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    av_opt_set(m->enc->priv_data, "preset", preset, 0);
    av_opt_set_int(m->enc->priv_data, "crf", p->crf, 0);
    if ((e = avcodec_open2(m->enc, codec, NULL)) < 0) {
        av_fail(err, "opening libx264", p->path, e);
        goto fail;
    }
    if ((e = avcodec_parameters_from_context(m->st->codecpar, m->enc)) < 0) {
        av_fail(err, "setting stream parameters", p->path, e);
        goto fail;
    }
    m->st->time_base = m->enc->time_base;
    m->st->avg_frame_rate = rate;
    m->yuv->format = AV_PIX_FMT_YUV420P;
    m->yuv->width = p->width;
    m->yuv->height = p->height;
    m->yuv->color_primaries = AVCOL_PRI_BT709;
    m->yuv->color_trc = AVCOL_TRC_BT709;
    m->yuv->colorspace = AVCOL_SPC_BT709;
    m->yuv->color_range = AVCOL_RANGE_MPEG;
    if ((e = av_frame_get_buffer(m->yuv, 0)) < 0) {
        av_fail(err, "allocating a frame", p->path, e);
        goto fail;
    }
    m->sws = sws_getContext(p->width, p->height, AV_PIX_FMT_RGB24, p->width, p->height, AV_PIX_FMT_YUV420P,
                            SWS_BILINEAR | SWS_ACCURATE_RND, NULL, NULL, NULL);
    if (!m->sws) {
        vb_err_set(err, VB_ERR_RUNTIME, "mp4 %s: libswscale cannot convert RGB24 to yuv420p", p->path);
        goto fail;
    }
    /* BT.709 matrix; source full range (0-255 RGB), destination limited range (16-235). */
    const int *coef = sws_getCoefficients(SWS_CS_ITU709);
    sws_setColorspaceDetails(m->sws, coef, 1, coef, 0, 0, 1 << 16, 1 << 16);
    if ((e = avio_open(&m->fmt->pb, m->part, AVIO_FLAG_WRITE)) < 0) {
        av_fail(err, "creating the file", m->part, e);
        goto fail;
    }
    AVDictionary *opts = NULL;
    av_dict_set(&opts, "movflags", "+faststart", 0);
    e = avformat_write_header(m->fmt, &opts);
    av_dict_free(&opts);
    if (e < 0) {
        av_fail(err, "writing the header", p->path, e);
        goto fail;
    }
    m->header_written = 1;
    return m;
fail:
    if (m->fmt && m->fmt->pb) {
        avio_closep(&m->fmt->pb);
        unlink(m->part);
    }
    free_all(m);
    return NULL;
}

/* Send a frame (NULL = flush) and write every packet the encoder returns. */
static int drain(vb_mp4 *m, AVFrame *fr, vb_err *err) {
    int e = avcodec_send_frame(m->enc, fr);
    if (e < 0) return av_fail(err, fr ? "encoding a frame" : "flushing the encoder", m->path, e);
    for (;;) {
        e = avcodec_receive_packet(m->enc, m->pkt);
        if (e == AVERROR(EAGAIN) || e == AVERROR_EOF) return VB_OK;
        if (e < 0) return av_fail(err, "receiving a packet", m->path, e);
        av_packet_rescale_ts(m->pkt, m->enc->time_base, m->st->time_base);
        m->pkt->stream_index = m->st->index;
        e = av_interleaved_write_frame(m->fmt, m->pkt);
        if (e < 0) return av_fail(err, "writing a packet", m->path, e);
    }
}

int vb_mp4_write(vb_mp4 *m, const vb_image *img, vb_err *err) {
    if (img->width != m->width || img->height != m->height)
        return vb_err_set(err, VB_ERR_INPUT, "mp4 %s: image %d x %d differs from the movie's %d x %d", m->path,
                          img->width, img->height, m->width, m->height);
    int e = av_frame_make_writable(m->yuv);
    if (e < 0) return av_fail(err, "making the frame writable", m->path, e);
    const uint8_t *src[1] = {img->rgb};
    const int stride[1] = {3 * img->width};
    sws_scale(m->sws, src, stride, 0, img->height, m->yuv->data, m->yuv->linesize);
    m->yuv->pts = m->frames;
    if (drain(m, m->yuv, err)) return err->code;
    m->frames++;
    return VB_OK;
}

long vb_mp4_frames(const vb_mp4 *m) { return m->frames; }

int vb_mp4_close(vb_mp4 *m, int abandon, vb_err *err) {
    if (!m) return VB_OK;
    int rc = VB_OK;
    vb_err local;
    vb_err *e = err ? err : &local;
    if (abandon == VB_MP4_KEEP) {
        /* after a failed frame: finish what can be finished (the trailer makes the frames
         * written playable), keep the partial file under its temporary name, say so */
        vb_err ignored;
        if (drain(m, NULL, &ignored) == VB_OK) av_write_trailer(m->fmt);
        if (m->fmt->pb) avio_closep(&m->fmt->pb);
        vb_err_set(e, VB_ERR_RUNTIME, "the partial movie %s is kept (%ld frames encoded; not renamed to %s)",
                   m->part, m->frames, m->path);
        free_all(m);
        return VB_OK;
    }
    if (!abandon) {
        rc = drain(m, NULL, e);
        if (rc == VB_OK) {
            int a = av_write_trailer(m->fmt);
            if (a < 0) rc = av_fail(e, "writing the trailer", m->path, a);
        }
    }
    if (m->fmt->pb) {
        int a = avio_closep(&m->fmt->pb);
        if (a < 0 && rc == VB_OK && !abandon) rc = av_fail(e, "closing the file", m->path, a);
    }
    if (abandon) {
        unlink(m->part);
    } else if (rc != VB_OK) {
        /* the frames encoded are in the partial file: it stays, and the message says where */
        size_t n = strlen(e->msg);
        snprintf(e->msg + n, sizeof e->msg - n, "; the partial movie %s is kept", m->part);
    } else if (vb_commit_file(m->part, m->path, m->replace) != 0) {
        rc = vb_err_commit(e, "mp4", m->path, m->part, errno);
    }
    free_all(m);
    return rc;
}
