/* vibro engine core: errors, logging, cancellation, clock, hashing, output commits. */
#define _GNU_SOURCE /* renameat2 */
#include "vibro/common.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int vb_err_set(vb_err *err, int code, const char *fmt, ...) {
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        err->code = code;
    }
    return code;
}

void vb_err_clear(vb_err *err) {
    if (err) {
        err->code = VB_OK;
        err->msg[0] = '\0';
    }
}

static void default_log(vb_log_level level, const char *msg, void *user) {
    (void)user;
    static const char *names[] = {"debug", "info", "warning", "error"};
    fprintf(stderr, "vibro: %s%s%s\n", level == VB_LOG_INFO ? "" : names[level],
            level == VB_LOG_INFO ? "" : ": ", msg);
}

static vb_log_fn log_fn = default_log;
static void *log_user = NULL;
static vb_log_level log_min = VB_LOG_INFO;

void vb_log_set_fn(vb_log_fn fn, void *user) {
    log_fn = fn ? fn : default_log;
    log_user = user;
}

void vb_log_set_level(vb_log_level min_level) { log_min = min_level; }

void vb_log(vb_log_level level, const char *fmt, ...) {
    if (level < log_min) return;
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_fn(level, buf, log_user);
}

static volatile sig_atomic_t cancel_flag = 0;
void vb_cancel_request(void) { cancel_flag = 1; }
int vb_cancel_requested(void) { return cancel_flag != 0; }
void vb_cancel_reset(void) { cancel_flag = 0; }

double vb_wall_time(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void vb_assert_fail(const char *expr, const char *file, int line) {
    fprintf(stderr, "vibro: internal error: assertion '%s' failed at %s:%d\n", expr, file, line);
    abort();
}

uint64_t vb_hash_bytes(uint64_t h, const void *data, size_t n) {
    const unsigned char *p = data;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 1099511628211ULL;
    }
    return h;
}

int vb_bytes_put(vb_bytes *b, const void *data, size_t n) {
    if (b->fail) return -1;
    if (n == 0) return 0;
    if (b->n + n > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->n + n) cap *= 2;
        unsigned char *q = realloc(b->p, cap);
        if (!q) {
            b->fail = 1;
            return -1;
        }
        b->p = q;
        b->cap = cap;
    }
    memcpy(b->p + b->n, data, n);
    b->n += n;
    return 0;
}

int vb_bytes_get(vb_bytes *b, void *data, size_t n) {
    if (b->fail || n > b->n - b->pos) {
        b->fail = 1;
        return -1;
    }
    if (n) memcpy(data, b->p + b->pos, n);
    b->pos += n;
    return 0;
}

vb_bytes vb_bytes_view(const void *data, size_t n) {
    vb_bytes b = {(unsigned char *)data, n, n, 0, 0};
    return b;
}

void vb_bytes_free(vb_bytes *b) {
    free(b->p);
    memset(b, 0, sizeof *b);
}

int vb_commit_file(const char *tmp, const char *path, int replace) {
    if (replace) return rename(tmp, path);
    if (renameat2(AT_FDCWD, tmp, AT_FDCWD, path, RENAME_NOREPLACE) == 0) return 0;
    if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP) return -1;
    /* a filesystem without RENAME_NOREPLACE: a hard link fails on an existing path too */
    if (link(tmp, path) != 0) return -1;
    unlink(tmp);
    return 0;
}

int vb_err_commit(vb_err *err, const char *what, const char *path, const char *tmp, int errnum) {
    if (errnum == EEXIST)
        return vb_err_set(err, VB_ERR_RUNTIME,
                          "%s %s: a file of that name appeared during the run (another run?) and was not replaced "
                          "(--force replaces it); this run's output is kept in %s",
                          what, path, tmp);
    if (errnum == EISDIR)
        return vb_err_set(err, VB_ERR_RUNTIME, "%s %s: is a directory, not replaced; this run's output is kept in %s",
                          what, path, tmp);
    return vb_err_set(err, VB_ERR_RUNTIME, "%s %s: cannot move the output into place: %s; it is kept in %s", what, path,
                      strerror(errnum), tmp);
}
