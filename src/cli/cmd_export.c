/* vibro export: a results file's configurations (H5MD trajectory frames or /state) as extended
 * XYZ (OVITO, ASE), a LAMMPS dump (read_dump, OVITO) or a LAMMPS data file (read_data; run.init
 * reads it back). Heights are written above the bottom plate; DEM files are in SI (LAMMPS units
 * si), cg files in sigma = m = 1 (LAMMPS units lj). The output is written under a temporary name
 * and moved into place when complete; every frame is read and checked first. */
#include <getopt.h>
#include <hdf5.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "vibro/h5out.h"
#include "vibro/h5read.h"
#include "vibro/init.h"

static const char *export_usage =
    "usage: vibro export RUN.h5 --format xyz|lammps-dump|lammps-data [--frames A:B] [-o FILE] [--force]\n"
    "\n"
    "Write the configurations of a results file for other programs:\n"
    "  xyz          extended XYZ (OVITO, ASE): species, pos, radius, velo, energy = (m/2)(vx^2+vy^2)\n"
    "               and the per-grain colouring scalars (cg: since; dem: phase with dem.phase);\n"
    "               the comment line has Lattice, Time, pbc, the engine and the units (vibro's own)\n"
    "  lammps-dump  LAMMPS text dump (read_dump, OVITO): id type x y z vx vy vz radius energy ...\n"
    "  lammps-data  LAMMPS data file, atom_style sphere (read_data), one configuration; run.init\n"
    "               reads it back\n"
    "LAMMPS files are in 'units si' for the DEM (m, s, m/s, rad/s, kg/m^3) and in 'units lj' for cg\n"
    "(sigma = m = 1, time tau-hat; a 2D layer, z = 0). Heights are above the bottom plate (the\n"
    "plates are at 0 and dem.h sigma); xyz keeps vibro's units (sigma and the engine's time).\n"
    "\n"
    "The configurations are the H5MD trajectory's frames (output.trajectory = true): every frame,\n"
    "or those of --frames. lammps-data writes /state (the end of the run, with spins) when the\n"
    "file has it and --frames is not given, else one frame (the last, or --frames K). Without a\n"
    "trajectory, xyz and lammps-dump write /state.\n"
    "\n"
    "  --format F       xyz, lammps-dump or lammps-data\n"
    "  --frames A:B     frames A to B-1 (either may be left out: 3:, :10); K = frame K only\n"
    "  -o, --out FILE   output file (default RUN.xyz, RUN.lammpstrj or RUN.data beside RUN.h5)\n"
    "  -f, --force      overwrite an existing output\n"
    "  -q, --quiet      no summary line on stderr\n"
    "  -h, --help       this help\n"
    "\n"
    "Example: vibro export run.h5 --format lammps-data -o run.data\n"
    "Exit status: 0 success, 1 runtime failure (nothing is left behind), 2 bad option or file.\n";

typedef struct conf {
    size_t n;
    int dem, has_since, has_phase, has_spin;
    double t, L, h, A, z_floor;
    long step;
    const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *since, *phase; /* z above the bottom plate */
} conf;

/* x wrapped into [0, L) (a DEM /state may hold grains just outside until the next list build) */
static double wrap(double x, double L) {
    double w = x - L * floor(x / L);
    return w >= L ? w - L : w;
}

typedef struct units {
    double ls, vs, ws, ts, ms; /* SI (dem) or lj (cg) per reduced unit: length, velocity, spin, time, mass */
    double rho;                /* density of a grain, file units */
} units;

static units file_units(const vb_scene *sc) {
    units u = {1, 1, 1, 1, 1, 6.0 / M_PI};
    if (sc->engine == VB_ENGINE_DEM) {
        double s = sc->dem.sigma, f = sc->dem.f;
        u = (units){s, s * f, f, 1.0 / f, sc->dem.m, sc->dem.m / (M_PI / 6.0 * s * s * s)};
    }
    return u;
}

static void write_xyz(FILE *o, const conf *c) {
    fprintf(o, "%zu\n", c->n);
    double H = c->dem ? c->h : 1.0;
    fprintf(o,
            "Lattice=\"%.17g 0 0 0 %.17g 0 0 0 %.17g\" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3:energy:R:1%s%s "
            "Time=%.17g step=%ld pbc=\"T T F\" engine=%s units=\"%s\"",
            c->L, c->L, H, c->has_since ? ":since:R:1" : "", c->has_phase ? ":phase:R:1" : "", c->t, c->step,
            c->dem ? "dem" : "cg", c->dem ? "length sigma, time 1/f, energy m (sigma f)^2" : "length sigma, time tau-hat, energy m sigma^2/tau-hat^2");
    if (c->dem) fprintf(o, " z_floor=%.17g plate_gap=%.17g heights=\"above the bottom plate\"", c->z_floor, c->h);
    fputc('\n', o);
    for (size_t i = 0; i < c->n; i++) {
        double e = 0.5 * (c->vx[i] * c->vx[i] + c->vy[i] * c->vy[i]);
        fprintf(o, "G %.17g %.17g %.17g 0.5 %.17g %.17g %.17g %.17g", wrap(c->x[i], c->L), wrap(c->y[i], c->L), c->z[i], c->vx[i], c->vy[i], c->vz[i], e);
        if (c->has_since) fprintf(o, " %.17g", c->since[i]);
        if (c->has_phase) fprintf(o, " %.17g", c->phase[i]);
        fputc('\n', o);
    }
}

static void zbounds(const conf *c, const units *u, double *lo, double *hi) {
    if (c->dem) {
        *lo = -(c->A + 1.0) * u->ls;
        *hi = (c->h + c->A + 1.0) * u->ls;
    } else {
        *lo = -0.5;
        *hi = 0.5;
    }
}

static void write_dump(FILE *o, const conf *c, const units *u) {
    double zlo, zhi;
    zbounds(c, u, &zlo, &zhi);
    fprintf(o, "ITEM: TIMESTEP\n%ld\nITEM: NUMBER OF ATOMS\n%zu\nITEM: BOX BOUNDS pp pp %s\n", c->step, c->n, c->dem ? "ff" : "pp");
    fprintf(o, "0 %.17g\n0 %.17g\n%.17g %.17g\n", c->L * u->ls, c->L * u->ls, zlo, zhi);
    fprintf(o, "ITEM: ATOMS id type x y z vx vy vz radius energy%s%s\n", c->has_since ? " since" : "", c->has_phase ? " phase" : "");
    double es = u->ms * u->vs * u->vs;
    for (size_t i = 0; i < c->n; i++) {
        double e = 0.5 * (c->vx[i] * c->vx[i] + c->vy[i] * c->vy[i]) * es;
        fprintf(o, "%zu 1 %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g", i + 1, wrap(c->x[i], c->L) * u->ls, wrap(c->y[i], c->L) * u->ls,
                c->z[i] * u->ls, c->vx[i] * u->vs, c->vy[i] * u->vs, c->vz[i] * u->vs, 0.5 * u->ls, e);
        if (c->has_since) fprintf(o, " %.17g", c->since[i] * u->ts);
        if (c->has_phase) fprintf(o, " %.17g", c->phase[i]);
        fputc('\n', o);
    }
}

static void write_data(FILE *o, const conf *c, const units *u, const char *src) {
    double zlo, zhi;
    zbounds(c, u, &zlo, &zhi);
    fprintf(o, "vibro export of %.200s: %s, t = %.17g %s, %s, units %s\n\n", src, c->dem ? "dem" : "cg", c->t,
            c->dem ? "drive periods" : "tau-hat", c->dem ? "heights above the bottom plate" : "a 2D layer (dimension 2)",
            c->dem ? "si" : "lj");
    fprintf(o, "%zu atoms\n1 atom types\n\n0 %.17g xlo xhi\n0 %.17g ylo yhi\n%.17g %.17g zlo zhi\n\nAtoms # sphere\n\n", c->n,
            c->L * u->ls, c->L * u->ls, zlo, zhi);
    for (size_t i = 0; i < c->n; i++)
        fprintf(o, "%zu 1 %.17g %.17g %.17g %.17g %.17g\n", i + 1, u->ls, u->rho, wrap(c->x[i], c->L) * u->ls,
                wrap(c->y[i], c->L) * u->ls, c->z[i] * u->ls);
    fprintf(o, "\nVelocities\n\n");
    for (size_t i = 0; i < c->n; i++)
        fprintf(o, "%zu %.17g %.17g %.17g %.17g %.17g %.17g\n", i + 1, c->vx[i] * u->vs, c->vy[i] * u->vs, c->vz[i] * u->vs,
                c->has_spin ? c->wx[i] * u->ws : 0.0, c->has_spin ? c->wy[i] * u->ws : 0.0, c->has_spin ? c->wz[i] * u->ws : 0.0);
}

/* "A:B", "A:", ":B", "K" -> [a, b) of frames; -1 where left out. 0 or -1 (not a range). */
static int parse_frames(const char *s, long *a, long *b, int *single) {
    *a = *b = -1;
    *single = 0;
    const char *colon = strchr(s, ':');
    char *end;
    if (!colon) {
        *a = strtol(s, &end, 10);
        if (end == s || *end || *a < 0) return -1;
        *b = *a + 1;
        *single = 1;
        return 0;
    }
    if (colon != s) {
        *a = strtol(s, &end, 10);
        if (end != colon || *a < 0) return -1;
    }
    if (colon[1]) {
        *b = strtol(colon + 1, &end, 10);
        if (*end || *b < 0) return -1;
    }
    return 0;
}

int vb_cmd_export(int argc, char **argv) {
    const char *format = NULL, *frames = NULL, *out = NULL;
    int force = 0, quiet = 0, bad = 0, c;
    static const struct option opts[] = {{"format", required_argument, NULL, 'F'}, {"frames", required_argument, NULL, 'k'},
                                         {"out", required_argument, NULL, 'o'},    {"force", no_argument, NULL, 'f'},
                                         {"quiet", no_argument, NULL, 'q'},        {"help", no_argument, NULL, 'h'},
                                         {NULL, 0, NULL, 0}};
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:fqh", opts, NULL)) != -1) {
        switch (c) {
        case 'F': format = optarg; break;
        case 'k': frames = optarg; break;
        case 'o': out = optarg; break;
        case 'f': force = 1; break;
        case 'q': quiet = 1; break;
        case 'h': fputs(export_usage, stdout); return VB_OK;
        default: bad = 1; break;
        }
    }
    int fmt = !format ? -1 : !strcmp(format, "xyz") ? 0 : !strcmp(format, "lammps-dump") ? 1 : !strcmp(format, "lammps-data") ? 2 : -2;
    if (!bad && optind != argc - 1) {
        fprintf(stderr, "vibro export: give exactly one results file\n");
        bad = 1;
    } else if (!bad && fmt == -1) {
        fprintf(stderr, "vibro export: --format is required: xyz, lammps-dump or lammps-data\n");
        bad = 1;
    } else if (!bad && fmt == -2) {
        fprintf(stderr, "vibro export: --format = \"%s\": allowed xyz, lammps-dump, lammps-data\n", format);
        bad = 1;
    }
    long fa = -1, fb = -1;
    int single = 0;
    if (!bad && frames && parse_frames(frames, &fa, &fb, &single) != 0) {
        fprintf(stderr, "vibro export: --frames = \"%s\": expected A:B, A:, :B or K (frame numbers >= 0)\n", frames);
        bad = 1;
    }
    if (bad) {
        vb_usage_short(export_usage, "export");
        return VB_ERR_INPUT;
    }
    const char *path = argv[optind];
    static const char *ext[] = {".xyz", ".lammpstrj", ".data"};
    char outbuf[1100];
    if (!out) {
        snprintf(outbuf, sizeof outbuf, "%s", path);
        char *dot = strrchr(outbuf, '.'), *slash = strrchr(outbuf, '/');
        if (dot && (!slash || dot > slash)) *dot = 0;
        strncat(outbuf, ext[fmt], sizeof outbuf - strlen(outbuf) - 1);
        out = outbuf;
    }
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) {
        fprintf(stderr, "vibro export: %s: cannot open as HDF5\n", path);
        return VB_ERR_INPUT;
    }
    int rc = VB_OK;
    char *text = NULL;
    vb_err err;
    vb_err_clear(&err);
    vb_scene sc;
    vb_scene_errors errs;
    errs.n = 0;
    vb_traj traj;
    int have_traj = 0;
    vb_frame *fr = NULL;
    vb_init st;
    memset(&st, 0, sizeof st);
    int tr = vb_h5r_string(file, "/scene/text", &text, &err);
    if (tr != 0) {
        fprintf(stderr, "vibro export: %s: %s\n", path, tr > 0 ? "no /scene/text (not a vibro results file)" : err.msg);
        rc = VB_ERR_INPUT;
        goto done;
    }
    if (vb_scene_load_string(&sc, text, path, &errs) != 0 || errs.n) {
        fprintf(stderr, "vibro export: %s: /scene/text: %s\n", path, errs.n ? errs.msg[0] : "cannot be read");
        rc = VB_ERR_INPUT;
        goto done;
    }
    if (sc.engine != VB_ENGINE_CG && sc.engine != VB_ENGINE_DEM) {
        fprintf(stderr, "vibro export: %s: a %s run has no grains\n", path, vb_engine_name(sc.engine));
        rc = VB_ERR_INPUT;
        goto done;
    }
    if (vb_h5r_exists(file, "/particles/all/position/value")) {
        if ((rc = vb_traj_open(file, &traj, &err)) != VB_OK) {
            fprintf(stderr, "vibro export: %s: %s\n", path, err.msg);
            goto done;
        }
        have_traj = 1;
    }
    int has_state = vb_h5r_exists(file, "/state/x");
    int use_state = !frames && (fmt == 2 ? has_state : !have_traj);
    if (!use_state && !have_traj) {
        fprintf(stderr, "vibro export: %s: no H5MD trajectory (run with output.trajectory = true)%s\n", path,
                has_state ? "; leave out --frames to export /state" : " and no /state");
        rc = VB_ERR_INPUT;
        goto done;
    }
    size_t k0 = 0, k1 = 1;
    if (!use_state) {
        long nf = (long)traj.frames;
        long a = fa < 0 ? 0 : fa, b = fb < 0 ? nf : fb;
        if (fmt == 2 && !frames) a = nf - 1, b = nf;
        if (a >= nf || b > nf || a >= b) {
            fprintf(stderr, "vibro export: --frames = \"%s\": the trajectory has frames 0 to %ld\n", frames ? frames : "", nf - 1);
            rc = VB_ERR_INPUT;
            goto done;
        }
        if (fmt == 2 && b - a != 1) {
            fprintf(stderr, "vibro export: --format lammps-data writes one configuration; --frames = \"%s\" selects %ld (give one frame K)\n",
                    frames, b - a);
            rc = VB_ERR_INPUT;
            goto done;
        }
        k0 = (size_t)a;
        k1 = (size_t)b;
        (void)single;
    }
    /* steps of the frames (H5MD position/step), where readable */
    long *steps = calloc(k1, sizeof *steps);
    if (!steps) {
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    if (!use_state && vb_h5r_exists(file, "/particles/all/position/step")) {
        hid_t d = H5Dopen2(file, "/particles/all/position/step", H5P_DEFAULT);
        hid_t s = d >= 0 ? H5Dget_space(d) : -1;
        hsize_t n1 = 0;
        hid_t t = d >= 0 ? H5Dget_type(d) : -1;
        if (s >= 0 && H5Sget_simple_extent_ndims(s) == 1 && H5Sget_simple_extent_dims(s, &n1, NULL) == 1 &&
            n1 == traj.frames && H5Tget_class(t) == H5T_INTEGER) {
            long long *all = malloc(n1 * sizeof *all);
            if (all && H5Dread(d, H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, all) >= 0)
                for (size_t k = 0; k < k1; k++) steps[k] = (long)all[k];
            free(all);
        } else {
            for (size_t k = 0; k < k1; k++) steps[k] = (long)k;
        }
        if (t >= 0) H5Tclose(t);
        if (s >= 0) H5Sclose(s);
        if (d >= 0) H5Dclose(d);
    }
    units u = file_units(&sc);
    int dem = sc.engine == VB_ENGINE_DEM;
    conf cf = {0};
    cf.dem = dem;
    cf.A = dem ? sc.dem.A : 0;
    cf.h = dem ? sc.dem.h : 0;
    double *zrel = NULL;
    if (use_state) {
        snprintf(sc.run.init, sizeof sc.run.init, "%s", path);
        if ((rc = vb_init_read(&sc, &st, &err)) != VB_OK) {
            fprintf(stderr, "vibro export: %s\n", err.msg);
            free(steps);
            goto done;
        }
        double t = 0;
        vb_err e2;
        vb_h5r_attr_double(file, "/state", "t", &t, &e2);
        cf = (conf){st.n, dem, st.since != NULL, 0, st.has_spin, t, sqrt(M_PI * (double)st.n / (4.0 * (dem ? sc.dem.phi : sc.cg.phi))),
                    cf.h, cf.A, 0, dem ? (long)0 : 0, st.x, st.y, st.z, st.vx, st.vy, st.vz, st.wx, st.wy, st.wz, st.since, NULL};
    } else {
        fr = vb_frame_create(traj.n);
        zrel = malloc((traj.n ? traj.n : 1) * sizeof *zrel);
        if (!fr || !zrel) {
            rc = VB_ERR_RUNTIME;
            free(steps);
            free(zrel);
            fprintf(stderr, "vibro export: out of memory for %zu grains\n", traj.n);
            goto done;
        }
        /* every frame is checked before the output exists */
        for (size_t k = k0; k < k1; k++)
            if (vb_traj_read_frame(&traj, k, fr, &err) != VB_OK) {
                fprintf(stderr, "vibro export: %s: %s\n", path, err.msg);
                rc = err.code;
                free(steps);
                free(zrel);
                goto done;
            }
    }
    char tmp[1200];
    if (vb_h5_check_path(out, force, &err) != VB_OK) {
        fprintf(stderr, "vibro export: %s\n", err.msg);
        rc = VB_ERR_INPUT;
        free(steps);
        free(zrel);
        goto done;
    }
    FILE *o = vb_atomic_open(out, tmp, sizeof tmp, &err);
    if (!o) {
        fprintf(stderr, "vibro export: %s\n", err.msg);
        rc = VB_ERR_RUNTIME;
        free(steps);
        free(zrel);
        goto done;
    }
    size_t written = 0;
    for (size_t k = k0; k < k1; k++) {
        if (!use_state) {
            vb_traj_read_frame(&traj, k, fr, &err);
            for (size_t i = 0; i < fr->n; i++) zrel[i] = dem ? fr->z[i] - fr->z_floor : 0.0;
            cf = (conf){fr->n, dem, fr->has_since, fr->has_phase, 0, fr->t, fr->lx, cf.h, cf.A, fr->z_floor, steps[k],
                        fr->x, fr->y, zrel, fr->vx, fr->vy, fr->vz, NULL, NULL, NULL, fr->since, fr->phase};
        }
        if (fmt == 0) write_xyz(o, &cf);
        else if (fmt == 1) write_dump(o, &cf, &u);
        else write_data(o, &cf, &u, path);
        written++;
    }
    free(steps);
    free(zrel);
    if (vb_atomic_commit(o, tmp, out, &err) != VB_OK) {
        unlink(tmp); /* an export is made again from RUN.h5: no partial file stays */
        fprintf(stderr, "vibro export: %s: cannot write it (disk full?); nothing was left behind\n", out);
        rc = VB_ERR_RUNTIME;
        goto done;
    }
    if (!quiet)
        fprintf(stderr, "vibro export: %s: %zu configuration%s (%s) as %s\n", out, written, written == 1 ? "" : "s",
                use_state ? "/state" : "trajectory frames", format);
done:
    vb_init_free(&st);
    vb_frame_destroy(fr);
    if (have_traj) vb_traj_close(&traj);
    free(text);
    H5Fclose(file);
    return rc;
}
