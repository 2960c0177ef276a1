/* Build an in-memory HDF5 file from a fuzz recipe (see h5recipe.h). */
#include "h5recipe.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct reader {
    const uint8_t *p;
    size_t n, pos;
} reader;

static int get(reader *r, void *out, size_t k) {
    if (k > r->n - r->pos) return -1;
    memcpy(out, r->p + r->pos, k);
    r->pos += k;
    return 0;
}

static int get_str(reader *r, char *out, size_t cap, int absolute) {
    uint16_t k;
    if (get(r, &k, sizeof k)) return -1;
    size_t avail = r->n - r->pos, len = k < avail ? k : avail;
    size_t m = len < cap - 2 ? len : cap - 2;
    size_t j = 0;
    if (absolute && (m == 0 || r->p[r->pos] != '/')) out[j++] = '/';
    memcpy(out + j, r->p + r->pos, m);
    out[j + m] = '\0';
    r->pos += len;
    return 0;
}

static hid_t type_of(unsigned code, size_t data_len) {
    switch (code % 10) {
    case 0: return H5Tcopy(H5T_NATIVE_DOUBLE);
    case 1: return H5Tcopy(H5T_NATIVE_FLOAT);
    case 2: return H5Tcopy(H5T_NATIVE_LLONG);
    case 3: return H5Tcopy(H5T_NATIVE_INT);
    case 4: return H5Tcopy(H5T_NATIVE_UCHAR);
    case 5: return H5Tcopy(H5T_NATIVE_SCHAR);
    case 6: return H5Tcopy(H5T_NATIVE_UINT64);
    case 7: {
        hid_t t = H5Tcopy(H5T_C_S1);
        H5Tset_size(t, H5T_VARIABLE);
        H5Tset_cset(t, H5T_CSET_UTF8);
        return t;
    }
    case 8: {
        hid_t t = H5Tcopy(H5T_C_S1);
        H5Tset_size(t, data_len ? data_len : 1);
        return t;
    }
    default: return H5Tcopy(H5T_NATIVE_USHORT);
    }
}

/* Parent groups of path, created as needed. */
static hid_t lcpl(void) {
    hid_t p = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(p, 1);
    return p;
}

/* Write one element buffer for the type: numbers from data, strings as data itself. */
static void *fill(hid_t t, unsigned code, size_t nelem, const uint8_t *data, size_t len, char **str) {
    size_t es = H5Tget_size(t);
    if (code % 10 == 7) {
        *str = malloc(len + 1);
        if (!*str) return NULL;
        memcpy(*str, data, len);
        (*str)[len] = '\0';
        char **v = malloc(nelem * sizeof *v);
        if (v)
            for (size_t i = 0; i < nelem; i++) v[i] = *str;
        return v;
    }
    uint8_t *b = calloc(nelem ? nelem : 1, es);
    if (!b) return NULL;
    if (code % 10 == 8) {
        for (size_t i = 0; i < nelem; i++) memcpy(b + i * es, data, len < es ? len : es);
    } else {
        memcpy(b, data, len < nelem * es ? len : nelem * es);
    }
    return b;
}

hid_t recipe_build(const uint8_t *data, size_t n, unsigned *flags) {
    static unsigned long serial = 0;
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    /* HDF5 frees through its own free lists only blocks up to 64 KiB per list by default, so each
     * file's metadata cache (one 0.5 MiB block) went back to the allocator and came back as a fresh
     * mapping (page faults; under AddressSanitizer 30-40 % of an input's CPU). Keeping up to 8 MiB per
     * list reuses it. Only HDF5's own blocks are reused: vibro's allocations stay in the sanitizer's. */
    if (serial == 0) H5set_free_list_limits(64 << 20, 8 << 20, 64 << 20, 8 << 20, 64 << 20, 8 << 20);
    *flags = n ? data[0] : 0;
    hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    H5Pset_fapl_core(fapl, 1 << 12, 0); /* in memory, never written to disk */
    /* small caches: every input makes a new file, and large fresh allocations cost page faults */
    H5Pset_cache(fapl, 0, 101, 1 << 16, 0.75);
    char name[64];
    snprintf(name, sizeof name, "fuzz-%lu.h5", serial++);
    hid_t f = H5Fcreate(name, H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    H5Pclose(fapl);
    if (f < 0) return -1;
    reader r = {data, n, n ? 1 : 0};
    hid_t p = lcpl(); /* (one for the whole file: creating and closing property lists per record
                       * was a tenth of an input's time) */
    for (int rec = 0; rec < 256 && r.pos < r.n; rec++) {
        uint8_t hdr[4];
        char path[256], aname[128] = {0};
        if (get(&r, hdr, 4) || get_str(&r, path, sizeof path, 1)) break;
        unsigned op = hdr[0] % 4, code = hdr[1], rank = hdr[2] % 4, store = hdr[3];
        if (op == 1 && get_str(&r, aname, sizeof aname, 0)) break;
        hsize_t dims[3] = {1, 1, 1};
        unsigned long long nelem = 1;
        int ok = 1;
        for (unsigned i = 0; i < rank; i++) {
            uint32_t d;
            if (get(&r, &d, sizeof d)) ok = 0;
            dims[i] = d;
            nelem *= d;
        }
        uint32_t len = 0;
        if (!ok || get(&r, &len, sizeof len)) break;
        if (len > r.n - r.pos) len = (uint32_t)(r.n - r.pos);
        const uint8_t *payload = r.p + r.pos;
        r.pos += len;
        /* the root can carry attributes but is no new group, dataset or link: HDF5 refuses those
         * (skipped here: each refusal built an error stack, a third of an input's time) */
        if (op != 1 && !strcmp(path, "/")) continue;
        if (op == 2) {
            hid_t g = H5Gcreate2(f, path, p, H5P_DEFAULT, H5P_DEFAULT);
            if (g >= 0) H5Gclose(g);
            continue;
        }
        if (op == 3) {
            char target[256];
            size_t m = len < sizeof target - 1 ? len : sizeof target - 1;
            memcpy(target, payload, m);
            target[m] = '\0';
            H5Lcreate_soft(target, f, path, p, H5P_DEFAULT);
            continue;
        }
        int unwritten = (store & 4) != 0;
        if (!unwritten && nelem > RECIPE_MAX_WRITTEN) continue;
        hid_t t = type_of(code, len);
        /* bytes a write costs: a variable-length string stores its data once per element */
        size_t es = code % 10 == 7 ? (size_t)len + 1 + sizeof(char *) : H5Tget_size(t);
        int too_big = nelem > RECIPE_MAX_BYTES / (es ? es : 1);
        if (too_big && (!unwritten || op == 1)) {
            H5Tclose(t);
            continue;
        }
        hid_t s = rank ? H5Screate_simple((int)rank, dims, NULL) : H5Screate(H5S_SCALAR);
        hid_t obj = -1;
        int is_attr = op == 1;
        if (is_attr) {
            if (nelem <= 4096) { /* attributes live in the object header: keep them small */
                hid_t o = H5Oopen(f, path, H5P_DEFAULT);
                if (o < 0) /* attach to a new group at path */
                    o = H5Gcreate2(f, path, p, H5P_DEFAULT, H5P_DEFAULT);
                if (o >= 0) {
                    if (H5Aexists(o, aname) > 0) H5Adelete(o, aname);
                    obj = H5Acreate2(o, aname, t, s, H5P_DEFAULT, H5P_DEFAULT);
                    H5Oclose(o);
                }
            }
        } else {
            hid_t dcpl = H5P_DEFAULT;
            if ((store & 1) && rank && nelem) {
                /* chunks of up to 64 per dimension, 4096 for a one-dimensional dataset (64-element
                 * chunks of a snapshot's bytes made hundreds of chunks, most of an input's time) */
                hsize_t ch[3], cap = rank == 1 ? 4096 : 64;
                for (unsigned i = 0; i < rank; i++) ch[i] = dims[i] > cap ? cap : (dims[i] ? dims[i] : 1);
                dcpl = H5Pcreate(H5P_DATASET_CREATE);
                H5Pset_chunk(dcpl, (int)rank, ch);
                /* deflating is the harness's own cost: only small datasets (a campaign input of
                 * 2^20 deflated doubles took 0.6 s) */
                if ((store & 2) && nelem <= RECIPE_MAX_DEFLATED) H5Pset_deflate(dcpl, 1);
            }
            if (H5Lexists(f, path, H5P_DEFAULT) > 0) H5Ldelete(f, path, H5P_DEFAULT);
            obj = H5Dcreate2(f, path, t, s, p, dcpl, H5P_DEFAULT);
            if (dcpl != H5P_DEFAULT) H5Pclose(dcpl);
        }
        if (obj >= 0 && (!unwritten || is_attr) && nelem <= RECIPE_MAX_WRITTEN) {
            char *str = NULL;
            void *buf = fill(t, code, (size_t)nelem, payload, len, &str);
            if (buf) {
                if (is_attr) H5Awrite(obj, t, buf);
                else H5Dwrite(obj, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
            }
            free(buf);
            free(str);
        }
        if (obj >= 0) {
            if (is_attr) H5Aclose(obj);
            else H5Dclose(obj);
        }
        H5Sclose(s);
        H5Tclose(t);
    }
    H5Pclose(p);
    return f;
}
