/// vibro HDF5 output: one layout for every engine, written atomically.
///
/// Layout (see README "Output files"):
///   /                      attrs: vibro_version, engine, created_by
///   /scene                 attrs: every resolved scene key (numbers with a "<key>.unit" attr
///                          companion string), dataset "text" = resolved scene (libconfig syntax)
///   /timeseries/<name>     1D double datasets (t first), attr "unit"
///   /results               attrs: steady-state results (T_ss, T_ss_err, absorbing, ...)
///   /tables/<name>         sweep / theory tables: 1D datasets of equal length (columns)
///   /h5md, /particles/all  H5MD 1.1 trajectories (position, velocity, box), when asked
///
/// The file is written under "<final>.tmp-<pid>" and renamed to its final name by
/// vb_h5_commit(); vb_h5_abort() removes the temporary file. An existing final file is an
/// error unless force is set.
#ifndef VIBRO_H5OUT_H
#define VIBRO_H5OUT_H

#include <stddef.h>
#include <hdf5.h>
#include "vibro/common.h"
#include "vibro/frame.h"
#include "vibro/scene.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct vb_h5 vb_h5;

/// Check (without creating anything) that path may be written: parent exists, and the file
/// does not exist unless force. Returns VB_OK or VB_ERR_INPUT with a message.
int vb_h5_check_path(const char *path, int force, vb_err *err);
/// Create the temporary file, write root attributes and /scene. Returns NULL with err on failure.
vb_h5 *vb_h5_create(const char *path, int force, const vb_scene *scene, vb_err *err);
/// Raw HDF5 file id for writers that need more than the helpers below.
hid_t vb_h5_file(vb_h5 *h);
/// Write a 1D double dataset at "group/name" (groups created as needed), with a unit attribute.
int vb_h5_write_1d(vb_h5 *h, const char *path, const double *data, size_t n, const char *unit);
/// Write a 1D int64 dataset.
int vb_h5_write_1d_long(vb_h5 *h, const char *path, const long *data, size_t n, const char *unit);
/// Write a 2D double dataset (rows x cols, row major).
int vb_h5_write_2d(vb_h5 *h, const char *path, const double *data, size_t rows, size_t cols, const char *unit);
/// Write the snapshot fields of snap (vb_snap_put) as the group path: one 1D dataset per field,
/// named as the field, of its little-endian type (f64: IEEE 64-bit float, i64 / u64 / i32 / u16 /
/// u8: integers of that sign and width). A group already there is replaced. 0 or -1.
int vb_h5_write_snap(vb_h5 *h, const char *path, const vb_bytes *snap);
/// Attributes on an object (group created if missing).
int vb_h5_attr_double(vb_h5 *h, const char *obj, const char *name, double v, const char *unit);
int vb_h5_attr_long(vb_h5 *h, const char *obj, const char *name, long v);
int vb_h5_attr_string(vb_h5 *h, const char *obj, const char *name, const char *v);

/// H5MD trajectory: call once per frame time; the first call creates /h5md and /particles/all.
int vb_h5md_append(vb_h5 *h, const vb_frame *f, long step);

/// Reading a results file (opened with H5Fopen): the variable-length string dataset at path
/// (e.g. "/scene/text"), or NULL; the caller frees it.
char *vb_h5_read_string(hid_t file, const char *path);

/// Flush, close and rename into place. Returns VB_OK or VB_ERR_RUNTIME. Frees h.
int vb_h5_commit(vb_h5 *h, vb_err *err);
/// Close and delete the temporary file. Frees h. Safe with NULL.
void vb_h5_abort(vb_h5 *h);

/// Atomic small-file helper for non-HDF5 outputs: open "<path>.tmp-<pid>" for writing.
FILE *vb_atomic_open(const char *path, char *tmp_path, size_t tmp_len, vb_err *err);
/// fclose + rename tmp_path to path.
int vb_atomic_commit(FILE *f, const char *tmp_path, const char *path, vb_err *err);

#ifdef __cplusplus
}
#endif
#endif
