/* Output paths of a run: where a scene's results and checkpoint files go, and the output
 * directory's creation. Shared by `vibro run` (cmd_run.c, which also checks that they may be
 * written) and the engine loop (drive.c), so that the loop does not depend on the
 * command. Only src/cli includes this. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "outpath.h"

int vb_mkdir_p(const char *dir) {
    char buf[1024];
    snprintf(buf, sizeof buf, "%s", dir);
    for (char *p = buf + 1; *p; p++) {
        if (*p == '/') {
            *p = '\0';
            if (mkdir(buf, 0777) != 0 && errno != EEXIST) return -1;
            *p = '/';
        }
    }
    if (mkdir(buf, 0777) != 0 && errno != EEXIST) return -1;
    return 0;
}

int vb_scene_h5_path(const vb_scene *sc, const char *out_dir, char *buf, size_t len) {
    if (!strcmp(sc->output.hdf5, "none")) return 0;
    char name[600];
    if (sc->output.hdf5[0])
        snprintf(name, sizeof name, "%s", sc->output.hdf5);
    else
        snprintf(name, sizeof name, "%s.h5", sc->run.label[0] ? sc->run.label : "vibro");
    vb_join_path(buf, len, out_dir, name);
    return 1;
}

int vb_scene_checkpoint_path(const vb_scene *sc, const char *out_dir, char *buf, size_t len) {
    char h5[1200];
    if (!vb_scene_h5_path(sc, out_dir, h5, sizeof h5)) return 0;
    snprintf(buf, len, "%s.checkpoint.h5", h5);
    return 1;
}
