/* vibro scenes: one schema table drives parsing (libconfig files and --set overrides),
 * validation, the resolved-scene writer and `vibro help scene`.
 *
 * Every key is "<section>.<name>" with a type, a range (open or closed ends, infinity allowed or
 * not), a unit and a one-line meaning. Keys of an engine section (cg, dem, theory) are accepted
 * only when the scene's engine is that engine. All problems of a file are collected, so a user
 * sees every error at once. */
#include "vibro/scene.h"

#include "vibro/cg.h"
#include "vibro/dem.h"
#include "vibro/theory.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <libconfig.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

typedef enum { T_INT, T_FLOAT, T_BOOL, T_STRING, T_ENUM } ftype;

enum { SEC_ANY = 0, SEC_CG = 1, SEC_DEM = 2, SEC_THEORY = 3 };

typedef struct field {
    const char *key;
    ftype type;
    size_t off;
    size_t size;        /* strings: buffer size */
    double lo, hi;      /* numeric range */
    char lo_open, hi_open;
    char allow_inf;     /* float may be +infinity ("inf") */
    int sec;            /* SEC_*: engine the key belongs to */
    const char *unit;
    const char *choices;/* enum: '|'-separated */
    const char *doc;
} field;

#define OFF(m) offsetof(vb_scene, m)
#define SZ(m) sizeof(((vb_scene *)0)->m)
#define BIG 1e300
/* Keys that allow inf: finite values from here on are stored as inf. */
#define INF_FROM 1e100

/* Close packing of equal disks in the plane, pi / (2 sqrt 3). */
#define PHI_HEX 0.9068996821171089

static const field fields[] = {
    /* run */
    {"run.duration", T_FLOAT, OFF(run.duration), 0, 1e-9, 1e12, 0, 0, 0, SEC_ANY, "engine time (cg: tau-hat, dem: drive periods)", NULL,
     "simulated time of the run"},
    {"run.seed", T_INT, OFF(run.seed), 0, 0, 4294967295.0, 0, 0, 0, SEC_ANY, "-", NULL, "master random seed"},
    {"run.sample_dt", T_FLOAT, OFF(run.sample_dt), 0, 0, 1e12, 1, 0, 0, SEC_ANY, "engine time", NULL,
     "interval between samples of T(t) and other time series"},
    {"run.transient", T_FLOAT, OFF(run.transient), 0, -1, 1e12, 0, 0, 0, SEC_ANY, "engine time", NULL,
     "time excluded from steady-state averages; -1 = automatic (MSER-5)"},
    {"run.threads", T_INT, OFF(run.threads), 0, 0, 1024, 0, 0, 0, SEC_ANY, "-", NULL, "worker threads, 0 = automatic (the idle cores; dem: at least 3000 grains each)"},
    {"run.checkpoint_every", T_FLOAT, OFF(run.checkpoint_every), 0, 0, 1e9, 0, 0, 0, SEC_ANY, "s (wall clock)", NULL,
     "write <results file>.checkpoint.h5 this often during the run, for `vibro run --resume` after a hard "
     "kill (a job's time limit, a node failure); removed when the run ends; 0 = never"},
    {"run.stop_absorbed", T_BOOL, OFF(run.stop_absorbed), 0, 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "end the run as soon as it is absorbing instead of at run.duration (dem: T has stayed below dem.T_absorb "
     "for max(2 periods, 10 % of the run so far), the criterion of /results/absorbing; /results/stopped_absorbing "
     "and t_end say so; cg needs no stop: an absorbed layer is jumped to the end exactly)"},
    {"run.label", T_STRING, OFF(run.label), SZ(run.label), 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "label of the run: output file stem, panel title (empty: the scene file stem)"},
    {"run.init", T_STRING, OFF(run.init), SZ(run.init), 0, 0, 0, 0, 0, SEC_ANY, "path", NULL,
     "start from this configuration instead of the engine's own start: a vibro HDF5 file (/state, else the last "
     "H5MD frame; FILE@K for frame K), or a LAMMPS data file (atom_style sphere); relative to the working directory"},
    /* coarse-grained engine */
    {"cg.N", T_INT, OFF(cg.N), 0, 2, VB_CG_N_MAX, 0, 0, 0, SEC_CG, "disks", NULL, "number of disks"},
    {"cg.phi", T_FLOAT, OFF(cg.phi), 0, VB_CG_PHI_MIN, VB_CG_PHI_MAX, 0, 0, 0, SEC_CG, "-", NULL,
     "2D packing fraction pi N sigma^2 / (4 L^2); the initial state is built up to 0.8 (N <= 170: to a lower "
     "limit that depends on N, which validation states)"},
    {"cg.alpha", T_FLOAT, OFF(cg.alpha), 0, 0, 1, 0, 0, 0, SEC_CG, "-", NULL, "coefficient of normal restitution"},
    {"cg.delta", T_FLOAT, OFF(cg.delta), 0, 0, 1e6, 0, 0, 0, SEC_CG, "sigma/tau-hat", NULL, "velocity kick Delta at active collisions"},
    {"cg.gamma", T_FLOAT, OFF(cg.gamma), 0, 0, 1e6, 0, 0, 0, SEC_CG, "1/tau-hat", NULL, "viscous drag rate between collisions"},
    {"cg.tau_s", T_FLOAT, OFF(cg.tau_s), 0, 0, BIG, 0, 0, 1, SEC_CG, "tau-hat", NULL,
     "synchronization time; \"inf\" = no synchronization"},
    {"cg.T0", T_FLOAT, OFF(cg.T0), 0, 0, 1e12, 0, 0, 0, SEC_CG, "m sigma^2/tau-hat^2", NULL, "initial temperature"},
    {"cg.seed", T_INT, OFF(cg.seed), 0, -1, 4294967295.0, 0, 0, 0, SEC_CG, "-", NULL, "seed of the cg run; -1 = run.seed"},
    {"cg.last_coll", T_FLOAT, OFF(cg.last_coll), 0, 0, BIG, 0, 0, 1, SEC_CG, "tau-hat", NULL,
     "initial time since every disk's last collision; 0 = all just collided, inf = never"},
    {"cg.tc", T_FLOAT, OFF(cg.tc), 0, 0, 1e12, 0, 0, 0, SEC_CG, "tau-hat", NULL,
     "TC model (Luding-McNamara): a collision within tc of a disk's previous one is elastic; 0 = off"},
    {"cg.neighbour", T_ENUM, OFF(cg.neighbour), SZ(cg.neighbour), 0, 0, 0, 0, 0, SEC_CG, "-", "auto|cells|nlist",
     "neighbour structure: cell crossings, neighbour lists, or chosen from phi"},
    /* DEM engine */
    {"dem.N", T_INT, OFF(dem.N), 0, 1, 1e8, 0, 0, 0, SEC_DEM, "grains", NULL, "number of spheres"},
    {"dem.phi", T_FLOAT, OFF(dem.phi), 0, VB_DEM_PHI_MIN, 0.8, 0, 0, 0, SEC_DEM, "-", NULL,
     "2D packing fraction pi N sigma^2 / (4 L^2); up to 0.8 (small N: to a lower limit, which validation states)"},
    {"dem.h", T_FLOAT, OFF(dem.h), 0, 1, 2, 1, 1, 0, SEC_DEM, "sigma", NULL, "plate gap; a monolayer needs 1 < h < 2"},
    {"dem.A", T_FLOAT, OFF(dem.A), 0, 0, 1, 0, 0, 0, SEC_DEM, "sigma", NULL, "drive amplitude of both plates"},
    {"dem.f", T_FLOAT, OFF(dem.f), 0, 0, 1e5, 1, 0, 0, SEC_DEM, "Hz", NULL, "drive frequency"},
    {"dem.sigma", T_FLOAT, OFF(dem.sigma), 0, 0, 1, 1, 0, 0, SEC_DEM, "m", NULL, "grain diameter"},
    {"dem.m", T_FLOAT, OFF(dem.m), 0, 0, 1e3, 1, 0, 0, SEC_DEM, "kg", NULL, "grain mass"},
    {"dem.E", T_FLOAT, OFF(dem.E), 0, 1e3, 1e13, 0, 0, 0, SEC_DEM, "Pa", NULL, "Young's modulus of grains and plates"},
    {"dem.nu", T_FLOAT, OFF(dem.nu), 0, -1, 0.5, 1, 1, 0, SEC_DEM, "-", NULL, "Poisson ratio"},
    {"dem.e_gg", T_FLOAT, OFF(dem.e_gg), 0, 0, 1, 1, 0, 0, SEC_DEM, "-", NULL, "grain-grain restitution of a head-on impact"},
    {"dem.e_gw", T_FLOAT, OFF(dem.e_gw), 0, 0, 1, 1, 0, 0, SEC_DEM, "-", NULL, "grain-plate restitution of a head-on impact"},
    {"dem.mu_gg", T_FLOAT, OFF(dem.mu_gg), 0, 0, 10, 0, 0, 0, SEC_DEM, "-", NULL, "grain-grain Coulomb friction coefficient"},
    {"dem.mu_gw", T_FLOAT, OFF(dem.mu_gw), 0, 0, 10, 0, 0, 0, SEC_DEM, "-", NULL, "grain-plate Coulomb friction coefficient"},
    {"dem.g", T_FLOAT, OFF(dem.g), 0, 0, 1e4, 0, 0, 0, SEC_DEM, "m/s^2", NULL, "gravity"},
    {"dem.dt_per_tc", T_FLOAT, OFF(dem.dt_per_tc), 0, 10, 1e5, 0, 0, 0, SEC_DEM, "steps per contact time", NULL,
     "time step = t_c / dt_per_tc, t_c = Hertz contact time at the peak plate speed"},
    {"dem.v0", T_FLOAT, OFF(dem.v0), 0, 0, 100, 0, 0, 0, SEC_DEM, "sigma f", NULL, "std of each initial velocity component"},
    {"dem.skin", T_FLOAT, OFF(dem.skin), 0, 0, 1, 1, 0, 0, SEC_DEM, "sigma", NULL, "Verlet skin of the neighbour list"},
    {"dem.max_overlap", T_FLOAT, OFF(dem.max_overlap), 0, 0, 0.2, 1, 0, 0, SEC_DEM, "sigma", NULL,
     "largest overlap tolerated before the run fails (raise it with a softer dem.E)"},
    {"dem.T_absorb", T_FLOAT, OFF(dem.T_absorb), 0, 0, 1e6, 1, 0, 0, SEC_DEM, "m (sigma f)^2", NULL,
     "absorbing threshold: T below it until the end of the run"},
    {"dem.seed", T_INT, OFF(dem.seed), 0, -1, 4294967295.0, 0, 0, 0, SEC_DEM, "-", NULL, "seed of the DEM run; -1 = run.seed"},
    {"dem.phase", T_BOOL, OFF(dem.phase), 0, 0, 0, 0, 0, 0, SEC_DEM, "-", NULL,
     "compute vertical phases and the synchronization degree s"},
    {"dem.sort", T_BOOL, OFF(dem.sort), 0, 0, 0, 0, 0, 0, SEC_DEM, "-", NULL,
     "re-sort the grains into cell order at every neighbour-list build (speed only: memory locality, "
     "one strip of the box per thread; the trajectory changes only by round-off in the order of force sums)"},
    {"dem.skip", T_BOOL, OFF(dem.skip), 0, 0, 0, 0, 0, 0, SEC_DEM, "-", NULL,
     "free-flight skipping: grains touching nothing advance in one jump to the first step a contact could "
     "begin; the same numbers as the stepped engine, bit for bit; used where a period has >= 5000 steps "
     "(it pays there); further threads (an explicit run.threads; automatic gives one) step the cell's two "
     "halves side by side while they cannot meet and share the neighbour-list builds, with the same numbers"},
    {"dem.contact", T_ENUM, OFF(dem.contact), SZ(dem.contact), 0, 0, 0, 0, 0, SEC_DEM, "-", "vibro|lammps",
     "contact law and integration: vibro's own (second order in dt) or what LAMMPS 29Sep2021 computes for "
     "this cell (pair granular + fix wall/gran + fix nve/sphere, term by term; docs/dem_lammps.md)"},
    /* kinetic theory */
    {"theory.phi_min", T_FLOAT, OFF(theory.phi_min), 0, 1e-6, PHI_HEX, 0, 1, 0, SEC_THEORY, "-", NULL, "first packing fraction"},
    {"theory.phi_max", T_FLOAT, OFF(theory.phi_max), 0, 1e-6, PHI_HEX, 0, 1, 0, SEC_THEORY, "-", NULL, "last packing fraction"},
    {"theory.phi_step", T_FLOAT, OFF(theory.phi_step), 0, 0, 1, 1, 0, 0, SEC_THEORY, "-", NULL, "packing-fraction step"},
    {"theory.alpha", T_FLOAT, OFF(theory.alpha), 0, 0, 1, 0, 1, 0, SEC_THEORY, "-", NULL, "coefficient of restitution"},
    {"theory.delta", T_FLOAT, OFF(theory.delta), 0, 0, 1e6, 1, 0, 0, SEC_THEORY, "sigma/tau-hat", NULL, "velocity kick Delta"},
    {"theory.gamma", T_FLOAT, OFF(theory.gamma), 0, 0, 1e6, 0, 0, 0, SEC_THEORY, "1/tau-hat", NULL, "viscous drag rate"},
    {"theory.tau_s", T_FLOAT, OFF(theory.tau_s), 0, 0, BIG, 1, 0, 1, SEC_THEORY, "tau-hat", NULL, "synchronization time; \"inf\" allowed"},
    {"theory.m", T_FLOAT, OFF(theory.m), 0, 0, 1e12, 1, 0, 0, SEC_THEORY, "m", NULL, "grain mass"},
    {"theory.sigma", T_FLOAT, OFF(theory.sigma), 0, 1e-12, 1e12, 0, 0, 0, SEC_THEORY, "sigma", NULL, "grain diameter"},
    /* outputs */
    {"output.hdf5", T_STRING, OFF(output.hdf5), SZ(output.hdf5), 0, 0, 0, 0, 0, SEC_ANY, "path", NULL,
     "HDF5 results file, relative to -o DIR; \"\" = <label>.h5, \"none\" = no file"},
    {"output.trajectory", T_BOOL, OFF(output.trajectory), 0, 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "store an H5MD trajectory at frame times in the HDF5 file"},
    {"output.checkpoint", T_BOOL, OFF(output.checkpoint), 0, 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "write /checkpoint (the engine's whole state) into the HDF5 file at the end, so that "
     "`vibro run --resume` can extend the run; interrupted runs write it regardless"},
    {"output.frame_dt", T_FLOAT, OFF(output.frame_dt), 0, 0, 1e12, 0, 0, 0, SEC_ANY, "engine time", NULL,
     "interval between frames (trajectory, PNG, MP4); 0 = no frames"},
    {"output.png", T_STRING, OFF(output.png), SZ(output.png), 0, 0, 0, 0, 0, SEC_ANY, "path prefix", NULL,
     "PNG sequence prefix, e.g. \"frames/run\" gives frames/run_000000.png; \"\" = none"},
    {"output.mp4", T_STRING, OFF(output.mp4), SZ(output.mp4), 0, 0, 0, 0, 0, SEC_ANY, "path", NULL,
     "H.264 MP4 movie file; \"\" = none"},
    {"output.still", T_STRING, OFF(output.still), SZ(output.still), 0, 0, 0, 0, 0, SEC_ANY, "path", NULL,
     "PNG still of one movie frame (the frame at output.still_t); \"\" = none"},
    {"output.still_t", T_FLOAT, OFF(output.still_t), 0, -1, 1e12, 0, 0, 0, SEC_ANY, "engine time", NULL,
     "time of the still: the first frame at or after it; -1 = the last frame"},
    {"output.fps", T_FLOAT, OFF(output.fps), 0, 0, 240, 1, 0, 0, SEC_ANY, "frames/s", NULL, "movie frame rate"},
    {"output.crf", T_INT, OFF(output.crf), 0, 0, 51, 0, 0, 0, SEC_ANY, "-", NULL, "H.264 constant rate factor, lower = better"},
    {"output.preset", T_ENUM, OFF(output.preset), SZ(output.preset), 0, 0, 0, 0, 0, SEC_ANY, "-",
     "ultrafast|superfast|veryfast|faster|fast|medium|slow|slower|veryslow", "x264 preset"},
    {"output.author", T_STRING, OFF(output.author), SZ(output.author), 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "author name stored in the H5MD trajectory; \"\" = the login name"},
    {"output.h5md_units", T_ENUM, OFF(output.h5md_units), SZ(output.h5md_units), 0, 0, 0, 0, 0, SEC_ANY, "-", "reduced|si|md",
     "H5MD trajectory units: reduced (sigma, engine time; no unit attributes), si (dem: m, s, m s-1, J, kg) or "
     "md (dem: nm, ps, nm ps-1, kJ mol-1, u: units MDAnalysis converts)"},
    {"output.h5md_3d", T_BOOL, OFF(output.h5md_3d), 0, 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "cg: store the trajectory in 3D (z = 0, boundary none), for readers of 3D boxes only (MDAnalysis)"},
    /* rendering */
    {"render.view", T_ENUM, OFF(render.view), SZ(render.view), 0, 0, 0, 0, 0, SEC_ANY, "-", "top|side|oblique",
     "camera: top (x-y), side (x-z slab with plates), oblique perspective"},
    {"render.colour", T_ENUM, OFF(render.colour), SZ(render.colour), 0, 0, 0, 0, 0, SEC_ANY, "-", "energy|phase|sync|plain",
     "grain colouring: horizontal kinetic energy, vertical phase (dem), synchronization state (cg), plain"},
    {"render.scale", T_ENUM, OFF(render.scale), SZ(render.scale), 0, 0, 0, 0, 0, SEC_ANY, "-", "log|linear",
     "energy colour scale"},
    {"render.cmin", T_FLOAT, OFF(render.cmin), 0, 0, BIG, 0, 0, 0, SEC_ANY, "energy unit", NULL,
     "lower end of the energy colour range; cmin >= cmax = automatic"},
    {"render.cmax", T_FLOAT, OFF(render.cmax), 0, 0, BIG, 0, 0, 0, SEC_ANY, "energy unit", NULL,
     "upper end of the energy colour range"},
    {"render.width", T_INT, OFF(render.width), 0, 16, 8192, 0, 0, 0, SEC_ANY, "pixels", NULL, "image width, even"},
    {"render.height", T_INT, OFF(render.height), 0, 16, 8192, 0, 0, 0, SEC_ANY, "pixels", NULL, "image height, even"},
    {"render.overlay", T_BOOL, OFF(render.overlay), 0, 0, 0, 0, 0, 0, SEC_ANY, "-", NULL,
     "draw time, phi, T, label, scale bar and colour bar"},
    {"render.theme", T_ENUM, OFF(render.theme), SZ(render.theme), 0, 0, 0, 0, 0, SEC_ANY, "-", "dark|light",
     "colours: dark (screens, movies) or light (print, slides); grains keep 3:1 contrast in both"},
};
static const int nfields = (int)(sizeof fields / sizeof fields[0]);
_Static_assert(sizeof fields / sizeof fields[0] <= VB_SCENE_KEYS_MAX, "vb_scene.line needs a slot per key");

static const char *sec_name[] = {"", "cg", "dem", "theory"};

const char *vb_engine_name(vb_engine_kind k) {
    switch (k) {
    case VB_ENGINE_CG: return "cg";
    case VB_ENGINE_DEM: return "dem";
    case VB_ENGINE_THEORY: return "theory";
    }
    return "?";
}

static int engine_sec(vb_engine_kind k) { return k == VB_ENGINE_CG ? SEC_CG : k == VB_ENGINE_DEM ? SEC_DEM : SEC_THEORY; }

void vb_scene_defaults(vb_scene *sc, vb_engine_kind engine) {
    memset(sc, 0, sizeof *sc);
    sc->engine = engine;
    sc->run.duration = engine == VB_ENGINE_DEM ? 200.0 : 2000.0;
    sc->run.seed = 1;
    sc->run.sample_dt = engine == VB_ENGINE_DEM ? 0.25 : 1.0;
    sc->run.transient = -1;
    sc->run.threads = 0;

    /* the physical defaults are the engines' own (one source of truth) */
    vb_cg_params cp = vb_cg_params_default();
    sc->cg.N = cp.N;
    sc->cg.phi = cp.phi;
    sc->cg.alpha = cp.alpha;
    sc->cg.delta = cp.delta;
    sc->cg.gamma = cp.gamma;
    sc->cg.tau_s = cp.tau_s;
    sc->cg.T0 = cp.T0;
    sc->cg.seed = -1; /* run.seed */
    sc->cg.last_coll = cp.last_coll;
    sc->cg.tc = cp.tc;
    strcpy(sc->cg.neighbour, "auto");

    vb_dem_params dp = vb_dem_params_default();
    sc->dem.N = dp.N;
    sc->dem.phi = dp.phi;
    sc->dem.h = dp.h;
    sc->dem.A = dp.A;
    sc->dem.f = dp.f;
    sc->dem.sigma = dp.sigma;
    sc->dem.m = dp.m;
    sc->dem.E = dp.E;
    sc->dem.nu = dp.nu;
    sc->dem.e_gg = dp.e_gg;
    sc->dem.e_gw = dp.e_gw;
    sc->dem.mu_gg = dp.mu_gg;
    sc->dem.mu_gw = dp.mu_gw;
    sc->dem.g = dp.g;
    sc->dem.dt_per_tc = dp.dt_per_tc;
    sc->dem.v0 = 1.0;  /* a hot start: the absorbing state is then reached, not started in */
    sc->dem.skin = dp.skin;
    sc->dem.max_overlap = dp.max_overlap;
    sc->dem.T_absorb = dp.T_absorb;
    sc->dem.seed = -1; /* run.seed */
    sc->dem.phase = 1; /* scenes measure synchronization unless told not to */
    sc->dem.sort = dp.sort;
    sc->dem.skip = 1; /* free-flight skipping: the stepped engine's numbers, 6-14x faster at N = 1000 */
    strcpy(sc->dem.contact, "vibro");

    vb_theory_params tp = vb_theory_params_default();
    sc->theory.phi_min = tp.phi_min;
    sc->theory.phi_max = tp.phi_max;
    sc->theory.phi_step = tp.phi_step;
    sc->theory.alpha = tp.alpha;
    sc->theory.delta = tp.delta;
    sc->theory.gamma = tp.gamma;
    sc->theory.tau_s = tp.tau_s;
    sc->theory.m = tp.m;
    sc->theory.sigma = tp.sigma;

    sc->output.still_t = -1;
    sc->output.fps = 30;
    sc->output.crf = 20;
    strcpy(sc->output.preset, "veryfast");
    strcpy(sc->render.view, "top");
    strcpy(sc->render.colour, "energy");
    strcpy(sc->render.scale, "log");
    strcpy(sc->render.theme, "dark");
    strcpy(sc->output.h5md_units, "reduced");
    sc->render.width = 1280;
    sc->render.height = 720;
    sc->render.overlay = 1;
}

int vb_scene_key_count(void) { return nfields; }

int vb_scene_key_get(int i, vb_scene_key *k) {
    if (i < 0 || i >= nfields) return -1;
    const field *f = &fields[i];
    static const vb_scene_key_type types[] = {VB_KEY_INT, VB_KEY_REAL, VB_KEY_BOOL, VB_KEY_STRING, VB_KEY_ENUM};
    k->key = f->key;
    k->type = types[f->type];
    k->lo = f->lo;
    k->hi = f->hi;
    k->lo_open = f->lo_open;
    k->hi_open = f->hi_open;
    k->allow_inf = f->allow_inf;
    k->engine = f->sec == SEC_CG ? VB_ENGINE_CG : f->sec == SEC_DEM ? VB_ENGINE_DEM : f->sec == SEC_THEORY ? VB_ENGINE_THEORY : -1;
    return 0;
}

long vb_scene_seed(const vb_scene *sc) {
    if (sc->engine == VB_ENGINE_CG && sc->cg.seed >= 0) return sc->cg.seed;
    if (sc->engine == VB_ENGINE_DEM && sc->dem.seed >= 0) return sc->dem.seed;
    return sc->run.seed;
}

/* ---- errors ---------------------------------------------------------------------------- */

static void add_err(vb_scene_errors *e, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void add_err(vb_scene_errors *e, const char *fmt, ...) {
    if (!e) return;
    if (e->n < (int)(sizeof e->msg / sizeof e->msg[0])) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(e->msg[e->n], sizeof e->msg[0], fmt, ap);
        va_end(ap);
    }
    e->n++;
}

/* ---- lookup and suggestions ------------------------------------------------------------ */

static const field *find_field(const char *key) {
    for (int i = 0; i < nfields; i++)
        if (strcmp(fields[i].key, key) == 0) return &fields[i];
    return NULL;
}

/* Levenshtein distance, case-insensitive (keys are short: a 64 x 64 table suffices). */
static int edit_distance(const char *a, const char *b) {
    int la = (int)strlen(a), lb = (int)strlen(b);
    if (la > 63) la = 63;
    if (lb > 63) lb = 63;
    int d[64][64];
    for (int i = 0; i <= la; i++) d[i][0] = i;
    for (int j = 0; j <= lb; j++) d[0][j] = j;
    for (int i = 1; i <= la; i++)
        for (int j = 1; j <= lb; j++) {
            int c = tolower((unsigned char)a[i - 1]) != tolower((unsigned char)b[j - 1]);
            int v = d[i - 1][j] + 1;
            if (d[i][j - 1] + 1 < v) v = d[i][j - 1] + 1;
            if (d[i - 1][j - 1] + c < v) v = d[i - 1][j - 1] + c;
            d[i][j] = v;
        }
    return d[la][lb];
}

static const char *nearest_key(const char *key) {
    const char *best = NULL;
    int bd = 1 << 30;
    for (int i = 0; i < nfields; i++) {
        int dd = edit_distance(key, fields[i].key);
        /* a right name in the wrong section ("cg.h" for "dem.h") counts as close */
        const char *dot = strchr(key, '.'), *fdot = strchr(fields[i].key, '.');
        if (dot && fdot && strcmp(dot, fdot) == 0 && dd > 2) dd = 2;
        if (dd < bd) {
            bd = dd;
            best = fields[i].key;
        }
    }
    /* close enough: at most two edits, or a third of the key; never a rewrite of the whole name */
    size_t len = strlen(key);
    const char *dot = strchr(key, '.');
    size_t name_len = dot ? strlen(dot + 1) : len;
    int close = bd <= 2 || (size_t)bd * 3 <= len;
    return (close && (size_t)bd < name_len) ? best : NULL;
}

static void unknown_key(vb_scene_errors *e, const char *where, const char *key) {
    /* past the messages kept, only count: no suggestion search for what nobody will read */
    if (e && e->n >= (int)(sizeof e->msg / sizeof e->msg[0])) {
        e->n++;
        return;
    }
    const char *near = nearest_key(key);
    if (near)
        add_err(e, "%s%s: unknown key; did you mean '%s'? (see 'vibro help scene')", where, key, near);
    else
        add_err(e, "%s%s: unknown key (see 'vibro help scene' for the valid keys)", where, key);
}

/* ---- range description ----------------------------------------------------------------- */

/* A number as a scene would spell it: the shortest form that reads back to the same double, with
 * ".0" on an integral real (so 2000.0 shows as 2000.0, not as the integer 2000). */
static void fmt_real(char *buf, size_t n, double v) {
    if (isinf(v)) {
        snprintf(buf, n, "%sinf", v < 0 ? "-" : "");
        return;
    }
    if (isnan(v)) {
        snprintf(buf, n, "nan");
        return;
    }
    if (v == floor(v) && fabs(v) < 1e15) {
        snprintf(buf, n, "%.1f", v);
        return;
    }
    for (int prec = 1; prec <= 17; prec++) {
        snprintf(buf, n, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) break;
    }
}

/* A range end or a stored value: integers as integers, reals exactly (fmt_real). */
static void fmt_num(char *buf, size_t n, double v) {
    if (isfinite(v) && v == floor(v) && fabs(v) < 1e15)
        snprintf(buf, n, "%.0f", v);
    else
        fmt_real(buf, n, v);
}

static void describe_range(const field *f, char *buf, size_t n) {
    if (f->type == T_ENUM) {
        snprintf(buf, n, "one of %s", f->choices);
        return;
    }
    if (f->type == T_BOOL) {
        snprintf(buf, n, "true or false");
        return;
    }
    char lo[40], hi[40];
    fmt_num(lo, sizeof lo, f->lo);
    const char *what = f->type == T_INT ? "an integer" : "a number";
    if (f->allow_inf) { /* no upper end: every finite value from lo on, and "inf" */
        snprintf(buf, n, "%s in %c%s, inf] (\"inf\" allowed; from 1e100 on taken as inf)", what, f->lo_open ? '(' : '[', lo);
        return;
    }
    fmt_num(hi, sizeof hi, f->hi);
    snprintf(buf, n, "%s in %c%s, %s%c", what, f->lo_open ? '(' : '[', lo, hi, f->hi_open ? ')' : ']');
}

static void range_error(vb_scene_errors *e, const char *where, const field *f, const char *value) {
    char r[200];
    describe_range(f, r, sizeof r);
    if (f->unit && strcmp(f->unit, "-") != 0)
        add_err(e, "%s%s = %s: must be %s (unit: %s)", where, f->key, value, r, f->unit);
    else
        add_err(e, "%s%s = %s: must be %s (dimensionless)", where, f->key, value, r);
}

/* ---- assigning values ------------------------------------------------------------------ */

static int check_number(const field *f, double v) {
    if (isnan(v)) return 0;
    if (isinf(v)) return v > 0 && f->allow_inf;
    if (f->lo_open ? !(v > f->lo) : !(v >= f->lo)) return 0;
    if (f->allow_inf) return 1; /* any finite value up to infinity */
    double hi = f->hi;
    if (f->hi_open ? !(v < hi) : !(v <= hi)) return 0;
    return 1;
}

static void store_number(vb_scene *sc, const field *f, double v) {
    char *base = (char *)sc + f->off;
    if (f->type == T_INT) {
        if (f->off == OFF(render.width) || f->off == OFF(render.height) || f->off == OFF(run.threads) ||
            f->off == OFF(output.crf))
            *(int *)base = (int)v;
        else
            *(long *)base = (long)v;
    } else if (f->type == T_BOOL) {
        *(int *)base = v != 0;
    } else {
        /* a time beyond 1e100 is never reached: it is infinity (the theory's root bracketing
         * failed at tau_s = 1e300, and the engines treat inf exactly) */
        *(double *)base = f->allow_inf && v >= INF_FROM ? INFINITY : v;
    }
}

static double load_number(const vb_scene *sc, const field *f) {
    const char *base = (const char *)sc + f->off;
    if (f->type == T_INT) {
        if (f->off == OFF(render.width) || f->off == OFF(render.height) || f->off == OFF(run.threads) ||
            f->off == OFF(output.crf))
            return *(const int *)base;
        return (double)*(const long *)base;
    }
    if (f->type == T_BOOL) return *(const int *)base;
    return *(const double *)base;
}

static int enum_ok(const field *f, const char *v) {
    const char *p = f->choices;
    size_t n = strlen(v);
    while (p && *p) {
        const char *bar = strchr(p, '|');
        size_t len = bar ? (size_t)(bar - p) : strlen(p);
        if (len == n && strncmp(p, v, n) == 0) return 1;
        p = bar ? bar + 1 : NULL;
    }
    return 0;
}

/* Assign a value given as text (from --set). */
static int assign_text(vb_scene *sc, const field *f, const char *text, const char *where, vb_scene_errors *e) {
    char *end = NULL;
    switch (f->type) {
    case T_INT:
    case T_FLOAT: {
        /* one numeric path: "inf" only where infinity is meaningful (check_number), integers
         * must have no fractional part */
        double v;
        if (f->type == T_FLOAT && (!strcmp(text, "inf") || !strcmp(text, "infinity") || !strcmp(text, "Inf"))) {
            v = INFINITY;
        } else {
            errno = 0;
            v = strtod(text, &end);
            if (end == text || *end || errno || !isfinite(v) || (f->type == T_INT && v != floor(v))) {
                range_error(e, where, f, text);
                return 1;
            }
        }
        if (!check_number(f, v)) {
            range_error(e, where, f, text);
            return 1;
        }
        store_number(sc, f, v);
        return 0;
    }
    case T_BOOL: {
        int v;
        if (!strcmp(text, "true") || !strcmp(text, "1") || !strcmp(text, "yes") || !strcmp(text, "on"))
            v = 1;
        else if (!strcmp(text, "false") || !strcmp(text, "0") || !strcmp(text, "no") || !strcmp(text, "off"))
            v = 0;
        else {
            range_error(e, where, f, text);
            return 1;
        }
        store_number(sc, f, v);
        return 0;
    }
    case T_ENUM:
        if (!enum_ok(f, text)) {
            range_error(e, where, f, text);
            return 1;
        }
        /* fall through */
    case T_STRING: {
        if (strlen(text) >= f->size) {
            add_err(e, "%s%s: value is %zu characters long; at most %zu allowed", where, f->key, strlen(text), f->size - 1);
            return 1;
        }
        char *dst = (char *)sc + f->off;
        strcpy(dst, text);
        return 0;
    }
    }
    return 1;
}

/* Assign a value from a libconfig setting (type-checked). */
static int assign_setting(vb_scene *sc, const field *f, config_setting_t *s, const char *where, vb_scene_errors *e) {
    int t = config_setting_type(s);
    char shown[128];
    switch (t) {
    case CONFIG_TYPE_INT:
    case CONFIG_TYPE_INT64:
        snprintf(shown, sizeof shown, "%lld", (long long)config_setting_get_int64(s));
        if (f->type == T_INT || f->type == T_FLOAT) {
            double v = (double)config_setting_get_int64(s);
            if (!check_number(f, v)) {
                range_error(e, where, f, shown);
                return 1;
            }
            store_number(sc, f, v);
            return 0;
        }
        break;
    case CONFIG_TYPE_FLOAT: {
        double v = config_setting_get_float(s);
        fmt_real(shown, sizeof shown, v);
        if (f->type == T_FLOAT) {
            if (!check_number(f, v)) {
                range_error(e, where, f, shown);
                return 1;
            }
            store_number(sc, f, v);
            return 0;
        }
        if (f->type == T_INT) {
            range_error(e, where, f, shown);
            return 1;
        }
        break;
    }
    case CONFIG_TYPE_BOOL:
        snprintf(shown, sizeof shown, "%s", config_setting_get_bool(s) ? "true" : "false");
        if (f->type == T_BOOL) {
            store_number(sc, f, config_setting_get_bool(s));
            return 0;
        }
        break;
    case CONFIG_TYPE_STRING: {
        const char *v = config_setting_get_string(s);
        snprintf(shown, sizeof shown, "\"%.100s\"", v);
        if (f->type == T_STRING || f->type == T_ENUM) return assign_text(sc, f, v, where, e);
        if (f->type == T_FLOAT && f->allow_inf) return assign_text(sc, f, v, where, e);
        break;
    }
    default:
        snprintf(shown, sizeof shown, "(a list, array or group)");
        break;
    }
    char r[200];
    describe_range(f, r, sizeof r);
    if (f->type == T_STRING) snprintf(r, sizeof r, "a string in double quotes");
    add_err(e, "%s%s = %s: wrong type; must be %s", where, f->key, shown, r);
    return 1;
}

static int section_allowed(const vb_scene *sc, const field *f, const char *where, vb_scene_errors *e) {
    if (f->sec == SEC_ANY || f->sec == engine_sec(sc->engine)) return 1;
    add_err(e, "%s%s: key of engine '%s', but this scene's engine is '%s'", where, f->key, sec_name[f->sec],
            vb_engine_name(sc->engine));
    return 0;
}

/* ---- loading ------------------------------------------------------------------------------ */

static int parse_engine(const char *v, vb_engine_kind *k) {
    if (!strcmp(v, "cg")) *k = VB_ENGINE_CG;
    else if (!strcmp(v, "dem")) *k = VB_ENGINE_DEM;
    else if (!strcmp(v, "theory")) *k = VB_ENGINE_THEORY;
    else return 0;
    return 1;
}

static void load_panels(vb_scene *sc, config_setting_t *list, const char *name, vb_scene_errors *e);

static int load_config(vb_scene *sc, config_t *cfg, const char *name, vb_scene_errors *e) {
    int before = e ? e->n : 0;
    config_setting_t *root = config_root_setting(cfg);
    vb_engine_kind kind = VB_ENGINE_CG;
    const char *ev = NULL;
    config_setting_t *es = config_setting_get_member(root, "engine");
    if (!es) {
        add_err(e, "%s: missing key 'engine' (one of cg, dem, theory)", name);
    } else if (config_setting_type(es) != CONFIG_TYPE_STRING || !(ev = config_setting_get_string(es)) ||
               !parse_engine(ev, &kind)) {
        add_err(e, "%s:%d: engine = %s: must be one of \"cg\", \"dem\", \"theory\"", name, config_setting_source_line(es),
                ev ? ev : "(not a string)");
    }
    char keep_source[sizeof sc->source];
    snprintf(keep_source, sizeof keep_source, "%s", sc->source);
    vb_scene_defaults(sc, kind);
    snprintf(sc->source, sizeof sc->source, "%s", keep_source);

    int n = config_setting_length(root);
    for (int i = 0; i < n; i++) {
        config_setting_t *s = config_setting_get_elem(root, (unsigned)i);
        const char *sname = config_setting_name(s);
        char where[600];
        snprintf(where, sizeof where, "%s:%d: ", name, config_setting_source_line(s));
        if (!strcmp(sname, "engine")) continue;
        if (!strcmp(sname, "panels")) {
            load_panels(sc, s, name, e);
            continue;
        }
        if (config_setting_type(s) != CONFIG_TYPE_GROUP) {
            unknown_key(e, where, sname);
            continue;
        }
        int m = config_setting_length(s);
        for (int j = 0; j < m; j++) {
            config_setting_t *c = config_setting_get_elem(s, (unsigned)j);
            char key[256];
            snprintf(key, sizeof key, "%s.%s", sname, config_setting_name(c));
            snprintf(where, sizeof where, "%s:%d: ", name, config_setting_source_line(c));
            const field *f = find_field(key);
            if (!f) {
                unknown_key(e, where, key);
                continue;
            }
            if (!section_allowed(sc, f, where, e)) continue;
            if (assign_setting(sc, f, c, where, e) == 0) sc->line[f - fields] = config_setting_source_line(c);
        }
    }
    return e ? e->n - before : 0;
}

/* panels = ( { name = "..."; label = "..."; scene = "..."; set = ("k=v", ...); }, ... ); */
static void load_panels(vb_scene *sc, config_setting_t *list, const char *name, vb_scene_errors *e) {
    int line = config_setting_source_line(list);
    if (!config_setting_is_list(list) && !config_setting_is_array(list)) {
        add_err(e, "%s:%d: panels: must be a list of groups, e.g. panels = ( { label = \"a\"; set = (\"cg.phi=0.1\"); } );",
                name, line);
        return;
    }
    int n = config_setting_length(list);
    if (n < 1 || n > VB_MAX_PANELS) {
        add_err(e, "%s:%d: panels: %d panels given; must be between 1 and %d", name, line, n, VB_MAX_PANELS);
        if (n > VB_MAX_PANELS) n = VB_MAX_PANELS;
    }
    sc->npanels = n;
    for (int k = 0; k < n; k++) {
        config_setting_t *g = config_setting_get_elem(list, (unsigned)k);
        vb_scene_panel *pn = &sc->panels[k];
        memset(pn, 0, sizeof *pn);
        int gl = config_setting_source_line(g);
        if (!config_setting_is_group(g)) {
            add_err(e, "%s:%d: panels[%d]: must be a group { label = ...; set = (...); }", name, gl, k);
            continue;
        }
        int m = config_setting_length(g);
        for (int j = 0; j < m; j++) {
            config_setting_t *c = config_setting_get_elem(g, (unsigned)j);
            const char *cn = config_setting_name(c);
            int cl = config_setting_source_line(c);
            char *dst = NULL;
            size_t dsz = 0;
            if (!strcmp(cn, "name")) dst = pn->name, dsz = sizeof pn->name;
            else if (!strcmp(cn, "label")) dst = pn->label, dsz = sizeof pn->label;
            else if (!strcmp(cn, "scene")) dst = pn->scene, dsz = sizeof pn->scene;
            if (dst) {
                const char *v = config_setting_get_string(c);
                if (!v || strlen(v) >= dsz)
                    add_err(e, "%s:%d: panels[%d].%s: must be a string of at most %zu characters", name, cl, k, cn, dsz - 1);
                else
                    snprintf(dst, dsz, "%s", v);
            } else if (!strcmp(cn, "set")) {
                int ns = config_setting_length(c);
                if (config_setting_type(c) != CONFIG_TYPE_LIST && config_setting_type(c) != CONFIG_TYPE_ARRAY) {
                    add_err(e, "%s:%d: panels[%d].set: must be a list of \"key=value\" strings", name, cl, k);
                    continue;
                }
                if (ns > VB_MAX_PANEL_SETS) {
                    add_err(e, "%s:%d: panels[%d].set: %d overrides; at most %d allowed", name, cl, k, ns, VB_MAX_PANEL_SETS);
                    ns = VB_MAX_PANEL_SETS;
                }
                for (int q = 0; q < ns; q++) {
                    const char *v = config_setting_get_string_elem(c, (unsigned)q);
                    if (!v || strlen(v) >= sizeof pn->set[0])
                        add_err(e, "%s:%d: panels[%d].set[%d]: must be a \"key=value\" string", name, cl, k, q);
                    else
                        snprintf(pn->set[pn->nset++], sizeof pn->set[0], "%s", v);
                }
            } else {
                add_err(e, "%s:%d: panels[%d].%s: unknown key (allowed: name, label, scene, set)", name, cl, k, cn);
            }
        }
    }
}

static void default_label(vb_scene *sc, const char *path) {
    if (sc->run.label[0]) return;
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    snprintf(sc->run.label, sizeof sc->run.label, "%s", b);
    char *dot = strrchr(sc->run.label, '.');
    if (dot && dot != sc->run.label) *dot = '\0';
}

/* ---- reading the text ------------------------------------------------------------------- */

/* Debian's libconfig (1.5) reads a decimal integer without the L suffix as a 32-bit int and
 * wraps it silently (4294969296 becomes 2000, 3000000000 becomes -1294967296), and a hex literal
 * above 0x7fffffff likewise. Before libconfig sees the text, every integer literal outside a
 * string or comment that does not fit in 32 bits gets the L suffix (libconfig then stores it as
 * a 64-bit integer, which the range checks see whole), and one that does not fit in 64 bits is an
 * error naming its line. The same pass counts the settings and list elements: libconfig's
 * parser takes time quadratic in their number (8000 unknown keys: 16 s), so a scene has at most
 * VB_SCENE_MAX_ITEMS of them (every key and six full panels are about 300), and names of at most
 * VB_SCENE_MAX_NAME characters: the worst accepted scene then parses in about 0.3 s. @include is refused:
 * a scene is one file (other scenes enter through panels[].scene), and an included file would
 * escape these checks. Lines are kept, so libconfig's line numbers stay the file's. */
static char *prescan(const char *src, size_t len, const char *name, vb_scene_errors *e) {
    char *out = malloc(2 * len + 1);
    if (!out) {
        add_err(e, "%s: out of memory reading the scene", name);
        return NULL;
    }
    size_t o = 0, i = 0;
    int line = 1, items = 0, bad = 0;
    while (i < len) {
        char c = src[i];
        if (c == '\0') {
            add_err(e, "%s:%d: a NUL byte in the scene file (not a text file?)", name, line);
            bad = 1;
            break;
        }
        if (c == '#' || (c == '/' && i + 1 < len && src[i + 1] == '/')) { /* comment to end of line */
            while (i < len && src[i] != '\n') out[o++] = src[i++];
            continue;
        }
        if (c == '/' && i + 1 < len && src[i + 1] == '*') { /* block comment */
            out[o++] = src[i++];
            out[o++] = src[i++];
            while (i < len && !(src[i] == '*' && i + 1 < len && src[i + 1] == '/')) {
                if (src[i] == '\n') line++;
                out[o++] = src[i++];
            }
            continue;
        }
        if (c == '"') { /* string, with backslash escapes */
            out[o++] = src[i++];
            while (i < len && src[i] != '"') {
                if (src[i] == '\\' && i + 1 < len) out[o++] = src[i++];
                if (src[i] == '\n') line++;
                out[o++] = src[i++];
            }
            if (i < len) out[o++] = src[i++];
            items++;
            continue;
        }
        if (c == '@') {
            add_err(e, "%s:%d: @include and other @ directives are not supported in scenes (a scene is one file; "
                       "panels[].scene names other scenes)", name, line);
            bad = 1;
            while (i < len && src[i] != '\n') i++;
            continue;
        }
        if (isalpha((unsigned char)c) || c == '*') { /* a name (true/false included) */
            size_t s0 = i;
            while (i < len && (isalnum((unsigned char)src[i]) || strchr("-_*", src[i]))) out[o++] = src[i++];
            if (i - s0 > VB_SCENE_MAX_NAME) {
                add_err(e, "%s:%d: %.40s...: a name of %zu characters; scene names have at most %d", name, line, src + s0,
                        i - s0, VB_SCENE_MAX_NAME);
                bad = 1;
            }
            continue;
        }
        int sign = (c == '+' || c == '-') && i + 1 < len && isdigit((unsigned char)src[i + 1]);
        if (isdigit((unsigned char)c) || sign) {
            size_t s0 = i;
            if (sign) i++;
            int hex = src[i] == '0' && i + 1 < len && (src[i + 1] == 'x' || src[i + 1] == 'X');
            if (hex) {
                i += 2;
                while (i < len && isxdigit((unsigned char)src[i])) i++;
            } else {
                while (i < len && isdigit((unsigned char)src[i])) i++;
            }
            if (!hex && i < len && (src[i] == '.' || src[i] == 'e' || src[i] == 'E')) { /* a float: as written */
                while (i < len && (isalnum((unsigned char)src[i]) || src[i] == '.' ||
                                   ((src[i] == '+' || src[i] == '-') && (src[i - 1] == 'e' || src[i - 1] == 'E'))))
                    i++;
                memcpy(out + o, src + s0, i - s0);
                o += i - s0;
                continue;
            }
            char lit[64];
            size_t ll = i - s0;
            int has_l = i < len && src[i] == 'L';
            if (ll >= sizeof lit) ll = sizeof lit - 1;
            memcpy(lit, src + s0, ll);
            lit[ll] = '\0';
            errno = 0;
            int fits32;
            if (hex) {
                unsigned long long u = strtoull(lit, NULL, 16);
                if (errno || u > (unsigned long long)INT64_MAX || i - s0 >= sizeof lit) errno = ERANGE;
                fits32 = u <= (unsigned long long)INT32_MAX;
            } else {
                long long v = strtoll(lit, NULL, 10);
                if (i - s0 >= sizeof lit) errno = ERANGE;
                fits32 = v >= INT32_MIN && v <= INT32_MAX;
            }
            if (errno == ERANGE) {
                add_err(e, "%s:%d: %.*s: integer does not fit in 64 bits (no scene key takes a value that large)", name,
                        line, (int)(i - s0 > 40 ? 40 : i - s0), src + s0);
                bad = 1;
            }
            memcpy(out + o, src + s0, i - s0);
            o += i - s0;
            if (!fits32 && !has_l) out[o++] = 'L';
            continue;
        }
        if (c == '=' || c == ':' || c == ',') items++;
        if (c == '\n') line++;
        out[o++] = src[i++];
    }
    out[o] = '\0';
    if (items > VB_SCENE_MAX_ITEMS) {
        add_err(e, "%s: %d settings and list elements: a scene may have at most %d (every key of an engine "
                   "and six full panels are about 300)", name, items, VB_SCENE_MAX_ITEMS);
        bad = 1;
    }
    if (bad) {
        free(out);
        return NULL;
    }
    return out;
}

/* Parse text (len bytes) named name into sc. */
static int load_text(vb_scene *sc, const char *text, size_t len, const char *name, vb_scene_errors *e) {
    int before = e ? e->n : 0;
    if (len > VB_SCENE_MAX_BYTES) {
        add_err(e, "%s: %zu bytes: a scene may be at most %d bytes (a resolved scene with every key is about 3000)", name,
                len, VB_SCENE_MAX_BYTES);
        return 1;
    }
    char *clean = prescan(text, len, name, e);
    if (!clean) return e ? e->n - before : 1;
    config_t cfg;
    config_init(&cfg);
    if (!config_read_string(&cfg, clean)) {
        add_err(e, "%s:%d: syntax error: %s", name, config_error_line(&cfg), config_error_text(&cfg));
        config_destroy(&cfg);
        free(clean);
        return e ? e->n - before : 1;
    }
    free(clean);
    load_config(sc, &cfg, name, e);
    config_destroy(&cfg);
    return e ? e->n - before : 0;
}

int vb_scene_load(vb_scene *sc, const char *path, vb_scene_errors *e) {
    int before = e ? e->n : 0;
    /* only a regular file: a FIFO would block the read forever, a directory gives libconfig's
     * "input in flex scanner failed"; opened without blocking, then checked on the open file */
    struct stat st;
    if (stat(path, &st) != 0) {
        add_err(e, "%s: cannot open scene file: %s", path, strerror(errno));
        return 1;
    }
    if (!S_ISREG(st.st_mode)) {
        add_err(e, "%s: not a regular file (a %s); a scene must be a libconfig text file", path,
                S_ISDIR(st.st_mode) ? "directory" : S_ISFIFO(st.st_mode) ? "FIFO" : S_ISSOCK(st.st_mode) ? "socket"
                                                                                                       : "device");
        return 1;
    }
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY);
    if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        add_err(e, "%s: cannot open scene file: %s", path, fd < 0 ? strerror(errno) : "not a regular file");
        if (fd >= 0) close(fd);
        return 1;
    }
    if (st.st_size > VB_SCENE_MAX_BYTES) {
        add_err(e, "%s: %lld bytes: a scene may be at most %d bytes (a resolved scene with every key is about 3000)",
                path, (long long)st.st_size, VB_SCENE_MAX_BYTES);
        close(fd);
        return 1;
    }
    char *buf = malloc((size_t)VB_SCENE_MAX_BYTES + 2);
    size_t len = 0;
    ssize_t got = 0;
    /* read to the end (the file may have grown since fstat): one byte more than allowed is enough to refuse */
    while (buf && len <= (size_t)VB_SCENE_MAX_BYTES &&
           (got = read(fd, buf + len, (size_t)VB_SCENE_MAX_BYTES + 1 - len)) > 0)
        len += (size_t)got;
    int rerr = got < 0 ? errno : 0;
    close(fd);
    if (!buf || rerr) {
        add_err(e, "%s: cannot read scene file: %s", path, buf ? strerror(rerr) : "out of memory");
        free(buf);
        return 1;
    }
    buf[len] = '\0';
    snprintf(sc->source, sizeof sc->source, "%s", path);
    load_text(sc, buf, len, path, e);
    free(buf);
    snprintf(sc->source, sizeof sc->source, "%s", path);
    default_label(sc, path);
    return e ? e->n - before : 0;
}

int vb_scene_load_string(vb_scene *sc, const char *text, const char *name, vb_scene_errors *e) {
    int before = e ? e->n : 0;
    sc->source[0] = '\0';
    load_text(sc, text, strlen(text), name, e);
    default_label(sc, name);
    return e ? e->n - before : 0;
}

static int scene_set_where(vb_scene *sc, const char *assignment, const char *where, vb_scene_errors *e);

int vb_scene_set(vb_scene *sc, const char *assignment, vb_scene_errors *e) {
    return scene_set_where(sc, assignment, "--set ", e);
}

static int scene_set_where(vb_scene *sc, const char *assignment, const char *where, vb_scene_errors *e) {
    const char *eq = strchr(assignment, '=');
    if (!eq || eq == assignment) {
        add_err(e, "%s%s: expected key=value (e.g. cg.phi=0.4)", where, assignment);
        return 1;
    }
    char key[256];
    size_t kl = (size_t)(eq - assignment);
    if (kl >= sizeof key) kl = sizeof key - 1;
    memcpy(key, assignment, kl);
    key[kl] = '\0';
    const char *val = eq + 1;
    if (!strcmp(key, "engine")) {
        add_err(e, "%sengine=...: the engine is fixed by the scene file; use a scene of that engine", where);
        return 1;
    }
    const field *f = find_field(key);
    if (!f) {
        unknown_key(e, where, key);
        return 1;
    }
    if (!section_allowed(sc, f, where, e)) return 1;
    /* strip surrounding quotes of string values */
    char buf[600];
    snprintf(buf, sizeof buf, "%s", val);
    size_t bl = strlen(buf);
    if (bl >= 2 && buf[0] == '"' && buf[bl - 1] == '"') {
        buf[bl - 1] = '\0';
        memmove(buf, buf + 1, bl - 1);
    }
    int bad = assign_text(sc, f, buf, where, e);
    if (!bad) sc->line[f - fields] = -1;
    return bad;
}

/* ---- validation of combinations ------------------------------------------------------------ */

static int ends_with(const char *s, const char *suf) {
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && strcmp(s + a - b, suf) == 0;
}

/* Where a key's value came from, as a message prefix: "scene.cfg:12: ", "--set " or "" (a
 * default); combination errors name the place of their first key. */
static const char *key_where(const vb_scene *sc, const char *key, char *buf, size_t n) {
    const field *f = find_field(key);
    int line = f ? sc->line[f - fields] : 0;
    if (line > 0 && sc->source[0])
        snprintf(buf, n, "%s:%d: ", sc->source, line);
    else if (line < 0)
        snprintf(buf, n, "--set ");
    else
        buf[0] = '\0';
    return buf;
}

int vb_scene_validate(const vb_scene *sc, vb_scene_errors *e) {
    char w[600];
#define AT(key) key_where(sc, key, w, sizeof w)
    int before = e ? e->n : 0;
    /* every field again (defaults and programmatic edits included) */
    for (int i = 0; i < nfields; i++) {
        const field *f = &fields[i];
        if (f->sec != SEC_ANY && f->sec != engine_sec(sc->engine)) continue;
        if (f->type == T_INT || f->type == T_FLOAT) {
            double v = load_number(sc, f);
            if (!check_number(f, v)) {
                char s[64];
                fmt_num(s, sizeof s, v);
                range_error(e, AT(f->key), f, s);
            }
        } else if (f->type == T_ENUM) {
            const char *v = (const char *)sc + f->off;
            if (!enum_ok(f, v)) range_error(e, AT(f->key), f, v);
        }
    }
    const vb_scene_run *r = &sc->run;
    if (r->sample_dt > r->duration)
        add_err(e, "%srun.sample_dt = %g: must not exceed run.duration = %g (engine time units)", AT("run.sample_dt"),
                r->sample_dt, r->duration);
    if (r->duration / r->sample_dt > 1e8)
        add_err(e, "%srun.sample_dt = %g: gives %.3g samples over run.duration = %g; at most 1e8 allowed",
                AT("run.sample_dt"), r->sample_dt, r->duration / r->sample_dt, r->duration);
    if (sc->engine == VB_ENGINE_CG && check_number(find_field("cg.N"), (double)sc->cg.N) &&
        check_number(find_field("cg.phi"), sc->cg.phi)) {
        double L = sqrt(M_PI * (double)sc->cg.N / (4.0 * sc->cg.phi));
        /* three cells of one diameter for the periodic collision search (the engine's own check) */
        if (L < 3.0)
            add_err(e, "%scg.N = %ld with cg.phi = %g: box side L = sqrt(pi N / (4 phi)) = %.3g sigma; must be at least 3 sigma "
                    "(more disks or lower phi)", AT("cg.N"), sc->cg.N, sc->cg.phi, L);
        else if (sc->cg.phi > vb_cg_phi_max(sc->cg.N)) {
            char v[40];
            fmt_real(v, sizeof v, sc->cg.phi);
            add_err(e, "%scg.phi = %s with cg.N = %ld: must be at most %.6f for this N (the densest initial lattice "
                    "of N sites in the square periodic box, every pair more than sigma apart; more disks reach 0.8)",
                    AT("cg.phi"), v, sc->cg.N, floor(vb_cg_phi_max(sc->cg.N) * 1e6) / 1e6);
        }
        if (sc->cg.delta == 0 && sc->cg.alpha < 1 && sc->cg.tc == 0)
            vb_log(VB_LOG_DEBUG, "cg.delta = 0 with cg.alpha < 1: purely dissipative collisions; cg.tc guards against "
                                 "inelastic collapse");
    }
    if (sc->engine == VB_ENGINE_DEM && check_number(find_field("dem.N"), (double)sc->dem.N) &&
        check_number(find_field("dem.phi"), sc->dem.phi)) {
        /* the cell grid of the neighbour search needs three cells of 1 + skin per side */
        double L = sqrt(M_PI * (double)sc->dem.N / (4.0 * sc->dem.phi)), Lmin = 3.0 * (1.0 + sc->dem.skin);
        if (L < Lmin)
            add_err(e, "%sdem.N = %ld with dem.phi = %g: box side L = sqrt(pi N / (4 phi)) = %.3g sigma; must be at least "
                    "3 (1 + dem.skin) = %.3g sigma (more grains or lower phi)", AT("dem.N"), sc->dem.N, sc->dem.phi, L, Lmin);
        if (sc->dem.A == 0)
            add_err(e, "%sdem.A = 0: the time step is set from the Hertz contact time at the peak plate speed 2 pi A f, "
                    "which is 0; use dem.A > 0 (sigma)", AT("dem.A"));
    }
    if (sc->engine == VB_ENGINE_THEORY) {
        const vb_scene_theory *t = &sc->theory;
        if (t->phi_min > t->phi_max)
            add_err(e, "%stheory.phi_min = %g: must not exceed theory.phi_max = %g", AT("theory.phi_min"), t->phi_min,
                    t->phi_max);
        else if ((t->phi_max - t->phi_min) / t->phi_step > 1e6)
            add_err(e, "%stheory.phi_step = %g: gives more than 1e6 points between phi_min and phi_max; at most 1e6 allowed",
                    AT("theory.phi_step"), t->phi_step);
    }
    const vb_scene_output *o = &sc->output;
    int frames_wanted = o->trajectory || o->png[0] || o->mp4[0] || o->still[0];
    if (frames_wanted && sc->engine == VB_ENGINE_THEORY)
        add_err(e, "output.trajectory/png/mp4: the theory engine has no grains; remove these outputs");
    else if (frames_wanted && o->frame_dt <= 0)
        add_err(e, "%soutput.frame_dt = %g: must be > 0 (engine time units) when output.trajectory, output.png or "
                "output.mp4 is set", AT("output.frame_dt"), o->frame_dt);
    else if (frames_wanted && r->duration / o->frame_dt > 1e6)
        add_err(e, "%soutput.frame_dt = %g: gives %.3g frames over run.duration = %g; at most 1e6 allowed",
                AT("output.frame_dt"), o->frame_dt, r->duration / o->frame_dt, r->duration);
    if (strcmp(o->h5md_units, "reduced") && sc->engine == VB_ENGINE_CG)
        add_err(e, "%soutput.h5md_units = \"%s\": the cg engine has no physical scale (sigma and tau-hat only); use \"reduced\"",
                AT("output.h5md_units"), o->h5md_units);
    if (o->h5md_3d && sc->engine == VB_ENGINE_DEM)
        add_err(e, "%soutput.h5md_3d = true: a DEM trajectory is 3D already; the key is for cg", AT("output.h5md_3d"));
    if (o->trajectory && !strcmp(o->hdf5, "none"))
        add_err(e, "%soutput.trajectory = true: needs an HDF5 file, but output.hdf5 = \"none\"", AT("output.trajectory"));
    if (o->still[0] && !ends_with(o->still, ".png"))
        add_err(e, "%soutput.still = \"%s\": must end in .png", AT("output.still"), o->still);
    if (o->mp4[0] && !ends_with(o->mp4, ".mp4"))
        add_err(e, "%soutput.mp4 = \"%s\": must end in .mp4", AT("output.mp4"), o->mp4);
    if (o->hdf5[0] && strcmp(o->hdf5, "none") && !ends_with(o->hdf5, ".h5") && !ends_with(o->hdf5, ".hdf5"))
        add_err(e, "%soutput.hdf5 = \"%s\": must end in .h5 or .hdf5 (or be \"none\")", AT("output.hdf5"), o->hdf5);
    const vb_scene_render *rd = &sc->render;
    if (rd->width % 2)
        add_err(e, "%srender.width = %d: must be even (H.264 with 4:2:0 chroma needs even sizes) (unit: pixels)",
                AT("render.width"), rd->width);
    if (rd->height % 2)
        add_err(e, "%srender.height = %d: must be even (H.264 with 4:2:0 chroma needs even sizes) (unit: pixels)",
                AT("render.height"), rd->height);
    if (o->png[0] || o->mp4[0] || o->still[0]) {
        if (!strcmp(rd->colour, "phase") && sc->engine != VB_ENGINE_DEM)
            add_err(e, "%srender.colour = \"phase\": vertical phases exist only for engine dem (this scene: %s)",
                    AT("render.colour"), vb_engine_name(sc->engine));
        if (!strcmp(rd->colour, "sync") && sc->engine != VB_ENGINE_CG)
            add_err(e, "%srender.colour = \"sync\": the synchronization state exists only for engine cg (this scene: %s)",
                    AT("render.colour"), vb_engine_name(sc->engine));
        if (!strcmp(rd->colour, "phase") && sc->engine == VB_ENGINE_DEM && !sc->dem.phase)
            add_err(e, "%srender.colour = \"phase\": needs dem.phase = true", AT("render.colour"));
        if (!strcmp(rd->view, "side") && sc->engine == VB_ENGINE_CG)
            add_err(e, "%srender.view = \"side\": the cg engine is two-dimensional; use \"top\"", AT("render.view"));
        if (rd->cmin < rd->cmax && !strcmp(rd->scale, "log") && rd->cmin <= 0)
            add_err(e, "%srender.cmin = %g: must be > 0 with render.scale = \"log\" (energy unit)", AT("render.cmin"),
                    rd->cmin);
    }
    if (sc->npanels) {
        if (!o->mp4[0] && !o->png[0] && !o->still[0])
            add_err(e, "panels: side-by-side panels need output.mp4, output.png or output.still");
        /* every panel must be a valid run on its own; its messages carry the panel's number */
        vb_scene *tmp = malloc(sizeof *tmp);
        vb_scene_errors *pe = malloc(sizeof *pe);
        if (tmp && pe) {
            for (int k = 0; k < sc->npanels; k++) {
                pe->n = 0;
                vb_scene_panel_resolve(sc, k, tmp, pe);
                for (int q = 0; q < pe->n && q < 64; q++) add_err(e, "%s", pe->msg[q]);
            }
        }
        free(tmp);
        free(pe);
    }
#undef AT
    return e ? e->n - before : 0;
}

int vb_scene_panel_resolve(const vb_scene *sc, int k, vb_scene *out, vb_scene_errors *e) {
    int before = e ? e->n : 0;
    const vb_scene_panel *pn = &sc->panels[k];
    if (pn->scene[0]) {
        char path[1100];
        const char *slash = strrchr(sc->source, '/');
        if (pn->scene[0] != '/' && slash)
            snprintf(path, sizeof path, "%.*s/%s", (int)(slash - sc->source), sc->source, pn->scene);
        else
            snprintf(path, sizeof path, "%s", pn->scene);
        vb_scene_defaults(out, VB_ENGINE_CG);
        vb_scene_load(out, path, e);
        if (out->npanels) add_err(e, "%s: panels[%d].scene = \"%s\": a panel's scene may not have panels itself",
                                  sc->source, k, pn->scene);
        /* the movie is the parent's: its render settings and frame interval apply */
        out->output.frame_dt = sc->output.frame_dt;
        out->render = sc->render;
    } else {
        *out = *sc;
    }
    out->npanels = 0;
    char where[64];
    snprintf(where, sizeof where, "panels[%d].set: ", k);
    for (int q = 0; q < pn->nset; q++) scene_set_where(out, pn->set[q], where, e);
    if (pn->label[0]) {
        snprintf(out->run.label, sizeof out->run.label, "%s", pn->label);
    } else {
        char lab[128] = "";
        for (int q = 0; q < pn->nset; q++) {
            size_t l = strlen(lab);
            snprintf(lab + l, sizeof lab - l, "%s%s", q ? ", " : "", pn->set[q]);
        }
        snprintf(out->run.label, sizeof out->run.label, "%s", lab[0] ? lab : sc->run.label);
    }
    if (pn->name[0])
        snprintf(out->output.hdf5, sizeof out->output.hdf5, "%s.h5", pn->name);
    else
        snprintf(out->output.hdf5, sizeof out->output.hdf5, "%.100s_p%d.h5", sc->run.label, k + 1);
    out->output.mp4[0] = '\0';
    out->output.png[0] = '\0';
    out->output.still[0] = '\0';
    vb_scene_errors *ve = malloc(sizeof *ve);
    if (ve) {
        ve->n = 0;
        vb_scene_validate(out, ve);
        for (int q = 0; q < ve->n && q < 64; q++) add_err(e, "panels[%d]: %s", k, ve->msg[q]);
        free(ve);
    }
    return e ? e->n - before : 0;
}

/* ---- writing ------------------------------------------------------------------------------- */

static int key_applies(const vb_scene *sc, const field *f) {
    if (f->sec != SEC_ANY) return f->sec == engine_sec(sc->engine);
    if (sc->engine == VB_ENGINE_THEORY) return strncmp(f->key, "run.", 4) == 0 || !strcmp(f->key, "output.hdf5");
    return 1;
}

/* A libconfig string literal: quotes and backslashes escaped, control characters as \xNN. */
static void write_string(FILE *out, const char *v) {
    fputc('"', out);
    for (const unsigned char *p = (const unsigned char *)v; *p; p++) {
        if (*p == '"' || *p == '\\') {
            fputc('\\', out);
            fputc(*p, out);
        } else if (*p < 0x20 || *p == 0x7f) {
            fprintf(out, "\\x%02x", *p);
        } else {
            fputc(*p, out);
        }
    }
    fputc('"', out);
}

static void write_value(FILE *out, const vb_scene *sc, const field *f) {
    if (f->type == T_STRING || f->type == T_ENUM) {
        write_string(out, (const char *)sc + f->off);
    } else if (f->type == T_BOOL) {
        fputs(load_number(sc, f) != 0 ? "true" : "false", out);
    } else if (f->type == T_INT) {
        /* libconfig reads an integer beyond 32 bits only with the L suffix */
        long v = (long)load_number(sc, f);
        fprintf(out, "%ld%s", v, v > INT32_MAX || v < INT32_MIN ? "L" : "");
    } else {
        double v = load_number(sc, f);
        if (isinf(v)) {
            fputs("\"inf\"", out);
        } else {
            /* shortest representation that reads back to the same double */
            char b[64];
            for (int prec = 15; prec <= 17; prec++) {
                snprintf(b, sizeof b, "%.*g", prec, v);
                if (strtod(b, NULL) == v) break;
            }
            if (!strpbrk(b, ".eEn")) strcat(b, ".0");
            fputs(b, out);
        }
    }
}

void vb_scene_write(const vb_scene *sc, FILE *out) {
    fprintf(out, "# vibro %s resolved scene%s%s\n", VB_VERSION_STRING, sc->source[0] ? " from " : "", sc->source);
    fprintf(out, "engine = \"%s\";\n", vb_engine_name(sc->engine));
    const char *cur = NULL;
    size_t curlen = 0;
    for (int i = 0; i < nfields; i++) {
        const field *f = &fields[i];
        if (!key_applies(sc, f)) continue;
        const char *dot = strchr(f->key, '.');
        size_t sl = (size_t)(dot - f->key);
        if (!cur || sl != curlen || strncmp(cur, f->key, sl) != 0) {
            if (cur) fputs("};\n", out);
            fprintf(out, "%.*s = {\n", (int)sl, f->key);
            cur = f->key;
            curlen = sl;
        }
        fprintf(out, "  %s = ", dot + 1);
        write_value(out, sc, f);
        fputs(";\n", out);
    }
    if (cur) fputs("};\n", out);
    if (sc->npanels) {
        fputs("panels = (\n", out);
        for (int k = 0; k < sc->npanels; k++) {
            const vb_scene_panel *pn = &sc->panels[k];
            fputs("  { ", out);
            const char *keys[3] = {"name", "label", "scene"}, *vals[3] = {pn->name, pn->label, pn->scene};
            for (int q = 0; q < 3; q++) {
                if (!vals[q][0]) continue;
                fprintf(out, "%s = ", keys[q]);
                write_string(out, vals[q]);
                fputs("; ", out);
            }
            fputs("set = (", out);
            for (int q = 0; q < pn->nset; q++) {
                if (q) fputs(", ", out);
                write_string(out, pn->set[q]);
            }
            fprintf(out, "); }%s\n", k + 1 < sc->npanels ? "," : "");
        }
        fputs(");\n", out);
    }
}

char *vb_scene_to_string(const vb_scene *sc) {
    char *buf = NULL;
    size_t len = 0;
    FILE *m = open_memstream(&buf, &len);
    if (!m) return NULL;
    vb_scene_write(sc, m);
    fclose(m);
    return buf;
}

void vb_scene_visit(const vb_scene *sc, vb_scene_visit_fn fn, void *user) {
    for (int i = 0; i < nfields; i++) {
        const field *f = &fields[i];
        if (!key_applies(sc, f)) continue;
        if (f->type == T_STRING || f->type == T_ENUM)
            fn(f->key, 0, 0, (const char *)sc + f->off, f->unit, user);
        else
            fn(f->key, 1, load_number(sc, f), NULL, f->unit, user);
    }
}

void vb_scene_help(FILE *out) {
    fputs("vibro scene files (libconfig syntax)\n\n"
          "A scene names its engine and groups its keys in sections:\n\n"
          "  engine = \"cg\";            # cg (event-driven hard disks), dem (3D spheres between plates), theory\n"
          "  run = { duration = 5000.0; seed = 7; };\n"
          "  cg  = { N = 20000; phi = 0.3; tau_s = \"inf\"; };\n"
          "  output = { hdf5 = \"run.h5\"; };\n\n"
          "Every key can be overridden on the command line: vibro run SCENE --set cg.phi=0.35\n"
          "Keys of an engine section are accepted only in scenes of that engine. Numbers with an infinite\n"
          "allowed value take the string \"inf\". Units: cg uses sigma = m = 1 and the time unit tau-hat;\n"
          "dem uses grain diameters (sigma), drive periods (1/f) and grain masses (m), except where a key\n"
          "states an SI unit.\n\n",
          out);
    const char *cur = "";
    vb_scene def[3];
    vb_scene_defaults(&def[0], VB_ENGINE_CG);
    vb_scene_defaults(&def[1], VB_ENGINE_DEM);
    vb_scene_defaults(&def[2], VB_ENGINE_THEORY);
    for (int i = 0; i < nfields; i++) {
        const field *f = &fields[i];
        const char *dot = strchr(f->key, '.');
        if (strncmp(cur, f->key, (size_t)(dot - f->key) + 1) != 0) {
            fprintf(out, "[%.*s]\n", (int)(dot - f->key), f->key);
            cur = f->key;
        }
        char r[200];
        describe_range(f, r, sizeof r);
        if (f->type == T_STRING) snprintf(r, sizeof r, "a string");
        /* the default, from the defaults scene of the key's engine (cg and dem when they differ) */
        char d[160];
        FILE *m = fmemopen(d, sizeof d, "w");
        if (m) {
            int k = f->sec == SEC_DEM ? 1 : f->sec == SEC_THEORY ? 2 : 0;
            write_value(m, &def[k], f);
            if (f->sec == SEC_ANY && f->type != T_STRING && f->type != T_ENUM &&
                load_number(&def[0], f) != load_number(&def[1], f)) {
                fputs(" (cg), ", m);
                write_value(m, &def[1], f);
                fputs(" (dem)", m);
            }
            fputc('\0', m);
            fclose(m);
            d[sizeof d - 1] = '\0';
        } else {
            d[0] = '\0';
        }
        fprintf(out, "  %-20s %s\n  %-20s   %s; unit: %s; default %s\n", f->key, f->doc, "", r, f->unit, d);
    }
}
