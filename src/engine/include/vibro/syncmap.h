/// vibro synchronization map: isolated grains between the two vibrating plates (DESIGN.md 3.4).
///
/// In the absorbing state grains no longer meet, so each one is a sphere bouncing between the
/// plates z_floor(t) = A sin(2 pi t), z_ceil = z_floor + h under gravity. This module owns
///  - the isolated-grain model (vb_iso): the DEM engine's own grain-plate contact law and time
///    step (constants taken from a one-grain DEM cell, so they are the engine's by construction),
///    integrated with the engine's leapfrog only while the grain touches a plate; between
///    contacts the flight is the exact parabola and the next contact step is found by a safe
///    bracketing of the gap, so a grain costs tens of steps per impact instead of the ~1e4 steps
///    per drive period of the engine;
///  - the map (vb_syncmap_*): for each (A, h), many independent grains with seeded random
///    initial states, a transient, then the synchronization measures of vibro/sync.h.
/// Depends on the DEM engine (vibro/dem.h: constants only), the engine core (vibro/sync.h) and
/// OpenMP; knows nothing of files or the command line.
///
/// Units: those of the DEM engine: lengths in sigma, times in drive periods 1/f, velocities in
/// sigma f, accelerations in sigma f^2; the material in SI as in vb_dem_params.
#ifndef VIBRO_SYNCMAP_H
#define VIBRO_SYNCMAP_H

#include <stddef.h>
#include <stdint.h>
#include "vibro/common.h"
#include "vibro/dem.h"
#include "vibro/sync.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------- isolated grain */

/// Isolated-grain model of one (A, h) and material (immutable once created; shareable by threads).
typedef struct vb_iso vb_iso;

/// State of one grain on the engine's time grid t = step / steps_per_period.
typedef struct vb_iso_state {
    long step;           ///< time step index (time = step * dt, drive periods)
    double z;            ///< height of the centre at step, sigma
    double vh;           ///< leapfrog velocity of the half step ending at step, sigma f
    double a;            ///< plate contact acceleration at step (gravity excluded), sigma f^2
    int wall;            ///< plates touched at step: bit 1 floor, bit 2 ceiling
    long impacts_floor;  ///< floor contacts begun since vb_iso_init
    long impacts_ceil;   ///< ceiling contacts begun since vb_iso_init
    long contact_steps;  ///< time steps integrated in contact since vb_iso_init
    long searches;       ///< gap evaluations of the flight search since vb_iso_init
} vb_iso_state;

/// Constants of the model (reduced units unless stated).
typedef struct vb_iso_info {
    double A, h;         ///< drive amplitude and plate gap, sigma
    double g;            ///< gravity, sigma f^2
    double K;            ///< grain-plate Hertz constant: F = K d^(3/2) per unit mass, sigma^(-1/2) f^2
    double damp;         ///< dimensionless Tsuji damping c (= vb_dem_info.damp_gw)
    double G;            ///< damping prefactor c sqrt(m* K): F = K d^1.5 - G d^0.25 d', sigma^(-1/4) f
    double dt;           ///< time step, drive periods (= the DEM engine's)
    long steps_per_period; ///< 1 / dt
    double tc;           ///< Hertz grain-plate contact time at v_tc (no damping), drive periods
    double v_tc;         ///< speed of the contact-time definition and damping calibration, sigma f
    double e_gw_meas;    ///< restitution of the engine's calibration impact
    double max_overlap;  ///< largest overlap tolerated, sigma
} vb_iso_info;

/// Build the model for p->A, p->h and the material of p (N, phi, friction and seed unused; with
/// no horizontal motion the Mindlin force and the spin stay zero). Validation is the DEM's:
/// the message names the dem.* field, value, range and unit. NULL with err set on failure.
vb_iso *vb_iso_create(const vb_dem_params *p, vb_err *err);
void vb_iso_destroy(vb_iso *m);
void vb_iso_get_info(const vb_iso *m, vb_iso_info *info);
/// Plate height A sin(2 pi step / steps_per_period) (the engine's exact phase), sigma.
double vb_iso_floor(const vb_iso *m, long step);
/// Start a grain at time step `step` with height z (sigma) and full-step velocity vz (sigma f),
/// as vb_dem_create / vb_dem_set_grain do (contact force evaluated in place, velocity shifted
/// back half a step). VB_ERR_INPUT if z is not finite or overlaps a plate by more than
/// max_overlap.
int vb_iso_init(const vb_iso *m, vb_iso_state *s, long step, double z, double vz, vb_err *err);
/// Advance the grain to time step `step` (>= s->step). Returns VB_OK, or VB_ERR_RUNTIME when an
/// overlap exceeds max_overlap (message with step and overlap; *s is then the offending state).
int vb_iso_advance(const vb_iso *m, vb_iso_state *s, long step, vb_err *err);
/// Full-step velocity v(t) = vh + (a - g) dt / 2 (what vb_dem_get_grain reports), sigma f.
double vb_iso_velocity(const vb_iso *m, const vb_iso_state *s);
/// The engine's sample step of time t (drive periods): the first step at or after t, as
/// vb_dem_run_until(t) computes it.
long vb_iso_step_at(const vb_iso *m, double t);

/* ---------------------------------------------------------------- the map */

/// Parameters of a synchronization map. Defaults: vb_syncmap_params_default().
typedef struct vb_syncmap_params {
    vb_dem_params dem;      ///< material, f, g, dt_per_tc, v_tc, v0 (std of the initial vz, sigma f)
                            ///< and seed; A and h are set per point; default vb_dem_params_default()
    long grains;            ///< independent grains per point, in [1, 1e6]; default 512
    long periods;           ///< transient before the sampled periods, drive periods, >= 0; default 200
    int window;             ///< synchronization window, drive periods (vb_sync_params.window); default 16
    int average;            ///< measurements averaged, one at the end of each of the last periods, >= 1; default 8
    int samples_per_period; ///< samples of z, vz per drive period, in [4, 4096]; default 32
    int max_period;         ///< longest orbit period detected, drive periods, in [1, 16]; default 8
    double tol_z;           ///< coincidence tolerance on z, sigma, in (0, 0.5]; default 0.02 (vibro/sync.h)
    double ff_tol;          ///< fast-forward tolerance: a grain whose state at whole periods repeats after
                            ///< n <= max_period periods within ff_tol (sigma, and sigma f for vh) at two
                            ///< consecutive periods is on its periodic orbit and its last n periods are
                            ///< copied instead of integrated; 0 = never; in [0, 1e-4]; default 1e-9
    int threads;            ///< OpenMP threads over grains, 0 = OpenMP default; default 0
} vb_syncmap_params;

vb_syncmap_params vb_syncmap_params_default(void);
/// Check every field (message names field, value, range, unit), including the dem material at
/// the grid's extreme amplitudes A_min, A_max and a gap h. VB_OK or VB_ERR_INPUT.
int vb_syncmap_params_validate(const vb_syncmap_params *p, double A, double h, vb_err *err);

/// Highest orbit period counted in vb_syncmap_point.period_count.
#define VB_SYNCMAP_MAX_PERIOD 16

/// Results of one (A, h) point. s, s_shuffled, c, periodic: means over the `average` measurements.
typedef struct vb_syncmap_point {
    double A, h;            ///< drive amplitude and gap, sigma
    double s;               ///< synchronization degree |<exp(i theta)>| (vibro/sync.h phase)
    double s_err;           ///< bootstrap standard error of s over the grains (last measurement)
    double s_floor;         ///< random-phase floor sqrt(pi / (4 N))
    double s_shuffled;      ///< s of the shuffled control
    double c;               ///< largest group of coinciding trajectories / N
    double c_err;           ///< binomial error sqrt(c (1 - c) / N)
    int c_period;           ///< orbit period of that group at the last measurement, drive periods (0 = aperiodic)
    double jitter;          ///< that group's median repeat error at c_period, last measurement, sigma (NAN if aperiodic)
    int groups;             ///< coinciding groups at the last measurement
    double periodic;        ///< fraction of grains with a detected period
    int period_count[VB_SYNCMAP_MAX_PERIOD + 1]; ///< grains per period 0 (aperiodic) .. 16, last measurement
    double floor_rate;      ///< floor impacts per grain per drive period over the sampled periods
    double ceil_rate;       ///< ceiling impacts per grain per drive period over the sampled periods
    double fast_forwarded;  ///< fraction of grains fast-forwarded on a periodic orbit
    double dt;              ///< time step, drive periods
    double e_gw_meas;       ///< calibration restitution of the contact law
    long contact_steps;     ///< contact time steps integrated, all grains
    double wall_s;          ///< wall time of the point, s
} vb_syncmap_point;

/// Run one point (A, h): grains in parallel over params.threads (results independent of it).
int vb_syncmap_point_run(const vb_syncmap_params *p, double A, double h, vb_syncmap_point *r, vb_err *err);

/// Measure sampled trajectories with the map's protocol: z, vz are [sample][grain] (n grains,
/// nsamples = (window + average - 1) samples_per_period samples, uniform, the first at a whole
/// period); fills the synchronization fields of r (s, s_err, s_floor, s_shuffled, c, c_err,
/// c_period, groups, periodic, period_count). The DEM validation feeds engine frames here.
int vb_syncmap_measure(const vb_syncmap_params *p, size_t n, const double *z, const double *vz, long nsamples,
                       vb_syncmap_point *r, vb_err *err);
/// Sampled periods after the transient: window + average - 1.
long vb_syncmap_sampled_periods(const vb_syncmap_params *p);

/// Progress callback of vb_syncmap_run: points done out of total (called from the caller's thread).
typedef void (*vb_syncmap_progress_fn)(void *user, long done, long total);
/// Run the grid A[ia] x h[ih] into out[ia * nh + ih]. Polls vb_cancel_requested() between points:
/// VB_ERR_CANCEL with *done points finished (in order). fn may be NULL.
int vb_syncmap_run(const vb_syncmap_params *p, const double *A, size_t nA, const double *h, size_t nh,
                   vb_syncmap_point *out, long *done, vb_syncmap_progress_fn fn, void *user, vb_err *err);

#ifdef __cplusplus
}
#endif
#endif
