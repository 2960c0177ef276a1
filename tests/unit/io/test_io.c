/* Tests of scenes (parsing, validation, resolved-scene round trip) and HDF5 output. */
#include <hdf5.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "check.h"
#include "vibro/h5out.h"
#include "vibro/scene.h"

static int load(vb_scene *sc, const char *text, vb_scene_errors *e) {
    memset(e, 0, sizeof *e);
    vb_scene_defaults(sc, VB_ENGINE_CG);
    vb_scene_load_string(sc, text, "t.cfg", e);
    vb_scene_validate(sc, e);
    return e->n;
}

static const char *find_msg(const vb_scene_errors *e, const char *needle) {
    for (int i = 0; i < e->n && i < 64; i++)
        if (strstr(e->msg[i], needle)) return e->msg[i];
    return NULL;
}

static void scene_valid(void) {
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"cg\"; cg = { N = 1234; phi = 0.385; tau_s = \"inf\"; gamma = 2; };", &e) == 0);
    CHECK(sc.engine == VB_ENGINE_CG);
    CHECK(sc.cg.N == 1234);
    CHECK_NEAR(sc.cg.phi, 0.385, 0);
    CHECK(isinf(sc.cg.tau_s));
    CHECK_NEAR(sc.cg.gamma, 2.0, 0); /* an integer literal is accepted for a real key */
    CHECK(!strcmp(sc.run.label, "t"));
    CHECK(load(&sc, "engine = \"dem\"; dem = { h = 1.63; A = 0.121; phase = false; };", &e) == 0);
    CHECK(sc.engine == VB_ENGINE_DEM && sc.dem.phase == 0);
    CHECK_NEAR(sc.dem.h, 1.63, 0);
    CHECK_NEAR(sc.run.duration, 200.0, 0); /* engine-dependent default */
}

static void scene_errors_all_reported(void) {
    vb_scene sc;
    vb_scene_errors e;
    int n = load(&sc,
                 "engine = \"cg\";\n"
                 "cg = { N = 2.5; phi = 0.95;\n"
                 "  aplha = 0.9; gamma = \"x\"; };\n"
                 "dem = { h = 1.5; };\n"
                 "output = { mp4 = \"movie.avi\"; };\n",
                 &e);
    CHECK(n == 7); /* the six above, plus output.frame_dt = 0 with a movie asked for */
    CHECK_STR_CONTAINS(find_msg(&e, "cg.N"), "t.cfg:2: cg.N = 2.5: must be an integer in [2, 1000000] (unit: disks)");
    CHECK_STR_CONTAINS(find_msg(&e, "cg.phi"), "must be a number in [0.001, 0.8]");
    CHECK_STR_CONTAINS(find_msg(&e, "aplha"), "t.cfg:3: cg.aplha: unknown key; did you mean 'cg.alpha'?");
    CHECK_STR_CONTAINS(find_msg(&e, "cg.gamma"), "wrong type");
    CHECK_STR_CONTAINS(find_msg(&e, "dem.h"), "key of engine 'dem', but this scene's engine is 'cg'");
    CHECK_STR_CONTAINS(find_msg(&e, "must end in .mp4"), "output.mp4 = \"movie.avi\"");
}

static void scene_dem_ranges(void) {
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"dem\"; dem = { h = 2.0; e_gg = 1.2; };", &e) == 2);
    CHECK_STR_CONTAINS(find_msg(&e, "dem.h"), "dem.h = 2.0: must be a number in (1, 2) (unit: sigma)");
    CHECK_STR_CONTAINS(find_msg(&e, "dem.e_gg"), "(0, 1]");
    CHECK(load(&sc, "engine = \"dem\"; dem = { N = 3; phi = 0.5; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "box side"), "must be at least 3 (1 + dem.skin) = 3.3 sigma");
    CHECK(load(&sc, "engine = \"wobble\";", &e) >= 1);
    CHECK_STR_CONTAINS(find_msg(&e, "engine"), "must be one of \"cg\", \"dem\", \"theory\"");
    CHECK(load(&sc, "engine = \"cg\"; cg = { N = 10 ", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "syntax error"), "t.cfg:1");
}

static void scene_set_overrides(void) {
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"cg\";", &e) == 0);
    CHECK(vb_scene_set(&sc, "cg.phi=0.4125", &e) == 0);
    CHECK_NEAR(sc.cg.phi, 0.4125, 0);
    CHECK(vb_scene_set(&sc, "cg.tau_s=inf", &e) == 0 && isinf(sc.cg.tau_s));
    CHECK(vb_scene_set(&sc, "cg.tau_s=12.5", &e) == 0 && sc.cg.tau_s == 12.5);
    CHECK(vb_scene_set(&sc, "run.label=\"abc\"", &e) == 0 && !strcmp(sc.run.label, "abc"));
    CHECK(vb_scene_set(&sc, "render.view=side", &e) == 0);
    CHECK(vb_scene_set(&sc, "cg.alpha=1.3", &e) == 1);
    CHECK_STR_CONTAINS(e.msg[e.n - 1], "--set cg.alpha = 1.3: must be a number in [0, 1] (dimensionless)");
    CHECK(vb_scene_set(&sc, "cg.gama=0.1", &e) == 1);
    CHECK_STR_CONTAINS(e.msg[e.n - 1], "did you mean 'cg.gamma'");
    CHECK(vb_scene_set(&sc, "cg.N=12x", &e) == 1);
    CHECK(vb_scene_set(&sc, "dem.h=1.5", &e) == 1);
    CHECK(vb_scene_set(&sc, "render.colour=rainbow", &e) == 1);
    CHECK_STR_CONTAINS(e.msg[e.n - 1], "one of energy|phase|sync|plain");
    CHECK(vb_scene_set(&sc, "novalue", &e) == 1);
    CHECK(vb_scene_set(&sc, "cg.gamma=nan", &e) == 1);
    CHECK(vb_scene_set(&sc, "cg.gamma=inf", &e) == 1); /* drag may not be infinite */
}

static void scene_combinations(void) {
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"cg\"; output = { mp4 = \"m.mp4\"; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "frame_dt"), "output.frame_dt = 0: must be > 0");
    CHECK(load(&sc, "engine = \"cg\"; output = { mp4 = \"m.mp4\"; frame_dt = 5.0; }; render = { colour = \"phase\"; width = 641; };",
               &e) == 2);
    CHECK(find_msg(&e, "vertical phases exist only for engine dem") != NULL);
    CHECK(find_msg(&e, "render.width = 641: must be even") != NULL);
    CHECK(load(&sc, "engine = \"theory\"; theory = { phi_min = 0.5; phi_max = 0.3; };", &e) == 1);
    CHECK(load(&sc, "engine = \"cg\"; cg = { N = 2; phi = 0.3; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "box side"), "at least 3 sigma");
}

static void scene_roundtrip(void) {
    vb_scene sc, sc2;
    vb_scene_errors e;
    const char *engines[] = {"cg", "dem", "theory"};
    for (int k = 0; k < 3; k++) {
        char text[256];
        snprintf(text, sizeof text, "engine = \"%s\"; run = { seed = 987654; duration = 37.25; };", engines[k]);
        CHECK(load(&sc, text, &e) == 0);
        if (k == 0) {
            sc.cg.phi = 0.1 + 0.2; /* a value without a short decimal form */
            sc.cg.tau_s = INFINITY;
        }
        char *s1 = vb_scene_to_string(&sc);
        CHECK(load(&sc2, s1, &e) == 0);
        char *s2 = vb_scene_to_string(&sc2);
        CHECK(s1 && s2 && strcmp(s1, s2) == 0);
        if (k == 0) CHECK(sc2.cg.phi == 0.1 + 0.2 && isinf(sc2.cg.tau_s));
        CHECK(sc2.run.seed == 987654 && sc2.run.duration == 37.25);
        free(s1);
        free(s2);
    }
}

static void h5_atomic_and_scene(void) {
    char dir[] = "/tmp/vibro-h5-XXXXXX";
    CHECK(mkdtemp(dir) != NULL);
    char path[256];
    snprintf(path, sizeof path, "%s/out.h5", dir);
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"cg\"; cg = { phi = 0.2875; }; run = { seed = 42; };", &e) == 0);
    vb_err err;
    vb_err_clear(&err);
    vb_h5 *h = vb_h5_create(path, 0, &sc, &err);
    CHECK(h != NULL);
    struct stat st;
    CHECK(stat(path, &st) != 0); /* not visible under its final name before commit */
    double t[5] = {0, 1, 2, 3, 4}, y[5] = {5, 4, 3, 2, 1};
    CHECK(vb_h5_write_1d(h, "timeseries/t", t, 5, "tau-hat") == 0);
    CHECK(vb_h5_write_1d(h, "timeseries/T", y, 5, "m sigma^2/tau-hat^2") == 0);
    CHECK(vb_h5_attr_double(h, "/results", "T_ss", 2.5, "m sigma^2/tau-hat^2") == 0);
    vb_frame *f = vb_frame_create(3);
    f->kind = VB_FRAME_CG;
    f->lx = f->ly = 10;
    f->has_since = 1;
    for (int i = 0; i < 3; i++) {
        f->x[i] = i + 0.5;
        f->y[i] = 2 * i + 0.25;
        f->vx[i] = -i;
        f->since[i] = i * 1.5;
    }
    for (int k = 0; k < 4; k++) {
        f->t = 10.0 * k;
        f->x[1] = 1.5 + k;
        CHECK(vb_h5md_append(h, f, k) == 0);
    }
    vb_frame_destroy(f);
    CHECK(vb_h5_commit(h, &err) == VB_OK);
    CHECK(stat(path, &st) == 0);
    /* read back with the HDF5 library */
    hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    CHECK(file >= 0);
    hid_t g = H5Gopen2(file, "/scene", H5P_DEFAULT);
    hid_t a = H5Aopen(g, "cg.phi", H5P_DEFAULT);
    double phi = 0;
    H5Aread(a, H5T_NATIVE_DOUBLE, &phi);
    CHECK(phi == 0.2875);
    H5Aclose(a);
    a = H5Aopen(g, "seed", H5P_DEFAULT);
    long long seed = 0;
    H5Aread(a, H5T_NATIVE_LLONG, &seed);
    CHECK(seed == 42);
    H5Aclose(a);
    H5Gclose(g);
    hid_t d = H5Dopen2(file, "/particles/all/position/value", H5P_DEFAULT);
    hid_t s = H5Dget_space(d);
    hsize_t dims[3];
    CHECK(H5Sget_simple_extent_ndims(s) == 3);
    H5Sget_simple_extent_dims(s, dims, NULL);
    CHECK(dims[0] == 4 && dims[1] == 3 && dims[2] == 2);
    double pos[24];
    H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, pos);
    CHECK(pos[3 * 6 + 2] == 4.5); /* frame 3, grain 1, x */
    CHECK(pos[3 * 6 + 3] == 2.25);
    H5Sclose(s);
    H5Dclose(d);
    H5Fclose(file);
    /* an existing file is kept without force */
    h = vb_h5_create(path, 0, &sc, &err);
    CHECK(h == NULL && err.code == VB_ERR_INPUT);
    CHECK_STR_CONTAINS(err.msg, "use --force");
    /* abort leaves nothing */
    char p2[300];
    snprintf(p2, sizeof p2, "%s/aborted.h5", dir);
    h = vb_h5_create(p2, 0, &sc, &err);
    CHECK(h != NULL);
    vb_h5_abort(h);
    CHECK(stat(p2, &st) != 0);
    unlink(path);
    CHECK(rmdir(dir) == 0); /* no temporary file left behind */
}

static void scene_panels(void) {
    vb_scene sc, p0, p1;
    vb_scene_errors e;
    const char *text = "engine = \"cg\"; run = { label = \"cmp\"; }; cg = { N = 400; phi = 0.2; };"
                       "output = { mp4 = \"m.mp4\"; frame_dt = 2.5; };"
                       "panels = ( { label = \"below\"; set = (\"cg.phi=0.05\"); },"
                       "           { name = \"hot\"; set = (\"cg.phi=0.3\", \"cg.tau_s=12.5\"); } );";
    CHECK(load(&sc, text, &e) == 0);
    CHECK(sc.npanels == 2 && sc.panels[1].nset == 2);
    CHECK(vb_scene_panel_resolve(&sc, 0, &p0, &e) == 0);
    CHECK(vb_scene_panel_resolve(&sc, 1, &p1, &e) == 0);
    CHECK(p0.cg.phi == 0.05 && p0.cg.N == 400 && !strcmp(p0.run.label, "below") && !strcmp(p0.output.hdf5, "cmp_p1.h5"));
    CHECK(p1.cg.phi == 0.3 && p1.cg.tau_s == 12.5 && !strcmp(p1.output.hdf5, "hot.h5"));
    CHECK(!strcmp(p1.run.label, "cg.phi=0.3, cg.tau_s=12.5"));
    CHECK(p0.npanels == 0 && p0.output.mp4[0] == 0 && p0.output.frame_dt == 2.5);
    /* the resolved scene keeps its panels */
    char *s1 = vb_scene_to_string(&sc);
    vb_scene sc2;
    CHECK(load(&sc2, s1, &e) == 0 && sc2.npanels == 2 && !strcmp(sc2.panels[1].set[1], "cg.tau_s=12.5"));
    free(s1);
    /* a bad override in a panel is reported with the panel's number; panels need a movie */
    CHECK(load(&sc, "engine = \"cg\"; panels = ( { set = (\"cg.alpha=2\"); } );", &e) == 2);
    CHECK(find_msg(&e, "panels[0].set: cg.alpha = 2: must be a number in [0, 1]") != NULL);
    CHECK(find_msg(&e, "panels: side-by-side panels need output.mp4, output.png or output.still") != NULL);
    CHECK(load(&sc, "engine = \"cg\"; panels = ( { colour = \"x\"; } );", &e) >= 1);
    CHECK(find_msg(&e, "panels[0].colour: unknown key") != NULL);
}

/* Integers beyond 32 bits: libconfig 1.5 wraps them unless they carry the L suffix; the scene
 * reader reads them whole (issue 16, item 5) and writes them back with L (item 6). */
static void scene_int64(void) {
    vb_scene sc;
    vb_scene_errors e;
    /* 4294969296 = 2^32 + 2000 ran N = 2000 */
    CHECK(load(&sc, "engine = \"cg\";\ncg = { N = 4294969296; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "cg.N"), "t.cfg:2: cg.N = 4294969296: must be an integer in [2, 1000000] (unit: disks)");
    /* 2^32 ran seed 0 */
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = 4294967296; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "run.seed"), "run.seed = 4294967296: must be an integer in [0, 4294967295]");
    /* documented as valid; was refused as -1294967296 */
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = 3000000000; };", &e) == 0);
    CHECK(sc.run.seed == 3000000000L);
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = 4294967295; }; cg = { seed = 0xFFFFFFFF; };", &e) == 0);
    CHECK(sc.run.seed == 4294967295L && sc.cg.seed == 4294967295L);
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = -2147483649; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "run.seed"), "run.seed = -2147483649: must be");
    /* beyond 64 bits: an error with the line and the text as written */
    CHECK(load(&sc, "engine = \"cg\";\nrun = { seed = 99999999999999999999; };", &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "t.cfg:2: 99999999999999999999: integer does not fit in 64 bits");
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = 99999999999999999999L; };", &e) == 1);
    CHECK(load(&sc, "engine = \"cg\"; run = { seed = 0x1FFFFFFFFFFFFFFFF; };", &e) == 1);
    /* digits in strings, names and comments are not numbers */
    CHECK(load(&sc, "engine = \"cg\"; # 99999999999999999999\n run = { label = \"x99999999999999999999\"; };", &e) == 0);
    CHECK(!strcmp(sc.run.label, "x99999999999999999999"));
    /* the resolved scene reads back with the same seed (it is what /scene/text and --resume use) */
    CHECK(load(&sc, "engine = \"dem\"; run = { seed = 3000000000; }; dem = { seed = 4294967295; };", &e) == 0);
    char *text = vb_scene_to_string(&sc);
    CHECK(text && strstr(text, "seed = 3000000000L;") && strstr(text, "seed = 4294967295L;"));
    vb_scene back;
    CHECK(load(&back, text, &e) == 0);
    CHECK(back.run.seed == 3000000000L && back.dem.seed == 4294967295L);
    free(text);
    /* --set reads 64-bit integers too */
    memset(&e, 0, sizeof e);
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    CHECK(vb_scene_set(&sc, "run.seed=3000000000", &e) == 0 && sc.run.seed == 3000000000L);
    CHECK(vb_scene_set(&sc, "cg.N=4294969296", &e) == 1);
}

/* Values in messages are those the user wrote; ranges are exact (issue 16, item 13). */
static void scene_messages(void) {
    vb_scene sc;
    vb_scene_errors e;
    CHECK(load(&sc, "engine = \"cg\"; cg = { N = 2000.0; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "cg.N"), "cg.N = 2000.0: must be an integer in [2, 1000000]");
    CHECK(load(&sc, "engine = \"cg\"; cg = { alpha = 1.0000000000000002; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "cg.alpha"), "cg.alpha = 1.0000000000000002: must be a number in [0, 1]");
    /* keys that allow infinity take every finite value too (1e308 was refused as outside "[0, inf]") */
    CHECK(load(&sc, "engine = \"cg\"; cg = { tau_s = 1e308; last_coll = 1.7976931348623157e308; };", &e) == 0);
    CHECK(isinf(sc.cg.tau_s) && isinf(sc.cg.last_coll)); /* from 1e100 on: inf */
    CHECK(load(&sc, "engine = \"cg\"; cg = { tau_s = 9.9e99; };", &e) == 0 && sc.cg.tau_s == 9.9e99);
    CHECK(load(&sc, "engine = \"cg\"; cg = { tau_s = -1e-300; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "cg.tau_s"), "cg.tau_s = -1e-300: must be a number in [0, inf] (\"inf\" allowed; from 1e100 on taken as inf)");
    CHECK(load(&sc, "engine = \"cg\"; render = { cmax = 1e301; };", &e) == 1);
    CHECK_STR_CONTAINS(find_msg(&e, "render.cmax"), "render.cmax = 1e+301: must be a number in [0, 1e+300]");
}

/* Scene files that are not small regular text files are refused before libconfig reads them
 * (issue 16, item 10): a FIFO blocked forever, a directory gave "input in flex scanner failed",
 * and libconfig's parse time is quadratic in the number of settings (80 000 unknown keys: 103 s). */
static void scene_file_limits(void) {
    vb_scene sc;
    vb_scene_errors e;
    char dir[] = "/tmp/vibro-scene-XXXXXX";
    CHECK(mkdtemp(dir) != NULL);
    char path[256];
    snprintf(path, sizeof path, "%s/fifo.cfg", dir);
    CHECK(mkfifo(path, 0600) == 0);
    memset(&e, 0, sizeof e);
    CHECK(vb_scene_load(&sc, path, &e) == 1); /* returns at once: no writer is ever opened */
    CHECK_STR_CONTAINS(e.msg[0], "fifo.cfg: not a regular file (a FIFO)");
    unlink(path);
    memset(&e, 0, sizeof e);
    CHECK(vb_scene_load(&sc, dir, &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "not a regular file (a directory)");
    /* too large */
    snprintf(path, sizeof path, "%s/big.cfg", dir);
    FILE *f = fopen(path, "w");
    CHECK(f != NULL);
    fputs("engine = \"cg\";\nrun = { label = \"", f);
    for (int i = 0; i < VB_SCENE_MAX_BYTES; i++) fputc('a', f);
    fputs("\"; };\n", f);
    fclose(f);
    memset(&e, 0, sizeof e);
    CHECK(vb_scene_load(&sc, path, &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "bytes: a scene may be at most 262144 bytes");
    /* 80 000 unknown keys (1.4 MB) again, and as many as fit in the size limit */
    char *text = malloc(4u << 20);
    CHECK(text != NULL);
    size_t n = (size_t)sprintf(text, "engine = \"cg\";\ncg = {\n");
    for (int i = 0; i < 80000; i++) n += (size_t)sprintf(text + n, "k%d=1;\n", i);
    strcpy(text + n, "};\n");
    CHECK(load(&sc, text, &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "t.cfg: 788915 bytes: a scene may be at most 262144 bytes");
    n = (size_t)sprintf(text, "engine = \"cg\";\ncg = {\n");
    for (int i = 0; i < 20000; i++) n += (size_t)sprintf(text + n, "k%d=1;\n", i);
    strcpy(text + n, "};\n");
    CHECK(load(&sc, text, &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "t.cfg: 20003 settings and list elements: a scene may have at most 500");
    /* a long name */
    n = (size_t)sprintf(text, "engine = \"cg\";\ncg = { ");
    for (int i = 0; i < 100000; i++) text[n++] = 'k';
    strcpy(text + n, " = 1; };\n");
    CHECK(load(&sc, text, &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "t.cfg:2: kkkk");
    CHECK_STR_CONTAINS(e.msg[0], "a name of 100000 characters; scene names have at most 64");
    /* unknown keys below the item limit: every one counted, the first 64 reported */
    n = (size_t)sprintf(text, "engine = \"cg\";\ncg = {\n");
    for (int i = 0; i < 400; i++) n += (size_t)sprintf(text + n, "unknown_%d = 1;\n", i);
    strcpy(text + n, "};\n");
    CHECK(load(&sc, text, &e) == 400);
    CHECK_STR_CONTAINS(e.msg[63], "t.cfg:66: cg.unknown_63: unknown key");
    free(text);
    /* @include would read another file past these checks */
    CHECK(load(&sc, "engine = \"cg\";\n@include \"/dev/zero\"\n", &e) == 1);
    CHECK_STR_CONTAINS(e.msg[0], "t.cfg:2: @include and other @ directives are not supported in scenes");
    unlink(path);
    rmdir(dir);
}

int main(int argc, char **argv) {
    static const check_case cases[] = {
        {"scene_valid", scene_valid},
        {"scene_errors_all_reported", scene_errors_all_reported},
        {"scene_dem_ranges", scene_dem_ranges},
        {"scene_set_overrides", scene_set_overrides},
        {"scene_combinations", scene_combinations},
        {"scene_roundtrip", scene_roundtrip},
        {"h5_atomic_and_scene", h5_atomic_and_scene},
        {"scene_panels", scene_panels},
        {"scene_int64", scene_int64},
        {"scene_messages", scene_messages},
        {"scene_file_limits", scene_file_limits},
    };
    return check_main(argc, argv, cases, (int)(sizeof cases / sizeof cases[0]));
}
