/// vibro coarse-grained engine: exact event-driven molecular dynamics of 2D hard disks with
/// restitution alpha, an active kick Delta_ij along the contact normal, synchronization time tau_s
/// and viscous drag gamma between collisions (Maire et al., PRL 132, 238202 (2024), eq. 2-4;
/// DESIGN.md section 4). Units: m = sigma = 1, time tau-hat.
///
/// Collision rule (n = (r_i - r_j)/|r_i - r_j|, g = (v_i - v_j).n < 0):
///   J = (1 + alpha)/2 (-g) + Delta_ij,  v_i += J n,  v_j -= J n,
/// so the outgoing normal speed is alpha |g| + 2 Delta_ij. Delta_ij = Delta when the time since
/// the last collision of i or of j is below tau_s, else 0.
/// Between collisions dv/dt = -gamma v is integrated exactly: positions are straight lines in
/// u = (1 - exp(-gamma t))/gamma, so no time step appears anywhere.
///
/// Owned by the engine (module cg); depends on vibro/common.h, vibro/frame.h and GSL only; knows
/// nothing of files, rendering or the command line.
#ifndef VIBRO_CG_H
#define VIBRO_CG_H

#include <stddef.h>
#include <stdint.h>
#include "vibro/common.h"
#include "vibro/frame.h"

#ifdef __cplusplus
extern "C" {
#endif

/// Largest number of disks accepted.
#define VB_CG_N_MAX 1000000L
/// Highest packing fraction accepted for the initial state (small N: see vb_cg_phi_max).
#define VB_CG_PHI_MAX 0.8
/// Lowest packing fraction accepted: below it a disk flies more than 280 sigma between
/// collisions and the start-up (melting the lattice by collisions) grows without bound
/// (N = 1e5 at 1e-3: 100 s; the old range (0, 0.8] hung at 1e-11).
#define VB_CG_PHI_MIN 1e-3

/// Neighbour structure used to find collision partners.
typedef enum vb_cg_neighbour {
    VB_CG_NEIGHBOUR_AUTO = 0,  ///< cells below phi = VB_CG_NLIST_PHI, neighbour lists above
    VB_CG_NEIGHBOUR_CELLS = 1, ///< cell list with cell-crossing events
    VB_CG_NEIGHBOUR_NLIST = 2  ///< per-disk neighbour lists with shell-exit events
} vb_cg_neighbour;

/// Packing fraction above which VB_CG_NEIGHBOUR_AUTO selects neighbour lists.
#define VB_CG_NLIST_PHI 0.6

/// Parameters of a coarse-grained run. Fill with vb_cg_params_default() and change what you need.
typedef struct vb_cg_params {
    long N;             ///< number of disks, in [2, 1e6]. Default 2000.
    double phi;         ///< packing fraction pi N / (4 L^2), in (0, 0.8]. Default 0.3.
    double alpha;       ///< coefficient of normal restitution, in [0, 1]. Default 0.95.
    double delta;       ///< velocity kick Delta, sigma/tau-hat, in [0, 1e6]. Default 0.025.
    double gamma;       ///< viscous drag rate, 1/tau-hat, in [0, 1e6]. Default 0.01.
    double tau_s;       ///< synchronization time, tau-hat, >= 0; INFINITY = no synchronization. Default INFINITY.
    double T0;          ///< initial temperature (m/2)<v^2>, m sigma^2/tau-hat^2, in (0, 1e12]. Default 0.01.
    unsigned long seed; ///< seed of the GSL generator (mt19937) for positions and velocities. Default 1.
    double last_coll;   ///< initial time since every disk's last collision, tau-hat, >= 0;
                        ///< 0 = all collided at t = 0 (active with finite tau_s), INFINITY = never. Default 0.
    double tc;          ///< TC model (Luding & McNamara 1998): a collision of a disk less than tc after its
                        ///< previous one is elastic (alpha = 1); tau-hat, in [0, 1e12]; 0 = off. Default 0.
    vb_cg_neighbour neighbour; ///< neighbour structure. Default VB_CG_NEIGHBOUR_AUTO.
    double melt;        ///< collisions per disk of elastic dynamics that melt the initial lattice, in [0, 1e4]. Default 20.
    int fast_forward;   ///< 1: once no collision can ever happen again, jump to the requested time
                        ///< (T decays as exp(-2 gamma t)); 0: keep resynchronizing every 1/gamma. Default 1.
} vb_cg_params;

/// Opaque engine state.
typedef struct vb_cg vb_cg;

/// Defaults listed on each field above.
vb_cg_params vb_cg_params_default(void);
/// Check every field; the message names the field, its value, the allowed range and the unit.
/// Returns VB_OK or VB_ERR_INPUT.
int vb_cg_params_validate(const vb_cg_params *p, vb_err *err);
/// Largest packing fraction whose initial lattice can be built for N disks in the square
/// periodic box (every site pair more than sigma apart): VB_CG_PHI_MAX for N > 170; fewer disks
/// may have a lower limit (N = 13: 0.787). Validation refuses phi above it.
double vb_cg_phi_max(long N);
/// Validate p, build the initial state at t = 0 (hexagonal lattice with random vacancies,
/// melted by p->melt elastic collisions per disk, then Gaussian velocities at exactly T0 with
/// zero total momentum). Returns NULL with err set (nothing allocated) on failure.
vb_cg *vb_cg_create(const vb_cg_params *p, vb_err *err);
/// Free everything. Safe with NULL.
void vb_cg_destroy(vb_cg *w);

/// Advance to time t (tau-hat, >= current time). Returns VB_OK; VB_ERR_CANCEL when
/// vb_cancel_requested() was raised (the state is then consistent at an earlier time, see
/// vb_cg_time); VB_ERR_RUNTIME on a non-finite state; VB_ERR_INPUT when t is before now.
int vb_cg_run_until(vb_cg *w, double t, vb_err *err);

/// Replace positions (sigma), velocities (sigma/tau-hat) and times since the last collision
/// (tau-hat, INFINITY = never) of all N disks at the current time; since may be NULL (keep).
/// Positions are wrapped into the box. Returns VB_ERR_INPUT if two disks overlap.
int vb_cg_set_state(vb_cg *w, const double *x, const double *y, const double *vx, const double *vy,
                    const double *since, vb_err *err);

/// Current time, tau-hat.
double vb_cg_time(const vb_cg *w);
/// Number of disks.
long vb_cg_n(const vb_cg *w);
/// Periodic box side L = sqrt(pi N / (4 phi)), sigma.
double vb_cg_box(const vb_cg *w);
/// Instantaneous temperature T = (m/2)<vx^2 + vy^2> at the current time, m sigma^2/tau-hat^2.
double vb_cg_temperature(const vb_cg *w);
/// Collisions processed since t = 0 (the melting stage excluded).
uint64_t vb_cg_collisions(const vb_cg *w);
/// Events of every kind (collisions, cell crossings, list rebuilds, invalid predictions) since t = 0.
uint64_t vb_cg_events(const vb_cg *w);
/// Fraction of disks whose time since the last collision exceeds tau_s ("synchronized"), in [0, 1].
double vb_cg_sync_fraction(const vb_cg *w);
/// 1 once no collision can ever happen again; *t_abs (may be NULL) then receives the time of the
/// last collision (0 if none happened after t = 0), tau-hat.
int vb_cg_absorbing(const vb_cg *w, double *t_abs);
/// The neighbour structure in use (AUTO resolved).
vb_cg_neighbour vb_cg_neighbour_used(const vb_cg *w);

/// Start a new averaging window for the time averages below (pressure, collision rate, mean T).
void vb_cg_reset_averages(vb_cg *w);
/// Time-averaged temperature over the window, m sigma^2/tau-hat^2.
double vb_cg_mean_temperature(const vb_cg *w);
/// Virial pressure over the window: P = (N <T> + sum_coll m sigma J / 2 / window) / L^2, in
/// m/tau-hat^2 (force per length in 2D). For elastic disks P L^2 / (N T) is the compressibility factor.
double vb_cg_pressure(const vb_cg *w);
/// Collisions per disk per unit time over the window, 2 n_coll / (N window), 1/tau-hat.
double vb_cg_collision_rate(const vb_cg *w);
/// Length of the averaging window, tau-hat.
double vb_cg_window(const vb_cg *w);

/// Fill f (created with room for at least N disks) with positions in [0, L), velocities and times
/// since the last collision at the current time, exactly. Returns VB_OK or VB_ERR_INPUT.
int vb_cg_fill_frame(const vb_cg *w, vb_frame *f);

/// Largest overlap sigma - |r_i - r_j| over all pairs at the current time (<= 0: none), sigma.
double vb_cg_max_overlap(const vb_cg *w);
/// Hash of the full state (positions, velocities, times) at the current time.
uint64_t vb_cg_state_hash(const vb_cg *w);
/// Bytes allocated by the engine.
size_t vb_cg_memory_bytes(const vb_cg *w);

/// Snapshot (a checkpoint to resume from): the parameters and the engine's whole state (disks,
/// scheduled events and the calendar, cells and neighbour lists, clocks, counters and averaging
/// window) appended to b as named snapshot fields (vb_snap_put: typed, little-endian, independent
/// of the build). A cell made from it by vb_cg_restore, by this or any other build of vibro
/// that reads the layout, continues event for event as this one would: the same state hash at
/// every later time. VB_OK, or VB_ERR_RUNTIME (out of memory).
int vb_cg_snapshot(const vb_cg *w, vb_bytes *b, vb_err *err);
/// The cell of the snapshot b (its fields, in any order). NULL with VB_ERR_INPUT when b holds no
/// cg snapshot of a layout this vibro reads, or one that is incomplete or inconsistent;
/// VB_ERR_RUNTIME when out of memory.
vb_cg *vb_cg_restore(vb_bytes *b, vb_err *err);
/// The parameters a snapshot (from vb_cg_snapshot) was made with, without restoring it: to
/// check them against a scene first. VB_OK, or VB_ERR_INPUT when b is not a cg snapshot.
int vb_cg_snapshot_params(const vb_bytes *b, vb_cg_params *p, vb_err *err);
/// Every field of the snapshot b is there with its type and size (what vb_cg_restore reads,
/// without building the cell: cheap). VB_OK, or VB_ERR_INPUT naming the first that is not.
int vb_cg_snapshot_check(const vb_bytes *b, vb_err *err);

/* ---- The model's closed-form pieces (pure functions, also used by the engine's tests). ---- */

/// Henderson's contact value of the hard-disk pair correlation, chi = (1 - 7 phi/16)/(1 - phi)^2.
double vb_cg_henderson_chi(double phi);
/// Henderson's hard-disk equation of state, Z = P/(n T) = 1 + 2 phi chi(phi).
double vb_cg_henderson_z(double phi);
/// Enskog collision frequency per disk, omega = 2 n sigma chi sqrt(pi T/m), n = 4 phi/(pi sigma^2),
/// with m = sigma = 1; 1/tau-hat.
double vb_cg_enskog_frequency(double phi, double T);
/// The collision rule applied to velocities vi, vj (in place) for unit normal n (from j to i):
/// returns the impulse J (per unit mass) along n. Approaching pairs only (g < 0).
double vb_cg_collision_rule(double alpha, double delta_ij, const double n[2], double vi[2], double vj[2]);
/// Time (tau-hat) until disks with separation dr = r_i - r_j and velocities vi, vj first touch
/// (|dr| = sigma) under drag gamma, or INFINITY if they never do. Exact (straight lines in u).
double vb_cg_pair_contact_time(double gamma, double sigma, const double dr[2], const double vi[2],
                               const double vj[2]);

#ifdef __cplusplus
}
#endif
#endif
