/* run.init: initial configurations from vibro HDF5 files (/state or an H5MD frame) and LAMMPS
 * data files, checked against the scene before the engine sees them (see vibro/init.h). */
#include "vibro/init.h"

#include <ctype.h>
#include <errno.h>
#include <hdf5.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "vibro/h5read.h"

/* Relative mismatch of a box side or a plate gap tolerated (values written with 17 digits
 * differ by round-off only; a file of another cell differs by far more). */
#define BOX_RTOL 1e-9
/* cg: disks closer than sigma by more than this are overlapping (as vb_cg_set_state). */
#define CG_OVERLAP_TOL 1e-12

void vb_init_free(vb_init *in) {
    double **a[] = {&in->x, &in->y, &in->z, &in->vx, &in->vy, &in->vz, &in->wx, &in->wy, &in->wz, &in->since};
    for (size_t k = 0; k < sizeof a / sizeof a[0]; k++) {
        free(*a[k]);
        *a[k] = NULL;
    }
    in->n = 0;
}

static int alloc_init(vb_init *in, size_t n, int since, vb_err *err) {
    in->n = n;
    double **a[] = {&in->x, &in->y, &in->z, &in->vx, &in->vy, &in->vz, &in->wx, &in->wy, &in->wz};
    for (size_t k = 0; k < sizeof a / sizeof a[0]; k++)
        if (!(*a[k] = calloc(n ? n : 1, sizeof(double)))) goto oom;
    if (since && !(in->since = calloc(n ? n : 1, sizeof(double)))) goto oom;
    return VB_OK;
oom:
    vb_init_free(in);
    return vb_err_set(err, VB_ERR_RUNTIME, "run.init: out of memory for %zu grains", n);
}

/* The scene's cell: N, box side L (sigma), plate gap (dem) and the overlap tolerated. */
typedef struct {
    int dem;
    long N;
    double L, h, max_ov, sigma, f;
    const char *key_n, *key_phi;
    double phi;
} cell;

static cell scene_cell(const vb_scene *sc) {
    cell c = {0};
    c.dem = sc->engine == VB_ENGINE_DEM;
    c.N = c.dem ? sc->dem.N : sc->cg.N;
    c.phi = c.dem ? sc->dem.phi : sc->cg.phi;
    c.L = sqrt(M_PI * (double)c.N / (4.0 * c.phi));
    c.h = c.dem ? sc->dem.h : 0;
    c.max_ov = c.dem ? sc->dem.max_overlap : CG_OVERLAP_TOL;
    c.sigma = sc->dem.sigma;
    c.f = sc->dem.f;
    c.key_n = c.dem ? "dem.N" : "cg.N";
    c.key_phi = c.dem ? "dem.phi" : "cg.phi";
    return c;
}

static int check_counts(const char *file, const cell *c, size_t n, double L, double h, vb_err *err) {
    if ((long)n != c->N)
        return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": holds %zu grains; the scene has %s = %ld (set %s = %zu)", file,
                          n, c->key_n, c->N, c->key_n, n);
    if (!(fabs(L - c->L) <= BOX_RTOL * c->L))
        return vb_err_set(err, VB_ERR_INPUT,
                          "run.init = \"%s\": box side %.17g sigma (%s = %.17g); the scene's is %.17g sigma (%s = %.17g); "
                          "they must agree to %g relative",
                          file, L, c->key_phi, M_PI * (double)n / (4.0 * L * L), c->L, c->key_phi, c->phi, BOX_RTOL);
    if (c->dem && h > 0 && !(fabs(h - c->h) <= BOX_RTOL * c->h))
        return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": plate gap %.17g sigma; the scene has dem.h = %.17g sigma", file,
                          h, c->h);
    return VB_OK;
}

/* Every value finite; heights between the plates; no two grains closer than sigma by more than
 * the tolerance (cell list of side >= 1 sigma). */
static int check_state(const char *file, const cell *c, const vb_init *in, vb_err *err) {
    const size_t n = in->n;
    const double *arr[] = {in->x, in->y, in->z, in->vx, in->vy, in->vz, in->wx, in->wy, in->wz};
    static const char *nm[] = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"};
    for (size_t k = 0; k < 9; k++)
        for (size_t i = 0; i < n; i++)
            if (!isfinite(arr[k][i]))
                return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": grain %zu: %s = %g, expected a finite number", file, i,
                                  nm[k], arr[k][i]);
    if (in->since)
        for (size_t i = 0; i < n; i++)
            if (isnan(in->since[i]) || in->since[i] < 0)
                return vb_err_set(err, VB_ERR_INPUT,
                                  "run.init = \"%s\": grain %zu: time since the last collision = %g tau-hat, expected >= 0", file, i,
                                  in->since[i]);
    if (c->dem)
        for (size_t i = 0; i < n; i++) {
            double lo = 0.5 - c->max_ov, hi = c->h - 0.5 + c->max_ov;
            if (!(in->z[i] >= lo && in->z[i] <= hi))
                return vb_err_set(err, VB_ERR_INPUT,
                                  "run.init = \"%s\": grain %zu: height %.17g sigma above the bottom plate, allowed [%g, %g] sigma "
                                  "(between the plates, dem.h = %g, dem.max_overlap = %g)",
                                  file, i, in->z[i], lo, hi, c->h, c->max_ov);
        }
    const double L = c->L;
    long nc = (long)floor(L);
    if (nc < 1) nc = 1;
    if (nc > 4096) nc = 4096;
    const double cs = L / (double)nc;
    long *head = malloc((size_t)(nc * nc) * sizeof *head), *next = malloc((n ? n : 1) * sizeof *next);
    if (!head || !next) {
        free(head);
        free(next);
        return vb_err_set(err, VB_ERR_RUNTIME, "run.init: out of memory");
    }
    for (long k = 0; k < nc * nc; k++) head[k] = -1;
    for (size_t i = 0; i < n; i++) {
        double x = in->x[i] - L * floor(in->x[i] / L), y = in->y[i] - L * floor(in->y[i] / L);
        long cx = (long)(x / cs) % nc, cy = (long)(y / cs) % nc;
        next[i] = head[cy * nc + cx];
        head[cy * nc + cx] = (long)i;
    }
    int rc = VB_OK;
    for (size_t i = 0; i < n && rc == VB_OK; i++) {
        double x = in->x[i] - L * floor(in->x[i] / L), y = in->y[i] - L * floor(in->y[i] / L);
        long cx = (long)(x / cs) % nc, cy = (long)(y / cs) % nc;
        for (long dy = -1; dy <= 1 && rc == VB_OK; dy++)
            for (long dx = -1; dx <= 1 && rc == VB_OK; dx++) {
                if (nc < 3 && (dx != 0 || dy != 0) && (nc == 1 || dx == 1 || dy == 1)) continue; /* no cell twice */
                long k = ((cy + dy + nc) % nc) * nc + (cx + dx + nc) % nc;
                for (long j = head[k]; j >= 0; j = next[j]) {
                    if ((size_t)j <= i) continue;
                    double ddx = in->x[i] - in->x[j], ddy = in->y[i] - in->y[j], ddz = in->z[i] - in->z[j];
                    ddx -= L * round(ddx / L);
                    ddy -= L * round(ddy / L);
                    double ov = 1.0 - sqrt(ddx * ddx + ddy * ddy + ddz * ddz);
                    if (ov > c->max_ov) {
                        rc = vb_err_set(err, VB_ERR_INPUT,
                                        "run.init = \"%s\": grains %zu and %ld overlap by %.4g sigma; allowed %g sigma (%s)", file, i,
                                        j, ov, c->max_ov, c->dem ? "dem.max_overlap" : "hard disks");
                        break;
                    }
                }
            }
    }
    free(head);
    free(next);
    return rc;
}

/* ---- vibro HDF5 ------------------------------------------------------------------------------- */

static int read_vec(hid_t f, const char *path, size_t n, double *out, int *absent, vb_err *err) {
    *absent = 0;
    if (!vb_h5r_exists(f, path)) {
        *absent = 1;
        return VB_ERR_INPUT;
    }
    hid_t d = H5Dopen2(f, path, H5P_DEFAULT);
    if (d < 0) return vb_err_set(err, VB_ERR_INPUT, "%s: cannot open it", path);
    hid_t t = H5Dget_type(d), s = H5Dget_space(d);
    hsize_t dims[2] = {0, 0};
    int rank = H5Sget_simple_extent_ndims(s);
    if (rank == 1) H5Sget_simple_extent_dims(s, dims, NULL);
    int bad = H5Tget_class(t) != H5T_FLOAT || rank != 1 || dims[0] != n;
    H5Tclose(t);
    H5Sclose(s);
    if (bad) {
        H5Dclose(d);
        return vb_err_set(err, VB_ERR_INPUT, "%s: expected %zu floating-point numbers (one per grain)", path, n);
    }
    herr_t r = H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out);
    H5Dclose(d);
    return r < 0 ? vb_err_set(err, VB_ERR_INPUT, "%s: cannot read it (the file is damaged)", path) : VB_OK;
}

static size_t vec_len(hid_t f, const char *path) {
    if (!vb_h5r_exists(f, path)) return 0;
    hid_t d = H5Dopen2(f, path, H5P_DEFAULT);
    if (d < 0) return 0;
    hid_t s = H5Dget_space(d);
    hsize_t dims[2] = {0, 0};
    size_t n = H5Sget_simple_extent_ndims(s) == 1 && H5Sget_simple_extent_dims(s, dims, NULL) == 1 ? (size_t)dims[0] : 0;
    H5Sclose(s);
    H5Dclose(d);
    return n;
}

static int read_h5(const char *file, const char *spec, long frame, const cell *c, vb_init *in, vb_err *err) {
    hid_t f = H5Fopen(file, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": cannot open %s as HDF5", spec, file);
    int rc = VB_OK;
    vb_err e;
    vb_err_clear(&e);
    char *eng = NULL;
    const char *want = c->dem ? "dem" : "cg";
    if (vb_h5r_attr_string(f, "/scene", "engine", &eng, &e) != 0 || !eng) {
        rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s has no /scene engine attribute (not a vibro results file)", spec,
                        file);
        goto done;
    }
    if (strcmp(eng, want)) {
        rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": holds a %s state; the scene's engine is %s", spec, eng, want);
        goto done;
    }
    double fphi = 0, fh = 0;
    if (vb_h5r_attr_double(f, "/scene", c->dem ? "dem.phi" : "cg.phi", &fphi, &e) != 0 ||
        (c->dem && vb_h5r_attr_double(f, "/scene", "dem.h", &fh, &e) != 0)) {
        rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": /scene lacks %s", spec, c->dem ? "dem.phi or dem.h" : "cg.phi");
        goto done;
    }
    if (frame < 0 && vb_h5r_exists(f, "/state/x")) {
        size_t n = vec_len(f, "/state/x");
        double L = sqrt(M_PI * (double)n / (4.0 * fphi));
        if ((rc = check_counts(spec, c, n, L, fh, err)) != VB_OK) goto done;
        if ((rc = alloc_init(in, n, !c->dem, err)) != VB_OK) goto done;
        const char *nm[] = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "since"};
        double *dst[] = {in->x, in->y, in->z, in->vx, in->vy, in->vz, in->wx, in->wy, in->wz, in->since};
        for (int k = 0; k < 10; k++) {
            int cgk = k == 0 || k == 1 || k == 3 || k == 4 || k == 9;
            if (c->dem ? k == 9 : !cgk) continue;
            char path[64];
            snprintf(path, sizeof path, "/state/%s", nm[k]);
            int absent;
            if (read_vec(f, path, n, dst[k], &absent, err) != VB_OK) {
                if (absent) vb_err_set(err, VB_ERR_INPUT, "%s is missing", path);
                char m[sizeof err->msg];
                snprintf(m, sizeof m, "%s", err->msg);
                rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s", spec, m);
                goto done;
            }
        }
        double zf = 0, t = 0;
        if (c->dem) vb_h5r_attr_double(f, "/state", "z_floor", &zf, &e);
        vb_h5r_attr_double(f, "/state", "t", &t, &e);
        for (size_t i = 0; c->dem && i < n; i++) in->z[i] -= zf;
        in->has_spin = c->dem;
        snprintf(in->what, sizeof in->what, "%.400s /state (t = %g %s)", file, t, c->dem ? "drive periods" : "tau-hat");
    } else {
        vb_traj tr;
        if (vb_traj_open(f, &tr, &e) != VB_OK) {
            rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s has no /state and %s", spec, file, e.msg);
            goto done;
        }
        long k = frame < 0 ? (long)tr.frames - 1 : frame;
        if (k >= (long)tr.frames) {
            rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": frame %ld; the trajectory has frames 0 to %zu", spec, k,
                            tr.frames - 1);
            vb_traj_close(&tr);
            goto done;
        }
        rc = check_counts(spec, c, tr.n, tr.edges[0], c->dem ? tr.edges[2] : 0, err);
        vb_frame *fr = rc == VB_OK ? vb_frame_create(tr.n) : NULL;
        if (rc == VB_OK && !fr) rc = vb_err_set(err, VB_ERR_RUNTIME, "run.init: out of memory");
        if (rc == VB_OK && vb_traj_read_frame(&tr, (size_t)k, fr, &e) != VB_OK)
            rc = vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s", spec, e.msg);
        if (rc == VB_OK) rc = alloc_init(in, tr.n, fr->has_since, err);
        if (rc == VB_OK) {
            size_t b = tr.n * sizeof(double);
            memcpy(in->x, fr->x, b);
            memcpy(in->y, fr->y, b);
            memcpy(in->vx, fr->vx, b);
            memcpy(in->vy, fr->vy, b);
            if (c->dem) {
                memcpy(in->vz, fr->vz, b);
                for (size_t i = 0; i < tr.n; i++) in->z[i] = fr->z[i] - fr->z_floor;
            }
            if (fr->has_since) memcpy(in->since, fr->since, b);
            snprintf(in->what, sizeof in->what, "%.400s trajectory frame %ld (t = %g %s%s)", file, k, fr->t,
                     c->dem ? "drive periods" : "tau-hat", c->dem ? "; no spins in a trajectory: they start at 0" : "");
        }
        vb_frame_destroy(fr);
        vb_traj_close(&tr);
    }
done:
    free(eng);
    H5Fclose(f);
    if (rc != VB_OK) vb_init_free(in);
    return rc;
}

/* ---- LAMMPS data ------------------------------------------------------------------------------ */

/* Split a line into at most 16 numbers; returns the count, -1 on a word that is not a number. */
static int numbers(char *line, double *v, int max) {
    char *hash = strchr(line, '#');
    if (hash) *hash = 0;
    int k = 0;
    char *p = line;
    for (;;) {
        while (isspace((unsigned char)*p)) p++;
        if (!*p) return k;
        char *end;
        errno = 0;
        double x = strtod(p, &end);
        if (end == p || (*end && !isspace((unsigned char)*end)) || k >= max) return -1;
        v[k++] = x;
        p = end;
    }
}

static int blank(const char *s) {
    while (*s && *s != '#') {
        if (!isspace((unsigned char)*s)) return 0;
        s++;
    }
    return 1;
}

static int read_lammps(const char *file, const char *spec, const cell *c, vb_init *in, vb_err *err) {
    struct stat st;
    if (stat(file, &st) != 0) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s", spec, strerror(errno));
    if (!S_ISREG(st.st_mode)) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": not a regular file", spec);
    if (st.st_size > VB_INIT_MAX_BYTES)
        return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %lld bytes; a LAMMPS data file may have at most %ld", spec,
                          (long long)st.st_size, VB_INIT_MAX_BYTES);
    FILE *fp = fopen(file, "r");
    if (!fp) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s", spec, strerror(errno));
    /* units: dem files are LAMMPS "units si", cg files "units lj" (sigma = m = 1) */
    const double ls = c->dem ? c->sigma : 1.0, vs = c->dem ? c->sigma * c->f : 1.0, ws = c->dem ? c->f : 1.0;
    const char *lu = c->dem ? "m" : "sigma";
    char line[4096];
    long lineno = 0, natoms = -1;
    double lo[3] = {NAN, NAN, NAN}, hi[3] = {NAN, NAN, NAN};
    int rc = VB_OK, section = 0; /* 1 Atoms, 2 Velocities, 3 other */
    unsigned char *seen_a = NULL, *seen_v = NULL;
#define FAIL(...) do { rc = vb_err_set(err, VB_ERR_INPUT, __VA_ARGS__); goto done; } while (0)
    if (!fgets(line, sizeof line, fp)) FAIL("run.init = \"%s\": empty file (expected a LAMMPS data file)", spec);
    lineno = 1; /* the first line is a title */
    while (fgets(line, sizeof line, fp)) {
        lineno++;
        if (!strchr(line, '\n') && !feof(fp)) FAIL("run.init = \"%s\" line %ld: longer than %zu bytes", spec, lineno, sizeof line - 1);
        if (blank(line)) continue;
        char word[64] = "";
        sscanf(line, "%63s", word);
        if (isalpha((unsigned char)word[0])) { /* a section header */
            if (natoms < 0) FAIL("run.init = \"%s\" line %ld: section %s before the \"N atoms\" header", spec, lineno, word);
            if (!strcmp(word, "Atoms")) {
                char *h = strchr(line, '#');
                char style[32] = "";
                if (h) sscanf(h + 1, "%31s", style);
                if (style[0] && strcmp(style, "sphere"))
                    FAIL("run.init = \"%s\" line %ld: Atoms # %s; vibro reads atom_style sphere (id type diameter density x y z)",
                         spec, lineno, style);
                section = 1;
            } else if (!strcmp(word, "Velocities")) {
                section = 2;
            } else {
                section = 3;
            }
            continue;
        }
        double v[16];
        if (section == 0) { /* header: numbers, then the keywords ("200 atoms", "0 0.03 xlo xhi") */
            int k = 0;
            char *p = line, *end;
            while (k < 4) {
                double x = strtod(p, &end);
                if (end == p) break;
                v[k++] = x;
                p = end;
            }
            while (isspace((unsigned char)*p)) p++;
            char kw[64] = "";
            snprintf(kw, sizeof kw, "%.63s", p);
            char *hh = strchr(kw, '#');
            if (hh) *hh = 0;
            for (size_t q = strlen(kw); q > 0 && isspace((unsigned char)kw[q - 1]); q--) kw[q - 1] = 0;
            if (!strcmp(kw, "atoms") && k == 1) {
                if (!(v[0] >= 1 && v[0] <= 1e7 && v[0] == floor(v[0])))
                    FAIL("run.init = \"%s\" line %ld: %g atoms, allowed 1 to 1e7", spec, lineno, v[0]);
                natoms = (long)v[0];
                if ((rc = check_counts(spec, c, (size_t)natoms, c->L, 0, err)) != VB_OK) goto done;
                if ((rc = alloc_init(in, (size_t)natoms, 0, err)) != VB_OK) goto done;
                seen_a = calloc((size_t)natoms, 1);
                seen_v = calloc((size_t)natoms, 1);
                if (!seen_a || !seen_v) {
                    rc = vb_err_set(err, VB_ERR_RUNTIME, "run.init: out of memory");
                    goto done;
                }
            } else if (!strcmp(kw, "xy xz yz")) {
                FAIL("run.init = \"%s\" line %ld: a triclinic box; vibro's box is square and periodic", spec, lineno);
            } else if (k == 0) {
                FAIL("run.init = \"%s\" line %ld: not a LAMMPS data header line: %.60s", spec, lineno, line);
            } else {
                static const char *ax[3] = {"xlo xhi", "ylo yhi", "zlo zhi"};
                for (int a = 0; a < 3; a++)
                    if (!strcmp(kw, ax[a]) && k == 2) {
                        lo[a] = v[0];
                        hi[a] = v[1];
                    }
            }
            continue;
        }
        int k = numbers(line, v, 16);
        if (k < 0) FAIL("run.init = \"%s\" line %ld: not a list of numbers: %.60s", spec, lineno, line);
        if (section == 3) continue;
        long id = (long)v[0];
        if (!(v[0] >= 1 && v[0] <= (double)natoms && v[0] == floor(v[0])))
            FAIL("run.init = \"%s\" line %ld: atom id %g, allowed 1 to %ld", spec, lineno, v[0], natoms);
        size_t i = (size_t)(id - 1);
        if (section == 1) {
            if (k != 7 && k != 10)
                FAIL("run.init = \"%s\" line %ld: %d columns; atom_style sphere has 7 (id type diameter density x y z) or "
                     "10 (and image flags)", spec, lineno, k);
            if (seen_a[i]) FAIL("run.init = \"%s\" line %ld: atom %ld appears twice in Atoms", spec, lineno, id);
            seen_a[i] = 1;
            double d = v[2] / ls;
            if (!(fabs(d - 1.0) <= 1e-6))
                FAIL("run.init = \"%s\" line %ld: atom %ld has diameter %g %s; the scene's grains have %g %s%s", spec, lineno, id,
                     v[2], lu, ls, lu, c->dem ? " (dem.sigma; the file must be in LAMMPS units si)" : " (LAMMPS units lj)");
            double img[3] = {0, 0, 0};
            if (k == 10) memcpy(img, v + 7, sizeof img);
            in->x[i] = (v[4] - lo[0]) / ls + img[0] * c->L;
            in->y[i] = (v[5] - lo[1]) / ls + img[1] * c->L;
            in->z[i] = c->dem ? v[6] / ls : 0.0;
            if (!c->dem && fabs(v[6]) > 1e-9) FAIL("run.init = \"%s\" line %ld: atom %ld at z = %g; a cg layer has z = 0", spec, lineno, id, v[6]);
        } else {
            if (k != 7 && k != 4)
                FAIL("run.init = \"%s\" line %ld: %d columns; Velocities of atom_style sphere have 7 (id vx vy vz wx wy wz)", spec,
                     lineno, k);
            if (seen_v[i]) FAIL("run.init = \"%s\" line %ld: atom %ld appears twice in Velocities", spec, lineno, id);
            seen_v[i] = 1;
            in->vx[i] = v[1] / vs;
            in->vy[i] = v[2] / vs;
            in->vz[i] = c->dem ? v[3] / vs : 0.0;
            if (k == 7 && c->dem) {
                in->wx[i] = v[4] / ws;
                in->wy[i] = v[5] / ws;
                in->wz[i] = v[6] / ws;
                in->has_spin = 1;
            }
        }
    }
    if (ferror(fp)) FAIL("run.init = \"%s\": read error", spec);
    if (natoms < 0) FAIL("run.init = \"%s\": no \"N atoms\" line (not a LAMMPS data file?)", spec);
    for (int a = 0; a < 2; a++) {
        double Lf = (hi[a] - lo[a]) / ls;
        if (!isfinite(Lf)) FAIL("run.init = \"%s\": no %s line", spec, a ? "ylo yhi" : "xlo xhi");
        if ((rc = check_counts(spec, c, (size_t)natoms, Lf, 0, err)) != VB_OK) goto done;
    }
    for (long i = 0; i < natoms; i++) {
        if (!seen_a[i]) FAIL("run.init = \"%s\": atom %ld is missing from the Atoms section", spec, i + 1);
        if (!seen_v[i]) FAIL("run.init = \"%s\": atom %ld is missing from the Velocities section", spec, i + 1);
    }
    snprintf(in->what, sizeof in->what, "%.400s (LAMMPS data, units %s)", file, c->dem ? "si" : "lj");
#undef FAIL
done:
    fclose(fp);
    free(seen_a);
    free(seen_v);
    if (rc != VB_OK) vb_init_free(in);
    return rc;
}

int vb_init_read(const vb_scene *sc, vb_init *in, vb_err *err) {
    memset(in, 0, sizeof *in);
    const char *spec = sc->run.init;
    if (sc->engine != VB_ENGINE_CG && sc->engine != VB_ENGINE_DEM)
        return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": the %s engine has no grains", spec, vb_engine_name(sc->engine));
    cell c = scene_cell(sc);
    char file[600];
    snprintf(file, sizeof file, "%s", spec);
    long frame = -1;
    struct stat st;
    char *at = strrchr(file, '@');
    if (at && stat(file, &st) != 0 && at[1]) {
        char *end;
        long k = strtol(at + 1, &end, 10);
        if (*end || k < 0)
            return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": frame \"%s\" after @ must be an integer >= 0", spec, at + 1);
        *at = 0;
        frame = k;
    }
    if (stat(file, &st) != 0) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s: %s", spec, file, strerror(errno));
    FILE *fp = fopen(file, "rb");
    if (!fp) return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": %s: %s", spec, file, strerror(errno));
    unsigned char sig[8] = {0};
    size_t got = fread(sig, 1, 8, fp);
    fclose(fp);
    int is_h5 = got == 8 && !memcmp(sig, "\211HDF\r\n\032\n", 8);
    int rc;
    if (is_h5) {
        H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
        rc = read_h5(file, spec, frame, &c, in, err);
    } else if (frame >= 0) {
        return vb_err_set(err, VB_ERR_INPUT, "run.init = \"%s\": @%ld selects a trajectory frame, but %s is not an HDF5 file", spec,
                          frame, file);
    } else {
        rc = read_lammps(file, spec, &c, in, err);
    }
    if (rc == VB_OK && (rc = check_state(spec, &c, in, err)) != VB_OK) vb_init_free(in);
    return rc;
}
