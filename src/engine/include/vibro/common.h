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

#ifdef __cplusplus
}
#endif
#endif
