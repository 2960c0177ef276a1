/// vibro scenes: the validated description of one run (engine, physical parameters, duration,
/// observables, outputs). Parsed from libconfig files plus `--set key=value` overrides, validated
/// field by field against one schema table (src/io/scene.c), which is also the documentation
/// printed by `vibro help scene`. Depends on the engine's common header only.
#ifndef VIBRO_SCENE_H
#define VIBRO_SCENE_H

#include <stdio.h>
#include "vibro/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum vb_engine_kind { VB_ENGINE_CG = 0, VB_ENGINE_DEM = 1, VB_ENGINE_THEORY = 2 } vb_engine_kind;

typedef struct vb_scene_run {
    double duration;   ///< run length in engine time units (cg: tau-hat; dem: drive periods)
    long seed;         ///< master random seed
    double sample_dt;  ///< time between samples of T(t) and other series, engine units
    double transient;  ///< time discarded before steady-state averages; < 0: automatic detection
    int threads;       ///< worker threads (0 = all cores)
    double checkpoint_every; ///< wall-clock seconds between checkpoint files (0 = none)
    int stop_absorbed; ///< end the run once it is absorbing (dem: the criterion of /results/absorbing holds)
    char label[128];   ///< scene label used in output names, panels and logs
    char init[512];    ///< initial configuration file ("" = the engine's own start), relative to the working directory
} vb_scene_run;

typedef struct vb_scene_cg {
    long N;            ///< number of disks
    double phi;        ///< 2D packing fraction
    double alpha;      ///< coefficient of restitution
    double delta;      ///< velocity kick Delta, sigma / tau-hat
    double gamma;      ///< viscous drag, 1 / tau-hat
    double tau_s;      ///< synchronization time, tau-hat (INFINITY allowed)
    double T0;         ///< initial temperature, m sigma^2 / tau-hat^2
    long seed;         ///< seed (-1: use run.seed)
    double last_coll;  ///< initial time since last collision of every disk, tau-hat (0: all just collided)
    double tc;         ///< TC-model duration (Luding-McNamara): collisions of a disk within tc of its last are elastic; 0 = off
    char neighbour[16];///< "auto", "cells" or "nlist"
} vb_scene_cg;

typedef struct vb_scene_dem {
    long N;             ///< number of spheres
    double phi;         ///< 2D packing fraction pi N sigma^2 / (4 L^2)
    double h;           ///< plate gap, sigma
    double A;           ///< drive amplitude, sigma
    double f;           ///< drive frequency, Hz
    double sigma;       ///< grain diameter, m
    double m;           ///< grain mass, kg
    double E;           ///< Young's modulus, Pa
    double nu;          ///< Poisson ratio
    double e_gg;        ///< grain-grain restitution
    double e_gw;        ///< grain-plate restitution
    double mu_gg;       ///< grain-grain friction coefficient
    double mu_gw;       ///< grain-plate friction coefficient
    double g;           ///< gravity, m/s^2
    double dt_per_tc;   ///< time step = t_c / dt_per_tc (t_c at peak plate speed)
    double v0;          ///< initial velocity scale (Gaussian std per component), sigma f
    double skin;        ///< Verlet skin, sigma
    double max_overlap; ///< largest overlap tolerated before the run fails, sigma
    double T_absorb;    ///< absorbing threshold on T, m (sigma f)^2
    long seed;          ///< seed (-1: use run.seed)
    int phase;          ///< compute vertical phases (needed for s and phase colouring)
    int sort;           ///< re-sort grains into cell order at neighbour-list builds (speed only)
    int skip;           ///< free-flight skipping (vb_dem_params.skip)
    char contact[16];   ///< contact law: "vibro" (default) or "lammps"
} vb_scene_dem;

typedef struct vb_scene_theory {
    double phi_min, phi_max, phi_step; ///< packing-fraction grid
    double alpha, delta, gamma, tau_s; ///< as cg.* (tau_s INFINITY allowed)
    double m, sigma;                   ///< grain mass and diameter (code units)
} vb_scene_theory;

typedef struct vb_scene_output {
    char hdf5[512];     ///< HDF5 results file ("" = <label>.h5; "none" = no file)
    int trajectory;     ///< store H5MD trajectory at frame times
    int checkpoint;     ///< always write /checkpoint (interrupted runs write it regardless)
    double frame_dt;    ///< time between frames (trajectory / images), engine units; 0 = no frames
    char png[512];      ///< PNG sequence prefix ("" = none), e.g. "frames/run" -> frames/run_000000.png
    char mp4[512];      ///< MP4 movie path ("" = none)
    char still[512];    ///< PNG still of one frame ("" = none)
    double still_t;     ///< time of the still: the first frame at or after it; < 0 = the last frame
    double fps;         ///< movie frame rate, frames/s
    int crf;            ///< H.264 constant rate factor
    char preset[32];    ///< x264 preset
    char author[128];   ///< H5MD /h5md/author name ("" = the login name, else "unknown")
    char h5md_units[16];///< H5MD trajectory units: "reduced" (no unit attributes), "si" or "md" (dem only)
    int h5md_3d;        ///< cg: write the trajectory as 3D (z = 0, boundary none) for 3D-only readers
} vb_scene_output;

typedef struct vb_scene_render {
    char view[16];      ///< "top", "side", "oblique"
    char colour[16];    ///< "energy", "phase", "sync", "plain"
    char scale[16];     ///< energy colour scale: "log" or "linear"
    double cmin, cmax;  ///< colour range (energy units); cmin >= cmax means automatic
    int width, height;  ///< image size, pixels (even)
    int overlay;        ///< draw time / phi / T text and colour bar
    char theme[16];     ///< "dark" or "light"
} vb_scene_render;

/// One panel of a side-by-side run: the scene's own settings (or another scene file) with
/// overrides; every panel runs in lockstep and is drawn into the same movie frame.
#define VB_MAX_PANELS 6
#define VB_MAX_PANEL_SETS 16
typedef struct vb_scene_panel {
    char name[64];      ///< file stem of the panel's HDF5 output (default "<label>_p<k>")
    char label[128];    ///< panel title (default: the overrides joined)
    char scene[512];    ///< base scene file of the panel ("" = this scene), relative to this file
    int nset;           ///< number of overrides
    char set[VB_MAX_PANEL_SETS][256]; ///< "key=value" overrides applied to the base
} vb_scene_panel;

/// Room for every key of the schema (src/io/scene.c checks that it suffices).
#define VB_SCENE_KEYS_MAX 96

typedef struct vb_scene {
    vb_engine_kind engine;
    vb_scene_run run;
    vb_scene_cg cg;
    vb_scene_dem dem;
    vb_scene_theory theory;
    vb_scene_output output;
    vb_scene_render render;
    char source[512];   ///< scene file path ("" for built-in)
    int line[VB_SCENE_KEYS_MAX]; ///< per key (schema order): its line in source; 0 = default, -1 = --set
    int npanels;        ///< side-by-side panels (0 = a single run)
    vb_scene_panel panels[VB_MAX_PANELS];
} vb_scene;

/// Largest scene file or text, bytes (a resolved scene with every key is about 3 kB).
#define VB_SCENE_MAX_BYTES (256 * 1024)
/// Most settings and list elements in one scene, and the longest setting name: libconfig compares
/// every new setting's name with its group's others, so its parse time grows as items^2 x name length.
#define VB_SCENE_MAX_ITEMS 500
#define VB_SCENE_MAX_NAME 64

/// A list of validation / parse errors: all errors of a file are collected, then reported.
typedef struct vb_scene_errors {
    int n;
    char msg[64][320];
} vb_scene_errors;

/// Fill a scene with defaults for the given engine.
void vb_scene_defaults(vb_scene *sc, vb_engine_kind engine);
/// Parse a libconfig scene file; collects every problem into errs; returns number of errors.
int vb_scene_load(vb_scene *sc, const char *path, vb_scene_errors *errs);
/// Parse a libconfig scene from a string (built-in scenes, tests).
int vb_scene_load_string(vb_scene *sc, const char *text, const char *name, vb_scene_errors *errs);
/// Apply one "key=value" override; returns number of errors added.
int vb_scene_set(vb_scene *sc, const char *assignment, vb_scene_errors *errs);
/// Check ranges and combinations; returns number of errors added.
int vb_scene_validate(const vb_scene *sc, vb_scene_errors *errs);
/// Write the resolved scene (every key of the scene's engine and of run/output/render) in
/// libconfig syntax; loading it back gives the same scene.
void vb_scene_write(const vb_scene *sc, FILE *out);
/// Same, into a malloc'd string (caller frees).
char *vb_scene_to_string(const vb_scene *sc);
/// Print the documentation of every key (name, type, default, range, unit, meaning).
void vb_scene_help(FILE *out);
/// Resolve panel k of a scene with panels into a single-run scene (base scene or the panel's
/// scene file, overrides applied, outputs of movies cleared, label and HDF5 name set, validated).
/// Returns the number of errors added.
int vb_scene_panel_resolve(const vb_scene *sc, int k, vb_scene *out, vb_scene_errors *errs);
/// Effective seed for the scene's engine (section seed, else run.seed).
long vb_scene_seed(const vb_scene *sc);
/// Visit every key of the resolved scene that belongs to the scene's engine (for HDF5 attributes).
typedef void (*vb_scene_visit_fn)(const char *key, int is_number, double num, const char *str, const char *unit, void *user);
void vb_scene_visit(const vb_scene *sc, vb_scene_visit_fn fn, void *user);
const char *vb_engine_name(vb_engine_kind k);

/// One key of the schema that parses and validates scenes, for tests and tools that walk every key.
typedef enum vb_scene_key_type { VB_KEY_INT, VB_KEY_REAL, VB_KEY_BOOL, VB_KEY_STRING, VB_KEY_ENUM } vb_scene_key_type;
typedef struct vb_scene_key {
    const char *key;        ///< "section.name"
    vb_scene_key_type type;
    double lo, hi;          ///< numeric range (hi ignored when allow_inf: every finite value from lo on)
    int lo_open, hi_open;   ///< 1: the end itself is excluded
    int allow_inf;          ///< the value "inf" is accepted
    int engine;             ///< the engine whose scenes take the key (vb_engine_kind), -1 = every engine
} vb_scene_key;
/// Number of keys of the schema.
int vb_scene_key_count(void);
/// Key i (0 <= i < vb_scene_key_count()) into *k; returns 0, or -1 when i is out of range.
int vb_scene_key_get(int i, vb_scene_key *k);

#ifdef __cplusplus
}
#endif
#endif
