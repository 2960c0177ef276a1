/* vibro HDF5 reading of untrusted files: checked datasets and attributes, the H5MD trajectory
 * of `vibro render`, the checkpoint of `vibro run --resume` (see vibro/h5read.h). */
#include "vibro/h5read.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

/* vb_err_set, returning -1 (the readers' "present but wrong") */
static int bad(vb_err *err, int code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static int bad(vb_err *err, int code, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    err->code = code;
    return -1;
}

static size_t read_limit = (size_t)16 << 30;

void vb_h5r_set_limit(size_t bytes) { read_limit = bytes; }
size_t vb_h5r_limit(void) { return read_limit; }

static void quiet(void) {
    static int done = 0;
    if (!done) {
        H5Eset_auto2(H5E_DEFAULT, NULL, NULL); /* errors are reported by the callers, not printed by HDF5 */
        done = 1;
    }
}

int vb_h5r_exists(hid_t file, const char *path) {
    quiet();
    char buf[512];
    size_t len = strlen(path);
    if (len == 0 || len >= sizeof buf || path[0] != '/') return 0;
    memcpy(buf, path, len + 1);
    /* each prefix /a, /a/b, ... must be a hard link (H5Lexists fails on a missing parent; soft
     * and external links could point anywhere, even into other files) */
    for (size_t i = 1; i <= len; i++) {
        if (buf[i] != '/' && buf[i] != '\0') continue;
        char c = buf[i];
        buf[i] = '\0';
        H5L_info_t li;
        int ok = H5Lexists(file, buf, H5P_DEFAULT) > 0 && H5Lget_info(file, buf, &li, H5P_DEFAULT) >= 0 &&
                 li.type == H5L_TYPE_HARD;
        buf[i] = c;
        if (!ok) return 0;
        if (c == '\0') break;
    }
    return 1;
}

/* The shape of a dataspace as "[a][b][c]" (scalar: "a scalar"). */
static void shape_str(hid_t space, char *s, size_t len) {
    int rank = H5Sget_simple_extent_ndims(space);
    hsize_t dims[H5S_MAX_RANK];
    if (rank < 0 || rank > H5S_MAX_RANK || H5Sget_simple_extent_dims(space, dims, NULL) < 0) {
        snprintf(s, len, "an unreadable shape");
        return;
    }
    if (H5Sget_simple_extent_type(space) == H5S_NULL) {
        snprintf(s, len, "no dataspace (null)");
        return;
    }
    if (rank == 0) {
        snprintf(s, len, "a scalar");
        return;
    }
    size_t k = 0;
    s[0] = '\0';
    for (int i = 0; i < rank && k + 1 < len; i++) {
        int w = snprintf(s + k, len - k, "[%llu]", (unsigned long long)dims[i]);
        if (w < 0) break;
        k += (size_t)w;
    }
}

static const char *class_name(H5T_class_t c) {
    switch (c) {
    case H5T_INTEGER: return "integer";
    case H5T_FLOAT: return "floating-point";
    case H5T_STRING: return "string";
    case H5T_COMPOUND: return "compound";
    case H5T_ENUM: return "enum";
    case H5T_VLEN: return "variable-length sequence";
    case H5T_ARRAY: return "array";
    case H5T_OPAQUE: return "opaque";
    case H5T_BITFIELD: return "bitfield";
    case H5T_REFERENCE: return "reference";
    case H5T_TIME: return "time";
    default: return "unknown";
    }
}

/* Open the dataset at path: hard links only, a dataset, a simple dataspace of the given rank, a
 * type of the given class. dims gets its shape. Returns the id, or -1 with err set (*absent = 1
 * when it does not exist). */
static hid_t open_checked(hid_t file, const char *path, H5T_class_t cls, int rank, hsize_t *dims, int *absent,
                          vb_err *err) {
    *absent = 0;
    if (!vb_h5r_exists(file, path)) {
        *absent = 1;
        return -1;
    }
    hid_t d = H5Oopen(file, path, H5P_DEFAULT);
    if (d < 0) {
        vb_err_set(err, VB_ERR_INPUT, "%s: cannot open it (the file is damaged)", path);
        return -1;
    }
    if (H5Iget_type(d) != H5I_DATASET) {
        vb_err_set(err, VB_ERR_INPUT, "%s: not a dataset", path);
        H5Oclose(d);
        return -1;
    }
    hid_t t = H5Dget_type(d), s = H5Dget_space(d);
    H5T_class_t got = t >= 0 ? H5Tget_class(t) : H5T_NO_CLASS;
    int r = s >= 0 ? H5Sget_simple_extent_ndims(s) : -1;
    int bad = 0;
    if (got != cls) {
        vb_err_set(err, VB_ERR_INPUT, "%s: holds %s data, expected %s", path, class_name(got), class_name(cls));
        bad = 1;
    } else if (s < 0 || r != rank || H5Sget_simple_extent_type(s) != (rank ? H5S_SIMPLE : H5S_SCALAR) ||
               H5Sget_simple_extent_dims(s, dims, NULL) < 0) {
        char sh[128];
        if (s >= 0) shape_str(s, sh, sizeof sh);
        else snprintf(sh, sizeof sh, "no dataspace");
        vb_err_set(err, VB_ERR_INPUT, "%s: has %s, expected %d dimension%s", path, sh, rank, rank == 1 ? "" : "s");
        bad = 1;
    }
    if (t >= 0) H5Tclose(t);
    if (s >= 0) H5Sclose(s);
    if (bad) {
        H5Dclose(d);
        return -1;
    }
    return d;
}

/* Read a string from a dataset or attribute (obj is one or the other) of file type ft. */
static int read_string_obj(hid_t obj, int is_attr, hid_t ft, const char *what, char **out, vb_err *err) {
    *out = NULL;
    int var = H5Tis_variable_str(ft);
    if (var < 0) return bad(err, VB_ERR_INPUT, "%s: unreadable string type", what);
    hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_cset(mt, H5Tget_cset(ft)); /* HDF5 converts no strings between ASCII and UTF-8 */
    int rc = 0;
    if (var) {
        H5Tset_size(mt, H5T_VARIABLE);
        char *s = NULL;
        herr_t r = is_attr ? H5Aread(obj, mt, &s) : H5Dread(obj, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, &s);
        if (r < 0) {
            rc = -1;
            vb_err_set(err, VB_ERR_INPUT, "%s: cannot read the string (the file is damaged)", what);
        } else if (!s) {
            rc = -1;
            vb_err_set(err, VB_ERR_INPUT, "%s: the string is missing (null)", what);
        } else {
            size_t n = strlen(s);
            if (n > read_limit) {
                rc = -1;
                vb_err_set(err, VB_ERR_INPUT, "%s: a string of %zu bytes, larger than the %zu allowed", what, n,
                           read_limit);
            } else if (!(*out = strdup(s))) {
                rc = -1;
                vb_err_set(err, VB_ERR_RUNTIME, "%s: out of memory", what);
            }
        }
        if (s) H5free_memory(s);
    } else {
        size_t n = H5Tget_size(ft);
        if (n == 0 || n > read_limit) {
            rc = -1;
            vb_err_set(err, VB_ERR_INPUT, "%s: a fixed-length string of %zu bytes, expected 1 to %zu", what, n,
                       read_limit);
        } else {
            H5Tset_size(mt, n);
            H5Tset_strpad(mt, H5T_STR_NULLPAD);
            char *s = calloc(n + 1, 1);
            if (!s) {
                rc = -1;
                vb_err_set(err, VB_ERR_RUNTIME, "%s: out of memory", what);
            } else if ((is_attr ? H5Aread(obj, mt, s) : H5Dread(obj, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, s)) < 0) {
                rc = -1;
                vb_err_set(err, VB_ERR_INPUT, "%s: cannot read the string (the file is damaged)", what);
                free(s);
            } else {
                *out = s;
            }
        }
    }
    H5Tclose(mt);
    /* a NUL before the end would silently cut a scene short */
    if (rc == 0 && !var) {
        size_t n = H5Tget_size(ft), k = strlen(*out);
        for (size_t i = k; i < n; i++)
            if ((*out)[i] != '\0') {
                free(*out);
                *out = NULL;
                return bad(err, VB_ERR_INPUT, "%s: the string holds a NUL byte at offset %zu", what, k);
            }
    }
    return rc;
}

int vb_h5r_string(hid_t file, const char *path, char **out, vb_err *err) {
    *out = NULL;
    hsize_t dims[1];
    int absent;
    hid_t d = open_checked(file, path, H5T_STRING, 0, dims, &absent, err);
    if (d < 0) return absent ? 1 : -1;
    hid_t ft = H5Dget_type(d);
    int rc = read_string_obj(d, 0, ft, path, out, err);
    H5Tclose(ft);
    H5Dclose(d);
    return rc;
}

/* The field type of a dataset's type (class, size, sign; any byte order), or -1. */
static int snap_type_of(hid_t ft) {
    H5T_class_t c = H5Tget_class(ft);
    size_t sz = H5Tget_size(ft);
    if (c == H5T_FLOAT) return sz == 8 && H5Tequal(ft, H5T_IEEE_F64LE) + H5Tequal(ft, H5T_IEEE_F64BE) > 0 ? VB_SNAP_F64 : -1;
    if (c != H5T_INTEGER) return -1;
    int sgn = H5Tget_sign(ft) == H5T_SGN_2;
    if (sz == 8) return sgn ? VB_SNAP_I64 : VB_SNAP_U64;
    if (sz == 4 && sgn) return VB_SNAP_I32;
    if (sz == 2 && !sgn) return VB_SNAP_U16;
    if (sz == 1 && !sgn) return VB_SNAP_U8;
    return -1;
}

typedef struct snap_ctx {
    const char *path;
    vb_bytes *b;
    vb_err *err;
    size_t total; /* bytes read so far */
} snap_ctx;

static herr_t snap_member(hid_t g, const char *name, const H5L_info_t *li, void *data) {
    snap_ctx *c = data;
    const char *p = c->path;
    size_t len = strlen(name);
    int ok = len >= 1 && len <= VB_SNAP_NAME_MAX;
    for (size_t i = 0; i < len && ok; i++) {
        char ch = name[i];
        ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '.';
    }
    if (!ok)
        return bad(c->err, VB_ERR_INPUT,
                   "%s: member \"%.80s\" is not a field name (1 to %d letters, digits, '_' or '.')", p, name,
                   VB_SNAP_NAME_MAX);
    if (li->type != H5L_TYPE_HARD)
        return bad(c->err, VB_ERR_INPUT, "%s/%s: a soft or external link, not followed", p, name);
    hid_t d = H5Oopen(g, name, H5P_DEFAULT);
    if (d < 0) return bad(c->err, VB_ERR_INPUT, "%s/%s: cannot open it (the file is damaged)", p, name);
    if (H5Iget_type(d) != H5I_DATASET) {
        H5Oclose(d);
        return bad(c->err, VB_ERR_INPUT, "%s/%s: not a dataset", p, name);
    }
    hid_t ft = H5Dget_type(d), s = H5Dget_space(d);
    int rc = 0, type = ft >= 0 ? snap_type_of(ft) : -1;
    hsize_t n = 0;
    unsigned char *buf = NULL;
    char sh[128] = "no dataspace";
    if (s >= 0) shape_str(s, sh, sizeof sh);
    if (type < 0) {
        H5T_class_t cl = ft >= 0 ? H5Tget_class(ft) : H5T_NO_CLASS;
        rc = bad(c->err, VB_ERR_INPUT,
                 "%s/%s: holds %s data of %zu bytes, expected f64 (64-bit float) or an integer i64, u64, i32, u16 or u8",
                 p, name, class_name(cl), ft >= 0 ? H5Tget_size(ft) : (size_t)0);
    } else if (s < 0 || H5Sget_simple_extent_type(s) != H5S_SIMPLE || H5Sget_simple_extent_ndims(s) != 1 ||
               H5Sget_simple_extent_dims(s, &n, NULL) < 0) {
        rc = bad(c->err, VB_ERR_INPUT, "%s/%s: has %s, expected 1 dimension", p, name, sh);
    } else {
        size_t es = vb_snap_type_size(type);
        if (n > (read_limit - c->total) / es) {
            rc = bad(c->err, VB_ERR_INPUT, "%s/%s: %llu elements, more than the %zu bytes allowed for %s", p, name,
                     (unsigned long long)n, read_limit, p);
        } else if (!(buf = malloc(n ? (size_t)n * es : 1))) {
            rc = bad(c->err, VB_ERR_RUNTIME, "%s/%s: out of memory for %llu elements", p, name, (unsigned long long)n);
        } else {
            const hid_t mt[VB_SNAP_NTYPES] = {H5T_IEEE_F64LE, H5T_STD_I64LE, H5T_STD_U64LE,
                                              H5T_STD_I32LE,  H5T_STD_U16LE, H5T_STD_U8LE};
            if (n && H5Dread(d, mt[type], H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) < 0)
                rc = bad(c->err, VB_ERR_INPUT,
                         "%s/%s: cannot read its %llu elements: the data does not decode (a damaged or truncated "
                         "compressed chunk)",
                         p, name, (unsigned long long)n);
            else if (vb_snap_put_raw(c->b, name, type, buf, (uint64_t)n) != 0)
                rc = bad(c->err, VB_ERR_RUNTIME, "%s/%s: out of memory for %llu elements", p, name, (unsigned long long)n);
            else
                c->total += (size_t)n * es;
        }
    }
    free(buf);
    if (ft >= 0) H5Tclose(ft);
    if (s >= 0) H5Sclose(s);
    H5Dclose(d);
    return rc < 0 ? -1 : 0;
}

int vb_h5r_snap(hid_t file, const char *path, vb_bytes *b, vb_err *err) {
    quiet();
    if (!vb_h5r_exists(file, path)) return 1;
    hid_t g = H5Oopen(file, path, H5P_DEFAULT);
    if (g < 0) return bad(err, VB_ERR_INPUT, "%s: cannot open it (the file is damaged)", path);
    if (H5Iget_type(g) != H5I_GROUP) {
        H5Oclose(g);
        return bad(err, VB_ERR_INPUT, "%s: not a group (a checkpoint of format version 2 holds one dataset per field there)",
                   path);
    }
    snap_ctx c = {path, b, err, 0};
    err->code = VB_OK;
    herr_t r = H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, NULL, snap_member, &c);
    H5Gclose(g);
    if (r < 0) {
        if (err->code == VB_OK) vb_err_set(err, VB_ERR_INPUT, "%s: cannot list its members (the file is damaged)", path);
        return -1;
    }
    return 0;
}

/* Open attribute name of obj: present (obj reached through hard links), one element. Returns
 * the id, or -1 (*absent = 1 when missing; else err set). */
static hid_t open_attr(hid_t file, const char *obj, const char *name, H5T_class_t cls, int *absent, vb_err *err) {
    *absent = 0;
    if (!vb_h5r_exists(file, obj) || H5Aexists_by_name(file, obj, name, H5P_DEFAULT) <= 0) {
        *absent = 1;
        return -1;
    }
    hid_t a = H5Aopen_by_name(file, obj, name, H5P_DEFAULT, H5P_DEFAULT);
    if (a < 0) {
        vb_err_set(err, VB_ERR_INPUT, "%s attribute %s: cannot open it", obj, name);
        return -1;
    }
    hid_t t = H5Aget_type(a), s = H5Aget_space(a);
    H5T_class_t got = t >= 0 ? H5Tget_class(t) : H5T_NO_CLASS;
    hssize_t np = s >= 0 ? H5Sget_simple_extent_npoints(s) : -1;
    int bad = 0;
    if (got != cls) {
        vb_err_set(err, VB_ERR_INPUT, "%s attribute %s: holds %s data, expected %s", obj, name, class_name(got),
                   class_name(cls));
        bad = 1;
    } else if (np != 1 || H5Sget_simple_extent_type(s) == H5S_NULL) {
        char sh[128];
        if (s >= 0) shape_str(s, sh, sizeof sh);
        else snprintf(sh, sizeof sh, "no dataspace");
        vb_err_set(err, VB_ERR_INPUT, "%s attribute %s: has %s, expected one value", obj, name, sh);
        bad = 1;
    }
    if (t >= 0) H5Tclose(t);
    if (s >= 0) H5Sclose(s);
    if (bad) {
        H5Aclose(a);
        return -1;
    }
    return a;
}

int vb_h5r_attr_double(hid_t file, const char *obj, const char *name, double *v, vb_err *err) {
    int absent;
    hid_t a = open_attr(file, obj, name, H5T_FLOAT, &absent, err);
    if (a < 0) return absent ? 1 : -1;
    int rc = H5Aread(a, H5T_NATIVE_DOUBLE, v) < 0 ? -1 : 0;
    if (rc) vb_err_set(err, VB_ERR_INPUT, "%s attribute %s: cannot read it", obj, name);
    H5Aclose(a);
    return rc;
}

int vb_h5r_attr_u64(hid_t file, const char *obj, const char *name, uint64_t *v, vb_err *err) {
    int absent;
    hid_t a = open_attr(file, obj, name, H5T_INTEGER, &absent, err);
    if (a < 0) return absent ? 1 : -1;
    hid_t t = H5Aget_type(a);
    size_t sz = H5Tget_size(t);
    H5Tclose(t);
    int rc = 0;
    if (sz > 8) rc = bad(err, VB_ERR_INPUT, "%s attribute %s: a %zu-byte integer, expected at most 8", obj, name, sz);
    else if (H5Aread(a, H5T_NATIVE_UINT64, v) < 0) rc = bad(err, VB_ERR_INPUT, "%s attribute %s: cannot read it", obj, name);
    H5Aclose(a);
    return rc;
}

int vb_h5r_attr_string(hid_t file, const char *obj, const char *name, char **out, vb_err *err) {
    *out = NULL;
    int absent;
    hid_t a = open_attr(file, obj, name, H5T_STRING, &absent, err);
    if (a < 0) return absent ? 1 : -1;
    char what[300];
    snprintf(what, sizeof what, "%s attribute %s", obj, name);
    hid_t ft = H5Aget_type(a);
    int rc = read_string_obj(a, 1, ft, what, out, err);
    H5Tclose(ft);
    H5Aclose(a);
    return rc;
}

/* ---- trajectories ----------------------------------------------------------------------- */

#define TRAJ "/particles/all"
/* grains a trajectory may hold: vibro's largest scenes have 1e8 (dem.N) */
#define TRAJ_MAX_N 100000000ULL

static int all_finite(const double *v, size_t n, size_t *bad) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) {
            *bad = i;
            return 0;
        }
    return 1;
}

/* Open the value dataset of an optional per-grain element [frames][n]: 0 ok, 1 absent, -1 bad. */
static int open_per_grain(hid_t file, const char *path, const vb_traj *t, hid_t *ds, vb_err *err) {
    hsize_t dims[2];
    int absent;
    *ds = open_checked(file, path, H5T_FLOAT, 2, dims, &absent, err);
    if (*ds < 0) return absent ? 1 : -1;
    if (dims[0] != t->frames || dims[1] != t->n) {
        vb_err_set(err, VB_ERR_INPUT, "%s: has [%llu][%llu], expected [%zu][%zu] (frames x grains, as %s/position/value)",
                   path, (unsigned long long)dims[0], (unsigned long long)dims[1], t->frames, t->n, TRAJ);
        H5Dclose(*ds);
        *ds = -1;
        return -1;
    }
    return 0;
}

static int read_row(hid_t ds, size_t k, hsize_t per, double *buf);

int vb_traj_open(hid_t file, vb_traj *t, vb_err *err) {
    quiet();
    memset(t, 0, sizeof *t);
    t->pos = t->vel = t->since = t->phase = t->zfloor = -1;
    const char *pp = TRAJ "/position/value", *vp = TRAJ "/velocity/value";
    hsize_t pd[3], vd[3], n1;
    int absent, rc = VB_ERR_INPUT;
    t->pos = open_checked(file, pp, H5T_FLOAT, 3, pd, &absent, err);
    if (t->pos < 0) {
        if (absent)
            vb_err_set(err, VB_ERR_INPUT, "no H5MD trajectory (%s is missing; run with output.trajectory = true)", pp);
        goto fail;
    }
    if (pd[0] == 0 || pd[1] == 0 || pd[1] > TRAJ_MAX_N || (pd[2] != 2 && pd[2] != 3)) {
        vb_err_set(err, VB_ERR_INPUT,
                   "%s: has [%llu][%llu][%llu], expected [frames >= 1][grains in 1..%llu][2 (cg) or 3 (dem)]", pp,
                   (unsigned long long)pd[0], (unsigned long long)pd[1], (unsigned long long)pd[2], TRAJ_MAX_N);
        goto fail;
    }
    t->frames = (size_t)pd[0];
    t->n = (size_t)pd[1];
    t->dim = (size_t)pd[2];
    if ((unsigned long long)t->n * t->dim * sizeof(double) > read_limit ||
        (unsigned long long)t->frames * sizeof(double) > read_limit) {
        vb_err_set(err, VB_ERR_INPUT, "%s: [%zu][%zu][%zu] is larger than the %zu bytes a frame may take", pp, t->frames,
                   t->n, t->dim, read_limit);
        goto fail;
    }
    t->vel = open_checked(file, vp, H5T_FLOAT, 3, vd, &absent, err);
    if (t->vel < 0) {
        if (absent) vb_err_set(err, VB_ERR_INPUT, "%s is missing (an H5MD trajectory has position and velocity)", vp);
        goto fail;
    }
    if (vd[0] != pd[0] || vd[1] != pd[1] || vd[2] != pd[2]) {
        vb_err_set(err, VB_ERR_INPUT, "%s: has [%llu][%llu][%llu], expected [%zu][%zu][%zu] (as %s)", vp,
                   (unsigned long long)vd[0], (unsigned long long)vd[1], (unsigned long long)vd[2], t->frames, t->n,
                   t->dim, pp);
        goto fail;
    }
    /* frame times */
    const char *tp = TRAJ "/position/time";
    hid_t td = open_checked(file, tp, H5T_FLOAT, 1, &n1, &absent, err);
    if (td < 0) {
        if (absent) vb_err_set(err, VB_ERR_INPUT, "%s is missing (the frame times)", tp);
        goto fail;
    }
    if (n1 != t->frames) {
        vb_err_set(err, VB_ERR_INPUT, "%s: has [%llu], expected [%zu] (one time per frame of %s)", tp,
                   (unsigned long long)n1, t->frames, pp);
        H5Dclose(td);
        goto fail;
    }
    t->times = malloc(t->frames * sizeof *t->times);
    t->buf = malloc(t->n * t->dim * sizeof *t->buf);
    if (!t->times || !t->buf) {
        H5Dclose(td);
        rc = vb_err_set(err, VB_ERR_RUNTIME, "out of memory for %zu frames of %zu grains", t->frames, t->n);
        goto fail;
    }
    herr_t r = H5Dread(td, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, t->times);
    H5Dclose(td);
    size_t bad;
    if (r < 0) {
        vb_err_set(err, VB_ERR_INPUT, "%s: cannot read it (the file is damaged)", tp);
        goto fail;
    }
    if (!all_finite(t->times, t->frames, &bad)) {
        vb_err_set(err, VB_ERR_INPUT, "%s: time of frame %zu is %g, expected a finite number", tp, bad, t->times[bad]);
        goto fail;
    }
    /* the box: edges [dim] (time-independent) or the element box/edges with value [frames][dim]
     * (H5MD's time-dependent box, as vibro writes it now; vibro's box is fixed: frame 0 is read) */
    const char *ep = TRAJ "/box/edges";
    hid_t ed;
    if (vb_h5r_exists(file, TRAJ "/box/edges/value")) {
        ep = TRAJ "/box/edges/value";
        hsize_t e3[3];
        ed = open_checked(file, ep, H5T_FLOAT, 3, e3, &absent, err);
        if (ed < 0) goto fail;
        if (e3[0] < 1 || e3[1] != t->dim || e3[2] != t->dim) {
            vb_err_set(err, VB_ERR_INPUT,
                       "%s: has [%llu][%llu][%llu], expected [frames >= 1][%zu][%zu] (the box vectors, dimension of %s)", ep,
                       (unsigned long long)e3[0], (unsigned long long)e3[1], (unsigned long long)e3[2], t->dim, t->dim, pp);
            H5Dclose(ed);
            goto fail;
        }
        double m[9];
        r = read_row(ed, 0, (hsize_t)(t->dim * t->dim), m);
        for (size_t i = 0; r >= 0 && i < t->dim; i++)
            for (size_t j = 0; j < t->dim; j++) {
                if (i == j) t->edges[i] = m[i * t->dim + i];
                else if (m[i * t->dim + j] != 0) {
                    vb_err_set(err, VB_ERR_INPUT, "%s: box vector %zu has component %zu = %g; vibro's box is rectangular", ep, i,
                               j, m[i * t->dim + j]);
                    H5Dclose(ed);
                    goto fail;
                }
            }
    } else {
        ed = open_checked(file, ep, H5T_FLOAT, 1, &n1, &absent, err);
        if (ed < 0) {
            if (absent) vb_err_set(err, VB_ERR_INPUT, "%s is missing (the box)", ep);
            goto fail;
        }
        if (n1 != t->dim) {
            vb_err_set(err, VB_ERR_INPUT, "%s: has [%llu], expected [%zu] (one edge per dimension of %s)", ep,
                       (unsigned long long)n1, t->dim, pp);
            H5Dclose(ed);
            goto fail;
        }
        r = H5Dread(ed, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, t->edges);
    }
    H5Dclose(ed);
    if (r < 0) {
        vb_err_set(err, VB_ERR_INPUT, "%s: cannot read it (the file is damaged)", ep);
        goto fail;
    }
    /* SI trajectories (output.h5md_units = "si") carry vibro_scale = SI per reduced unit */
    {
        struct { const char *obj; double *v; } sc[] = {{ep, &t->scale[0]}, {vp, &t->scale[1]}, {tp, &t->scale[2]}};
        for (int i = 0; i < 3; i++) {
            *sc[i].v = 1.0;
            int q = vb_h5r_attr_double(file, sc[i].obj, "vibro_scale", sc[i].v, err);
            if (q < 0) goto fail;
            if (!(isfinite(*sc[i].v) && *sc[i].v > 0)) {
                vb_err_set(err, VB_ERR_INPUT, "%s: attribute vibro_scale = %g, expected a finite number > 0", sc[i].obj, *sc[i].v);
                goto fail;
            }
        }
        for (size_t i = 0; i < t->dim; i++) t->edges[i] /= t->scale[0];
        for (size_t k = 0; k < t->frames; k++) t->times[k] /= t->scale[2];
    }
    /* a cg layer stored in 3D (output.h5md_3d): /scene attribute engine says "cg" */
    if (t->dim == 3) {
        char *eng = NULL;
        vb_err e2;
        if (vb_h5r_attr_string(file, "/scene", "engine", &eng, &e2) == 0 && eng && !strcmp(eng, "cg")) t->planar = 1;
        free(eng);
    }
    /* the box is drawn: its sides set the image scale (sigma per pixel) */
    for (size_t i = 0; i < t->dim; i++) {
        if (!(isfinite(t->edges[i]) && t->edges[i] > 0 && t->edges[i] <= 1e9)) {
            vb_err_set(err, VB_ERR_INPUT, "%s: edge %zu = %g sigma, expected in (0, 1e9]", ep, i, t->edges[i]);
            goto fail;
        }
    }
    /* optional elements: absent is fine, present must match */
    if (open_per_grain(file, TRAJ "/time_since_collision/value", t, &t->since, err) < 0) goto fail;
    if (open_per_grain(file, TRAJ "/phase/value", t, &t->phase, err) < 0) goto fail;
    if (t->dim == 3) {
        const char *zp = "/observables/z_floor/value";
        t->zfloor = open_checked(file, zp, H5T_FLOAT, 1, &n1, &absent, err);
        if (t->zfloor < 0 && !absent) goto fail;
        if (t->zfloor >= 0 && n1 != t->frames) {
            vb_err_set(err, VB_ERR_INPUT, "%s: has [%llu], expected [%zu] (one value per frame)", zp,
                       (unsigned long long)n1, t->frames);
            goto fail;
        }
    }
    return VB_OK;
fail:
    vb_traj_close(t);
    return rc;
}

/* Read row k of a dataset of rank 1 + (per > 1 ? 1 or 2 : 0) into buf (per doubles). */
static int read_row(hid_t ds, size_t k, hsize_t per, double *buf) {
    hid_t fs = H5Dget_space(ds);
    int rank = H5Sget_simple_extent_ndims(fs);
    hsize_t start[3] = {k, 0, 0}, count[3] = {1, 1, 1}, dims[3] = {0, 0, 0};
    if (rank < 1 || rank > 3) {
        H5Sclose(fs);
        return -1;
    }
    H5Sget_simple_extent_dims(fs, dims, NULL);
    for (int i = 1; i < rank; i++) count[i] = dims[i];
    H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, NULL, count, NULL);
    hid_t ms = H5Screate_simple(1, &per, NULL);
    herr_t r = H5Sget_select_npoints(fs) == (hssize_t)per ? H5Dread(ds, H5T_NATIVE_DOUBLE, ms, fs, H5P_DEFAULT, buf) : -1;
    H5Sclose(ms);
    H5Sclose(fs);
    return r < 0 ? -1 : 0;
}

int vb_traj_read_frame(vb_traj *t, size_t k, vb_frame *f, vb_err *err) {
    if (k >= t->frames || f->cap < t->n) return vb_err_set(err, VB_ERR_RUNTIME, "trajectory frame %zu out of range", k);
    const size_t n = t->n, dim = t->dim;
    const hsize_t per = (hsize_t)(n * dim);
    size_t bad;
    struct {
        hid_t ds;
        const char *name;
        double *out[3];
    } vec[2] = {{t->pos, TRAJ "/position/value", {f->x, f->y, f->z}}, {t->vel, TRAJ "/velocity/value", {f->vx, f->vy, f->vz}}};
    for (int v = 0; v < 2; v++) {
        if (read_row(vec[v].ds, k, per, t->buf) != 0)
            return vb_err_set(err, VB_ERR_INPUT, "%s: cannot read frame %zu (the file is damaged)", vec[v].name, k);
        if (!all_finite(t->buf, n * dim, &bad))
            return vb_err_set(err, VB_ERR_INPUT, "%s: frame %zu, grain %zu, component %zu is %g, expected a finite number",
                              vec[v].name, k, bad / dim, bad % dim, t->buf[bad]);
        double inv = 1.0 / t->scale[v];
        for (size_t i = 0; i < n; i++)
            for (size_t d = 0; d < dim; d++) vec[v].out[d][i] = t->buf[i * dim + d] * inv;
        if (dim == 2 || t->planar) memset(vec[v].out[2], 0, n * sizeof(double));
    }
    struct {
        hid_t ds;
        const char *name;
        double *out;
    } sc[2] = {{t->since, TRAJ "/time_since_collision/value", f->since}, {t->phase, TRAJ "/phase/value", f->phase}};
    int phase_undefined = 0;
    for (int v = 0; v < 2; v++) {
        if (sc[v].ds < 0) continue;
        if (read_row(sc[v].ds, k, n, sc[v].out) != 0)
            return vb_err_set(err, VB_ERR_INPUT, "%s: cannot read frame %zu (the file is damaged)", sc[v].name, k);
        /* phases are NaN (every grain) in the frames before they are measured: drawn as "not
         * defined yet" */
        if (v == 1 && n && isnan(sc[v].out[0])) {
            size_t i = 0;
            while (i < n && isnan(sc[v].out[i])) i++;
            if (i == n) {
                phase_undefined = 1;
                continue;
            }
        }
        /* a time since the last collision is +inf for a grain that never collided */
        for (size_t i = 0; i < n; i++)
            if (isnan(sc[v].out[i]) || (v == 1 && !isfinite(sc[v].out[i])))
                return vb_err_set(err, VB_ERR_INPUT, "%s: frame %zu, grain %zu is %g, expected a%s number", sc[v].name, k,
                                  i, sc[v].out[i], v == 1 ? " finite" : "");
    }
    if (t->since >= 0 && t->scale[2] != 1.0)
        for (size_t i = 0; i < n; i++) f->since[i] /= t->scale[2];
    f->kind = dim == 3 && !t->planar ? VB_FRAME_DEM : VB_FRAME_CG;
    f->n = n;
    f->t = t->times[k];
    f->lx = t->edges[0];
    f->ly = t->edges[1];
    f->h = f->kind == VB_FRAME_DEM ? t->edges[2] : 0.0;
    f->has_since = t->since >= 0;
    f->has_phase = t->phase >= 0 && !phase_undefined;
    f->z_floor = 0.0;
    if (t->zfloor >= 0) {
        double z = 0;
        if (read_row(t->zfloor, k, 1, &z) != 0)
            return vb_err_set(err, VB_ERR_INPUT, "/observables/z_floor/value: cannot read frame %zu (the file is damaged)", k);
        if (!isfinite(z))
            return vb_err_set(err, VB_ERR_INPUT, "/observables/z_floor/value: frame %zu is %g, expected a finite number", k, z);
        f->z_floor = z / t->scale[0];
    }
    return VB_OK;
}

void vb_traj_close(vb_traj *t) {
    hid_t *ids[5] = {&t->pos, &t->vel, &t->since, &t->phase, &t->zfloor};
    for (int i = 0; i < 5; i++) {
        if (*ids[i] >= 0) H5Dclose(*ids[i]);
        *ids[i] = -1;
    }
    free(t->times);
    free(t->buf);
    t->times = t->buf = NULL;
}

/* ---- checkpoints ------------------------------------------------------------------------ */

/* The format of the checksummed stream; a change of it changes this tag. */
#define CK_TAG "vibro checkpoint crc32 v2"

static uLong crc_part(uLong c, const void *p, size_t n) {
    uint64_t len = n;
    c = crc32(c, (const Bytef *)&len, sizeof len);
    const unsigned char *q = p;
    while (n) { /* zlib's crc32 takes uInt lengths */
        uInt k = n > (1u << 30) ? (1u << 30) : (uInt)n;
        c = crc32(c, q, k);
        q += k;
        n -= k;
    }
    return c;
}

uint32_t vb_ck_crc32(const vb_bytes *eng, const vb_bytes *rec, const char *text, double t, const char *at) {
    uLong c = crc32(0L, Z_NULL, 0);
    c = crc_part(c, CK_TAG, strlen(CK_TAG));
    /* the snapshot parts in canonical form (fields in name order); a stream that has none (it
     * is malformed or out of memory) enters as it is */
    const vb_bytes *parts[2] = {eng, rec};
    for (int k = 0; k < 2; k++) {
        vb_bytes cf = {0};
        if (vb_snap_canonical(parts[k], &cf) == 0) c = crc_part(c, cf.p, cf.n);
        else c = crc_part(c, parts[k]->p, parts[k]->n);
        vb_bytes_free(&cf);
    }
    c = crc_part(c, text, strlen(text));
    c = crc_part(c, &t, sizeof t);
    c = crc_part(c, at, strlen(at));
    return (uint32_t)c;
}

int vb_ck_read(hid_t file, vb_checkpoint *ck, vb_err *err) {
    quiet();
    memset(ck, 0, sizeof *ck);
    int r = vb_h5r_string(file, "/scene/text", &ck->text, err);
    if (r) {
        if (r > 0) vb_err_set(err, VB_ERR_INPUT, "no /scene/text (not a vibro results file)");
        goto fail;
    }
    if (!vb_h5r_exists(file, "/checkpoint")) {
        vb_err_set(err, VB_ERR_INPUT,
                   "no /checkpoint in it (a run writes one when it is interrupted, or at its end with "
                   "output.checkpoint = true)");
        goto fail;
    }
    /* the layout's version (absent: a checkpoint written before it was versioned, layout 1) */
    {
        uint64_t fv = 1;
        r = vb_h5r_attr_u64(file, "/checkpoint", "format_version", &fv, err);
        if (r < 0) goto fail;
        if (fv != VB_CK_FORMAT_VERSION) {
            char *by = NULL;
            vb_err e2;
            vb_h5r_attr_string(file, "/checkpoint", "vibro_version", &by, &e2);
            vb_err_set(err, VB_ERR_INPUT,
                       "/checkpoint format_version = %llu (written by vibro %s): this vibro %s reads format version %d "
                       "only; resume it with the vibro that wrote it, or start a new run from its /state with "
                       "--set run.init=FILE (the same grains, not bit for bit the same run)",
                       (unsigned long long)fv, by ? by : "unknown", VB_VERSION_STRING, VB_CK_FORMAT_VERSION);
            free(by);
            goto fail;
        }
    }
    static const char *parts[2] = {"/checkpoint/engine", "/checkpoint/record"};
    vb_bytes *bs[2] = {&ck->eng, &ck->rec};
    for (int k = 0; k < 2; k++) {
        r = vb_h5r_snap(file, parts[k], bs[k], err);
        if (r > 0) vb_err_set(err, VB_ERR_INPUT, "%s is missing (a checkpoint has engine and record)", parts[k]);
        if (r) goto fail;
    }
    r = vb_h5r_attr_double(file, "/checkpoint", "t", &ck->t, err);
    if (r > 0) vb_err_set(err, VB_ERR_INPUT, "/checkpoint attribute t is missing (the engine time)");
    if (r) goto fail;
    if (!isfinite(ck->t) || ck->t < 0) {
        vb_err_set(err, VB_ERR_INPUT, "/checkpoint attribute t = %g, expected a finite time >= 0", ck->t);
        goto fail;
    }
    r = vb_h5r_attr_string(file, "/checkpoint", "at", &ck->at, err);
    if (r > 0) vb_err_set(err, VB_ERR_INPUT, "/checkpoint attribute at is missing");
    if (r) goto fail;
    uint64_t stored = 0;
    r = vb_h5r_attr_u64(file, "/checkpoint", "crc32", &stored, err);
    if (r > 0)
        vb_err_set(err, VB_ERR_INPUT,
                   "/checkpoint has no checksum (attribute crc32): written by a vibro before checkpoints carried one, "
                   "it cannot be told from a damaged one; run the scene again");
    if (r) goto fail;
    uint32_t got = vb_ck_crc32(&ck->eng, &ck->rec, ck->text, ck->t, ck->at);
    if (stored != got) {
        vb_err_set(err, VB_ERR_INPUT,
                   "/checkpoint fails its checksum (stored crc32 %llu, computed %lu over /scene/text, "
                   "/checkpoint/engine, /checkpoint/record, t and at): the file was damaged or edited",
                   (unsigned long long)stored, (unsigned long)got);
        goto fail;
    }
    return VB_OK;
fail:
    vb_ck_free(ck);
    return err->code ? err->code : VB_ERR_INPUT;
}

void vb_ck_free(vb_checkpoint *ck) {
    free(ck->text);
    free(ck->at);
    vb_bytes_free(&ck->eng);
    vb_bytes_free(&ck->rec);
    memset(ck, 0, sizeof *ck);
}
