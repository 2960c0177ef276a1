/* The frame sink of the engine drivers: renders the frames a run produces and writes them as the
 * scene's PNG sequence and/or MP4 movie, in a pipeline (render thread, encoder thread, bounded
 * queues) so that the engine runs on while frames are drawn and encoded. Only src/cli includes
 * this; it wires the scene (vibro/scene.h) to the renderer and writers (vibro/render.h, video.h). */
#ifndef VIBRO_SINK_H
#define VIBRO_SINK_H

#include "vibro/common.h"
#include "vibro/frame.h"
#include "vibro/scene.h"

typedef struct vb_sink vb_sink;

/* Open the sink of a scene: output.png / output.mp4 relative to out_dir, drawn with render.* and
 * encoded with output.fps / crf / preset. Returns NULL with err->code == VB_OK when the scene asks
 * for no images. Existing outputs are an error unless force. A scene with panels (sc->npanels > 0)
 * takes sc->npanels frames per push (vb_sink_push_panels), drawn side by side. */
vb_sink *vb_sink_open(const vb_scene *sc, const char *out_dir, int force, vb_err *err);
/* Queue a copy of frame f (blocks while the queue is full; never drops a frame). Returns the
 * pipeline's error once rendering or encoding has failed. */
int vb_sink_push(vb_sink *s, const vb_frame *f, vb_err *err);
/* Same, for n frames drawn side by side in one image (n = the panel count the sink was opened with). */
int vb_sink_push_panels(vb_sink *s, const vb_frame *const *frames, int n, vb_err *err);
/* Render and write everything queued, finish the files (the MP4 is playable with the frames
 * produced, also after an error or Ctrl-C in the engine), rename them into place, free s.
 * Safe with s == NULL. Returns the first error of the pipeline. */
int vb_sink_close(vb_sink *s, vb_err *err);
/* Frames pushed so far. */
long vb_sink_frames(const vb_sink *s);

#endif
