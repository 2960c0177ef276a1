/// vibro image and movie output: PNG files (libpng), H.264 MP4 movies (libavcodec / libavformat,
/// libx264), and an asynchronous writer that encodes in its own thread behind a bounded queue.
/// Part of vb_render; uses no GL. Files are written under a temporary name and renamed into place
/// when complete, so a failed or interrupted run never leaves a truncated file under the final name.
#ifndef VIBRO_VIDEO_H
#define VIBRO_VIDEO_H

#include "vibro/common.h"
#include "vibro/render.h"

#ifdef __cplusplus
extern "C" {
#endif

/// One text chunk of a PNG file (tEXt for Latin-1-safe ASCII, iTXt (UTF-8) otherwise).
typedef struct vb_png_text {
    const char *key;  ///< 1-79 Latin-1 characters, e.g. "vibro-scene"
    const char *text; ///< UTF-8 text
} vb_png_text;

/// Write img to path atomically (path.tmp-PID, then rename). level: zlib level 0-9 (default choice 1:
/// fast; sub filter only, which is cheap and compresses flat backgrounds well).
int vb_png_write(const char *path, const vb_image *img, const vb_png_text *text, int ntext, int level, vb_err *err);
/// Same; with replace == 0 an existing path is never replaced (see vb_commit_file): the error
/// names the temporary file, which is kept.
int vb_png_write_commit(const char *path, const vb_image *img, const vb_png_text *text, int ntext, int level, int replace,
                        vb_err *err);
/// Read an 8-bit RGB or RGBA PNG (alpha dropped) into a new image.
vb_image *vb_png_read(const char *path, vb_err *err);
/// Read the text chunk named key of a PNG into a malloc'd string (NULL if absent or on error).
char *vb_png_read_text(const char *path, const char *key, vb_err *err);

/// H.264 movie parameters; start from vb_mp4_params_default().
typedef struct vb_mp4_params {
    const char *path;    ///< final .mp4 path (written as path.part, renamed by vb_mp4_close)
    int width, height;   ///< pixels, even; default 1280 x 720
    double fps;          ///< frames per second, in (0, 240]; default 30
    int crf;             ///< x264 constant rate factor, 0-51, lower is better; default 20
    const char *preset;  ///< x264 preset, ultrafast ... veryslow; default "veryfast"
    int threads;         ///< encoder threads; 0 = libx264's choice (default)
    int replace;         ///< 1 (default): the final rename may replace an existing path; 0: never
                         ///< (the close fails, keeping path.part, and says so)
} vb_mp4_params;

vb_mp4_params vb_mp4_params_default(void);

typedef struct vb_mp4 vb_mp4;

/// Open the encoder and the output file (yuv420p, BT.709 tags, limited range, +faststart).
vb_mp4 *vb_mp4_open(const vb_mp4_params *p, vb_err *err);
/// Encode one frame (RGB8, the movie's size); frame i gets pts i in a time base of 1/fps.
int vb_mp4_write(vb_mp4 *m, const vb_image *img, vb_err *err);
/// Flush the encoder, write the trailer, rename into place, free m. With abandon = 1 the partial
/// file is removed instead (nothing of a run: a movie that never started). With abandon =
/// VB_MP4_KEEP (after a failed frame) the encoder is flushed and the trailer written where that
/// still works, path.part is kept under that name (not renamed: the movie is incomplete) and err
/// gets a sentence naming it. When the trailer, the close or the rename fails, path.part is kept
/// and the error names it. Returns the first error met.
int vb_mp4_close(vb_mp4 *m, int abandon, vb_err *err);
/// vb_mp4_close's abandon value that keeps the partial file.
#define VB_MP4_KEEP 2
/// Frames encoded so far.
long vb_mp4_frames(const vb_mp4 *m);

/// Asynchronous writer of a PNG sequence and/or an MP4 movie.
typedef struct vb_writer_params {
    const char *png_prefix;  ///< "dir/run" -> dir/run_000000.png, ...; NULL or "" = no PNGs (default)
    const char *png_text;    ///< text stored in every PNG under key "vibro-scene"; NULL = none
    int png_level;           ///< zlib level of the PNGs, 0-9; default 1
    const char *mp4_path;    ///< movie path; NULL or "" = no movie (default)
    vb_mp4_params mp4;       ///< movie settings (path, width, height taken from here and the images)
    int queue;               ///< images waiting in the queue at most, >= 1; default 4
    int png_replace;         ///< 1 (default): a PNG may replace an existing file; 0: never
} vb_writer_params;

vb_writer_params vb_writer_params_default(void);

typedef struct vb_writer vb_writer;

/// Start the writer thread (the MP4 is opened here, so encoder errors show at once).
vb_writer *vb_writer_open(const vb_writer_params *p, int width, int height, vb_err *err);
/// Queue a copy of img; blocks while the queue is full (a frame is never dropped). Returns the
/// writer thread's error if it has failed.
int vb_writer_push(vb_writer *w, const vb_image *img, vb_err *err);
/// Write everything queued, finish the files, join the thread, free w. abandon != 0: remove the
/// partial movie instead of finishing it. After a failed write the partial movie is kept as
/// path.part and the error (the failed write's) names it. Returns the first error met.
int vb_writer_close(vb_writer *w, int abandon, vb_err *err);
/// Images written so far (by the writer thread).
long vb_writer_written(const vb_writer *w);

#ifdef __cplusplus
}
#endif
#endif
