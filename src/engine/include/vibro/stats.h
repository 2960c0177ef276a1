/// vibro statistics shared by the engines: growable time series and steady-state averages with
/// statistical errors (transient detection + block averaging). Depends on vibro/common.h only.
#ifndef VIBRO_STATS_H
#define VIBRO_STATS_H

#include <stddef.h>
#include "vibro/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/// A growable series of (t, y) samples.
typedef struct vb_series {
    double *t, *y;
    size_t n, cap;
} vb_series;

/// Append a sample; returns 0, or -1 on allocation failure.
int vb_series_push(vb_series *s, double t, double y);
void vb_series_free(vb_series *s);
/// Append s to b as snapshot fields NAME.t and NAME.y (checkpoints); 0 or -1 (out of memory).
int vb_series_save(const vb_series *s, vb_bytes *b, const char *name);
/// Read the series saved by vb_series_save under name from b into s (replacing its samples);
/// 0 or -1 (missing, malformed, out of memory).
int vb_series_load(vb_series *s, const vb_bytes *b, const char *name);
/// 1 when b holds a series saved under name (NAME.t and NAME.y, f64, of one length): *n gets
/// the length. Else 0.
int vb_series_has(const vb_bytes *b, const char *name, uint64_t *n);

/// Result of a steady-state analysis.
typedef struct vb_steady {
    double mean;       ///< steady-state mean
    double err;        ///< one-sigma statistical error of the mean (block averaging)
    double t_start;    ///< first time included (end of the transient)
    size_t n_used;     ///< samples used
    size_t block_len;  ///< block length (samples) of the error estimate
    double tau_int;    ///< integrated autocorrelation time of the samples, in samples (Sokal window)
    int converged;     ///< 1 if the run spans at least 50 tau_int: the error estimate is reliable
    int ok;            ///< 1 if at least 8 samples remained after the transient
    double drift;      ///< slope of a line fitted through the window, in units of its error (from
                       ///< the residuals and their correlation time); |drift| > 3: still drifting
} vb_steady;

/// Steady-state mean of uniformly sampled y(t).
/// t_transient >= 0: samples with t < t_transient are discarded.
/// t_transient < 0: automatic: the MSER-5 rule (White 1997) picks the truncation point that
///   minimises the standard error of the remaining batch means, restricted to the first half.
/// The error is the larger of two estimates: the Flyvbjerg-Petersen block-averaging error (block
/// lengths double while >= 16 blocks remain; the largest over those levels) and
/// sqrt(2 tau_int var / n) with tau_int from the autocorrelation function summed over Sokal's
/// automatic window (the smallest W >= 5 tau_int(W)). Block averaging alone underestimates the
/// error when the run is not much longer than the correlation time (no plateau is reached);
/// converged = 0 then says that even the combined estimate is a lower bound.
void vb_steady_state(const double *t, const double *y, size_t n, double t_transient, vb_steady *out);

#ifdef __cplusplus
}
#endif
#endif
