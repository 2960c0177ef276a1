/// vibro HDF5 reading of untrusted files: the trajectory that `vibro render` draws and the
/// checkpoint that `vibro run --resume` continues. Files come from anywhere (edited, damaged,
/// written by other programs), so every object is checked before use: it must be reached through
/// hard links only (no soft or external links), be a dataset or attribute of the expected type
/// class, rank and shape, and hold finite values where numbers are drawn or computed with. The
/// messages name the object, what it has and what was expected; the caller prefixes the file.
/// Depends on HDF5, zlib (CRC-32) and vb_engine's public headers only.
#ifndef VIBRO_H5READ_H
#define VIBRO_H5READ_H

#include <stddef.h>
#include <stdint.h>
#include <hdf5.h>
#include "vibro/common.h"
#include "vibro/frame.h"

#ifdef __cplusplus
extern "C" {
#endif

/// Largest dataset, string or byte array a reader allocates, bytes; default 16 GiB. A file can
/// declare a dataset of 2^60 elements in a few bytes (unwritten data reads as the fill value), so
/// sizes are checked against this before any allocation. Fuzz targets lower it.
void vb_h5r_set_limit(size_t bytes);
size_t vb_h5r_limit(void);

/// 1 when every component of path (absolute) is a hard link to an existing object, else 0.
int vb_h5r_exists(hid_t file, const char *path);

/// Checked readers. Return 0 (found, as expected), 1 (absent: err untouched) or -1 (present but
/// wrong or unreadable: err set, code VB_ERR_INPUT; out of memory: VB_ERR_RUNTIME).
/// A scalar string dataset (variable or fixed length, at most vb_h5r_limit() bytes, no NUL
/// inside); *out is malloc'ed, NUL-terminated.
int vb_h5r_string(hid_t file, const char *path, char **out, vb_err *err);
/// A group of snapshot fields (as vb_h5_write_snap writes it) appended to b as a stream of
/// snapshot fields in name order: every member a hard link to a 1D dataset whose name is a
/// field name (letters, digits, '_', '.'; at most VB_SNAP_NAME_MAX) and whose type is a 64-bit
/// float or an integer of the widths and signs of the field types (f64, i64, u64, i32, u16, u8;
/// any byte order: converted to little-endian), all of them together at most vb_h5r_limit()
/// bytes.
int vb_h5r_snap(hid_t file, const char *path, vb_bytes *b, vb_err *err);
/// A scalar (or one-element) floating-point attribute name of object obj.
int vb_h5r_attr_double(hid_t file, const char *obj, const char *name, double *v, vb_err *err);
/// A scalar (or one-element) unsigned integer attribute of at most 64 bits.
int vb_h5r_attr_u64(hid_t file, const char *obj, const char *name, uint64_t *v, vb_err *err);
/// A scalar string attribute (variable or fixed length); *out malloc'ed.
int vb_h5r_attr_string(hid_t file, const char *obj, const char *name, char **out, vb_err *err);

/* ---- H5MD trajectories (vibro render) ---------------------------------------------------- */

/// A trajectory in /particles/all as vibro writes it (README "Output files"): position and
/// velocity [frames][N][dim] (dim 2: cg, 3: DEM or a cg layer in 3D), position/time [frames],
/// box/edges [dim] or box/edges/value [frames][dim];
/// optional time_since_collision and phase [frames][N], /observables/z_floor [frames].
typedef struct vb_traj {
    hid_t pos, vel, since, phase, zfloor; ///< value datasets (-1: absent)
    size_t frames, n, dim;
    double edges[3];                      ///< box edges, sigma (edges[2] = plate gap for dim 3)
    double *times;                        ///< frame times (frames entries)
    double *buf;                          ///< scratch of n * dim doubles
    double scale[3];                      ///< SI per reduced unit of length, velocity, time (1: reduced file)
    int planar;                           ///< a cg layer stored in 3D (dim 3, engine "cg"): z is dropped
} vb_traj;

/// Open and check the whole trajectory of file. Returns VB_OK, or VB_ERR_INPUT with err naming
/// what is missing or malformed (nothing left open), or VB_ERR_RUNTIME (out of memory).
int vb_traj_open(hid_t file, vb_traj *t, vb_err *err);
/// Read frame k into f (f->cap >= t->n; kind, n, box, t, z_floor, the per-grain arrays and
/// has_since / has_phase are set; T, label, phi, tau_s are left to the caller). Every value must
/// be finite. Returns VB_OK or VB_ERR_INPUT naming the dataset, frame and grain.
int vb_traj_read_frame(vb_traj *t, size_t k, vb_frame *f, vb_err *err);
void vb_traj_close(vb_traj *t);

/* ---- checkpoints (vibro run --resume) ---------------------------------------------------- */

/// What --resume trusts in a file: /scene/text, /checkpoint/engine (the engine's snapshot),
/// /checkpoint/record (the runner's samples), both groups of snapshot fields (vb_h5r_snap), and
/// the attributes t (engine time) and at (why it was written). A CRC-32 (zlib) over all of them
/// is stored in the attribute /checkpoint/crc32 and checked by vb_ck_read before anything is
/// used.
typedef struct vb_checkpoint {
    char *text;       ///< the scene, libconfig syntax
    vb_bytes eng, rec;
    double t;         ///< engine time of the snapshot (engine units)
    char *at;         ///< "interruption", "end of run", "periodic checkpoint during the run"
} vb_checkpoint;

/// Version of the /checkpoint layout (attribute /checkpoint/format_version; absent = 1, the
/// layout before the attribute existed). 1: engine and record were byte datasets holding the
/// memory of the build that wrote them; 2: they are groups of named, typed, little-endian
/// datasets that any build reads. vb_ck_read refuses any other version with a message.
#define VB_CK_FORMAT_VERSION 2

/// The CRC-32 of a checkpoint's parts, in a fixed order with their lengths (so that bytes cannot
/// move from one part to the next unnoticed); the value /checkpoint/crc32 holds. The snapshot
/// parts enter in their canonical form (vb_snap_canonical: fields in name order), so the value
/// depends on the fields only, not on the order a file lists them in or its byte order.
uint32_t vb_ck_crc32(const vb_bytes *eng, const vb_bytes *rec, const char *text, double t, const char *at);
/// Read and verify the checkpoint of file. Returns VB_OK, or VB_ERR_INPUT with err saying what
/// is wrong: no /scene/text or no /checkpoint, a part missing or malformed, unreadable (a chunk
/// that does not decode), written without a checksum, failing the checksum; VB_ERR_RUNTIME when
/// out of memory. Nothing is kept on failure.
int vb_ck_read(hid_t file, vb_checkpoint *ck, vb_err *err);
void vb_ck_free(vb_checkpoint *ck);

#ifdef __cplusplus
}
#endif
#endif
