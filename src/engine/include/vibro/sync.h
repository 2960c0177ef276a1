/// vibro synchronization measures of vertical grain motion (DESIGN.md section 3.4).
///
/// Fed with every grain's height z(t) and vertical velocity vz(t) at uniform sample times (a
/// whole number of samples per drive period, aligned with the drive), it keeps the last
/// `window` drive periods and measures:
///
///  - the period n_j of each grain's orbit: the smallest n <= max_period with z repeating after
///    n periods at every sample of the window within tol_z, or 0 when aperiodic;
///  - groups of coinciding grains: z within tol_z at every sample of the window. Leaders are
///    taken in order of their repeat error at their own period (the grain closest to its orbit
///    first, aperiodic grains last), and each takes every ungrouped grain within tol_z of it, so
///    a group is the set of grains within tol_z of one orbit and is not split by a leader at
///    the edge of the orbit's jitter. A group's period is the most common among its members;
///  - the synchronized fraction c = the largest group / N, and c_period, that group's period;
///  - the effective phase theta_j = arg of the Fourier coefficient of z_j at the frequency f / P
///    of its group's period P over the last P periods (P = window for an aperiodic group).
///    Grains that share z(t) share theta; grains on one period-n orbit that sit in different
///    slots (shifted by whole drive periods) have phases 2 pi k / n apart, and aperiodic grains
///    have unrelated phases. So s = |<exp(i theta)>| is 1 for a synchronized layer and falls to
///    the random-phase floor sqrt(pi/(4N)) for both kinds of asynchrony;
///  - a shuffled control: s recomputed after shifting each grain's history by its own random
///    whole number of drive periods (uniform over the window). It equals s for grains locked to
///    the drive on a period-1 orbit and falls to the floor for grains that share one slot of a
///    period-n orbit (n > 1) or are aperiodic: s - s_shuffled is the synchrony that whole-period
///    shifts destroy. (A uniform random time offset would put it at the floor for any data.)
///  - the jitter of the largest group: the median over its members of the repeat error at the
///    group's period. It measures how far the numerical step (and an unfinished transient) keep
///    grains off their orbit; the measures are trustworthy while it stays well below tol_z.
///
/// Why tol_z = 0.02 sigma (docs/sync.md): with the DEM contact law at t_c/30 an orbit's repeat
/// error is 1e-3 to 3e-3 sigma (it falls as ~dt^2.3: 3e-4 at t_c/60, 7e-5 at t_c/120), while
/// distinct orbits (other attractors, the slots of one period-n orbit) are 0.08 sigma or more
/// apart over the whole window. A tolerance between the two scales groups the same grains at
/// every step; the old 1e-3 sat at the jitter of t_c/30 and split every orbit.
///
/// Depends on the C library only. Units are the caller's (DEM: sigma, sigma f, drive periods).
#ifndef VIBRO_SYNC_H
#define VIBRO_SYNC_H

#include <stddef.h>
#include <stdint.h>
#include "vibro/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct vb_sync_params {
    int samples_per_period; ///< samples per drive period (>= 4); default 32
    int window;             ///< drive periods kept and analysed (>= 2 max_period); default 16
    int max_period;         ///< longest orbit period detected, drive periods; default 8
    double tol_z;           ///< coincidence tolerance on z, length unit, in (0, 1]; default 0.02
    uint64_t seed;          ///< seed of the shuffled control's offsets; default 1
} vb_sync_params;

vb_sync_params vb_sync_params_default(void);

typedef struct vb_sync_result {
    double s;               ///< |<exp(i theta_j)>| now
    double s_floor;         ///< random-phase floor sqrt(pi / (4 N))
    double s_shuffled;      ///< s of the shuffled control
    double c;               ///< largest coinciding group / N
    int c_period;           ///< orbit period of that group (its members' most common), drive periods (0 = aperiodic)
    double jitter;          ///< median repeat error of that group's members at c_period (NAN if aperiodic)
    int groups;             ///< number of coinciding groups
    double periodic;        ///< fraction of grains with a detected period
    int period_count[17];   ///< grains per detected period 0 (aperiodic) .. 16
} vb_sync_result;

typedef struct vb_sync vb_sync;

/// NULL with err on bad parameters (message names field, value, range) or no memory.
vb_sync *vb_sync_create(size_t n, const vb_sync_params *p, vb_err *err);
void vb_sync_destroy(vb_sync *s);
/// Append the measurement state (the window of samples, the last measurement, the generator)
/// to b as snapshot fields PREFIX.* (checkpoints); 0 or -1 (out of memory).
int vb_sync_save(const vb_sync *s, vb_bytes *b, const char *prefix);
/// Read a state saved by vb_sync_save under prefix from a measurement of the same n and
/// parameters into s; 0 or -1 (missing, malformed or another size).
int vb_sync_load(vb_sync *s, const vb_bytes *b, const char *prefix);
/// 1 when b holds the fields of a measurement of n grains saved under prefix, each of its type
/// and size (without a measurement to load them into), else 0.
int vb_sync_has(const vb_bytes *b, const char *prefix, size_t n);
/// Record one sample of all grains (z[i], vz[i]; vz is kept for callers and checkpoints, the
/// measures use z); samples must be taken every
/// 1/samples_per_period drive periods, the first at a whole period.
void vb_sync_push(vb_sync *s, const double *z, const double *vz);
/// Number of samples recorded so far.
long vb_sync_samples(const vb_sync *s);
/// 1 once a full window is recorded (measurements are meaningful).
int vb_sync_ready(const vb_sync *s);
/// Measure over the current window. Returns VB_OK, or VB_ERR_RUNTIME if not ready / no memory.
int vb_sync_measure(vb_sync *s, vb_sync_result *r);
/// Per-grain results of the last measurement (n entries each; valid until the next call).
const int *vb_sync_periods(const vb_sync *s);
const double *vb_sync_phases(const vb_sync *s);

#ifdef __cplusplus
}
#endif
#endif
