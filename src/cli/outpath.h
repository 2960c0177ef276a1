/* Output paths of a run: where a scene's results and checkpoint files go, and the output
 * directory's creation. Shared by `vibro run` (cmd_run.c, which also checks that they may be
 * written) and the engine loop (drive.c), so that the loop does not depend on the
 * command. Only src/cli includes this. */
#ifndef VIBRO_OUTPATH_H
#define VIBRO_OUTPATH_H

#include <stddef.h>
#include "cli.h"

/* Path of the scene's HDF5 file into buf; returns 0 when the scene writes none. */
int vb_scene_h5_path(const vb_scene *sc, const char *out_dir, char *buf, size_t len);
/* Path of the periodic checkpoint file of run.checkpoint_every, <results file>.checkpoint.h5;
 * returns 0 when the scene writes no HDF5 file. */
int vb_scene_checkpoint_path(const vb_scene *sc, const char *out_dir, char *buf, size_t len);
/* mkdir -p: create dir and its missing parents; 0 or -1 (errno set). */
int vb_mkdir_p(const char *dir);

#endif
