/* Snapshot fields: named, typed arrays in a fixed little-endian encoding (see vibro/common.h), so
 * that a snapshot written by one build (compiler, options, sizeof(long), byte order) is read by
 * any other. Engines describe their state field by field; nothing here depends on the layout of
 * their structs. */
#include "vibro/common.h"

#include <float.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

_Static_assert(sizeof(double) == 8 && DBL_MANT_DIG == 53, "doubles are IEEE-754 binary64");
_Static_assert(sizeof(int) == 4, "int is 32 bits");

static const size_t TYPE_SIZE[VB_SNAP_NTYPES] = {8, 8, 8, 4, 2, 1};
static const char *const TYPE_NAME[VB_SNAP_NTYPES] = {"f64", "i64", "u64", "i32", "u16", "u8"};

size_t vb_snap_type_size(int type) { return type >= 0 && type < VB_SNAP_NTYPES ? TYPE_SIZE[type] : 0; }

const char *vb_snap_type_name(int type) { return type >= 0 && type < VB_SNAP_NTYPES ? TYPE_NAME[type] : "unknown"; }

/* The field type of a C type. */
static int file_type(vb_ctype c) {
    switch (c) {
    case VB_C_DOUBLE: return VB_SNAP_F64;
    case VB_C_LONG:
    case VB_C_I64: return VB_SNAP_I64;
    case VB_C_ULONG:
    case VB_C_U32:
    case VB_C_U64:
    case VB_C_SIZE: return VB_SNAP_U64;
    case VB_C_INT:
    case VB_C_I16:
    case VB_C_I32: return VB_SNAP_I32;
    case VB_C_U16: return VB_SNAP_U16;
    case VB_C_U8: return VB_SNAP_U8;
    }
    return -1;
}

static size_t ctype_size(vb_ctype c) {
    switch (c) {
    case VB_C_DOUBLE: return sizeof(double);
    case VB_C_LONG: return sizeof(long);
    case VB_C_ULONG: return sizeof(unsigned long);
    case VB_C_INT: return sizeof(int);
    case VB_C_I16: return sizeof(int16_t);
    case VB_C_U16: return sizeof(uint16_t);
    case VB_C_I32: return sizeof(int32_t);
    case VB_C_U32: return sizeof(uint32_t);
    case VB_C_I64: return sizeof(int64_t);
    case VB_C_U64: return sizeof(uint64_t);
    case VB_C_SIZE: return sizeof(size_t);
    case VB_C_U8: return 1;
    }
    return 0;
}

/* Names are what an HDF5 link name may hold without quoting: letters, digits, '_' and '.'. */
static int name_ok(const char *s, size_t len) {
    if (len < 1 || len > VB_SNAP_NAME_MAX) return 0;
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)s[i];
        if (!((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '.'))
            return 0;
    }
    return 1;
}

static void put_le(unsigned char *q, uint64_t v, size_t size) {
    for (size_t i = 0; i < size; i++) q[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_le(const unsigned char *q, size_t size) {
    uint64_t v = 0;
    for (size_t i = 0; i < size; i++) v |= (uint64_t)q[i] << (8 * i);
    return v;
}

/* Room for need more bytes at the end of b (NULL when out of memory; b->fail is then set). */
static unsigned char *grow(vb_bytes *b, size_t need) {
    if (b->fail) return NULL;
    if (need > SIZE_MAX - b->n) {
        b->fail = 1;
        return NULL;
    }
    if (b->n + need > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->n + need) cap = cap > SIZE_MAX / 2 ? b->n + need : cap * 2;
        unsigned char *q = realloc(b->p, cap);
        if (!q) {
            b->fail = 1;
            return NULL;
        }
        b->p = q;
        b->cap = cap;
    }
    unsigned char *q = b->p + b->n;
    b->n += need;
    return q;
}

/* The header of a field; returns where its n elements of size es go (NULL: failed). */
static unsigned char *put_header(vb_bytes *b, const char *name, int type, uint64_t n) {
    size_t len = strlen(name), es = vb_snap_type_size(type);
    if (!name_ok(name, len) || !es || n > (SIZE_MAX - 80) / es) {
        b->fail = 1;
        return NULL;
    }
    unsigned char *q = grow(b, 1 + len + 1 + 8 + (size_t)n * es);
    if (!q) return NULL;
    q[0] = (unsigned char)len;
    memcpy(q + 1, name, len);
    q[1 + len] = (unsigned char)type;
    put_le(q + 2 + len, n, 8);
    return q + 10 + len;
}

void vb_snap_put(vb_bytes *b, const char *name, vb_ctype c, const void *base, size_t stride, size_t n) {
    int type = file_type(c);
    unsigned char *q = put_header(b, name, type, n);
    if (!q) return;
    const size_t es = TYPE_SIZE[type];
    const unsigned char *p = base;
    for (size_t k = 0; k < n; k++, p += stride, q += es) {
        uint64_t v = 0;
        switch (c) {
        case VB_C_DOUBLE: memcpy(&v, p, 8); break;
        case VB_C_LONG: { long x; memcpy(&x, p, sizeof x); v = (uint64_t)(int64_t)x; break; }
        case VB_C_ULONG: { unsigned long x; memcpy(&x, p, sizeof x); v = x; break; }
        case VB_C_INT: { int x; memcpy(&x, p, sizeof x); v = (uint64_t)(int64_t)x; break; }
        case VB_C_I16: { int16_t x; memcpy(&x, p, sizeof x); v = (uint64_t)(int64_t)x; break; }
        case VB_C_U16: { uint16_t x; memcpy(&x, p, sizeof x); v = x; break; }
        case VB_C_I32: { int32_t x; memcpy(&x, p, sizeof x); v = (uint64_t)(int64_t)x; break; }
        case VB_C_U32: { uint32_t x; memcpy(&x, p, sizeof x); v = x; break; }
        case VB_C_I64: { int64_t x; memcpy(&x, p, sizeof x); v = (uint64_t)x; break; }
        case VB_C_U64: memcpy(&v, p, 8); break;
        case VB_C_SIZE: { size_t x; memcpy(&x, p, sizeof x); v = x; break; }
        case VB_C_U8: v = *p; break;
        }
        put_le(q, v, es);
    }
}

int vb_snap_next(const vb_bytes *b, size_t *pos, vb_snap_item *it) {
    size_t at = *pos;
    if (at >= b->n) return 0;
    size_t len = b->p[at], left = b->n - at;
    if (left < 1 + len + 9 || !name_ok((const char *)b->p + at + 1, len)) return -1;
    memcpy(it->name, b->p + at + 1, len);
    it->name[len] = '\0';
    it->type = b->p[at + 1 + len];
    size_t es = vb_snap_type_size(it->type);
    if (!es) return -1;
    it->n = get_le(b->p + at + 2 + len, 8);
    left -= 10 + len;
    if (it->n > left / es) return -1;
    it->data = b->p + at + 10 + len;
    *pos = at + 10 + len + (size_t)it->n * es;
    return 1;
}

/* The field called name (1), or 0 when absent or the stream is malformed before it. */
static int find(const vb_bytes *b, const char *name, vb_snap_item *it) {
    size_t pos = 0;
    while (vb_snap_next(b, &pos, it) == 1)
        if (!strcmp(it->name, name)) return 1;
    return 0;
}

int vb_snap_count(const vb_bytes *b, const char *name, uint64_t *n) {
    vb_snap_item it;
    if (!find(b, name, &it)) return -1;
    *n = it.n;
    return 0;
}

int vb_snap_has(const vb_bytes *b, const char *name, vb_ctype c, uint64_t n) {
    vb_snap_item it;
    return find(b, name, &it) && it.type == file_type(c) && it.n == n;
}

int vb_snap_get(const vb_bytes *b, const char *name, vb_ctype c, void *base, size_t stride, size_t n) {
    vb_snap_item it;
    int type = file_type(c);
    if (!find(b, name, &it) || it.type != type || it.n != (uint64_t)n) return -1;
    const size_t es = TYPE_SIZE[type];
    const unsigned char *q = it.data;
    unsigned char *p = base;
    for (size_t k = 0; k < n; k++, p += stride, q += es) {
        uint64_t v = get_le(q, es);
        /* sign-extend the signed types */
        int64_t s = type == VB_SNAP_I32 ? (int64_t)(int32_t)(uint32_t)v : (int64_t)v;
        switch (c) {
        case VB_C_DOUBLE: memcpy(p, &v, 8); break;
        case VB_C_LONG: {
            if (s < LONG_MIN || s > LONG_MAX) return -1;
            long x = (long)s;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_ULONG: {
            if (v > ULONG_MAX) return -1;
            unsigned long x = (unsigned long)v;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_INT: {
            int x = (int)s;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_I16: {
            if (s < INT16_MIN || s > INT16_MAX) return -1;
            int16_t x = (int16_t)s;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_U16: {
            uint16_t x = (uint16_t)v;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_I32: {
            int32_t x = (int32_t)s;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_U32: {
            if (v > UINT32_MAX) return -1;
            uint32_t x = (uint32_t)v;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_I64: memcpy(p, &s, 8); break;
        case VB_C_U64: memcpy(p, &v, 8); break;
        case VB_C_SIZE: {
            if (v > SIZE_MAX) return -1;
            size_t x = (size_t)v;
            memcpy(p, &x, sizeof x);
            break;
        }
        case VB_C_U8: *p = (unsigned char)v; break;
        }
    }
    return 0;
}

int vb_snap_put_raw(vb_bytes *b, const char *name, int type, const void *le, uint64_t n) {
    unsigned char *q = put_header(b, name, type, n);
    if (!q) return -1;
    if (n) memcpy(q, le, (size_t)n * TYPE_SIZE[type]);
    return 0;
}

typedef struct span {
    const char *name;
    size_t at, len;
} span;

static int by_name(const void *a, const void *b) { return strcmp(((const span *)a)->name, ((const span *)b)->name); }

int vb_snap_canonical(const vb_bytes *in, vb_bytes *out) {
    size_t cap = 64, m = 0, pos = 0;
    span *s = malloc(cap * sizeof *s);
    vb_snap_item it;
    int oom = !s;
    while (!oom && vb_snap_next(in, &pos, &it) == 1) {
        if (m == cap) {
            span *t = realloc(s, 2 * cap * sizeof *s);
            if (!t) {
                oom = 1;
                break;
            }
            s = t;
            cap *= 2;
        }
        size_t at = (size_t)((it.data - in->p) - 10) - strlen(it.name);
        s[m++] = (span){(const char *)in->p + at + 1, at, pos - at};
    }
    int rc = -1;
    if (!oom && pos == in->n) {
        /* names are not NUL-terminated in the stream: sort copies */
        char (*names)[VB_SNAP_NAME_MAX + 1] = m ? malloc(m * sizeof *names) : NULL;
        if (!m || names) {
            for (size_t k = 0; k < m; k++) {
                size_t len = in->p[s[k].at];
                memcpy(names[k], s[k].name, len);
                names[k][len] = '\0';
                s[k].name = names[k];
            }
            qsort(s, m, sizeof *s, by_name);
            rc = 0;
            for (size_t k = 1; k < m && rc == 0; k++)
                if (!strcmp(s[k - 1].name, s[k].name)) rc = -1;
            for (size_t k = 0; k < m && rc == 0; k++) rc = vb_bytes_put(out, in->p + s[k].at, s[k].len);
            free(names);
        }
    }
    free(s);
    return rc;
}

/* prefix.name into buf (name alone for an empty prefix). */
static const char *full_name(char *buf, size_t len, const char *prefix, const char *name) {
    if (prefix && prefix[0]) snprintf(buf, len, "%s.%s", prefix, name);
    else snprintf(buf, len, "%s", name);
    return buf;
}

void vb_snap_put_struct(vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, const void *s) {
    char nm[2 * VB_SNAP_NAME_MAX];
    for (size_t k = 0; k < nf; k++)
        vb_snap_put(b, full_name(nm, sizeof nm, prefix, f[k].name), f[k].c, (const char *)s + f[k].off, ctype_size(f[k].c),
                    f[k].n);
}

int vb_snap_get_struct(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, void *s,
                       const char **missing) {
    char nm[2 * VB_SNAP_NAME_MAX];
    for (size_t k = 0; k < nf; k++)
        if (vb_snap_get(b, full_name(nm, sizeof nm, prefix, f[k].name), f[k].c, (char *)s + f[k].off, ctype_size(f[k].c),
                        f[k].n) != 0) {
            if (missing) *missing = f[k].name;
            return -1;
        }
    return 0;
}

void vb_snap_put_columns(vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, const void *base,
                         size_t stride, size_t n) {
    char nm[2 * VB_SNAP_NAME_MAX];
    for (size_t k = 0; k < nf; k++)
        vb_snap_put(b, full_name(nm, sizeof nm, prefix, f[k].name), f[k].c, (const char *)base + f[k].off, stride, n);
}

int vb_snap_get_columns(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, void *base,
                        size_t stride, size_t n, const char **missing) {
    char nm[2 * VB_SNAP_NAME_MAX];
    for (size_t k = 0; k < nf; k++)
        if (vb_snap_get(b, full_name(nm, sizeof nm, prefix, f[k].name), f[k].c, (char *)base + f[k].off, stride, n) != 0) {
            if (missing) *missing = f[k].name;
            return -1;
        }
    return 0;
}

int vb_snap_has_columns(const vb_bytes *b, const char *prefix, const vb_snap_field *f, size_t nf, uint64_t n,
                        const char **missing) {
    char nm[2 * VB_SNAP_NAME_MAX];
    for (size_t k = 0; k < nf; k++)
        if (!vb_snap_has(b, full_name(nm, sizeof nm, prefix, f[k].name), f[k].c, n)) {
            if (missing) *missing = f[k].name;
            return 0;
        }
    return 1;
}
