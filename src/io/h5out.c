/* vibro HDF5 output: atomic files (temporary name, rename on commit), the resolved scene,
 * time series, result attributes, tables, and H5MD 1.1 trajectories. */
#include "vibro/h5out.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

struct vb_h5 {
    hid_t file;
    char final_path[1024];
    char tmp_path[1100];
    int replace;   /* the commit may replace an existing file (--force) */
    /* H5MD trajectory state */
    int traj_open;
    int traj_dim;
    size_t traj_n;
    hsize_t traj_frames;
    hid_t ds_step[8], ds_time[8], ds_value[8];
    int ntraj; /* number of time-dependent elements in use */
    /* H5MD settings from the scene (output.author, output.h5md_units, output.h5md_3d) */
    char author[128];
    int si, md, flat3d, dem_phase; /* si: physical units (si or md); md: nm, ps, kJ mol-1, u */
    double sigma_si, f_si, m_si;   /* dem: grain diameter (m), drive frequency (Hz), grain mass (kg) */
    double scale[3], scale_energy; /* written = reduced x scale: length, velocity, time; energy */
    struct qty_s { const char *reduced, *si; double scale; } q_time;
    double edges[3];
    long *img;                     /* periodic image counts [N][3] */
    double *prev;                  /* previous frame's wrapped positions [N][3] */
    int img_warned;
};

enum { TRAJ_POS, TRAJ_VEL, TRAJ_SINCE, TRAJ_PHASE, TRAJ_ZFLOOR, TRAJ_T, TRAJ_IMAGE, TRAJ_BOX, TRAJ_SLOTS };

/* HDF5 (1.10) crashes in its exit handler (H5F__close_cb, from H5_term_library) on a file whose
 * H5Fclose failed, e.g. on a full disk: the library gets no exit handler (every file is closed
 * explicitly; the memory goes with the process). Before any other HDF5 call, hence a constructor. */
__attribute__((constructor)) static void hdf5_no_exit_handler(void) { H5dont_atexit(); }

static void silence_hdf5(void) {
    static int done = 0;
    if (!done) {
        H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
        done = 1;
    }
}

int vb_h5_check_path(const char *path, int force, vb_err *err) {
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return vb_err_set(err, VB_ERR_INPUT, "%s: is a directory; an output must be a file name (also with --force)", path);
    if (stat(path, &st) == 0 && !force)
        return vb_err_set(err, VB_ERR_INPUT, "%s: output exists; use --force to overwrite it", path);
    char dir[1024];
    snprintf(dir, sizeof dir, "%s", path);
    char *slash = strrchr(dir, '/');
    if (slash) {
        if (slash == dir) slash[1] = '\0';
        else *slash = '\0';
        if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
            return vb_err_set(err, VB_ERR_INPUT, "%s: directory %s does not exist", path, dir);
        if (access(dir, W_OK) != 0)
            return vb_err_set(err, VB_ERR_INPUT, "%s: directory %s is not writable", path, dir);
    }
    return VB_OK;
}

static hid_t lcpl(void) {
    hid_t p = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(p, 1);
    return p;
}

/* Open a group, creating it (and its parents) if missing. */
static hid_t open_group(hid_t file, const char *path) {
    if (!strcmp(path, "/") || !path[0]) return H5Gopen2(file, "/", H5P_DEFAULT);
    htri_t ex = H5Lexists(file, path, H5P_DEFAULT);
    if (ex > 0) return H5Oopen(file, path, H5P_DEFAULT);
    /* H5Lexists fails when an intermediate group is missing: create the whole path */
    hid_t p = lcpl();
    hid_t g = H5Gcreate2(file, path, p, H5P_DEFAULT, H5P_DEFAULT);
    H5Pclose(p);
    return g;
}

static int attr_string_id(hid_t obj, const char *name, const char *v) {
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, H5T_VARIABLE);
    H5Tset_cset(t, H5T_CSET_UTF8);
    hid_t s = H5Screate(H5S_SCALAR);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    hid_t a = H5Acreate2(obj, name, t, s, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = a < 0 ? -1 : H5Awrite(a, t, &v);
    if (a >= 0) H5Aclose(a);
    H5Sclose(s);
    H5Tclose(t);
    return r < 0 ? -1 : 0;
}

static int attr_double_id(hid_t obj, const char *name, double v) {
    hid_t s = H5Screate(H5S_SCALAR);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    hid_t a = H5Acreate2(obj, name, H5T_NATIVE_DOUBLE, s, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = a < 0 ? -1 : H5Awrite(a, H5T_NATIVE_DOUBLE, &v);
    if (a >= 0) H5Aclose(a);
    H5Sclose(s);
    return r < 0 ? -1 : 0;
}

static int attr_long_id(hid_t obj, const char *name, long v) {
    hid_t s = H5Screate(H5S_SCALAR);
    long long w = v;
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    hid_t a = H5Acreate2(obj, name, H5T_NATIVE_LLONG, s, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = a < 0 ? -1 : H5Awrite(a, H5T_NATIVE_LLONG, &w);
    if (a >= 0) H5Aclose(a);
    H5Sclose(s);
    return r < 0 ? -1 : 0;
}

typedef struct { hid_t g; int fail; } visit_ctx;

static void scene_attr(const char *key, int is_number, double num, const char *str, const char *unit, void *user) {
    visit_ctx *c = user;
    if (is_number) {
        if (attr_double_id(c->g, key, num) < 0) c->fail = 1;
    } else if (attr_string_id(c->g, key, str) < 0) {
        c->fail = 1;
    }
    if (unit && strcmp(unit, "-") != 0) {
        char uk[300];
        snprintf(uk, sizeof uk, "%s.unit", key);
        if (attr_string_id(c->g, uk, unit) < 0) c->fail = 1;
    }
}

static int write_scene(vb_h5 *h, const vb_scene *sc) {
    hid_t root = H5Gopen2(h->file, "/", H5P_DEFAULT);
    int fail = 0;
    fail |= attr_string_id(root, "vibro_version", VB_VERSION_STRING);
    fail |= attr_string_id(root, "engine", vb_engine_name(sc->engine));
    fail |= attr_string_id(root, "created_by", "vibro " VB_VERSION_STRING);
    fail |= attr_string_id(root, "layout", "vibro-1: /scene /timeseries /results /tables; H5MD 1.1 in /h5md /particles");
    H5Gclose(root);
    hid_t g = open_group(h->file, "/scene");
    if (g < 0) return -1;
    visit_ctx c = {g, 0};
    vb_scene_visit(sc, scene_attr, &c);
    fail |= c.fail;
    fail |= attr_string_id(g, "engine", vb_engine_name(sc->engine));
    fail |= attr_string_id(g, "vibro_version", VB_VERSION_STRING);
    fail |= attr_long_id(g, "seed", vb_scene_seed(sc));
    fail |= attr_string_id(g, "source", sc->source);
    char *text = vb_scene_to_string(sc);
    if (text) {
        hid_t t = H5Tcopy(H5T_C_S1);
        H5Tset_size(t, H5T_VARIABLE);
        H5Tset_cset(t, H5T_CSET_UTF8);
        hid_t s = H5Screate(H5S_SCALAR);
        hid_t d = H5Dcreate2(g, "text", t, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        if (d < 0 || H5Dwrite(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, &text) < 0) fail = 1;
        if (d >= 0) H5Dclose(d);
        H5Sclose(s);
        H5Tclose(t);
        free(text);
    } else {
        fail = 1;
    }
    H5Gclose(g);
    return fail ? -1 : 0;
}

vb_h5 *vb_h5_create(const char *path, int force, const vb_scene *scene, vb_err *err) {
    silence_hdf5();
    if (vb_h5_check_path(path, force, err) != VB_OK) return NULL;
    vb_h5 *h = calloc(1, sizeof *h);
    if (!h) {
        vb_err_set(err, VB_ERR_RUNTIME, "%s: out of memory", path);
        return NULL;
    }
    snprintf(h->final_path, sizeof h->final_path, "%s", path);
    snprintf(h->tmp_path, sizeof h->tmp_path, "%s.tmp-%ld", path, (long)getpid());
    h->replace = force;
    if (scene) {
        snprintf(h->author, sizeof h->author, "%s", scene->output.author);
        h->md = !strcmp(scene->output.h5md_units, "md") && scene->engine == VB_ENGINE_DEM;
        h->si = (h->md || !strcmp(scene->output.h5md_units, "si")) && scene->engine == VB_ENGINE_DEM;
        h->flat3d = scene->output.h5md_3d;
        h->dem_phase = scene->engine == VB_ENGINE_DEM && scene->dem.phase;
        h->sigma_si = scene->dem.sigma;
        h->f_si = scene->dem.f;
        h->m_si = scene->dem.m;
    }
    h->scale[0] = h->scale[1] = h->scale[2] = h->scale_energy = 1.0;
    h->file = H5Fcreate(h->tmp_path, H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    if (h->file < 0) {
        vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot create HDF5 file", h->tmp_path);
        free(h);
        return NULL;
    }
    if (scene && write_scene(h, scene) != 0) {
        vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot write /scene", h->tmp_path);
        vb_h5_abort(h);
        return NULL;
    }
    return h;
}

hid_t vb_h5_file(vb_h5 *h) { return h->file; }

/* Split "a/b/c" into parent group "a/b" and name "c". */
static hid_t parent_of(vb_h5 *h, const char *path, const char **name) {
    const char *slash = strrchr(path, '/');
    if (!slash) {
        *name = path;
        return H5Gopen2(h->file, "/", H5P_DEFAULT);
    }
    char parent[512];
    size_t n = (size_t)(slash - path);
    if (n >= sizeof parent) n = sizeof parent - 1;
    memcpy(parent, path, n);
    parent[n] = '\0';
    *name = slash + 1;
    return open_group(h->file, n ? parent : "/");
}

/* Datasets of at least deflate_from elements are chunked and deflated. */
static int write_nd_deflate(vb_h5 *h, const char *path, hid_t type, const void *data, int rank, const hsize_t *dims,
                            const char *unit, hsize_t deflate_from) {
    const char *name;
    hid_t g = parent_of(h, path, &name);
    if (g < 0) return -1;
    hid_t s = H5Screate_simple(rank, dims, NULL);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    hsize_t total = 1;
    for (int i = 0; i < rank; i++) total *= dims[i];
    if (total >= deflate_from) {
        hsize_t chunk[2] = {dims[0], rank > 1 ? dims[1] : 1};
        if (rank == 1 && chunk[0] > 65536) chunk[0] = 65536;
        if (rank == 2) {
            while (chunk[0] * chunk[1] > 262144 && chunk[0] > 1) chunk[0] /= 2;
        }
        H5Pset_chunk(dcpl, rank, chunk);
        H5Pset_deflate(dcpl, 1);
    }
    if (H5Lexists(g, name, H5P_DEFAULT) > 0) H5Ldelete(g, name, H5P_DEFAULT);
    hid_t d = H5Dcreate2(g, name, type, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    herr_t r = d < 0 ? -1 : (total ? H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) : 0);
    if (d >= 0 && unit) attr_string_id(d, "unit", unit);
    if (d >= 0) H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(s);
    H5Gclose(g);
    return r < 0 ? -1 : 0;
}

static int write_nd(vb_h5 *h, const char *path, hid_t type, const void *data, int rank, const hsize_t *dims,
                    const char *unit) {
    return write_nd_deflate(h, path, type, data, rank, dims, unit, 4096);
}

int vb_h5_write_1d(vb_h5 *h, const char *path, const double *data, size_t n, const char *unit) {
    hsize_t d = n;
    return write_nd(h, path, H5T_NATIVE_DOUBLE, data, 1, &d, unit);
}

int vb_h5_write_1d_long(vb_h5 *h, const char *path, const long *data, size_t n, const char *unit) {
    long long *tmp = malloc((n ? n : 1) * sizeof *tmp);
    if (!tmp) return -1;
    for (size_t i = 0; i < n; i++) tmp[i] = data[i];
    hsize_t d = n;
    int r = write_nd(h, path, H5T_NATIVE_LLONG, tmp, 1, &d, unit);
    free(tmp);
    return r;
}

int vb_h5_write_snap(vb_h5 *h, const char *path, const vb_bytes *snap) {
    if (H5Lexists(h->file, path, H5P_DEFAULT) > 0 && H5Ldelete(h->file, path, H5P_DEFAULT) < 0) return -1;
    hid_t g = open_group(h->file, path);
    if (g < 0) return -1;
    H5Gclose(g);
    /* the stream's elements are little-endian already: file and memory type are the same */
    const hid_t types[VB_SNAP_NTYPES] = {H5T_IEEE_F64LE, H5T_STD_I64LE, H5T_STD_U64LE,
                                         H5T_STD_I32LE,  H5T_STD_U16LE, H5T_STD_U8LE};
    size_t pos = 0;
    vb_snap_item it;
    int r;
    while ((r = vb_snap_next(snap, &pos, &it)) == 1) {
        char p[600];
        snprintf(p, sizeof p, "%s/%s", path, it.name);
        hsize_t d = it.n;
        /* deflated from 256 elements: a snapshot's per-grain fields are half zeros or repeats */
        if (write_nd_deflate(h, p, types[it.type], it.data, 1, &d, NULL, 256) != 0) return -1;
    }
    return r == 0 ? 0 : -1;
}

char *vb_h5_read_string(hid_t file, const char *path) {
    if (H5Lexists(file, path, H5P_DEFAULT) <= 0) return NULL;
    hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
    if (d < 0) return NULL;
    hid_t ft = H5Dget_type(d);
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, H5T_VARIABLE);
    H5Tset_cset(t, H5Tget_cset(ft)); /* HDF5 converts no strings between ASCII and UTF-8 */
    H5Tclose(ft);
    char *s = NULL, *out = NULL;
    if (H5Dread(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, &s) >= 0 && s) {
        out = strdup(s);
        H5free_memory(s);
    }
    H5Tclose(t);
    H5Dclose(d);
    return out;
}

int vb_h5_write_2d(vb_h5 *h, const char *path, const double *data, size_t rows, size_t cols, const char *unit) {
    hsize_t d[2] = {rows, cols};
    return write_nd(h, path, H5T_NATIVE_DOUBLE, data, 2, d, unit);
}

int vb_h5_attr_double(vb_h5 *h, const char *obj, const char *name, double v, const char *unit) {
    hid_t o = open_group(h->file, obj);
    if (o < 0) return -1;
    int r = attr_double_id(o, name, v);
    if (r == 0 && unit && strcmp(unit, "-")) {
        char uk[300];
        snprintf(uk, sizeof uk, "%s.unit", name);
        r = attr_string_id(o, uk, unit);
    }
    H5Oclose(o);
    return r;
}

int vb_h5_attr_long(vb_h5 *h, const char *obj, const char *name, long v) {
    hid_t o = open_group(h->file, obj);
    if (o < 0) return -1;
    int r = attr_long_id(o, name, v);
    H5Oclose(o);
    return r;
}

int vb_h5_attr_string(vb_h5 *h, const char *obj, const char *name, const char *v) {
    hid_t o = open_group(h->file, obj);
    if (o < 0) return -1;
    int r = attr_string_id(o, name, v);
    H5Oclose(o);
    return r;
}

/* ---- H5MD ------------------------------------------------------------------------------------- */

/* A fixed-length ASCII string attribute (what H5MD asks for its own attributes). */
static int attr_fixed_string(hid_t obj, const char *name, const char *v) {
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, strlen(v) + 1);
    H5Tset_strpad(t, H5T_STR_NULLTERM);
    hid_t s = H5Screate(H5S_SCALAR);
    if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
    hid_t a = H5Acreate2(obj, name, t, s, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = a < 0 ? -1 : H5Awrite(a, t, v);
    if (a >= 0) H5Aclose(a);
    H5Sclose(s);
    H5Tclose(t);
    return r < 0 ? -1 : 0;
}

static int attr_int_vec(hid_t obj, const char *name, const int *v, hsize_t n) {
    hid_t s = n ? H5Screate_simple(1, &n, NULL) : H5Screate(H5S_SCALAR);
    hid_t a = H5Acreate2(obj, name, H5T_NATIVE_INT, s, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = a < 0 ? -1 : H5Awrite(a, H5T_NATIVE_INT, v);
    if (a >= 0) H5Aclose(a);
    H5Sclose(s);
    return r < 0 ? -1 : 0;
}

/* The units of a quantity: in reduced units (the H5MD units module's grammar has no symbol
 * for sigma or tau-hat) the value is a pure number and carries no "unit" attribute, only
 * "vibro_unit" naming vibro's reduced unit; in SI or MD units (dem) the value is converted by
 * "scale" and carries the unit string, plus "vibro_scale" (written per reduced unit) for vibro's
 * own reader. MD units (nm, ps: what MDAnalysis converts) are written as variable-length strings,
 * the form MDAnalysis 2.4's H5MD reader matches (it does not decode fixed-length ones). */
typedef struct qty_s qty;

static void set_units(vb_h5 *h, hid_t d, qty q) {
    if (!q.reduced) return;
    if (h->si && q.si) {
        if (h->md) attr_string_id(d, "unit", q.si);
        else attr_fixed_string(d, "unit", q.si);
        attr_double_id(d, "vibro_scale", q.scale);
    } else {
        attr_fixed_string(d, "vibro_unit", q.reduced);
    }
}

/* Create an H5MD time-dependent element: group with extendable step, time and value datasets.
 * value has shape [frames][inner dims...] and HDF5 type vtype. */
static int traj_element(vb_h5 *h, int slot, const char *group, int rank_inner, const hsize_t *inner, hid_t vtype,
                        qty unit) {
    hid_t g = open_group(h->file, group);
    if (g < 0) return -1;
    hsize_t zero[1] = {0}, unl[1] = {H5S_UNLIMITED}, ch1[1] = {256};
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 1, ch1);
    hid_t s = H5Screate_simple(1, zero, unl);
    h->ds_step[slot] = H5Dcreate2(g, "step", H5T_NATIVE_LLONG, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    h->ds_time[slot] = H5Dcreate2(g, "time", H5T_NATIVE_DOUBLE, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    H5Sclose(s);
    H5Pclose(dcpl);
    hsize_t dims[4] = {0}, maxd[4] = {H5S_UNLIMITED}, chunk[4] = {1};
    for (int i = 0; i < rank_inner; i++) {
        dims[i + 1] = maxd[i + 1] = chunk[i + 1] = inner[i];
    }
    dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, rank_inner + 1, chunk);
    if (rank_inner > 0 && inner[0] >= 64) H5Pset_deflate(dcpl, 1);
    s = H5Screate_simple(rank_inner + 1, dims, maxd);
    h->ds_value[slot] = H5Dcreate2(g, "value", vtype, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    H5Sclose(s);
    H5Pclose(dcpl);
    if (h->ds_value[slot] >= 0) set_units(h, h->ds_value[slot], unit);
    if (h->ds_time[slot] >= 0) set_units(h, h->ds_time[slot], h->q_time);
    H5Gclose(g);
    return (h->ds_step[slot] < 0 || h->ds_time[slot] < 0 || h->ds_value[slot] < 0) ? -1 : 0;
}

/* A time-independent per-grain dataset of /particles/all (H5MD: id, species, mass; vibro: radius). */
static int fixed_element(vb_h5 *h, const char *path, hid_t mtype, const void *data, size_t n, qty unit) {
    hid_t g = open_group(h->file, "/particles/all");
    if (g < 0) return -1;
    hsize_t d = n;
    hid_t s = H5Screate_simple(1, &d, NULL);
    hid_t ds = H5Dcreate2(g, path, mtype, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    herr_t r = ds < 0 ? -1 : H5Dwrite(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    if (ds >= 0) {
        set_units(h, ds, unit);
        H5Dclose(ds);
    }
    H5Sclose(s);
    H5Gclose(g);
    return r < 0 ? -1 : 0;
}

static const char *author_name(const vb_h5 *h) {
    if (h->author[0]) return h->author;
    const char *u = getenv("LOGNAME");
    if (!u || !u[0]) u = getenv("USER");
    return u && u[0] ? u : "unknown";
}

static int traj_open(vb_h5 *h, const vb_frame *f) {
    int dem = f->kind == VB_FRAME_DEM;
    int dim = dem || h->flat3d ? 3 : 2;
    h->traj_dim = dim;
    h->traj_n = f->n;
    int fail = 0;
    hid_t g = open_group(h->file, "/h5md");
    if (g < 0) return -1;
    int ver[2] = {1, 1};
    fail |= attr_int_vec(g, "version", ver, 2);
    H5Gclose(g);
    g = open_group(h->file, "/h5md/author");
    fail |= attr_fixed_string(g, "name", author_name(h));
    H5Gclose(g);
    g = open_group(h->file, "/h5md/creator");
    fail |= attr_fixed_string(g, "name", "vibro");
    fail |= attr_fixed_string(g, "version", VB_VERSION_STRING);
    H5Gclose(g);
    if (h->si) {
        g = open_group(h->file, "/h5md/modules/units");
        int uv[2] = {1, 0};
        fail |= attr_int_vec(g, "version", uv, 2);
        fail |= attr_fixed_string(g, "system", "SI");
        H5Gclose(g);
    }
    /* reduced -> SI factors (dem): sigma in m, 1/f in s, m in kg; MD units: nm, ps, u, and
     * energies in kJ mol-1 (J x N_A / 1000) */
    const double NA = 6.02214076e23, DALTON = 1.66053906660e-27; /* 1/mol, kg (CODATA 2018) */
    const int md = h->md;
    double L = h->sigma_si * (md ? 1e9 : 1.0), T = (h->f_si > 0 ? 1.0 / h->f_si : 1.0) * (md ? 1e12 : 1.0);
    double M = h->m_si / (md ? DALTON : 1.0);
    double E = h->m_si * (h->sigma_si * h->f_si) * (h->sigma_si * h->f_si) * (md ? NA / 1e3 : 1.0);
    int cg = !dem;
    h->q_time = (qty){cg ? "tau-hat" : "1/f", md ? "ps" : "s", T};
    qty q_len = {"sigma", md ? "nm" : "m", L};
    qty q_vel = {cg ? "sigma/tau-hat" : "sigma f", md ? "nm ps-1" : "m s-1", L / T};
    qty q_energy = {cg ? "m sigma^2/tau-hat^2" : "m (sigma f)^2", md ? "kJ mol-1" : "J", E};
    for (int i = 0; i < 3; i++) h->scale[i] = h->si ? (i == 0 ? L : i == 1 ? L / T : T) : 1.0;
    h->scale_energy = h->si ? q_energy.scale : 1.0;

    g = open_group(h->file, "/particles/all/box");
    if (g < 0) return -1;
    fail |= attr_int_vec(g, "dimension", &dim, 0);
    {
        /* boundary: fixed-length strings, one per dimension */
        hid_t t = H5Tcopy(H5T_C_S1);
        H5Tset_size(t, 9);
        hsize_t nd = (hsize_t)dim;
        char b[3][9] = {"periodic", "periodic", "none"};
        hid_t s = H5Screate_simple(1, &nd, NULL);
        hid_t a = H5Acreate2(g, "boundary", t, s, H5P_DEFAULT, H5P_DEFAULT);
        fail |= a < 0 || H5Awrite(a, t, b) < 0;
        if (a >= 0) H5Aclose(a);
        H5Sclose(s);
        H5Tclose(t);
    }
    H5Gclose(g);
    /* the box is time-dependent in H5MD's sense, its edges a D x D matrix of box vectors (both as
     * MDAnalysis reads them: box/edges/value[frame] as a 3 x 3 matrix); the third edge is the plate gap (dem) or one grain diameter (a cg layer in 3D) */
    h->edges[0] = f->lx;
    h->edges[1] = f->ly;
    h->edges[2] = dem ? f->h : 1.0;
    hsize_t inner[2] = {f->n, (hsize_t)dim}, box[2] = {(hsize_t)dim, (hsize_t)dim};
    int r = fail;
    r |= traj_element(h, TRAJ_BOX, "/particles/all/box/edges", 2, box, H5T_NATIVE_DOUBLE, q_len);
    r |= traj_element(h, TRAJ_POS, "/particles/all/position", 2, inner, H5T_NATIVE_DOUBLE, q_len);
    r |= traj_element(h, TRAJ_IMAGE, "/particles/all/image", 2, inner, H5T_NATIVE_INT, (qty){0});
    r |= traj_element(h, TRAJ_VEL, "/particles/all/velocity", 2, inner, H5T_NATIVE_DOUBLE, q_vel);
    hsize_t n1[1] = {f->n};
    if (f->has_since) r |= traj_element(h, TRAJ_SINCE, "/particles/all/time_since_collision", 1, n1, H5T_NATIVE_DOUBLE, h->q_time);
    /* dem.phase: the phases exist from the first frame on, NaN until measured (the first
     * synchronization window) */
    if (f->has_phase || h->dem_phase) r |= traj_element(h, TRAJ_PHASE, "/particles/all/phase", 1, n1, H5T_NATIVE_DOUBLE, (qty){"rad", "rad", 1.0});
    if (dem) r |= traj_element(h, TRAJ_ZFLOOR, "/observables/z_floor", 0, NULL, H5T_NATIVE_DOUBLE, q_len);
    r |= traj_element(h, TRAJ_T, "/observables/temperature", 0, NULL, H5T_NATIVE_DOUBLE, q_energy);
    if (h->ds_value[TRAJ_IMAGE] >= 0)
        attr_string_id(h->ds_value[TRAJ_IMAGE], "vibro_method",
                       "periodic images counted by vibro between consecutive frames (a grain is assumed to move less "
                       "than half a box side between two frames; vibro warns when one moved more than a quarter)");
    /* time-independent per-grain data */
    size_t n = f->n;
    int *iv = malloc((n ? n : 1) * sizeof *iv);
    double *dv = malloc((n ? n : 1) * sizeof *dv);
    h->img = calloc((n ? n : 1) * 3, sizeof *h->img);
    h->prev = malloc((n ? n : 1) * 3 * sizeof *h->prev);
    if (!iv || !dv || !h->img || !h->prev) {
        free(iv);
        free(dv);
        return -1;
    }
    for (size_t i = 0; i < n; i++) iv[i] = (int)i;
    r |= fixed_element(h, "id", H5T_NATIVE_INT, iv, n, (qty){0});
    for (size_t i = 0; i < n; i++) iv[i] = 0;
    r |= fixed_element(h, "species", H5T_NATIVE_INT, iv, n, (qty){0});
    for (size_t i = 0; i < n; i++) dv[i] = 0.5 * f->sigma * (h->si ? L : 1.0);
    r |= fixed_element(h, "radius", H5T_NATIVE_DOUBLE, dv, n, q_len);
    for (size_t i = 0; i < n; i++) dv[i] = h->si ? M : 1.0;
    r |= fixed_element(h, "mass", H5T_NATIVE_DOUBLE, dv, n, (qty){"m", md ? "u" : "kg", M});
    free(iv);
    free(dv);
    h->traj_open = 1;
    return r ? -1 : 0;
}

static int traj_append(vb_h5 *h, int slot, long step, double t, const void *value, hsize_t per_frame, hid_t mtype) {
    hsize_t k = h->traj_frames;
    hsize_t n1 = k + 1;
    long long st = step;
    int r = 0;
    /* step and time */
    hid_t ds[2] = {h->ds_step[slot], h->ds_time[slot]};
    for (int i = 0; i < 2; i++) {
        r |= H5Dset_extent(ds[i], &n1) < 0;
        hid_t fs = H5Dget_space(ds[i]);
        hsize_t one = 1;
        H5Sselect_hyperslab(fs, H5S_SELECT_SET, &k, NULL, &one, NULL);
        hid_t ms = H5Screate_simple(1, &one, NULL);
        if (i == 0)
            r |= H5Dwrite(ds[i], H5T_NATIVE_LLONG, ms, fs, H5P_DEFAULT, &st) < 0;
        else
            r |= H5Dwrite(ds[i], H5T_NATIVE_DOUBLE, ms, fs, H5P_DEFAULT, &t) < 0;
        H5Sclose(ms);
        H5Sclose(fs);
    }
    /* value: extend first dimension */
    hid_t d = h->ds_value[slot];
    hid_t fs = H5Dget_space(d);
    int rank = H5Sget_simple_extent_ndims(fs);
    hsize_t dims[4];
    H5Sget_simple_extent_dims(fs, dims, NULL);
    H5Sclose(fs);
    dims[0] = n1;
    r |= H5Dset_extent(d, dims) < 0;
    fs = H5Dget_space(d);
    hsize_t start[4] = {k, 0, 0, 0}, count[4];
    count[0] = 1;
    for (int i = 1; i < rank; i++) count[i] = dims[i];
    H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, NULL, count, NULL);
    hid_t ms = H5Screate_simple(1, &per_frame, NULL);
    r |= H5Dwrite(d, mtype, ms, fs, H5P_DEFAULT, value) < 0;
    H5Sclose(ms);
    H5Sclose(fs);
    return r ? -1 : 0;
}

int vb_h5md_append(vb_h5 *h, const vb_frame *f, long step) {
    if (!h->traj_open && traj_open(h, f) != 0) return -1;
    if (f->n != h->traj_n) return -1;
    int dim = h->traj_dim;
    size_t n = f->n;
    double *buf = malloc((n ? n : 1) * 3 * sizeof *buf);
    int *ibuf = malloc((n ? n : 1) * 3 * sizeof *ibuf);
    if (!buf || !ibuf) {
        free(buf);
        free(ibuf);
        return -1;
    }
    int r = 0;
    double t = f->t * h->scale[2];
    const double *pc[3] = {f->x, f->y, f->z}, *vc[3] = {f->vx, f->vy, f->vz};
    double ed[9] = {0};
    for (int c = 0; c < dim; c++) ed[c * dim + c] = h->edges[c] * h->scale[0];
    r |= traj_append(h, TRAJ_BOX, step, t, ed, (hsize_t)(dim * dim), H5T_NATIVE_DOUBLE);
    /* periodic images: a wrapped coordinate that jumps by more than half the box between two
     * frames crossed a periodic boundary */
    double big = 0;
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 2; c++) {
            double x = pc[c][i], L = h->edges[c];
            if (h->traj_frames > 0) {
                double dx = x - h->prev[i * 3 + (size_t)c];
                long jump = lround(dx / L);
                h->img[i * 3 + (size_t)c] -= jump;
                double moved = fabs(dx - (double)jump * L) / L;
                if (moved > big) big = moved;
            }
            h->prev[i * 3 + (size_t)c] = x;
        }
    if (big > 0.25 && !h->img_warned) {
        vb_log(VB_LOG_WARN,
               "H5MD image: a grain moved %.2f box sides between two frames; above 0.5 its periodic image would be "
               "miscounted (lower output.frame_dt)",
               big);
        h->img_warned = 1;
    }
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < dim; c++) {
            buf[i * (size_t)dim + (size_t)c] = pc[c][i] * h->scale[0];
            ibuf[i * (size_t)dim + (size_t)c] = c < 2 ? (int)h->img[i * 3 + (size_t)c] : 0;
        }
    r |= traj_append(h, TRAJ_POS, step, t, buf, (hsize_t)(n * (size_t)dim), H5T_NATIVE_DOUBLE);
    r |= traj_append(h, TRAJ_IMAGE, step, t, ibuf, (hsize_t)(n * (size_t)dim), H5T_NATIVE_INT);
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < dim; c++) buf[i * (size_t)dim + (size_t)c] = vc[c][i] * h->scale[1];
    r |= traj_append(h, TRAJ_VEL, step, t, buf, (hsize_t)(n * (size_t)dim), H5T_NATIVE_DOUBLE);
    if (h->ds_value[TRAJ_SINCE] > 0) {
        for (size_t i = 0; i < n; i++) buf[i] = f->since[i] * h->scale[2];
        r |= traj_append(h, TRAJ_SINCE, step, t, buf, n, H5T_NATIVE_DOUBLE);
    }
    free(buf);
    free(ibuf);
    if (h->ds_value[TRAJ_PHASE] > 0) {
        double *ph = f->has_phase ? NULL : malloc((n ? n : 1) * sizeof *ph);
        if (ph)
            for (size_t i = 0; i < n; i++) ph[i] = NAN;
        r |= traj_append(h, TRAJ_PHASE, step, t, ph ? ph : f->phase, n, H5T_NATIVE_DOUBLE);
        free(ph);
    }
    double zf = f->z_floor * h->scale[0], T = f->T * h->scale_energy;
    if (h->ds_value[TRAJ_ZFLOOR] > 0) r |= traj_append(h, TRAJ_ZFLOOR, step, t, &zf, 1, H5T_NATIVE_DOUBLE);
    r |= traj_append(h, TRAJ_T, step, t, &T, 1, H5T_NATIVE_DOUBLE);
    h->traj_frames++;
    return r ? -1 : 0;
}

static void traj_close(vb_h5 *h) {
    free(h->img);
    free(h->prev);
    h->img = NULL;
    h->prev = NULL;
    for (int i = 0; i < TRAJ_SLOTS; i++) {
        if (h->ds_step[i] > 0) H5Dclose(h->ds_step[i]);
        if (h->ds_time[i] > 0) H5Dclose(h->ds_time[i]);
        if (h->ds_value[i] > 0) H5Dclose(h->ds_value[i]);
        h->ds_step[i] = h->ds_time[i] = h->ds_value[i] = 0;
    }
}

int vb_h5_commit(vb_h5 *h, vb_err *err) {
    if (!h) return VB_OK;
    traj_close(h);
    int rc = VB_OK;
    /* on any failure the temporary file stays: it holds what the run produced */
    int bad = H5Fflush(h->file, H5F_SCOPE_GLOBAL) < 0;
    bad |= H5Fclose(h->file) < 0;
    if (bad) {
        rc = vb_err_set(err, VB_ERR_RUNTIME,
                        "%s: error writing the HDF5 file (disk full? file size limit?); not moved into place, the "
                        "temporary file %s is kept (it may be incomplete)",
                        h->final_path, h->tmp_path);
    } else if (vb_commit_file(h->tmp_path, h->final_path, h->replace) != 0) {
        rc = vb_err_commit(err, "results file", h->final_path, h->tmp_path, errno);
    }
    free(h);
    return rc;
}

void vb_h5_abort(vb_h5 *h) {
    if (!h) return;
    traj_close(h);
    H5Fclose(h->file);
    unlink(h->tmp_path);
    free(h);
}

FILE *vb_atomic_open(const char *path, char *tmp_path, size_t tmp_len, vb_err *err) {
    snprintf(tmp_path, tmp_len, "%s.tmp-%ld", path, (long)getpid());
    FILE *f = fopen(tmp_path, "wb");
    if (!f) vb_err_set(err, VB_ERR_RUNTIME, "%s: cannot create: %s", tmp_path, strerror(errno));
    return f;
}

int vb_atomic_commit(FILE *f, const char *tmp_path, const char *path, vb_err *err) {
    int bad = ferror(f);
    if (fclose(f) != 0 || bad)
        return vb_err_set(err, VB_ERR_RUNTIME, "%s: write error; the temporary file %s is kept (it may be incomplete)",
                          path, tmp_path);
    if (rename(tmp_path, path) != 0) return vb_err_commit(err, "file", path, tmp_path, errno);
    return VB_OK;
}
