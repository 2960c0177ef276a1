/// vibro flat API: one handle for a cg or DEM cell built from a scene (a file and/or "key=value"
/// assignments, validated by the same table as `vibro run`), with plain C types only, so that
/// other languages can call it through a foreign-function interface (the Python module `vibro`
/// uses ctypes on libvibro). Arrays are filled into caller buffers; errors come back in a vb_err
/// (code and message naming the key, the value, the range and the unit), nothing is printed.
/// Depends on the engines, the scene module and (for vb_sim_render) the renderer.
#ifndef VIBRO_API_H
#define VIBRO_API_H

#include <stddef.h>
#include "vibro/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/// "0.1.0"
const char *vb_api_version(void);

typedef struct vb_sim vb_sim;

/// The engine a scene file names ("cg", "dem" or "theory"), or NULL with err when the file
/// cannot be loaded.
const char *vb_api_scene_engine(const char *scene_file, vb_err *err);

/// Build a cell at t = 0. scene_file: a scene file, or NULL for the defaults of engine ("cg" or
/// "dem"; ignored when a file is given, which names its own engine). sets: nsets assignments
/// "key=value" applied after the file (as `vibro run --set`). Outputs named by the scene
/// (output.*) are not written: the caller reads the state. NULL with err on bad input.
vb_sim *vb_sim_create(const char *scene_file, const char *engine, const char *const *sets, int nsets, vb_err *err);
void vb_sim_destroy(vb_sim *s);

/// "cg" or "dem".
const char *vb_sim_engine(const vb_sim *s);
/// Number of grains.
long vb_sim_n(const vb_sim *s);
/// Periodic box side L, grain diameters.
double vb_sim_box(const vb_sim *s);
/// Current time: cg tau-hat, dem drive periods.
double vb_sim_time(const vb_sim *s);
/// Instantaneous horizontal temperature (m/2)<vx^2 + vy^2>: cg m sigma^2/tau-hat^2, dem m (sigma f)^2.
double vb_sim_temperature(const vb_sim *s);
/// Advance to time t (>= the current time; engine units as vb_sim_time). VB_OK or a vb_status.
int vb_sim_run_until(vb_sim *s, double t, vb_err *err);
/// 1 once the cell is certainly absorbing (cg: no collision can happen again; dem: T below
/// dem.T_absorb), else 0.
int vb_sim_absorbing(const vb_sim *s);

/// Copy one per-grain array at the current time into out (vb_sim_n doubles): "x", "y", "z",
/// "vx", "vy", "vz" (lengths in grain diameters, velocities per engine time unit; z, vz = 0 for
/// cg), "since" (cg: time since the last collision), "phase" (DEM made with dem.phase = true: the
/// vertical phase in [0, 2 pi) as `vibro run` measures it, NAN before it is defined). VB_ERR_INPUT
/// for another name.
int vb_sim_get(vb_sim *s, const char *name, double *out, vb_err *err);

/// Apply "key=value" assignments of render.* keys to the cell's scene (validated); the next
/// vb_sim_render uses them. Other keys are refused (they would not change the running cell).
int vb_sim_set_render(vb_sim *s, const char *const *sets, int nsets, vb_err *err);
/// Image size of vb_sim_render (render.width, render.height), pixels.
void vb_sim_render_size(const vb_sim *s, int *width, int *height);
/// Draw the current state as `vibro run` draws a movie frame (render.* keys) into rgb
/// (3 * width * height bytes, rows top-down). VB_ERR_RUNTIME in builds without the renderer.
int vb_sim_render(vb_sim *s, unsigned char *rgb, vb_err *err);

/// Kinetic theory (vibro/theory.h), m = sigma = 1. Closed-form T_ss for tau_s = infinity
/// (paper eq. 8), m sigma^2/tau-hat^2; NaN with err on bad parameters.
double vb_api_theory_T_inf(double alpha, double delta, double gamma, double phi, vb_err *err);
/// Every stationary temperature at phi, increasing (T[0] = 0), into T and stable (1 stable,
/// 0 unstable, -1 marginal), at most cap; returns the number of roots, or -1 with err.
int vb_api_theory_roots(double alpha, double delta, double gamma, double tau_s, double phi, double *T, int *stable,
                        int cap, vb_err *err);
/// Saddle-node phi* and its T* (NaN when none, e.g. tau_s = inf) and the mean-free-path estimate
/// phi_c. VB_OK or VB_ERR_INPUT.
int vb_api_theory_thresholds(double alpha, double delta, double gamma, double tau_s, double *phi_star, double *T_star,
                             double *phi_c, vb_err *err);

#ifdef __cplusplus
}
#endif
#endif
