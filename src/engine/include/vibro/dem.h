/// vibro DEM engine: soft frictional spheres between two vibrating plates (DESIGN.md section 3).
/// Owns the particle state, the contact model (Hertz + Tsuji damping, Mindlin + Coulomb), the
/// velocity-Verlet integrator, the neighbour structure and the DEM observables. Depends on the
/// engine core (vibro/common.h, frame.h, stats.h), GSL, POSIX threads and OpenMP (thread
/// counts only); knows nothing of files, rendering or the command line.
///
/// Units: inputs give the material in SI and the geometry in grain diameters; the state is kept
/// in the paper's units: lengths in sigma, times in drive periods 1/f, masses in m, so velocities
/// are in sigma f and energies in m (sigma f)^2.
#ifndef VIBRO_DEM_H
#define VIBRO_DEM_H

#include <stddef.h>
#include <stdint.h>
#include "vibro/common.h"
#include "vibro/frame.h"
#include "vibro/stats.h"
#include "vibro/sync.h"

#ifdef __cplusplus
extern "C" {
#endif

/// Parameters of a DEM cell. Defaults: vb_dem_params_default() (steel beads of the paper).
typedef struct vb_dem_params {
    long N;             ///< number of spheres; default 1000
    double phi;         ///< 2D packing fraction pi N sigma^2 / (4 L^2), in (0, 0.8]; default 0.3
    double h;           ///< plate gap, sigma, in (1, 2); default 1.88
    double A;           ///< drive amplitude of both plates, sigma, in [0, 1]; default 0.105
    double f;           ///< drive frequency, Hz; default 53
    double sigma;       ///< grain diameter, m; default 2.5e-3
    double m;           ///< grain mass, kg; default 6.54e-5
    double E;           ///< Young's modulus of grains and plates, Pa; default 200e9
    double nu;          ///< Poisson ratio of grains and plates; default 0.3
    double e_gg;        ///< grain-grain normal restitution, in (0, 1]; default 0.9
    double e_gw;        ///< grain-plate normal restitution, in (0, 1]; default 0.9
    double mu_gg;       ///< grain-grain Coulomb friction coefficient, >= 0; default 0.3
    double mu_gw;       ///< grain-plate Coulomb friction coefficient, >= 0; default 0.3
    double g;           ///< gravity, m/s^2 (along -z); default 9.81
    double dt_per_tc;   ///< steps per Hertz grain-grain contact time at speed v_tc, >= 10; default 30
    double dt;          ///< time step, drive periods; 0 = automatic: t_c / dt_per_tc rounded down
                        ///< to a whole number of steps per period; default 0
    double v_tc;        ///< impact speed defining t_c and the damping calibration, sigma f;
                        ///< 0 = peak plate speed 2 pi A; default 0
    double v0;          ///< initial velocity scale (Gaussian std of each component), sigma f; default 0.5
    double skin;        ///< Verlet skin, sigma, in (0, 1]; default 0.1
    double max_overlap; ///< largest overlap tolerated before the run fails, sigma; default 0.02
    double T_absorb;    ///< absorbing threshold on T, m (sigma f)^2; default 1e-6
    long seed;          ///< random seed of the initial state; default 1
    int threads;        ///< threads of the step (the caller's and a pool owned by the cell; one when
                        ///< stepped inside a caller's OpenMP parallel region); 0 = automatic (the
                        ///< cores the 1-minute load average leaves idle, up to OMP_NUM_THREADS,
                        ///< >= 3000 grains each, at least 1); default 0
    int phase;          ///< compute vertical phases (frame phase[], sync measures); default 0
    int sort;           ///< re-sort the grains into cell order at every neighbour-list build (memory
                        ///< locality, strips per thread; speed only: the trajectory changes by round-off);
                        ///< default 1
    int contact;        ///< contact law: VB_DEM_CONTACT_VIBRO (vibro's own, see dem.c) or
                        ///< VB_DEM_CONTACT_LAMMPS (what LAMMPS 29Sep2021 pair granular hertz/material +
                        ///< tsuji + mindlin, fix wall/gran granular and fix nve/sphere compute for this
                        ///< cell, term by term; docs/dem_lammps.md); default VB_DEM_CONTACT_VIBRO
    int skip;           ///< free-flight skipping where it pays: a grain touching nothing advances in
                        ///< one jump to the first step at which a contact could begin
                        ///< (dem_freeflight.c); the same numbers as the stepped engine, bit for bit;
                        ///< further threads (threads > 0; automatic gives one) step the two halves
                        ///< of the cell side by side while they cannot meet and share the
                        ///< neighbour-list builds, with the same numbers; used when a period has at least
                        ///< VB_DEM_SKIP_MIN_STEPS steps (info.skip says); default 0 here, on in
                        ///< scenes (dem.skip)
} vb_dem_params;

/// Fewest steps per period at which vb_dem_params.skip is used: below it contacts fill too much
/// of a period and the neighbour list is rebuilt too often for skipping to pay (measured at
/// N = 1000: 1.9x the stepped engine at 7134 steps per period, 0.5x at 1950 in a dense soft cell).
#define VB_DEM_SKIP_MIN_STEPS 5000

/// Contact laws of vb_dem_params.contact.
enum { VB_DEM_CONTACT_VIBRO = 0, VB_DEM_CONTACT_LAMMPS = 1 };

/// The paper's steel beads at h = 1.88, A = 0.105, phi = 0.3, N = 1000.
vb_dem_params vb_dem_params_default(void);

/// Opaque DEM cell.
typedef struct vb_dem vb_dem;

/// Lowest packing fraction accepted: the neighbour cell grid has about 0.65 N / phi cells.
#define VB_DEM_PHI_MIN 0.01

/// Everything vb_dem_create checks before it allocates: each field's range, the box, the time
/// step (at most 2e9 steps per drive period, a contact shorter than a period), the initial
/// lattice (vb_dem_phi_max) and the start's fastest impacts (the fastest of N Gaussian components
/// of std v0 at the 1 % tail, plus a fall across the gap and the plate's peak speed 2 pi A: a
/// head-on Hertz overlap within max_overlap, a contact of at least 3.5 steps). VB_OK or VB_ERR_INPUT with a message naming the fields.
int vb_dem_params_validate(const vb_dem_params *p, vb_err *err);
/// Largest packing fraction whose lattice start fits N grains in the square periodic box with
/// every pair at least sigma apart (above phi = 0.45 the lattice is the only start): 0.8 for
/// most N, lower for some small N.
double vb_dem_phi_max(long N);

/// Validate every field of p (message names field, value, range, unit), derive the contact
/// constants, calibrate the damping and draw the initial state. NULL with err set on failure;
/// the calibration and the placement poll vb_cancel_requested() (NULL with VB_ERR_CANCEL).
vb_dem *vb_dem_create(const vb_dem_params *p, vb_err *err);
void vb_dem_destroy(vb_dem *w);

/// Advance n steps. Returns VB_OK; VB_ERR_RUNTIME (NaN, overlap beyond max_overlap, grain
/// escaped, a velocity beyond a radius per step, an impact whose Hertz contact would last
/// fewer than 3.5 steps: message with step and grain; the state is rolled back to the last good
/// checkpoint, at most one drive period earlier); VB_ERR_CANCEL when vb_cancel_requested().
int vb_dem_step(vb_dem *w, long n, vb_err *err);
/// Advance to the first step at or after time t (drive periods). Same returns as vb_dem_step.
int vb_dem_run_until(vb_dem *w, double t, vb_err *err);

/// Current time, drive periods.
double vb_dem_time(const vb_dem *w);
/// Steps taken since creation.
long vb_dem_steps(const vb_dem *w);
/// Steps per drive period (dt = 1 / steps per period).
long vb_dem_steps_per_period(const vb_dem *w);
/// Number of grains.
size_t vb_dem_n(const vb_dem *w);
/// Box side, sigma.
double vb_dem_box(const vb_dem *w);
/// Bottom plate height A sin(2 pi t) at the current time, sigma.
double vb_dem_floor(const vb_dem *w);
/// Threads the force loops use.
int vb_dem_threads(const vb_dem *w);

/// Derived constants, for reports and tests.
typedef struct vb_dem_info {
    double dt;          ///< time step, drive periods
    double dt_s;        ///< time step, s
    double tc_gg;       ///< Hertz grain-grain contact time at v_tc (no damping), s
    double tc_gw;       ///< Hertz grain-plate contact time at v_tc (no damping), s
    double v_tc;        ///< speed of the t_c definition, sigma f
    double damp_gg;     ///< dimensionless Tsuji damping c: F = K d^1.5 - c sqrt(m* K) d^0.25 d'
    double damp_gw;     ///< same for grain-plate contacts
    double K_gw;        ///< grain-plate Hertz constant K of F = K d^1.5 (reduced units, m = 1)
    double e_gg_meas;   ///< head-on restitution of the calibration impact (grain-grain)
    double e_gw_meas;   ///< same for grain-plate
    double box;         ///< box side L, sigma
    long steps_per_period;
    int rotation;       ///< rotational degrees of freedom integrated (some friction > 0)
    int skip;           ///< free-flight skipping in use (params.skip and a step that makes it pay)
} vb_dem_info;
void vb_dem_get_info(const vb_dem *w, vb_dem_info *info);

/// One grain's state (sigma, sigma f, rad f, drive periods), full-step velocities.
typedef struct vb_dem_grain {
    double x, y, z, vx, vy, vz, wx, wy, wz;
} vb_dem_grain;
/// Read grain i (velocities at the current full step).
int vb_dem_get_grain(const vb_dem *w, size_t i, vb_dem_grain *gr);
/// Read every grain at once into g[0 .. N-1] (indexed as vb_dem_get_grain); 0, or -1 when out
/// of memory.
int vb_dem_get_grains(const vb_dem *w, vb_dem_grain *g);
/// Overwrite grain i (tests, prepared states). Contact histories of i are cleared. VB_ERR_INPUT
/// (nothing changed) for a non-finite value or an overlap with a grain or plate beyond max_overlap.
int vb_dem_set_grain(vb_dem *w, size_t i, const vb_dem_grain *gr, vb_err *err);

/// Overwrite every grain at once (g[0 .. N-1], indexed as vb_dem_get_grain; positions wrapped into
/// the box), clearing every contact history. The caller checks overlaps and plates beforehand (a
/// configuration read from a file); VB_ERR_INPUT (nothing changed) for a non-finite value.
int vb_dem_set_grains(vb_dem *w, const vb_dem_grain *g, vb_err *err);

/// Horizontal temperature T = (m/2) <vx^2 + vy^2>, m (sigma f)^2.
double vb_dem_temperature(const vb_dem *w);
/// Mean vertical kinetic energy (m/2) <vz^2>, m (sigma f)^2.
double vb_dem_vertical_energy(const vb_dem *w);
/// Total energy: translational + rotational kinetic, gravitational potential (z measured from
/// 0) and elastic Hertz energy (2/5) K d^2.5 of every contact, m (sigma f)^2 summed over grains.
/// (The tangential spring energy is not included.)
double vb_dem_total_energy(const vb_dem *w);

/// Contact counters.
typedef struct vb_dem_counts {
    long contacts_gg;    ///< grain-grain contacts at the current step
    long contacts_floor; ///< grains touching the bottom plate now
    long contacts_ceil;  ///< grains touching the top plate now
    long collisions_gg;  ///< grain-grain contacts begun since creation
    long impacts_floor;  ///< grain-floor contacts begun since creation
    long impacts_ceil;   ///< grain-ceiling contacts begun since creation
    long rebuilds;       ///< neighbour list rebuilds since creation
    size_t pairs;        ///< pairs in the neighbour list
    long grain_steps;    ///< grain-steps actually integrated since creation (N per step without
                         ///< skipping; with dem.skip only those of grains in or near contact)
    long flights;        ///< free flights begun since creation (dem.skip; 0 without)
    long split_steps;    ///< steps run as two halves side by side (dem.skip on 2 or more threads)
    long redos;          ///< chunks redone whole because the halves met (dem.skip on 2 or more threads)
} vb_dem_counts;
void vb_dem_get_counts(const vb_dem *w, vb_dem_counts *c);

/// Fractions of grains that touched the floor / ceiling since the previous call (or creation);
/// resets the per-grain marks.
void vb_dem_touch_fractions(vb_dem *w, double *floor_frac, double *ceil_frac);

/// Fill a frame (grows it as needed): positions in sigma (x, y wrapped into [0, L)), velocities
/// in sigma f, plate height, T, time in periods; phase[] when params.phase. 0, or -1 on
/// allocation failure.
int vb_dem_fill_frame(const vb_dem *w, vb_frame *f);

/// Hash of the full dynamical state (positions, velocities, spins, contact histories).
uint64_t vb_dem_hash(const vb_dem *w);

/// Snapshot (a checkpoint to resume from): the parameters and the whole dynamical state of the
/// cell (every grain field, the neighbour list with its contact histories and forces, the step
/// and the counters, the free-flight scheduler) appended to b as named snapshot fields
/// (vb_snap_put: typed, little-endian, independent of the build). A cell made from it by
/// vb_dem_restore, by this or any other build of vibro that reads the layout, continues step
/// for step as this one would: the same hash at every later step, for any thread count.
/// VB_OK, or VB_ERR_RUNTIME (out of memory).
int vb_dem_snapshot(const vb_dem *w, vb_bytes *b, vb_err *err);
/// The cell of the snapshot b (its fields, in any order), with `threads` threads (as
/// vb_dem_params.threads: 0 = automatic). NULL with VB_ERR_INPUT when b holds no DEM snapshot
/// of a layout this vibro reads, or an incomplete or inconsistent one; VB_ERR_RUNTIME when out
/// of memory.
vb_dem *vb_dem_restore(vb_bytes *b, int threads, vb_err *err);
/// The parameters a snapshot (from vb_dem_snapshot) was made with, without restoring it: to
/// check them against a scene first. VB_OK, or VB_ERR_INPUT when b is not a DEM snapshot.
int vb_dem_snapshot_params(const vb_bytes *b, vb_dem_params *p, vb_err *err);
/// Every field of the snapshot b is there with its type and size (what vb_dem_restore reads,
/// without building the cell: cheap). VB_OK, or VB_ERR_INPUT naming the first that is not.
int vb_dem_snapshot_check(const vb_bytes *b, vb_err *err);

/// Hertz contact time of two bodies (no damping) at impact speed v: 2.943 (5 m* v^2/(4 K))^(2/5) / v
/// with K = (4/3) E* sqrt(R*). SI in, s out.
double vb_dem_hertz_time(double m_eff, double R_eff, double E_eff, double v);

/// First step of a contact: the leapfrog kick at t stands for the impulse over [t - dt/2, t + dt/2],
/// but the contact began at t0 = t - d / v_a (d the overlap now, v_a > 0 the approach speed),
/// and the Tsuji damping factor d^(1/4) rises too steeply after t0 for a point value (the
/// restitution would depend on where the first step falls, a spread ~ dt^(5/4)). With
/// d(s) = v_a s this returns the mean of d^(1/4) over the contact part [t0, t + dt/2] of the
/// interval, divided by dt: (v_a T)^(5/4) / (5/4 v_a dt), T = d / v_a + dt/2; the engine's
/// damping terms use it in place of d^(1/4) on that step (the elastic term keeps d^(3/2), so
/// elastic contacts stay time-reversible). d^(1/4) when v_a <= 0 or d / v_a >= dt (not a fresh
/// impact). Any consistent units (the engine: sigma, sigma f, drive periods).
double vb_dem_onset_mean(double d, double v_a, double dt);

/// LAMMPS' damping coefficient of `damping tsuji` for restitution argument e: its polynomial fit
/// 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4 - 18.022 e^5 + 4.8218 e^6
/// (F_damp = -c sqrt(m* k_n) v_n, k_n = (4/3) E* sqrt(R* d)); the restitution it gives is LAMMPS'.
double vb_dem_tsuji_lammps(double e);

/// Set the step counter (the plate phase: plates at A sin(2 pi step / steps_per_period)) of a
/// cell, keeping every grain, and recompute the forces at the new plate position (as
/// vb_dem_set_grain does). For a start at a chosen drive phase. VB_OK or VB_ERR_INPUT (step < 0,
/// or a grain would overlap a plate by more than max_overlap).
int vb_dem_set_step(vb_dem *w, long step, vb_err *err);

/// Dimensionless Tsuji damping c giving head-on restitution e for the engine's leapfrog
/// integration (the damping fed the predicted full-step velocity v(t - dt/2) + a(t - dt) dt/2,
/// the first contact step with vb_dem_onset_mean)
/// with dimensionless step dtau = dt / t0 (t0 = d0 / v, d0 = (m* v^2 / K)^(2/5)); dtau = 0: the
/// exact (continuous-time) relation. Returns c >= 0; *e_meas gets the restitution found.
/// Polls vb_cancel_requested() and returns NaN (*e_meas unset) once it is raised.
double vb_dem_damping_for_restitution(double e, double dtau, double *e_meas);

/* ---------------------------------------------------------------- observables */

/// What a DEM run records. Defaults: vb_dem_obs_params_default().
typedef struct vb_dem_obs_params {
    double sample_dt;   ///< time between T samples, drive periods, in (0, 1]; default 0.25
    int sync;           ///< record z, vz for the synchronization measures (vibro/sync.h); default 0
    int sync_samples_per_period; ///< samples of z, vz per drive period, in [4, 4096]; default 32
    int sync_window;    ///< drive periods analysed per measurement; default 16
    int sync_average;   ///< measurements (one per period, the last ones) averaged into s, c; default 8
} vb_dem_obs_params;
vb_dem_obs_params vb_dem_obs_params_default(void);

/// Recorder of a DEM run's time series.
typedef struct vb_dem_obs vb_dem_obs;
vb_dem_obs *vb_dem_obs_create(const vb_dem *w, const vb_dem_obs_params *p, vb_err *err);
void vb_dem_obs_destroy(vb_dem_obs *o);
/// Checkpoints: append the recorder's state (every series so far, the sample counters, the
/// synchronization window) to b; 0 or -1 (out of memory).
int vb_dem_obs_save(const vb_dem_obs *o, vb_bytes *b);
/// A recorder for the cell w restored from the same checkpoint (vb_dem_restore), with the state
/// saved by vb_dem_obs_save read from b; p must be the saved recorder's. NULL with err on a
/// mismatch (VB_ERR_INPUT) or out of memory.
vb_dem_obs *vb_dem_obs_restore(vb_dem *w, const vb_dem_obs_params *p, vb_bytes *b, vb_err *err);
/// Every field vb_dem_obs_restore reads for n grains and parameters p is in b, of its type and
/// size (cheap: nothing is built). VB_OK, or VB_ERR_INPUT naming the first that is not.
int vb_dem_obs_check(const vb_bytes *b, size_t n, const vb_dem_obs_params *p, vb_err *err);
/// Run w to time t (drive periods), stopping at every sample time on the way: T every
/// sample_dt; at every whole period the floor / ceiling contact fractions and the grain-grain
/// collision rate of that period (and a synchronization measurement when asked); z, vz every
/// 1 / sync_samples_per_period. Same returns as vb_dem_step.
int vb_dem_obs_advance(vb_dem_obs *o, vb_dem *w, double t, vb_err *err);

/// Recorded series: "T" (m (sigma f)^2, every sample_dt), per period (time = end of the
/// period): "floor_frac", "ceil_frac" (fraction of grains that touched the plate), "coll_rate"
/// (grain-grain collisions per grain per period), and with sync: "s", "c" (per measurement).
/// NULL for an unknown name.
const vb_series *vb_dem_obs_series(const vb_dem_obs *o, const char *name);
/// Per-grain phases of the last synchronization measurement (NULL before one).
const double *vb_dem_obs_phases(const vb_dem_obs *o);

/// Steady-state results of a run.
typedef struct vb_dem_result {
    vb_steady T;          ///< T_ss with error (MSER-5 transient + block averaging, vibro/stats.h)
    int absorbing;        ///< T below T_absorb from t_absorbing to the end, for at least
                          ///< max(2 periods, 10 % of the run)
    double t_absorbing;   ///< first time from which T stays below T_absorb (NAN if never), periods
    double T_final;       ///< last T sample, m (sigma f)^2
    double floor_frac, ceil_frac; ///< mean per-period contact fractions after the transient
    double coll_rate;     ///< mean grain-grain collisions per grain per period after the transient
    int has_sync;         ///< s, c measured
    double s, s_floor, s_shuffled; ///< synchronization degree (mean of the last measurements),
                                   ///< random-phase floor sqrt(pi/(4N)), shuffled control
    double c;             ///< synchronized fraction (mean of the last measurements)
    int c_period;         ///< orbit period of the largest group at the last measurement (0 = aperiodic)
} vb_dem_result;
/// Is the run absorbing at its last sample (the criterion of vb_dem_result.absorbing)?
/// *t_absorbing: first time from which T stays below T_absorb (NAN if T is not below it now).
int vb_dem_obs_absorbing(const vb_dem_obs *o, double T_absorb, double *t_absorbing);
/// transient: periods discarded (< 0: automatic, MSER-5); T_absorb in m (sigma f)^2.
void vb_dem_obs_result(const vb_dem_obs *o, double transient, double T_absorb, vb_dem_result *r);

#ifdef __cplusplus
}
#endif
#endif
