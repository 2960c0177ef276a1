/// vibro engine common definitions: status codes, error buffers, logging, cancellation.
/// Owned by the engine core. Depends on nothing but the C library.
#ifndef VIBRO_COMMON_H
#define VIBRO_COMMON_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define VB_VERSION_STRING "0.1.0"

/// Status codes; they double as process exit codes in the CLI.
typedef enum vb_status {
    VB_OK = 0,          ///< success
    VB_ERR_RUNTIME = 1, ///< a run failed (NaN, overlap, I/O error, ...)
    VB_ERR_INPUT = 2,   ///< bad user input or usage
    VB_ERR_CANCEL = 130 ///< interrupted (SIGINT); what was produced is saved
} vb_status;

/// An error with a human-readable message; filled by functions that can fail.
typedef struct vb_err {
    int code;        ///< vb_status
    char msg[1024];  ///< message naming field, value, allowed range and unit where relevant
} vb_err;

/// Set an error (printf-style). Safe with err == NULL. Returns code.
int vb_err_set(vb_err *err, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/// Clear an error buffer.
void vb_err_clear(vb_err *err);

typedef enum vb_log_level { VB_LOG_DEBUG, VB_LOG_INFO, VB_LOG_WARN, VB_LOG_ERROR } vb_log_level;
typedef void (*vb_log_fn)(vb_log_level level, const char *msg, void *user);
/// Libraries never print: they log through this callback (default: stderr, INFO and above).
void vb_log_set_fn(vb_log_fn fn, void *user);
void vb_log_set_level(vb_log_level min_level);
void vb_log(vb_log_level level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/// Cooperative cancellation: the CLI's SIGINT handler raises it; long loops in engines poll it
/// and return VB_ERR_CANCEL with their state intact.
void vb_cancel_request(void);
int vb_cancel_requested(void);
void vb_cancel_reset(void);

/// Output commits: move the complete temporary file tmp to its final name path. Without
/// replace, an existing path (a file this run did not create, e.g. another run's results
/// written meanwhile) is never replaced: -1 with errno EEXIST. Returns 0, or -1 with errno
/// (tmp is then left where it is, untouched).
int vb_commit_file(const char *tmp, const char *path, int replace);
/// The error of a failed commit (errnum: its errno): names path, why, and the temporary file
/// tmp that keeps the results. Returns VB_ERR_RUNTIME.
int vb_err_commit(vb_err *err, const char *what, const char *path, const char *tmp, int errnum);

/// Monotonic wall clock in seconds.
double vb_wall_time(void);

/// Programmer-error assertion that stays on in RelWithDebInfo / Release.
#define VB_ASSERT(c)                                                                    \
    do {                                                                                \
        if (!(c)) vb_assert_fail(#c, __FILE__, __LINE__);                               \
    } while (0)
void vb_assert_fail(const char *expr, const char *file, int line) __attribute__((noreturn));

/// 64-bit FNV-1a hash over bytes (state hashes for determinism tests).
uint64_t vb_hash_bytes(uint64_t h, const void *data, size_t n);
#define VB_HASH_INIT 14695981039346656037ULL

/// A growable byte buffer, the form of engine snapshots (vb_dem_snapshot, vb_cg_snapshot).
/// vb_bytes_put appends; vb_bytes_get reads back in the same order from pos. Both return 0, or
/// -1 (out of memory; past the end) and set fail, which stays set.
typedef struct vb_bytes {
    unsigned char *p;
    size_t n, cap, pos;
    int fail;
} vb_bytes;
int vb_bytes_put(vb_bytes *b, const void *data, size_t n);
int vb_bytes_get(vb_bytes *b, void *data, size_t n);
/// Read-only view of n bytes at data (for vb_bytes_get; not to be freed).
vb_bytes vb_bytes_view(const void *data, size_t n);
void vb_bytes_free(vb_bytes *b);

/// Snapshot fields (snap.c): an engine's saved state as named, typed arrays that do not depend
/// on the build that wrote them (struct layout, sizeof(long), byte order). A snapshot is a
/// vb_bytes stream of fields, each: u8 name length (1 to VB_SNAP_NAME_MAX), the name (no NUL),
/// u8 type (vb_snap_type), u64 element count, then the elements; every number little-endian,
/// doubles IEEE-754 binary64. Fields are looked up by name (their order is free); a file holds
/// each as a 1D dataset of that type (/checkpoint/engine/NAME).
#define VB_SNAP_NAME_MAX 63
typedef enum vb_snap_type {
    VB_SNAP_F64 = 0, ///< binary64
    VB_SNAP_I64 = 1,
    VB_SNAP_U64 = 2,
    VB_SNAP_I32 = 3,
    VB_SNAP_U16 = 4,
    VB_SNAP_U8 = 5,
    VB_SNAP_NTYPES
} vb_snap_type;
/// Bytes per element of a field type (0 for an unknown type).
size_t vb_snap_type_size(int type);
/// Type name as in the file's schema: "f64", "i64", "u64", "i32", "u16", "u8".
const char *vb_snap_type_name(int type);
/// The C types engines keep their state in. A field's type follows from it: double -> f64;
/// long, int64_t -> i64; unsigned long, uint32_t, uint64_t, size_t -> u64; int, int16_t,
/// int32_t -> i32; uint16_t -> u16; unsigned char, uint8_t -> u8.
typedef enum vb_ctype {
    VB_C_DOUBLE, VB_C_LONG, VB_C_ULONG, VB_C_INT, VB_C_I16, VB_C_U16, VB_C_I32, VB_C_U32, VB_C_I64, VB_C_U64,
    VB_C_SIZE, VB_C_U8
} vb_ctype;
/// Append field name with n values of C type c, the k-th at base + k stride (a column of an
/// array of structs, or stride = the element size for a plain array).
void vb_snap_put(vb_bytes *b, const char *name, vb_ctype c, const void *base, size_t stride, size_t n);
/// Read field name into n values of C type c at base + k stride. 0, or -1: the field is missing,
/// of another type or count, or a value does not fit the C type.
int vb_snap_get(const vb_bytes *b, const char *name, vb_ctype c, void *base, size_t stride, size_t n);
/// 1 when field name is there with the type of C type c and n elements, else 0.
int vb_snap_has(const vb_bytes *b, const char *name, vb_ctype c, uint64_t n);
/// Element count of field name: 0, or -1 when it is missing.
int vb_snap_count(const vb_bytes *b, const char *name, uint64_t *n);
/// One field of a stream, as vb_snap_next finds it (data: the little-endian elements).
typedef struct vb_snap_item {
    char name[VB_SNAP_NAME_MAX + 1];
    int type;
    uint64_t n;
    const unsigned char *data;
} vb_snap_item;
/// The field at *pos of b: 1 (and *pos moves past it), 0 at the end, -1 malformed there.
int vb_snap_next(const vb_bytes *b, size_t *pos, vb_snap_item *it);
/// Append a field from its little-endian elements (file readers). 0 or -1 (bad name or type, out of memory).
int vb_snap_put_raw(vb_bytes *b, const char *name, int type, const void *le, uint64_t n);
/// The same fields in name order (strcmp), into out: the stream's canonical form, the same
/// whatever order a writer or a file gave. 0, or -1 (malformed, a name twice, out of memory).
int vb_snap_canonical(const vb_bytes *in, vb_bytes *out);
/// A scalar or fixed-length member of a struct: field PREFIX.name, n elements of C type c at
/// offset off.
typedef struct vb_snap_field {
    const char *name;
    vb_ctype c;
    size_t off;
    size_t n;
} vb_snap_field;
/// Every member of table f (nf entries) of the struct at s, as fields prefix.NAME.
void vb_snap_put_struct(vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, const void *s);
/// Read them back into the struct at s; 0, or -1 with *missing the first field that failed.
int vb_snap_get_struct(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, void *s,
                       const char **missing);
/// The columns of an array of n structs of size stride at base: field prefix.NAME holds member
/// NAME of every element (table entries with n = 1).
void vb_snap_put_columns(vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, const void *base,
                         size_t stride, size_t n);
int vb_snap_get_columns(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, void *base,
                        size_t stride, size_t n, const char **missing);
/// 1 when every column prefix.NAME of table f is there with its type and n elements, else 0
/// (*missing: the first that is not).
int vb_snap_has_columns(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, uint64_t n,
                        const char **missing);

#ifdef __cplusplus
}
#endif
#endif
